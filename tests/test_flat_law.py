"""The flat kinematic law of any on-axle chain (derivation/laws/flat_law.py, flat_reference.py):
its structure, its exactness on the ideal configuration, and closed-loop tracking of the pure
kinematics qdot = S(q) eta_c (S from constraints.py) along the figure eight and a circle."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from linkedftc.derivation.constraints.nonholonomic import kinematic_matrix
from linkedftc.derivation.description import model as mdl
from linkedftc.derivation.description.chain import ChainModel, DescriptionError, Link
from linkedftc.derivation.description.parameters import Parameter
from linkedftc.derivation.laws.flat_law import check_rates, derive_flat_law, pole_gains
from linkedftc.derivation.laws.flat_reference import (
    ideal_configuration,
    ref_derivative,
    ref_symbol,
    reference_symbols,
    unicycle_signals,
)
from linkedftc.derivation.laws.kinematic import kinematic_controller

LAMBDA = 1.0  # every pole of the error dynamics at -1 /s
FAST_N = [1, 2, 3, pytest.param(4, marks=pytest.mark.slow)]
TS = sp.Symbol("t", real=True)


@functools.cache
def chain(N: int) -> ChainModel:
    """The paper's robots in a chain of N; links of 1.7 m (nominal for N = 2, chain-3 for N = 3)."""
    if N in (2, 3):
        return mdl.MODELS["nominal" if N == 2 else "chain-3"]
    links = tuple(Link(d=Parameter(f"d{i}", "m", 1.7, "positive", f"link {i}")) for i in range(1, N))
    return ChainModel(f"chain-{N}", "a test chain", robots=tuple(mdl.robot(i) for i in range(1, N + 1)), links=links)


@functools.cache
def law(N: int) -> dict:
    return derive_flat_law(chain(N))


def _lam(args, expr):
    """A plain-Python function (module math), nested lists for a matrix."""
    return sp.lambdify(args, expr.tolist() if isinstance(expr, sp.MatrixBase) else expr, "math", cse=True)


@functools.cache
def numeric(N: int):
    """(eta_c, xi_dot, eta_c_dot, S) as Python functions of (q, xi, ref) [and eta], gains
    pole_gains(N, LAMBDA) and the default parameters bound."""
    L, m = law(N), chain(N)
    p, k = [s.default for s in m.declarations], pole_gains(N, LAMBDA)
    args = [list(m.q), list(L["xi"]), list(L["ref"])]
    bind = lambda f: lambda *a: f(*a, k, p)  # noqa: E731
    fixed = [list(L["gains"]), list(m.parameters)]
    S = _lam([list(m.q), list(m.parameters)], kinematic_matrix(model=m))
    return (bind(_lam([*args, *fixed], L["eta_c"])), bind(_lam([*args, *fixed], L["xi_dot"])),
            bind(_lam([*args, list(m.eta), *fixed], L["eta_c_dot"])), lambda q: S(q, p))


def eight(K: int):
    """The paper's figure eight (Section 4.1), rotated so that theta_d(0) = 0, as in the runtime."""
    rot = math.atan2(15.0, 18.0)
    xs, ys = 9 * sp.sin(0.15 * TS), 15 * sp.sin(0.075 * TS)
    return unicycle_signals(math.cos(rot) * xs + math.sin(rot) * ys, -math.sin(rot) * xs + math.cos(rot) * ys, TS, K)


def circle(K: int):
    return unicycle_signals(5 * sp.sin(TS / 5), 5 * (1 - sp.cos(TS / 5)), TS, K)


@functools.cache
def reference(kind: str, K: int):
    f = _lam([TS], (eight if kind == "eight" else circle)(K))
    return lambda t: np.array(f(t), dtype=float).ravel()


@functools.cache
def ideal(N: int):
    """The ideal configuration q_d, the extension states xi_d and omega_1 as functions of ref."""
    m = chain(N)
    c = ideal_configuration(m, K=N + 1)
    p = {s.symbol: s.default for s in m.declarations}
    f = _lam([list(reference_symbols(N + 1))], sp.Matrix([*c["q"], *c["xi"], c["omega"][0]]).subs(p))
    return lambda r: np.array(f(list(r)), dtype=float).ravel()


def closed_loop(N: int, kind: str, z0, T: float, t_eval=None):
    eta_c, xi_dot, _, S = numeric(N)
    ref = reference(kind, N + 1)

    def rhs(t, z):
        q, xi, r = list(z[: N + 2]), list(z[N + 2:]), list(ref(t))
        eta = np.array(eta_c(q, xi, r), dtype=float).ravel()
        return np.concatenate([np.array(S(q), dtype=float) @ eta, np.array(xi_dot(q, xi, r), dtype=float).ravel()])

    return solve_ivp(rhs, (0.0, T), z0, method="DOP853", rtol=1e-11, atol=1e-12, t_eval=t_eval)


def perturbed_start(N: int, kind: str) -> np.ndarray:
    """The ideal state at t = 0, P_N moved 0.5 m sideways, every heading turned by 10, 5, 5.. deg."""
    z = ideal(N)(reference(kind, N + 1)(0.0))[:-1]
    z[1] += 0.5
    z[2: N + 2] += np.radians([10.0] + [5.0] * (N - 1))
    return z


def position_error(N: int, kind: str, sol) -> np.ndarray:
    ref = reference(kind, N + 1)
    return np.array([np.hypot(*(sol.y[:2, i] - ref(t)[:2])) for i, t in enumerate(sol.t)])


@functools.cache
def tracking_run(N: int, kind: str):
    sol = closed_loop(N, kind, perturbed_start(N, kind), 40.0, t_eval=np.linspace(0, 40, 81))
    assert sol.success, sol.message
    return sol


# --- structure -------------------------------------------------------------------------
@pytest.mark.parametrize("N", FAST_N)
def test_omega1_appears_at_order_N_plus_1_and_the_determinant_vanishes_only_at_v_zero_or_a_jackknife(N):
    L, m = law(N), chain(N)
    inputs = set(L["inputs"])  # u = v_N^(N) and omega_1
    assert L["order"] == N + 1 and len(L["w"]) == N + 1 and len(L["xi"]) == N
    assert all(not wj.free_symbols & inputs for wj in L["w"][:-1]), "an input appears below order N + 1"
    assert L["w"][-1].free_symbols >= inputs
    th, d = m.theta, [lk.d.symbol for lk in m.links]
    closed = L["xi"][0] ** N / sp.Mul(*d, *[sp.cos(th[i] - th[i + 1]) ** (i + 2) for i in range(N - 1)])
    assert sp.simplify(L["det"] / closed) == 1


@pytest.mark.parametrize("N", FAST_N)
def test_the_heading_rates_used_are_those_of_the_no_slip_constraints(N):
    assert check_rates(chain(N)) < 1e-12


def test_pole_gains_put_every_pole_at_minus_lambda():
    for N in range(1, 5):
        roots = np.roots([1.0, *pole_gains(N, 0.7)[::-1]])
        assert np.allclose(roots, -0.7, atol=1e-2) and abs(np.prod(-roots) - 0.7 ** (N + 1)) < 1e-12


def test_an_offset_hitch_is_refused_naming_the_reason():
    for derive in (derive_flat_law, ideal_configuration):
        with pytest.raises(DescriptionError, match=r"'offset-hitch'.*every hinge on an axle \(e = 0\)"):
            derive(mdl.MODELS["offset-hitch"])


def test_a_reference_signal_without_a_rate_is_refused():
    with pytest.raises(ValueError, match=r"v_d_dddot.*has no rate.*use K \+ 1"):
        ref_derivative(ref_symbol("v_d", 3), 3)


# --- exactness on the reference ----------------------------------------------------------
@pytest.mark.parametrize("N", FAST_N)
def test_the_ideal_configuration_moves_by_the_chain_kinematics(N):
    """d/dt of the ideal q_d(t) (central difference) equals S(q_d) [v_d, omega_1 ideal]."""
    ref, S, h = reference("eight", N + 1), numeric(N)[3], 1e-4
    for t in (3.0, 17.0, 31.0):
        z = ideal(N)(ref(t))
        dq = (ideal(N)(ref(t + h))[: N + 2] - ideal(N)(ref(t - h))[: N + 2]) / (2 * h)
        assert np.allclose(dq, np.array(S(list(z[: N + 2])), dtype=float) @ [ref(t)[3], z[-1]], atol=1e-7)
        assert np.all(np.abs(np.diff(z[2: N + 2])) < math.pi / 2)


def test_on_a_circle_each_robot_ahead_runs_on_a_wider_circle():
    """Circle of radius R for P_N: phi_{i} = atan(d / R_{i+1}) with R_i^2 = R_{i+1}^2 + d^2 (closed form)."""
    R, phis = 5.0, []  # phi_2, phi_1 of chain-3: the order of np.diff over [theta_3, theta_2, theta_1]
    for _ in range(2):
        phis.append(math.atan(1.7 / R))
        R = math.hypot(R, 1.7)
    for t in (0.0, 7.0):
        z = ideal(3)(reference("circle", 4)(t))
        assert np.allclose(np.diff(z[2:5]), phis, atol=1e-12)


@pytest.mark.parametrize("N", FAST_N)
def test_on_the_ideal_configuration_eta_c_is_the_feedforward(N):
    eta_c, xi_dot = numeric(N)[:2]
    ref = reference("eight", N + 1)
    for t in (0.0, 11.0, 29.0):
        r = ref(t)
        z = ideal(N)(r)
        q, xi = list(z[: N + 2]), list(z[N + 2: -1])
        assert np.allclose(np.ravel(eta_c(q, xi, list(r))), [r[3], z[-1]], rtol=1e-10, atol=1e-12)
        v_d_next = [r[3 + 2 * k] for k in range(1, N + 1)]  # v_d_dot .. v_d^(N)
        assert np.allclose(np.ravel(xi_dot(q, xi, list(r))), v_d_next, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("N", FAST_N)
def test_from_the_ideal_start_the_error_stays_at_integration_precision(N):
    sol = closed_loop(N, "eight", ideal(N)(reference("eight", N + 1)(0.0))[:-1], 10.0, np.linspace(0, 10, 21))
    assert sol.success and position_error(N, "eight", sol).max() < 1e-8


# --- closed loop -------------------------------------------------------------------------
@pytest.mark.parametrize("N,kind", [(1, "eight"), (2, "eight"), (3, "eight"), (3, "circle"),
                                    pytest.param(4, "eight", marks=pytest.mark.slow)])
def test_from_a_perturbed_start_the_error_of_P_N_decays_below_a_micrometre(N, kind):
    sol = tracking_run(N, kind)
    err = position_error(N, kind, sol)
    assert err[0] > 0.4 and err[-1] < 1e-6
    phi = np.diff(sol.y[2: N + 2], axis=0)
    assert np.all(np.abs(phi) < 1.2), "a link came near a jackknife"


@pytest.mark.parametrize("N", FAST_N)
@pytest.mark.parametrize("measured", ["eta_c", "eta_c + (0.3, -0.2)"])
def test_eta_c_dot_equals_a_central_difference_of_eta_c(N, measured):
    """At states of the closed loop, with the measured eta = eta_c or off it: q moves by
    S(q) eta, xi by xi_dot, the reference by time; eta_c_dot is exact in that eta."""
    eta_c, xi_dot, eta_c_dot, S = numeric(N)
    ref, sol, h = reference("eight", N + 1), tracking_run(N, "eight"), 1e-4
    offset = np.zeros(2) if measured == "eta_c" else np.array([0.3, -0.2])
    for i in (2, 10, 30):
        t0, z0 = sol.t[i], sol.y[:, i]
        eta_m = np.ravel(eta_c(list(z0[: N + 2]), list(z0[N + 2:]), list(ref(t0)))) + offset

        def rhs(t, z):
            q, xi, r = list(z[: N + 2]), list(z[N + 2:]), list(ref(t))
            eta = np.ravel(eta_c(q, xi, r)) + offset
            return np.concatenate([np.array(S(q), dtype=float) @ eta, np.ravel(xi_dot(q, xi, r))])

        ec = []
        for s in (h, -h):
            z = solve_ivp(rhs, (t0, t0 + s), z0, method="DOP853", rtol=1e-13, atol=1e-14).y[:, -1]
            ec.append(np.ravel(eta_c(list(z[: N + 2]), list(z[N + 2:]), list(ref(t0 + s)))))
        central = (ec[0] - ec[1]) / (2 * h)
        exact = np.ravel(eta_c_dot(list(z0[: N + 2]), list(z0[N + 2:]), list(ref(t0)), list(eta_m)))
        assert np.allclose(exact, central, rtol=1e-6, atol=1e-6 * max(1.0, np.abs(exact).max()))


def test_n2_the_flat_law_and_the_paper_law_both_converge_from_the_paper_start():
    """Section 4.1's start (y = 1 m, theta2 = 10 deg, theta1 = 0) on the figure eight; the paper's
    gains k = (1, 2, 0.5); the flat law with every pole at -1.  Rates: slopes of log|e| over 10-40 s.
    On the ideal configuration (zero error) the two laws give the same eta_c."""
    m, ref = chain(2), reference("eight", 3)
    T = np.linspace(0, 40, 81)
    z_flat = np.concatenate([[0.0, 1.0, math.radians(10.0), 0.0], ideal(2)(ref(0.0))[4:6]])
    flat = position_error(2, "eight", closed_loop(2, "eight", z_flat, 40.0, T))
    K = kinematic_controller(kinematic_matrix(model=m))
    p = {mdl.k1: 1.0, mdl.k2: 2.0, mdl.k3: 0.5, mdl.d: 1.7}
    f = _lam([list(m.q), list(mdl.ref)], K["eta_c"].subs(p))
    S = numeric(2)[3]
    paper_sol = solve_ivp(lambda t, q: np.array(S(list(q)), dtype=float) @ np.ravel(f(list(q), list(ref(t)[:9]))),
                          (0, 40), z_flat[:4], method="DOP853", rtol=1e-11, atol=1e-12, t_eval=T)
    paper = position_error(2, "eight", paper_sol)
    for t in (0.0, 13.0, 27.0):  # their common limit: on the ideal configuration both are the feedforward
        r = ref(t)
        z = ideal(2)(r)
        paper_ec = np.ravel(f(list(z[:4]), list(r[:9])))
        assert np.allclose(paper_ec, np.ravel(numeric(2)[0](list(z[:4]), list(z[4:6]), list(r))), rtol=1e-10)
    window = T >= 10
    rates = {name: -np.polyfit(T[window], np.log(e[window]), 1)[0] for name, e in (("flat", flat), ("paper", paper))}
    print(f"error at 40 s: flat {flat[-1]:.2e} m, paper {paper[-1]:.2e} m; decay rates (1/s) {rates}")
    assert flat[-1] < 1e-6 and paper[-1] < 1e-2 * paper[0]
    assert rates["flat"] > 0.5 and rates["paper"] > 0
