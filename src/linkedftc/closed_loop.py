"""One step of the whole closed loop as a single CasADi SX function (Section 3, Fig. 2).

``build_step(structure)`` composes, from the generated functions, for a bank of N laws:

1. measurement: q_m = q + n_q, eta_m = eta + n_eta (noise held over the step);
2. costs J_k of the monitor from eta_tilde_k = eta_m - eta_hat_k (60), (63);
3. switching (64)-(65): the arg-min law replaces the active one when the waiting time T_min
   has passed since the last switch and it beats the active cost by the hysteresis
   (J_best (1 + h_factor) + h_margin < J_active; both 0 by default: plain arg-min);
4. the kinematic law eta_c (46), its exact derivative, and the dynamic law (52) of every
   model, u_k = G_k^+ (-k4 eta_e - T_alpha^T f_eta + M1bar^-1 M2bar eta + M1bar^-1 Ebar +
   eta_c_dot) with G_k = M1bar^-1 Bbar sigma_k and G^+ = G^T (G G^T)^-1 written out, so that a
   failed wheel gets exactly zero torque;
5. the plant (7), (50) with tau = sigma_true u (19), the reconstruction filters (59) and the
   monitor states integrated together by one fixed-step RK4 step, u held over the step.

The filter (59) for model k is realised as eta_hat_k' = -gamma (eta_hat_k - eta_m) + F0 +
G sigma_k u, with F0 = -M1bar^-1 (M2bar eta_m + Ebar): the sum of gamma/(s+gamma)[eta] and
1/(s+gamma)[...] of (59) in one state, started at eta_hat_k(0) = eta_m(0) so that the
reconstruction error starts at zero.

Every number (parameters, gains, gamma, T_min, dt, monitor constants, reference parameters)
is an input ``P``; only the structure (model, the bank's patterns, monitor, reference kind,
noise on/off) shapes the code, so one compilation serves a whole sweep.  The bank is
structural because its zeros then vanish from the code (a failed wheel's column is never
computed), which makes a step markedly cheaper.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .generated import load_model
from .monitors import MONITORS
from .reference import N_REF_INPUTS, reference_signals

#: The measured signals, in the order of the noise inputs and of a scenario's [initial] and [noise].
MEASURED_SIGNALS = ("x", "y", "theta2", "theta1", "v2", "omega1")
N_NOISE = len(MEASURED_SIGNALS)
N_U = N_NOISE + 4  # per-step input: noise, then the true pattern's sigma diagonal
STATUS_NON_FINITE, STATUS_JACKKNIFE, STATUS_HEADING = 1, 2, 3
STATUS = {0: "ok", STATUS_NON_FINITE: "non-finite state", STATUS_JACKKNIFE: "|theta1 - theta2| reached pi/2",
          STATUS_HEADING: "cos(e_theta) reached 0"}


@dataclass(frozen=True)
class LoopStructure:
    """What shapes the compiled code (everything else is a numeric input)."""

    model: str
    bank: tuple[tuple[int, int, int, int], ...]  # the laws' patterns: constants, so zeros simplify
    monitor: str
    reference: str
    noisy: bool = True
    #: What the filters (59) see inside a step: "continuous" — the measured signals follow the
    #: RK4 stages (true stage state + the step's noise sample); "sampled" — the measurement of
    #: the step's start is held over the step, as a digital controller would hold it.
    filter_inputs: str = "continuous"

    @property
    def n_laws(self) -> int:
        return len(self.bank)

    @property
    def n_p(self) -> int:
        return len(load_model(self.model).parameters)

    # --- the P input ------------------------------------------------------------------
    @property
    def p_layout(self) -> dict[str, slice]:
        return _layout([("p", self.n_p), ("k", 4), ("gamma", 1), ("T_min", 1), ("dt", 1), ("monitor", 3),
                        ("hysteresis", 2), ("ref", N_REF_INPUTS)])

    @property
    def n_P(self) -> int:
        return list(self.p_layout.values())[-1].stop

    # --- the state X --------------------------------------------------------------------
    @property
    def n_mu(self) -> int:
        return MONITORS[self.monitor].n_states

    @property
    def x_layout(self) -> dict[str, slice]:
        N = self.n_laws
        return _layout([("q", 4), ("eta", 2), ("eta_hat", 2 * N), ("mu", self.n_mu * N), ("active", 1),
                        ("since", 1)])

    @property
    def n_X(self) -> int:
        return list(self.x_layout.values())[-1].stop

    # --- the log row --------------------------------------------------------------------
    @property
    def log_groups(self) -> list[tuple[str, tuple[str, ...]]]:
        """The log row (the order of ``build_step``'s ``log``): each group and its columns."""
        return [("t", ("t",)), ("q", ("x", "y", "theta2", "theta1")), ("eta", ("v2", "omega1")),
                ("ref", ("x_d", "y_d", "theta_d")), ("tau", ("tau_1r", "tau_1l", "tau_2r", "tau_2l")),
                ("active_law", ("active_law",)), ("eta_c", ("v2_c", "omega1_c")),
                ("J", tuple(f"J_{k + 1}" for k in range(self.n_laws)))]

    @property
    def log_layout(self) -> dict[str, slice]:
        return _layout([(name, len(cols)) for name, cols in self.log_groups])

    @property
    def log_names(self) -> list[str]:
        return [c for _, cols in self.log_groups for c in cols]


def _layout(sizes: list[tuple[str, int]]) -> dict[str, slice]:
    """Consecutive named slices of a flat vector."""
    out, i = {}, 0
    for name, n in sizes:
        out[name] = slice(i, i + n)
        i += n
    return out


def inv2(A: ca.SX) -> ca.SX:
    """Inverse of a 2x2 matrix, written out (numeric at run time; never symbolic in SymPy)."""
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    return ca.vertcat(ca.horzcat(A[1, 1], -A[0, 1]), ca.horzcat(-A[1, 0], A[0, 0])) / det


def right_inverse(G: ca.SX) -> ca.SX:
    """G^+ = G^T (G G^T)^-1 for a 2x4 G of full row rank (52)."""
    return G.T @ inv2(G @ G.T)


def _select(index: ca.SX, items: list[ca.SX]) -> ca.SX:
    out = items[-1]
    for k in range(len(items) - 2, -1, -1):
        out = ca.if_else(index == k, items[k], out)
    return out


def build_step(st: LoopStructure) -> ca.Function:
    """The closed-loop step: (X, P, t, U) -> (X_next, log row, [status, switched])."""
    f = load_model(st.model)
    N, L, XL = st.n_laws, st.p_layout, st.x_layout
    mon = MONITORS[st.monitor]
    X, P, t, U = ca.SX.sym("X", st.n_X), ca.SX.sym("P", st.n_P), ca.SX.sym("t"), ca.SX.sym("U", N_U)
    p, gains = P[L["p"]], P[L["k"]]
    gamma, T_min, dt = P[L["gamma"]], P[L["T_min"]], P[L["dt"]]
    Pmon, (h_factor, h_margin) = P[L["monitor"]], ca.vertsplit(P[L["hysteresis"]])
    sigmas = [ca.diag(ca.SX(ca.DM(sigma))) for sigma in st.bank]
    q, eta = X[XL["q"]], X[XL["eta"]]
    eta_hat = [X[XL["eta_hat"]][2 * k: 2 * k + 2] for k in range(N)]
    mu = [X[XL["mu"]][mon.n_states * k: mon.n_states * (k + 1)] for k in range(N)]
    active, since = X[XL["active"]], X[XL["since"]]
    if st.noisy:
        n_q, n_eta = U[0:4], U[4:6]
    else:
        n_q, n_eta = ca.SX.zeros(4), ca.SX.zeros(2)
    sigma_true = ca.diag(U[6:10])
    ref = reference_signals(st.reference, t, P[L["ref"]])
    q_m, eta_m = q + n_q, eta + n_eta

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

    # Kinematic law (46) and the dynamic laws (52).
    k4 = gains[3]
    z = f["z"](q_m, ref, p)
    v_d, omega_d = ref[3], ref[4]
    f_eta = ca.vertcat(z[0] + z[2] * (z[3] + omega_d / v_d * (1 + z[2] ** 2)), z[3] / gains[1])
    eta_c = f["eta_c"](q_m, ref, gains[:3], p)
    eta_c_dot = f["eta_c_dot"](q_m, eta_m, ref, gains[:3], p)
    T_alpha = f["T_alpha"](q_m, ref, p)

    def filter_terms(qq, ee):
        M1inv = inv2(f["M1bar"](qq, p))
        return M1inv, -M1inv @ (f["M2bar"](qq, ee, p) @ ee + f["Ebar"](qq, ee, p)), M1inv @ f["Bbar"](qq, p)

    M1inv, F0, G = filter_terms(q_m, eta_m)
    v = -k4 * (eta_m - eta_c) - T_alpha.T @ f_eta - F0 + eta_c_dot
    laws = [right_inverse(G @ s) @ v for s in sigmas]
    u = _select(new_active, laws)
    tau = sigma_true @ u  # (19)

    # Plant (7), (50), filters (59) and monitor states: one RK4 step with u held.
    def rhs(Z):
        qq, ee = Z[0:4], Z[4:6]
        hats = [Z[6 + 2 * k: 8 + 2 * k] for k in range(N)]
        mus = [Z[6 + 2 * N + mon.n_states * k: 6 + 2 * N + mon.n_states * (k + 1)] for k in range(N)]
        if st.filter_inputs == "sampled":
            es, F0s, Gs = eta_m, F0, G
        else:
            es = ee + n_eta
            _, F0s, Gs = filter_terms(qq + n_q, es)
        d_hat = [-gamma * (hats[k] - es) + F0s + Gs @ sigmas[k] @ u for k in range(N)]
        d_mu = [mon.rate(ca.sumsqr(es - hats[k]), mus[k], Pmon) for k in range(N)] if mon.n_states else []
        return ca.vertcat(f["S"](qq, p) @ ee, f["eta_dot"](qq, ee, tau, p), *d_hat, *d_mu)

    Z = ca.vertcat(q, eta, *eta_hat, *mu)
    k1_ = rhs(Z)
    k2_ = rhs(Z + dt / 2 * k1_)
    k3_ = rhs(Z + dt / 2 * k2_)
    k4_ = rhs(Z + dt * k3_)
    Z_next = Z + dt / 6 * (k1_ + 2 * k2_ + 2 * k3_ + k4_)
    X_next = ca.vertcat(Z_next, new_active, ca.if_else(switch, dt, since + dt))

    # The geometric stops, on the state at the start of the step.  Status 1 (a non-finite new
    # state or log row) is tested by the loops themselves (loop.c, VirtualMachineLoop): CasADi
    # simplifies every symbolic test of it, such as s - s != 0, to a constant.
    status = ca.if_else(ca.fabs(q[3] - q[2]) >= ca.pi / 2, STATUS_JACKKNIFE,
                        ca.if_else(ca.cos(q[2] - ref[2]) <= 0, STATUS_HEADING, 0))
    log = ca.vertcat(t, q, eta, ref[0:3], tau, new_active + 1, eta_c, *J)
    return ca.Function("lf_step", [X, P, t, U], [X_next, log, ca.vertcat(status, switch)],
                       ["X", "P", "t", "U"], ["X_next", "log", "flags"], {"cse": True})
