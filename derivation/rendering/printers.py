"""SymPy's MathML (presentation) and LaTeX printers with the paper's symbol names (:mod:`.names`):
:func:`mathml_body` and :func:`latex` print one expression on one line, with true minus signs
(U+2212) in MathML and entities that XML knows.
"""

from __future__ import annotations

import html
import re

import sympy as sp
from sympy.printing.latex import LatexPrinter
from sympy.printing.mathml import MathMLPresentationPrinter
from sympy.printing.pretty.pretty_symbology import greek_unicode

from .names import ACCENTS, accent, is_named, latex_name, parts, unicode_sub


class _MathML(MathMLPresentationPrinter):
    """SymPy's presentation printer with the paper's symbol names (dots over the base)."""

    def _print_Symbol(self, sym, style="plain"):
        base, dots, sub = parts(sym.name)
        el = self.dom.createElement("mi")
        el.appendChild(self.dom.createTextNode(greek_unicode.get(base, base).replace("prime", "\u2032")))
        if "prime" in base:
            el.setAttribute("mathvariant", "italic")
        acc = accent(sym.name)[1]
        if acc:
            over = self.dom.createElement("mover")
            over.setAttribute("accent", "true")
            mo = self.dom.createElement("mo")
            mo.appendChild(self.dom.createTextNode(ACCENTS[acc][0]))
            over.appendChild(el)
            over.appendChild(mo)
            el = over
        if dots:
            over = self.dom.createElement("mover")
            over.setAttribute("accent", "true")
            mo = self.dom.createElement("mo")
            mo.appendChild(self.dom.createTextNode({1: "\u02d9", 2: "\u00a8"}.get(dots, "\u20db")))
            over.appendChild(el)
            over.appendChild(mo)
            el = over
        if sub:
            msub = self.dom.createElement("msub")
            mi = self.dom.createElement("mi")
            mi.appendChild(self.dom.createTextNode(unicode_sub(sub)))
            msub.appendChild(el)
            msub.appendChild(mi)
            el = msub
        return el


    def _print_Pow(self, expr):
        if expr.base.is_commutative is False and expr.exp.is_negative:  # a matrix inverse: M^-1, not 1/M
            sup = self.dom.createElement("msup")
            sup.appendChild(self._print(expr.base))
            sup.appendChild(self._print(expr.exp))
            return sup
        return super()._print_Pow(expr)

    def _print_Function(self, expr):
        if not is_named(expr):
            return super()._print_Function(expr)
        row = self.dom.createElement("mrow")
        row.appendChild(self._print(sp.Symbol(type(expr).__name__)))
        fenced = self.dom.createElement("mrow")
        for k, ch in enumerate(("(", *[None] * len(expr.args), ")")):
            if ch is None:
                if k > 1:
                    comma = self.dom.createElement("mo")
                    comma.appendChild(self.dom.createTextNode(","))
                    fenced.appendChild(comma)
                fenced.appendChild(self._print(expr.args[k - 1]))
            else:
                mo = self.dom.createElement("mo")
                mo.appendChild(self.dom.createTextNode(ch))
                fenced.appendChild(mo)
        row.appendChild(fenced)
        return row


class _Latex(LatexPrinter):
    """SymPy's LaTeX printer with applied functions named in the paper's notation (M(q))."""

    def _print_Function(self, expr, exp=None):
        if not is_named(expr):
            return super()._print_Function(expr, exp)
        out = latex_name(sp.Symbol(type(expr).__name__)) + r"\left(" + ", ".join(
            self._print(a) for a in expr.args) + r"\right)"
        return out if exp is None else f"{out}^{{{exp}}}"


def ordered_terms(expr: sp.Add) -> list:
    """The terms of a sum in the order the MathML printer prints them."""
    return _MathML({})._as_ordered_terms(expr)


_ENTITY = re.compile(r"&([A-Za-z][A-Za-z0-9]*);")
_XML_ENTITIES = {"lt", "gt", "amp", "quot", "apos"}


def _numeric(m: re.Match) -> str:
    """An HTML named entity (&InvisibleTimes;) as numeric references, which XML knows too."""
    if m.group(1) in _XML_ENTITIES:
        return m.group(0)
    return "".join(f"&#{ord(ch)};" for ch in html.unescape(m.group(0)))


_MINUS_MO = re.compile(r"<mo>-</mo>")
_MINUS_MN = re.compile(r"<mn>-")


def mathml_body(expr, order: str | None = None) -> str:
    """The presentation MathML of ``expr`` without its ``<math>`` element, with true minus signs
    (U+2212); ``order='none'``: the terms in the order of the expression (as printed)."""
    body = _ENTITY.sub(_numeric, _MathML({"order": order}).doprint(expr))
    return _MINUS_MN.sub("<mn>&#8722;", _MINUS_MO.sub("<mo>&#8722;</mo>", body))


def symbol_mathml(name: str) -> str:
    """A symbol name (theta2dot, M1bar, x') in the paper's notation, as MathML (no ``<math>``)."""
    return mathml_body(sp.Symbol(name.replace("'", "prime")))


def latex(expr, order: str | None = None) -> str:
    """LaTeX of ``expr`` in the paper's symbol names; ``order='none'``: terms as in ``expr``."""
    expr = sp.sympify(expr)
    names = {s: latex_name(s) for s in expr.free_symbols if isinstance(s, sp.Symbol)}
    return _Latex({"symbol_names": names, "order": order}).doprint(expr)
