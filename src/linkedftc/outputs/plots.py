"""The paper's figures (Figs. 4-8) for one run, as PNG files, for any chain.

Every name, label and unit comes from the run's model (its manifest, through
``LoopStructure.chain`` and ``log_units``); Fig. 4 draws every robot of the chain at its true
points, evaluated by the generated function ``points(q, p)`` over the logged rows at once.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..model.generated import load_model

#: The figures, by file name -> title (the {placeholders} are the model's names).
FIGURES = {
    "fig4_trajectories.png": "Robot trajectories in the (x, y) plane",
    "fig5_tracking_errors.png": "Tracking errors {errors}",
    "fig6_velocities.png": "Robot velocities {eta}",
    "fig7_torques.png": "Control torques of the {n_wheels} driven wheels",
    "fig8_switching.png": "Control switching index against the true failure pattern",
}
#: Fig. 4 draws the chain at most N_POSES times: at candidate instants evenly spaced along the
#: tracked point's path (the first at t = 0), skipping one that would overlap a pose drawn.
N_POSES = 8
N_CANDIDATES = 32
_GREEK = (("theta", "θ"), ("omega", "ω"), ("tau_", "τ"))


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


def new_figure(**kw):
    """A figure without pyplot (no global state, and a faster import)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kw)
    FigureCanvasAgg(fig)
    return fig


def label(name: str) -> str:
    """A column's name as an axis label: ``theta2`` -> ``θ2``, ``tau_1r`` -> ``τ1r``."""
    for word, letter in _GREEK:
        name = name.replace(word, letter)
    return name


def chain_points(res, rows: np.ndarray) -> dict[str, np.ndarray]:
    """The named points of the chain (``chain.points``: P1, C1, W1r, H1, ...) at the logged
    ``rows``: name -> array (len(rows), 2), from one call of the generated ``points(q, p)``."""
    names = res.structure.chain.points
    q = res.q[rows].T
    out = np.asarray(load_model(res.scenario.model)["points"].map(q.shape[1])(q, np.asarray(res.scenario.parameters)))
    xy = out.reshape(2, q.shape[1], len(names))
    return {n: xy[:, :, k].T for k, n in enumerate(names)}


def _draw_chain(ax, res) -> None:
    """The chain's paths (each robot's P_i) and a few poses: each robot's axle W_ir-W_il and
    body P_i-C_i, each link from its hinge H_i on robot i to P_{i+1}."""
    chain, n = res.structure.chain, len(res.t)
    rows = np.unique(np.linspace(0, n - 1, min(n, 4 * MAX_POINTS)).astype(int))
    pts = chain_points(res, rows)
    poses = _poses(pts[chain.tracked_point], np.stack(list(pts.values()), axis=1))

    def segment(a: str, b: str, **kw) -> None:
        if a in pts and b in pts:
            for j in poses:
                ax.plot([pts[a][j, 0], pts[b][j, 0]], [pts[a][j, 1], pts[b][j, 1]], **kw)

    for i in range(chain.n_robots, 0, -1):
        robot = chain.robot(i)
        P = robot["axle_point"]
        if i == chain.n_robots:  # the tracked point, at every logged row
            ax.plot(res.column(chain.coordinates[0]), res.column(chain.coordinates[1]), "C0-", lw=1.0,
                    label=f"Robot {i} ({P})")
        elif P in pts:
            style = f"C{(chain.n_robots - i - 1) % 7 + 3}-."
            ax.plot(pts[P][:, 0], pts[P][:, 1], style, lw=0.8, label=f"Robot {i} ({P})")
        right, left = robot["wheel_points"]
        segment(right, left, color="0.25", lw=1.4)
        segment(P, robot["centre_point"], color="0.25", lw=0.8)
    for link, _, _ in chain.link_headings:
        hinge = chain.hinge_point(link)
        segment(hinge, chain.robot(link + 1)["axle_point"], color="C1", lw=0.8)
        if hinge in pts:
            ax.plot(pts[hinge][poses, 0], pts[hinge][poses, 1], "o", color="C1", ms=2.5)


def _poses(path: np.ndarray, every: np.ndarray) -> list[int]:
    """Rows of ``path`` (n x 2) where a pose is drawn: evenly spaced in arc length, each at least
    1.5 chain lengths (``every``: n x points x 2, the extent at row 0) from those already kept."""
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    size = 1.5 * float(np.max(np.ptp(every[0], axis=0))) if len(every) else 0.0
    keep: list[int] = []
    for target in np.linspace(0.0, arc[-1], N_CANDIDATES):
        j = min(int(np.searchsorted(arc, target)), len(path) - 1)
        if len(keep) < N_POSES and all(np.hypot(*(path[j] - path[i])) > size for i in keep):
            keep.append(j)
    return keep or [0]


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

    def subplots(rows, size, **kw):
        fig = new_figure(figsize=size, layout="constrained")
        axes = fig.subplots(rows, 1, **kw)
        return fig, axes

    chain, units = res.structure.chain, res.structure.log_units
    titles = {"errors": ", ".join(res.error_names), "eta": " and ".join(chain.eta),
              "n_wheels": len(chain.wheels)}

    def save(fig, fname):
        fig.suptitle(f"{FIGURES[fname].format(**titles)} — scenario '{name}'", fontsize=11)
        fig.savefig(folder / fname, dpi=110)
        out.append(folder / fname)

    # Fig. 4: the reference (dashed), the tracked robot's P_N (solid), the others' P_i, and the
    # chain at a few instants.
    fig, ax = subplots(1, (6.5, 6))
    ax.plot(res.x_d, res.y_d, "k--", lw=1.2, label="reference")
    _draw_chain(ax, res)
    x, y = chain.coordinates[:2]
    ax.plot(res.column(x)[0], res.column(y)[0], "C0o", ms=5)
    (xt, _), (yt, _), _ = res.structure.tracked_columns
    if xt != x:  # a law that tracks another point than P_N (the look-ahead point)
        ax.plot(res.column(xt), res.column(yt), "C1-", lw=1.0,
                label=f"tracked point {res.structure.tracking_law.tracked_point}")
    ax.set_xlabel(f"{x} [{units[x]}]")
    ax.set_ylabel(f"{y} [{units[y]}]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    save(fig, "fig4_trajectories.png")

    def stacked(series, labels, size, fname):
        fig, axes = subplots(len(labels), size, sharex=True)
        for ax, y, lab in zip(np.atleast_1d(axes), series, labels, strict=True):
            ax.plot(*envelope(res.t, y), lw=0.8)
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
            _failure_lines(ax, res)
        np.atleast_1d(axes)[-1].set_xlabel("t [s]")
        save(fig, fname)

    tracked = [c for c, _ in res.structure.tracked_columns]
    stacked(res.errors.T, [f"{label(e)} [{units[c]}]" for e, c in zip(res.error_names, tracked, strict=True)],
            (8, 6.5), "fig5_tracking_errors.png")
    stacked(res.eta.T, [f"{label(e)} [{units[e]}]" for e in chain.eta], (8, 5), "fig6_velocities.png")

    # Fig. 7: torques, a panel per wheel.
    fig, axes = subplots(len(chain.torques), (8, 1.9 * len(chain.torques)), sharex=True)
    for ax, tau, name_ in zip(np.atleast_1d(axes), res.tau.T, chain.torques, strict=True):
        ax.plot(*envelope(res.t, tau), lw=0.6)
        ax.set_ylabel(f"{label(name_)} [{units[name_]}]")
        ax.grid(alpha=0.3)
        lim = np.nanpercentile(np.abs(tau), 99.9) if np.any(tau) else 1.0
        ax.set_ylim(-1.3 * lim - 1e-3, 1.3 * lim + 1e-3)
        _failure_lines(ax, res)
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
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
