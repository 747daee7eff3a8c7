"""Nonholonomic constraints (9)-(13) and the kinematic model (7)-(8) of any chain.

No lateral slip at every robot's axle midpoint P_i: N constraints A(q) qdot = 0 on N + 2
coordinates, so the chain has two degrees of freedom, eta = [v_N, omega_1], for every N.
"""

from __future__ import annotations

import random

import sympy as sp

from ..description.chain import ChainModel, DescriptionError
from ..description.model import NOMINAL, d
from ..symbolic import is_zero, simplify_relative


def lateral_velocity(point: str, theta: sp.Expr, model: ChainModel = NOMINAL) -> sp.Expr:
    """Velocity of ``point`` across the heading ``theta`` (no lateral slip: (9), (10))."""
    v = model.time_derivative(model.points()[point])
    return sp.expand_trig(v[0] * sp.sin(theta) - v[1] * sp.cos(theta))


def constraint_matrix(model: ChainModel = NOMINAL) -> sp.Matrix:
    """A(q) with A(q) qdot = 0 (12)-(13): row i is P_i's lateral velocity, i = 1..N."""
    rows = [lateral_velocity(f"P{i}", th, model) for i, th in enumerate(model.theta, 1)]
    return sp.Matrix([[sp.simplify(sp.diff(r, c)) for c in model.qdot] for r in rows])


def kinematic_matrix(A: sp.Matrix | None = None, model: ChainModel = NOMINAL) -> sp.Matrix:
    """S(q) with qdot = S(q) eta (7)-(8), eta = [v_N, omega_1].

    P_N moves along robot N's axis at speed v_N (xdot = v_N cos theta_N, ydot = v_N sin theta_N,
    which is P_N's constraint) and theta_1dot = omega_1; the constraints of P_1..P_{N-1} are
    linear in the other heading rates theta_2dot..theta_Ndot and are solved for them.  S is
    read off as d qdot / d eta.
    """
    A = constraint_matrix(model) if A is None else A
    N, qd, (vN, om1) = model.n_robots, model.qdot, model.eta
    thN = model.theta[-1]
    known = {qd[0]: vN * sp.cos(thN), qd[1]: vN * sp.sin(thN), qd[-1]: om1}
    unknown = list(qd[2:-1])  # theta_Ndot .. theta_2dot
    rows = [(A[i, :] * qd)[0].subs(known) for i in range(N - 1)]
    if N == 2:
        sol = {unknown[0]: sp.solve(rows[0], unknown[0])[0]}
    elif N > 2:
        found = sp.solve(rows, unknown, dict=True)
        if len(found) != 1 or set(found[0]) != set(unknown):
            raise DescriptionError(f"model {model.name!r}: the no-slip constraints do not determine the heading "
                                   "rates from eta = [v_N, omega_1]; check the links' lengths and hinge offsets")
        sol = {u: simplify_relative(found[0][u], model) for u in unknown}
    else:
        sol = {}
    full = sp.Matrix([known[qd[0]], known[qd[1]], *[sol[u] for u in unknown], om1])
    return full.jacobian(model.eta)


def heading_rate_determinant(A: sp.Matrix, model: ChainModel) -> sp.Expr:
    """det of the no-slip constraints of P_1..P_{N-1} as equations in theta_Ndot..theta_2dot, in the
    relative angles: S(q) exists exactly where it is not 0 (1 for a single robot).  With every hinge
    on an axle it is proportional to prod_i d_i cos(theta_i - theta_{i+1}), so it vanishes only on the
    edge of |theta_i - theta_{i+1}| < pi/2; a hinge offset moves part of that singular set inside
    (N = 3: d1 cos phi1 cos phi2 + e2 sin phi1 sin phi2 = 0), where the chain's kinematics break."""
    N = model.n_robots
    if N < 2:
        return sp.S.One
    return model.relative(A[:N - 1, 2:N + 1].det(method="berkowitz"))


def link_point_speed(model: ChainModel = NOMINAL) -> sp.Expr:
    """v1 = speed of P1 along Robot 1's heading, in terms of q and eta (for (1)-(2))."""
    v = model.time_derivative(model.points()["P1"]).subs(
        dict(zip(model.qdot, kinematic_matrix(model=model) * model.eta, strict=True)))
    th1 = model.theta[0]
    return simplify_relative(v[0] * sp.cos(th1) + v[1] * sp.sin(th1), model)


def check_annihilation(A: sp.Matrix, S: sp.Matrix, model: ChainModel = NOMINAL) -> bool:
    """(14): S^T A^T = 0 and A S = 0; symbolically for short chains, else at random points."""
    if model.n_robots <= 2:
        return is_zero(S.T * A.T, model) and is_zero(A * S, model)
    return numerically_zero(A * S, model)


def check_degrees_of_freedom(A: sp.Matrix, S: sp.Matrix, model: ChainModel) -> None:
    """rank A = N and rank S = 2 at the straight configuration (every heading equal, default
    parameters: where a run starts) and at random admissible ones: two degrees of freedom."""
    straight = {s: 0.0 for s in model.q} | {p.symbol: float(p.default) for p in model.declarations}
    for subs in (straight, *_random_points(model, 8)):
        a, s = A.subs(subs).evalf(), S.subs(subs).evalf()
        if a.rank(iszerofunc=lambda v: abs(v) < 1e-10) != model.n_robots or s.rank(
                iszerofunc=lambda v: abs(v) < 1e-10) != 2:
            at = "the straight configuration with the default parameters" if subs is straight else str(subs)
            raise DescriptionError(f"model {model.name!r}: the chain does not have two degrees of freedom at "
                                   f"{at}; check the links' lengths d and hinge offsets e")


def _random_points(model: ChainModel, n: int, seed: int = 20170627):
    rng = random.Random(seed)
    for _ in range(n):
        subs = {s: rng.uniform(-1, 1) for s in model.q}
        th = model.theta
        for i in range(len(th) - 2, -1, -1):  # admissible: |theta_i - theta_{i+1}| < pi/2
            subs[th[i]] = subs[th[i + 1]] + rng.uniform(-1.2, 1.2)
        subs.update({p.symbol: p.default * rng.uniform(0.5, 1.5) if p.default else rng.uniform(0.1, 1)
                     for p in model.declarations})
        yield subs


def numerically_zero(expr: sp.Matrix, model: ChainModel, tol: float = 1e-9) -> bool:
    return all(abs(complex(v)) < tol for subs in _random_points(model, 8) for v in expr.subs(subs).evalf())


__all__ = ["constraint_matrix", "kinematic_matrix", "heading_rate_determinant", "check_annihilation",
           "link_point_speed", "d"]
