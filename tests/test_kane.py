"""A second derivation route: Kane's method (sympy.physics.mechanics) against the Lagrange one.

The model is rebuilt here from the description of Fig. 1 only:

* frames A2 (Robot 2, heading theta2) and A1 (Robot 1, heading theta1) in the ground frame N;
* generalized speeds u1 = forward speed of P2 along A2.x (= v2), u2 = lateral speed of P2
  along A2.y, u3 = theta2', u4 = theta1' (= omega1);
* nonholonomic constraints: no lateral slip at P2 (u2 = 0) and at P1 (v_P1 . A1.y = 0), which
  make u2, u3 dependent; the independent speeds [u1, u4] are exactly eta = [v2, omega1];
* rigid bodies: mass m_i at C_i = P_i + a_i A_i.x, central inertia I_mi about the vertical;
  the link P2-P1 (length d, fixed to Robot 2) is massless, the hinge at P1 passive;
* loads: the traction force tau_j / r_i along A_i.x at each wheel contact point
  W_ir = P_i - b_i A_i.y, W_il = P_i + b_i A_i.y (massless wheels rolling without slip), and
  for the friction model the viscous wheel torque -c_i phi_j' as the force -c_i phi_j' / r_i
  along A_i.x at the same point, phi_j' = (v_Wj . A_i.x) / r_i.

Kane's equations are evaluated numerically (lambdify, no symbolic simplification) and the
accelerations [v2', omega1'] compared with M1bar^{-1} rhs from ``derive`` (SymPy) and with the
generated CasADi ``eta_dot``.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
import sympy.physics.mechanics as me
from conftest import random_parameters

from linkedftc.derivation.description.model import eta as ETA
from linkedftc.derivation.description.model import q as Q
from linkedftc.derivation.description.model import tau as TAU
from linkedftc.model.generated import load_model

N_STATES = 25
RTOL = 1e-10
WHEEL_NAMES = ("1r", "1l", "2r", "2l")


def random_state(rng: np.random.Generator):
    th2 = rng.uniform(-np.pi, np.pi)
    qv = np.array([rng.normal(), rng.normal(), th2, th2 + rng.uniform(-1.2, 1.2)])
    return qv, rng.normal(0.0, 1.5, 2), rng.normal(0.0, 5.0, 4)


@pytest.fixture(scope="module")
def kane():
    """Kane's equations of the linked robots with wheel friction (c = 0 gives the nominal model).

    Returns f(q, u, tau, p13) -> (MM, F) with MM udot = F, udot = [u1', u4', u2', u3'].
    """
    t = me.dynamicsymbols._t
    x, y, th2, th1 = me.dynamicsymbols("x y theta2 theta1")
    u1, u2, u3, u4 = me.dynamicsymbols("u1:5")
    a1, a2, b1, b2, r1, r2, m1, m2, I1, I2, d, c1, c2 = sp.symbols(
        "a1 a2 b1 b2 r1 r2 m1 m2 Im1 Im2 d c1 c2", positive=True
    )
    taus = sp.symbols("t_1r t_1l t_2r t_2l", real=True)

    N = me.ReferenceFrame("N")
    A2 = N.orientnew("A2", "Axis", (th2, N.z))
    A1 = N.orientnew("A1", "Axis", (th1, N.z))
    A2.set_ang_vel(N, u3 * N.z)
    A1.set_ang_vel(N, u4 * N.z)

    origin = me.Point("O")
    origin.set_vel(N, 0)
    P2 = origin.locatenew("P2", x * N.x + y * N.y)
    P2.set_vel(N, u1 * A2.x + u2 * A2.y)
    P1 = P2.locatenew("P1", d * A2.x)
    P1.v2pt_theory(P2, N, A2)
    C2 = P2.locatenew("C2", a2 * A2.x)
    C2.v2pt_theory(P2, N, A2)
    C1 = P1.locatenew("C1", a1 * A1.x)
    C1.v2pt_theory(P1, N, A1)
    wheels = []  # (contact point, robot frame, radius, friction coefficient)
    for side, sign in (("r", -1), ("l", 1)):
        W = P1.locatenew(f"W1{side}", sign * b1 * A1.y)
        W.v2pt_theory(P1, N, A1)
        wheels.append((f"1{side}", W, A1, r1, c1))
    for side, sign in (("r", -1), ("l", 1)):
        W = P2.locatenew(f"W2{side}", sign * b2 * A2.y)
        W.v2pt_theory(P2, N, A2)
        wheels.append((f"2{side}", W, A2, r2, c2))
    wheels.sort(key=lambda w: WHEEL_NAMES.index(w[0]))

    body1 = me.RigidBody("Robot1", C1, A1, m1, (me.inertia(A1, 0, 0, I1), C1))
    body2 = me.RigidBody("Robot2", C2, A2, m2, (me.inertia(A2, 0, 0, I2), C2))

    xd, yd, th2d, th1d = (sp.diff(v, t) for v in (x, y, th2, th1))
    kd = [
        u1 - (xd * sp.cos(th2) + yd * sp.sin(th2)),
        u2 - (-xd * sp.sin(th2) + yd * sp.cos(th2)),
        u3 - th2d,
        u4 - th1d,
    ]
    no_slip = [P2.vel(N).dot(A2.y), P1.vel(N).dot(A1.y)]
    loads = []
    for j, (_, W, frame, r, c) in enumerate(wheels):
        phi_dot = W.vel(N).dot(frame.x) / r
        loads.append((W, (taus[j] - c * phi_dot) / r * frame.x))

    km = me.KanesMethod(
        N, q_ind=[x, y, th2, th1], u_ind=[u1, u4], u_dependent=[u2, u3], kd_eqs=kd,
        velocity_constraints=no_slip,
    )
    km.kanes_equations([body1, body2], loads)
    assert list(km.u) == [u1, u4, u2, u3], f"unexpected speed order {km.u}"

    qs = sp.symbols("kq0:4", real=True)
    us = sp.symbols("ku0:4", real=True)  # u1, u2, u3, u4
    sub = dict(zip([x, y, th2, th1], qs, strict=True)) | dict(zip([u1, u2, u3, u4], us, strict=True))
    MM = me.msubs(km.mass_matrix, sub)
    F = me.msubs(km.forcing, sub)
    assert not (MM.free_symbols | F.free_symbols) - set(qs) - set(us) - set(taus) - {
        a1, a2, b1, b2, r1, r2, m1, m2, I1, I2, d, c1, c2
    }, "Kane's equations still contain time functions"
    params = (a1, a2, b1, b2, r1, r2, m1, m2, I1, I2, d, c1, c2)
    args = [qs, us, taus, params]
    fMM = sp.lambdify(args, MM, "numpy")
    fF = sp.lambdify(args, F, "numpy")
    phis = [me.msubs(W.vel(N).dot(frame.x) / r, sub) for _, W, frame, r, _ in wheels]
    fphi = sp.lambdify(args, phis, "numpy")
    return {"MM": fMM, "F": fF, "phi_dot": fphi}


def kane_speeds(qv, ev, p13):
    """All four generalized speeds from eta, with both no-slip constraints satisfied."""
    phi = qv[3] - qv[2]
    return np.array([ev[0], 0.0, ev[0] * np.tan(phi) / p13[10], ev[1]])


def kane_accel(kane, qv, ev, tv, p13):
    """[u1', u4', u2', u3'] from Kane's equations."""
    u = kane_speeds(qv, ev, p13)
    MM = np.asarray(kane["MM"](qv, u, tv, p13), float)
    F = np.asarray(kane["F"](qv, u, tv, p13), float).ravel()
    return np.linalg.solve(MM, F)


def rel_err(a, b) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(np.linalg.norm(b), 1e-300))


def sympy_eta_dot(dv):
    args = [list(Q), list(ETA), list(TAU), list(dv.variant.parameters)]
    fM1 = sp.lambdify(args, dv["M1bar"], "numpy")
    frhs = sp.lambdify(args, dv["rhs"], "numpy")
    return lambda qv, ev, tv, p: np.linalg.solve(
        np.asarray(fM1(qv, ev, tv, p), float), np.asarray(frhs(qv, ev, tv, p), float).ravel()
    )


def _compare(kane, dv, model: str, rng) -> dict[str, float]:
    friction = model == "friction"
    sym = sympy_eta_dot(dv)
    gen = load_model(model)["eta_dot"]
    worst = {"sympy": 0.0, "casadi": 0.0, "constraint": 0.0}
    for _ in range(N_STATES):
        p = random_parameters(rng, model)
        p13 = p if friction else np.concatenate([p, [0.0, 0.0]])
        qv, ev, tv = random_state(rng)
        ud = kane_accel(kane, qv, ev, tv, p13)
        k = ud[:2]  # [v2', omega1']
        s = sym(qv, ev, tv, p)
        g = np.asarray(gen(qv, ev, tv, p), float).ravel()
        es, eg = rel_err(s, k), rel_err(g, k)
        where = f"({model}) at q={qv}, eta={ev}, tau={tv}, p={p}"
        assert es <= RTOL, f"Kane {k} vs SymPy M1bar^-1 rhs {s}: rel err {es:.3g} {where}"
        assert eg <= RTOL, f"Kane {k} vs generated eta_dot {g}: rel err {eg:.3g} {where}"
        # The dependent accelerations obey the differentiated constraints:
        # u2' = 0 and theta2'' = d/dt (v2 tan(phi) / d).
        phi, dd = qv[3] - qv[2], p[10]
        th2dot = ev[0] * np.tan(phi) / dd
        th2ddot = (k[0] * np.tan(phi) + ev[0] * (ev[1] - th2dot) / np.cos(phi) ** 2) / dd
        ec = abs(ud[2]) + abs(ud[3] - th2ddot) / max(abs(th2ddot), 1.0)
        assert ec <= RTOL, f"Kane's dependent accelerations {ud[2:]} break the constraints {where}"
        worst = {"sympy": max(worst["sympy"], es), "casadi": max(worst["casadi"], eg),
                 "constraint": max(worst["constraint"], ec)}
    return worst


def test_kane_matches_lagrange_nominal(kane, nominal, rng):
    worst = _compare(kane, nominal, "nominal", rng)
    print(f"nominal: max rel err Kane vs SymPy {worst['sympy']:.2e}, vs CasADi {worst['casadi']:.2e}")


def test_kane_matches_lagrange_friction(kane, friction, rng):
    worst = _compare(kane, friction, "friction", rng)
    print(f"friction: max rel err Kane vs SymPy {worst['sympy']:.2e}, vs CasADi {worst['casadi']:.2e}")


def test_kane_wheel_speeds_match(kane, nominal, rng):
    """The contact-point wheel speeds of the Kane model equal the derivation's wheel_speed."""
    fws = sp.lambdify([list(Q), list(ETA), list(nominal.variant.parameters)], nominal["wheel_speed"], "numpy")
    gws = load_model("nominal")["wheel_speed"]
    for _ in range(N_STATES):
        p = random_parameters(rng)
        p13 = np.concatenate([p, [0.0, 0.0]])
        qv, ev, tv = random_state(rng)
        k = np.asarray(kane["phi_dot"](qv, kane_speeds(qv, ev, p13), tv, p13), float).ravel()
        s = np.asarray(fws(qv, ev, p), float).ravel()
        g = np.asarray(gws(qv, ev, p), float).ravel()
        assert rel_err(s, k) <= RTOL and rel_err(g, k) <= RTOL, (
            f"wheel speeds: Kane {k}, SymPy {s}, CasADi {g} at q={qv}, eta={ev}, p={p}"
        )


def test_kane_no_torque_no_motion_is_equilibrium(kane, rng):
    """Sanity of the Kane model itself: at rest with tau = 0 nothing accelerates."""
    p13 = random_parameters(rng, "friction")
    qv, _, _ = random_state(rng)
    ud = kane_accel(kane, qv, np.zeros(2), np.zeros(4), p13)
    assert np.max(np.abs(ud)) < 1e-14, f"accelerations at rest: {ud}"
