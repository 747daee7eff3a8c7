"""Run several scenarios of one loop structure together in the lane loop:
``simulate_lanes(scenarios, loop) -> [SimulationResult, ...]``.

Each scenario is a lane of :class:`~linkedftc.loop.lane_loop.LaneLoop` (at most ``loop.width`` per call of
this function); each result is the one :func:`~.simulation.simulate` gives for that scenario
alone, with the scalar loop's rows, events, status and final state (bit-identical with
``math="exact"``, see :mod:`linkedftc.loop.lanes`).  As in :func:`~.simulation.simulate`, the time loop
runs in chunks of ``CHUNK_STEPS`` steps while a thread fills the next chunk's inputs, each
lane from its own :class:`~linkedftc.loop.input_stream.InputStream`; the C loop writes each lane's rows in place
into that lane's table, chunk after chunk, so the memory is that of the lanes' results (each
checked against :func:`~.simulation.check_run_size`) plus one chunk of inputs.  A lane that stops early (divergence,
jackknife) or has fewer steps leaves the others undisturbed; the call ends when every lane
has.  Timing: each run's ``wall_time`` and ``loop_time`` are its share of the batch's (the
batch's times over the number of runs), so ``steps_per_s`` stays the throughput per run.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import __version__
from ..outputs.result import SimulationResult
from ..scenarios.loop_inputs import initial_state, input_stream, loop_structure, pack_parameters
from .simulation import CHUNK_STEPS, check_run_size, slip_check

if TYPE_CHECKING:
    from ..scenarios.scenario import Scenario


def lane_group_key(sc: Scenario) -> tuple:
    """Scenarios with the same key can share one lane batch: the same loop structure and the
    same logging stride (every number else is per lane)."""
    return repr(loop_structure(sc)), max(1, int(round(sc.logging.interval / sc.dt)))


def simulate_lanes(scenarios: list[Scenario], loop) -> list[SimulationResult]:
    """Simulate up to ``loop.width`` scenarios of ``loop.structure`` at once (see the module)."""
    t_start = time.perf_counter()
    W, st = loop.width, loop.structure
    k = len(scenarios)
    if not 1 <= k <= W:
        raise ValueError(f"{k} scenarios for a loop of {W} lanes")
    keys = {lane_group_key(sc) for sc in scenarios}
    if len(keys) != 1 or next(iter(keys))[0] != repr(st):
        raise ValueError("the scenarios of a lane batch must share the loop structure and the logging interval")
    for sc in scenarios:
        check_run_size(sc)
    lanes = [*range(k), *([0] * (W - k))]  # padding slots repeat lane 0 and never run
    n_steps = np.array([int(round(sc.duration / sc.dt)) for sc in scenarios] + [0] * (W - k), dtype=np.int_)
    log_every = next(iter(keys))[1]
    n_log, n_u = len(st.log_names), st.n_u
    dt = np.array([scenarios[i].dt for i in lanes])
    P = np.ascontiguousarray(np.stack([pack_parameters(scenarios[i], st) for i in lanes], axis=1))
    streams = [input_stream(sc) for sc in scenarios]
    size = int(min(CHUNK_STEPS, n_steps.max()))
    buffers, which = (np.zeros((size, n_u, W)), np.zeros((size, n_u, W))), 0

    def fill(buf, i0):  # each lane's inputs of steps i0 .., as many as it has left
        for lane, stream in enumerate(streams):
            m = int(min(max(n_steps[lane] - i0, 0), buf.shape[0]))
            if m:
                stream.fill(buf[:m, :, lane], i0)
        return buf

    U = fill(buffers[0], 0)
    x = np.ascontiguousarray(np.stack([initial_state(scenarios[i], st, U[0, :st.n_noise, i]) for i in lanes], axis=1))
    status = np.zeros(W, dtype=np.intc)
    done = np.zeros(W, dtype=np.int_)
    events: list[list[Any]] = [[] for _ in range(k)]
    # every run's rows, written in place by the C loop chunk after chunk (no copies); padding
    # lanes never write, so the table has a slot per run, not per lane
    logs = np.empty((k, int(n_steps.max()) // log_every + 2, n_log))
    n_logs = np.zeros(W, dtype=np.int_)
    event_buf = np.empty((W, size + 1, 2), dtype=np.int_)
    loop_time, i0 = 0.0, 0
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="linkedftc-lane-inputs") as pool:
        while True:
            n = int(min(size, max(n_steps.max() - i0, 0)))
            after = i0 + n
            ahead = pool.submit(fill, buffers[1 - which], after) if after < n_steps.max() else None
            limit = np.where(status == 0, np.clip(n_steps - i0, 0, n), 0).astype(np.int_)
            n_events = np.zeros(W, dtype=np.int_)
            t0 = time.perf_counter()
            steps = loop.run(x, P, U[:n] if n < U.shape[0] else U, i0, dt, limit, log_every, n_log, status,
                             n_logs, n_events, logs, event_buf)
            loop_time += time.perf_counter() - t0
            done += steps
            for lane in range(k):
                events[lane].append(event_buf[lane, :n_events[lane]].copy())
            if ahead is None or not ((status[:k] == 0) & (done[:k] < n_steps[:k])).any():
                break
            U, which, i0 = ahead.result(), 1 - which, after
    wall = time.perf_counter() - t_start
    return [SimulationResult.from_run(
        scenario=sc, structure=st, logs=logs[lane, :n_logs[lane]], events=np.vstack(events[lane]),
        steps=int(done[lane]), slip=slip_check(sc, st, x[:, lane]), status=int(status[lane]),
        status_text=st.status_texts[int(status[lane])], t_fail=int(done[lane]) * sc.dt if status[lane] else None,
        wall_time=wall / k, loop_time=loop_time / k, backend=loop.backend, version=__version__)
        for lane, sc in enumerate(scenarios)]
