"""How the filter pole gamma of (59) and the monitor shape identification (docs/choices.md).

    python benchmarks/gamma_study.py [--seeds 3]

For each gamma: the noise-free paper scenario with the paper's instantaneous cost (63), and
the noisy one (std 0.025) with the memory monitor and its defaults, over several noise seeds.  Prints a
Markdown table of the measured identification and tracking figures.
"""

from __future__ import annotations

import argparse

import numpy as np

from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.scenario import load_scenario

GAMMAS = (0.5, 1.0, 2.0, 3.0, 5.0, 10.0, 20.0)


def figures(res) -> dict:
    w = res.windows[1:]  # the four failure windows
    held = [x["time_to_hold_true_law"] for x in w]
    return {
        "seq": res.dominant_sequence,
        "switches": len(res.events),
        "min_share": min(x["share_on_true_law_after_settle"] for x in w),
        "worst_hold": max(h if h is not None else np.inf for h in held),
        "max_err": max(max(x["max_abs_e_x"], x["max_abs_e_y"]) for x in w),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    print("| gamma | noise-free (63): sequence, switches, worst time to hold [s], max error [m] |"
          " noisy memory: sequences, min share after 2 s, max error [m] |")
    print("|---|---|---|")
    for g in GAMMAS:
        clean = figures(simulate(load_scenario("paper-noise-free").with_overrides({"switching.gamma": g}),
                                 progress=False))
        noisy = [figures(simulate(load_scenario("paper").with_overrides(
            {"switching.gamma": g, "monitor.name": "memory", "noise.seed": s}),
            progress=False)) for s in range(1, args.seeds + 1)]
        print(f"| {g} | {clean['seq']}, {clean['switches']}, {clean['worst_hold']:.2f}, {clean['max_err']:.4f} |"
              f" {', '.join(sorted({n['seq'] for n in noisy}))}, {min(n['min_share'] for n in noisy):.3f},"
              f" {max(n['max_err'] for n in noisy):.3f} |", flush=True)


if __name__ == "__main__":
    main()
