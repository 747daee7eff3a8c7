"""Fig. 5: the law's own tracking errors over the run, and |e| zoomed around each failure.

Above, one panel per error coordinate of the law (outputs/law_errors.py) over the whole run, its
scale set by the errors after the start-up transient (``error_settle`` of the verdict), so that
the centimetre-level effect of a failure shows; an off-scale transient says its peak.  Below, one
panel per failure: the distance |e| of the tracked point to its reference (what the verdict
judges) from a few seconds before the failure until it is back under the level it had before
(:func:`~linkedftc.outputs.law_errors.reconvergence`), the noise as a band around its moving
mean, the failure instant, the time it took to re-converge and the verdict's bound.
"""

from __future__ import annotations

import math
import textwrap
from typing import TYPE_CHECKING

import numpy as np

from . import figure_kit as kit
from .law_errors import SMOOTH_S, distance, error_coordinates, law_errors, reconvergence, smoothed

if TYPE_CHECKING:
    from ..outputs.result import SimulationResult

#: The zoom starts this long before each failure and lasts at least ZOOM_AFTER_S after it (longer
#: when the error takes longer to come back), up to the window's end.
ZOOM_BEFORE_S, ZOOM_AFTER_S = 5.0, 30.0
#: Zoom panels per row.
ZOOM_COLUMNS = 4
GOOD, BAD = "#1b7f3b", "#b3261e"


def _criteria(res: SimulationResult) -> dict:
    return (getattr(res, "verdict", None) or {}).get("criteria") or {"error_settle": 10.0, "max_error": 0.2}


def cite(res: SimulationResult) -> str:
    """Where the law's error coordinates come from (Fig. 5's title)."""
    return law_errors(res).cite


def tracking_errors(res: SimulationResult, save) -> None:
    """Fig. 5 of ``res`` (a :class:`~linkedftc.outputs.result.SimulationResult`), through ``save``."""
    errors = error_coordinates(res)
    fails = kit.failures(res)
    n_rows = math.ceil(len(fails) / ZOOM_COLUMNS) if fails else 0
    fig = kit.new_figure(figsize=(9.5, 1.55 * len(errors) + 2.5 * n_rows + 1.1), layout="constrained")
    if n_rows:
        top, bottom = fig.subfigures(2, 1, height_ratios=(1.55 * len(errors), 2.5 * n_rows))
    else:
        top, bottom = fig, None
    axes = np.atleast_1d(top.subplots(len(errors), 1, sharex=True))
    settle = min(float(_criteria(res)["error_settle"]), 0.5 * float(res.t[-1]))
    after = res.t >= settle
    for k, (ax, e) in enumerate(zip(axes, errors, strict=True)):
        ax.plot(*kit.envelope(res.t, e.values), lw=0.7)
        ax.set_ylabel(f"${e.tex}$ [{e.unit}]")
        ax.grid(alpha=0.3)
        kit.failure_lines(ax, res, labelled=k == 0)
        _clip_transient(ax, res.t, e.values, after, e.unit)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(0, float(res.t[-1]))
    if bottom is not None:
        _zooms(bottom, res, fails, n_rows)
    save(fig, "fig5_tracking_errors.png", cite=cite(res))


def _clip_transient(ax, t, y, after, unit) -> None:
    """Scale ``ax`` to ``y`` after the start-up transient; say the transient's peak if it is cut."""
    if not after.any() or not np.isfinite(y[after]).any():
        return
    lim = 1.15 * float(np.nanmax(np.abs(y[after]))) + 1e-9
    k = int(np.nanargmax(np.abs(np.nan_to_num(y))))
    peak = float(abs(y[k]))
    if peak > lim:
        ax.set_ylim(-lim, lim)
        ax.text(0.005, 0.96, f"start-up transient off scale (peak {peak:.3g} {unit} at t = {t[k]:.3g} s)",
                transform=ax.transAxes, ha="left", va="top", fontsize=7, color="0.3",
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85})


def _zooms(sub, res: SimulationResult, fails, n_rows) -> None:
    t, dist = res.t, distance(res)
    c = _criteria(res)
    judged = {w["window"]: w for w in (getattr(res, "verdict", None) or {}).get("windows", [])}
    axes = np.atleast_2d(sub.subplots(n_rows, ZOOM_COLUMNS, squeeze=False)).ravel()
    t_end = float(t[-1])
    for i, (ax, f) in enumerate(zip(axes, fails, strict=False)):
        nxt = fails[i + 1].time if i + 1 < len(fails) else t_end
        rc = reconvergence(t, dist, f.time, nxt)
        back = rc.time or 0.0
        a, b = max(0.0, f.time - ZOOM_BEFORE_S), min(nxt, f.time + max(ZOOM_AFTER_S, 1.5 * back + 5.0))
        rows = (t >= a) & (t <= b)
        tt, d = t[rows], dist[rows]
        tb, lo, hi = kit.band(tt, d, 600)
        ax.fill_between(tb, lo, hi, color="C0", alpha=0.22, lw=0, label="|e| (noise band)")
        ax.plot(tt, smoothed(tt, d, SMOOTH_S), color="C0", lw=1.0, label=f"{SMOOTH_S:g}-s mean")
        ax.axvline(f.time, color="0.35", lw=0.9, ls=":", zorder=1)
        ax.axhline(rc.level, color="0.5", lw=0.7, ls="--")
        top = 1.12 * float(np.nanmax(d)) if len(d) and np.isfinite(d).any() else 1.0
        ax.set_ylim(0, top)
        ax.set_xlim(a, b)
        level = f"|e| ≤ {100 * rc.level:.3g} cm" if rc.level < 0.1 else f"|e| ≤ {rc.level:.3g} m"
        if not rc.time:
            note, colour = f"no rise above its level ({level})", GOOD
        else:
            ax.axvline(f.time + rc.time, color=GOOD, lw=1.1, ls="--")
            note, colour = f"settled after {rc.time:.3g} s\n({level})", GOOD
        bound = float(c["max_error"])
        if bound <= top:
            ax.axhline(bound, color=BAD, lw=0.9, ls="-.")
        else:
            note += f"\nbound {bound:g} m: off scale"
        ax.text(0.98, 0.97, note, transform=ax.transAxes, ha="right", va="top", fontsize=7.5, color=colour,
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85})
        w = judged.get(i + 2, {})
        word = "" if w.get("passed") is None else (" — passed" if w["passed"] else " — FAILED" + (
            " (not identified)" if w.get("identified") is False else " (not compensated)"
            if w.get("compensated") is False else ""))
        ax.set_title(rf"{f.time:g} s: $\sigma$ = {f.pattern.label}{word}", fontsize=8.5,
                     color=BAD if w.get("passed") is False else "k")
        ax.set_gid("zoom")
        ax.set_xlabel("t [s]", fontsize=8)
        ax.set_ylabel("|e| [m]" if i % ZOOM_COLUMNS == 0 else "", fontsize=8)
        ax.tick_params(labelsize=7.5)
        ax.grid(alpha=0.3)
    for ax in axes[len(fails):]:
        ax.remove()
    what = (f"|e| around each failure (band: min-max, line: {SMOOTH_S:g}-s mean; dashed grey: the level it settles "
            "under, the higher of before the failure and the window's second half; green: from when it stays under "
            "it; dash-dot red: the verdict's bound)")
    sub.suptitle(textwrap.fill(what, width=int(15 * sub.figure.get_figwidth())), fontsize=8)
