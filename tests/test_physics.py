"""Physics of the generated (CasADi) model: energy conservation, dissipation and power balance.

State X = [q, eta] = [x, y, theta2, theta1, v2, omega1]; the flow is q' = S(q) eta (7) and
eta' = eta_dot(q, eta, tau, p) (50).  The kinetic energy is KE = 1/2 eta^T M1bar eta.

* nominal, tau = 0: KE is conserved along long trajectories;
* friction with c1 = c2 = 0 is the nominal model;
* friction, tau = 0: KE decreases and KE' = -sum_j c_i phi_j'^2;
* any model: KE' = tau . phi' - sum_j c_i phi_j'^2 (power balance), phi' = wheel_speed.

KE' along the flow is computed by the chain rule with CasADi's algorithmic differentiation
of the generated functions, KE' = dKE/dq . S eta + dKE/deta . eta_dot, and cross-checked by
a central difference of KE along the integrated flow.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import random_parameters
from scipy.integrate import solve_ivp

from linkedftc.model.generated import load_model

TOL_ODE = dict(method="DOP853", rtol=1e-12, atol=1e-12)


def random_state(rng: np.random.Generator, max_phi: float = 1.2):
    th2 = rng.uniform(-np.pi, np.pi)
    qv = np.array([rng.normal(), rng.normal(), th2, th2 + rng.uniform(-max_phi, max_phi)])
    return qv, rng.normal(0.0, 1.5, 2)


class Flow:
    """The generated model as one CasADi function per quantity of interest."""

    def __init__(self, model: str):
        g = load_model(model)
        n_p = g["eta_dot"].size_in(3)[0]
        q, e = ca.MX.sym("q", 4), ca.MX.sym("eta", 2)
        tau, p = ca.MX.sym("tau", 4), ca.MX.sym("p", n_p)
        X = ca.vertcat(q, e)
        eta_dot = g["eta_dot"](q, e, tau, p)
        f = ca.vertcat(g["S"](q, p) @ e, eta_dot)
        ke = g["kinetic_energy"](q, e, p)
        ke_quadratic = 0.5 * ca.dot(e, g["M1bar"](q, p) @ e)
        phi_dot = g["wheel_speed"](q, e, p)
        power_in = ca.dot(tau, phi_dot)
        if "c1" in g.parameters:  # the friction model: c_i at both wheels of robot i
            c1, c2 = (p[g.parameters.index(n)] for n in ("c1", "c2"))
            dissipated = ca.dot(ca.vertcat(c1, c1, c2, c2), phi_dot**2)
        else:
            dissipated = ca.MX(0)
        ke_dot = ca.jtimes(ke, X, f)  # chain rule: dKE/dX . X'
        self.n_p = n_p
        self.model = model
        self.g = g
        # Augmented flow: [X, work done by tau, energy dissipated] for integral balances.
        self.f_aug = ca.Function("f_aug", [X, tau, p], [ca.vertcat(f, power_in, dissipated)])
        self.quant = ca.Function(
            "quant", [X, tau, p], [ke, ke_quadratic, ke_dot, power_in, dissipated, phi_dot]
        )

    def rhs(self, tau, p):
        tau, p = np.asarray(tau, float), np.asarray(p, float)
        return lambda t, X: np.asarray(self.f_aug(X[:6], tau, p), float).ravel()

    def values(self, X, tau, p):
        """(KE, eta^T M1bar eta / 2, KE', tau . phi', sum c phi'^2) as floats, then phi' (4,)."""
        out = [np.asarray(v, float).ravel() for v in self.quant(np.asarray(X, float)[:6], tau, p)]
        return (*(v.item() for v in out[:5]), out[5])

    def ke(self, X, p):
        return self.values(X, np.zeros(4), p)[0]

    def integrate(self, X0, tau, p, t_end, n_eval=2001, admissible=True):
        X0 = np.concatenate([np.asarray(X0, float), [0.0, 0.0]])
        ts = np.linspace(0.0, t_end, n_eval)
        sol = solve_ivp(self.rhs(tau, p), (0.0, t_end), X0, t_eval=ts, **TOL_ODE)
        assert sol.success, f"integration failed: {sol.message}"
        phi = sol.y[3] - sol.y[2]
        if not admissible:
            return sol if np.max(np.abs(phi)) < 1.45 else None
        assert np.max(np.abs(phi)) < 1.45, (
            "trajectory left the admissible set |theta1 - theta2| < pi/2 "
            f"(max |phi| {np.max(np.abs(phi)):.3f}); pick another initial state"
        )
        return sol


@pytest.fixture(scope="module")
def flow_nominal():
    return Flow("nominal")


@pytest.fixture(scope="module")
def flow_friction():
    return Flow("friction")


# Forward motion keeps the trailer stable; each state exchanges energy between v2 and omega1.
NOMINAL_STATES = [
    [0.0, 0.0, 0.0, 0.5, 1.0, 0.3],
    [1.0, -2.0, -1.0, -1.6, 0.5, 0.9],
    [0.0, 0.0, 0.0, 0.8, 1.5, -1.0],
    [0.0, 0.0, 2.0, 2.3, 2.0, -0.4],
]


# --- (a) energy conservation ------------------------------------------------------------------
@pytest.mark.parametrize("X0", NOMINAL_STATES)
def test_kinetic_energy_conserved_without_torque(flow_nominal, paper_p, X0):
    sol = flow_nominal.integrate(X0, np.zeros(4), paper_p, t_end=12.0)
    ke = np.array([flow_nominal.ke(X, paper_p) for X in sol.y.T])
    drift = np.max(np.abs(ke - ke[0])) / ke[0]
    print(f"KE drift over 12 s from {X0}: {drift:.2e}")
    assert drift <= 1e-8, f"KE drift {drift:.3g} over 12 s from {X0} (tau = 0, nominal)"
    # The motion is not trivial: the energy moves between the two velocity components.
    v2, w1 = sol.y[4], sol.y[5]
    assert np.ptp(v2) > 0.05 and np.ptp(w1) > 0.05, (
        f"trivial trajectory from {X0}: v2 range {np.ptp(v2)}, omega1 range {np.ptp(w1)}"
    )


def test_kinetic_energy_conserved_random_parameters(flow_nominal):
    rng = np.random.default_rng(7)
    done = tried = 0
    while done < 3:
        tried += 1
        assert tried <= 30, "no admissible random trajectory found"
        p = random_parameters(rng)
        qv, ev = random_state(rng, max_phi=0.8)
        ev[0] = abs(ev[0]) + 0.3  # forward: the trailer aligns instead of jackknifing
        X0 = np.concatenate([qv, ev])
        sol = flow_nominal.integrate(X0, np.zeros(4), p, t_end=10.0, n_eval=501, admissible=False)
        if sol is None:  # jackknifed past |theta1 - theta2| = pi/2, where S(q) is singular
            continue
        ke = np.array([flow_nominal.ke(X, p) for X in sol.y.T])
        drift = np.max(np.abs(ke - ke[0])) / ke[0]
        print(f"KE drift over 10 s, random parameters: {drift:.2e}")
        assert drift <= 1e-8, f"KE drift {drift:.3g} over 10 s from {X0}, p={p}"
        done += 1


def test_kinetic_energy_is_quadratic_form(flow_nominal, flow_friction, rng):
    for flow in (flow_nominal, flow_friction):
        for _ in range(20):
            p = random_parameters(rng, flow.model)
            qv, ev = random_state(rng)
            ke, keq = flow.values(np.concatenate([qv, ev]), np.zeros(4), p)[:2]
            assert abs(ke - keq) <= 1e-13 * abs(keq), f"kinetic_energy {ke} != eta^T M1bar eta / 2 = {keq}"
            assert ke > 0, f"kinetic energy {ke} not positive at eta={ev}"


# --- (b) friction with c = 0 is the nominal model ---------------------------------------------
def test_friction_zero_equals_nominal(rng):
    nom, fri = load_model("nominal"), load_model("friction")
    worst = 0.0
    for _ in range(50):
        p = random_parameters(rng)
        p0 = np.concatenate([p, [0.0, 0.0]])
        qv, ev = random_state(rng, max_phi=1.5)
        tv, qd = rng.normal(0, 5, 4), rng.normal(0, 2, 4)
        pairs = {
            "eta_dot": (nom["eta_dot"](qv, ev, tv, p), fri["eta_dot"](qv, ev, tv, p0)),
            "E": (nom["E"](qv, qd, p), fri["E"](qv, qd, p0)),
            "Ebar": (nom["Ebar"](qv, ev, p), fri["Ebar"](qv, ev, p0)),
            "M1bar": (nom["M1bar"](qv, p), fri["M1bar"](qv, p0)),
            "M2bar": (nom["M2bar"](qv, ev, p), fri["M2bar"](qv, ev, p0)),
            "Bbar": (nom["Bbar"](qv, p), fri["Bbar"](qv, p0)),
        }
        for name, (a, b) in pairs.items():
            a, b = np.asarray(a, float), np.asarray(b, float)
            err = np.linalg.norm(a - b) / max(np.linalg.norm(a), 1e-300)
            worst = max(worst, err)
            assert err <= 1e-13, f"{name}: friction(c=0) {b.ravel()} != nominal {a.ravel()} (rel {err:.3g})"
    print(f"friction(c=0) vs nominal: max rel err {worst:.2e}")


def test_friction_changes_dynamics(rng):
    """Guard against a friction model that ignores c: c > 0 changes eta_dot when moving."""
    fri = load_model("friction")
    p = random_parameters(rng, "friction")
    p0 = p.copy()
    p0[[fri.parameters.index("c1"), fri.parameters.index("c2")]] = 0.0
    qv, ev = random_state(rng)
    a = np.asarray(fri["eta_dot"](qv, ev, np.zeros(4), p), float)
    b = np.asarray(fri["eta_dot"](qv, ev, np.zeros(4), p0), float)
    assert np.linalg.norm(a - b) > 1e-3 * max(np.linalg.norm(b), 1.0), "friction parameters have no effect"


# --- (c) dissipation --------------------------------------------------------------------------
def test_friction_dissipates_monotonically(flow_friction, paper_p):
    p = np.concatenate([paper_p, [0.05, 0.08]])
    for X0 in NOMINAL_STATES[:3]:
        sol = flow_friction.integrate(X0, np.zeros(4), p, t_end=8.0)
        X = sol.y[:6].T
        ke = np.array([flow_friction.ke(Xk, p) for Xk in X])
        steps = np.diff(ke)
        assert np.all(steps <= 1e-12 * ke[0]), (
            f"KE increases along the friction trajectory from {X0}: max step {steps.max():.3g}"
        )
        assert ke[-1] < 0.9 * ke[0], f"friction dissipated too little: KE {ke[0]:.4g} -> {ke[-1]:.4g}"
        # integral balance: KE(t) + dissipated(t) = KE(0)
        balance = np.max(np.abs(ke + sol.y[7] - ke[0])) / ke[0]
        print(f"friction from {X0}: KE {ke[0]:.4g} -> {ke[-1]:.4g}, KE + dissipated drift {balance:.2e}")
        assert balance <= 1e-9, f"KE + dissipated energy not constant (rel {balance:.3g}) from {X0}"
        # rate along the trajectory: KE' = -sum c_i phi_j'^2
        for Xk in X[::200]:
            _, _, ke_dot, _, diss, _ = flow_friction.values(Xk, np.zeros(4), p)
            err = abs(ke_dot + diss) / max(diss, 1e-300)
            assert err <= 1e-10, f"KE' {ke_dot:.6g} != -sum c phi'^2 = {-diss:.6g} at {Xk}"
        # cross-check the chain-rule KE' against a central difference of KE along the flow
        k = len(ts := sol.t) // 2
        h = ts[1] - ts[0]
        fd = (ke[k + 1] - ke[k - 1]) / (2 * h)
        diss_k = flow_friction.values(X[k], np.zeros(4), p)[4]
        assert abs(fd + diss_k) <= 1e-5 * diss_k, (
            f"finite-difference KE' {fd:.6g} vs -dissipation {-diss_k:.6g}"
        )


# --- (d) power balance --------------------------------------------------------------------------
@pytest.mark.parametrize("model", ["nominal", "friction"])
def test_power_balance_at_random_states(flow_nominal, flow_friction, model, rng):
    flow = flow_nominal if model == "nominal" else flow_friction
    worst = 0.0
    for _ in range(100):
        p = random_parameters(rng, flow.model)
        qv, ev = random_state(rng)
        tv = rng.normal(0, 5, 4)
        _, _, ke_dot, power, diss, phi_dot = flow.values(np.concatenate([qv, ev]), tv, p)
        expected = float(np.dot(tv, phi_dot)) - diss
        scale = abs(power) + abs(diss)
        err = abs(ke_dot - expected) / scale
        worst = max(worst, err)
        assert err <= 1e-11, (
            f"({model}) KE' {ke_dot:.12g} != tau . phi' - sum c phi'^2 = {expected:.12g} "
            f"(rel {err:.3g}) at q={qv}, eta={ev}, tau={tv}, p={p}"
        )
    print(f"{model}: power balance max rel err {worst:.2e}")


def test_power_balance_central_difference(flow_nominal, rng):
    """KE' by a central difference along the exact (integrated) flow, with torques applied."""
    for _ in range(10):
        p = random_parameters(rng)
        qv, ev = random_state(rng)
        tv = rng.normal(0, 5, 4)
        X0 = np.concatenate([qv, ev, [0.0, 0.0]])
        h = 1e-3
        fwd = solve_ivp(flow_nominal.rhs(tv, p), (0.0, h), X0, **TOL_ODE).y[:, -1]
        bwd = solve_ivp(flow_nominal.rhs(tv, p), (0.0, -h), X0, **TOL_ODE).y[:, -1]
        fd = (flow_nominal.ke(fwd, p) - flow_nominal.ke(bwd, p)) / (2 * h)
        power = flow_nominal.values(X0, tv, p)[3]
        ke0 = flow_nominal.ke(X0, p)
        assert abs(fd - power) <= 1e-5 * (abs(power) + ke0), (
            f"central-difference KE' {fd:.9g} != tau . phi' {power:.9g} at q={qv}, eta={ev}, tau={tv}"
        )


def test_work_energy_theorem_with_constant_torque(flow_nominal, flow_friction, paper_p):
    """KE(t) - KE(0) = work of tau - dissipated energy, over a driven trajectory."""
    tv = np.array([1.5, 0.5, 1.0, 1.2])
    for flow, p in ((flow_nominal, paper_p), (flow_friction, np.concatenate([paper_p, [0.05, 0.08]]))):
        X0 = [0.0, 0.0, 0.0, 0.3, 1.0, 0.2]
        sol = flow.integrate(X0, tv, p, t_end=4.0, n_eval=401)
        ke = np.array([flow.ke(Xk, p) for Xk in sol.y[:6].T])
        balance = ke - ke[0] - sol.y[6] + sol.y[7]
        scale = ke.max() + np.abs(sol.y[6]).max()
        err = np.max(np.abs(balance)) / scale
        print(f"work-energy balance ({flow.n_p} parameters): {err:.2e}")
        assert err <= 1e-9, f"work-energy balance off by {err:.3g} (model with {flow.n_p} parameters)"
        assert abs(ke[-1] - ke[0]) > 1e-2 * ke[0], "the torques did no noticeable work: weak test"
