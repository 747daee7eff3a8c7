"""The numeric inputs of the compiled step for one scenario: its loop structure, the
parameter vector P, the initial state X(0) and the per-step input stream U.

Every layout (P, X, U) is the one :class:`~linkedftc.loop.closed_loop.LoopStructure` names.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.generated import model_chain
from ..scenarios.faults import stuck_torques, true_gains
from ..scenarios.scenario import true_pattern_at
from .monitors import MONITORS
from .reference import evaluate, reference_inputs
from .slip import friction_inputs
from .structure import LoopStructure


def loop_structure(sc) -> LoopStructure:
    noisy = any(s > 0 for s in sc.noise.std)
    return LoopStructure(sc.model, tuple(b.sigma for b in sc.bank), sc.monitor.name, sc.reference.kind, noisy,
                         law=sc.law, stuck=any(f.stuck for f in sc.failures),
                         allocation=sc.limits.allocation if sc.limits else None, plant_mismatch=bool(sc.plant),
                         sampling_delay=sc.sampling.delay if sc.sampling else None, slip=sc.slip is not None,
                         log_commanded=sc.logging.commanded)


def pack_parameters(sc, st: LoopStructure) -> np.ndarray:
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
    if st.sampled:
        P[L["n_s"]] = sc.sampling.steps(sc.dt)
    if st.slip:
        P[L["friction"]] = friction_inputs(sc.slip.mu, sc.slip.load_share)
    return P


class InputStream:
    """Per-step inputs U = [noise on each measured signal, sigma of the true pattern], chunk by
    chunk (``LoopStructure.u_layout``).

    Noise is Gaussian, independent per measured signal, drawn from one seeded stream in step
    order, so the draws do not depend on the chunk size.  Without noise (every std zero: the
    loop then ignores the noise inputs, ``LoopStructure.noisy``) nothing is drawn and the noise
    columns are zero.  The true pattern is written slice by slice between the first steps of
    the failure windows (:meth:`first_steps`), the same steps as :func:`true_pattern_at` of
    the step times ``k * dt``.
    """

    def __init__(self, sc):
        self.std = np.asarray(sc.noise.std, dtype=float)
        self.noisy = bool(np.any(self.std > 0))
        self.rng = np.random.default_rng(sc.noise.seed)
        self.scenario = sc
        wheels = model_chain(sc.model).wheels
        # per window: sigma_true (the pattern's digits times each wheel's effectiveness), and with
        # a stuck motor its constant torques after them (scenarios/faults.py)
        self.sigmas = np.array([true_gains(f.pattern, f.effectiveness, wheels) for f in sc.failures], dtype=float)
        if any(f.stuck for f in sc.failures):
            stuck = np.array([stuck_torques(f.stuck, wheels) for f in sc.failures], dtype=float)
            self.sigmas = np.hstack([self.sigmas, stuck])
        self.n_noise = len(self.std)
        self.n_u = self.n_noise + self.sigmas.shape[1]
        self.dt = sc.dt
        self.starts = self.first_steps(sc)
        self._draw = np.empty((0, self.n_noise))  # the standard normal draws of a chunk, reused

    @staticmethod
    def first_steps(sc) -> np.ndarray:
        """For each failure window, the first step k whose time ``k * dt`` is in it (pattern
        j holds on steps [starts[j], starts[j + 1]); before starts[0], pattern 0)."""
        out = []
        for j in range(len(sc.failures)):
            def before(k, j=j):  # step k is before window j (true_pattern_at's own test)
                return k > 0 and true_pattern_at(sc, np.array([k * sc.dt]))[0] < j
            x = max(sc.failures[j].time / sc.dt, 0.0)
            k = int(math.ceil(min(x, 2.0**62)))
            while k > 0 and not before(k - 1):
                k -= 1
            while before(k):
                k += 1
            out.append(k)
        return np.array(out, dtype=np.int64)

    def fill(self, out: np.ndarray, i0: int) -> np.ndarray:
        """Write the inputs of steps i0 .. i0 + len(out) - 1 into ``out`` (n x n_u); returns it."""
        n, n_noise = out.shape[0], self.n_noise
        if self.noisy:
            if self._draw.shape[0] < n:
                self._draw = np.empty((n, n_noise))
            z = self._draw[:n]
            self.rng.standard_normal(out=z)  # the same stream as standard_normal((n, n_noise))
            np.multiply(z, self.std, out=out[:, :n_noise])
        else:
            out[:, :n_noise] = 0.0
        bounds = np.clip(np.append(self.starts, np.iinfo(np.int64).max) - i0, 0, n)
        bounds[0] = 0  # before the first window: pattern 0, as true_pattern_at
        for j in range(len(self.sigmas)):
            if bounds[j + 1] > bounds[j]:
                out[bounds[j]:bounds[j + 1], n_noise:] = self.sigmas[j]
        return out

    def next(self, i0: int, n: int) -> np.ndarray:
        """The inputs of steps i0 .. i0 + n - 1, in a new array."""
        return self.fill(np.empty((n, self.n_u)), i0)


def initial_state(sc, st: LoopStructure, noise0: np.ndarray) -> np.ndarray:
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
        X[XL["mu"]] = MONITORS[sc.monitor.name].start(sum(s**2 for s in sc.noise.std[UL["n_eta"]]), sc.monitor.lam)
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
