"""The numbers a scenario gives the compiled step: its loop structure, the parameter vector P,
the initial state X(0) and the per-step input stream U (:func:`input_stream`).

The loop below takes plain data (loop/structure.py, loop/input_stream.py); this module, in the
layer that owns :class:`~linkedftc.scenarios.scenario.Scenario`, reads a scenario into it.
Every layout (P, X, U) is the one :class:`~linkedftc.loop.structure.LoopStructure` names.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..loop.input_stream import FailureSchedule, InputStream
from ..loop.monitors import MONITORS
from ..loop.reference import evaluate, reference_inputs
from ..loop.slip import friction_inputs
from ..loop.structure import LoopStructure
from ..model.generated import model_chain
from .faults import stuck_torques, true_gains

if TYPE_CHECKING:  # for annotations: scenario.py reaches this module through physics.py
    from .scenario import Scenario


def loop_structure(sc: Scenario) -> LoopStructure:
    """The structure of the compiled loop that runs ``sc`` (what shapes its step function)."""
    noisy = any(s > 0 for s in sc.noise.std)
    return LoopStructure(sc.model, tuple(b.sigma for b in sc.bank), sc.monitor.name, sc.reference.kind, noisy,
                         law=sc.law, stuck=any(f.stuck for f in sc.failures),
                         allocation=sc.limits.allocation if sc.limits else None, plant_mismatch=bool(sc.plant),
                         sampling_delay=sc.sampling.delay if sc.sampling else None, slip=sc.slip is not None,
                         log_commanded=sc.logging.commanded)


def pack_parameters(sc: Scenario, st: LoopStructure) -> np.ndarray:
    """The numeric input P of the step function (layout: LoopStructure.p_layout)."""
    L, P = st.p_layout, np.zeros(st.n_P)
    g, m = sc.gains, sc.monitor
    P[L["p"]] = sc.parameters
    if st.plant_mismatch:
        P[L["p_plant"]] = sc.plant_parameters
    if sc.limits:
        P[L["tau_max"]] = sc.limits.tau_max
    P[L["k"]] = g.values
    P[L["gamma"]], P[L["T_min"]], P[L["dt"]] = sc.switching.gamma, sc.switching.T_min, sc.dt
    P[L["monitor"]] = (m.c1, m.c2, m.lam)
    P[L["hysteresis"]] = (m.hysteresis_factor, m.hysteresis_margin)
    P[L["ref"]] = reference_inputs(sc.reference.kind, sc.reference.params)
    if st.sampled:  # loop_structure(sc) has sampled, slip exactly where sc has the table
        assert sc.sampling is not None
        P[L["n_s"]] = sc.sampling.steps(sc.dt)
    if st.slip:
        assert sc.slip is not None
        P[L["friction"]] = friction_inputs(sc.slip.mu, sc.slip.load_share)
    return P


def failure_schedule(sc: Scenario) -> FailureSchedule:
    """The scenario's true failure schedule as the loop takes it: per window sigma_true (the
    pattern's digits times each wheel's effectiveness) and, with a stuck motor, its constant
    torques after them (scenarios/faults.py)."""
    wheels = model_chain(sc.model).wheels
    stuck = any(f.stuck for f in sc.failures)
    inputs = tuple((*true_gains(f.pattern, f.effectiveness, wheels),
                    *(stuck_torques(f.stuck, wheels) if stuck else ())) for f in sc.failures)
    return FailureSchedule(tuple(f.time for f in sc.failures), inputs)


def input_stream(sc: Scenario) -> InputStream:
    """The per-step inputs of a run of ``sc`` (loop/input_stream.py): its noise, its seed, its
    failure schedule."""
    return InputStream(sc.noise.std, sc.noise.seed, sc.dt, failure_schedule(sc))


def initial_state(sc: Scenario, st: LoopStructure, noise0: np.ndarray) -> np.ndarray:
    """X(0): the plant's initial state, filters at the first measurement, law 1 active."""
    X, XL, UL = np.zeros(st.n_X), st.x_layout, st.u_layout
    start = np.asarray(sc.initial.values, dtype=float)  # the measured signals: q, then eta
    X[XL["q"]] = start[:st.n_q]
    X[XL["eta"]] = start[st.n_q:]
    eta_m0 = X[XL["eta"]] + (noise0[UL["n_eta"]] if st.noisy else 0.0)
    X[XL["eta_hat"]] = np.tile(eta_m0, st.n_laws)  # eta_tilde_k(0) = 0
    if st.n_mu:
        # The memory starts at its noise floor, the stationary value of the integral for white
        # noise on the measured eta, sum of the eta noises' variances / lambda, the same for every
        # model: until the costs have gathered evidence, the ratio test of the switching stays
        # near 1 and the first law is kept (docs/choices.md).  Zero without noise.
        variance = sum(s**2 for s in sc.noise.std[UL["n_eta"]])
        X[XL["mu"]] = MONITORS[sc.monitor.name].memory_start(variance, sc.monitor.lam)
    if st.sampling_delay:  # before the start the robots stood at their first measurement, unactuated
        X[XL["y_delayed"]] = np.tile(start + (noise0 if st.noisy else 0.0), st.sampling_delay)
    X[XL["active"]] = 0
    X[XL["since"]] = sc.switching.T_min  # a first switch is allowed at once
    if st.n_xi:
        # The flat law's integrators start on the reference, xi(0) = [v_d, v_d_dot, ...](0), where
        # its decoupling matrix is regular (v_N != 0), not at the measured v_N(0) (0 at rest).
        signals = evaluate(sc.reference.kind, sc.reference.params, [0.0], order=max(st.n_xi, 2))[0]
        X[XL["xi"]] = signals[3:3 + 2 * st.n_xi:2]
    return X
