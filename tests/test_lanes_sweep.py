"""Sweeps in lane batches (batch/lanes.py): runs.csv keeps its meaning.

With exact lane math every row equals the scalar pool's (``--lanes off``); with vector libm
(the default) every number is within the stated bound and every text cell (status, dominant
sequence) is the same; a run's numbers do not depend on the batches (one worker or two).
"""

from __future__ import annotations

import json
import math
from collections import deque

import pytest
from sweep_rows import comparable, write_file

from linkedftc.batch.engine import run_sweep
from linkedftc.batch.lanes import Batcher
from linkedftc.batch.spec import load_sweep
from linkedftc.errors import UsageError
from linkedftc.loop.lane_loop import get_lane_loop
from linkedftc.scenarios.loop_inputs import loop_structure

#: 3 gains (one diverges at once) x 4 seeds, 2 s each, a failure at 0.5 s: 12 runs.
SPEC = """
base = "paper"
description = "test: lane batches"
[set]
duration = 2.0
"failures[1].time" = 0.5
[grid]
"gains.k1" = [1.0, 2.0, 1e4]
[monte_carlo]
seeds = 4
[analysis]
success_time = 0.5
"""
#: docs/choices.md: vector libm against libm, relative to max(1, |value|).
VECTOR_BOUND = 1e-9


def _numbers_close(a: list[dict], b: list[dict]) -> float:
    """The largest relative difference of two runs.csv's numeric cells (text cells must be equal)."""
    worst = 0.0
    for ra, rb in zip(a, b, strict=True):
        assert ra.keys() == rb.keys()
        for k, va in ra.items():
            if va == rb[k]:
                continue
            x, y = float(va), float(rb[k])  # a text cell that differs raises here
            assert math.isfinite(x) and math.isfinite(y), (k, va, rb[k])
            worst = max(worst, abs(x - y) / max(1.0, abs(x)))
    return worst


def test_lane_sweeps_keep_the_rows_of_the_scalar_pool(tmp_path):
    spec = write_file(tmp_path, "lanes.toml", SPEC)
    res = {m: run_sweep(spec, out=tmp_path / m, workers=2, progress=False, plots=False, lanes=m)
           for m in ("off", "exact", "vector")}
    rows = {m: comparable(r.folder) for m, r in res.items()}
    assert len(rows["off"]) == 12 and {r["status"] for r in rows["off"]} == {"0", "2"}
    assert rows["exact"] == rows["off"]
    assert _numbers_close(rows["off"], rows["vector"]) <= VECTOR_BOUND
    meta = json.loads((res["vector"].folder / "sweep.json").read_text())
    assert meta["lanes"]["mode"] == "vector" and meta["lanes"]["max_runs_per_batch"] >= 2
    assert json.loads((res["off"].folder / "sweep.json").read_text())["lanes"]["max_runs_per_batch"] == 1
    one = run_sweep(spec, out=tmp_path / "one", workers=1, progress=False, plots=False)  # other batches
    assert comparable(one.folder) == rows["vector"]


def test_batches_share_structure_and_keep_every_worker_busy(tmp_path):
    spec = load_sweep(write_file(tmp_path, "lanes.toml", SPEC))
    runs = spec.runs()
    (st_repr,) = {repr(loop_structure(sc)) for sc in spec.point_scenarios}
    b = Batcher(spec, "vector", {st_repr: "loop-x.so"}, {st_repr: 8}, n_workers=2)
    todo = deque(runs)
    sizes = []
    while todo:
        batch, in_lanes = b.take(todo)
        assert in_lanes
        sizes.append(len(batch))
    assert sizes == [6, 6]  # equal batches, one per worker (at most 8 lanes)
    assert [len(b.take(deque(runs))[0]) for _ in range(2)] == [6, 6]  # the size is fixed at the start
    todo = deque(runs[:3])
    b.split(runs[:3], todo)
    assert [b.take(todo) for _ in range(3)] == [([r], True) for r in runs[:3]]
    off = Batcher(spec, "off", {}, {}, n_workers=2)
    assert off.take(deque(runs)) == ([runs[0]], False)


def test_a_resumed_sweep_keeps_its_lane_mode(tmp_path):
    spec = write_file(tmp_path, "two.toml", 'base = "paper"\n[set]\nduration = 0.5\n[monte_carlo]\nseeds = 2\n')
    out = tmp_path / "out"
    run_sweep(spec, out=out, workers=1, progress=False, plots=False, lanes="exact")
    with pytest.raises(UsageError, match="the sweep ran with --lanes exact; drop --lanes vector"):
        run_sweep(resume=out, progress=False, plots=False, lanes="vector")
    run_sweep(resume=out, progress=False, plots=False)
    assert json.loads((out / "sweep.json").read_text())["lanes"]["mode"] == "exact"
    run_sweep(resume=out, progress=False, plots=False, lanes="off")  # the same numbers: allowed
    assert json.loads((out / "sweep.json").read_text())["lanes"]["mode"] == "off"

# Last in the file: a closed LocalCluster leaves a thread behind (see tests/test_sweep.py).
@pytest.mark.slow
def test_dask_workers_run_lane_batches_equal_to_the_local_pool(tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = write_file(tmp_path, "lanes.toml", SPEC)
    local = run_sweep(spec, out=tmp_path / "local", workers=2, progress=False, plots=False)
    (st,) = {loop_structure(sc) for sc in load_sweep(spec).point_scenarios}
    lane_library = get_lane_loop(st, "vector").path.name
    worker_cache = tmp_path / "worker-cache"  # empty: the lane loop reaches the workers as bytes
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, env={"LINKEDFTC_CACHE": str(worker_cache)}) as cluster:
        res = run_sweep(spec, out=tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False,
                        plots=False)
    assert comparable(res.folder) == comparable(local.folder)
    assert (worker_cache / lane_library).is_file(), "the workers did not install the scattered lane loop"
