"""The look-ahead law for every chain (issue 19 item 5; derivation/lookahead_law.py) and its zero
dynamics per link (derivation/trailer_dynamics.py), checked numerically at random points against
routes that do not share its recursion: S(q) solved from the constraint matrix A(q) (constraints.py),
central differences, the closed form of the two-robot law, a numeric linearisation of the closed loop."""

from __future__ import annotations

import functools
import math
import random

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from linkedftc.derivation.description import model as mdl
from linkedftc.derivation.description.chain import right_normal
from linkedftc.derivation.description.reader import read_description
from linkedftc.derivation.emission.to_casadi import to_sx
from linkedftc.derivation.laws.flat_reference import ref_derivative, reference_rates, rotation
from linkedftc.derivation.laws.lookahead_law import derive_lookahead_law, ell, kappa0
from linkedftc.derivation.laws.trailer_dynamics import trailer_zero_dynamics

#: Chains with offsets of both signs, on-axle chains, one and two robots.
CHAINS = {
    "offset-hitch": lambda: mdl.MODELS["offset-hitch"],
    "offset-chain-3": lambda: mdl.MODELS["offset-chain-3"],
    "mixed-signs-4": lambda: read_description({"robots": 4, "links": [{"e": -0.15}, {"e": 0.25}, {"e": 0.1}]},
                                              "test", default_name="mixed"),
    "chain-3": lambda: mdl.MODELS["chain-3"],
}


def _lam(args, expr):
    return sp.lambdify(args, expr.tolist() if isinstance(expr, sp.MatrixBase) else expr, "math", cse=True)


def _vec(x) -> np.ndarray:
    return np.array(x, dtype=float).ravel()


@functools.cache
def numeric(name: str):
    """The law's eta_c(q, ref, k, p), eta_c_dot(q, eta, ref, k, p), output y(q, k, p), dy/dq and
    S(q, p) solved from the no-slip rows A(q) qdot = 0 and eta = [v_N, omega_1] (no recursion of the law in it)."""
    m = CHAINS[name]()
    L = derive_lookahead_law(m)
    q, ref, k, p, eta = list(m.q), list(L["ref"]), list(L["gains"]), list(m.parameters), list(m.eta)
    pts = m.points()  # no-slip of every axle midpoint: n(theta_i) . dP_i/dt = 0, the rows of A(q) (constraints.py)
    A = _lam([q, p], sp.Matrix.vstack(*[right_normal(m.theta[i - 1]).T * pts[f"P{i}"].jacobian(m.q)
                                        for i in range(1, m.n_robots + 1)]))
    thN = m.q[2]
    E = _lam([q], sp.Matrix([[sp.cos(thN), sp.sin(thN)] + [0] * m.n_robots, [0] * (m.n_robots + 1) + [1]]))

    def S(qv, pv):
        lhs = np.vstack([np.array(A(qv, pv), dtype=float), np.array(E(qv), dtype=float)])
        rhs = np.vstack([np.zeros((m.n_robots, 2)), np.eye(2)])
        return np.linalg.solve(lhs, rhs)

    return (m, L, _lam([q, ref, k, p], L["eta_c"]), _lam([q, eta, ref, k, p], L["eta_c_dot"]),
            _lam([q, k, p], L["output"]), _lam([q, k, p], L["output"].jacobian(m.q)), S)


def _random_points(m, n: int, seed: int):
    """(q, ref, eta, k, p): |phi_i| < 0.8, positive gains, parameters around their defaults."""
    rng = random.Random(seed)
    for _ in range(n):
        th = [rng.uniform(-3, 3)]
        for _ in range(m.n_robots - 1):
            th.append(th[-1] - rng.uniform(-0.8, 0.8))  # theta_{i+1} = theta_i - phi_i
        q = [rng.uniform(-5, 5), rng.uniform(-5, 5), *th[::-1]]
        ref = [rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-3, 3), *[rng.uniform(-2, 2) for _ in range(6)]]
        p = [s.default * rng.uniform(0.7, 1.3) for s in m.declarations]
        yield q, ref, [rng.uniform(-2, 2), rng.uniform(-2, 2)], [rng.uniform(0.2, 3), rng.uniform(0.2, 2)], p


@pytest.mark.parametrize("name", list(CHAINS))
def test_eta_c_gives_the_look_ahead_error_e_dot_equal_minus_kappa0_e(name):
    """ydot = dy/dq S(q) eta_c equals ydot_d - kappa0 (y - y_d), ydot_d = v_d h(theta_d), at random points."""
    m, _, eta_c, _, y, dy, S = numeric(name)
    worst = 0.0
    for q, ref, _, k, p in _random_points(m, 25, seed=3):
        y_dot = np.array(dy(q, k, p), dtype=float) @ np.array(S(q, p)) @ _vec(eta_c(q, ref, k, p))
        want = ref[3] * np.array([math.cos(ref[2]), math.sin(ref[2])]) - k[0] * (_vec(y(q, k, p)) - ref[:2])
        worst = max(worst, np.abs(y_dot - want).max())
    assert worst < 1e-10, worst


@pytest.mark.parametrize("name", list(CHAINS))
def test_eta_c_dot_equals_a_central_difference_of_eta_c_along_the_motion_and_the_reference(name):
    m, L, eta_c, eta_c_dot, *_, S = numeric(name)
    rates = _lam([list(L["ref"])], sp.Matrix([reference_rates(2).get(s, 0) for s in L["ref"]]))
    h = 1e-6
    for q, ref, eta, k, p in _random_points(m, 10, seed=11):
        dq, dr = np.array(S(q, p)) @ eta, _vec(rates(ref))
        ec = [_vec(eta_c(list(np.add(q, s * dq)), list(np.add(ref, s * dr)), k, p)) for s in (h, -h)]
        central, exact = (ec[0] - ec[1]) / (2 * h), _vec(eta_c_dot(q, eta, ref, k, p))
        assert np.allclose(exact, central, rtol=1e-6, atol=1e-6 * max(1.0, np.abs(exact).max())), (exact, central)


def test_for_two_robots_the_law_equals_the_closed_form_of_issue_9_within_1e_12():
    """The offset hitch's law as issue 9 derived it: eta_c = D^-1 w with its decoupling matrix
    D = [[1 / cos phi, -e tan phi], [0, ell]] (R(theta_1)^T dy/dq S(q)), eta_c_dot = d eta_c/dq S eta + d/dref."""
    m, L, eta_c, eta_c_dot, *_, S = numeric("offset-hitch")
    th1, phi, e = m.theta[0], m.theta[0] - m.theta[1], m.links[0].e.symbol
    assert (L["D"] - sp.Matrix([[1 / sp.cos(phi), -e * sp.tan(phi)], [0, ell]])).applyfunc(sp.simplify).is_zero_matrix
    w = (mdl.v_d * sp.Matrix([sp.cos(mdl.theta_d - th1), sp.sin(mdl.theta_d - th1)])
         + kappa0 * rotation(-th1) * (sp.Matrix([mdl.x_d, mdl.y_d]) - L["output"]))
    closed = sp.Matrix([[sp.cos(phi), e * sp.sin(phi) / ell], [0, 1 / ell]]) * w
    args = [list(m.q), list(L["ref"]), list(L["gains"]), list(m.parameters)]
    f, dfdq = _lam(args, closed), _lam(args, closed.jacobian(m.q))
    dfdref = _lam(args, ref_derivative(closed, 2))
    worst = 0.0
    for q, ref, eta, k, p in _random_points(m, 50, seed=5):
        want_dot = np.array(dfdq(q, ref, k, p), dtype=float) @ S(q, p) @ eta + _vec(dfdref(q, ref, k, p))
        for a, b in ((eta_c(q, ref, k, p), f(q, ref, k, p)), (eta_c_dot(q, eta, ref, k, p), want_dot)):
            a, b = _vec(a), _vec(b)
            worst = max(worst, np.abs(a - b).max() / max(1.0, np.abs(b).max()))
    assert worst < 1e-12, worst


# --- the zero dynamics, per link, against a numeric linearisation of the closed loop -------------
def _path_rates(name: str, k, p, v_d: float, omega_d: float):
    """[psi, phi_1, ...] -> their rates with y on its path, from qdot = S(q) eta_c (S from A(q))."""
    m, _, eta_c, _, y, _, S = numeric(name)

    def rates(state):
        th = [state[0]]
        for phi in state[1:]:
            th.append(th[-1] - phi)
        q = [0.0, 0.0, *th[::-1]]
        ref = [*_vec(y(q, k, p)), 0.0, v_d, omega_d, 0.0, 0.0, 0.0, 0.0]  # theta_d = 0, zero error
        qd = np.array(S(q, p)) @ _vec(eta_c(q, ref, k, p))
        th_dot = qd[2:][::-1]  # theta_1_dot .. theta_N_dot
        return np.array([th_dot[0] - omega_d, *(th_dot[:-1] - th_dot[1:])])

    return m, rates


def _jacobian(f, x, h=1e-6):
    return np.column_stack([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(len(x))])


@pytest.mark.parametrize("name", list(CHAINS))
def test_on_a_straight_line_the_eigenvalues_are_minus_v_d_over_ell_and_d_i(name):
    k = [1.0, 0.5]
    for v_d in (1.5, -1.5):
        m, f = _path_rates(name, k, [s.default for s in CHAINS[name]().declarations], v_d, 0.0)
        x0 = np.zeros(m.n_robots)
        assert np.abs(f(x0)).max() < 1e-12
        jac = _jacobian(f, x0)
        assert np.abs(np.triu(jac, 1)).max() < 1e-8  # a cascade: no link reads the angles behind it
        d = [lk.d.default for lk in m.links]
        want = [-v_d / k[1], *[-v_d / di for di in d]]
        assert np.allclose(np.sort(np.linalg.eigvals(jac).real), np.sort(want), atol=1e-6)
        zd = trailer_zero_dynamics(m)
        at = {ell: k[1], mdl.v_d: v_d, **{s.symbol: s.default for s in m.declarations}}
        assert np.allclose([float(zd.front.subs(at)), *[float(lk.straight.subs(at)) for lk in zd.links]], want)
    assert zd.valid and "stable in forward motion" in zd.conclusion


@pytest.mark.parametrize("name", list(CHAINS))
def test_on_a_circle_the_equilibrium_and_eigenvalues_follow_the_radius_recursion(name):
    """sin psi = -ell / R, R_1^2 = R^2 - ell^2, R_{i+1}^2 = R_i^2 + e_i^2 - d_i^2, eigenvalues
    -omega_d R_1 / ell and -omega_d R_{i+1} / d_i: the equilibrium is one of the numeric closed loop."""
    k, v_d, R = [1.0, 0.5], 1.5, 6.0
    omega_d = v_d / R
    m = CHAINS[name]()
    p = [s.default for s in m.declarations]
    _, f = _path_rates(name, k, p, v_d, omega_d)
    zd = trailer_zero_dynamics(m)
    psi = -math.asin(k[1] / R)
    radii, state = [R * math.cos(psi)], [psi]
    for lk in m.links:
        e, d, Ri = (lk.e.default if lk.e else 0.0), lk.d.default, radii[-1]
        state.append(math.atan2(e, Ri) + math.asin(d / math.hypot(Ri, e)))  # R_i sin phi - e cos phi = d
        radii.append(math.sqrt(Ri**2 + e**2 - d**2))
    x0 = np.array(state)
    assert np.abs(f(x0)).max() < 1e-10, f(x0)
    want = [-omega_d * radii[0] / k[1], *[-omega_d * radii[i + 1] / lk.d.default for i, lk in enumerate(m.links)]]
    assert np.allclose(np.sort(np.linalg.eigvals(_jacobian(f, x0)).real), np.sort(want), atol=1e-6)
    R1 = sp.Symbol("R_1", real=True)
    at = {R1: radii[0], **{s.symbol: s.default for s in m.declarations}}
    assert np.allclose([float(lk.radius_squared.subs(at)) for lk in zd.links], np.square(radii[1:]))


def test_the_law_derives_for_ten_robots_in_seconds_without_the_chain_closed_forms(monkeypatch):
    """A chain of 10 with offsets of alternating sign (past today's cap of descriptions, which the
    closed-form dynamics need, not this law): eta_c and eta_c_dot grow with N, not 2^N."""
    from linkedftc.derivation.description import reader

    monkeypatch.setattr(reader, "MAX_ROBOTS", 10)
    sizes = {}
    for n in (5, 10):
        m = read_description({"robots": n, "links": [{"e": 0.1 * (-1) ** i} for i in range(n - 1)]}, "test",
                             default_name=f"ten-{n}")
        L = derive_lookahead_law(m)
        assert L["seconds"]["total"] < 20
        zd = trailer_zero_dynamics(m)
        assert zd.valid and len(zd.links) == n - 1
        syms = [*m.q, *m.eta, *L["ref"], *L["gains"], *m.parameters]
        x = ca.SX.sym("x", len(syms))
        sx = to_sx([L["eta_c"], L["eta_c_dot"]], {s: x[i] for i, s in enumerate(syms)}, sympy_cse=False)
        sizes[n] = ca.Function("f", [x], sx, {"cse": True}).n_instructions()
    assert sizes[10] < 3 * sizes[5], sizes  # linear growth: about twice, where 2^N would be 32 times


# --- what is shipped: the manifests, the scenarios -------------------------------------------
def _manifest(model: str) -> dict:
    import json
    from pathlib import Path

    return json.loads((Path(__file__).resolve().parents[1] / "generated" / model / "manifest.json").read_text())


def test_the_offset_chain_has_the_look_ahead_law_with_the_zero_dynamics_of_both_links_in_its_manifest():
    m = _manifest("offset-chain-3")
    assert [lk["e"] for lk in m["chain"]["links"]] == ["e1", "e2"]  # offsets on both links
    (law,) = m["kinematic_laws"]
    assert law["name"] == "lookahead" and law["gains"] == ["kappa0", "ell"] and law["states"] == []
    zd = law["zero_dynamics"]
    assert [lk["link"] for lk in zd["links"]] == [1, 2] and "stable in forward motion" in zd["conclusion"]
    for lk, rear in zip(zd["links"], ("v2", "v3"), strict=True):
        assert f"stable while robot {lk['link'] + 1} moves forward ({rear} > 0)" in lk["condition"]
        d = f"d{lk['link']}"
        assert lk["straight_line_eigenvalue"] == f"-v_d/{d}" and lk["slope"].endswith(f"= -{rear}/{d}")
    assert zd["links"][1]["min_radius_P1_m"] == pytest.approx(math.sqrt(2 * (1.7**2 - 0.15**2)), abs=1e-6)


@pytest.mark.parametrize("model", ["chain-3", "chain-4"])
def test_on_axle_chains_keep_the_flat_law_as_default_and_gain_the_look_ahead_law(model):
    laws = [law["name"] for law in _manifest(model)["kinematic_laws"]]
    assert laws == ["flat", "lookahead"]


def test_two_robot_on_axle_models_keep_their_laws():
    assert [law["name"] for law in _manifest("")["kinematic_laws"]] == ["paper", "flat"]
    assert [law["name"] for law in _manifest("offset-hitch")["kinematic_laws"]] == ["lookahead"]


@pytest.mark.slow
@pytest.mark.parametrize("name, overrides", [
    ("offset-chain-3-noise-free", {}), ("offset-chain-3", {}),
    ("chain-3-noise-free", {"controller.kinematic": "lookahead", "gains.kappa0": 1.0, "gains.ell": 0.5})])
def test_the_scenarios_pass_and_the_trailers_stay_bounded_and_moving_forward(name, overrides):
    """500 s each, five failure windows: the verdict passes, |phi_i| < 0.6 rad, every trailer's v > 0
    after 5 s (the zero dynamics' condition, trailer_dynamics.py), measured from the logged configuration."""
    from benchmarks.trailer_results import rows

    out = rows(name, overrides)
    assert all(r["passed"] for r in out), out
    assert max(float(r["max_phi"].max()) for r in out) < 0.6
    assert min(float(r["min_v"].min()) for r in out) > 0.0


@pytest.mark.slow
def test_simulate_offset_chain_3_expects_a_passing_verdict(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "linkedftc", "simulate", "offset-chain-3", "--expect-verdict", "pass",
                           "--out", str(tmp_path / "run"), "--quiet"], capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "verdict: PASSED" in proc.stdout + proc.stderr
