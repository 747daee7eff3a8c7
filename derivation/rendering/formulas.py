"""Expressions typeset for the rendered verification (derivation.rendering.verification).

Presentation MathML (SymPy's presentation printer, which Chromium >= 109 and Firefox lay out
natively, no script and no network) for HTML, LaTeX (``sympy.latex``) for Markdown pages,
which GitHub renders.  Both print the symbols in the paper's notation: ``theta2dot`` as
theta-dot with subscript 2, ``e_theta_dot`` as e-dot with subscript theta, ``Im1`` as I_m1.

A matrix with more than :data:`FULL_ENTRIES` entries, :data:`LIST_OPS` operations or :data:`WIDTH`
em is given as the list of its non-zero entries (the upper triangle only when it is symmetric); an
expression of more than :data:`MAX_OPS` operations is not typeset but named by its size
(:func:`too_big`).  Chromium does not break MathML lines: a displayed expression wider than
:data:`WIDTH` (:func:`width`, an estimate) is broken into left-aligned rows here (:class:`_Lines`:
an ``mtable`` in MathML, an ``aligned`` block in LaTeX).  Minus signs are U+2212.
"""

from __future__ import annotations

import html
import re
from functools import lru_cache

import sympy as sp
from sympy.printing.conventions import split_super_sub
from sympy.printing.latex import LatexPrinter
from sympy.printing.latex import translate as latex_translate
from sympy.printing.mathml import MathMLPresentationPrinter
from sympy.printing.pretty.pretty_symbology import greek_unicode

MAX_OPS = 600  # larger expressions are named by their size, not typeset
FULL_ENTRIES = 16  # larger matrices are listed entry by entry,
LIST_OPS = 200  # ... and so are those of more operations
_DOT = re.compile(r"_?(d*dot)$")  # theta2dot, e_x_dot, omega_d_ddot
_SPLIT_BASE = {"Im": ("I", "m"), "Ta": ("T", "alpha")}  # Im1 -> I_m1 (the paper's), Ta11 -> T_alpha11
_GREEK = re.compile("|".join(sorted((n for n in greek_unicode if n.islower()), key=len, reverse=True)))


_ACCENTS = {"bar": ("\u00af", "bar"), "_tilde": ("~", "tilde")}  # M1bar, e_tilde: (MathML, LaTeX)


def accent(name: str) -> tuple[str, str]:
    """A name without its accent suffix (M1bar, Bbar: the reduced matrices; e_tilde) and the
    accent ('bar', '_tilde' or '')."""
    for suffix in _ACCENTS:
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[:-len(suffix)], suffix
    return name, ""


def bar(name: str) -> tuple[str, bool]:
    """A name without its 'bar' and whether it had one."""
    base, acc = accent(name)
    return (base, True) if acc == "bar" else (name, False)


def parts(name: str) -> tuple[str, int, str]:
    """(base, number of dots, subscript) of a symbol name, in SymPy's words (e.g. 'theta');
    an accent suffix ('bar', '_tilde') is :func:`accent`'s."""
    name = accent(name)[0]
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
        el.appendChild(self.dom.createTextNode(greek_unicode.get(base, base).replace("prime", "\u2032")))
        if "prime" in base:
            el.setAttribute("mathvariant", "italic")
        acc = accent(sym.name)[1]
        if acc:
            over = self.dom.createElement("mover")
            over.setAttribute("accent", "true")
            mo = self.dom.createElement("mo")
            mo.appendChild(self.dom.createTextNode(_ACCENTS[acc][0]))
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
            mi.appendChild(self.dom.createTextNode(_unicode_sub(sub)))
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
        if not _is_named(expr):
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


def _is_named(expr) -> bool:
    """An applied undefined function named like a symbol (M(q), M1bar(q), V1(z)), not rank(...)."""
    from sympy.core.function import AppliedUndef

    name = type(expr).__name__
    return isinstance(expr, AppliedUndef) and (len(name) <= 2 or bar(name)[1] or "_" in name or name in greek_unicode
                                               or name[0].isupper() and any(c.isdigit() for c in name))


class _Latex(LatexPrinter):
    """SymPy's LaTeX printer with applied functions named in the paper's notation (M(q))."""

    def _print_Function(self, expr, exp=None):
        if not _is_named(expr):
            return super()._print_Function(expr, exp)
        out = _latex_name(sp.Symbol(type(expr).__name__)) + r"\left(" + ", ".join(
            self._print(a) for a in expr.args) + r"\right)"
        return out if exp is None else f"{out}^{{{exp}}}"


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


def mathml(expr, display: bool = True) -> str:
    """``<math>`` element of ``expr`` (presentation MathML, namespaced, well-formed XML);
    ``display``: in display style (full-size fractions), still inline, so left-aligned.  A sum
    wider than :data:`WIDTH` is broken into aligned rows (:func:`rows`); Chromium has no MathML
    line breaking."""
    expr = sp.sympify(expr)
    mode = ' displaystyle="true"' if display else ""
    lines = mathml_lines(expr) if display and not isinstance(expr, sp.MatrixBase) else [mathml_body(expr)]
    if len(lines) == 1:
        body = lines[0]
    else:
        indent = '<mspace width="2em"/>'
        cells = "".join(f'<mtr><mtd columnalign="left" style="text-align: left">{indent if k else ""}{line}'
                        "</mtd></mtr>" for k, line in enumerate(lines))
        body = f'<mtable columnalign="left" displaystyle="true">{cells}</mtable>'
    return f'<math xmlns="http://www.w3.org/1998/Math/MathML"{mode}>{body}</math>'


# --- LaTeX --------------------------------------------------------------------------------------
def _latex_name(sym: sp.Symbol) -> str:
    base, dots, sub = parts(sym.name)
    prime = base.endswith("prime") and len(base) > 5
    base = base[:-5] if prime else base
    out = latex_translate(base) if len(base) > 1 else base
    acc = accent(sym.name)[1]
    out = f"\\{_ACCENTS[acc][1]}{{{out}}}" if acc else out
    out += "'" if prime else ""
    if dots:
        out = "\\" + "d" * (dots - 1) + "dot{" + out + "}"
    if sub:
        out += "_{" + _GREEK.sub(lambda m: "\\" + m.group(0) + " ", sub).strip() + "}"
    return out


def latex(expr, order: str | None = None) -> str:
    """LaTeX of ``expr`` in the paper's symbol names; ``order='none'``: terms as in ``expr``."""
    expr = sp.sympify(expr)
    names = {s: _latex_name(s) for s in expr.free_symbols if isinstance(s, sp.Symbol)}
    return _Latex({"symbol_names": names, "order": order}).doprint(expr)


def latex_display(expr) -> str:
    """LaTeX of a displayed ``expr``: one wider than :data:`WIDTH` as aligned rows."""
    expr = sp.sympify(expr)
    lines = latex_lines(expr) if not isinstance(expr, sp.MatrixBase) else [latex(expr)]
    if len(lines) == 1:
        return lines[0]
    return "\\begin{aligned}\n& " + " \\\\\n& \\quad ".join(lines) + "\n\\end{aligned}"


# --- width and line breaks ----------------------------------------------------------------------
WIDTH = 36.0  # em of the widest typeset row (the page's formula column is about 52 em at 1400 px)
_FUNC_W = 1.6  # em of a function name with its brackets


def width(expr) -> float:
    """Estimated width in em of ``expr`` as typeset (a fraction as wide as its wider part;
    within 0.8 to 1.4 times the width Chromium lays out, measured on the paper's terms)."""
    if isinstance(expr, sp.MatrixBase):
        return sum(max(width(expr[i, j]) for i in range(expr.rows)) + 1.0 for j in range(expr.cols)) + 1.0
    return _width(sp.sympify(expr))


def _is_denominator(a) -> bool:
    return isinstance(a, sp.Pow) and a.exp.is_negative and a.base.is_commutative


@lru_cache(maxsize=65536)
def _width(expr) -> float:
    if isinstance(expr, sp.Symbol):
        return 0.65 + 0.45 * len(parts(expr.name)[2])
    if isinstance(expr, sp.Number):
        return 0.55 * len(str(expr))
    if isinstance(expr, sp.Add):
        return sum(_width(a) for a in expr.args) + 1.6 * (len(expr.args) - 1)
    if isinstance(expr, sp.Mul):
        den = [a.base ** -a.exp for a in expr.args if _is_denominator(a)]
        num = [a for a in expr.args if not _is_denominator(a)]
        if den:
            return max(_product(num), _product(den)) + 0.4
        return _product(num)
    if isinstance(expr, sp.Pow):
        if _is_denominator(expr):
            return _width(expr.base ** -expr.exp) + 0.4
        return _width(expr.base) + 0.7 * _width(expr.exp) + (1.0 if isinstance(expr.base, sp.Add) else 0)
    if isinstance(expr, sp.Function):
        return _FUNC_W + 0.5 * len(type(expr).__name__) + sum(_width(a) + 0.5 for a in expr.args)
    return sum(_width(a) for a in expr.args) + 1.0 if expr.args else 0.6 * len(str(expr))


def _product(factors: list) -> float:
    return sum(_width(a) + (1.0 if isinstance(a, sp.Add) else 0.2) for a in factors) if factors else 0.55


Row = tuple[str, float]  # a typeset row and its estimated width in em


class _Lines:
    """Line breaking of one expression for one output (MathML or LaTeX): :meth:`lines` gives the
    rows whose concatenation reads as the expression, each at most ``limit`` em wide where the
    expression has a place to break (between the terms of a sum, between factors, inside the
    brackets of a product, a power or a function); an unbreakable piece is a row of its own."""

    def __init__(self, body, op, wrap, name, times: str, limit: float):
        self.body, self.op, self.wrap, self.name, self.times, self.limit = body, op, wrap, name, times, limit

    def lines(self, expr) -> list[str]:
        return [text for text, _ in self._rows(expr)]

    def _rows(self, expr) -> list[Row]:
        w = width(expr)
        if w <= self.limit or not expr.args:
            return [(self.body(expr), w)]
        if isinstance(expr, sp.Add):
            return self._join([(None if k == 0 else ("-" if t.could_extract_minus_sign() else "+"),
                                -t if k and t.could_extract_minus_sign() else t)
                               for k, t in enumerate(_MathML({})._as_ordered_terms(expr))])
        if isinstance(expr, sp.Mul):
            if expr.could_extract_minus_sign():
                (first, fw), *rest = self._rows(-expr)
                return [(self.op("-") + first, fw + 1.0), *rest]
            num, den = expr.as_numer_denom()
            factors = ([1 / den] if den != 1 else []) + list(sp.Mul.make_args(num))
            return self._join([(None if k == 0 else self.times, f) for k, f in enumerate(factors)], bracket=True)
        if isinstance(expr, sp.Pow) and not (expr.exp.is_negative and expr.base.is_commutative):
            if isinstance(expr.base, sp.Function) and len(expr.base.args) == 1:
                return self._bracketed(self._rows(expr.base.args[0]), name=self.name(expr.base),
                                       sup=self.body(expr.exp))
            if isinstance(expr.base, sp.Add):
                return self._bracketed(self._rows(expr.base), sup=self.body(expr.exp))
        if isinstance(expr, sp.Function) and len(expr.args) == 1:
            return self._bracketed(self._rows(expr.args[0]), name=self.name(expr))
        return [(self.body(expr), w)]

    def _bracketed(self, inner: list[Row], name: str | None = None, sup: str | None = None) -> list[Row]:
        (first, fw), (last, lw) = inner[0], inner[-1]
        opened = (self.wrap("open", name) + first, fw + (3.0 if name else 0.6))
        if len(inner) == 1:
            return [(opened[0] + self.wrap("close", sup), opened[1] + 1.2)]
        return [opened, *inner[1:-1], (last + self.wrap("close", sup), lw + 1.2)]

    def _join(self, pieces: list[tuple[str | None, object]], bracket: bool = False) -> list[Row]:
        out: list[Row] = []
        for op, piece in pieces:
            w = width(piece) + (1.6 if op else 0)
            bracketed = bracket and isinstance(piece, sp.Add)
            if w > self.limit:
                sub = self._bracketed(self._rows(piece)) if bracketed else self._rows(piece)
            else:
                sub = self._bracketed([(self.body(piece), w)]) if bracketed else [(self.body(piece), w)]
            lead = self.op(op) if op and op != self.times else (op or "")
            (first, fw), rest = sub[0], sub[1:]
            if out and out[-1][1] + fw + (1.6 if op else 0) <= self.limit:
                out[-1] = (out[-1][0] + lead + first, out[-1][1] + fw + (1.6 if op else 0))
            else:
                out.append((lead + first, fw + (1.6 if op else 0) + (2.0 if out else 0)))  # + the indent
            out += rest
        return out


def _mathml_wrap(kind: str, extra: str | None) -> str:
    if kind == "open":
        return (f"<mrow>{extra}</mrow>" if extra else "") + "<mo>(</mo>"
    return f"<msup><mo>)</mo>{extra}</msup>" if extra else "<mo>)</mo>"


def _latex_wrap(kind: str, extra: str | None) -> str:
    if kind == "open":
        return (extra or "") + r"\Bigl("  # not \left( ... \right): the pair may span rows
    return r"\Bigr)" + (f"^{{{extra}}}" if extra else "")


def _mathml_name(f) -> str:
    name = type(f).__name__
    return mathml_body(sp.Symbol(name)) if _is_named(f) else f"<mi>{name}</mi>"


def _latex_name_of(f) -> str:
    name = type(f).__name__
    if _is_named(f):
        return _latex_name(sp.Symbol(name))
    return "\\" + name if name in ("sin", "cos", "tan", "exp", "log") else rf"\operatorname{{{name}}}"


def mathml_lines(expr, limit: float = WIDTH) -> list[str]:
    """The MathML rows of a displayed ``expr`` (:class:`_Lines`)."""
    return _Lines(mathml_body, lambda o: f"<mo>{'&#8722;' if o == '-' else o}</mo>", _mathml_wrap, _mathml_name,
                  "<mo>&#8290;</mo>", limit).lines(sp.sympify(expr))


def latex_lines(expr, limit: float = WIDTH) -> list[str]:
    """The LaTeX rows of a displayed ``expr`` (:class:`_Lines`)."""
    return _Lines(latex, lambda o: f" {o} ", _latex_wrap, _latex_name_of, " ", limit).lines(sp.sympify(expr))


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
    """Whether ``expr`` is a matrix given entry by entry (:func:`entries`): more than
    :data:`FULL_ENTRIES` entries, :data:`LIST_OPS` operations or :data:`WIDTH` em."""
    return isinstance(expr, sp.MatrixBase) and len(expr) > 1 and (
        len(expr) > FULL_ENTRIES or ops(expr) > LIST_OPS or width(expr) > WIDTH)


def entries(M: sp.Matrix) -> tuple[list[tuple[str, sp.Expr]], str]:
    """The non-zero entries ('[i,j]' 1-based, value) of ``M`` and a note on what is left out."""
    sym = M.rows == M.cols and (M - M.T).is_zero_matrix
    out = [(f"[{i + 1},{j + 1}]", M[i, j]) for i in range(M.rows) for j in range(M.cols)
           if M[i, j] != 0 and not (sym and j < i)]
    zeros = sum(1 for e in M if e == 0)
    note = f"{M.rows}x{M.cols}: the {len(out)} non-zero entries" + (" on and above the diagonal "
                                                                    "(symmetric)" if sym else "")
    return out, note + (f"; {zeros} entries are 0" if zeros else "")
