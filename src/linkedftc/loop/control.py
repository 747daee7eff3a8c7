"""The controller of the multiple-model scheme at one instant (Section 3, Fig. 2), as CasADi SX.

:func:`control` composes, from the generated functions, for a bank of N laws and the measured
q_m, eta_m:

1. the costs J_k of the monitor from eta_tilde_k = eta_m - eta_hat_k (60), (63);
2. switching (64)-(65): the arg-min law replaces the active one when the waiting time T_min
   has passed since the last switch and it beats the active cost by the hysteresis
   (J_best (1 + h_factor) + h_margin < J_active; both 0 by default: plain arg-min);
3. the kinematic law eta_c (46), its exact derivative and f_eta of (52) (all three emitted by
   the derivation), and the dynamic law (52) of every model, u_k = G_k^+ (-k4 eta_e -
   T_alpha^T f_eta + M1bar^-1 M2bar eta + M1bar^-1 Ebar + eta_c_dot) with G_k = M1bar^-1 Bbar
   sigma_k and G^+ = G^T (G G^T)^-1 written out, so that a failed wheel gets exactly zero torque;
4. within torque limits, the allocation of the active law's request (loop/allocation.py).

It is shared by the continuous step (:mod:`.closed_loop`, the controller at every integration
step) and the digital one (:mod:`.digital`, at every sample).  ``T`` is the controller's
period: the waiting time counts in it and the tracking law's own states advance over it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import casadi as ca

from ..model.laws import Law
from .allocation import allocation_report, clip_allocation, exact_allocation, rpi_allocation
from .monitors import MONITORS
from .reference import reference_signals
from .structure import LoopStructure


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


def select(index: ca.SX, items: list[ca.SX]) -> ca.SX:
    """items[index] for a symbolic index."""
    out = items[-1]
    for k in range(len(items) - 2, -1, -1):
        out = ca.if_else(index == k, items[k], out)
    return out


def split(v: ca.SX, n: int, k: int) -> list[ca.SX]:
    """``v`` cut into ``k`` consecutive pieces of ``n`` entries."""
    return [v[n * j: n * (j + 1)] for j in range(k)]


def law_function(f, law: Law, role: str, given: dict[str, ca.SX]) -> ca.SX:
    """The law's function of ``role`` at ``given`` (input name -> value): its inputs, in its order,
    as the generated function names them (``q``, ``eta``, ``xi``, ``ref``, ``k``, ``p``)."""
    fn = f[law.functions[role]]
    return fn(*(given[fn.name_in(i)] for i in range(fn.n_in())))


def kinematic_law(f, law: Law, q_m, eta_m, xi, ref, k, p, dt):
    """(eta_c, eta_c_dot, (T_alpha, f_eta) of (52)'s cross term or None, xi at the next step) of ``law``.

    Each function is called with the inputs it declares (the paper's law has no xi), in the
    order the anchors' loop has always been built: eta_c, eta_c_dot, the cross term where the
    law has it (its manifest's ``cross_term``), then the states.  A law's states are N
    integrators, xi_dot = [xi_2, ..., xi_N, u] (derivation/laws/flat_law.py): with u held over the
    step, as the torques are, the chain of integrators is advanced exactly,
    xi_k(t + dt) = sum_j xi_{k+j} dt^j / j! + u dt^(N-k+1) / (N-k+1)!.
    """
    given = {"q": q_m, "eta": eta_m, "xi": xi, "ref": ref, "k": k, "p": p}
    eta_c, eta_c_dot = law_function(f, law, "eta_c", given), law_function(f, law, "eta_c_dot", given)
    cross = (law_function(f, law, "T_alpha", given), law_function(f, law, "f_eta", given)) if law.cross_term else None
    n = xi.numel()
    if n == 0:
        return eta_c, eta_c_dot, cross, ca.SX(0, 1)
    u = law_function(f, law, "xi_dot", given)[n - 1]
    chain = [*ca.vertsplit(xi), u]
    xi_next = [sum(chain[i + j] * dt**j / math.factorial(j) for j in range(n - i + 1)) for i in range(n)]
    return eta_c, eta_c_dot, cross, ca.vertcat(*xi_next)


def reference_at(st: LoopStructure, t, P) -> ca.SX:
    """The reference signals at t, to the order the tracking law needs (order 2: (22)-(24))."""
    return reference_signals(st.reference, t, P[st.p_layout["ref"]], order=max(st.tracking_law.ref_order, 2))


def filter_terms(f, p, q, eta):
    """(M1bar^-1, F0 = -M1bar^-1 hbar, G = M1bar^-1 Bbar) of (50), (59) at (q, eta), with the velocity
    terms hbar = M2bar eta + Ebar of (17) as the derivation emits them."""
    M1inv = inverse(f["M1bar"](q, p))
    return M1inv, -M1inv @ f["hbar"](q, eta, p), M1inv @ f["Bbar"](q, p)


def bank_sigmas(st: LoopStructure) -> list[ca.SX]:
    """diag(sigma_k) of each law of the bank, as constants (their zeros vanish from the code)."""
    return [ca.diag(ca.SX(ca.DM(sigma))) for sigma in st.bank]


def monitor_costs(monitor: str, L: dict, P, eta_m, eta_hat, mu) -> list:
    """The costs J_k (63) of the monitor from eta_tilde_k = eta_m - eta_hat_k (60)."""
    mon = MONITORS[monitor]
    return [mon.cost(ca.sumsqr(eta_m - eta_hat[k]), mu[k], P[L["monitor"]]) for k in range(len(eta_hat))]


def switching(L: dict, P, J: list, active, since, T):
    """(the law in force from now on, 1 when it changed) by (64)-(65): the arg-min replaces the
    active law when the waiting time T_min has passed and it beats the active cost by the hysteresis.
    ``L`` names the slices of ``P`` (T_min, hysteresis); ``T`` is the period the waiting time counts in."""
    T_min, (h_factor, h_margin) = P[L["T_min"]], ca.vertsplit(P[L["hysteresis"]])
    best, J_best = ca.SX(0), J[0]
    for k in range(1, len(J)):
        better = J[k] < J_best
        best, J_best = ca.if_else(better, k, best), ca.if_else(better, J[k], J_best)
    J_active = select(active, J)
    switch = ca.logic_and(ca.logic_and(since + 0.5 * T >= T_min, best != active),
                          J_best * (1 + h_factor) + h_margin < J_active)
    return ca.if_else(switch, best, active), switch


class Control(NamedTuple):
    """What the controller decides at one instant."""

    u: ca.SX           # the torques it commands (the active law's, within the limits)
    new_active: ca.SX  # the law in force from now on (0-based)
    switch: ca.SX      # 1 when it differs from the one before
    eta_c: ca.SX       # the kinematic law's velocities (46)
    J: list            # the costs (63) of every law
    report: list       # the allocation's residual and saturated wheels (empty without limits)
    xi_next: ca.SX     # the tracking law's states one period on
    F0: ca.SX          # the filters' terms (59) at the measurement
    G: ca.SX


def control(st: LoopStructure, f, P, ref, q_m, eta_m, eta_hat, mu, xi, active, since, T) -> Control:
    """The controller's decision from the measurement (q_m, eta_m), the filters' eta_hat_k, the
    monitor's states mu_k, the law's states xi and the switching state (active, since)."""
    L = st.p_layout
    p, gains = P[L["p"]], P[L["k"]]
    sigmas = bank_sigmas(st)

    # (63)-(65): costs, arg-min and the waiting time.
    J = monitor_costs(st.monitor, L, P, eta_m, eta_hat, mu)
    new_active, switch = switching(L, P, J, active, since, T)

    # The kinematic law (its gains first, as many as the manifest names) and the dynamic laws
    # (52) (the gain after them, k4).
    law = st.tracking_law
    n_kin = len(law.gains)
    k_kin, k4 = gains[:n_kin], gains[n_kin]
    eta_c, eta_c_dot, cross, xi_next = kinematic_law(f, law, q_m, eta_m, xi, ref, k_kin, p, T)

    M1inv, F0, G = filter_terms(f, p, q_m, eta_m)
    if cross is not None:
        T_alpha, f_eta = cross
        v = -k4 * (eta_m - eta_c) - T_alpha.T @ f_eta - F0 + eta_c_dot
    else:  # a law without the cross term (an input-output linearising one: tracking_laws.py)
        v = -k4 * (eta_m - eta_c) - F0 + eta_c_dot
    laws = [right_inverse(G @ s) @ v for s in sigmas]
    u = select(new_active, laws)
    report = []
    if st.allocation:  # torque limits (issue 10): the active law's request within them
        tau_max, G_k = P[L["tau_max"]], select(new_active, [G @ s for s in sigmas])
        if st.allocation == "clip":
            u = clip_allocation(u, tau_max)
        else:
            working = select(new_active, [ca.SX(ca.DM(sigma)) for sigma in st.bank])
            u = (rpi_allocation if st.allocation == "rpi" else exact_allocation)(G_k, v, working, tau_max)
        report = list(allocation_report(G_k, v, u, tau_max))
    return Control(u, new_active, switch, eta_c, J, report, xi_next, F0, G)
