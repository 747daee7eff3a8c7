"""Issue 9's tracking results, measured: every window of the noise-free chain scenarios.

    python benchmarks/tracking_results.py [SCENARIO ...]

For each window of each scenario (default: single-, chain-3-, chain-4-, offset-hitch-, offset-chain-3-noise-free):
the law that was active most, the time the true law was held from, the time after the failure
from which the tracked point stays within TOLERANCE of its reference, its largest error over
the last 10 s of the window and at the window's end.  A window passes when the true law is
held and the error settles below TOLERANCE before the next failure.  Exit 1 if one does not.
"""

from __future__ import annotations

import sys

import numpy as np

from linkedftc import load_scenario, simulate

TOLERANCE = 1e-3  # m
SCENARIOS = ("single-noise-free", "chain-3-noise-free", "chain-4-noise-free", "offset-hitch-noise-free",
             "offset-chain-3-noise-free")


def window_rows(name: str) -> list[dict]:
    res = simulate(load_scenario(name), progress=False)
    err = res.errors
    dist = np.hypot(err[:, 0], err[:, 1])
    t, rows = res.t, []
    for w in res.windows:
        a, b = w["start"], w["end"]
        inside = (t >= a) & (t <= b)
        ti, di = t[inside], dist[inside]
        above = np.nonzero(di >= TOLERANCE)[0]
        settled = 0.0 if not len(above) else (ti[above[-1]] - a if above[-1] + 1 < len(ti) else None)
        rows.append({"scenario": name, "window": w["window"], "true": w["true_pattern"], "law": w["dominant_law"],
                     "hold": w["time_to_hold_true_law"], "settled": settled,
                     "last10": float(di[ti >= b - 10.0].max()), "final": float(di[-1]),
                     "steps_per_s": res.steps_per_second})
    return rows


def main(names: list[str]) -> int:
    print(f"{'scenario':<24} {'win':>3} {'true':>9} {'law':>4} {'hold [s]':>9} {'< 1 mm after [s]':>17} "
          f"{'max last 10 s':>14} {'final':>9}")
    bad = 0
    for name in names:
        for r in window_rows(name):
            ok = r["hold"] is not None and r["settled"] is not None
            bad += not ok
            hold = "-" if r["hold"] is None else f"{r['hold']:.3f}"
            settled = "never" if r["settled"] is None else f"{r['settled']:.2f}"
            print(f"{r['scenario']:<24} {r['window']:>3} {r['true']:>9} {r['law']!s:>4} {hold:>9} {settled:>17} "
                  f"{r['last10']:14.2e} {r['final']:9.2e}{'' if ok else '   FAILS'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:] or list(SCENARIOS)))
