"""The fault-tolerance verdict of a run: did the scheme identify and compensate every failure?

Each failure window [t_i, t_{i+1}) is judged by the criteria of the scenario's [verdict] table
(:mod:`linkedftc.scenarios.criteria`):

* **identified**: from ``t_i + settle`` on, the true law (with ``admissible``: or a law that
  drives only working motors) is in force at least ``share`` of the time; exact, from the
  segments of the law in force;
* **compensated**: from ``t_i + error_settle`` on, the distance of the tracked point to its
  reference stays <= ``max_error`` over the logged rows (the error of (25) is that distance in
  rotated coordinates);
* **saturated** (only with [limits]): some motor sat at its limit during the window (flag; fails
  the window with ``fail_on_saturation``);
* **slipped** (only with [slip]): some robot needed more lateral force than friction gives
  (slip_i > 1, loop/slip.py) during the window (fails the window unless ``fail_on_slip = false``).

A window that ends before ``settle`` is "not judged"; one that ends before ``error_settle`` is
judged on identification alone (and says so).  A run passes when it did not diverge, at least
one window was judged and every judged window passes.  The same function
judges a fresh result and a run folder read back from disk (:func:`judge`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

import numpy as np

from ..scenarios.criteria import KEYS, Criteria, read_criteria
from ..scenarios.tables import Table
from .metrics import _is_sorted, _rows_in, time_on_laws

if TYPE_CHECKING:
    from .run_reader import RunRecord

#: The words of a run's verdict.
PASSED, FAILED, NOT_JUDGED = "PASSED", "FAILED", "NOT JUDGED"


def admissible_laws(bank: list[str], pattern: str) -> list[int]:
    """The 1-based laws whose pattern drives only motors that work under ``pattern`` (sigma_k <= sigma)."""
    return [k + 1 for k, p in enumerate(bank) if all(a <= b for a, b in zip(p, pattern, strict=True))]


def judge_window(w: dict[str, Any], criteria: Criteria, segs: np.ndarray, t: np.ndarray, dist: np.ndarray,
                 bank: list[str], saturated: np.ndarray | None, slip: np.ndarray | None, *,
                 sorted_: bool = False) -> dict[str, Any]:
    """The verdict of one window ``w`` (a dict of :func:`~linkedftc.outputs.metrics.window_metrics`).

    ``segs``: (t_start, t_end, law) of the law in force; ``t``, ``dist``: the logged times and the
    tracked point's distance to the reference; ``saturated``: the logged count of wheels at their
    limit (None: no limits); ``slip``: (rows, robots) of slip_i (None: not checked).  ``sorted_``:
    ``t`` and the segments are sorted (a run's always are), so slices replace masks."""
    a, b, c = w["start"], w["end"], criteria
    settle, error_settle = a + c.settle, a + c.error_settle
    laws = admissible_laws(bank, w["true_pattern"]) if c.admissible else []
    if w["true_law"] and w["true_law"] not in laws:
        laws.append(w["true_law"])
    out: dict[str, Any] = {"window": w["window"], "laws": sorted(laws)}
    inside, after = _rows_in(sorted_, t, a, b), _rows_in(sorted_, t, max(error_settle, a), b)
    if b > settle:
        meet = (slice(int(np.searchsorted(segs[:, 1], settle, side="right")),
                      int(np.searchsorted(segs[:, 0], b, side="left"))) if sorted_ else slice(None))
        out["share_identified"] = time_on_laws(segs[meet], laws, settle, b) / (b - settle)
        out["identified"] = out["share_identified"] >= c.share
    else:
        out["share_identified"] = out["identified"] = None
    d = dist[after]
    if len(d):
        out["max_error"] = float(np.nanmax(d)) if np.isfinite(d).any() else math.inf
        out["rms_error"] = float(np.sqrt(np.nanmean(d**2))) if np.isfinite(d).any() else math.inf
        out["compensated"] = bool(out["max_error"] <= c.max_error)
    else:
        out["max_error"] = out["rms_error"] = out["compensated"] = None
    if saturated is None:
        out["saturated_share"] = out["saturated"] = None
    else:
        out["saturated_share"] = float(np.mean(saturated[inside] > 0)) if len(saturated[inside]) else 0.0
        out["saturated"] = out["saturated_share"] > 0
    if slip is None:
        out["slip_peak"] = out["slipped"] = None
    else:
        out["slip_peak"] = float(np.max(slip[inside])) if len(slip[inside]) else 0.0
        out["slipped"] = out["slip_peak"] > 1
    out["passed"] = (bool(out["identified"] and out["compensated"] is not False
                          and not (c.fail_on_slip and out["slipped"])
                          and not (c.fail_on_saturation and out["saturated"]))
                     if out["identified"] is not None else None)
    return out


def judge(scenario: dict[str, Any], windows: list[dict[str, Any]], segs: np.ndarray, t: np.ndarray, dist: np.ndarray,
          status: dict[str, Any], saturated: np.ndarray | None = None,
          slip: np.ndarray | None = None) -> dict[str, Any]:
    """The run's verdict: ``passed`` (True, False or None when no window could be judged), the
    criteria, one entry per window (:func:`judge_window`) and ``text``, the line ``simulate`` prints.

    ``scenario`` is the scenario as a dict (``Scenario.to_dict()``, or summary.json's);
    ``status`` the run's (``{"code", "text", "time"}``); a scenario without [verdict] (a run
    written before it existed) is judged by the defaults."""
    criteria = read_criteria(Table(scenario.get("verdict", {}), "[verdict]", str(scenario.get("name", "")), KEYS))
    bank = list(scenario["bank"])
    sorted_ = _is_sorted(t) and _is_sorted(segs[:, 0]) and _is_sorted(segs[:, 1])
    per = [judge_window(w, criteria, segs, t, dist, bank, saturated, slip, sorted_=sorted_) for w in windows]
    judged = [v for v in per if v["passed"] is not None]
    diverged = bool(status.get("code"))
    passed = False if diverged else (all(v["passed"] for v in judged) if judged else None)
    out = {"passed": passed, "word": PASSED if passed else (NOT_JUDGED if passed is None else FAILED),
           "criteria": criteria.to_dict(),
           "identified": _all(v["identified"] for v in per),
           "compensated": False if diverged else _all(v["compensated"] for v in per),
           "saturated": None if saturated is None else any(v["saturated"] for v in per),
           "slipped": None if slip is None else any(v["slipped"] for v in per),
           "windows": per}
    out["text"] = verdict_text(out, status)
    return out


def _all(values: Iterable[bool | None]) -> bool | None:
    vals = [v for v in values if v is not None]
    return all(vals) if vals else None


def window_list(numbers: list[int]) -> str:
    """``[1, 2, 3, 5]`` -> ``"windows 1-3, 5"``; ``[4]`` -> ``"window 4"``."""
    parts: list[str] = []
    run: list[int] = []
    for n in sorted(numbers):
        if run and n == run[-1] + 1:
            run.append(n)
            continue
        if run:
            parts.append(f"{run[0]}-{run[-1]}" if len(run) > 2 else ", ".join(map(str, run)))
        run = [n]
    if run:
        parts.append(f"{run[0]}-{run[-1]}" if len(run) > 2 else ", ".join(map(str, run)))
    return ("windows " if len(numbers) > 1 else "window ") + ", ".join(parts)


def _span(values: list[float], fmt: Callable[[float], str]) -> str:
    lo, hi = min(values), max(values)
    return fmt(lo) if fmt(lo) == fmt(hi) else f"{fmt(lo)}-{fmt(hi)}"


def _pct(x: float) -> str:
    """22 %, 99.9 %, 100 %: rounded down (a share is never shown above what it is), to the whole
    percent below 99.5 %, to a tenth above."""
    if x >= 1:
        return "100"
    return f"{math.floor(100 * x)}" if x < 0.995 else f"{math.floor(1000 * x) / 10:.1f}"


def verdict_text(v: dict[str, Any], status: dict[str, Any]) -> str:
    """``verdict: FAILED — not identified in windows 1-5 (true law 22-38 % of the window after
    2 s; needs >= 90 %)``: the word, then why (or what held), then the flags."""
    c, per = v["criteria"], v["windows"]
    after, error_after = f"after {c['settle']:g} s", f"after {c['error_settle']:g} s"
    law = "true or admissible law" if c["admissible"] else "true law"
    why: list[str] = []
    if status.get("code"):
        why.append(f"the run diverged at t = {status.get('time') or 0:.3f} s ({status.get('text')})")
    bad_id = [w for w in per if w["identified"] is False and w["laws"]]
    no_law = [w["window"] for w in per if w["identified"] is False and not w["laws"]]
    if no_law:
        why.append(f"no law of the bank can be identified in {window_list(no_law)} (the true pattern is not in "
                   "the bank" + (")" if c["admissible"] else "; [verdict] admissible = true would accept a law "
                                 "that drives only working motors)"))
    if bad_id:
        why.append(f"not identified in {window_list([w['window'] for w in bad_id])} ({law} "
                   f"{_span([w['share_identified'] for w in bad_id], _pct)} % of the window {after}; "
                   f"needs >= {_pct(c['share'])} %)")
    bad_c = [w for w in per if w["compensated"] is False]
    if bad_c:
        why.append(f"not compensated in {window_list([w['window'] for w in bad_c])} (error up to "
                   f"{max(w['max_error'] for w in bad_c):.3g} m {error_after}; bound {c['max_error']:g} m)")
    slipped = [w["window"] for w in per if w["slipped"]]
    saturated = [w["window"] for w in per if w["saturated"]]
    if slipped and c["fail_on_slip"]:
        why.append(f"the wheels would have slipped in {window_list(slipped)} (the no-slip model is not valid there)")
    if saturated and c["fail_on_saturation"]:
        why.append(f"a motor at its limit in {window_list(saturated)}")
    flags = []
    if slipped and not c["fail_on_slip"]:
        flags.append(f"the wheels would have slipped in {window_list(slipped)}")
    if saturated and not c["fail_on_saturation"]:
        flags.append(f"a motor at its limit in {window_list(saturated)}")
    unjudged = [w["window"] for w in per if w["passed"] is None]
    if unjudged and v["passed"] is not None:
        flags.append(f"{window_list(unjudged)} not judged (shorter than {c['settle']:g} s)")
    no_error = [w["window"] for w in per if w["passed"] is not None and w["compensated"] is None]
    if no_error:
        flags.append(f"error not judged in {window_list(no_error)} (shorter than {c['error_settle']:g} s)")
    tail = f" (flags: {'; '.join(flags)})" if flags else ""
    if v["passed"] is None and not why:
        return f"verdict: {NOT_JUDGED} — no window lasted longer than its settling time ({c['settle']:g} s){tail}"
    if why:
        return f"verdict: {FAILED} — " + "; ".join(why) + tail
    ok = [w for w in per if w["passed"]]
    errors = [w["max_error"] for w in ok if w["max_error"] is not None]
    error = (f"; error <= {max(errors):.3g} m {error_after}, bound {c['max_error']:g} m" if errors else "")
    what = "identified and compensated" if all(w["compensated"] for w in ok) else "identified"
    return (f"verdict: {PASSED} — {what} in {window_list([w['window'] for w in ok])} "
            f"({law} >= {_pct(min(w['share_identified'] for w in ok))} % of each window {after}, needs >= "
            f"{_pct(c['share'])} %{error})" + tail)


def judge_saved(run: RunRecord) -> dict[str, Any]:
    """The verdict of a run folder read back from disk (a :class:`~linkedftc.outputs.run_reader.RunRecord`):
    summary.json's where it has one, else computed from its files as :meth:`SimulationResult.judge`
    would (the law segments, the tracked point's columns, n_saturated and slip_i where logged)."""
    if isinstance(run.summary.get("verdict"), dict) and "windows" in run.summary["verdict"]:
        saved: dict[str, Any] = run.summary["verdict"]
        return saved
    x, y = ("x_tracked", "y_tracked") if "x_tracked" in run.columns else ("x", "y")
    dist = np.hypot(run.column(x) - run.column("x_d"), run.column(y) - run.column("y_d"))
    slips = sorted((k for k in run.columns if k.startswith("slip_") and k[5:].isdigit()), key=lambda k: int(k[5:]))
    return judge(run.scenario, run.summary["windows"], run.law_segments(), run.t, dist, run.summary["status"],
                 saturated=run.columns.get("n_saturated"),
                 slip=np.column_stack([run.columns[k] for k in slips]) if slips else None)
