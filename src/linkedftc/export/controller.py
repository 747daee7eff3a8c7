"""The sampled multiple-model controller alone, as the CasADi functions that the C export emits.

The digital loop (:mod:`linkedftc.loop.digital`) already holds the controller as one function
of the loop's state: ``controller_function`` gives, at a sample, the controller's block of X
(filters (59), monitor states, the tracking law's states, the held outputs u, eta_c, J and the
allocation's report, the delay buffers), the active law and the time since the last switch.
:func:`sample_function` calls that very function with the measurement in place of the plant's
state (the noise inputs zero: the measurement is the caller's), so that the exported controller
computes, operation for operation, what ``linkedftc simulate`` computes; :func:`start_function`
is :func:`linkedftc.scenarios.loop_inputs.initial_state` for the controller's part, evaluated at the first
sample from its measurement.

A continuous scenario (no [sampling] table) is exported as the digital controller with
T_s = dt and no delay: a controller apart from the plant sees the measurement once per call,
while the continuous loop feeds its filters the plant's RK4 stages (docs/choices.md, "The
controller as embeddable C").
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import casadi as ca

from ..errors import UsageError
from ..loop.closed_loop import check_law
from ..loop.digital import controller_function
from ..loop.reference import reference_signals
from ..loop.structure import LoopStructure
from ..model.generated import load_model
from ..scenarios.loop_inputs import loop_structure
from .parameters import reference_problem

if TYPE_CHECKING:
    from ..scenarios.scenario import Scenario


@dataclass(frozen=True)
class BlockLayout:
    """Where the held outputs sit in the controller's block (the X slice eta_hat .. u_delayed)."""

    n_block: int
    u: slice
    eta_c: slice
    J: slice
    report: slice


def exported_structure(sc: Scenario) -> LoopStructure:
    """The loop structure of ``sc``'s controller: its own, made digital (T_s = dt, no delay)
    where it is continuous."""
    st = loop_structure(sc)
    return st if st.sampled else replace(st, sampling_delay=0)


def export_problem(sc: Scenario) -> str | None:
    """Why the controller of ``sc`` cannot be exported (None: it can)."""
    try:
        check_law(sc.model)
    except UsageError as exc:
        return str(exc)
    return reference_problem(sc.reference.kind)


def block_layout(st: LoopStructure) -> BlockLayout:
    """Where the exported controller's state block sits in the loop's state X (held torques, filters, costs,
    report)."""
    XL = st.x_layout
    first = XL["eta_hat"].start
    held = XL["held"].start - first
    n_w, n_eta, N = st.n_wheels, st.n_eta, st.n_laws
    return BlockLayout(XL["u_delayed"].stop - first, slice(held, held + n_w), slice(held + n_w, held + n_w + n_eta),
                       slice(held + n_w + n_eta, held + n_w + n_eta + N),
                       slice(held + n_w + n_eta + N, held + n_w + n_eta + N + st.n_report))


def _state(st: LoopStructure, y, block, active, since) -> ca.SX:
    """The loop's X with the measurement in place of (q, eta) and the controller's block."""
    XL = st.x_layout
    X = ca.SX.zeros(st.n_X)
    X[XL["q"].start:XL["eta"].stop] = y
    X[XL["eta_hat"].start:XL["u_delayed"].stop] = block
    X[XL["active"]] = active
    X[XL["since"]] = since
    return X


def sample_function(st: LoopStructure) -> ca.Function:
    """lfc_sample(block, active, since, y, t, P) -> (block at the next sample, active, since, switched)."""
    n_y, n_block = st.n_q + st.n_eta, block_layout(st).n_block
    y, block = ca.SX.sym("y", n_y), ca.SX.sym("block", n_block)
    active, since, t, P = ca.SX.sym("active"), ca.SX.sym("since"), ca.SX.sym("t"), ca.SX.sym("P", st.n_P)
    inner = controller_function(st, load_model(st.model))
    out = inner(_state(st, y, block, active, since), P, t, ca.SX.zeros(st.n_u))
    return ca.Function("lfc_sample", [block, active, since, y, t, P], list(out),
                       ["block", "active", "since", "y", "t", "P"], ["block_next", "active_next", "since_next",
                                                                    "switched"])


def start_function(st: LoopStructure) -> ca.Function:
    """lfc_start(y, t, P, mu0) -> (block, active, since) before the first sample, as
    :func:`linkedftc.scenarios.loop_inputs.initial_state` sets them: the filters at the first measured eta
    (eta_tilde_k(0) = 0), the memory at mu0, the flat law's integrators on the reference at t,
    the delay buffers full of the first measurement, law 1 active, a first switch allowed."""
    XL, L, d = st.x_layout, st.p_layout, st.sampling_delay or 0
    y, t, P, mu0 = ca.SX.sym("y", st.n_q + st.n_eta), ca.SX.sym("t"), ca.SX.sym("P", st.n_P), ca.SX.sym("mu0")
    first = XL["eta_hat"].start
    block = ca.SX.zeros(block_layout(st).n_block)
    eta_m = y[st.n_q:]
    for k in range(st.n_laws):
        block[XL["eta_hat"].start - first + k * st.n_eta:XL["eta_hat"].start - first + (k + 1) * st.n_eta] = eta_m
    for k in range(XL["mu"].start, XL["mu"].stop):
        block[k - first] = mu0
    if st.n_xi:
        signals = reference_signals(st.reference, t, P[L["ref"]], order=max(st.n_xi, 2))
        block[XL["xi"].start - first:XL["xi"].stop - first] = signals[3:3 + 2 * st.n_xi:2]
    for j in range(d):
        s = XL["y_delayed"].start - first + j * y.numel()
        block[s:s + y.numel()] = y
    return ca.Function("lfc_start", [y, t, P, mu0], [block, ca.SX(0), P[L["T_min"]]],
                       ["y", "t", "P", "mu0"], ["block", "active", "since"])
