"""One row of runs.csv per run, and the statistics per parameter point (aggregate.csv).

A row holds plain Python values (NumPy scalars converted), so it pickles small and every
cell of runs.csv is a plain number or text.  The verdict (outputs/verdict.py) gives the columns
``identified``, ``compensated``, ``passed``, ``saturated`` and ``slipped`` of each run (and
``w<i>_identified``, ``w<i>_compensated``, ``w<i>_passed`` of each window): 1 or 0, empty where
not judged (a window shorter than its settling time) or not checked (no [limits], no [slip]);
their mean over a parameter point's runs (aggregate.csv: ``passed_mean``) is its pass rate.
``worst_time_to_hold`` is ``inf`` for a run whose true law was never held: the aggregate keeps
such values (a point where some seeds never hold has an infinite mean and upper percentiles, no
std), and drops only missing ones (NaN).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..outputs.metrics import peak_key
from .files import plain

if TYPE_CHECKING:
    from ..outputs.result import SimulationResult

#: Run-level metrics of runs.csv that the aggregation and the plots know (see run_metrics).
VERDICT_METRICS = ("identified", "compensated", "passed", "saturated", "slipped")
RUN_METRICS = ("max_abs_error", "max_abs_e_theta", "max_final_error", "rms_error", "n_switches",
               "min_share_after_settle", "worst_time_to_hold", "identification_rate", "peak_torque",
               *VERDICT_METRICS)
#: Per-window verdict values copied into runs.csv as w<i>_<name> (1, 0 or empty).
WINDOW_VERDICT = ("identified", "compensated", "passed")
#: Per-window metrics copied into runs.csv as w<i>_<name>.
WINDOW_METRICS = ("max_abs_e_x", "max_abs_e_y", "max_abs_e_theta", "rms_e_x", "rms_e_y", "final_e_x", "final_e_y",
                  "final_e_theta", "time_to_true_law", "time_to_hold_true_law", "share_on_true_law",
                  "share_on_true_law_after_settle", "share_on_admissible_law", "n_switches", "dominant_law")
RUN_FIELDS = ("status", "status_text", "t_fail", "error", "dominant_sequence", "steps_per_s", "wall_time_s")
PERCENTILES = (5, 50, 95)


def failure_windows(windows: list[dict]) -> list[dict]:
    """The windows that follow a change of the true pattern (and the first, if it is a failure)."""
    return [w for w in windows if w["window"] > 1 or "0" in w["true_pattern"]]


def run_metrics(windows: list[dict], success_time: float, n_events: int, wheels: tuple[str, ...]) -> dict:
    """Run-level figures over the failure windows (NaN when there is none); ``wheels``: the model's."""
    fw = failure_windows(windows) or windows

    def worst(key, f=max):
        vals = [w[key] for w in fw if w[key] is not None]
        return f(vals) if vals else math.nan

    held = [w["time_to_hold_true_law"] for w in fw]
    return {
        "max_abs_error": max(max(w["max_abs_e_x"], w["max_abs_e_y"]) for w in fw) if fw else math.nan,
        "max_abs_e_theta": worst("max_abs_e_theta"),
        "max_final_error": max(max(abs(w["final_e_x"]), abs(w["final_e_y"])) for w in fw) if fw else math.nan,
        "rms_error": float(np.mean([math.hypot(w["rms_e_x"], w["rms_e_y"]) for w in fw])) if fw else math.nan,
        "n_switches": n_events,
        "min_share_after_settle": worst("share_on_true_law_after_settle", min),
        "worst_time_to_hold": max((h if h is not None else math.inf) for h in held) if held else math.nan,
        "identification_rate": (float(np.mean([h is not None and h <= success_time for h in held]))
                                if held else math.nan),
        "peak_torque": max(max(w[peak_key(j)] for j in wheels) for w in fw) if fw else math.nan,
    }


def _flag(value) -> int | None:
    """A verdict's True/False as 1/0 (a rate is their mean); None (not judged) stays None."""
    return None if value is None else int(bool(value))


def verdict_metrics(verdict: dict) -> dict:
    """The run's verdict as runs.csv columns (:data:`VERDICT_METRICS`), 1/0 or None."""
    return {m: _flag(verdict.get(m)) for m in VERDICT_METRICS}


def columns(varied: list[str], n_windows: int) -> list[str]:
    """The columns of runs.csv: ids, the varied fields, the run's fields and metrics, then the metrics of each
    window."""
    per_window = [f"w{i}_{m}" for i in range(1, n_windows + 1) for m in (*WINDOW_METRICS, *WINDOW_VERDICT)]
    return ["run_id", "point_id", "key", *varied, *RUN_FIELDS, *RUN_METRICS, *per_window]


def run_row(task: dict, res: SimulationResult) -> dict:
    """The runs.csv row of one finished run ``res`` of ``task``: status, timings, metrics and verdict per run and
    per window."""
    row = {"run_id": task["run_id"], "point_id": task["point_id"], "key": task["key"], **task["varied"]}
    row.update(status=res.status, status_text=res.status_text, t_fail=res.t_fail, error="",
               dominant_sequence=res.dominant_sequence, steps_per_s=res.steps_per_second,
               wall_time_s=res.wall_time)
    row.update(run_metrics(res.windows, task["success_time"], len(res.events), res.structure.chain.wheels))
    row.update(verdict_metrics(res.verdict))
    for w in res.windows:
        for m in WINDOW_METRICS:
            row[f"w{w['window']}_{m}"] = w[m]
    for v in res.verdict["windows"]:
        for m in WINDOW_VERDICT:
            row[f"w{v['window']}_{m}"] = _flag(v[m])
    return {k: plain(v) for k, v in row.items()}


def sweep_verdict(rows: list[dict]) -> dict:
    """The sweep's verdict over the runs that finished (runs.csv rows): how many ``passed``, the
    rate of each verdict column among the runs that have it, and ``text``, the line ``sweep`` prints."""
    done = [r for r in rows if cell_number(r.get("status")) >= 0]
    rates: dict[str, float | None] = {}
    for m in VERDICT_METRICS:
        vals = [cell_number(r.get(m)) for r in done]
        vals = [v for v in vals if not math.isnan(v)]
        rates[m] = (sum(vals) / len(vals)) if vals else None
    n_passed = sum(1 for r in done if cell_number(r.get("passed")) == 1)
    n_unjudged = sum(1 for r in done if math.isnan(cell_number(r.get("passed"))))
    n_failed_runs = len(rows) - len(done)
    word = ("NOT JUDGED" if n_unjudged == len(done) and not n_failed_runs else
            "PASSED" if done and n_passed == len(done) and not n_failed_runs else "FAILED")
    shown = ", ".join(f"{m} {100 * r:.0f} %" for m in ("identified", "compensated") if (r := rates[m]) is not None)
    flags = ", ".join(f"{m} {100 * r:.0f} %" for m in ("saturated", "slipped") if (r := rates[m]))
    text = (f"verdict: {word} — {n_passed} of {len(done)} runs passed" + (f" ({shown})" if shown else "")
            + (f"; {n_unjudged} not judged (no window lasted its settling time)" if n_unjudged else "")
            + ("; compensation not judged (no window lasted its error_settle)"
               if done and rates["compensated"] is None and n_unjudged < len(done) else "")
            + (f"; flags: {flags} of the runs checked" if flags else "")
            + (f"; {n_failed_runs} runs failed to run" if n_failed_runs else ""))
    return {"word": word, "n_runs": len(done), "n_passed": n_passed, "n_unjudged": n_unjudged, "rates": rates,
            "text": text}


def failed_row(task: dict, reason: str) -> dict:
    """The runs.csv row of a run that could not run (status -1, ``reason`` as its error)."""
    return {"run_id": task["run_id"], "point_id": task["point_id"], "key": task["key"], **task["varied"],
            "status": -1, "status_text": "failed", "error": reason}


def is_number_text(v) -> bool:
    """True for numbers and for text that parses as one (a runs.csv cell)."""
    try:
        float(v)
        return True
    except (TypeError, ValueError):
        return False


def cell_number(v) -> float:
    """A runs.csv cell as a float (NaN for text that is not a number)."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def aggregate(rows: list[dict], varied: list[str], metrics: tuple[str, ...]) -> list[dict]:
    """Per parameter point (all varied fields but noise.seed): n, then mean, std, p5/p50/p95."""
    point_fields = [v for v in varied if v != "noise.seed"]
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(f) for f in point_fields), []).append(r)
    out = []
    for key, rs in sorted(groups.items(), key=lambda kv: min(int(r["run_id"]) for r in kv[1])):
        agg = dict(zip(point_fields, key, strict=True))
        ok = [r for r in rs if cell_number(r.get("status")) >= 0]
        agg.update(n_runs=len(rs), n_failed=len(rs) - len(ok),
                   n_diverged=sum(1 for r in ok if cell_number(r.get("status")) > 0))
        for m in metrics:
            vals = np.array([cell_number(r.get(m)) for r in ok], dtype=float)
            vals = np.sort(vals[~np.isnan(vals)])
            finite = np.isfinite(vals).all()
            agg[f"{m}_mean"] = float(vals.mean()) if vals.size else math.nan
            agg[f"{m}_std"] = float(vals.std(ddof=1)) if vals.size > 1 and finite else math.nan
            for p in PERCENTILES:
                agg[f"{m}_p{p}"] = _percentile(vals, p)
        out.append(agg)
    return out


def _percentile(sorted_vals: np.ndarray, p: float) -> float:
    """NumPy's linear percentile; next to an infinite value (inf - inf has no interpolation)
    the nearest of the two order statistics."""
    n = sorted_vals.size
    if not n:
        return math.nan
    if np.isfinite(sorted_vals).all():
        return float(np.percentile(sorted_vals, p))
    pos = (n - 1) * p / 100.0
    lo = int(math.floor(pos))
    a, b = float(sorted_vals[lo]), float(sorted_vals[min(lo + 1, n - 1)])
    if math.isinf(a) or math.isinf(b):
        return a if pos - lo <= 0.5 else b
    return a + (pos - lo) * (b - a)
