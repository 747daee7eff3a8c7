"""The Dask backend of a sweep: the tasks of :mod:`linkedftc.batch.runner` on a cluster.

It reports the same outcomes as the local pool; losing every worker or the scheduler raises
:class:`ClusterLost` (see :class:`DaskPool`).
"""

from __future__ import annotations

import logging
import os
import time

from ..errors import LinkedFTCError, UsageError
from ..runs.limits import env_number
from .runner import execute


class ClusterLost(LinkedFTCError):
    """Every Dask worker, or the scheduler, is gone: the sweep stops and can be resumed (exit 1)."""

    exit_code = 1


#: Seconds without a worker before a sweep on Dask gives up (``LINKEDFTC_DASK_LOST_AFTER``).
LOST_AFTER_S = 30.0


def _lost_after() -> float:
    """``LINKEDFTC_DASK_LOST_AFTER`` if set (a positive number of seconds), else LOST_AFTER_S."""
    return env_number("LINKEDFTC_DASK_LOST_AFTER", LOST_AFTER_S,
                      f"give a positive number of seconds (or unset it for {LOST_AFTER_S:g} s)")


class DaskPool:
    """The same tasks on a ``dask.distributed`` cluster at ``address``.

    Losing a worker is the scheduler's to handle: it gives the worker's tasks to the others
    (a task whose workers keep dying ends as ``KilledWorker``, retried once like a local
    death).  Losing every worker leaves tasks waiting forever, and losing the scheduler
    cancels them: :meth:`wait_any` watches for both and raises :class:`ClusterLost` after
    ``lost_after`` seconds without a worker (or at once without a scheduler), recording
    nothing for the runs in flight, so a resume redoes exactly those.
    """

    CONNECT_TIMEOUT = "5s"
    POLL_S = 0.5

    def __init__(self, address: str):
        try:
            from distributed import Client
        except ImportError:
            raise UsageError("--scheduler needs Dask: pip install 'linkedftc[dask]'") from None
        self.address, self.lost_after = address, _lost_after()
        self._quiet = _QuietDistributed()
        try:
            self.client = Client(address, timeout=self.CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            self._quiet.restore()
            raise UsageError(f"no Dask scheduler answers at {address} within {self.CONNECT_TIMEOUT} "
                             f"({type(exc).__name__}); check the address or start one with `dask scheduler`") from None
        self.blobs: dict[str, object] = {}
        self.raw_blobs: dict[str, bytes] = {}
        self.rescatter = False
        self.futures: dict = {}
        self.lost: str | None = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """Cancel what is still queued and close the client (a lost cluster is left as it is)."""
        try:
            if self.lost is None and self.futures:
                self.client.cancel(list(self.futures))
            self.client.close(timeout=2)
        except Exception:  # noqa: BLE001 - a lost cluster cannot be closed cleanly; nothing to keep
            pass
        if self.lost is None:
            self._quiet.restore()

    def capacity(self) -> int:
        """How many more runs may be submitted now (the scheduler queues them: no bound)."""
        return 1 << 30  # the scheduler queues

    def busy(self) -> int:
        """The number of runs submitted and not yet collected."""
        return len(self.futures)

    def submit(self, task: dict) -> None:
        """Send one run's task to the cluster (the compiled loops scattered again first, after a loss)."""
        if self.rescatter:
            self.install(self.raw_blobs)
        key = f"linkedftc-run-{task['run_id']}-{os.urandom(4).hex()}"
        fut = self.client.submit(execute, task, self.blobs, pure=False, key=key)
        self.futures[fut] = task

    def _what_is_lost(self) -> str | None:
        """'the scheduler at ...', 'every worker', or None while the cluster can run tasks."""
        if self.client.status != "running":  # "connecting" (lost, reconnecting), "closed"
            return f"the Dask scheduler at {self.address}"
        try:
            n = len(self.client.nthreads())
        except Exception:  # noqa: BLE001 - CommClosedError, OSError, TimeoutError: no scheduler
            return f"the Dask scheduler at {self.address}"
        return None if n else f"every Dask worker of {self.address}"

    def _give_up(self, what: str):
        self.lost = what
        raise ClusterLost(what)

    def install(self, blobs: dict) -> None:
        """Send the compiled loops to every worker (again after the workers holding them died)."""
        self.raw_blobs, self.rescatter = blobs, False
        self._wait_for_workers()
        self.blobs = self.client.scatter(blobs, broadcast=True) if blobs else {}

    def _wait_for_workers(self) -> None:
        since = time.monotonic()
        while (what := self._what_is_lost()) is not None:
            if "scheduler" in what or time.monotonic() - since > self.lost_after:
                self._give_up(what)
            time.sleep(self.POLL_S)

    def wait_any(self):
        """Outcomes of the tasks that ended; ``("requeue", None)`` for a task the cluster
        dropped without running it (its worker and the loop's bytes were lost): it is sent
        again, once workers are back, and counts as no attempt."""
        from distributed import wait as dwait

        since = None
        while True:
            try:
                done, _ = dwait(list(self.futures), timeout=self.POLL_S, return_when="FIRST_COMPLETED")
            except TimeoutError:
                done = set()
            except Exception:  # noqa: BLE001 - FuturesCancelledError, or the comm to the scheduler broke
                done = {f for f in self.futures if f.done()}
            if done:
                break
            what = self._what_is_lost()
            if what is None:
                since = None
                continue
            since = since if since is not None else time.monotonic()
            if "scheduler" in what or time.monotonic() - since > self.lost_after:
                self._give_up(what)
        return [self._outcome(fut) for fut in done]

    def _outcome(self, fut) -> tuple:
        task = self.futures.pop(fut)
        if fut.status == "cancelled":
            if (what := self._what_is_lost()) is not None and "scheduler" in what:
                self._give_up(what)  # cancelled because the scheduler went away: not a result
            self.rescatter = True
            return task, "requeue", None
        try:
            return task, "ok", fut.result()
        except Exception as exc:  # noqa: BLE001
            name = type(exc).__name__
            if name == "CommClosedError" and (what := self._what_is_lost()) is not None:
                self._give_up(what)
            kind = "died" if name in ("KilledWorker", "CommClosedError") else "error"
            return task, kind, f"{name}: {exc}"


class _QuietDistributed:
    """While a sweep runs on Dask, the client's loggers (``distributed.*``) log nothing below
    CRITICAL: the sweep reports a lost cluster in one line of its own.  After a loss they stay
    quiet, since the client's thread goes on reporting its failed reconnection."""

    def __init__(self):
        names = ["distributed", *(n for n in logging.root.manager.loggerDict if n.startswith("distributed."))]
        self.levels = {n: logging.getLogger(n).level for n in names}
        for n in names:
            logging.getLogger(n).setLevel(logging.CRITICAL)

    def restore(self) -> None:
        for n, level in self.levels.items():
            logging.getLogger(n).setLevel(level)
