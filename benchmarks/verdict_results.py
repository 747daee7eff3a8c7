"""Issue 17's verdict, measured: every window of every shipped scenario against the [verdict] criteria.

    python benchmarks/verdict_results.py [SCENARIO[+KEY=VALUE...] ...]

Default: every shipped scenario, and ``paper`` with the memory monitor (``paper+monitor.name=memory``).
For each window: the share of the time after the settling time on the true law (and on an admissible
law), the largest distance of the tracked point to its reference after 2, 5 and 10 s, the share of
logged rows with a motor at its limit and the slip peak, then each run's verdict line.  This is the
measurement the defaults of scenarios/criteria.py were chosen from (docs/choices.md, "The verdict").
"""

from __future__ import annotations

import sys

import numpy as np

from linkedftc import load_scenario, simulate
from linkedftc.outputs.metrics import law_segments, time_on_laws
from linkedftc.outputs.verdict import admissible_laws
from linkedftc.scenarios.overrides import parse_override
from linkedftc.scenarios.scenario import shipped_scenarios

SETTLES = (2.0, 5.0, 10.0)


def scenario(text: str):
    name, *sets = text.split("+")
    sc = load_scenario(name)
    return sc.with_overrides(dict(parse_override(s) for s in sets)) if sets else sc


def main(names: list[str]) -> int:
    print(f"{'scenario':<34} {'win':>3} {'true':>7} {'law':>4} {'on true':>8} {'on adm.':>8} "
          + " ".join(f"{f'max|e| >{s:g}s':>12}" for s in SETTLES) + f" {'at limit':>8} {'slip':>6}")
    verdicts = []
    for text in names:
        res = simulate(scenario(text), progress=False)
        sc, v = res.scenario, res.verdict
        settle = sc.verdict.settle
        bank = [p.label for p in sc.bank]
        err = res.errors
        dist, t = np.hypot(err[:, 0], err[:, 1]), res.t
        segs = law_segments(res.events, res.steps, sc.dt)
        for w, wv in zip(res.windows, v["windows"], strict=True):
            a, b = w["start"], w["end"]
            adm = time_on_laws(segs, admissible_laws(bank, w["true_pattern"]), a + settle, b) / (b - a - settle) \
                if b > a + settle else float("nan")
            errs = []
            for s in SETTLES:
                rows = (t >= a + s) & (t < b)
                errs.append(f"{dist[rows].max():12.3g}" if rows.any() else f"{'-':>12}")
            share = wv["share_identified"]
            sat = "-" if wv["saturated_share"] is None else f"{100 * wv['saturated_share']:7.1f}%"
            slip = "-" if wv["slip_peak"] is None else f"{wv['slip_peak']:6.2f}"
            print(f"{text:<34} {w['window']:>3} {w['true_pattern']:>7} {w['dominant_law']!s:>4} "
                  f"{'-' if share is None else f'{100 * share:7.1f}%':>8} {100 * adm:7.1f}% {' '.join(errs)} "
                  f"{sat:>8} {slip:>6}")
        verdicts.append((text, v["text"]))
    print()
    for text, line in verdicts:
        print(f"{text}: {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:] or [*shipped_scenarios(), "paper+monitor.name=memory"]))
