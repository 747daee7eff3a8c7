"""Speed of the compiled closed loop against the per-step NumPy baseline, in one run.

    python benchmarks/bench_simulate.py        (or: make bench)

Measures, on this machine and in this process, best of REPEATS:
* the simulation core (time inside the compiled loop) on the paper scenario, 500 s, dt = 1 ms,
  5 laws, noise on; targets >= 1.5 M steps/s;
* the whole `linkedftc simulate paper` process with a warm cache (figures included), target <= 3 s;
* the NumPy per-step baseline (benchmarks/numpy_loop.py) on the first BASELINE_STEPS steps;
* the size and write time of trajectory.csv and trajectory.npz of the paper run (docs/choices.md);
and prints the ratio (target >= 30x).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from linkedftc.compiled import get_loop
from linkedftc.scenario import load_scenario
from linkedftc.simulation import loop_structure, simulate

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks.numpy_loop import NumpyLoop  # noqa: E402

REPEATS = 3
BASELINE_STEPS = 2000


def compiled_steps_per_s(name: str):
    sc = load_scenario(name)
    loop = get_loop(loop_structure(sc))
    runs = [simulate(sc, progress=False, loop=loop) for _ in range(REPEATS)]
    return max(runs, key=lambda r: r.steps_per_second)


def trajectory_formats(res) -> list[tuple[str, float, str]]:
    """Size [MB] and best write time [ms] of the CSV and the .npz of one run."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, write in (("trajectory.csv", res.to_csv), ("trajectory.npz", res.to_npz)):
            path = Path(tmp) / name
            best = float("inf")
            for _ in range(REPEATS):
                t0 = time.perf_counter()
                write(path)
                best = min(best, time.perf_counter() - t0)
            rows.append((f"{name} of paper: size [MB]", path.stat().st_size / 1e6, ""))
            rows.append((f"{name} of paper: write [ms]", best * 1e3, ""))
    return rows


def process_seconds(name: str) -> float:
    best = float("inf")
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "linkedftc", "simulate", name, "--out", f"{tmp}/run", "--force", "--quiet"]
        subprocess.run(cmd, check=True)  # warms the cache
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True)
            best = min(best, time.perf_counter() - t0)
    return best


def baseline_steps_per_s(name: str) -> float:
    sc = load_scenario(name)
    loop = NumpyLoop(sc)
    best = float("inf")
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        loop.run_steps(BASELINE_STEPS)
        best = min(best, time.perf_counter() - t0)
    return BASELINE_STEPS / best


def main() -> int:
    print(f"{'measure':<60} {'value':>10} {'target':>8}")
    rows = []
    results = {}
    for name in ("paper", "paper-noise-free"):
        results[name] = res = compiled_steps_per_s(name)
        target = ">= 1.5" if name == "paper" else ""
        rows.append((f"compiled core, {name} (500 s, 5 laws) [M steps/s]", res.steps_per_second / 1e6, target))
    proc = process_seconds("paper")
    rows.append(("`linkedftc simulate paper`, warm cache, figures [s]", proc, "<= 3"))
    base = baseline_steps_per_s("paper")
    rows.append((f"NumPy per-step baseline, paper [k steps/s] ({BASELINE_STEPS} steps)", base / 1e3, ""))
    rows.append(("ratio compiled / NumPy baseline, paper", rows[0][1] * 1e6 / base, ">= 30"))
    rows += trajectory_formats(results["paper"])
    for label, value, target in rows:
        print(f"{label:<60} {value:10.2f} {target:>8}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
