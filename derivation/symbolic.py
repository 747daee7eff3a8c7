"""Small SymPy helpers shared by the derivation steps.

The headings enter every quantity through the relative angles phi_i = theta_i - theta_{i+1}
(the chain is invariant under a rotation of the plane); simplifying in them is much faster.
Simplification is bounded: an expression larger than ``SIMPLIFY_OPS`` operations is left as it
is (CasADi's common-subexpression elimination shares its repeated parts at emission), so that
``sp.simplify`` can never run away on a long chain.
"""

from __future__ import annotations

import sympy as sp

from .description.model import NOMINAL, theta1, theta2

#: The relative angle theta1 - theta2 of the paper's chain.
phi = sp.Symbol("phi", real=True)

#: Largest expression (``sp.count_ops``) handed to ``sp.simplify``; measured in docs/choices.md.
SIMPLIFY_OPS = 200


def bounded_simplify(e: sp.Expr) -> sp.Expr:
    """``sp.simplify(e)`` when ``e`` has at most SIMPLIFY_OPS operations, else ``e`` unchanged."""
    return sp.simplify(e) if sp.count_ops(e) <= SIMPLIFY_OPS else e


def simplify_relative(expr, model=NOMINAL):
    """Simplify in (phi_i, theta_N), then return to the headings; bounded by SIMPLIFY_OPS."""
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(lambda e: simplify_relative(e, model))
    return model.absolute(bounded_simplify(sp.expand_trig(model.relative(sp.sympify(expr)))))


def is_zero(expr, model=NOMINAL) -> bool:
    """True when ``expr`` (scalar or matrix) simplifies to zero identically."""
    if isinstance(expr, sp.MatrixBase):
        return all(is_zero(e, model) for e in expr)
    e = sp.sympify(expr)
    if e == 0:
        return True
    e = sp.expand_trig(model.relative(e))
    return sp.simplify(e) == 0 or sp.simplify(sp.together(sp.expand(e))) == 0


__all__ = ["phi", "bounded_simplify", "simplify_relative", "is_zero", "theta1", "theta2"]
