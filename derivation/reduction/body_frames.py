"""A long chain's reduced dynamics in the robots' own frames (issue 19.3): M1bar, Bbar and the velocity
terms hbar = M2bar eta + Ebar of (17), each a short sum over the robots, for the compiled step.

Robot i moves at (v_i, omega_i), both linear in eta = [v_N, omega_1] by the chain's sweeps over its
links (:func:`robot_rates`, the recursion of structured.py's docstring).  Every rigid body moves with
one robot's frame, on its heading line: robot i's own body (centre C_i = P_i + a_i h_i) with frame i,
link i (centre L_i = P_{i+1} + d_i/2 h_{i+1}, fixed to robot i+1 as the paper's link is to Robot 2)
with frame i+1.  A point P_j + l h_j moves at v_j h_j + l omega_j h_j', h_j' = (-sin, cos) theta_j, so
frame j's kinetic energy is (m_j v_j^2 + J_j omega_j^2) / 2, with its mass m_j and its inertia about
P_j, J_j = sum (m l^2 + I) (no cross term: h . h' = 0); at eta_dot = 0 such a point accelerates at
(vdot_j - l omega_j^2) h_j + (v_j omega_j + l omega_dot_j) h_j', where the frame's first moment
s_j = sum m l enters.  By virtual power with the partial velocities a_j = dv_j/deta, b_j = domega_j/deta:

    M1bar = sum_j m_j a_j a_j^T + J_j b_j b_j^T
    hbar  = sum_j a_j (m_j vdot_j - s_j omega_j^2) + b_j (s_j v_j omega_j + J_j omega_dot_j)
            + Bbar diag(c) Bbar^T eta                        (the wheels' viscous friction c)
    Bbar[:, wheel j r / j l] = (a_j +- b_j b_j) / r_j       (W_jr/l = P_j +- b_j n_j rolls at v_j +- b_j omega_j)

with vdot_j, omega_dot_j the rates of v_j, omega_j along qdot = S eta at eta_dot = 0 (one forward
derivative of the sweeps).  The world-frame virtual power over the points (structured.py) gives the
same three at about 1.5 times the operations; ``derive`` checks that the two agree at random points
(structured_checks.py), and ``verify --model`` checks M1bar and the right-hand side against Lagrange's
M and E projected (checks/chain/structured_verify.py).
"""

from __future__ import annotations

import casadi as ca

from ..description.chain import ChainModel


def robot_rates(model: ChainModel, q: ca.SX, eta: ca.SX, p: dict[str, ca.SX]) -> tuple[list, list, list]:
    """(theta_i, v_i, omega_i) of every robot i = 1..N (lists, robot 1 first) by the sweeps over the links
    (structured.py's docstring); ``p``: parameter by name."""
    N = model.n_robots
    theta = [q[2 + N - i] for i in range(1, N + 1)]  # theta[i-1] = theta_i (q = [x, y, theta_N..theta_1])
    vN, om1 = eta[0], eta[1]
    f, g = [ca.SX(0)], [ca.SX(1)]  # omega_1 = 0 v_1 + 1 omega_1
    cs = []
    for i in range(1, N):  # link i: robot i+1 behind robot i
        lk = model.links[i - 1]
        phi = theta[i - 1] - theta[i]
        c, s, d = ca.cos(phi), ca.sin(phi), p[lk.d.name]
        cs.append((c, s, d))
        if lk.e is None:
            f.append(s / (d * c))
            g.append(ca.SX(0))
        else:
            e = p[lk.e.name]
            den = d * (c + e * f[-1] * s)
            f.append((s - e * f[-1] * c) / den)
            g.append(-e * g[-1] / den)
    v, omega = [ca.SX(0)] * N, [ca.SX(0)] * N
    v[N - 1] = vN
    for i in range(N, 1, -1):  # robot i: omega_i from v_i, then v_{i-1} through link i-1
        omega[i - 1] = f[i - 1] * v[i - 1] + g[i - 1] * om1
        c, s, d = cs[i - 2]
        v[i - 2] = c * v[i - 1] + d * s * omega[i - 1]
    omega[0] = om1
    return theta, v, omega


def frame_inertias(model: ChainModel, p: dict[str, ca.SX]) -> list[tuple[ca.SX, ca.SX, ca.SX]]:
    """(mass m_j, first moment s_j, inertia J_j about P_j) of every robot's frame j = 1..N, from the
    bodies that move with it (module docstring)."""
    out = [[ca.SX(0), ca.SX(0), ca.SX(0)] for _ in model.robots]

    def add(j: int, m: ca.SX, offset: ca.SX, inertia: ca.SX) -> None:
        out[j][0] += m
        out[j][1] += m * offset
        out[j][2] += m * offset * offset + inertia

    for j, rb in enumerate(model.robots):  # C_j = P_j + a_j h_j
        add(j, p[rb.m.name], p[rb.a.name], p[rb.Im.name])
    for i, lk in enumerate(model.links):  # link i+1 (0-based i): L = P_{i+2} + d/2 h_{i+2}, frame i+2
        if lk.mass is not None or lk.inertia is not None:
            add(i + 1, p[lk.mass.name] if lk.mass is not None else ca.SX(0), p[lk.d.name] / 2,
                p[lk.inertia.name] if lk.inertia is not None else ca.SX(0))
    return [(m, s, J) for m, s, J in out]


def body_frame_dynamics(model: ChainModel, q: ca.SX, eta: ca.SX, p: dict[str, ca.SX]) -> dict[str, ca.SX]:
    """M1bar, Bbar, hbar = M2bar eta + Ebar (17), (18) in the robots' frames (module docstring), and
    ``along`` = qdot = S eta."""
    N = model.n_robots
    theta, v, omega = robot_rates(model, q, eta, p)
    along = ca.vertcat(v[N - 1] * ca.cos(theta[N - 1]), v[N - 1] * ca.sin(theta[N - 1]), *reversed(omega))
    V, W = ca.vertcat(*v), ca.vertcat(*omega)
    a, b = ca.jacobian(V, eta), ca.jacobian(W, eta)  # N x 2: the partial velocities (v, omega linear in eta)
    vdot, omega_dot = ca.jtimes(V, q, along), ca.jtimes(W, q, along)  # along qdot = S eta, eta_dot = 0
    M1bar, hbar = ca.SX(2, 2), ca.SX(2, 1)
    for j, (m, s, J) in enumerate(frame_inertias(model, p)):
        aj, bj = a[j, :].T, b[j, :].T
        M1bar += m * (aj @ aj.T) + J * (bj @ bj.T)
        hbar += aj * (m * vdot[j] - s * W[j] ** 2) + bj * (s * V[j] * W[j] + J * omega_dot[j])
    cols = []
    for wheel in model.wheels:  # "1r", "1l", ...: W_jr = P_j + b_j n_j rolls at (v_j + b_j omega_j) / r_j
        j, side = int(wheel[:-1]) - 1, 1 if wheel[-1] == "r" else -1
        rb = model.robots[j]
        cols.append((a[j, :] + side * p[rb.b.name] * b[j, :]).T / p[rb.r.name])
    Bbar = ca.horzcat(*cols)
    c = ca.vertcat(*[p[cf.name] if cf is not None else 0 for rb in model.robots for cf in rb.friction])
    hbar += Bbar @ (c * (Bbar.T @ eta))
    return {"M1bar": M1bar, "Bbar": Bbar, "hbar": hbar, "along": along}


__all__ = ["body_frame_dynamics", "frame_inertias", "robot_rates"]
