"""The figures of ``linkedftc compare``: two or more runs of one model on the same axes.

* identification: per failure window, the share of it on the true law after settling (the
  verdict's criterion, its threshold drawn) and the number of switches (log scale), side by side;
  below, the share of each bin of time on the true law, one line per run;
* errors: the distance |e| of each run's tracked point to its reference (1-s mean) over the run,
  scaled after the start-up transient, and zoomed around each failure;
* torques: each wheel's torque (0.5-s mean), one line per run, one scale per robot.

Each figure is returned as PNG bytes (the page embeds them).
"""

from __future__ import annotations

import io

import numpy as np

from . import figure_kit as kit
from .law_errors import SMOOTH_S, distance, smoothed
from .plot_errors import ZOOM_AFTER_S, ZOOM_BEFORE_S
from .plot_torques import TORQUE_SMOOTH_S
from .plots import SWITCHING_BINS, share_on_true
from .timeline import bin_edges

#: Colours of the runs A, B, C, ...
RUN_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")


def colour(i: int) -> str:
    """The colour of the ``i``-th compared run."""
    return RUN_COLOURS[i % len(RUN_COLOURS)]


def png(fig) -> bytes:
    """The figure ``fig`` as PNG bytes (100 dpi)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return buf.getvalue()


def _failure_lines(ax, times) -> None:
    for t in times:
        ax.axvline(t, color="0.35", lw=0.9, ls=":", zorder=1)


def identification_figure(runs, letters, verdicts) -> bytes:
    """Per window the share on the true law after settling and the switch counts, per run; then
    the share of each bin on the true law over time."""
    n = len(runs)
    n_win = max(len(r.summary["windows"]) for r in runs)
    fig = kit.new_figure(figsize=(11, 5.4), layout="constrained")
    top, mid = fig.subfigures(2, 1, height_ratios=(2.2, 1.8))
    share_ax, switch_ax = top.subplots(1, 2)
    width = 0.8 / n
    x = np.arange(1, n_win + 1)
    need = float(verdicts[0]["criteria"]["share"])
    for i, (run, v) in enumerate(zip(runs, verdicts, strict=True)):
        shares = [w["share_identified"] if w["share_identified"] is not None else np.nan for w in v["windows"]]
        switches = np.array([w["n_switches"] for w in run.summary["windows"]], float)
        off = (i - (n - 1) / 2) * width
        share_ax.bar(x[:len(shares)] + off, 100 * np.asarray(shares, float), width, color=colour(i),
                     label=letters[i])
        switch_ax.bar(x[:len(switches)] + off, np.where(switches > 0, switches, np.nan), width, color=colour(i),
                      label=letters[i])
        for xi in x[:len(switches)][switches == 0] + off:  # no bar on a log axis: say it
            switch_ax.text(xi, 1.0, "0", ha="center", va="bottom", fontsize=7.5, color=colour(i))
    share_ax.axhline(100 * need, color="k", lw=0.9, ls="--")
    share_ax.text(0.5, 100 * need, f"needs ≥ {100 * need:g} %", va="bottom", fontsize=7.5)
    settle = verdicts[0]["criteria"]["settle"]
    share_ax.set(ylim=(0, 105), xticks=x, xlabel="failure window", ylabel=f"on the true law\nafter {settle:g} s [%]")
    switch_ax.set(yscale="log", ylim=(0.7, None), xticks=x, xlabel="failure window", ylabel="switches in the window")
    share_ax.legend(fontsize=8, loc="lower right")
    for ax in (share_ax, switch_ax):
        ax.grid(alpha=0.3, axis="y")
    top.suptitle("identification per failure window", fontsize=9.5)
    ax = mid.subplots()
    for i, run in enumerate(runs):
        edges = bin_edges(run.duration, SWITCHING_BINS)
        on = share_on_true(run.law_segments(), edges, run.summary["windows"], len(run.scenario["bank"]))
        ax.step(np.append(edges[:-1], edges[-1]), 100 * np.append(on, on[-1]), where="post", color=colour(i),
                lw=0.9, label=letters[i])
    _failure_lines(ax, [f["time"] for f in runs[0].scenario["failures"][1:]])
    ax.set(ylim=(-3, 103), xlim=(0, max(r.duration for r in runs)), xlabel="t [s]",
           ylabel="each bin on the\ntrue law [%]")
    ax.grid(alpha=0.3)
    mid.suptitle("share of each bin of time on the true law", fontsize=9.5)
    return png(fig)


def _distance_panels(sub, runs, letters, verdicts) -> None:
    ax = sub.subplots()
    settle = float(verdicts[0]["criteria"]["error_settle"])
    lim = 0.0
    for i, run in enumerate(runs):
        t, d = run.t, smoothed(run.t, distance(run), SMOOTH_S)
        ax.plot(*kit.envelope(t, d), color=colour(i), lw=0.9, label=letters[i])
        after = t >= min(settle, 0.5 * float(t[-1])) if len(t) else t
        if len(t) and after.any():
            lim = max(lim, float(np.nanmax(d[after])))
    bound = float(verdicts[0]["criteria"]["max_error"])
    if lim:
        ax.set_ylim(0, 1.15 * max(lim, 0.0) + 1e-9)
    ax.axhline(bound, color="#b3261e", lw=0.9, ls="-.")
    _failure_lines(ax, [f["time"] for f in runs[0].scenario["failures"][1:]])
    ax.set(xlim=(0, max(r.duration for r in runs)), xlabel="t [s]", ylabel="|e| [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    sub.suptitle(f"distance |e| of the tracked point to its reference ({SMOOTH_S:g}-s mean; scaled after "
                 f"{settle:g} s; dash-dot: the verdict's bound {bound:g} m)", fontsize=9.5)


def error_figure(runs, letters, verdicts) -> bytes:
    """|e| over the run (scaled after the transient) and zoomed around each failure of run A."""
    fails = [f["time"] for f in runs[0].scenario["failures"][1:] if f["time"] < runs[0].duration]
    fig = kit.new_figure(figsize=(11, 6.0 if fails else 3.2), layout="constrained")
    if fails:
        top, low = fig.subfigures(2, 1, height_ratios=(1.1, 1.0))
    else:
        top, low = fig, None
    _distance_panels(top, runs, letters, verdicts)
    if low is not None:
        axes = np.atleast_1d(low.subplots(1, len(fails)))
        for k, (ax, tf) in enumerate(zip(axes, fails, strict=True)):
            a, b = max(0.0, tf - ZOOM_BEFORE_S), tf + ZOOM_AFTER_S
            top_y = 0.0
            for i, run in enumerate(runs):
                rows = (run.t >= a) & (run.t <= b)
                if rows.any():
                    d = smoothed(run.t[rows], distance(run)[rows], SMOOTH_S)
                    ax.plot(run.t[rows], d, color=colour(i), lw=1.0)
                    top_y = max(top_y, float(np.nanmax(d)))
            ax.axvline(tf, color="0.35", lw=0.9, ls=":")
            ax.set(xlim=(a, b), ylim=(0, 1.12 * top_y + 1e-9), xlabel="t [s]")
            ax.set_ylabel("|e| [m]" if k == 0 else "")
            ax.set_title(f"failure at {tf:g} s", fontsize=8.5)
            ax.tick_params(labelsize=7.5)
            ax.grid(alpha=0.3)
        low.suptitle("zoomed around each failure (the scale of each zoom is its own)", fontsize=9)
    return png(fig)


def torque_figure(runs, letters) -> bytes:
    """Each wheel's torque (moving mean) per run, a row per robot, one scale per robot."""
    wheels = [c for c in runs[0].columns if c.startswith("tau_")]
    robots = sorted({int("".join(ch for ch in w[4:] if ch.isdigit())) for w in wheels})
    fig = kit.new_figure(figsize=(11, 1.2 + 2.0 * len(robots)), layout="constrained")
    axes = np.atleast_2d(fig.subplots(len(robots), 2, sharex=True, squeeze=False))
    for row, robot in zip(axes, robots, strict=True):
        mine = [w for w in wheels if "".join(ch for ch in w[4:] if ch.isdigit()) == str(robot)]
        lim = 0.0
        for ax, w in zip(row, mine, strict=False):
            for i, run in enumerate(runs):
                if w in run.columns:
                    tau = smoothed(run.t, run.columns[w], TORQUE_SMOOTH_S)
                    ax.plot(*kit.envelope(run.t, tau), color=colour(i), lw=0.8, label=letters[i])
                    lim = max(lim, float(np.nanmax(np.abs(tau))) if len(tau) else 0.0)
            ax.set_ylabel(f"{kit.label(w)} [{runs[0].units.get(w, 'N m')}]")
            ax.grid(alpha=0.3)
            _failure_lines(ax, [f["time"] for f in runs[0].scenario["failures"][1:]])
        for ax in row:
            ax.set_ylim(-1.1 * lim - 1e-3, 1.1 * lim + 1e-3)
    axes[0, 0].legend(fontsize=8, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
        ax.set_xlim(0, max(r.duration for r in runs))
    fig.suptitle(f"torques of the driven wheels ({TORQUE_SMOOTH_S:g}-s mean; one scale per robot)", fontsize=10)
    return png(fig)
