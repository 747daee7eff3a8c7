"""Expressions typeset for the rendered verification (derivation.verify_render).

Presentation MathML (SymPy's presentation printer, which Chromium >= 109 and Firefox lay out
natively, no script and no network) for HTML, LaTeX (``sympy.latex``) for Markdown pages,
which GitHub renders.  Both print the symbols in the paper's notation: ``theta2dot`` as
theta-dot with subscript 2, ``e_theta_dot`` as e-dot with subscript theta, ``Im1`` as I_m1.

A matrix with more than :data:`FULL_ENTRIES` entries or :data:`LIST_OPS` operations is given as
the list of its non-zero entries (the upper triangle only when it is symmetric); an expression of more than
:data:`MAX_OPS` operations is not typeset but named by its size (:func:`too_big`).
"""

from __future__ import annotations

import html
import re

import sympy as sp
from sympy.printing.conventions import split_super_sub
from sympy.printing.latex import translate as latex_translate
from sympy.printing.mathml import MathMLPresentationPrinter
from sympy.printing.pretty.pretty_symbology import greek_unicode

MAX_OPS = 600  # larger expressions are named by their size, not typeset
FULL_ENTRIES = 16  # larger matrices are listed entry by entry,
LIST_OPS = 200  # ... and so are those of more operations
_DOT = re.compile(r"_?(d*dot)$")  # theta2dot, e_x_dot, omega_d_ddot
_SPLIT_BASE = {"Im": ("I", "m"), "Ta": ("T", "alpha")}  # Im1 -> I_m1 (the paper's), Ta11 -> T_alpha11
_GREEK = re.compile("|".join(sorted((n for n in greek_unicode if n.islower()), key=len, reverse=True)))


def parts(name: str) -> tuple[str, int, str]:
    """(base, number of dots, subscript) of a symbol name, in SymPy's words (e.g. 'theta')."""
    dots, m = 0, _DOT.search(name)
    if m and m.start() > 0:
        dots, name = len(m.group(1)) - 2, name[:m.start()]
    base, sups, subs = split_super_sub(name)
    if any(s.startswith("dot") for s in subs):  # eta_c_dot1: a dotted entry of a vector
        dots = 1
        subs = [s[3:] if s.startswith("dot") else s for s in subs]
    prefix = ""
    if base in _SPLIT_BASE:
        base, prefix = _SPLIT_BASE[base]
    return base, dots, prefix + "".join(subs + sups)


# --- MathML -------------------------------------------------------------------------------------
class _MathML(MathMLPresentationPrinter):
    """SymPy's presentation printer with the paper's symbol names (dots over the base)."""

    def _print_Symbol(self, sym, style="plain"):
        base, dots, sub = parts(sym.name)
        el = self.dom.createElement("mi")
        el.appendChild(self.dom.createTextNode(greek_unicode.get(base, base)))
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
            mi.appendChild(self.dom.createTextNode(_unicode_sub(sub)))
            msub.appendChild(el)
            msub.appendChild(mi)
            el = msub
        return el


def _unicode_sub(sub: str) -> str:
    """Greek names inside a subscript (e_theta) as their letters."""
    return _GREEK.sub(lambda m: greek_unicode[m.group(0)], sub)


_ENTITY = re.compile(r"&([A-Za-z][A-Za-z0-9]*);")
_XML_ENTITIES = {"lt", "gt", "amp", "quot", "apos"}


def _numeric(m: re.Match) -> str:
    """An HTML named entity (&InvisibleTimes;) as numeric references, which XML knows too."""
    if m.group(1) in _XML_ENTITIES:
        return m.group(0)
    return "".join(f"&#{ord(ch)};" for ch in html.unescape(m.group(0)))


def mathml(expr, display: bool = True) -> str:
    """``<math>`` element of ``expr`` (presentation MathML, namespaced, well-formed XML);
    ``display``: in display style (full-size fractions), still inline, so left-aligned."""
    body = _ENTITY.sub(_numeric, _MathML({}).doprint(sp.sympify(expr)))
    mode = ' displaystyle="true"' if display else ""
    return f'<math xmlns="http://www.w3.org/1998/Math/MathML"{mode}>{body}</math>'


# --- LaTeX --------------------------------------------------------------------------------------
def _latex_name(sym: sp.Symbol) -> str:
    base, dots, sub = parts(sym.name)
    out = latex_translate(base) if len(base) > 1 else base
    if dots:
        out = "\\" + "d" * (dots - 1) + "dot{" + out + "}"
    if sub:
        out += "_{" + _GREEK.sub(lambda m: "\\" + m.group(0) + " ", sub).strip() + "}"
    return out


def latex(expr) -> str:
    """LaTeX of ``expr`` in the paper's symbol names."""
    expr = sp.sympify(expr)
    names = {s: _latex_name(s) for s in expr.free_symbols if isinstance(s, sp.Symbol)}
    return sp.latex(expr, symbol_names=names)


# --- size ---------------------------------------------------------------------------------------
def ops(expr) -> int:
    """Operations in a scalar or matrix expression (sum over the entries)."""
    if isinstance(expr, sp.MatrixBase):
        return sum(sp.count_ops(e) for e in expr)
    return int(sp.count_ops(sp.sympify(expr)))


def too_big(expr) -> str:
    """'' when ``expr`` is typeset, else what is shown instead (its size)."""
    n = ops(expr)
    if n <= MAX_OPS:
        return ""
    shape = f"{expr.shape[0]}x{expr.shape[1]} matrix" if isinstance(expr, sp.MatrixBase) else "expression"
    return f"a {shape} of {n} operations (more than {MAX_OPS}): not typeset"


def is_listed(expr) -> bool:
    """Whether ``expr`` is a matrix given entry by entry (:func:`entries`)."""
    return isinstance(expr, sp.MatrixBase) and len(expr) > 1 and (len(expr) > FULL_ENTRIES or ops(expr) > LIST_OPS)


def entries(M: sp.Matrix) -> tuple[list[tuple[str, sp.Expr]], str]:
    """The non-zero entries ('[i,j]' 1-based, value) of ``M`` and a note on what is left out."""
    sym = M.rows == M.cols and (M - M.T).is_zero_matrix
    out = [(f"[{i + 1},{j + 1}]", M[i, j]) for i in range(M.rows) for j in range(M.cols)
           if M[i, j] != 0 and not (sym and j < i)]
    zeros = sum(1 for e in M if e == 0)
    note = f"{M.rows}x{M.cols}: the {len(out)} non-zero entries" + (" on and above the diagonal "
                                                                    "(symmetric)" if sym else "")
    return out, note + (f"; {zeros} entries are 0" if zeros else "")
