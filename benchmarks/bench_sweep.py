"""Throughput of `linkedftc sweep`: the scalar pool against lane batches, side by side in one run.

    python benchmarks/bench_sweep.py [--seeds 20] [--repeats 3] [--workers 2]   (part of `make bench`)

1. The simulation core, in this process, on one core: the scalar loop's steps per second
   (time inside the C loop) against the lane loop's (W runs per call: W x steps over the
   time inside the call), on the paper scenario, 100 s per run; lane math "exact" (bit for
   bit the scalar loop's) and "vector" (libmvec sin, cos).  Target: lanes >= 2x the scalar core.
2. The shipped paper-monte-carlo sweep (both monitors; ``--seeds`` noise seeds instead of its
   100, so that the bench takes minutes, not a quarter of an hour), each mode as its own
   `linkedftc sweep` process on ``--workers`` workers, as a user runs it, with a warm cache
   of compiled loops (one sweep of two runs per mode compiles them first; the compilation is
   printed apart).  runs/s is sweep.json's (the runs' wall time, after compilation).  The
   modes alternate within each repeat, so that load from other users of the machine falls on
   all of them alike.  Target: lanes >= 2x the scalar pool's runs/s.
3. The earlier measure of this bench: 100 runs of the paper scenario (a [monte_carlo] of 100
   seeds) on 2 workers from an empty cache, compilation included, with the default lanes.
   Target: <= 30 s.

Every ratio is of numbers measured in this run; the median of the repeats is printed with
the range.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from linkedftc.loop.compiled import get_loop
from linkedftc.loop.inputs import loop_structure
from linkedftc.loop.lane_loop import get_lane_loop
from linkedftc.loop.lane_simulation import simulate_lanes
from linkedftc.loop.simulation import simulate
from linkedftc.scenarios.scenario import load_scenario

MODES = ("off", "exact", "vector")
SPEC = """base = "paper"
description = "bench: paper-monte-carlo with {seeds} seeds"
[grid]
"monitor.name" = ["instantaneous", "memory"]
[monte_carlo]
seeds = {seeds}
seed_start = 1
[analysis]
success_time = 5.0
"""


def core(repeats: int, duration: float = 100.0) -> dict:
    """Steps per second of one core: scalar loop, and the lane loop in each math."""
    base = load_scenario("paper").with_overrides({"duration": duration})
    st = loop_structure(base)
    scalar = get_loop(st)
    lanes = {m: get_lane_loop(st, m) for m in ("exact", "vector")}
    out: dict[str, list] = {"scalar": [], "exact": [], "vector": []}
    for rep in range(repeats):
        res = simulate(base.with_overrides({"noise.seed": rep + 1}), progress=False, loop=scalar)
        out["scalar"].append(res.steps / res.loop_time)
        for m, loop in lanes.items():
            scs = [base.with_overrides({"noise.seed": rep * loop.width + k + 1}) for k in range(loop.width)]
            results = simulate_lanes(scs, loop)
            out[m].append(sum(r.steps for r in results) / sum(r.loop_time for r in results))
    out["width"] = lanes["vector"].width
    out["backend"] = lanes["vector"].backend
    return out


def sweep(spec: Path, out: Path, cache: Path, workers: int, mode: str) -> tuple[float, float]:
    """(wall time of the process, runs/s of its runs) of one `linkedftc sweep`."""
    env = {**os.environ, "LINKEDFTC_CACHE": str(cache)}
    cmd = [sys.executable, "-m", "linkedftc", "sweep", str(spec), "--out", str(out), "--workers", str(workers),
           "--no-plots", "--quiet", "--lanes", mode]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env)
    wall = time.perf_counter() - t0
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["status"] == "complete" and meta["counts"].get("failed", 0) == 0, meta["counts"]
    return wall, meta["runs_per_s"]


def _median(v: list[float]) -> str:
    return f"{statistics.median(v):8.2f}  [{min(v):.2f} .. {max(v):.2f}]"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    print(f"CPU: {os.cpu_count()} cores; load average at start {os.getloadavg()[0]:.1f} (the machine is shared: "
          "ratios are of runs side by side)")

    c = core(args.repeats)
    print(f"\n1. simulation core, one process, paper 100 s per run; lane loop: {c['backend']}")
    print(f"{'':34} {'M steps/s (median [range])':>34} {'x scalar':>9}")
    print(f"{'scalar loop':34} {_median([v / 1e6 for v in c['scalar']]):>34} {1.0:9.2f}")
    for m in ("exact", "vector"):
        ratio = [a / b for a, b in zip(c[m], c["scalar"], strict=True)]
        print(f"{f'lane loop, {m} math':34} {_median([v / 1e6 for v in c[m]]):>34} "
              f"{statistics.median(ratio):9.2f}   (target >= 2 for vector)")

    runs = 2 * args.seeds
    print(f"\n2. paper-monte-carlo, {args.seeds} seeds x 2 monitors = {runs} runs of 500 s, {args.workers} workers, "
          "warm cache")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        spec = tmp / "mc.toml"
        spec.write_text(SPEC.format(seeds=args.seeds))
        warm = tmp / "warm.toml"
        warm.write_text(SPEC.format(seeds=1))
        compile_s = {}
        for m in MODES:
            compile_s[m], _ = sweep(warm, tmp / f"warm-{m}", tmp / "cache", args.workers, m)
        rps: dict[str, list] = {m: [] for m in MODES}
        walls: dict[str, list] = {m: [] for m in MODES}
        for rep in range(args.repeats):
            order = MODES if rep % 2 == 0 else MODES[::-1]
            for m in order:
                w, r = sweep(spec, tmp / f"out-{m}-{rep}", tmp / "cache", args.workers, m)
                walls[m].append(w)
                rps[m].append(r)
    print(f"{'--lanes':10} {'runs/s (median [range])':>30} {'wall s':>8} {'x off':>7} "
          f"{'warm-up (2 runs, compiles) s':>29}")
    for m in MODES:
        ratio = [a / b for a, b in zip(rps[m], rps["off"], strict=True)]
        print(f"{m:10} {_median(rps[m]):>30} {statistics.median(walls[m]):8.1f} {statistics.median(ratio):7.2f} "
              f"{compile_s[m]:29.1f}")
    print("target: --lanes vector >= 2x --lanes off (the scalar pool) on the same workers")

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        spec = tmp / "mc100.toml"
        spec.write_text('base = "paper"\ndescription = "bench"\n[monte_carlo]\nseeds = 100\n')
        wall, r = sweep(spec, tmp / "out", tmp / "cache", 2, "vector")
    print(f"\n3. 100 paper runs, 2 workers, empty cache (compilation included), --lanes vector: {wall:.1f} s "
          f"({r:.2f} runs/s after compiling); target <= 30 s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
