"""Run a scenario through the compiled closed loop: ``simulate(scenario) -> SimulationResult``.

The time loop runs in C (see :mod:`linkedftc.compiled`) in chunks of ``CHUNK_STEPS`` steps,
so a progress bar can move on long runs; Python only prepares each chunk's inputs (sensor
noise and the true failure pattern) and collects the logged rows and switching events.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from . import __version__
from .closed_loop import N_NOISE, N_U, STATUS, LoopStructure
from .compiled import get_loop
from .reference import reference_inputs
from .result import SimulationResult
from .scenario import true_pattern_at

#: Steps per call into the C loop (about 15 ms of work each on this machine).
CHUNK_STEPS = 20_000


def loop_structure(sc) -> LoopStructure:
    noisy = any(s > 0 for s in sc.noise.std)
    return LoopStructure(sc.model, tuple(b.sigma for b in sc.bank), sc.monitor.name, sc.reference.kind, noisy)


def pack_parameters(sc, st: LoopStructure) -> np.ndarray:
    """The numeric input P of the step function (layout: LoopStructure.p_layout)."""
    L, P = st.p_layout, np.zeros(st.n_P)
    g, m = sc.gains, sc.monitor
    P[L["p"]] = sc.parameters
    P[L["k"]] = (g.k1, g.k2, g.k3, g.k4)
    P[L["gamma"]], P[L["T_min"]], P[L["dt"]] = sc.switching.gamma, sc.switching.T_min, sc.dt
    P[L["monitor"]] = (m.c1, m.c2, m.lam)
    P[L["hysteresis"]] = (m.hysteresis_factor, m.hysteresis_margin)
    P[L["ref"]] = reference_inputs(sc.reference.kind, sc.reference.params)
    return P


class InputStream:
    """Per-step inputs U = [noise (6), sigma of the true pattern (4)], chunk by chunk.

    Noise is Gaussian, independent per measured signal, drawn from one seeded stream in step
    order, so the draws do not depend on the chunk size.
    """

    def __init__(self, sc):
        self.std = np.asarray(sc.noise.std, dtype=float)
        self.rng = np.random.default_rng(sc.noise.seed)
        self.scenario = sc
        self.sigmas = np.array([f.pattern.sigma for f in sc.failures], dtype=float)
        self.dt = sc.dt

    def next(self, i0: int, n: int) -> np.ndarray:
        U = np.empty((n, N_U))
        U[:, :N_NOISE] = self.rng.standard_normal((n, N_NOISE)) * self.std
        t = (i0 + np.arange(n)) * self.dt
        U[:, N_NOISE:] = self.sigmas[true_pattern_at(self.scenario, t)]
        return U


def initial_state(sc, st: LoopStructure, noise0: np.ndarray) -> np.ndarray:
    """X(0): the plant's initial state, filters at the first measurement, law 1 active."""
    i = sc.initial
    X, XL = np.zeros(st.n_X), st.x_layout
    X[XL["q"]] = (i.x, i.y, i.theta2, i.theta1)
    X[XL["eta"]] = (i.v2, i.omega1)
    eta_m0 = X[XL["eta"]] + (noise0[4:6] if st.noisy else 0.0)
    X[XL["eta_hat"]] = np.tile(eta_m0, st.n_laws)  # eta_tilde_k(0) = 0
    if st.n_mu:
        # The memory starts at its noise floor, the stationary value of the integral for white
        # noise on the measured eta, (std_v2^2 + std_omega1^2) / lambda, the same for every model:
        # until the costs have gathered evidence, the ratio test of the switching stays near 1
        # and the first law is kept (docs/choices.md).  Zero without noise.
        X[XL["mu"]] = (sc.noise.std[4] ** 2 + sc.noise.std[5] ** 2) / sc.monitor.lam
    X[XL["active"]] = 0
    X[XL["since"]] = sc.switching.T_min  # a first switch is allowed at once
    return X


class Progress:
    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled, self.t0 = total, enabled, time.perf_counter()

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        frac = done / self.total
        bar = "#" * int(30 * frac)
        eta = (time.perf_counter() - self.t0) * (1 - frac) / max(frac, 1e-9)
        print(f"\r  [{bar:<30}] {100 * frac:5.1f}%  ETA {eta:5.1f} s", end="", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.enabled:
            print(file=sys.stderr)


def simulate(sc, progress: bool | None = None, loop=None) -> SimulationResult:
    """Simulate scenario ``sc`` (a :class:`linkedftc.scenario.Scenario`)."""
    t_start = time.perf_counter()
    st = loop_structure(sc)
    loop = loop or get_loop(st)
    n_steps = int(round(sc.duration / sc.dt))
    log_every = max(1, int(round(sc.logging.interval / sc.dt)))
    P, stream = pack_parameters(sc, st), InputStream(sc)
    U = stream.next(0, min(CHUNK_STEPS, n_steps))
    x = initial_state(sc, st, U[0, :N_NOISE])
    n_log = len(st.log_names)
    logs, events, done, status = [], [], 0, 0
    bar = Progress(n_steps, sys.stderr.isatty() if progress is None else progress)
    loop_time = 0.0  # time inside the compiled loop only (the "simulation core")
    while done < n_steps:
        if U is None:
            U = stream.next(done, min(CHUNK_STEPS, n_steps - done))
        t0 = time.perf_counter()
        x, k, status, chunk_logs, chunk_events = loop.run(x, P, U, done, sc.dt, log_every, n_log)
        loop_time += time.perf_counter() - t0
        logs.append(chunk_logs)
        events.append(chunk_events)
        done += k
        bar.update(done)
        U = None
        if status:
            break
    bar.close()
    return SimulationResult.from_run(
        scenario=sc, structure=st, logs=np.vstack(logs), events=np.vstack(events), steps=done,
        status=status, status_text=STATUS[status], t_fail=done * sc.dt if status else None,
        wall_time=time.perf_counter() - t_start, loop_time=loop_time, backend=loop.backend, version=__version__,
    )
