"""Line breaks of a displayed expression: Chromium does not break MathML lines, so an expression
wider than :data:`WIDTH` em (:func:`width`, an estimate) is broken here into left-aligned rows
(:class:`_Lines`), for MathML (:func:`mathml_lines`) and LaTeX (:func:`latex_lines`) alike.
"""

from __future__ import annotations

from functools import lru_cache

import sympy as sp

from .names import is_named, latex_name, parts
from .printers import latex, mathml_body, ordered_terms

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
                               for k, t in enumerate(ordered_terms(expr))])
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
    return mathml_body(sp.Symbol(name)) if is_named(f) else f"<mi>{name}</mi>"


def _latex_name_of(f) -> str:
    name = type(f).__name__
    if is_named(f):
        return latex_name(sp.Symbol(name))
    return "\\" + name if name in ("sin", "cos", "tan", "exp", "log") else rf"\operatorname{{{name}}}"


def mathml_lines(expr, limit: float = WIDTH) -> list[str]:
    """The MathML rows of a displayed ``expr`` (:class:`_Lines`)."""
    return _Lines(mathml_body, lambda o: f"<mo>{'&#8722;' if o == '-' else o}</mo>", _mathml_wrap, _mathml_name,
                  "<mo>&#8290;</mo>", limit).lines(sp.sympify(expr))


def latex_lines(expr, limit: float = WIDTH) -> list[str]:
    """The LaTeX rows of a displayed ``expr`` (:class:`_Lines`)."""
    return _Lines(latex, lambda o: f" {o} ", _latex_wrap, _latex_name_of, " ", limit).lines(sp.sympify(expr))
