"""How derivation and the compiled step grow with the chain's length N = 1..10, in one run (issue 19.2-3).

    python benchmarks/bench_chain_scaling.py [N_MAX | N,N,...]        (or: make bench-chains)

For each N (1 is ``single``, 2 the paper's ``nominal``, 3 and 4 the shipped chains, 5..10 uniform
chains of the paper's robots), on this machine and in this run:

* ``linkedftc derive --chain N --out TMP`` as a separate process: wall seconds and CPU seconds (the
  process's user + system time), and the route it took (derive.STRUCTURED_FROM);
* the structured route's derivation in this process (derive(route="structured")), for comparison;
* the compiled step: the plant (7), (50) over one RK4 step of dt = 1 ms, with the dynamic layer's
  computed torque on a constant eta_c (tau = Bbar^T (Bbar Bbar^T)^-1 (M1bar k (eta_c - eta) + M2bar eta
  + Ebar)), made of the emitted S, eta_dot, M1bar, M2bar, Ebar and Bbar and compiled with loop.c as
  the closed loop is: its operation count (CasADi's n_instructions of the step) and its speed
  (steps/s, best of REPEATS runs of STEPS steps).  The closed loop proper needs a tracking law,
  which chains longer than flat_law.FLAT_MAX_ROBOTS get from the look-ahead law of issue 19.5:
  this step is the part of it that grows with N, and it is the same step for every N;
* the closed loop itself (issue 19.3's "core speed": time inside the compiled loop, best of REPEATS),
  for every N >= 5 of the run: a chain-N scenario built like the shipped chain-10 (the look-ahead law,
  a bank of five patterns switched every 40 s, the memory monitor, noise 0.025, the figure eight scaled
  by 3, 200 s), against the paper's at N = 2 in the same run: `paper` with the same monitor (its bank has
  five patterns too, the noise is the same; its law is the paper's, since the look-ahead law is not
  derived for the on-axle pair), and plain `paper` for reference; with the step's operation count and
  the run's verdict.

Prints the growth table, the speed ratios to N = 2 (targets: N = 5 >= 0.3x, N = 10 >= 0.1x, for the
closed loop and for the plant's step) and the growth exponent p of the operation count (least squares
of log ops on log N, N = 2..N_MAX).
"""

from __future__ import annotations

import math
import os
import resource
import subprocess
import sys
import tempfile
import time
import tomllib
from contextlib import contextmanager
from pathlib import Path

import casadi as ca
import numpy as np

from linkedftc.loop.closed_loop import build_step
from linkedftc.loop.compiled import CompiledLoop, compile_step, find_compiler, get_loop
from linkedftc.model.generated import load_model
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.loop_inputs import loop_structure
from linkedftc.scenarios.scenario import SCENARIO_DIR, load_scenario, load_scenario_dict

REPEATS = 3
STEPS = 100_000
DT = 1e-3
NAMES = {1: "single", 2: "nominal"}


def model_name(n: int) -> str:
    return NAMES.get(n, f"chain-{n}")


def derive_process(n: int, out: Path) -> tuple[float, float]:
    """(wall s, CPU s) of ``linkedftc derive --chain n --out out`` in its own process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "linkedftc", "derive", "--chain", str(n), "--out", str(out)],
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"derive --chain {n} failed:\n{proc.stderr[-2000:]}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def structured_seconds(n: int) -> float:
    """Seconds of the structured route's derivation (with its checks and redundancy) in this process."""
    from linkedftc.derivation.derive import derive
    from linkedftc.derivation.description import model as mdl

    t0 = time.perf_counter()
    derive(mdl.uniform_chain(n), route="structured")
    return time.perf_counter() - t0


def plant_step(f: dict, n_q: int, n_p: int, n_tau: int) -> ca.Function:
    """lf_step(X = [q; eta], P = [p; eta_c; k], t, U) -> (X_next, [t; X], [0, 0]) (module docstring)."""
    X, P, t, U = ca.SX.sym("X", n_q + 2), ca.SX.sym("P", n_p + 3), ca.SX.sym("t"), ca.SX.sym("U", 0)
    q, eta, p = X[:n_q], X[n_q:], P[:n_p]
    eta_c, k = P[n_p:n_p + 2], P[n_p + 2]
    Bb = f["Bbar"](q, p)
    wrench = f["M1bar"](q, p) @ (k * (eta_c - eta)) + f["hbar"](q, eta, p)  # hbar = M2bar eta + Ebar (17)
    tau = Bb.T @ ca.solve(Bb @ Bb.T, wrench)

    def rate(Z):
        return ca.vertcat(f["S"](Z[:n_q], p) @ Z[n_q:], f["eta_dot"](Z[:n_q], Z[n_q:], tau, p))

    k1 = rate(X)
    k2 = rate(X + DT / 2 * k1)
    k3 = rate(X + DT / 2 * k2)
    k4 = rate(X + DT * k3)
    Xn = X + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("lf_step", [X, P, t, U], [Xn, ca.vertcat(t, X), ca.DM.zeros(2)], {"cse": True})


def step_speed(step: ca.Function, x0: np.ndarray, P: np.ndarray, cc: str) -> float:
    """Steps per second of the compiled step in loop.c, best of REPEATS."""
    with tempfile.TemporaryDirectory() as tmp:
        so = Path(tmp) / "step.so"
        so.write_bytes(compile_step(step, cc))
        loop = CompiledLoop(None, so)
        U = np.zeros((STEPS, 0))
        best = 0.0
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            _, done, status, _, _ = loop.run(x0.copy(), P, U, 0, DT, 1000, x0.size + 1)
            rate = done / (time.perf_counter() - t0)
            if status != 0 or done != STEPS:
                raise SystemExit(f"the step stopped at {done} with status {status}")
            best = max(best, rate)
        return best


def chain_scenario(n: int) -> dict:
    """The TOML dict of a chain-n scenario built like the shipped chain-10 (module docstring): its bank,
    five patterns every 40 s, is the same sequence for every n >= 5: all working, the rear half failed, then
    tau1r too, then robot 1's left wheel and the rear robot alone, then robot 1 alone (each compensable by
    the redundancy rule; successive patterns differ by several robots, which a long chain needs to be
    identified: docs/choices.md, "A chain of ten robots")."""
    data = tomllib.loads((SCENARIO_DIR / "chain-10.toml").read_text())
    half = math.ceil(n / 2)
    bank = ["11" * n, "11" * half + "00" * (n - half), "01" + "11" * (half - 1) + "00" * (n - half),
            "01" + "00" * (n - 2) + "11", "11" + "00" * (n - 1)]
    data |= {"name": f"bench-chain-{n}", "model": model_name(n), "bank": bank,
             "failures": [{"time": 40.0 * i, "pattern": b} for i, b in enumerate(bank)]}
    # robot 1's look-ahead point 0.5 m beside the reference's start, the chain straight behind it
    data["initial"] = {"x": -((n - 1) * 1.7 + data["gains"]["ell"]), "y": 0.5,
                       **{f"theta{i}": 0.0 for i in range(n, 0, -1)}}
    return data


@contextmanager
def generated_at(root: Path | None):
    """``$LINKEDFTC_GENERATED`` = ``root`` for the block (None: the default generated/)."""
    before = os.environ.pop("LINKEDFTC_GENERATED", None)
    if root is not None:
        os.environ["LINKEDFTC_GENERATED"] = str(root)
    try:
        yield
    finally:
        os.environ.pop("LINKEDFTC_GENERATED", None)
        if before is not None:
            os.environ["LINKEDFTC_GENERATED"] = before


def closed_loop(sc) -> dict:
    """The closed loop's core speed (steps/s inside the compiled loop, best of REPEATS), the step's
    operation count and the run's verdict."""
    st = loop_structure(sc)
    loop, best = get_loop(st), None
    for _ in range(REPEATS):
        res = simulate(sc, progress=False, loop=loop)
        best = res if best is None or res.steps_per_second > best.steps_per_second else best
    return {"speed": best.steps_per_second, "ops": build_step(st).n_instructions(), "verdict": best.verdict["word"]}


def measure(n: int, out: Path, cc: str) -> dict:
    wall, cpu = derive_process(n, out)
    gm = load_model(model_name(n), root=out)
    f = gm.functions
    m = gm.manifest
    n_q, n_p = len(m["chain"]["coordinates"]), len(m["parameters"])
    step = plant_step(f, n_q, n_p, len(m["chain"]["torques"]))
    p = np.array([e["default"] for e in m["parameter_info"]])
    x0 = np.zeros(n_q + 2)
    x0[n_q] = 0.5
    P = np.concatenate([p, [0.5, 0.1, 2.0]])  # eta_c = [0.5 m/s, 0.1 rad/s], k = 2 /s
    folder = out if n == 2 else out / model_name(n)
    size = sum(f.stat().st_size for f in (folder / "c").iterdir())
    row = {"n": n, "route": m.get("derivation_route", {}).get("route", "?"), "wall": wall, "cpu": cpu,
           "structured": structured_seconds(n), "ops": step.n_instructions(), "speed": step_speed(step, x0, P, cc),
           "c_bytes": size}
    if n >= 5:
        with generated_at(out):
            row["loop"] = closed_loop(load_scenario_dict(chain_scenario(n), f"bench chain-{n}"))
    return row


def main() -> int:
    arg = sys.argv[1] if len(sys.argv) > 1 else "10"
    chains = [int(v) for v in arg.split(",")] if "," in arg else list(range(1, int(arg) + 1))
    n_max = max(chains)
    cc = find_compiler()
    if cc is None:
        print("no C compiler: the compiled step cannot be measured")
        return 1
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        os.environ.pop("LINKEDFTC_GENERATED", None)
        for n in chains:
            rows.append(measure(n, Path(tmp) / str(n), cc))
            r = rows[-1]
            print(f"N = {n:2d} ({model_name(n)}, {r['route']}): derive {r['wall']:.1f} s wall, {r['cpu']:.1f} s CPU; "
                  f"structured in-process {r['structured']:.2f} s; step {r['ops']} ops, "
                  f"{r['speed'] / 1e6:.3f} M steps/s", flush=True)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from benchmarks.bench_simulate import compiled_steps_per_s

    paper, _ = compiled_steps_per_s("paper")
    with generated_at(None):
        paper_memory = closed_loop(load_scenario("paper", {"monitor.name": "memory"}))
    ref = next((r for r in rows if r["n"] == 2), rows[0])
    base = ref["speed"]
    print("\n| N | model | route | derive wall (s) | derive CPU (s) | structured route (s) | step ops | "
          f"steps/s (M) | vs N = {ref['n']} | emitted C (kB) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['n']} | {model_name(r['n'])} | {r['route']} | {r['wall']:.1f} | {r['cpu']:.1f} | "
              f"{r['structured']:.2f} | {r['ops']} | {r['speed'] / 1e6:.3f} | {r['speed'] / base:.2f}x | "
              f"{r['c_bytes'] / 1e3:.0f} |")
    fit = [r for r in rows if r["n"] >= 2]
    if len(fit) >= 2:
        slope = np.polyfit([math.log(r["n"]) for r in fit], [math.log(r["ops"]) for r in fit], 1)[0]
        print(f"\noperation count of the step ~ N^{slope:.2f} (least squares over N = {fit[0]['n']}..{n_max})")
    targets = {5: 0.3, 10: 0.1}
    for n, want in targets.items() if ref["n"] == 2 else ():
        r = next((r for r in rows if r["n"] == n), None)
        if r:
            ratio = r["speed"] / base
            print(f"N = {n}: {ratio:.2f}x the N = 2 step (target >= {want}x): {'met' if ratio >= want else 'NOT met'}")
    print(f"paper closed-loop core in this run (bench_simulate): {paper.steps_per_second / 1e6:.2f} M steps/s")
    loops = [r for r in rows if "loop" in r]
    if loops:
        base = paper_memory["speed"]
        print("\n**The closed loop** (core speed; N = 2: `paper --monitor memory`; N >= 5: the chain-N scenario of "
              "chain_scenario, same bank size, monitor and noise):\n")
        print("| N | scenario | step ops | steps/s (M) | vs N = 2 | verdict |")
        print("|---|---|---|---|---|---|")
        print(f"| 2 | paper, memory monitor | {paper_memory['ops']} | {base / 1e6:.3f} | 1.00x | "
              f"{paper_memory['verdict']} |")
        for r in loops:
            lp = r["loop"]
            print(f"| {r['n']} | bench-chain-{r['n']} | {lp['ops']} | {lp['speed'] / 1e6:.3f} | "
                  f"{lp['speed'] / base:.2f}x | {lp['verdict']} |")
        for n, want in targets.items():
            r = next((r for r in loops if r["n"] == n), None)
            if r:
                ratio = r["loop"]["speed"] / base
                print(f"closed loop, N = {n}: {ratio:.2f}x the N = 2 loop (target >= {want}x): "
                      f"{'met' if ratio >= want else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
