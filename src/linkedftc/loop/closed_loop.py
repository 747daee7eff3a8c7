"""One step of the whole closed loop as a single CasADi SX function (Section 3, Fig. 2).

``build_step(structure)`` composes, from the generated functions, for a bank of N laws:

1. measurement: q_m = q + n_q, eta_m = eta + n_eta (noise held over the step);
2. costs J_k of the monitor from eta_tilde_k = eta_m - eta_hat_k (60), (63);
3. switching (64)-(65): the arg-min law replaces the active one when the waiting time T_min
   has passed since the last switch and it beats the active cost by the hysteresis
   (J_best (1 + h_factor) + h_margin < J_active; both 0 by default: plain arg-min);
4. the kinematic law eta_c (46), its exact derivative and f_eta of (52) (all three emitted by
   the derivation), and the dynamic law (52) of every model, u_k = G_k^+ (-k4 eta_e -
   T_alpha^T f_eta + M1bar^-1 M2bar eta + M1bar^-1 Ebar + eta_c_dot) with G_k = M1bar^-1 Bbar
   sigma_k and G^+ = G^T (G G^T)^-1 written out, so that a failed wheel gets exactly zero torque;
5. the plant (7), (50) with tau = sigma_true u (19), the reconstruction filters (59) and the
   monitor states integrated together by one fixed-step RK4 step, u held over the step.  The
   plant has its own parameter input (a scenario's [plant] table: plant-model mismatch); the
   laws, filters and monitor use the scenario's p.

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

import math

import casadi as ca

from ..errors import UsageError
from ..model.generated import load_model, model_chain
from ..model.laws import Law
from .allocation import allocation_report, clip_allocation, exact_allocation, rpi_allocation
from .monitors import MONITORS
from .reference import REF_NAMES, reference_signals
from .structure import LOGGED_REFERENCE, STATUS_HEADING, LoopStructure, jackknife_status


def inv2(A: ca.SX) -> ca.SX:
    """Inverse of a 2x2 matrix, written out (numeric at run time; never symbolic in SymPy)."""
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    return ca.vertcat(ca.horzcat(A[1, 1], -A[0, 1]), ca.horzcat(-A[1, 0], A[0, 0])) / det


def inverse(A: ca.SX) -> ca.SX:
    """A^-1 of a small square matrix: written out for 2x2 (eta of every chain has two entries)."""
    return inv2(A) if A.shape == (2, 2) else ca.inv(A)


def right_inverse(G: ca.SX) -> ca.SX:
    """G^+ = G^T (G G^T)^-1 for a G (n_eta x n_wheels) of full row rank (52)."""
    return G.T @ inverse(G @ G.T)


def _select(index: ca.SX, items: list[ca.SX]) -> ca.SX:
    out = items[-1]
    for k in range(len(items) - 2, -1, -1):
        out = ca.if_else(index == k, items[k], out)
    return out


def _split(v: ca.SX, n: int, k: int) -> list[ca.SX]:
    """``v`` cut into ``k`` consecutive pieces of ``n`` entries."""
    return [v[n * j: n * (j + 1)] for j in range(k)]


def kinematic_law(f, law: Law, q_m, eta_m, xi, ref, k, p, dt):
    """(eta_c, eta_c_dot, (T_alpha, f_eta) of (52)'s cross term or None, xi at the next step) of ``law``.

    The paper's law (46) has no states and its cross term; every other law has none of that
    term.  The flat law's states are N integrators, xi_dot = [xi_2, ..., xi_N, u]
    (derivation/flat_law.py): with u held over the step, as the torques are, the chain of
    integrators is advanced exactly, xi_k(t + dt) = sum_j xi_{k+j} dt^j / j! + u dt^(N-k+1) / (N-k+1)!.
    """
    fn = law.functions
    if law.is_paper:  # in the order the paper's runs have always built it
        eta_c, eta_c_dot = f["eta_c"](q_m, ref, k, p), f["eta_c_dot"](q_m, eta_m, ref, k, p)
        return eta_c, eta_c_dot, (f["T_alpha"](q_m, ref, p), f["f_eta"](q_m, ref, k, p)), ca.SX(0, 1)
    eta_c = f[fn["eta_c"]](q_m, xi, ref, k, p)
    eta_c_dot = f[fn["eta_c_dot"]](q_m, eta_m, xi, ref, k, p)
    n = xi.numel()
    if n == 0:
        return eta_c, eta_c_dot, None, ca.SX(0, 1)
    u = f[fn["xi_dot"]](q_m, xi, ref, k, p)[n - 1]
    chain = [*ca.vertsplit(xi), u]
    xi_next = [sum(chain[i + j] * dt**j / math.factorial(j) for j in range(n - i + 1)) for i in range(n)]
    return eta_c, eta_c_dot, None, ca.vertcat(*xi_next)


def check_law(model: str) -> None:
    """Refuse a model that no tracking law can run (the paper's law (25)-(52) needs two robots
    and an on-axle hinge), with its manifest's reason."""
    if (why := model_chain(model).law_problem()) is not None:
        raise UsageError(f"model '{model}': {why}")


def build_step(st: LoopStructure) -> ca.Function:
    """The closed-loop step: (X, P, t, U) -> (X_next, log row, [status, switched])."""
    check_law(st.model)
    f, chain = load_model(st.model), st.chain
    N, L, XL, UL = st.n_laws, st.p_layout, st.x_layout, st.u_layout
    n_q, n_eta = st.n_q, st.n_eta
    mon = MONITORS[st.monitor]
    X, P, t, U = ca.SX.sym("X", st.n_X), ca.SX.sym("P", st.n_P), ca.SX.sym("t"), ca.SX.sym("U", st.n_u)
    p, gains = P[L["p"]], P[L["k"]]
    p_plant = P[L["p_plant"]] if st.plant_mismatch else p  # the simulated plant's ([plant]: mismatch)
    gamma, T_min, dt = P[L["gamma"]], P[L["T_min"]], P[L["dt"]]
    Pmon, (h_factor, h_margin) = P[L["monitor"]], ca.vertsplit(P[L["hysteresis"]])
    sigmas = [ca.diag(ca.SX(ca.DM(sigma))) for sigma in st.bank]
    q, eta = X[XL["q"]], X[XL["eta"]]
    eta_hat = _split(X[XL["eta_hat"]], n_eta, N)
    mu = _split(X[XL["mu"]], mon.n_states, N)
    active, since = X[XL["active"]], X[XL["since"]]
    if st.noisy:
        noise_q, noise_eta = U[UL["n_q"]], U[UL["n_eta"]]
    else:
        noise_q, noise_eta = ca.SX.zeros(n_q), ca.SX.zeros(n_eta)
    sigma_true = ca.diag(U[UL["sigma"]])
    law = st.tracking_law
    ref = reference_signals(st.reference, t, P[L["ref"]], order=max(law.ref_order, 2))  # order 2: (22)-(24)
    q_m, eta_m = q + noise_q, eta + noise_eta

    # (63)-(65): costs, arg-min and the waiting time.
    J = [mon.cost(ca.sumsqr(eta_m - eta_hat[k]), mu[k], Pmon) for k in range(N)]
    best, J_best = ca.SX(0), J[0]
    for k in range(1, N):
        better = J[k] < J_best
        best, J_best = ca.if_else(better, k, best), ca.if_else(better, J[k], J_best)
    J_active = _select(active, J)
    switch = ca.logic_and(ca.logic_and(since + 0.5 * dt >= T_min, best != active),
                          J_best * (1 + h_factor) + h_margin < J_active)
    new_active = ca.if_else(switch, best, active)

    # The kinematic law (its gains first, as many as the manifest names) and the dynamic laws
    # (52) (the gain after them, k4).
    n_kin = len(law.gains)
    k_kin, k4 = gains[:n_kin], gains[n_kin]
    xi = X[XL["xi"]]
    eta_c, eta_c_dot, cross, xi_next = kinematic_law(f, law, q_m, eta_m, xi, ref, k_kin, p, dt)

    def filter_terms(qq, ee):
        M1inv = inverse(f["M1bar"](qq, p))
        return M1inv, -M1inv @ (f["M2bar"](qq, ee, p) @ ee + f["Ebar"](qq, ee, p)), M1inv @ f["Bbar"](qq, p)

    M1inv, F0, G = filter_terms(q_m, eta_m)
    if cross is not None:
        T_alpha, f_eta = cross
        v = -k4 * (eta_m - eta_c) - T_alpha.T @ f_eta - F0 + eta_c_dot
    else:  # an input-output linearising law: no Lyapunov cross term (tracking_laws.py)
        v = -k4 * (eta_m - eta_c) - F0 + eta_c_dot
    laws = [right_inverse(G @ s) @ v for s in sigmas]
    u = _select(new_active, laws)
    report = []
    if st.allocation:  # torque limits (issue 10): the active law's request within them
        tau_max, G_k = P[L["tau_max"]], _select(new_active, [G @ s for s in sigmas])
        if st.allocation == "clip":
            u = clip_allocation(u, tau_max)
        else:
            working = _select(new_active, [ca.SX(ca.DM(sigma)) for sigma in st.bank])
            u = (rpi_allocation if st.allocation == "rpi" else exact_allocation)(G_k, v, working, tau_max)
        report = list(allocation_report(G_k, v, u, tau_max))
    tau = sigma_true @ u  # (19)
    if st.stuck:  # motors stuck at a constant torque (their sigma_true is 0): scenarios/faults.py
        tau = tau + U[UL["tau_stuck"]]

    # Plant (7), (50), filters (59) and monitor states: one RK4 step with u held.
    ZL = {k: XL[k] for k in ("q", "eta", "eta_hat", "mu")}

    def rhs(Z):
        qq, ee = Z[ZL["q"]], Z[ZL["eta"]]
        hats = _split(Z[ZL["eta_hat"]], n_eta, N)
        mus = _split(Z[ZL["mu"]], mon.n_states, N)
        if st.filter_inputs == "sampled":
            es, F0s, Gs = eta_m, F0, G
        else:
            es = ee + noise_eta
            _, F0s, Gs = filter_terms(qq + noise_q, es)
        d_hat = [-gamma * (hats[k] - es) + F0s + Gs @ sigmas[k] @ u for k in range(N)]
        d_mu = [mon.rate(ca.sumsqr(es - hats[k]), mus[k], Pmon) for k in range(N)] if mon.n_states else []
        return ca.vertcat(f["S"](qq, p_plant) @ ee, f["eta_dot"](qq, ee, tau, p_plant), *d_hat, *d_mu)

    Z = ca.vertcat(q, eta, *eta_hat, *mu)
    k1_ = rhs(Z)
    k2_ = rhs(Z + dt / 2 * k1_)
    k3_ = rhs(Z + dt / 2 * k2_)
    k4_ = rhs(Z + dt * k3_)
    Z_next = Z + dt / 6 * (k1_ + 2 * k2_ + 2 * k3_ + k4_)
    X_next = ca.vertcat(Z_next, xi_next, new_active, ca.if_else(switch, dt, since + dt))

    # The geometric stops, on the state at the start of the step: the jackknife of each link
    # (Lemma 1: |theta_i - theta_{i+1}| < pi/2) and the heading error of the tracked robot
    # (cos(theta_N - theta_d) > 0).  Status 1 (a non-finite new state or log row) is tested by
    # the loops themselves (loop.c, VirtualMachineLoop): CasADi simplifies every symbolic test
    # of it, such as s - s != 0, to a constant.
    at = {name: q[i] for i, name in enumerate(chain.coordinates)}
    theta_d = ref[REF_NAMES.index("theta_d")]
    status = ca.if_else(ca.cos(at[law.tracked_heading] - theta_d) <= 0, STATUS_HEADING, 0)
    for link, front, rear in reversed(chain.link_headings):
        status = ca.if_else(ca.fabs(at[front] - at[rear]) >= ca.pi / 2, jackknife_status(link), status)
    logged_ref = [ref[REF_NAMES.index(name)] for name in LOGGED_REFERENCE]
    own = [] if chain.tracks_q(law) else [f[law.functions["output"]](q, k_kin, p)]
    log = ca.vertcat(t, q, eta, *logged_ref, *own, tau, new_active + 1, eta_c, *J, *report)
    return ca.Function("lf_step", [X, P, t, U], [X_next, log, ca.vertcat(status, switch)],
                       ["X", "P", "t", "U"], ["X_next", "log", "flags"], {"cse": True})
