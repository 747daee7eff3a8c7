"""Issue 10's studies of single runs, measured: does the paper's scheme survive a real robot?

    python benchmarks/hardware_results.py [paper | circle]

* ``paper``: the paper-hardware scenario (5 N m motors, 10 ms digital control with one sample of
  delay, plant +10 %, a partial fault in window 2, memory monitor, the paper's noise), its
  allocation exact against clip, with the memory and the paper's instantaneous monitor; and the
  paper scenario itself for reference.  Per run: each window's share of time on the true law and
  RMS tracking error, the peak torque and the slip check.
* ``circle``: the circle's double failure (friction model) under limits from the feasibility
  table's 59.5 N m up, exact allocation: whether the robots recover, the peak torque, the slip
  check.  Unlimited for reference.

The tables of docs/choices.md ("The paper's scheme on hardware") are this script's output.
"""

from __future__ import annotations

import sys

import numpy as np

from linkedftc import load_scenario, simulate

PAPER_RUNS = {
    "paper (no hardware effects)": ("paper", {}),
    "paper-hardware, exact, memory": ("paper-hardware", {}),
    "paper-hardware, clip, memory": ("paper-hardware", {"limits.allocation": "clip"}),
    "paper-hardware, exact, instantaneous": ("paper-hardware", {"monitor.name": "instantaneous"}),
    "paper-hardware, clip, instantaneous": ("paper-hardware", {"monitor.name": "instantaneous",
                                                               "limits.allocation": "clip"}),
}
CIRCLE_LIMITS = (60.0, 100.0, 150.0, 200.0, None)


def slip_text(res) -> str:
    if res.slip is None:
        return "-"
    return "/".join(f"{p:.2g}" for p in res.slip["peak"]) + (" ok" if res.slip["valid"] else " SLIPS")


def paper_table() -> None:
    print(f"{'run':<38} {'on true law per window [%]':<32} {'RMS |e| per window [mm]':<32} {'peak tau':>9} "
          f"{'slip peak':>12}")
    for label, (name, ov) in PAPER_RUNS.items():
        res = simulate(load_scenario(name).with_overrides({"slip.mu": 0.7, **ov}), progress=False)
        shares = " ".join(f"{100 * w['share_on_true_law']:5.1f}" for w in res.windows)
        rms = " ".join(f"{1e3 * np.hypot(w['rms_e_x'], w['rms_e_y']):5.1f}" for w in res.windows)
        status = "" if not res.status else f"  stopped at {res.t_fail:.1f} s: {res.status_text}"
        print(f"{label:<38} {shares:<32} {rms:<32} {np.abs(res.tau).max():9.3g} {slip_text(res):>12}{status}")


def circle_table() -> None:
    print(f"{'tau_max [N m]':>13} {'status':<36} {'final |e| [m]':>13} {'peak tau':>9} {'slip peak':>14} "
          f"{'slip > 1 [s]':>14}")
    for tau_max in CIRCLE_LIMITS:
        ov = {"slip.mu": 0.7, **({"limits.tau_max": tau_max} if tau_max else {})}
        res = simulate(load_scenario("circle").with_overrides(ov), progress=False)
        e = res.errors[-1]
        status = "ok" if not res.status else f"stopped at {res.t_fail:.1f} s ({res.status_text})"
        above = "/".join(f"{a:.3g}" for a in res.slip["time_above_1_s"])
        print(f"{tau_max or 'unlimited':>13} {status:<36} {np.hypot(e[0], e[1]):13.3g} {np.abs(res.tau).max():9.3g} "
              f"{slip_text(res):>14} {above:>14}")


def main(which: list[str]) -> int:
    for name in which or ("paper", "circle"):
        {"paper": paper_table, "circle": circle_table}[name]()
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
