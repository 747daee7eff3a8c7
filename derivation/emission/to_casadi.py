"""SymPy -> CasADi SX conversion with common-subexpression elimination.

``sympy.cse`` first shares repeated sub-trees; the walker then memoises every node, so a
sub-expression is built once in SX.  Only the operations the derivation produces are
supported; anything else raises, rather than being silently approximated.
"""

from __future__ import annotations

import casadi as ca
import sympy as sp

_UNARY = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.exp: ca.exp, sp.log: ca.log,
    sp.atan: ca.atan, sp.Abs: ca.fabs, sp.sign: ca.sign,
}


class SXBuilder:
    def __init__(self, bindings: dict[sp.Symbol, ca.SX]):
        self.memo: dict[sp.Basic, ca.SX] = dict(bindings)

    def __call__(self, e: sp.Basic) -> ca.SX:
        hit = self.memo.get(e)
        if hit is not None:
            return hit
        out = self._build(e)
        self.memo[e] = out
        return out

    def _build(self, e: sp.Basic) -> ca.SX:
        if e.is_Number:
            return ca.SX(float(e))
        if e is sp.pi:
            return ca.SX(float(sp.pi))
        if e.is_Symbol:
            raise KeyError(f"free symbol {e} has no CasADi input")
        if e.is_Add:
            return _sum(self(a) for a in e.args)
        if e.is_Mul:
            return _prod(self(a) for a in e.args)
        if e.is_Pow:
            base, ex = e.args
            b = self(base)
            if ex.is_Integer:
                n = int(ex)
                if n == -1:
                    return 1 / b
                if n == 2:
                    return b * b
                return ca.constpow(b, n)
            if ex == sp.Rational(1, 2):
                return ca.sqrt(b)
            if ex == sp.Rational(-1, 2):
                return 1 / ca.sqrt(b)
            return ca.power(b, self(ex))
        if e.func is sp.tan:
            # sin and cos of the same argument are computed together (sincos) by the C
            # compiler; tan as their quotient saves a libm call of about 500 instructions.
            x = self(e.args[0])
            return ca.sin(x) / ca.cos(x)
        if e.func in _UNARY:
            return _UNARY[e.func](self(e.args[0]))
        raise NotImplementedError(f"no CasADi translation for {e.func.__name__}: {e}")


def _sum(items):
    items = list(items)
    out = items[0]
    for it in items[1:]:
        out = out + it
    return out


def _prod(items):
    items = list(items)
    out = items[0]
    for it in items[1:]:
        out = out * it
    return out


def to_sx(outputs: list[sp.Matrix], bindings: dict[sp.Symbol, ca.SX], sympy_cse: bool = True) -> list[ca.SX]:
    """Convert matrices of SymPy expressions to SX, sharing subexpressions across all outputs.

    ``sympy_cse=False`` skips ``sympy.cse`` (the walker's memo still builds each distinct node once):
    for expressions built as shared graphs (a law's link-by-link recursion) whose trees, written
    out, grow exponentially with N; ``sympy.cse`` walks the trees (docs/choices.md)."""
    flat = [e for m in outputs for e in m]
    replacements, reduced = (sp.cse(flat, symbols=sp.numbered_symbols("cse"), optimizations=None) if sympy_cse
                             else ([], flat))
    build = SXBuilder(bindings)
    for sym, sub in replacements:
        build.memo[sym] = build(sub)
    values = [build(e) for e in reduced]
    out, i = [], 0
    for m in outputs:
        n = m.rows * m.cols
        block = values[i : i + n]
        i += n
        sx = ca.SX(m.rows, m.cols)
        for r in range(m.rows):
            for c in range(m.cols):
                sx[r, c] = block[r * m.cols + c]
        out.append(sx)
    return out
