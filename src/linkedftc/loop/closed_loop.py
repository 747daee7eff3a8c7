"""One step of the whole closed loop as a single CasADi SX function (Section 3, Fig. 2).

``build_step(structure)`` composes, from the generated functions, for a bank of N laws:

1. measurement: q_m = q + n_q, eta_m = eta + n_eta (noise held over the step);
2. the controller of :mod:`.control`: costs (60), (63), switching (64)-(65), the kinematic
   law (46) and the dynamic laws (52), the allocation within torque limits;
3. the plant (7), (50) with tau = sigma_true u (19), the reconstruction filters (59) and the
   monitor states integrated together by one fixed-step RK4 step, u held over the step.  The
   plant has its own parameter input (a scenario's [plant] table: plant-model mismatch); the
   laws, filters and monitor use the scenario's p.

This is the continuous controller: it acts at every integration step dt.  With a [sampling]
table the controller is digital instead (:mod:`.digital`): it acts every T_s on sampled,
possibly delayed, measurements, and ``build_step`` hands over to it.

The filter (59) for model k is realised as eta_hat_k' = -gamma (eta_hat_k - eta_m) + F0 +
G sigma_k u, with F0 = -M1bar^-1 (M2bar eta_m + Ebar): the sum of gamma/(s+gamma)[eta] and
1/(s+gamma)[...] of (59) in one state, started at eta_hat_k(0) = eta_m(0) so that the
reconstruction error starts at zero.

Every size and name — q, eta, the wheels, the measured signals, the links whose jackknife
stops a run — is the model's, read from its manifest (``LoopStructure.chain``); the runtime
holds no model algebra.  A model for which no tracking law is derived (the paper's needs two
robots and an on-axle hinge: the manifest's ``kinematic_law``) builds no step (:func:`check_law`).

Every number (parameters, gains, gamma, T_min, dt, monitor constants, reference parameters)
is an input ``P``; only the structure (model, the bank's patterns, monitor, reference kind,
noise on/off) shapes the code, so one compilation serves a whole sweep.  The bank is
structural because its zeros then vanish from the code (a failed wheel's column is never
computed), which makes a step markedly cheaper.
"""

from __future__ import annotations

import casadi as ca

from ..errors import UsageError
from ..model.generated import load_model, model_chain
from .control import bank_sigmas, control, filter_terms, reference_at, split
from .digital import build_sampled_step
from .monitors import MONITORS
from .plant import applied_torques, log_row, measured, plant_rate, rk4, stop_status
from .slip import slip_terms
from .structure import LoopStructure


def check_law(model: str) -> None:
    """Refuse a model that no tracking law can run (the paper's law (25)-(52) needs two robots
    and an on-axle hinge), with its manifest's reason."""
    if (why := model_chain(model).law_problem()) is not None:
        raise UsageError(f"model '{model}': {why}")


def build_step(st: LoopStructure) -> ca.Function:
    """The closed-loop step: (X, P, t, U) -> (X_next, log row, [status, switched])."""
    check_law(st.model)
    if st.sampled:
        return build_sampled_step(st)
    f = load_model(st.model)
    N, L, XL = st.n_laws, st.p_layout, st.x_layout
    n_eta = st.n_eta
    mon = MONITORS[st.monitor]
    X, P, t, U = ca.SX.sym("X", st.n_X), ca.SX.sym("P", st.n_P), ca.SX.sym("t"), ca.SX.sym("U", st.n_u)
    p = P[L["p"]]
    p_plant = P[L["p_plant"]] if st.plant_mismatch else p  # the simulated plant's ([plant]: mismatch)
    gamma, dt, Pmon = P[L["gamma"]], P[L["dt"]], P[L["monitor"]]
    sigmas = bank_sigmas(st)
    q, eta = X[XL["q"]], X[XL["eta"]]
    eta_hat = split(X[XL["eta_hat"]], n_eta, N)
    mu = split(X[XL["mu"]], mon.n_states, N)
    active, since = X[XL["active"]], X[XL["since"]]
    ref = reference_at(st, t, P)
    q_m, eta_m = measured(st, q, eta, U)
    c = control(st, f, P, ref, q_m, eta_m, eta_hat, mu, X[XL["xi"]], active, since, dt)
    u = c.u
    tau = applied_torques(st, U, u)

    # Plant (7), (50), filters (59) and monitor states: one RK4 step with u held.
    ZL = {k: XL[k] for k in ("q", "eta", "eta_hat", "mu")}

    def rhs(Z):
        qq, ee = Z[ZL["q"]], Z[ZL["eta"]]
        hats = split(Z[ZL["eta_hat"]], n_eta, N)
        mus = split(Z[ZL["mu"]], mon.n_states, N)
        if st.filter_inputs == "sampled":
            es, F0s, Gs = eta_m, c.F0, c.G
        else:
            qs, es = measured(st, qq, ee, U)
            _, F0s, Gs = filter_terms(f, p, qs, es)
        d_hat = [-gamma * (hats[k] - es) + F0s + Gs @ sigmas[k] @ u for k in range(N)]
        d_mu = [mon.rate(ca.sumsqr(es - hats[k]), mus[k], Pmon) for k in range(N)] if mon.n_states else []
        return ca.vertcat(plant_rate(f, qq, ee, tau, p_plant), *d_hat, *d_mu)

    Z_next = rk4(rhs, ca.vertcat(q, eta, *eta_hat, *mu), dt)
    slip_state, slip_log = slip_terms(st, f, P, X, q, eta, tau, p_plant, dt)
    X_next = ca.vertcat(Z_next, c.xi_next, *slip_state, c.new_active, ca.if_else(c.switch, dt, since + dt))
    log = log_row(st, f, P, t, q, eta, ref, tau, c.new_active, c.eta_c, c.J, c.report, slip_log, u)
    return ca.Function("lf_step", [X, P, t, U], [X_next, log, ca.vertcat(stop_status(st, q, ref), c.switch)],
                       ["X", "P", "t", "U"], ["X_next", "log", "flags"], {"cse": True})
