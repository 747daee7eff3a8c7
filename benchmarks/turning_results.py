"""The look-ahead law's smallest turn, measured: circles either side of the steady bound, full runs.

    python benchmarks/turning_results.py

For each case (model, hinge offset, radius as a multiple of the bound of loop/turning.py): the
noise-free scenario of the model on a circle at 1 m/s for 120 s with no failure, run in full
(`allow_tight_turns = true`, so that runs below the bound are not refused), against what the
check predicts from the kinematic closed loop (loop/turning.py: trailer_problem).  Prints the
run's status, its stop time, when a trailer first moves backward after the start at rest (5 s,
trailer_results.py's speeds), the largest |phi_i| and the prediction.  Exit 1 if a prediction
and its run disagree on whether the trailers fail (a stop, or a trailer backward).
"""

from __future__ import annotations

import math
import sys

import numpy as np
from trailer_results import SETTLE, trailer_motion

from linkedftc import load_scenario, simulate
from linkedftc.loop.turning import steady_turn_bound, trailer_problem

#: (scenario, [parameters] edits, the radius over the steady bound)
CASES = [(s, edits, f) for s, edits in (("offset-hitch-noise-free", {}), ("offset-hitch-noise-free", {"e": -0.2}),
                                        ("offset-chain-3-noise-free", {}))
         for f in (0.97, 0.99, 0.997, 1.003, 1.01, 1.05)]


def case(name: str, edits: dict, factor: float) -> tuple[bool, bool]:
    base = load_scenario(name, {f"parameters.{k}": v for k, v in edits.items()})
    k, p = base.gains.law_values, base.plant_parameters
    bound = steady_turn_bound(base.model, base.law, k, p)
    R = factor * bound.radius
    pattern = base.bank[0].label
    sc = load_scenario(name, {**{f"parameters.{k}": v for k, v in edits.items()}, "reference.kind": "circle",
                              "reference.radius": R, "reference.speed": 1.0, "duration": 120.0,
                              "allow_tight_turns": True, "failures": [{"time": 0.0, "pattern": pattern}]})
    q0 = tuple(sc.initial.values[:len(sc.initial.values) - 2])
    predicted = trailer_problem(sc.model, sc.law, "circle", tuple(sc.reference.params), tuple(k),
                                    tuple(sc.parameters), tuple(p), q0, sc.duration)
    res = simulate(sc, progress=False)
    n = len(res.structure.chain.links)
    phi = np.abs([res.column(f"theta{i}") - res.column(f"theta{i + 1}") for i in range(1, n + 1)])
    shown = ", ".join(f"{math.degrees(x):.1f}" for x in phi.max(axis=1))
    t, _, v = trailer_motion(res)
    back = (v < 0).any(axis=1) & (t > SETTLE)
    stop = f"stop {res.t_fail:.1f} s ({res.status_text})" if res.status else "ran 120 s"
    stop += f", backward from {t[back.argmax()]:.1f} s" if back.any() else ""
    guess = ("nothing" if predicted is None else f"robot {predicted.link + 1} backward from {predicted.time:.1f} s"
             if predicted.reverses else f"jackknife link {predicted.link} at {predicted.time:.1f} s")
    print(f"{name:26s} {str(edits):12s} bound {bound.radius:.4f} m  R = {factor:5.3f} x = {R:.4f} m: {stop:70s} "
          f"max |phi| {shown} deg; predicted: {guess}", flush=True)
    return bool(res.status != 0 or back.any()), predicted is not None


if __name__ == "__main__":
    results = [case(*c) for c in CASES]
    sys.exit(0 if all(a == b for a, b in results) else 1)
