"""Speed of the compiled closed loop against the per-step NumPy baseline, in one run.

    python benchmarks/bench_simulate.py        (or: make bench)

Measures, on this machine and in this process, best of REPEATS:
* the simulation core (time inside the compiled loop) on the paper scenario, 500 s, dt = 1 ms,
  5 laws, noise on; targets >= 1.5 M steps/s; and on chain-3 (three robots, the flat law, 5 laws,
  noise on), target >= 0.5 M steps/s; and on the paper with the hardware of issue 10 on — torque
  limits with the exact allocation and a digital controller (T_s = 10 ms, one sample of delay):
  target >= 1 M steps/s — alone, and with everything of paper-hardware (plant mismatch, partial
  fault, the slip check); and, for information, the paper with limits but a continuous controller;
* the work of `simulate` outside the C loop (the time of the whole call minus the loop's:
  inputs, metrics), as a share of the loop's time, median of REPEATS runs; target <= 10 %;
  and, for information, the CPU time of the inputs (noise draws, true pattern) that a thread
  fills while the loop runs (docs/choices.md);
* the whole `linkedftc simulate paper` process with a warm cache (figures included), target <= 3 s;
* the NumPy per-step baseline (benchmarks/numpy_loop.py) on the first BASELINE_STEPS steps;
* the size and write time of trajectory.csv and trajectory.npz of the paper run (docs/choices.md);
and prints the ratio (target >= 30x).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from linkedftc.loop.compiled import get_loop
from linkedftc.runs.simulation import CHUNK_STEPS, simulate
from linkedftc.scenarios.loop_inputs import input_stream, loop_structure
from linkedftc.scenarios.scenario import load_scenario

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks.numpy_loop import NumpyLoop  # noqa: E402

REPEATS = 3
BASELINE_STEPS = 2000


#: The hardware variants of the paper measured (issue 10, item 8): label -> (scenario, overrides).
HARDWARE = {
    "paper + limits (exact) + T_s 10 ms, delay 1": ("paper", {"limits.tau_max": 5.0, "sampling.period": 0.01,
                                                           "sampling.delay": 1}),
    "paper-hardware (all of it, slip check on)": ("paper-hardware", {}),
    "paper + limits (exact), continuous": ("paper", {"limits.tau_max": 5.0}),
}


def compiled_steps_per_s(name: str, overrides: dict | None = None):
    """The fastest of REPEATS runs, and the median share of a run's time spent outside the loop."""
    sc = load_scenario(name).with_overrides(overrides or {})
    loop = get_loop(loop_structure(sc))
    runs, outside = [], []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        res = simulate(sc, progress=False, loop=loop)
        outside.append((time.perf_counter() - t0 - res.loop_time) / res.loop_time)
        runs.append(res)
    return max(runs, key=lambda r: r.steps_per_second), statistics.median(outside)


def input_fill_seconds(name: str) -> float:
    """CPU time of a whole run's inputs, chunk by chunk as simulate fills them (best of REPEATS)."""
    sc = load_scenario(name)
    n = round(sc.duration / sc.dt)
    best = float("inf")
    for _ in range(REPEATS):
        stream = input_stream(sc)
        buffer = np.empty((CHUNK_STEPS, stream.n_u))
        t0 = time.perf_counter()
        for i0 in range(0, n, CHUNK_STEPS):
            stream.fill(buffer[:min(CHUNK_STEPS, n - i0)], i0)
        best = min(best, time.perf_counter() - t0)
    return best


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
    print(f"{'measure':<72} {'value':>10} {'target':>8}")
    rows = []
    results = {}
    targets = {"paper": ">= 1.5", "chain-3": ">= 0.5"}  # chain-3: three robots, flat law (issue 9)
    for name in ("paper", "paper-noise-free", "chain-3"):
        res, results[name + " outside"] = compiled_steps_per_s(name)
        results[name] = res
        rows.append((f"compiled core, {name} (500 s, 5 laws) [M steps/s]", res.steps_per_second / 1e6,
                     targets.get(name, "")))
    for label, (name, ov) in HARDWARE.items():
        res, _ = compiled_steps_per_s(name, ov)
        rows.append((f"compiled core, {label} [M steps/s]", res.steps_per_second / 1e6,
                     "" if "continuous" in label else ">= 1"))
    for name in ("paper", "paper-noise-free"):
        rows.append((f"simulate outside the C loop / loop time, {name} [%]", 100 * results[name + " outside"],
                     "<= 10" if name == "paper" else ""))
    fill = input_fill_seconds("paper") / results["paper"].loop_time
    rows.append(("  inputs filled by the prefetch thread, paper [% of loop]", 100 * fill, ""))
    proc = process_seconds("paper")
    rows.append(("`linkedftc simulate paper`, warm cache, figures [s]", proc, "<= 3"))
    base = baseline_steps_per_s("paper")
    rows.append((f"NumPy per-step baseline, paper [k steps/s] ({BASELINE_STEPS} steps)", base / 1e3, ""))
    rows.append(("ratio compiled / NumPy baseline, paper", rows[0][1] * 1e6 / base, ">= 30"))
    rows += trajectory_formats(results["paper"])
    for label, value, target in rows:
        print(f"{label:<72} {value:10.2f} {target:>8}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
