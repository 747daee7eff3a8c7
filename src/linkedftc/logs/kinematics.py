"""Each robot's own motion from the chain's q and eta: what a robot's odometry and wheel
encoders report (the bag's Odometry and JointState).

For robot i: P_i from the generated ``points(q, p)``, its velocity dP_i/dq S(q) eta (the
Jacobian taken by CasADi on the generated function), v_i its component along the heading
(the wheels do not slip sideways), omega_i = theta_i_dot from S(q) eta, and the wheel speeds
(v_i +- b_i omega_i) / r_i.  One mapped call for every row.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from ..model.generated import load_model


@cache
def _motion_function(model: str) -> ca.Function:
    gm = load_model(model)
    chain = gm.chain
    n_q, n_eta, n_p = len(chain.coordinates), len(chain.eta), len(gm.parameters)
    q, eta, p = ca.SX.sym("q", n_q), ca.SX.sym("eta", n_eta), ca.SX.sym("p", n_p)
    pts = gm["points"](q, p)  # 2 x n_points
    q_dot = gm["S"](q, p) @ eta
    par = {name: p[i] for i, name in enumerate(gm.parameters)}
    rows = []
    for r in chain.robot_parameters:
        j = chain.points.index(r["axle_point"])
        P = pts[:, j]
        P_dot = ca.jacobian(P, q) @ q_dot
        k = chain.coordinates.index(r["heading"])
        th, w = q[k], q_dot[k]
        v = ca.cos(th) * P_dot[0] + ca.sin(th) * P_dot[1]
        b, rad = par[r["b"]], par[r["r"]]
        rows += [P[0], P[1], th, v, w, (v + b * w) / rad, (v - b * w) / rad]
    return ca.Function("robot_motion", [q, eta, p], [ca.vertcat(*rows)])


def robot_motion(model: str, q: np.ndarray, eta: np.ndarray, p) -> np.ndarray:
    """(n, robots, 7): per row and robot [x_i, y_i, theta_i, v_i, omega_i, wheel_r, wheel_l]
    (m, m, rad, m/s, rad/s, rad/s, rad/s)."""
    f = _motion_function(model)
    n, robots = len(q), len(load_model(model).chain.robot_parameters)
    if not n:
        return np.zeros((0, robots, 7))
    out = np.asarray(f.map(n)(np.asarray(q, float).T, np.asarray(eta, float).T, np.asarray(p, float)))
    return out.T.reshape(n, robots, 7)
