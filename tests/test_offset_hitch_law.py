"""The offset hitch (issue 9, item 4): the zero dynamics of tracking P_2 exactly
(derivation/laws/zero_dynamics.py) and the look-ahead law of the front robot (derivation/laws/lookahead_law.py):
its decoupling matrix, exact error dynamics, exact eta_c_dot, its own zero dynamics and a
kinematic closed loop qdot = S(q) eta_c (S from constraints.py) along the paper's figure eight."""

from __future__ import annotations

import functools
import math
import random

import numpy as np
import sympy as sp

from linkedftc.derivation.constraints.nonholonomic import kinematic_matrix
from linkedftc.derivation.description import model as mdl
from linkedftc.derivation.laws.flat_reference import reference_rates, unicycle_signals
from linkedftc.derivation.laws.lookahead_law import derive_lookahead_law, ell, kappa0
from linkedftc.derivation.laws.trailer_dynamics import trailer_zero_dynamics
from linkedftc.derivation.laws.zero_dynamics import tracking_zero_dynamics

HITCH = mdl.MODELS["offset-hitch"]
E, D = (lk.symbol for lk in (HITCH.links[0].e, HITCH.links[0].d))
PHI = HITCH.phi[0]
GAINS = [1.0, 0.5]  # kappa0 (1/s), ell (m)
TS = sp.Symbol("t", real=True)


@functools.cache
def law() -> dict:
    return derive_lookahead_law(HITCH)


def _lam(args, expr):
    return sp.lambdify(args, expr.tolist() if isinstance(expr, sp.MatrixBase) else expr, "math", cse=True)


@functools.cache
def numeric():
    """eta_c(q, xi, ref, k, p), eta_c_dot(q, eta, xi, ref, k, p), output(q, k, p), S(q, p): the
    signatures the law is emitted with."""
    L, m = law(), HITCH
    q, xi, ref, k, p = list(m.q), list(L["xi"]), list(L["ref"]), list(L["gains"]), list(m.parameters)
    return (_lam([q, xi, ref, k, p], L["eta_c"]), _lam([q, list(m.eta), xi, ref, k, p], L["eta_c_dot"]),
            _lam([q, k, p], L["output"]), _lam([q, p], kinematic_matrix(model=m)))


def _vec(x) -> np.ndarray:
    return np.array(x, dtype=float).ravel()


def _random_points(n: int, seed: int = 94):
    """(q, ref, eta, k, p) with |phi| < 1.2, positive gains, parameters around their defaults."""
    rng = random.Random(seed)
    for _ in range(n):
        th2 = rng.uniform(-3, 3)
        q = [rng.uniform(-5, 5), rng.uniform(-5, 5), th2, th2 + rng.uniform(-1.2, 1.2)]
        ref = [rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-3, 3), *[rng.uniform(-2, 2) for _ in range(6)]]
        p = [s.default * rng.uniform(0.5, 1.5) for s in HITCH.declarations]
        yield q, ref, [rng.uniform(-2, 2), rng.uniform(-2, 2)], [rng.uniform(0.2, 3), rng.uniform(0.2, 2)], p


def _is_trig_polynomial_zero(expr: sp.Expr, angles) -> bool:
    """Exact: sin, cos of each angle as s, c (tan = s / c), the numerator reduced modulo c^2 + s^2 = 1."""
    s, c = sp.symbols(f"s:{len(angles)}", real=True), sp.symbols(f"c:{len(angles)}", real=True)
    e = sp.expand_trig(expr.replace(sp.tan, lambda u: sp.sin(u) / sp.cos(u)))
    e = e.subs({sp.sin(a): si for a, si in zip(angles, s, strict=True)})
    e = e.subs({sp.cos(a): ci for a, ci in zip(angles, c, strict=True)})
    assert not e.has(sp.sin, sp.cos, sp.tan), "an angle outside the list"
    num = sp.expand(sp.numer(sp.together(e)))
    for si, ci in zip(s, c, strict=True):
        num = sp.rem(num, ci**2 + si**2 - 1, ci)
    return sp.expand(num) == 0


# --- the zero dynamics of tracking P_2 ----------------------------------------------------
@functools.cache
def tracking(name: str = "offset-hitch"):
    return tracking_zero_dynamics(mdl.MODELS[name])


def test_tracking_p2_leaves_phi_with_eigenvalue_v_d_over_e_unstable_forward_for_e_positive():
    zd = tracking()
    f = (mdl.v_d * sp.sin(PHI) - D * mdl.omega_d * sp.cos(PHI)) / E - mdl.omega_d
    assert sp.simplify(zd.phi_dot - f) == 0
    assert sp.simplify(zd.eigenvalue - mdl.v_d / E) == 0
    for v, e in ((1.0, 0.2), (-1.0, 0.2), (1.0, -0.2), (-1.0, -0.2)):
        assert math.copysign(1.0, float(zd.eigenvalue.subs({mdl.v_d: v, E: e}))) == math.copysign(1.0, v / e)
    assert "e > 0 (hinge behind robot 1's axle) it is unstable for forward motion" in zd.conclusion
    assert "stable backward" in zd.conclusion


def test_on_a_circle_the_equilibrium_that_continues_the_straight_line_has_the_sign_of_v_d_over_e():
    zd = tracking()
    r = sp.sqrt(mdl.v_d**2 + (D**2 - E**2) * mdl.omega_d**2)
    assert sorted(sp.sstr(c.eigenvalue) for c in zd.circle) == sorted(sp.sstr(s * r / E) for s in (1, -1))
    f = sp.lambdify([PHI, mdl.v_d, mdl.omega_d, D, E], zd.phi_dot)
    for v in (1.5, -1.5):
        near = [c for c in zd.circle if c.limit[int(math.copysign(1, v))] == 0]
        assert len(near) == 1
        subs = {mdl.v_d: v, mdl.omega_d: 0.2, D: 1.7, E: 0.2}
        phi0, lam = float(near[0].phi.subs(subs)), float(near[0].eigenvalue.subs(subs))
        h = 1e-6
        assert abs(f(phi0, *subs.values())) < 1e-12 and abs(phi0) < math.pi / 2
        assert abs((f(phi0 + h, *subs.values()) - f(phi0 - h, *subs.values())) / (2 * h) - lam) < 1e-6
        assert math.copysign(1.0, lam) == math.copysign(1.0, v)  # e > 0: unstable forward, stable backward


def test_with_the_hinge_on_the_axle_phi_is_algebraic_and_there_are_no_zero_dynamics():
    zd = tracking("nominal")
    assert zd.phi_dot is None and zd.eigenvalue is None
    assert sp.simplify(zd.phi_algebraic - sp.atan(mdl.d * mdl.omega_d / mdl.v_d)) == 0
    assert "no zero dynamics" in zd.conclusion


# --- the look-ahead law -------------------------------------------------------------------
def test_the_decoupling_matrix_and_its_determinant():
    L, phi = law(), HITCH.theta[0] - HITCH.theta[1]
    expected = sp.Matrix([[1 / sp.cos(phi), -E * sp.tan(phi)], [0, ell]])
    assert (L["D"] - expected).applyfunc(sp.simplify).is_zero_matrix
    assert sp.simplify(L["det"] - ell / sp.cos(phi)) == 0
    assert L["xi"].shape == (0, 1) and L["xi_dot"].shape == (0, 1) and L["order"] == 1
    assert list(L["gains"]) == [kappa0, ell] and list(L["ref"]) == list(mdl.ref)


def test_with_eta_c_the_output_error_obeys_e_dot_equal_minus_kappa0_e():
    L, m = law(), HITCH
    y, yd = L["output"], sp.Matrix([mdl.x_d, mdl.y_d])
    rates = reference_rates(2)
    e_dot = y.jacobian(m.q) * kinematic_matrix(model=m) * L["eta_c"] - yd.applyfunc(lambda s: rates[s])
    residual = e_dot + kappa0 * (y - yd)
    assert all(_is_trig_polynomial_zero(r, [*HITCH.theta, mdl.theta_d]) for r in residual)
    f = _lam([list(m.q), list(L["ref"]), list(L["gains"]), list(m.parameters)], residual)
    worst = max(np.abs(_vec(f(q, ref, k, p))).max() for q, ref, _, k, p in _random_points(20))
    assert worst < 1e-10


def test_eta_c_dot_equals_a_central_difference_of_eta_c_along_the_motion_and_the_reference():
    eta_c, eta_c_dot, _, S = numeric()
    rates = _lam([list(mdl.ref)], sp.Matrix([reference_rates(2).get(s, 0) for s in mdl.ref]))
    h = 1e-6
    for q, ref, eta, k, p in _random_points(10, seed=7):
        dq = np.array(S(q, p), dtype=float) @ eta
        dr = _vec(rates(ref))
        ec = [_vec(eta_c(list(np.add(q, s * dq)), [], list(np.add(ref, s * dr)), k, p)) for s in (h, -h)]
        central, exact = (ec[0] - ec[1]) / (2 * h), _vec(eta_c_dot(q, eta, [], ref, k, p))
        assert np.allclose(exact, central, rtol=1e-6, atol=1e-6 * max(1.0, np.abs(exact).max()))


def test_the_look_ahead_zero_dynamics_are_stable_forward_with_eigenvalues_minus_v_over_ell_and_d():
    zd = trailer_zero_dynamics(HITCH)
    assert sp.simplify(zd.front + mdl.v_d / ell) == 0 and sp.simplify(zd.links[0].straight + mdl.v_d / D) == 0
    psi, phi = zd.states
    assert sp.simplify(zd.rates[1].subs({psi: 0, mdl.omega_d: 0}) + mdl.v_d * sp.sin(phi) / D) == 0  # robot 2 trails
    lam = [float(x.subs({mdl.v_d: 1.5, ell: 0.5, D: 1.7})) for x in (zd.front, zd.links[0].straight)]
    assert all(x < 0 for x in lam) and zd.valid


# --- closed loop along the paper's figure eight -------------------------------------------
def _figure_eight_reference():
    """Section 4.1's figure eight, rotated so that theta_d(0) = 0 (as the runtime's figure_eight)."""
    rot = math.atan2(15.0, 18.0)
    xs, ys = 9 * sp.sin(0.15 * TS), 15 * sp.sin(0.075 * TS)
    f = _lam([TS], unicycle_signals(math.cos(rot) * xs + math.sin(rot) * ys,
                                    -math.sin(rot) * xs + math.cos(rot) * ys, TS, 2))
    return lambda t: list(_vec(f(t)))


def test_rk4_closed_loop_tracks_the_look_ahead_point_on_the_figure_eight_with_phi_below_pi_over_2():
    """qdot = S(q) eta_c, RK4 dt = 0.01 s for 60 s, start 0.5 m off the path (headings 10 and 5 deg)."""
    eta_c, _, output, S = numeric()
    ref, p = _figure_eight_reference(), [s.default for s in HITCH.declarations]
    q = np.array([0.0, 0.0, math.radians(10.0), math.radians(5.0)])
    q[:2] += np.array(ref(0.0)[:2]) + [0.0, 0.5] - _vec(output(list(q), GAINS, p))  # y(0) = y_d(0) + (0, 0.5)

    def qdot(t, q):
        return np.array(S(list(q), p), dtype=float) @ _vec(eta_c(list(q), [], ref(t), GAINS, p))

    dt, n = 0.01, 6000
    err, phi = np.empty(n + 1), np.empty(n + 1)
    for i in range(n + 1):
        t = i * dt
        err[i] = np.hypot(*(_vec(output(list(q), GAINS, p)) - ref(t)[:2]))
        phi[i] = q[3] - q[2]
        k1 = qdot(t, q)
        k2 = qdot(t + dt / 2, q + dt / 2 * k1)
        k3 = qdot(t + dt / 2, q + dt / 2 * k2)
        k4 = qdot(t + dt, q + dt * k3)
        q = q + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    expected = 0.5 * np.exp(-GAINS[0] * dt * np.arange(n + 1))
    assert abs(err[0] - 0.5) < 1e-12
    assert np.abs(err - expected).max() < 1e-6, "the error does not follow e_dot = -kappa0 e"
    assert err[-1] < 1e-6
    assert np.abs(phi).max() < math.pi / 2


def test_the_law_is_defined_for_an_on_axle_hinge_too():
    L, th = derive_lookahead_law(mdl.NOMINAL), mdl.NOMINAL.theta
    assert (L["D"] - sp.Matrix([[1 / sp.cos(th[0] - th[1]), 0], [0, ell]])).applyfunc(sp.simplify).is_zero_matrix
