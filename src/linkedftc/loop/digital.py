"""The closed loop with a digital controller (issue 10, item 4): a [sampling] table.

The controller — costs (63), switching (64)-(65), the laws (46), (52), the allocation, the
reconstruction filters (59) and the monitor's states — acts every T_s = n_s dt, at the steps
whose time is a whole number of periods, on the measurement sampled there; its torques are
held until the next sample.  The plant is integrated every dt by RK4 with the held torques, so
the inter-sample motion is as exact as in the continuous loop.

Delay.  With ``delay = d`` samples the controller at sample k sees the measurement y_(k-d) of d
periods before (the robots at rest at y_0 before the start).  The filters and costs then live in
the time of that measurement: at sample k the filters hold eta_hat(t_(k-d)), the cost compares
it with y_(k-d), and the filters advance to t_(k-d+1) with the torque that was applied over
[t_(k-d), t_(k-d+1)], u_(k-d), kept in a buffer.  So identification stays consistent under the
delay: a model is never charged for the lag of the sensor.  The reference is read at t_k (it is
known in advance); the delay is not compensated.

Exact discretisation of the filters for the hold.  Between samples the filter of model k,
eta_hat' = -gamma (eta_hat - eta_m) + F0 + G sigma_k u, has every input held (eta_m, F0 and G of
the sample, u held), so over one period T_s it is solved exactly, not by Euler:

    eta_hat(T_s) = c + exp(-gamma T_s) (eta_hat - c),   c = eta_m + (F0 + G sigma_k u) / gamma.

The memory monitor's mu' = -lambda mu + |eta_m - eta_hat(s)|^2 is then integrated exactly too
(monitors.py), with eta_m - eta_hat(s) = a + b exp(-gamma s), a = eta_m - c, b = c - eta_hat.
The flat law's integrators advance exactly over T_s (control.kinematic_law).

The step is one CasADi function per dt whose controller part is a conditional call (CasADi's
Switch, a C ``if`` in the generated code): the controller's code runs only at the samples, so a
digital loop is cheaper per step than a continuous one.  As T_s -> dt it tends to the continuous
loop with the filters fed the measurement of the step's start (tests/test_digital.py measures
the convergence).
"""

from __future__ import annotations

import casadi as ca

from ..model.generated import load_model
from .control import bank_sigmas, control, reference_at, split
from .monitors import MONITORS
from .plant import applied_torques, log_row, measured, plant_rate, rk4, stop_status
from .slip import slip_terms
from .structure import LoopStructure


def _symbols(st: LoopStructure):
    return ca.SX.sym("X", st.n_X), ca.SX.sym("P", st.n_P), ca.SX.sym("t"), ca.SX.sym("U", st.n_u)


def _block(st: LoopStructure) -> slice:
    """The part of X that only the controller changes: filters, monitor, xi, held outputs, buffers."""
    XL = st.x_layout
    return slice(XL["eta_hat"].start, XL["u_delayed"].stop)


def held_filters_step(mon, Pmon, gamma, T, eta_m, F0, G, sigmas, u, eta_hat, mu) -> tuple[list, list]:
    """(eta_hat_k, mu_k) one period T on, solved exactly with eta_m, F0, G and u held over it."""
    decay = ca.exp(-gamma * T)
    hats, mus = [], []
    for k, sigma in enumerate(sigmas):
        target = eta_m + (F0 + G @ sigma @ u) / gamma  # c of the exact solution
        hats.append(target + decay * (eta_hat[k] - target))
        if mon.n_states:
            a, b = eta_m - target, target - eta_hat[k]
            mus.append(mon.exact_step(ca.sumsqr(a), ca.dot(a, b), ca.sumsqr(b), gamma, mu[k], Pmon, T))
    return hats, mus


def controller_function(st: LoopStructure, f) -> ca.Function:
    """At a sample: (X, P, t, U) -> (the controller's block of X one period on, active, since, switched)."""
    X, P, t, U = _symbols(st)
    XL, L, N, n_eta = st.x_layout, st.p_layout, st.n_laws, st.n_eta
    n_y, n_w, d = st.n_q + n_eta, st.n_wheels, st.sampling_delay
    mon = MONITORS[st.monitor]
    T = P[L["n_s"]] * P[L["dt"]]
    gamma, Pmon = P[L["gamma"]], P[L["monitor"]]
    y_now = ca.vertcat(*measured(st, X[XL["q"]], X[XL["eta"]], U))
    y_buf, u_buf = X[XL["y_delayed"]], X[XL["u_delayed"]]
    y = y_buf[:n_y] if d else y_now  # y_(k-d)
    q_m, eta_m = y[:st.n_q], y[st.n_q:]
    eta_hat = split(X[XL["eta_hat"]], n_eta, N)
    mu = split(X[XL["mu"]], mon.n_states, N)
    active, since = X[XL["active"]], X[XL["since"]]
    c = control(st, f, P, reference_at(st, t, P), q_m, eta_m, eta_hat, mu, X[XL["xi"]], active, since, T)
    u_then = u_buf[:n_w] if d else c.u  # the torque applied over [t_(k-d), t_(k-d+1)]
    hats, mus = held_filters_step(mon, Pmon, gamma, T, eta_m, c.F0, c.G, bank_sigmas(st), u_then, eta_hat, mu)
    held = ca.vertcat(c.u, c.eta_c, *c.J, *c.report)
    y_next = ca.vertcat(y_buf[n_y:], y_now) if d else ca.SX(0, 1)
    u_next = ca.vertcat(u_buf[n_w:], c.u) if d else ca.SX(0, 1)
    block = ca.vertcat(*hats, *mus, c.xi_next, held, y_next, u_next)
    return ca.Function("lf_sample", [X, P, t, U], [block, c.new_active, ca.if_else(c.switch, T, since + T), c.switch])


def hold_function(st: LoopStructure) -> ca.Function:
    """Between samples: the controller's block, the active law and the time since the switch unchanged."""
    X, P, t, U = _symbols(st)
    XL = st.x_layout
    return ca.Function("lf_hold", [X, P, t, U], [X[_block(st)], X[XL["active"]], X[XL["since"]], ca.SX(0)])


def plant_function(st: LoopStructure, f) -> ca.Function:
    """Every dt: (X, P, t, U, the controller's new block, the active law) -> (q and eta one step on,
    the slip check's state, the log row, the stop status), with the held torques."""
    X, P, t, U = _symbols(st)
    XL, L, n_eta, n_w = st.x_layout, st.p_layout, st.n_eta, st.n_wheels
    block, active = ca.SX.sym("block", _block(st).stop - _block(st).start), ca.SX.sym("active")
    start = XL["held"].start - _block(st).start
    held = block[start:start + XL["held"].stop - XL["held"].start]
    u, eta_c = held[:n_w], held[n_w:n_w + n_eta]
    J = list(ca.vertsplit(held[n_w + n_eta:n_w + n_eta + st.n_laws]))
    report = list(ca.vertsplit(held[n_w + n_eta + st.n_laws:]))
    p = P[L["p"]]
    p_plant = P[L["p_plant"]] if st.plant_mismatch else p
    dt, q, eta = P[L["dt"]], X[XL["q"]], X[XL["eta"]]
    tau = applied_torques(st, U, u)
    Z_next = rk4(lambda Z: plant_rate(f, Z[:st.n_q], Z[st.n_q:], tau, p_plant), ca.vertcat(q, eta), dt)
    slip_state, slip_log = slip_terms(st, f, P, X, q, eta, tau, p_plant, dt)
    ref = reference_at(st, t, P)
    log = log_row(st, f, P, t, q, eta, ref, tau, active, eta_c, J, report, slip_log, u)
    return ca.Function("lf_plant", [X, P, t, U, block, active],
                       [Z_next, ca.vertcat(*slip_state), log, stop_status(st, q, ref)], {"cse": True})


def build_sampled_step(st: LoopStructure) -> ca.Function:
    """The step (X, P, t, U) -> (X_next, log row, [status, switched]) of a digital controller."""
    f = load_model(st.model)
    XL, L = st.x_layout, st.p_layout
    sample = ca.Function.conditional("lf_controller", [hold_function(st)], controller_function(st, f))
    X, P, t, U = ca.MX.sym("X", st.n_X), ca.MX.sym("P", st.n_P), ca.MX.sym("t"), ca.MX.sym("U", st.n_u)
    phase = X[XL["phase"]]
    block, active, since, switch = sample(phase < 0.5, X, P, t, U)  # phase 0: a sample
    qe_next, slip_next, log, status = plant_function(st, f)(X, P, t, U, block, active)
    phase_next = ca.if_else(phase + 1.5 > P[L["n_s"]], 0, phase + 1)
    X_next = ca.vertcat(qe_next, block, phase_next, slip_next, active, since)
    return ca.Function("lf_step", [X, P, t, U], [X_next, log, ca.vertcat(status, switch)],
                       ["X", "P", "t", "U"], ["X_next", "log", "flags"])
