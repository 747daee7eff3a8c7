"""Throughput of `linkedftc sweep`: 100 runs of the 500-s paper scenario, 1 and 2 workers.

    python benchmarks/bench_sweep.py [--runs 100]      (part of `make bench`)

Each measurement starts from an empty compiled-loop cache, so the one compilation of the
sweep is included, and runs the whole sweep in a subprocess, as a user would.  Target: 100
runs in <= 30 s with two workers on a 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run(n_runs: int, workers: int) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "mc.toml"
        spec.write_text(f'base = "paper"\ndescription = "bench"\n[monte_carlo]\nseeds = {n_runs}\n')
        env = {**os.environ, "LINKEDFTC_CACHE": f"{tmp}/cache"}
        cmd = [sys.executable, "-m", "linkedftc", "sweep", str(spec), "--out", f"{tmp}/out",
               "--workers", str(workers), "--no-plots", "--quiet"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, env=env)
        wall = time.perf_counter() - t0
        meta = json.loads((Path(tmp) / "out" / "sweep.json").read_text())
        assert meta["counts"]["ok"] == n_runs, meta["counts"]
        return wall, meta["runs_per_s"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=100)
    args = ap.parse_args()
    print(f"{'sweep of the paper scenario (500 s each)':<52} {'wall [s]':>10} {'runs/s':>8} {'target':>10}")
    for w in (1, 2):
        wall, rps = run(args.runs, w)
        target = "<= 30 s" if w == 2 and args.runs == 100 else ""
        print(f"{f'{args.runs} runs, {w} worker(s), compile included':<52} {wall:10.1f} {rps:8.2f} {target:>10}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
