"""The exported controller's step: worst-case and mean time of one lfc_step, and its memory.

    python benchmarks/bench_export.py [--scenario paper-hardware] [--cc gcc]   (part of `make bench`)

Exports the scenario's controller (`linkedftc export controller`), builds it with its own
Makefile (-O2 and the strict flags) and -fstack-usage, and runs it in the loop against the
exported plant over the whole scenario, timing every lfc_step with clock_gettime (the plant's
steps are not timed).  Prints the mean, the 99.9th percentile and the worst time of one
controller step, the worst as a share of the sample period T_s, and the memory: the state and
parameter structs the caller owns, the library's static data (text, read-only and writable data
from `objdump -h`; no writable data is the rule) and an upper bound of the stack of lfc_step's call
chain (the sum of its functions' frames, -fstack-usage).
The loop runs --repeats times and each sample keeps its least time: the worst of those is the
step's own worst case, without the preemptions of a shared machine (a single run's worst on this
2-core machine shared by several users is 20 ms and more: the scheduler's, not the controller's).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from linkedftc.export.controller_c import write_controller
from linkedftc.export.plant import plant_files
from linkedftc.scenarios.loop_inputs import input_stream
from linkedftc.scenarios.scenario import load_scenario

BENCH_C = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "linkedftc_controller.h"
#include "linkedftc_plant.h"

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv) {
  static lfc_state c;
  static lfp_state plant;
  lfc_params cp;
  lfp_params pp;
  double z0[LFP_N_Z], y[LFC_N_Y], u[LFC_N_U], tau[LFP_N_U], sigma[LFP_N_U], stuck[LFP_N_U], t0;
  long k, steps = atol(argv[3]), n_s, n = 0;
  int i, law, stuck_cols = atoi(argv[4]);
  FILE *in = fopen(argv[1], "rb"), *out = fopen(argv[2], "wb");
  (void)argc;
  lfc_default_params(&cp);
  lfp_default_params(&pp);
  if (fread(z0, sizeof(double), LFP_N_Z, in) != LFP_N_Z || lfc_init(&c, &cp) || lfp_init(&plant, &pp, z0)) return 2;
  n_s = (long)cp.sampling.n_s;
  for (i = 0; i < LFP_N_U; ++i) stuck[i] = 0;
  for (k = 0; k < steps; ++k) {
    if (fread(y, sizeof(double), LFC_N_Y, in) != LFC_N_Y || fread(sigma, sizeof(double), LFP_N_U, in) != LFP_N_U
        || (stuck_cols && fread(stuck, sizeof(double), LFP_N_U, in) != LFP_N_U)) return 2;
    if (k % n_s == 0) {
      double dt_step;
      for (i = 0; i < LFC_N_Y; ++i) y[i] = plant.z[i] + y[i];
      t0 = now();
      lfc_step(&c, (double)k * cp.sampling.dt, y, u, &law);
      dt_step = now() - t0;
      fwrite(&dt_step, sizeof dt_step, 1, out);
      ++n;
    }
    lfp_step(&plant, u, sigma, stuck, tau);
  }
  printf("%lu %lu %ld\n", (unsigned long)sizeof(lfc_state), (unsigned long)sizeof(lfc_params), n);
  return fclose(out) != 0;
}
"""


def stack_usage(folder: Path) -> dict[str, int]:
    """Bytes of stack per function, from gcc's -fstack-usage files (.su)."""
    out = {}
    for su in folder.glob("*.su"):
        for line in su.read_text().splitlines():
            m = re.match(r"\S+:\d+:\d+:(\S+)\s+(\d+)\s+\S+", line)
            if m:
                out[m.group(1)] = int(m.group(2))
    return out


def library_sections(folder: Path) -> dict[str, int]:
    """Bytes of code (.text), read-only data (.rodata*, .data.rel.ro*: the constant tables) and
    writable data (.data, .bss) of the library's objects (`objdump -h`)."""
    out = {"text": 0, "rodata": 0, "writable": 0}
    text = subprocess.run(["objdump", "-h", "linkedftc_controller.o", "lfc_casadi.o"], cwd=folder,
                          capture_output=True, text=True, check=True).stdout
    for name, size in re.findall(r"^\s*\d+\s+(\.\S+)\s+([0-9a-f]+)", text, re.M):
        kind = ("text" if name == ".text" else "writable" if name in (".data", ".bss")
                else "rodata" if name.startswith((".rodata", ".data.rel.ro")) else None)
        if kind:
            out[kind] += int(size, 16)
    return out


def bench(name: str, cc: str, repeats: int) -> dict:
    sc = load_scenario(name)
    n = int(round(sc.duration / sc.dt))
    with tempfile.TemporaryDirectory(prefix="linkedftc-bench-") as tmp:
        folder = Path(tmp)
        write_controller(sc, folder)
        for fname, text in plant_files(sc).items():
            (folder / fname).write_text(text)
        subprocess.run(["make", "-s", f"CC={cc}", "CFLAGS=-O2 -fstack-usage"], cwd=folder, check=True)
        (folder / "bench.c").write_text(BENCH_C)
        subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-O2", "bench.c", "linkedftc_plant.c", "lfp_casadi.c",
                        "liblinkedftc_controller.a", "-lm", "-o", "bench"], cwd=folder, check=True)
        U = input_stream(sc).next(0, n)
        np.concatenate([np.asarray(sc.initial.values, dtype=float), U.ravel()]).tofile(folder / "in.bin")
        stuck = int(U.shape[1] > len(sc.initial.values) + len(sc.failures[0].pattern.sigma))
        runs = []
        for _ in range(repeats):  # the same closed loop each time: sample i does the same work
            res = subprocess.run([str(folder / "bench"), str(folder / "in.bin"), str(folder / "times.bin"), str(n),
                                  str(stuck)], capture_output=True, text=True, check=True)
            runs.append(np.fromfile(folder / "times.bin"))
        state_bytes, params_bytes, samples = (int(v) for v in res.stdout.split())
        # Per sample the least of the repeats: what the step costs without the preemptions of a
        # shared machine (each repeat is preempted at other samples).
        times = np.min(runs, axis=0)
        stack = stack_usage(folder)
        sections = library_sections(folder)
    T_s = sc.sampling.period if sc.sampling else sc.dt
    chain = [f for f in stack if f.startswith(("lfc_step", "lfc_sample", "lfc_casadi_f"))]
    return {"scenario": name, "samples": samples, "mean_us": 1e6 * times.mean(),
            "p999_us": 1e6 * np.quantile(times, 0.999), "worst_us": 1e6 * times.max(), "T_s_us": 1e6 * T_s,
            "state": state_bytes, "params": params_bytes, "stack": sum(stack[f] for f in chain), **sections}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenario", action="append", help="default: paper-hardware and paper")
    ap.add_argument("--cc", default="gcc")
    ap.add_argument("--repeats", type=int, default=5, help="runs of the loop; per sample the least time is kept")
    args = ap.parse_args()
    rows = [bench(name, args.cc, args.repeats) for name in (args.scenario or ["paper-hardware", "paper"])]
    print(f"exported controller, one lfc_step ({args.cc} -O2), in the loop over the whole run, per sample the "
          f"least of {args.repeats} runs")
    print(f"{'scenario':<16} {'samples':>8} {'mean [us]':>10} {'p99.9 [us]':>11} {'worst [us]':>11} "
          f"{'worst/T_s':>10} {'state [B]':>10} {'params [B]':>11} {'stack<= [B]':>11} {'code [B]':>9} "
          f"{'const [B]':>10} {'writable [B]':>13}")
    for r in rows:
        print(f"{r['scenario']:<16} {r['samples']:>8} {r['mean_us']:10.2f} {r['p999_us']:11.2f} {r['worst_us']:11.1f} "
              f"{r['worst_us'] / r['T_s_us']:10.4f} {r['state']:>10} {r['params']:>11} {r['stack']:>11} "
              f"{r['text']:>9} {r['rodata']:>10} {r['writable']:>13}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
