"""What the reference asks of each pattern of the bank: the peak torques along the ideal motion.

``linkedftc feasibility SCENARIO`` computes, before any simulation, the torques each failure
pattern of the scenario's bank needs to keep the chain exactly on its reference (inverse
dynamics of (17) along the ideal motion, :mod:`linkedftc.loop.feasibility`), and prints per
pattern the peak |tau_j| of each wheel against the scenario's [limits]: which failures the
robots can absorb on this path with these motors.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from ..loop.feasibility import pattern_needs
from ..model.generated import model_chain
from ..scenarios.overrides import parse_override
from ..scenarios.scenario import load_scenario

HELP = "the torques each pattern of a scenario's bank needs along its reference, against its limits"


def setup_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``linkedftc feasibility``."""
    p.add_argument("scenario", help="shipped scenario name or path to a .toml file")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any scenario key, e.g. --set limits.tau_max=10 (repeatable)")
    p.add_argument("--json", action="store_true", help="print the table as JSON")


def run(args: argparse.Namespace) -> int:
    """``linkedftc feasibility``: the torque each pattern of the bank needs along the reference, against the limits;
    the exit code."""
    sc = load_scenario(args.scenario, dict(parse_override(item) for item in args.set), source="--set")
    wheels = model_chain(sc.model).wheels
    limits = sc.limits.tau_max if sc.limits else None
    rows: list[dict[str, Any]] = []
    for need in pattern_needs(sc):
        over = [w for w, peak, lim in zip(wheels, need.peak, limits or [None] * len(wheels), strict=True)
                if lim is not None and peak > lim]
        verdict = ("singular on the path" if need.unmet > 1e-6 else
                   "no limits set" if limits is None else
                   "within the limits" if not over else f"exceeds on {', '.join(over)}")
        rows.append({"pattern": need.pattern, "peak": dict(zip(wheels, need.peak, strict=True)),
                     "at": dict(zip(wheels, need.at, strict=True)), "unmet": need.unmet, "verdict": verdict})
    if args.json:
        print(json.dumps({"scenario": sc.name, "limits": dict(zip(wheels, limits, strict=True)) if limits else None,
                          "patterns": rows}, indent=2))
        return 0
    print(f"scenario '{sc.name}': torques along the ideal motion of its reference, {sc.duration:g} s "
          f"(peak |tau| per wheel [N m]; limits: {', '.join(f'{v:g}' for v in limits) if limits else 'none'})")
    print(f"{'pattern':>{max(7, len(wheels))}} " + " ".join(f"{w:>8}" for w in wheels) + "  verdict")
    for r in rows:
        print(f"{r['pattern']:>{max(7, len(wheels))}} " + " ".join(f"{r['peak'][w]:8.3g}" for w in wheels)
              + f"  {r['verdict']}")
    return 0
