"""Nonholonomic constraints (9)-(13) and the kinematic model (7)-(8)."""

from __future__ import annotations

import sympy as sp

from .model import d, eta, omega1, points, qdot, theta1, theta2, time_derivative, v2
from .symbolic import is_zero, simplify_relative


def lateral_velocity(point: str, theta: sp.Expr) -> sp.Expr:
    """Velocity of ``point`` across the heading ``theta`` (no lateral slip: (9), (10))."""
    v = time_derivative(points()[point])
    return sp.expand_trig(v[0] * sp.sin(theta) - v[1] * sp.cos(theta))


def constraint_matrix() -> sp.Matrix:
    """A(q) with A(q) qdot = 0 (12)-(13): rows are P1's and P2's lateral velocity."""
    rows = [lateral_velocity("P1", theta1), lateral_velocity("P2", theta2)]
    return sp.Matrix([[sp.simplify(sp.diff(r, c)) for c in qdot] for r in rows])


def kinematic_matrix(A: sp.Matrix | None = None) -> sp.Matrix:
    """S(q) with qdot = S(q) eta (7)-(8), eta = [v2, omega1].

    Solves A(q) qdot = 0 with xdot = v2 cos(theta2), ydot = v2 sin(theta2) (P2 moves along
    Robot 2's axis at speed v2) and theta1dot = omega1, then reads S off as d qdot / d eta.
    """
    A = constraint_matrix() if A is None else A
    xd, yd, t2d, t1d = qdot
    known = {xd: v2 * sp.cos(theta2), yd: v2 * sp.sin(theta2), t1d: omega1}
    row = (A[0, :] * qdot)[0].subs(known)
    t2d_sol = sp.solve(row, t2d)[0]
    qd = sp.Matrix([known[xd], known[yd], t2d_sol, known[t1d]])
    return qd.jacobian(eta)


def link_point_speed() -> sp.Expr:
    """v1 = speed of P1 along Robot 1's heading, in terms of q and eta (for (1)-(2))."""
    v = time_derivative(points()["P1"]).subs(dict(zip(qdot, kinematic_matrix() * eta, strict=True)))
    return simplify_relative(v[0] * sp.cos(theta1) + v[1] * sp.sin(theta1))


def check_annihilation(A: sp.Matrix, S: sp.Matrix) -> bool:
    """(14): S^T A^T = 0 and A S = 0, symbolically."""
    return is_zero(S.T * A.T) and is_zero(A * S)


__all__ = ["constraint_matrix", "kinematic_matrix", "check_annihilation", "link_point_speed", "d"]
