"""A kinematic tracking law for the look-ahead point of the front robot (issue 9, item 4).

Why.  Tracking P_N = (x, y) of an offset hitch exactly leaves the link angle as zero dynamics
with eigenvalue v_d / e on a straight line (zero_dynamics.py): unstable for the shipped
offset-hitch (e = 0.2 m) in forward motion.  This law tracks a point of robot 1 instead,

    y = P_1 + ell h(theta_1),   h(theta) = [cos theta, sin theta],   ell > 0 (a gain input),

with P_1 from the model's own points (chain.py: P_1 = H_1 + e h(theta_1), H_1 = P_2 + d h(theta_2)).

Decoupling.  ydot = A(q) eta with A = dy/dq S(q), S from constraints.py (7); in robot 1's frame

    R(theta_1)^T A = [[v_1 / v_N, d v_1 / d omega_1], [0, ell]]
                   = [[1 / cos phi, -e tan phi], [0, ell]]   (N = 2, phi = theta_1 - theta_2),

(the zero is P_1's no-slip constraint (9)), so det A = ell / cos phi: regular while |phi| < pi/2,
for every e and every speed (no v_d in it, unlike the paper's T_alpha or flat_law's D).

Static law.  With the point's reference y_d = (x_d, y_d), ydot_d = v_d h(theta_d) (22)-(23):

    eta_c = A(q)^-1 (ydot_d + kappa0 (y_d - y))   =>   e = y - y_d obeys e_dot = -kappa0 e.

eta_c_dot, exact, as the paper's (51)-(52) need it: d eta_c/dq S(q) eta + d eta_c/dref ref_dot,
with the measured eta and the rates (22)-(24) of ref = reference_symbols(2) (the paper's nine
signals; eta_c reads x_d, y_d, theta_d, v_d; eta_c_dot also omega_d, v_d_dot).

Zero dynamics (:func:`lookahead_zero_dynamics`).  With y on its path (eta = eta_c at e = 0) the
states left are psi = theta_1 - theta_d and the link angles phi_i.  On a straight line
(omega_d = 0) psi = phi = 0 is an equilibrium; for N = 2 the linearisation is lower triangular
with eigenvalues -v_d / ell (robot 1's heading) and -v_d / d (robot 2 trails:
phi_dot = -(v_d / d) sin phi at psi = 0, v_d = v_1 there): stable for forward motion.
"""

from __future__ import annotations

import time

import sympy as sp

from ..constraints.nonholonomic import kinematic_matrix
from ..description.chain import ChainModel, heading
from ..description.model import MODELS, omega_d, theta_d, v_d, x_d, y_d
from ..symbolic import bounded_simplify, simplify_relative
from .flat_reference import ref_derivative, reference_symbols, rotation

#: The law's gain inputs k = [kappa0, ell]: the error's rate (1/s) and the look-ahead distance (m).
kappa0 = sp.Symbol("kappa0", real=True)
ell = sp.Symbol("ell", positive=True)


def lookahead_point(model: ChainModel, distance: sp.Expr = ell) -> sp.Matrix:
    """y = P_1 + ell h(theta_1) from the model's points (P_1 includes the hinge offset)."""
    return model.points()["P1"] + distance * heading(model.theta[0])


def decoupling(model: ChainModel, S: sp.Matrix | None = None) -> tuple[sp.Matrix, sp.Matrix]:
    """(A, R(theta_1)^T A) with ydot = A(q) eta; the second simplified in the relative angles."""
    S = kinematic_matrix(model=model) if S is None else S
    A = lookahead_point(model).jacobian(model.q) * S
    M = simplify_relative(rotation(-model.theta[0]) * A, model)
    assert M[1, 0] == 0 and sp.simplify(M[1, 1] - ell) == 0, f"unexpected decoupling matrix {M}"
    return A, M


def derive_lookahead_law(model: ChainModel | None = None) -> dict[str, object]:
    """eta_c and eta_c_dot of the look-ahead law for ``model`` (default offset-hitch); the keys of
    flat_law.derive_flat_law where they apply, plus ``output`` (y in q, ell, p), ``A``, ``D``."""
    model = MODELS["offset-hitch"] if model is None else model
    t0 = time.perf_counter()
    S = kinematic_matrix(model=model)
    A, M = decoupling(model, S)
    det = bounded_simplify(simplify_relative(M.det(), model))
    Minv = sp.Matrix([[1 / M[0, 0], -M[0, 1] / (M[0, 0] * M[1, 1])], [0, 1 / M[1, 1]]])  # M upper triangular
    Minv = simplify_relative(Minv, model)
    y = lookahead_point(model)
    th1 = model.theta[0]
    # R(theta_1)^T (ydot_d + kappa0 (y_d - y)), ydot_d = v_d h(theta_d) (22)-(23)
    w = v_d * heading(theta_d - th1) + kappa0 * rotation(-th1) * (sp.Matrix([x_d, y_d]) - y)
    eta_c = Minv * w
    t_law = time.perf_counter() - t0
    ref = reference_symbols(2)
    qd = S * model.eta
    eta_c_dot = eta_c.jacobian(model.q) * qd + ref_derivative(eta_c, 2)
    t_dot = time.perf_counter() - t0
    gains = sp.Matrix([kappa0, ell])
    allowed = set(model.q) | set(ref) | set(gains) | set(model.parameters)
    assert eta_c.free_symbols <= allowed and y.free_symbols <= set(model.q) | {ell} | set(model.parameters)
    assert eta_c_dot.free_symbols <= allowed | set(model.eta)
    return {
        "N": model.n_robots, "xi": sp.zeros(0, 1), "gains": gains, "ref": ref, "eta_c": eta_c,
        "xi_dot": sp.zeros(0, 1), "eta_c_dot": eta_c_dot, "det": det, "order": 1, "output": y,
        "A": A, "D": M, "seconds": {"law": t_law, "eta_c_dot": t_dot - t_law, "total": time.perf_counter() - t0},
    }


def lookahead_zero_dynamics(model: ChainModel | None = None, law: dict | None = None) -> dict[str, object]:
    """The dynamics left when y follows its path exactly: states [psi, phi_1, ..., phi_{N-1}],
    psi = theta_1 - theta_d; their rates, the straight-line Jacobian and its eigenvalues."""
    model = MODELS["offset-hitch"] if model is None else model
    law = derive_lookahead_law(model) if law is None else law
    N, th = model.n_robots, model.theta
    psi = sp.Symbol("psi", real=True)
    phis = list(model.phi)
    # eta on the path: eta_c with y = y_d (zero error), in (psi, phi_i) through theta_1 = theta_d + psi
    on_path = law["eta_c"].subs(kappa0, 0)
    to_rel = {th[0]: theta_d + psi}
    for i in range(1, N):
        to_rel[th[i]] = theta_d + psi - sum(phis[:i], sp.S.Zero)
    S = kinematic_matrix(model=model)
    th_dot = [(S * on_path)[len(model.q) - 1 - i] for i in range(N)]  # theta_1_dot .. theta_N_dot
    rates = [th_dot[0] - omega_d] + [th_dot[i] - th_dot[i + 1] for i in range(N - 1)]
    rates = sp.Matrix([sp.simplify(sp.expand_trig(r.subs(to_rel))) for r in rates])
    states = sp.Matrix([psi, *phis])
    straight = {psi: 0, omega_d: 0, **{p: 0 for p in phis}}
    assert all(sp.simplify(r.subs(straight)) == 0 for r in rates), "the straight line is not an equilibrium"
    jac = rates.jacobian(states).subs(straight).applyfunc(sp.simplify)
    out = {"states": states, "rates": rates, "jacobian": jac, "eigenvalues": jac.eigenvals()}
    if N == 2:
        out["trailing"] = sp.simplify(rates[1].subs({psi: 0, omega_d: 0}))  # robot 2 on a straight line
    return out


__all__ = ["derive_lookahead_law", "lookahead_zero_dynamics", "lookahead_point", "decoupling", "kappa0", "ell"]
