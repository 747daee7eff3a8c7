"""The emitted constraint forces lambda(q, eta, tau, p) (derivation/reduction/constraint_forces.py) against physics.

* (15) holds with the emitted lambda: M qddot + E - B tau - A^T lambda = 0 along qdot = S eta,
  qddot = S eta_dot + Sdot eta (Sdot by CasADi's differentiation of the emitted S), every model;
* Newton-Euler for the whole chain, independent of the Lagrangian route: with lambda_i along the
  right normal n_i at the axle midpoint P_i and each wheel's traction (tau_j - c_j phi_dot_j) / r_j
  along its robot's heading at its contact point, the external forces and their moment equal the
  rates of the chain's linear and angular momentum;
* the single robot by hand (Newton-Euler, C a ahead of P): lambda = -m (v omega + a omega_dot),
  (Im + m a^2) omega_dot = b / r (tau_r - tau_l) - m a v omega;
* on a steady circle the single robot's axle force is m v^2 / R and points at the centre.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import random_parameters

from linkedftc.derivation.description.model import MODELS
from linkedftc.model.generated import load_model

N_POINTS = 50
TOL = 1e-10  # relative to the largest term of the balance


def _random_point(rng: np.random.Generator, gm) -> tuple[np.ndarray, ...]:
    """q (|theta_i - theta_{i+1}| <= 1.2), eta, tau and p of ``gm``'s model."""
    headings = [rng.uniform(-np.pi, np.pi)]
    for _ in range(gm.n_robots - 1):
        headings.append(headings[-1] + rng.uniform(-1.2, 1.2))
    q = np.array([*rng.normal(0, 2, 2), *headings])
    return q, rng.normal(0, 1, 2), rng.normal(0, 5, len(gm.wheels)), random_parameters(rng, gm.model)


class Motion:
    """qdot, qddot and the accelerations of the named points, from the emitted functions."""

    def __init__(self, gm):
        self.gm = gm
        n, n_p = len(gm.coordinates), len(gm.parameters)
        q, qd, qdd, eta, p = (ca.SX.sym(s, k) for s, k in (("q", n), ("qd", n), ("qdd", n), ("eta", 2), ("p", n_p)))
        self._Sdot_eta = ca.Function("Sdot_eta", [q, qd, eta, p], [ca.jtimes(gm["S"](q, p) @ eta, q, qd)])
        self.Adot_qdot = ca.Function("Adot_qdot", [q, qd, p], [ca.jtimes(gm["A"](q, p) @ qd, q, qd)])
        X = gm["points"](q, p)
        vel = ca.jtimes(X, q, qd)
        self._point_acc = ca.Function("acc", [q, qd, qdd, p], [ca.jtimes(vel, q, qd) + ca.jtimes(vel, qd, qdd)])

    def __call__(self, q, eta, tau, p):
        gm = self.gm
        qd = np.array(gm["S"](q, p)) @ eta
        qdd = (np.array(gm["S"](q, p)) @ np.array(gm["eta_dot"](q, eta, tau, p)).ravel()
               + np.array(self._Sdot_eta(q, qd, eta, p)).ravel())
        return qd, qdd

    def point_accelerations(self, q, qd, qdd, p) -> dict[str, np.ndarray]:
        acc = np.array(self._point_acc(q, qd, qdd, p))
        return dict(zip(self.gm.points, acc.T, strict=True))


def _lambda(gm, q, eta, tau, p) -> np.ndarray:
    return np.array(gm["constraint_forces"](q, eta, tau, p)).ravel()


@pytest.mark.parametrize("model", list(MODELS))
def test_constrained_lagrange_equations_hold(model, rng):
    """M qddot + E - B tau = A^T lambda (15), all N + 2 rows, and A qddot + Adot qdot = 0 (13)."""
    gm = load_model(model)
    motion = Motion(gm)
    worst, worst_constraint = 0.0, 0.0
    for _ in range(N_POINTS):
        q, eta, tau, p = _random_point(rng, gm)
        qd, qdd = motion(q, eta, tau, p)
        lam = _lambda(gm, q, eta, tau, p)
        assert lam.shape == (gm.n_robots,)
        terms = [np.array(gm["M"](q, p)) @ qdd, np.array(gm["E"](q, qd, p)).ravel(),
                 -np.array(gm["B"](q, p)) @ tau, -np.array(gm["A"](q, p)).T @ lam]
        worst = max(worst, np.linalg.norm(sum(terms)) / max(np.linalg.norm(t) for t in terms))
        # the acceleration keeps every axle from slipping: d/dt (A qdot) = 0 along the motion
        constraint = np.array(gm["A"](q, p)) @ qdd + np.array(motion.Adot_qdot(q, qd, p)).ravel()
        worst_constraint = max(worst_constraint, np.linalg.norm(constraint) / max(np.linalg.norm(qdd), 1.0))
    assert worst <= TOL, f"{model}: (15) residual {worst:.1e}"
    assert worst_constraint <= TOL, f"{model}: (13) acceleration residual {worst_constraint:.1e}"


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


@pytest.mark.parametrize("model", list(MODELS))
def test_newton_euler_balance_of_the_whole_chain(model, rng):
    """Sum of m a_C (+ I theta_ddot for the moment) = the ground's forces: lambda_i n_i at P_i and
    the wheels' traction along the headings at the contact points; moments about the origin."""
    gm = load_model(model)
    motion, names = Motion(gm), list(gm.parameters)
    robots, links = gm.manifest["chain"]["robot_parameters"], gm.manifest["chain"]["links"]
    worst = 0.0
    for _ in range(N_POINTS):
        q, eta, tau, p = _random_point(rng, gm)
        par = dict(zip(names, p, strict=True)) | {None: 0.0}
        qd, qdd = motion(q, eta, tau, p)
        acc = motion.point_accelerations(q, qd, qdd, p)
        pos = dict(zip(gm.points, np.array(gm["points"](q, p)).T, strict=True))
        lam, phi_dot = _lambda(gm, q, eta, tau, p), np.array(gm["wheel_speed"](q, eta, p)).ravel()
        theta = {c: (q[i], qd[i], qdd[i]) for i, c in enumerate(gm.coordinates)}
        momentum_rate, angular_rate = np.zeros(2), 0.0
        force, moment = np.zeros(2), 0.0
        for i, rb in enumerate(robots, 1):
            th, _, th_dd = theta[rb["heading"]]
            m, inertia = par[rb["m"]], par[rb["Im"]]
            momentum_rate += m * acc[f"C{i}"]
            angular_rate += _cross(pos[f"C{i}"], m * acc[f"C{i}"]) + inertia * th_dd
            n_i, h_i = np.array([np.sin(th), -np.cos(th)]), np.array([np.cos(th), np.sin(th)])
            force += lam[i - 1] * n_i
            moment += _cross(pos[f"P{i}"], lam[i - 1] * n_i)
            for k, wheel in enumerate(rb["wheels"]):
                j = gm.wheels.index(wheel)
                traction = (tau[j] - par[rb["friction"][k]] * phi_dot[j]) / par[rb["r"]] * h_i
                force += traction
                moment += _cross(pos[f"W{wheel}"], traction)
        for lk in links:  # a massive link: a rod from P_{i+1} to the hinge H_i, turning with robot i+1
            if lk["mass"] is None and lk["inertia"] is None:
                continue
            centre = (pos[f"P{lk['rear']}"] + pos[lk["hinge_point"]]) / 2
            a_centre = (acc[f"P{lk['rear']}"] + acc[lk["hinge_point"]]) / 2
            m, th_dd = par[lk["mass"]], theta[robots[lk["rear"] - 1]["heading"]][2]
            momentum_rate += m * a_centre
            angular_rate += _cross(centre, m * a_centre) + par[lk["inertia"]] * th_dd
        scale = max(np.linalg.norm(momentum_rate), np.linalg.norm(force), np.linalg.norm(lam), 1.0)
        worst = max(worst, np.linalg.norm(momentum_rate - force) / scale,
                    abs(angular_rate - moment) / max(abs(angular_rate), abs(moment), 1.0))
    # The balance sums 10 N terms solved numerically ((A A^T) lambda = ...): its round-off grows with the
    # number of robots (chain-10: 1.0e-10 measured), so the tolerance is TOL per two robots.
    tol = TOL * max(1.0, len(robots) / 2)
    assert worst <= tol, f"{model}: Newton-Euler residual {worst:.1e}"


def _single():
    gm = load_model("single")
    (rb,) = gm.manifest["chain"]["robot_parameters"]
    return gm, rb


def test_single_robot_lateral_force_by_hand(rng):
    """N = 1: Newton-Euler for one rigid body with its centre of mass C = P + a h.

    v_C = v h - a omega n, so the lateral (along n) acceleration of C is -(v omega + a omega_dot):
    m (-(v omega + a omega_dot)) = lambda.  Moments about C: the traction F_r at P + b n turns the
    robot by +b F_r, F_l at P - b n by -b F_l, lambda n at P = C - a h by +a lambda:
    Im omega_dot = b (F_r - F_l) + a lambda, hence (Im + m a^2) omega_dot = b (F_r - F_l) - m a v omega."""
    gm, rb = _single()
    names = list(gm.parameters)
    worst = 0.0
    for _ in range(N_POINTS):
        q, eta, tau, p = _random_point(rng, gm)
        a, b, r, m, inertia = (p[names.index(rb[k])] for k in ("a", "b", "r", "m", "Im"))
        v, omega = eta
        omega_dot = (b / r * (tau[0] - tau[1]) - m * a * v * omega) / (inertia + m * a**2)
        want = -m * (v * omega + a * omega_dot)
        got = _lambda(gm, q, eta, tau, p)[0]
        worst = max(worst, abs(got - want) / max(abs(want), 1.0))
        assert np.array(gm["eta_dot"](q, eta, tau, p))[1, 0] == pytest.approx(omega_dot, rel=1e-12, abs=1e-12)
    assert worst <= 1e-12


@pytest.mark.parametrize(("v", "omega"), [(1.2, 0.4), (1.2, -0.4), (-0.8, 0.5), (2.0, 1e-3)])
def test_single_robot_steady_circle_force_points_at_the_centre(v, omega):
    """On a steady circle (eta constant, the torques that hold it) the axle needs m v^2 / R toward
    the centre O = P + (v / omega) (-sin theta, cos theta) of P's circle: lambda = -m v omega."""
    gm, rb = _single()
    p = np.array([i["default"] for i in gm.parameter_info])
    q, eta = np.array([0.4, -1.0, 0.7]), np.array([v, omega])
    need = np.array(gm["M2bar"](q, eta, p)) @ eta + np.array(gm["Ebar"](q, eta, p)).ravel()
    tau = np.linalg.solve(np.array(gm["Bbar"](q, p)), need)
    assert np.abs(np.array(gm["eta_dot"](q, eta, tau, p))).max() < 1e-12, "the circle is steady"
    lam = _lambda(gm, q, eta, tau, p)[0]
    m = p[list(gm.parameters).index(rb["m"])]
    assert lam == pytest.approx(-m * v * omega, rel=1e-12)
    th = q[2]
    to_centre = (v / omega) * np.array([-np.sin(th), np.cos(th)])
    force = lam * np.array([np.sin(th), -np.cos(th)])
    assert force @ to_centre / np.linalg.norm(to_centre) == pytest.approx(m * v**2 / abs(v / omega), rel=1e-12)
    assert np.linalg.norm(force) == pytest.approx(m * v**2 / abs(v / omega), rel=1e-12)
