"""Where sweep runs execute: a local pool of worker processes, or a Dask cluster.

Both backends take the same tasks and report the same outcomes, so the sweep has one code
path (:func:`linkedftc.sweep_engine.run_sweep`):

* ``("ok", row)`` — the run finished (it may have diverged: that is in the row);
* ``("died", reason)`` — the process running it died (killed, out of memory, a lost
  machine); the sweep retries such a run once, then records it as failed;
* ``("error", reason)`` — Python raised in the run: recorded as failed, not retried.

The closed loop is compiled once per structure in the parent; workers load the shared
library by name from their cache, and a Dask worker that lacks it receives its bytes once
(scattered to every worker) and installs it.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import traceback
from multiprocessing.connection import wait
from pathlib import Path

from .compiled import CompiledLoop, VirtualMachineLoop, cache_dir
from .errors import UsageError

_LOOPS: dict = {}
_BASES: dict = {}


def _loop_for(structure, so_name: str | None, blob: bytes | None):
    key = (structure, so_name)
    if key not in _LOOPS:
        if so_name is None:
            _LOOPS[key] = VirtualMachineLoop(structure)
        else:
            path = cache_dir() / so_name
            if not path.exists():
                if blob is None:
                    raise RuntimeError(f"compiled loop {path} is missing on this worker")
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_bytes(blob)
                os.replace(tmp, path)
            _LOOPS[key] = CompiledLoop(structure, path)
    return _LOOPS[key]


def execute(task: dict, blobs: dict | None = None) -> dict:
    """Run one sweep task in this process and return its row (the worker's entry point)."""
    from .simulation import loop_structure, simulate
    from .sweep_metrics import run_row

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


def _worker_main(conn) -> None:
    crash = _test_crash_hook()
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        crash(task["run_id"])
        try:
            conn.send(("ok", task["run_id"], execute(task)))
        except Exception as exc:  # noqa: BLE001 - reported as the run's failure
            tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
            conn.send(("error", task["run_id"], tb))


class LocalPool:
    """``workers`` processes; each runs one task at a time, so a death is pinned to its run."""

    def __init__(self, workers: int):
        self.n = max(1, workers)
        self.ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        self.procs: dict[int, tuple] = {}  # slot -> (process, connection, task or None)

    def _spawn(self, slot: int) -> None:
        parent, child = self.ctx.Pipe()
        p = self.ctx.Process(target=_worker_main, args=(child,), daemon=True)
        p.start()
        child.close()
        self.procs[slot] = (p, parent, None)

    def __enter__(self):
        for slot in range(self.n):
            self._spawn(slot)
        return self

    def __exit__(self, *exc):
        for _, conn, _ in self.procs.values():
            try:
                conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        for p, _, _ in self.procs.values():
            p.join(timeout=2)
            if p.is_alive():
                p.terminate()

    def capacity(self) -> int:
        return sum(1 for _, _, t in self.procs.values() if t is None)

    def submit(self, task: dict) -> None:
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
        return self.n - self.capacity()

    def wait_any(self):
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


# ------------------------------------------------------------------------------- Dask
class DaskPool:
    """The same tasks on a ``dask.distributed`` cluster at ``address``."""

    CONNECT_TIMEOUT = "5s"

    def __init__(self, address: str, blobs: dict[str, bytes]):
        try:
            from distributed import Client
        except ImportError:
            raise UsageError("--scheduler needs Dask: pip install -e '.[dask]'") from None
        try:
            self.client = Client(address, timeout=self.CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            raise UsageError(f"no Dask scheduler answers at {address} within {self.CONNECT_TIMEOUT} "
                             f"({type(exc).__name__}); check the address or start one with `dask scheduler`") from None
        self.blobs = self.client.scatter(blobs, broadcast=True) if blobs else {}
        self.futures: dict = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for f in self.futures:
            f.cancel()
        self.client.close()

    def capacity(self) -> int:
        return 1 << 30  # the scheduler queues

    def busy(self) -> int:
        return len(self.futures)

    def submit(self, task: dict) -> None:
        key = f"linkedftc-run-{task['run_id']}-{os.urandom(4).hex()}"
        fut = self.client.submit(execute, task, self.blobs, pure=False, key=key)
        self.futures[fut] = task

    def wait_any(self):
        from distributed import wait as dwait
        from distributed.client import FutureCancelledError

        done, _ = dwait(list(self.futures), return_when="FIRST_COMPLETED")
        out = []
        for fut in done:
            task = self.futures.pop(fut)
            try:
                out.append((task, "ok", fut.result()))
            except FutureCancelledError:
                out.append((task, "died", "cancelled by the scheduler"))
            except Exception as exc:  # noqa: BLE001
                name = type(exc).__name__
                kind = "died" if name in ("KilledWorker", "CommClosedError") else "error"
                out.append((task, kind, f"{name}: {exc}"))
        return out
