"""Run a scenario through the compiled closed loop: ``simulate(scenario) -> SimulationResult``.

The time loop runs in C (see :mod:`linkedftc.loop.compiled`) in chunks of ``CHUNK_STEPS`` steps,
so a progress line can move on long runs; Python only prepares each chunk's inputs (sensor
noise and the true failure pattern, filled by a thread while the loop runs the previous
chunk) and collects the logged rows and switching events.

The logged rows are kept in memory, so a run whose log would exceed ``max_run_bytes()``
(2 GiB by default, ``LINKEDFTC_MAX_RUN_GB`` to change it) is refused before any work, with
the size it would need and how to bring it under the limit (:func:`check_run_size`).
"""

from __future__ import annotations

import math
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING

import numpy as np

from .. import __version__
from ..errors import UsageError
from ..interrupts import raise_if_interrupted
from ..loop.compiled import get_loop
from ..outputs.progress import Progress
from ..outputs.result import SimulationResult
from ..scenarios.loop_inputs import initial_state, input_stream, loop_structure, pack_parameters
from .limits import bytes_text, env_number

if TYPE_CHECKING:
    from ..loop.structure import LoopStructure
    from ..scenarios.scenario import Scenario

#: Steps per call into the C loop (about 15 ms of work each on this machine).
CHUNK_STEPS = 20_000
#: Default limit of the memory a run's results may take (see :func:`run_bytes`).
MAX_RUN_GB = 2.0
#: Default limit of a run's time steps (LINKEDFTC_MAX_RUN_STEPS), about 1.5 h of the compiled
#: loop at the rate measured on the paper's run (docs/choices.md, "Run outputs").
MAX_RUN_STEPS = 10**10
STEPS_PER_S_ESTIMATE = 1.8e6


def max_run_bytes() -> int:
    """The memory limit of one run: ``LINKEDFTC_MAX_RUN_GB`` (GiB) or :data:`MAX_RUN_GB`."""
    gb = env_number("LINKEDFTC_MAX_RUN_GB", MAX_RUN_GB, "must be a positive number of GiB, e.g. 8")
    return int(gb * 2**30)


def _bytes_per_second(sc: Scenario, n_log: int) -> float:
    """Memory per simulated second: each logged row twice (the log, then the table written
    from it) plus its true-pattern cell, and one switching event (16 B) per T_min at most."""
    return (2 * n_log + 1) * 8 / sc.logging.interval + 16 / sc.switching.T_min


def run_bytes(sc: Scenario) -> int:
    """An upper estimate of the memory that the results of a run of ``sc`` take."""
    return math.ceil(_bytes_per_second(sc, len(loop_structure(sc).log_names)) * sc.duration)


def max_run_steps() -> int:
    """The most time steps one run may take: ``LINKEDFTC_MAX_RUN_STEPS`` or :data:`MAX_RUN_STEPS`."""
    return int(env_number("LINKEDFTC_MAX_RUN_STEPS", MAX_RUN_STEPS, "must be a number of steps, e.g. 1e11",
                          at_least=1))


def check_run_size(sc: Scenario) -> None:
    """Refuse, before any work, a run of more than :func:`max_run_steps` steps (a tiny dt would
    run for ever) or whose results would not fit :func:`max_run_bytes`."""
    need, limit = run_bytes(sc), max_run_bytes()
    if need <= limit:
        _check_steps(sc)
        return
    n_log = len(loop_structure(sc).log_names)
    longest = limit / _bytes_per_second(sc, n_log)
    fix = f"shorten the duration to at most {_short(longest)} s"
    room = limit - 16 / sc.switching.T_min * sc.duration  # what is left for the rows
    if room > 0:
        interval = math.ceil((2 * n_log + 1) * 8 * sc.duration / room / sc.dt) * sc.dt
        fix += f" or log less often (logging.interval = {_short(interval)} s or more)"
    raise UsageError(f"duration = {sc.duration:g} s would need about {bytes_text(need)} of memory for the logged rows "
                     f"({n_log} values every {sc.logging.interval:g} s), above the limit of {bytes_text(limit)} "
                     f"(LINKEDFTC_MAX_RUN_GB); {fix}")


def _check_steps(sc: Scenario) -> None:
    """Refuse a run of more than :func:`max_run_steps` steps (its log may be small, its time not)."""
    steps, most = sc.duration / sc.dt, max_run_steps()
    if steps > most:
        raise UsageError(f"duration = {sc.duration:g} s in steps of dt = {sc.dt:g} s is {steps:.3g} steps, more than "
                         f"the {most:.3g} a run may take (about {most / STEPS_PER_S_ESTIMATE / 3600:.2g} h at "
                         f"{STEPS_PER_S_ESTIMATE / 1e6:g} M steps/s; LINKEDFTC_MAX_RUN_STEPS); use dt = "
                         f"{_short(sc.duration / most * 1.001)} s or more, or a duration of at most "
                         f"{_short(most * sc.dt)} s")


def _short(x: float) -> str:
    return f"{x:.6g}"


def _progress_mode(progress) -> str | None:
    """``simulate``'s ``progress``: None -> a bar on a terminal, else lines; True/False; a mode."""
    if progress is None:
        return "bar" if sys.stderr.isatty() else "lines"
    if progress in ("bar", "lines"):
        return progress
    return "bar" if progress else None


def slip_check(sc: Scenario, st: LoopStructure, x: np.ndarray) -> dict | None:
    """The no-slip check's result from the final state (loop/slip.py): per robot the peak of
    |lambda_i| / (mu N_i) and the time above 1, over every step of the run."""
    if not st.slip:
        return None
    assert sc.slip is not None  # the structure checks slip because the scenario asks
    peak, above = x[st.x_layout["slip_peak"]], x[st.x_layout["slip_time"]]
    return {"mu": sc.slip.mu, "load_share": list(sc.slip.load_share), "peak": [float(v) for v in peak],
            "time_above_1_s": [float(v) for v in above], "valid": bool(np.all(peak <= 1))}


def simulate(sc: Scenario, progress: bool | str | None = None, loop=None) -> SimulationResult:
    """Simulate scenario ``sc`` (a :class:`linkedftc.scenarios.scenario.Scenario`).

    ``progress``: None (a bar on a terminal, occasional lines elsewhere), True, False, "bar" or
    "lines".  ``loop``: a loop of ``loop_structure(sc)`` (default: :func:`get_loop`'s).  A run
    that diverges returns normally, with ``status`` != 0 (see ``LoopStructure.status_texts``) and the
    rows up to then; ``t_fail`` is the time of the state that tripped a geometric stop, or of
    the last finite state before the step that produced a non-finite one.
    """
    t_start = time.perf_counter()
    check_run_size(sc)
    st = loop_structure(sc)
    loop = loop or get_loop(st)
    n_steps = int(round(sc.duration / sc.dt))
    log_every = max(1, int(round(sc.logging.interval / sc.dt)))
    P, stream = pack_parameters(sc, st), input_stream(sc)
    # Two input buffers: the C loop (which releases the GIL) runs a chunk from one while a
    # thread fills the other with the next chunk's inputs, in step order (docs/choices.md).
    size = min(CHUNK_STEPS, n_steps)
    buffers, which = (np.empty((size, st.n_u)), np.empty((size, st.n_u))), 0
    U = stream.fill(buffers[0], 0)
    x = initial_state(sc, st, U[0, :st.n_noise])
    n_log = len(st.log_names)
    logs, events, done, status = [], [], 0, 0
    bar = Progress(n_steps, _progress_mode(progress), sc.dt)
    loop_time = 0.0  # time inside the compiled loop only (the "simulation core")
    try:
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="linkedftc-inputs") as pool:
            while True:
                after = done + len(U)  # the first step of the next chunk
                ahead = None
                if after < n_steps:
                    spare = buffers[1 - which][:min(CHUNK_STEPS, n_steps - after)]
                    ahead = pool.submit(stream.fill, spare, after)
                t0 = time.perf_counter()
                x, k, status, chunk_logs, chunk_events = loop.run(x, P, U, done, sc.dt, log_every, n_log)
                loop_time += time.perf_counter() - t0
                logs.append(chunk_logs)
                events.append(chunk_events)
                done += k
                bar.update(done)
                raise_if_interrupted()  # a Ctrl-C that was swallowed (linkedftc.interrupts)
                if status or ahead is None:  # without a stop, the loop runs the whole chunk
                    break
                U, which = ahead.result(), 1 - which
    finally:
        bar.close()  # also on Ctrl-C: the next line starts on a line of its own
    return SimulationResult.from_run(
        scenario=sc, structure=st, logs=np.vstack(logs), events=np.vstack(events), steps=done,
        slip=slip_check(sc, st, x), status=status, status_text=st.status_texts[status],
        t_fail=done * sc.dt if status else None,
        wall_time=time.perf_counter() - t_start, loop_time=loop_time, backend=loop.backend, version=__version__,
    )
