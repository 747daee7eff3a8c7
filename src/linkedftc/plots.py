"""The paper's figures (Figs. 4-8) for one run, as PNG files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

FIGURES = {
    "fig4_trajectories.png": "Robot trajectories in the (x, y) plane",
    "fig5_tracking_errors.png": "Tracking errors x - x_d, y - y_d, theta2 - theta_d",
    "fig6_velocities.png": "Robot velocities v2 and omega1",
    "fig7_torques.png": "Control torques of the four driven wheels",
    "fig8_switching.png": "Control switching index against the true failure pattern",
}


#: Points per plotted series: longer series are reduced to the min and max of each bucket,
#: which keeps every spike visible and makes drawing a 500 s run cheap.
MAX_POINTS = 3000


def envelope(t: np.ndarray, y: np.ndarray, n: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) reduced to the min and max of n buckets, in time order (the series' envelope)."""
    if len(t) <= 2 * n:
        return t, y
    m = len(t) // n
    tb = t[: m * n].reshape(n, m)
    yb = y[: m * n].reshape(n, m)
    lo, hi = np.nanargmin(yb, axis=1), np.nanargmax(yb, axis=1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    rows = np.arange(n)
    tt = np.column_stack([tb[rows, first], tb[rows, second]]).ravel()
    yy = np.column_stack([yb[rows, first], yb[rows, second]]).ravel()
    return np.append(tt, t[m * n:]), np.append(yy, y[m * n:])


def _figure(**kw):
    """A figure without pyplot (no global state, and a faster import)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kw)
    FigureCanvasAgg(fig)
    return fig


def _failure_lines(ax, res):
    for f in res.scenario.failures[1:]:
        if f.time <= res.t[-1]:
            ax.axvline(f.time, color="0.6", lw=0.8, ls=":")


def plot_all(res, folder: Path) -> list[Path]:
    """Figs. 4-8 into ``folder``; none for a run that logged no row (it diverged at t = 0)."""
    if not len(res.t):
        return []
    folder.mkdir(parents=True, exist_ok=True)
    name = res.scenario.name
    out = []

    def save(fig, fname):
        fig.suptitle(f"{FIGURES[fname]} — scenario '{name}'", fontsize=11)
        fig.savefig(folder / fname, dpi=110)
        out.append(folder / fname)

    def subplots(rows, size, **kw):
        fig = _figure(figsize=size, layout="constrained")
        axes = fig.subplots(rows, 1, **kw)
        return fig, axes

    # Fig. 4: Robot 2 (solid), reference (dashed), Robot 1 (dash-dot: P1 = P2 + d h(theta2)).
    d = res.scenario.parameter_dict()["d"]
    x1 = res.x + d * np.cos(res.theta2)
    y1 = res.y + d * np.sin(res.theta2)
    fig, ax = subplots(1, (6.5, 6))
    ax.plot(res.x_d, res.y_d, "k--", lw=1.2, label="reference")
    ax.plot(res.x, res.y, "C0-", lw=1.0, label="Robot 2 (P2)")
    ax.plot(x1, y1, "C3-.", lw=0.8, label="Robot 1 (P1)")
    ax.plot(res.x[0], res.y[0], "C0o", ms=5)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    save(fig, "fig4_trajectories.png")

    def stacked(series, labels, size, fname):
        fig, axes = subplots(len(labels), size, sharex=True)
        for ax, y, lab in zip(axes, series, labels, strict=True):
            ax.plot(*envelope(res.t, y), lw=0.8)
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
            _failure_lines(ax, res)
        axes[-1].set_xlabel("t [s]")
        save(fig, fname)

    stacked(res.errors.T, ("x - x_d [m]", "y - y_d [m]", "θ2 - θd [rad]"), (8, 6.5), "fig5_tracking_errors.png")
    stacked(res.eta.T, ("v2 [m/s]", "ω1 [rad/s]"), (8, 5), "fig6_velocities.png")

    # Fig. 7: torques, a panel per wheel.
    fig, axes = subplots(4, (8, 7.5), sharex=True)
    for ax, tau, lab in zip(axes, res.tau.T, ("τ1r", "τ1l", "τ2r", "τ2l"), strict=True):
        ax.plot(*envelope(res.t, tau), lw=0.6)
        ax.set_ylabel(f"{lab} [N m]")
        ax.grid(alpha=0.3)
        lim = np.nanpercentile(np.abs(tau), 99.9) if np.any(tau) else 1.0
        ax.set_ylim(-1.3 * lim - 1e-3, 1.3 * lim + 1e-3)
        _failure_lines(ax, res)
    axes[-1].set_xlabel("t [s]")
    save(fig, "fig7_torques.png")

    # Fig. 8: switching index against the true pattern, and the share of each second spent
    # on the true law (legible even when noise makes k(t) chatter at every T_min).
    fig, (ax, ax2) = subplots(2, (8, 5.2), sharex=True, height_ratios=(2, 1))
    ax.step(res.t, res.true_pattern, where="post", color="0.75", lw=5, label="true pattern")
    ax.plot(*envelope(res.t, res.active_law.astype(float)), color="C0", lw=0.7, alpha=0.8,
            label="applied law k(t) (64)")
    ax.set_yticks(range(0, res.structure.n_laws + 1))
    ax.set_ylim(-0.3, res.structure.n_laws + 0.5)
    ax.set_ylabel("index in the bank")
    ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    ax.grid(alpha=0.3)
    bins = np.floor(res.t).astype(int)
    on_true = np.bincount(bins, weights=(res.active_law == res.true_pattern)) / np.maximum(np.bincount(bins), 1)
    ax2.plot(np.arange(len(on_true)) + 0.5, on_true, color="C2", lw=0.8)
    ax2.set_ylim(-0.05, 1.05)
    ax2.set_ylabel("share on true\nlaw, per second")
    ax2.set_xlabel("t [s]")
    ax2.grid(alpha=0.3)
    _failure_lines(ax2, res)
    save(fig, "fig8_switching.png")
    return out
