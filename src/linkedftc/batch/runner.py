"""Where sweep runs execute: a local pool of worker processes (here), or a Dask cluster
(:mod:`linkedftc.batch.cluster`).

Both backends take the same tasks and report the same outcomes, so the sweep has one code
path (:func:`linkedftc.batch.engine.run_sweep`):

* ``("ok", row)`` — the run finished (it may have diverged: that is in the row);
* ``("died", reason)`` — the process running it died (killed, out of memory, a lost
  machine); the sweep retries such a run once, then records it as failed;
* ``("error", reason)`` — Python raised in the run: recorded as failed, not retried;
* ``("requeue", None)`` — Dask only: the cluster dropped the task without running it (the
  workers that held the loop's bytes died); it is sent again and counts as no attempt.

A lost cluster (every Dask worker, or the scheduler) raises :class:`~linkedftc.batch.cluster.ClusterLost` instead:
the runs in flight get no row, so ``--resume`` redoes exactly them.

The closed loop is compiled once per structure in the parent; workers load the shared
library by name from their cache, and a Dask worker that lacks it receives its bytes once
(scattered to every worker) and installs it.  A lane batch (``task["batch"]``, see
:mod:`linkedftc.batch.lanes`) is one task of several runs: its outcome ``("ok", rows)``
holds a row per run.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import time
import traceback
from multiprocessing.connection import wait
from pathlib import Path

from ..interrupts import deferred_interrupts, unblock_stop_signals
from ..loop.compiled import VirtualMachineLoop, worker_loop
from ..loop.lane_loop import worker_lane_loop
from ..runs.lane_simulation import simulate_lanes
from ..runs.simulation import simulate
from ..scenarios.loop_inputs import loop_structure
from .metrics import run_row

_LOOPS: dict = {}
_BASES: dict = {}


def _loop_for(structure, so_name: str | None, blob):
    """This worker's loop for ``structure``, made once per process.

    ``so_name`` is the cache entry the parent compiled (None: the parent runs the virtual
    machine); :func:`~linkedftc.loop.compiled.worker_loop` verifies it, installs it from ``blob``
    (bytes, or ``(bytes, sha256)``) where it is missing or damaged, or builds it here.
    """
    key = (structure, so_name)
    if key not in _LOOPS:
        _LOOPS[key] = VirtualMachineLoop(structure) if so_name is None else worker_loop(structure, so_name, blob)
    return _LOOPS[key]


def _lane_loop_for(structure, so_name: str, blob, math_mode: str):
    key = (structure, so_name, "lanes")
    if key not in _LOOPS:
        _LOOPS[key] = worker_lane_loop(structure, so_name, blob, math_mode)
    return _LOOPS[key]


def execute_batch(task: dict, blobs: dict | None = None) -> list[dict]:
    """Run a lane batch in this process: a row per run, in the batch's order."""
    base, runs = task["base"], task["batch"]
    scenarios = [base.with_overrides(t["overrides"]) for t in runs]
    st = loop_structure(scenarios[0])
    so_name = task["lane_loops"].get(repr(st))
    loop = _lane_loop_for(st, so_name, (blobs or {}).get(so_name), task["lanes"]) if so_name else None
    if loop is None:  # no lane loop here (no compiler, a failed build): the scalar loop, run by run
        return [execute({**t, "base": base, "loops": task["loops"]}, blobs) for t in runs]
    rows = []
    for i in range(0, len(runs), loop.width):  # a worker with narrower vectors than the parent's
        part = slice(i, i + loop.width)
        rows += [run_row(t, res) for t, res in zip(runs[part], simulate_lanes(scenarios[part], loop), strict=True)]
    return rows


def task_run_ids(task: dict) -> list[int]:
    """The runs of a task: its own, or those of its lane batch."""
    return [t["run_id"] for t in task["batch"]] if "batch" in task else [task["run_id"]]


def execute(task: dict, blobs: dict | None = None):
    """Run one sweep task in this process and return its row, or a lane batch's rows (the
    worker's entry point)."""
    if "batch" in task:
        return execute_batch(task, blobs)
    base = task["base"]
    sc = base.with_overrides(task["overrides"])
    st = loop_structure(sc)
    so_name = task["loops"].get(repr(st))
    loop = _loop_for(st, so_name, (blobs or {}).get(so_name))
    res = simulate(sc, progress=False, loop=loop)
    return run_row(task, res)


# --------------------------------------------------------------------------- local pool
def _test_crash_hook():
    """Test hook (tests/test_sweep.py), read once when a local worker starts.

    ``LINKEDFTC_TEST_CRASH_RUN=3`` (or ``3,5``) makes the worker that receives run 3 die with
    ``os._exit(1)`` before running it, on every attempt; with ``LINKEDFTC_TEST_CRASH_ONCE_DIR=DIR``
    as well, it dies only on the first attempt (the marker file ``DIR/crash-3`` records it).
    Unset (always, outside the tests), the hook does nothing.
    """
    runs = os.environ.get("LINKEDFTC_TEST_CRASH_RUN", "")
    ids = {int(r) for r in runs.split(",") if r.strip()}
    once_dir = os.environ.get("LINKEDFTC_TEST_CRASH_ONCE_DIR")
    if not ids:
        return lambda run_id: None

    def crash(run_id: int) -> None:
        if run_id not in ids:
            return
        if once_dir:
            try:
                (Path(once_dir) / f"crash-{run_id}").open("x").close()
            except FileExistsError:
                return  # died on an earlier attempt: run it this time
        os._exit(1)

    return crash


def _die_with_parent(parent_pid: int) -> None:
    """Linux: the kernel sends SIGTERM to this worker when its parent dies (even by SIGKILL)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass  # no prctl: the closed pipe below still ends the worker when it is idle
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(0)


def _worker_main(conn, parent_pid: int, inherited: list) -> None:
    """A local worker: one task at a time from ``conn`` until ``None`` or the parent is gone.

    Forked, it holds copies of the parent's ends of every pipe (its own included) and of the
    sweep's lock; they are closed first, so the parent's death closes the pipe (recv ends
    with EOFError) and releases the lock.  Ctrl-C is the parent's to handle: a worker ignores
    SIGINT and SIGHUP (a closed terminal reaches every process of its group) and is stopped by
    its parent, so an interrupt prints no worker traceback; SIGTERM, which the parent's handler
    would turn into a KeyboardInterrupt here too, kills it silently again (its parent's
    ``terminate`` and the kernel's death signal send it).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    unblock_stop_signals()  # forked with them held back (LocalPool._spawn)
    for obj in inherited:
        try:
            obj.close()
        except OSError:
            pass
    _die_with_parent(parent_pid)
    crash = _test_crash_hook()
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        for run_id in task_run_ids(task):
            crash(run_id)
        try:
            conn.send(("ok", task["run_id"], execute(task)))
        except Exception as exc:  # noqa: BLE001 - reported as the run's failure
            tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
            conn.send(("error", task["run_id"], tb))


class LocalPool:
    """``workers`` processes; each runs one task at a time, so a death is pinned to its run."""

    def __init__(self, workers: int, inherited: tuple = ()):
        self.n = max(1, workers)
        self.ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        self.procs: dict[int, tuple] = {}  # slot -> (process, connection, task or None)
        self.inherited = list(inherited)  # the parent's objects a forked worker closes (the lock)

    def _spawn(self, slot: int) -> None:
        parent, child = self.ctx.Pipe()
        forked = self.ctx.get_start_method() == "fork"
        inherited = [parent, *(c for _, c, _ in self.procs.values()), *self.inherited] if forked else []
        p = self.ctx.Process(target=_worker_main, args=(child, os.getpid(), inherited), daemon=True)  # type: ignore[attr-defined]
        with deferred_interrupts():  # a Ctrl-C lands before or after the fork, never in the child's first lines
            p.start()
        child.close()
        self.procs[slot] = (p, parent, None)

    def __enter__(self):
        for slot in range(self.n):
            self._spawn(slot)
        return self

    def __exit__(self, exc_type, *exc):
        """Idle workers are told to stop; busy ones are stopped at once after an exception
        (Ctrl-C: their runs are redone on resume)."""
        for p, conn, task in self.procs.values():
            if task is not None and exc_type is not None:
                p.terminate()
                continue
            try:
                conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        deadline = time.monotonic() + 2
        for p, conn, _ in self.procs.values():
            p.join(timeout=max(deadline - time.monotonic(), 0.01))
            if p.is_alive():
                p.terminate()
                p.join(timeout=1)
            if p.is_alive():
                p.kill()
                p.join(timeout=1)
            conn.close()

    def capacity(self) -> int:
        """How many workers are idle (runs that may be submitted now)."""
        return sum(1 for _, _, t in self.procs.values() if t is None)

    def submit(self, task: dict) -> None:
        """Send one run's task to an idle worker (a worker found dead is replaced first)."""
        slot = next(s for s, (_, _, t) in self.procs.items() if t is None)
        p, conn, _ = self.procs[slot]
        try:
            conn.send(task)
        except (BrokenPipeError, OSError):  # the worker died while idle: replace it
            p.join(timeout=1)
            self._spawn(slot)
            p, conn, _ = self.procs[slot]
            conn.send(task)
        self.procs[slot] = (p, conn, task)

    def busy(self) -> int:
        """The number of workers running a task."""
        return self.n - self.capacity()

    def wait_any(self):
        """Wait for at least one busy worker to answer or die; (task, kind, payload) per worker that answered (kind
        ``died``: it was replaced, payload says how it died)."""
        busy = {s: v for s, v in self.procs.items() if v[2] is not None}
        handles = {}
        for s, (p, conn, _) in busy.items():
            handles[conn] = s
            handles[p.sentinel] = s
        out = []
        for h in wait(list(handles), timeout=None):
            slot = handles[h]
            p, conn, task = self.procs[slot]
            if task is None:
                continue
            if conn.poll():
                try:
                    kind, _, payload = conn.recv()
                except (EOFError, OSError):
                    kind, payload = "died", None
            else:
                kind, payload = "died", None
            if kind == "died":
                p.join(timeout=1)
                payload = f"worker process died (exit code {p.exitcode}) while running it"
                self._spawn(slot)
            else:
                self.procs[slot] = (p, conn, None)
            out.append((task, kind, payload))
        return out
