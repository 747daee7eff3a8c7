"""Throughput of `linkedftc sweep`: the scalar pool against lane batches, side by side in one run.

    python benchmarks/bench_sweep.py [--seeds 20] [--repeats 3] [--workers 2]   (part of `make bench`)

1. The simulation core, in this process, on one core: the scalar loop's steps per CPU second
   (CPU time of the thread inside the C loop) against the lane loop's (W runs per call: W x
   steps over the CPU time inside the calls), on the paper scenario, 50 s per run, the order
   alternating from repeat to repeat; lane math "exact" (bit for bit the scalar loop's) and
   "vector" (libmvec sin, cos).  Target: lanes >= 2x the scalar core.
2. The shipped paper-monte-carlo sweep (both monitors; ``--seeds`` noise seeds instead of its
   100, so that the bench takes minutes, not a quarter of an hour), each mode as its own
   `linkedftc sweep` process on ``--workers`` workers, as a user runs it, with a warm cache
   of compiled loops (one sweep of two runs per mode compiles them first; the compilation is
   printed apart).  runs/s is sweep.json's (the runs' wall time, after compilation); runs per
   CPU second are over the CPU time of the sweep and its workers (getrusage).  The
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
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from linkedftc.loop.compiled import get_loop
from linkedftc.loop.lane_loop import get_lane_loop
from linkedftc.runs.lane_simulation import simulate_lanes
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.loop_inputs import loop_structure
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


class CpuTimed:
    """A loop whose calls into C are timed in CPU seconds of the calling thread (the C loop runs
    in it): unlike wall time, not inflated by other users' processes on a shared machine."""

    def __init__(self, loop):
        self.loop, self.cpu = loop, 0.0

    def __getattr__(self, name):
        return getattr(self.loop, name)

    def run(self, *args):
        t0 = time.thread_time()
        out = self.loop.run(*args)
        self.cpu += time.thread_time() - t0
        return out


def core(repeats: int, duration: float = 50.0) -> dict:
    """Steps per CPU second of one core: the scalar loop, and the lane loop in each math."""
    base = load_scenario("paper").with_overrides({"duration": duration})
    st = loop_structure(base)
    scalar = get_loop(st)
    lanes = {m: get_lane_loop(st, m) for m in ("exact", "vector")}
    out: dict = {"scalar": [], "exact": [], "vector": []}
    for rep in range(repeats):
        order = ("scalar", "exact", "vector") if rep % 2 == 0 else ("vector", "exact", "scalar")
        for m in order:
            if m == "scalar":
                timed = CpuTimed(scalar)
                res = simulate(base.with_overrides({"noise.seed": rep + 1}), progress=False, loop=timed)
                out[m].append(res.steps / timed.cpu)
                continue
            timed = CpuTimed(lanes[m])
            scs = [base.with_overrides({"noise.seed": rep * timed.width + k + 1}) for k in range(timed.width)]
            results = simulate_lanes(scs, timed)
            out[m].append(sum(r.steps for r in results) / timed.cpu)
    out["width"] = lanes["vector"].width
    out["backend"] = lanes["vector"].backend
    return out


def sweep(spec: Path, out: Path, cache: Path, workers: int, mode: str) -> tuple[float, float, float]:
    """(wall time of the process, runs/s of its runs, runs per CPU second of the sweep and its
    workers) of one `linkedftc sweep`."""
    env = {**os.environ, "LINKEDFTC_CACHE": str(cache)}
    cmd = [sys.executable, "-m", "linkedftc", "sweep", str(spec), "--out", str(out), "--workers", str(workers),
           "--no-plots", "--quiet", "--lanes", mode]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["status"] == "complete" and meta["counts"].get("failed", 0) == 0, meta["counts"]
    return wall, meta["runs_per_s"], meta["counts"]["done"] / cpu


def _median(v: list[float]) -> str:
    return f"{statistics.median(v):8.2f}  [{min(v):.2f} .. {max(v):.2f}]"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--sections", default="1,2,3", help="which measures to run, e.g. 1 or 1,2")
    args = ap.parse_args()
    sections = {int(x) for x in args.sections.split(",")}
    print(f"CPU: {os.cpu_count()} cores; load average at start {os.getloadavg()[0]:.1f} (the machine is shared: "
          "ratios are of runs side by side)")

    if 1 in sections:
        print_core(core(max(args.repeats, 5)))
    if 2 in sections:
        monte_carlo(args)
    if 3 in sections:
        cold_hundred()
    return 0


def print_core(c: dict) -> None:
    print(f"\n1. simulation core, one process, paper 50 s per run; lane loop: {c['backend']}")
    print(f"{'':34} {'M steps/CPU s (median [range])':>34} {'x scalar':>9}")
    print(f"{'scalar loop':34} {_median([v / 1e6 for v in c['scalar']]):>34} {1.0:9.2f}")
    for m in ("exact", "vector"):
        ratio = [a / b for a, b in zip(c[m], c["scalar"], strict=True)]
        print(f"{f'lane loop, {m} math':34} {_median([v / 1e6 for v in c[m]]):>34} "
              f"{statistics.median(ratio):9.2f}   (target >= 2 for vector)")


def monte_carlo(args) -> None:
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
            compile_s[m], _, _ = sweep(warm, tmp / f"warm-{m}", tmp / "cache", args.workers, m)
        rps: dict[str, list] = {m: [] for m in MODES}
        per_cpu: dict[str, list] = {m: [] for m in MODES}
        for rep in range(args.repeats):
            order = MODES if rep % 2 == 0 else MODES[::-1]
            for m in order:
                _, r, c = sweep(spec, tmp / f"out-{m}-{rep}", tmp / "cache", args.workers, m)
                rps[m].append(r)
                per_cpu[m].append(c)
    print(f"{'--lanes':10} {'runs/s (median [range])':>30} {'x off':>7} {'runs/CPU s (median [range])':>32} "
          f"{'x off':>7} {'warm-up s':>10}")
    for m in MODES:
        ratio = [a / b for a, b in zip(rps[m], rps["off"], strict=True)]
        cpu_ratio = [a / b for a, b in zip(per_cpu[m], per_cpu["off"], strict=True)]
        print(f"{m:10} {_median(rps[m]):>30} {statistics.median(ratio):7.2f} {_median(per_cpu[m]):>32} "
              f"{statistics.median(cpu_ratio):7.2f} {compile_s[m]:10.1f}")
    print("runs/s: sweep.json's (wall time of the runs); runs/CPU s: runs over the CPU time of the sweep process and "
          "its workers (not inflated by other users' load); warm-up: wall time of a first 2-run sweep, which compiles")
    print("target: --lanes vector >= 2x --lanes off (the scalar pool) on the same workers")


def cold_hundred() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        spec = tmp / "mc100.toml"
        spec.write_text('base = "paper"\ndescription = "bench"\n[monte_carlo]\nseeds = 100\n')
        wall, r, _ = sweep(spec, tmp / "out", tmp / "cache", 2, "vector")
    print(f"\n3. 100 paper runs, 2 workers, empty cache (compilation included), --lanes vector: {wall:.1f} s "
          f"({r:.2f} runs/s after compiling); target <= 30 s")


if __name__ == "__main__":
    sys.exit(main())
