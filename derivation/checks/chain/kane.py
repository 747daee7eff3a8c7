"""A second derivation route for any chain: Kane's method (sympy.physics.mechanics).

The chain is rebuilt here from its description alone (the robots' and links' parameters),
not from ``ChainModel.points`` or the Lagrange route:

* frames A_i (robot i, heading theta_i) in the ground frame G;
* generalized speeds u_f, u_l = forward and lateral speed of P_N in A_N, w_N..w_1 = the
  heading rates; independent [u_f, w_1] = eta = [v_N, omega_1], dependent [u_l, w_N..w_2];
* points: P_N = (x, y); H_i = P_{i+1} + d_i A_{i+1}.x; P_i = H_i + e_i A_i.x;
  C_i = P_i + a_i A_i.x; link i's centre L_i = P_{i+1} + d_i/2 A_{i+1}.x; wheels
  W_ir = P_i - b_i A_i.y, W_il = P_i + b_i A_i.y;
* nonholonomic constraints: no lateral slip at every P_i (v_Pi . A_i.y = 0);
* rigid bodies: robot i (m_i at C_i, I_mi about C_i), a massive link (its mass at L_i, its
  inertia about L_i, turning with A_{i+1});
* loads: at each wheel contact the traction force tau_j / r_i along A_i.x, less the viscous
  friction c_j phi_j' / r_i, phi_j' = (v_Wj . A_i.x) / r_i (massless wheels, no slip).

Kane's equations (mass matrix with the differentiated constraints, forcing) are lambdified
without any simplification and solved numerically.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import sympy as sp
import sympy.physics.mechanics as me

from ...description.chain import ChainModel
from .points import Numeric


def _sym(p):
    return sp.S.Zero if p is None else p.symbol


def kane_equations(model: ChainModel) -> dict:
    """Kane's mass matrix and forcing of ``model`` in plain symbols (q, u, tau, p)."""
    N = model.n_robots
    rb, lk = model.robots, model.links
    xs, ys = me.dynamicsymbols("x y")
    th = {i: me.dynamicsymbols(f"theta{i}") for i in range(1, N + 1)}
    u_f, u_l = me.dynamicsymbols("u_f u_l")
    w = {i: me.dynamicsymbols(f"w{i}") for i in range(1, N + 1)}
    G = me.ReferenceFrame("G")
    A = {}
    for i in range(1, N + 1):
        A[i] = G.orientnew(f"A{i}", "Axis", (th[i], G.z))
        A[i].set_ang_vel(G, w[i] * G.z)
    origin = me.Point("O")
    origin.set_vel(G, 0)
    P = {N: origin.locatenew(f"P{N}", xs * G.x + ys * G.y)}
    P[N].set_vel(G, u_f * A[N].x + u_l * A[N].y)
    bodies = []
    for i in range(N - 1, 0, -1):
        link = lk[i - 1]
        H = P[i + 1].locatenew(f"H{i}", link.d.symbol * A[i + 1].x)
        H.v2pt_theory(P[i + 1], G, A[i + 1])
        P[i] = H.locatenew(f"P{i}", _sym(link.e) * A[i].x)
        P[i].v2pt_theory(H, G, A[i])
        if link.mass is not None or link.inertia is not None:
            L = P[i + 1].locatenew(f"L{i}", link.d.symbol / 2 * A[i + 1].x)
            L.v2pt_theory(P[i + 1], G, A[i + 1])
            bodies.append(me.RigidBody(f"link{i}", L, A[i + 1], _sym(link.mass),
                                       (me.inertia(A[i + 1], 0, 0, _sym(link.inertia)), L)))
    loads, phi_dot = [], []
    taus = list(model.tau)
    for i in range(1, N + 1):
        r = rb[i - 1]
        C = P[i].locatenew(f"C{i}", r.a.symbol * A[i].x)
        C.v2pt_theory(P[i], G, A[i])
        bodies.append(me.RigidBody(f"robot{i}", C, A[i], r.m.symbol, (me.inertia(A[i], 0, 0, r.Im.symbol), C)))
        for side, sign, c in (("r", -1, r.friction[0]), ("l", 1, r.friction[1])):
            W = P[i].locatenew(f"W{i}{side}", sign * r.b.symbol * A[i].y)
            W.v2pt_theory(P[i], G, A[i])
            rate = W.vel(G).dot(A[i].x) / r.r.symbol
            tau = taus[model.wheels.index(f"{i}{side}")]
            loads.append((W, (tau - _sym(c) * rate) / r.r.symbol * A[i].x))
            phi_dot.append((model.wheels.index(f"{i}{side}"), rate))
    qd = [sp.diff(v, me.dynamicsymbols._t) for v in (xs, ys)]
    kd = [u_f - (qd[0] * sp.cos(th[N]) + qd[1] * sp.sin(th[N])),
          u_l - (-qd[0] * sp.sin(th[N]) + qd[1] * sp.cos(th[N]))]
    kd += [w[i] - sp.diff(th[i], me.dynamicsymbols._t) for i in range(1, N + 1)]
    no_slip = [P[i].vel(G).dot(A[i].y) for i in range(1, N + 1)]
    u_ind, u_dep = [u_f, w[1]], [u_l, *[w[i] for i in range(N, 1, -1)]]
    km = me.KanesMethod(G, q_ind=[xs, ys, *[th[i] for i in range(N, 0, -1)]], u_ind=u_ind,
                        u_dependent=u_dep, kd_eqs=kd, velocity_constraints=no_slip)
    km.kanes_equations(bodies, loads)
    # Plain symbols: q as the model's coordinates, u as its own symbols.
    us = sp.symbols(f"ku0:{len(km.u)}", real=True)
    sub = dict(zip([xs, ys, *[th[i] for i in range(N, 0, -1)]], model.q, strict=True))
    sub |= dict(zip(km.u, us, strict=True))
    C_u = sp.Matrix(no_slip).jacobian(km.u)  # the constraints, linear in u
    phi_dot.sort(key=lambda e: e[0])
    out = {"MM": km.mass_matrix, "F": km.forcing, "C": C_u, "phi_dot": sp.Matrix([r for _, r in phi_dot])}
    out = {k: me.msubs(v, sub) for k, v in out.items()}
    left = set().union(*(v.free_symbols for v in out.values())) - set(model.q) - set(us) - set(taus) \
        - set(model.parameters) - {me.dynamicsymbols._t}
    if left or any(v.atoms(sp.Derivative) or v.atoms(sp.core.function.AppliedUndef) for v in out.values()):
        raise RuntimeError(f"Kane's equations of {model.name!r} still hold time functions {left}")
    out["u"] = sp.Matrix(us)
    return out


def kane_accelerations(model: ChainModel) -> Callable[..., np.ndarray]:
    """f(q, eta, tau, p) -> eta_dot by Kane's method, vectorised (arrays (size, n) -> (n, 2))."""
    k = kane_equations(model)
    groups = [model.q, k["u"], model.tau, model.parameters]
    fMM, fF, fC = Numeric(k["MM"], groups), Numeric(k["F"], groups), Numeric(k["C"], groups)
    n_u = k["u"].rows

    def f(q: np.ndarray, eta: np.ndarray, tau: np.ndarray, p: np.ndarray) -> np.ndarray:
        n = q.shape[1]
        u = np.zeros((n_u, n))
        u[:2] = eta  # u_ind = [u_f, w_1] = [v_N, omega_1]
        C = fC(q, u, tau, p)  # (n, N, n_u): C_ind u_ind + C_dep u_dep = 0
        u[2:] = np.linalg.solve(C[:, :, 2:], -np.einsum("nij,jn->ni", C[:, :, :2], eta)[..., None])[..., 0].T
        udot = np.linalg.solve(fMM(q, u, tau, p), fF(q, u, tau, p))[..., 0]
        return udot[:, :2]

    return f


__all__ = ["kane_equations", "kane_accelerations"]
