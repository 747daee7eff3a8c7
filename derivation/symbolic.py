"""Small SymPy helpers shared by the derivation steps."""

from __future__ import annotations

import sympy as sp

from .model import theta1, theta2

#: The relative angle theta1 - theta2 appears everywhere; simplifying in it is much faster.
phi = sp.Symbol("phi", real=True)


def simplify_relative(expr):
    """Simplify in (phi = theta1 - theta2, theta2), then return to (theta1, theta2)."""
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(simplify_relative)
    e = sp.expand_trig(sp.sympify(expr).subs(theta1, phi + theta2))
    e = sp.simplify(e)
    return e.subs(phi, theta1 - theta2)


def is_zero(expr) -> bool:
    """True when ``expr`` (scalar or matrix) simplifies to zero identically."""
    if isinstance(expr, sp.MatrixBase):
        return all(is_zero(e) for e in expr)
    e = sp.sympify(expr)
    if e == 0:
        return True
    e = sp.expand_trig(e.subs(theta1, phi + theta2))
    return sp.simplify(e) == 0 or sp.simplify(sp.together(sp.expand(e))) == 0
