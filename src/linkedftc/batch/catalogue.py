"""What each run metric of runs.csv is: its unit, its definition, which way is better and the
axis that fits it.  The sweep figures (batch/plots.py) and the sweep report (batch/report.py)
read their labels, units and scales from here, so a metric is described once.

A unit is either a logged column's ("x": the tracked point's position; "heading": theta_N's;
"torque": a wheel torque's — read from the base scenario's model) or the unit itself.  A
``kind`` says how the values behave: ``length``, ``angle``, ``torque`` and ``time`` are
physical; ``count`` can span orders of magnitude (48,000 switches against 5: a log axis);
``share`` and ``rate`` lie in 0..1 and are drawn and printed as such.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Metric:
    """One metric of a sweep: its column name, label, unit, kind (run or window), how it is defined, and which way
    is better."""

    name: str
    #: A short label for a table head or an axis (typeset: |e|, θ, τ).
    label: str
    #: A logged column's unit ("x", "heading", "torque") or the unit itself ("" for none).
    unit: str
    kind: str
    definition: str
    higher_is_better: bool = False


_RUN = "share of the runs, 0-1"
CATALOGUE: dict[str, Metric] = {m.name: m for m in (
    Metric("max_abs_error", "max |e|", "x", "length",
           "largest |e_x| or |e_y| of the tracked point against the reference over the failure windows"),
    Metric("max_abs_e_theta", "max |e_θ|", "heading", "angle",
           "largest |e_θ| (the law's heading error) over the failure windows"),
    Metric("max_final_error", "final |e|", "x", "length",
           "largest |e_x| or |e_y| at the end of a failure window (what is left once compensated)"),
    Metric("rms_error", "RMS |e|", "x", "length",
           "mean over the failure windows of sqrt(rms(e_x)^2 + rms(e_y)^2)"),
    Metric("n_switches", "switches", "switches", "count",
           "switches of the active law over the whole run (a chattering monitor makes tens of thousands)"),
    Metric("min_share_after_settle", "on true law", "share of the window, 0-1", "share",
           "worst failure window's share of time on the true law from the settling time after its start",
           higher_is_better=True),
    Metric("worst_time_to_hold", "time to hold", "s", "time",
           "longest time from a failure to the last switch onto its true law (inf: never held)"),
    Metric("identification_rate", "identified in time", "share of the failure windows, 0-1", "share",
           "share of the failure windows whose true law was held within the spec's success_time",
           higher_is_better=True),
    Metric("peak_torque", "peak |τ|", "torque", "torque",
           "largest |τ| of any wheel over the failure windows"),
    Metric("identified", "identified", _RUN, "rate",
           "runs identified in every failure window (the verdict's criterion)", higher_is_better=True),
    Metric("compensated", "compensated", _RUN, "rate",
           "runs whose tracked point stayed within the verdict's max_error after settling, every window",
           higher_is_better=True),
    Metric("passed", "passed", _RUN, "rate",
           "runs that passed the verdict (identified and compensated in every window)", higher_is_better=True),
    Metric("saturated", "saturated", _RUN, "rate", "runs with a motor at its torque limit ([limits])"),
    Metric("slipped", "slipped", _RUN, "rate", "runs whose wheels would have slipped ([slip] check)"),
)}


def metric(name: str) -> Metric:
    """The catalogue's entry of a run metric (a plain one, no unit, for a name it does not know)."""
    return CATALOGUE.get(name) or Metric(name, name, "", "", "")


def spans_decades(values, ratio: float = 50.0) -> bool:
    """True when positive values span more than ``ratio`` from least to most (a log axis fits)."""
    vals = [float(v) for v in values if v == v and abs(float(v)) != float("inf")]
    pos = [v for v in vals if v > 0]
    return bool(pos) and len(pos) == len(vals) and max(pos) / min(pos) >= ratio


def geometric(values) -> bool:
    """True for three or more positive values each a near-constant factor (> 1.3) above the last
    (gains that double at each step), or positive values spanning a factor of 20 or more."""
    vals = sorted(float(v) for v in values)
    if len(vals) < 3 or vals[0] <= 0:
        return False
    ratios = [b / a for a, b in zip(vals, vals[1:], strict=False)]
    steps = [b - a for a, b in zip(vals, vals[1:], strict=False)]
    even_steps = max(steps) - min(steps) <= 1e-9 * max(abs(v) for v in vals)
    return (not even_steps and min(ratios) > 1.3 and max(ratios) / min(ratios) < 1.3) or vals[-1] / vals[0] >= 20
