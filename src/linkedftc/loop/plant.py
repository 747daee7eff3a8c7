"""The parts of a closed-loop step that every controller shares: the measurement, the applied
torques, the plant (7), (50) and its RK4 step, the geometric stops and the logged row.

:mod:`.closed_loop` (continuous controller) and :mod:`.digital` (sampled controller) compose
them around :func:`linkedftc.loop.control.control`.
"""

from __future__ import annotations

import casadi as ca

from .reference import REF_NAMES
from .structure import LOGGED_REFERENCE, STATUS_HEADING, LoopStructure, jackknife_status


def applied_torques(st: LoopStructure, U, u) -> ca.SX:
    """tau = sigma_true u (19), plus the torques of motors stuck at a constant (scenarios/faults.py)."""
    tau = ca.diag(U[st.u_layout["sigma"]]) @ u
    return tau + U[st.u_layout["tau_stuck"]] if st.stuck else tau


def measured(st: LoopStructure, q, eta, U):
    """(q_m, eta_m): the state plus the step's sensor noise."""
    if not st.noisy:
        return q, eta
    return q + U[st.u_layout["n_q"]], eta + U[st.u_layout["n_eta"]]


def plant_rate(f, q, eta, tau, p_plant) -> ca.SX:
    """(q_dot, eta_dot) of the plant (7), (50)."""
    return ca.vertcat(f["S"](q, p_plant) @ eta, f["eta_dot"](q, eta, tau, p_plant))


def rk4(rhs, Z, dt):
    """One classical Runge-Kutta step of Z' = rhs(Z)."""
    k1_ = rhs(Z)
    k2_ = rhs(Z + dt / 2 * k1_)
    k3_ = rhs(Z + dt / 2 * k2_)
    k4_ = rhs(Z + dt * k3_)
    return Z + dt / 6 * (k1_ + 2 * k2_ + 2 * k3_ + k4_)


def stop_status(st: LoopStructure, q, ref) -> ca.SX:
    """The geometric stops, on the state at the start of the step: the jackknife of each link
    (Lemma 1: |theta_i - theta_{i+1}| < pi/2) and the heading error of the tracked robot
    (cos(theta_N - theta_d) > 0).  Status 1 (a non-finite new state or log row) is tested by
    the loops themselves (loop.c, VirtualMachineLoop): CasADi simplifies every symbolic test
    of it, such as s - s != 0, to a constant."""
    chain, law = st.chain, st.tracking_law
    at = {name: q[i] for i, name in enumerate(chain.coordinates)}
    theta_d = ref[REF_NAMES.index("theta_d")]
    status = ca.if_else(ca.cos(at[law.tracked_heading] - theta_d) <= 0, STATUS_HEADING, 0)
    for link, front, rear in reversed(chain.link_headings):
        status = ca.if_else(ca.fabs(at[front] - at[rear]) >= ca.pi / 2, jackknife_status(link), status)
    return status


def log_row(st: LoopStructure, f, P, t, q, eta, ref, tau, active, eta_c, J, report, slip, u=None) -> ca.SX:
    """The logged row, in the order of ``LoopStructure.log_groups`` (``u``: the commanded torques,
    logged with ``log_commanded``)."""
    law, L = st.tracking_law, st.p_layout
    logged_ref = [ref[REF_NAMES.index(name)] for name in LOGGED_REFERENCE]
    k_kin = P[L["k"]][:len(law.gains)]
    own = [] if st.chain.tracks_q(law) else [f[law.functions["output"]](q, k_kin, P[L["p"]])]
    commanded = [u] if st.log_commanded else []
    return ca.vertcat(t, q, eta, *logged_ref, *own, tau, active + 1, eta_c, *J, *report, *slip, *commanded)
