"""The flat tracking law as emitted (generated/*/flat_*), for every shipped on-axle chain N = 1..4.

* From the ideal configuration (flat_ideal) on the reference, the kinematic closed loop
  qdot = S(q) eta_c, xi_dot = flat_xi_dot keeps the tracked point on the reference to machine
  precision over 10 s (RK4, the reference evaluated at the stage times).
* eta_c_dot is the derivative of eta_c along the motion (central difference).
* On the reference, the N = 2 flat law and the paper's law (46) command the same eta_c and
  eta_c_dot: both are the chain's ideal velocities there.
"""

from __future__ import annotations

import numpy as np
import pytest

from linkedftc.loop.reference import reference_function, reference_inputs
from linkedftc.model.generated import load_model, model_chain, model_manifest
from linkedftc.model.law_gains import shorthand_gains

FLAT_MODELS = {1: "single", 2: "nominal", 3: "chain-3", 4: "chain-4"}
EIGHT = ("figure_eight", (9.0, 15.0, 0.075))


def _setup(model: str):
    law = model_chain(model).law("flat")
    f = load_model(model)
    p = np.array([e["default"] for e in model_manifest(model)["parameter_info"]])
    K = law.ref_order
    ref = reference_function(EIGHT[0], K)
    P = reference_inputs(*EIGHT)
    return law, f, p, (lambda t: np.array(ref(t, P)).ravel())


def _ideal(f, law, ref_t, p):
    row = np.array(f[law.functions["ideal"]](ref_t, p)).ravel()
    n_q = len(row) - law.n_states
    return row[:n_q], row[n_q:]


@pytest.mark.parametrize("N", sorted(FLAT_MODELS))
def test_the_flat_law_tracks_its_reference_exactly_from_the_ideal_configuration(N):
    law, f, p, ref = _setup(FLAT_MODELS[N])
    k = np.array(shorthand_gains(FLAT_MODELS[N], law, "pole", 1.0))
    S, eta_c, xi_dot = f["S"], f[law.functions["eta_c"]], f[law.functions["xi_dot"]]
    n = law.n_states

    def rhs(t, z):
        q, xi = z[:-n], z[-n:]
        r = ref(t)
        e = np.array(eta_c(q, xi, r, k, p)).ravel()
        return np.concatenate([np.array(S(q, p) @ e).ravel(), np.array(xi_dot(q, xi, r, k, p)).ravel()])

    q0, xi0 = _ideal(f, law, ref(0.0), p)
    z, dt, worst = np.concatenate([q0, xi0]), 0.01, 0.0
    for i in range(1000):  # 10 s
        t = i * dt
        k1 = rhs(t, z)
        k2 = rhs(t + dt / 2, z + dt / 2 * k1)
        k3 = rhs(t + dt / 2, z + dt / 2 * k2)
        k4 = rhs(t + dt, z + dt * k3)
        z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        worst = max(worst, float(np.hypot(*(z[:2] - ref(t + dt)[:2]))))
    assert worst < 1e-10, f"N = {N}: the tracked point left the reference by {worst:.3g} m"
    ideal_q, _ = _ideal(f, law, ref(10.0), p)
    assert np.max(np.abs(z[:-n] - ideal_q)) < 1e-8  # the headings ahead follow too


@pytest.mark.parametrize("N", sorted(FLAT_MODELS))
def test_eta_c_dot_is_the_derivative_of_eta_c_along_the_motion(N, rng):
    law, f, p, ref = _setup(FLAT_MODELS[N])
    k = np.array(shorthand_gains(FLAT_MODELS[N], law, "pole", 1.5))
    fn = law.functions
    t0 = 37.0
    q_ideal, xi_ideal = _ideal(f, law, ref(t0), p)
    q = q_ideal + rng.normal(0, 0.05, q_ideal.size)  # off the reference, inside the admissible set
    xi = xi_ideal + rng.normal(0, 0.05, xi_ideal.size)
    eta = np.array([1.1, -0.2])
    qdot = np.array(f["S"](q, p) @ eta).ravel()
    xid = np.array(f[fn["xi_dot"]](q, xi, ref(t0), k, p)).ravel()

    def eta_c(h):
        return np.array(f[fn["eta_c"]](q + h * qdot, xi + h * xid, ref(t0 + h), k, p)).ravel()

    h = 1e-5
    central = (eta_c(h) - eta_c(-h)) / (2 * h)
    exact = np.array(f[fn["eta_c_dot"]](q, eta, xi, ref(t0), k, p)).ravel()
    assert np.allclose(exact, central, rtol=1e-6, atol=1e-7), (exact, central)


def test_on_the_reference_the_flat_law_and_the_papers_law_agree():
    law, f, p, ref = _setup("nominal")
    paper = model_chain("nominal").law("paper")
    assert paper.ref_order == 2 and law.ref_order == 3
    k_flat, k_paper = np.array(shorthand_gains("nominal", law, "pole", 1.0)), np.array([1.0, 2.0, 0.5])
    for t in (0.0, 12.5, 80.0, 140.0):
        r = ref(t)
        q, xi = _ideal(f, law, r, p)
        flat = np.array(f["flat_eta_c"](q, xi, r, k_flat, p)).ravel()
        ours = np.array(f["eta_c"](q, r[:9], k_paper, p)).ravel()
        assert np.allclose(flat, ours, rtol=1e-9, atol=1e-12), (t, flat, ours)
        eta = flat  # moving with the commanded velocities: both derivatives are the ideal ones
        d_flat = np.array(f["flat_eta_c_dot"](q, eta, xi, r, k_flat, p)).ravel()
        d_paper = np.array(f["eta_c_dot"](q, eta, r[:9], k_paper, p)).ravel()
        assert np.allclose(d_flat, d_paper, rtol=1e-7, atol=1e-10), (t, d_flat, d_paper)
    # off the reference they differ: two different laws, not one written twice
    r = ref(50.0)
    q, xi = _ideal(f, law, r, p)
    q = q + np.array([0.3, -0.2, 0.05, -0.04])
    flat, ours = (np.array(v).ravel() for v in (f["flat_eta_c"](q, xi, r, k_flat, p), f["eta_c"](q, r[:9], k_paper, p)))
    assert not np.allclose(flat, ours, rtol=1e-3)


def test_the_ideal_configuration_puts_the_tracked_robot_on_the_reference():
    """flat_ideal(ref, p): P_N on (x_d, y_d) heading theta_d, the integrators at v_d and its
    derivatives; the robots ahead turned by atan(d omega / v) < pi/2 (flat_reference.py)."""
    law, f, p, ref = _setup("chain-3")
    g = f[law.functions["ideal"]]
    assert [g.name_in(i) for i in range(g.n_in())] == ["ref", "p"]
    for t in (0.0, 21.0, 63.0):
        r = ref(t)
        q, xi = _ideal(f, law, r, p)
        assert np.allclose(q[:3], r[:3], atol=1e-12)  # x, y, theta_3
        assert np.allclose(xi, r[[3, 5, 7]], atol=1e-12)  # v_d, v_d_dot, v_d_ddot
        assert np.all(np.abs(np.diff(q[2:])) < np.pi / 2)
