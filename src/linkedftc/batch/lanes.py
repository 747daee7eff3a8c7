"""Lane batches of a sweep: runs that share a compiled structure go to a worker together and
run in the lane loop (:mod:`linkedftc.runs.lane_simulation`), one run per lane.

``lanes``: "vector" (the default: glibc's vector sin and cos, within the bound stated in
docs/choices.md of the scalar loop), "exact" (each run's numbers equal the scalar loop's bit
for bit) or "off" (every run in the scalar loop, one task each, as before).  Runs share a
batch where they share the loop structure and the logging stride (:func:`lane_group_key`):
Monte-Carlo seeds, gain and parameter grids.  A batch holds at most the lane width of runs,
fewer where the runs' results would not fit ``max_run_bytes()`` together, or where fewer keep
every worker busy (the runs to do over the workers, fixed at the start: equal batches).
A batch whose worker died or raised is split into single runs, so that a death is pinned to
its run as before; a single run of a structure with a lane loop still runs in it (one lane),
so a run's numbers never depend on how the runs were batched.
"""

from __future__ import annotations

import hashlib
import math
from collections import deque
from typing import TYPE_CHECKING

from ..errors import UsageError
from ..loop.lane_loop import get_lane_loop
from ..runs.lane_simulation import lane_group_key
from ..runs.simulation import max_run_bytes, run_bytes
from ..scenarios.loop_inputs import loop_structure

if TYPE_CHECKING:
    from .spec import SweepSpec

LANE_MODES = ("vector", "exact", "off")


def check_lanes(lanes: str) -> str:
    """``lanes`` if it is one of LANE_MODES, else a usage error naming them."""
    if lanes not in LANE_MODES:
        raise UsageError(f"--lanes {lanes}: give one of {', '.join(LANE_MODES)}")
    return lanes


def lane_libraries(spec: SweepSpec, lanes: str, log) -> tuple[dict, dict, dict]:
    """Per distinct structure (its repr): the lane library's name and width (absent where the
    structure has no lane loop), and the libraries' bytes with their SHA-256 (for Dask)."""
    names: dict[str, str] = {}
    widths: dict[str, int] = {}
    blobs: dict[str, tuple[bytes, str]] = {}
    if lanes == "off":
        return names, widths, blobs
    for sc in spec.point_scenarios:
        st = loop_structure(sc)
        if repr(st) in names or repr(st) in widths:
            continue
        loop = get_lane_loop(st, lanes, log=log)
        if loop is None:
            widths[repr(st)] = 1
            continue
        names[repr(st)], widths[repr(st)] = loop.path.name, loop.width
        data = loop.path.read_bytes()
        blobs[loop.path.name] = (data, loop.sha256 or hashlib.sha256(data).hexdigest())
    return names, widths, blobs


def lane_summary(lanes: str, names: dict, widths: dict) -> dict:
    """sweep.json's ``lanes``: the mode asked for, and the widest batch of the structures that
    have a lane loop (1 where every run goes to the scalar loop)."""
    return {"mode": lanes, "max_runs_per_batch": max((widths[k] for k in names), default=1)}


class Batcher:
    """Takes the next task's runs from the front of ``todo``: a lane batch of consecutive runs
    with the same :func:`lane_group_key`, or a single run."""

    def __init__(self, spec, lanes: str, names: dict, widths: dict, n_workers: int):
        self.spec, self.lanes, self.n_workers = spec, lanes, max(1, n_workers)
        self.names, self.widths = names, widths
        self.share: int | None = None  # runs per batch that give every worker work: set at the first take
        self.single: set[int] = set()  # runs of a failed batch: one task each from now on
        self._points: dict[int, tuple] = {}  # point id -> (group key, a scenario of the point)

    def _point(self, run) -> tuple:
        if run.point_id not in self._points:  # the seed changes neither the structure nor the logging
            sc = self.spec.base.with_overrides(run.overrides)
            self._points[run.point_id] = (lane_group_key(sc), sc)
        return self._points[run.point_id]

    def take(self, todo: deque) -> tuple[list, bool]:
        """The runs of the next task (popped from ``todo``), and whether they run in the lane loop.

        Every run of a structure that has a lane loop runs in it, alone where it must (a run of
        a failed batch), so that its numbers do not depend on the batches (nor on the number of
        workers): lanes do not interact, and each lane's math is the same in any batch.
        """
        first = todo.popleft()
        if self.lanes == "off":
            return [first], False
        key, sc = self._point(first)
        width = self.widths.get(key[0], 1)
        if key[0] not in self.names:
            return [first], False
        if first.run_id in self.single:
            return [first], True
        fit = max(1, int(max_run_bytes() // max(run_bytes(sc), 1)))
        if self.share is None:  # fewer lanes where that keeps every worker busy (a lane batch costs
            self.share = math.ceil((len(todo) + 1) / self.n_workers)  # about the same, full or not)
        n = max(1, min(width, fit, self.share))
        runs = [first]
        while todo and len(runs) < n and todo[0].run_id not in self.single and self._point(todo[0])[0] == key:
            runs.append(todo.popleft())
        return runs, True

    def split(self, runs: list, todo: deque) -> None:
        """Put the runs of a failed batch back at the front of ``todo``, to run one by one."""
        self.single.update(r.run_id for r in runs)
        todo.extendleft(reversed(runs))
