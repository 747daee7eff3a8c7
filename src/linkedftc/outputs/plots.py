"""The paper's figures (Figs. 4-8) for one run, as PNG files, for any chain.

Every name, label and unit comes from the run's model (its manifest, through
``LoopStructure.chain`` and ``log_units``); Fig. 4 draws every robot of the chain at its true
points, evaluated by the generated function ``points(q, p)`` over the logged rows at once.
Each figure's title says what it shows; every time axis marks the failure instants (dotted,
labelled with the new true pattern above the top panel).  Fig. 7 puts a chain's wheels in a
grid, a row per robot, and shades where a wheel's motor is failed; Fig. 8 shows the share of
each bin of time spent on each law of the bank (exact, from the switching events), so that it
stays readable when the law switches at every T_min (48,000 times in the ``paper`` run).
"""

from __future__ import annotations

import re
import textwrap
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import figure_kit as kit
from .drawing import points_at
from .figure_kit import MAX_POINTS, envelope, label, new_figure
from .law_errors import error_coordinates
from .metrics import law_segments
from .plot_errors import tracking_errors
from .plot_torques import FAILED_SHADE, PARTIAL_SHADE, torques
from .timeline import bin_edges, law_colour, shares

if TYPE_CHECKING:
    from ..outputs.result import SimulationResult

#: The figures, by file name -> title (the {placeholders} are the model's names).
FIGURES = {
    "fig4_trajectories.png": "Fig. 4: paths of the axle midpoints {points} against the reference; "
                             "the chain to scale at a few instants, × where each failure starts",
    "fig5_tracking_errors.png": "Fig. 5: tracking errors {errors} of the tracked point {tracked} {cite}",
    "fig6_velocities.png": "Fig. 6: velocities {eta} of the chain",
    "fig7_torques.png": "Fig. 7: torques of the {n_wheels} driven wheels (shaded: the wheel's motor "
                        "has failed, or is partial; {legend})",
    "fig8_switching.png": r"Fig. 8: the law in force (64) against the true pattern: share of each {bin}-s bin "
                          "spent on each law of the bank ({n_switches} switches)",
}
#: Fig. 8 cuts the run into at most this many bins of time (widths 1, 2 or 5 x 10^k s).
SWITCHING_BINS = 250
#: Fig. 4 draws the chain at most N_POSES times: at candidate instants evenly spaced along the
#: tracked point's path (the first at t = 0), skipping one that would overlap a pose drawn.
N_POSES = 8
N_CANDIDATES = 32
__all__ = ["FIGURES", "plot_all", "share_on_true", "envelope", "label", "new_figure", "MAX_POINTS", "FAILED_SHADE",
           "PARTIAL_SHADE"]


def point_label(name: str) -> str:
    """A point of the chain, or the tracked point's formula, typeset: ``P1 + ell h(theta1)`` ->
    ``$P_{1} + \\ell\\,h(\\theta_{1})$``."""
    out = re.sub(r"\btheta(\d+)", r"\\theta_{\1}", name)
    out = re.sub(r"\bell\b", r"\\ell", out)
    out = re.sub(r"\b([PCHW])(\d+)([rl]?)\b", lambda m: f"{m[1]}_{{{m[2]}{m[3]}}}", out)
    out = out.replace(" h(", r"\,h(")
    return f"${out}$"


def chain_points(res: SimulationResult, rows: np.ndarray) -> dict[str, np.ndarray]:
    """The named points of the chain (``chain.points``: P1, C1, W1r, H1, ...) at the logged
    ``rows``: name -> array (len(rows), 2), from one call of the generated ``points(q, p)``."""
    names, xy = points_at(res.scenario.model, res.q[rows], res.scenario.parameters)
    return {n: xy[:, k] for k, n in enumerate(names)}


def _draw_chain(ax, res: SimulationResult) -> None:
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
            ax.plot(res.column(chain.coordinates[0]), res.column(chain.coordinates[1]), "C0-", lw=1.3,
                    label=f"Robot {i} ({point_label(P)})", zorder=3)
        elif P in pts:
            ax.plot(pts[P][:, 0], pts[P][:, 1], "-", color=f"C{(chain.n_robots - i - 1) % 7 + 3}", lw=1.3, zorder=3,
                    label=f"Robot {i} ({point_label(P)})")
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


def _title(res: SimulationResult, fname: str, width: int = 96, **names) -> str:
    """The figure's title: what it shows, then the run (scenario, model, chain)."""
    sc, n = res.scenario, res.structure.chain.n_robots
    what = textwrap.fill(FIGURES[fname].format(**names), width=width)
    return f"{what}\nscenario '{sc.name}', model {sc.model} ({n} robot{'s' * (n > 1)}), law {sc.law}"


def share_on_true(segs: np.ndarray, edges: np.ndarray, windows: list[dict], n_laws: int) -> np.ndarray:
    """Per bin, the share of its time on the true pattern's law (0 where that is not in the bank),
    from the shares on the bins cut again at each failure instant."""
    cuts = np.unique(np.concatenate([edges, [w["start"] for w in windows if edges[0] < w["start"] < edges[-1]]]))
    sh = shares(segs, cuts, n_laws)
    starts = np.array([w["start"] for w in windows])
    true = np.array([w["true_law"] for w in windows])[np.clip(np.searchsorted(starts, cuts[:-1], "right") - 1, 0, None)]
    on = np.where(true > 0, sh[np.clip(true - 1, 0, None), np.arange(len(true))], 0.0) * np.diff(cuts)
    into = np.clip(np.searchsorted(edges, cuts[:-1], "right") - 1, 0, len(edges) - 2)
    return np.bincount(into, weights=on, minlength=len(edges) - 1) / np.diff(edges)


#: Fig. 8's true-pattern band: its width (pt, of the 8.5 in figure), to tell with the width of one character
#: of its 7.5-pt labels (figure_kit.CHAR_PT) whether a window's label fits inside the window.
BAND_WIDTH_PT = 0.8 * 8.5 * 72


def _switching(res: SimulationResult, save) -> None:
    """Fig. 8: above, the true pattern's law in each failure window; in the middle, the share of
    each bin spent on each law, stacked (law 1 at the bottom); below, the share on the true law."""
    sc = res.scenario
    duration = res.steps * sc.dt
    segs = law_segments(res.events, res.steps, sc.dt)
    edges = bin_edges(duration, SWITCHING_BINS)
    sh = shares(segs, edges, res.structure.n_laws)
    fig = kit.new_figure(figsize=(8.5, 5.8), layout="constrained")
    band, ax, ax2 = fig.subplots(3, 1, sharex=True, height_ratios=(0.35, 2.2, 1))
    for w in res.windows:
        band.axvspan(w["start"], w["end"], color=law_colour(w["true_law"]), lw=0)
        k = w["true_law"]
        text = rf"$\sigma_{{({k})}}$ = {w['true_pattern']}" if k else f"{w['true_pattern']} (not in the bank)"
        span_pt = (w["end"] - w["start"]) / duration * BAND_WIDTH_PT
        if len(w["true_pattern"]) + 6 > span_pt / kit.CHAR_PT:  # a long chain's pattern would run into the next window
            text = rf"$\sigma_{{({k})}}$" if k else "not in the bank"  # the legend spells each pattern out
        band.text((w["start"] + w["end"]) / 2, 0.5, text, ha="center", va="center", fontsize=7.5, color="white",
                  clip_on=True, weight="bold")
    band.set_yticks([0.5], ["true"])
    band.set_ylim(0, 1)
    x = np.append(edges[:-1], edges[-1])
    below = np.zeros(len(edges) - 1)
    for k, p in enumerate(sc.bank):
        if sh[k].any():
            top = below + sh[k]
            ax.fill_between(x, 100 * np.append(below, below[-1]), 100 * np.append(top, top[-1]), step="post",
                            color=law_colour(k + 1), lw=0, label=rf"law {k + 1}: $\sigma_{{({k + 1})}}$ = {p.label}")
            below = top
    ax.set_ylim(0, 100)
    ax.set_ylabel("share of each bin\non each law [%]")
    # a figure legend "outside": constrained layout makes room for it (an axes legend anchored
    # beyond the axes would be cut off at the figure's edge)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside right center", fontsize=8, frameon=False)
    on_true = share_on_true(segs, edges, res.windows, res.structure.n_laws)
    ax2.step(x, 100 * np.append(on_true, on_true[-1]), where="post", color="k", lw=0.9)
    ax2.set_ylim(-3, 103)
    ax2.set_ylabel("on the true\nlaw [%]")
    ax2.set_xlabel("t [s]")
    ax2.set_xlim(0, duration)
    for a in (band, ax, ax2):
        kit.failure_lines(a, res)
    ax2.grid(alpha=0.3)
    width = edges[1] - edges[0] if len(edges) > 1 else duration
    save(fig, "fig8_switching.png", bin=f"{width:g}", n_switches=f"{len(res.events):,}")


def plot_all(res: SimulationResult, folder: Path) -> list[Path]:
    """Figs. 4-8 into ``folder``; none for a run that logged no row (it diverged at t = 0)."""
    if not len(res.t):
        return []
    folder.mkdir(parents=True, exist_ok=True)
    out = []

    def subplots(rows, size, **kw):
        fig = kit.new_figure(figsize=size, layout="constrained")
        axes = fig.subplots(rows, 1, **kw)
        return fig, axes

    chain, units = res.structure.chain, res.structure.log_units
    errors = ", ".join(f"${e.tex}$" for e in error_coordinates(res))
    names = {"errors": errors, "eta": " and ".join(label(e) for e in chain.eta),
             "n_wheels": len(chain.wheels), "tracked": point_label(res.structure.tracking_law.tracked_point),
             "points": ", ".join(point_label(chain.robot(i)["axle_point"]) for i in range(1, chain.n_robots + 1))}

    def save(fig, fname, **more):
        width = int(13 * fig.get_figwidth())  # characters of 10-pt text across the figure
        fig.suptitle(_title(res, fname, width, **names, **more), fontsize=10)
        fig.savefig(folder / fname, dpi=110)
        out.append(folder / fname)

    _trajectories(res, save, subplots(1, (7, 7.2)))

    def stacked(series, labels, size, fname):
        fig, axes = subplots(len(labels), size, sharex=True)
        for k, (ax, y, lab) in enumerate(zip(np.atleast_1d(axes), series, labels, strict=True)):
            ax.plot(*envelope(res.t, y), lw=0.8)
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
            kit.failure_lines(ax, res, labelled=k == 0)
        np.atleast_1d(axes)[-1].set_xlabel("t [s]")
        save(fig, fname)

    tracking_errors(res, save)
    stacked(res.eta.T, [f"{label(e)} [{units[e]}]" for e in chain.eta], (8, 5), "fig6_velocities.png")
    torques(res, save, units)
    _switching(res, save)
    return out


def _trajectories(res: SimulationResult, save, fig_ax) -> None:
    """Fig. 4: the reference (dashed), the tracked robot's P_N (solid), the others' P_i, and the
    chain at a few instants; × at P_N where each failure starts, with the new true pattern (each
    note turned towards the inside of the axes, so that none runs into the frame)."""
    fig, ax = fig_ax
    chain, units = res.structure.chain, res.structure.log_units
    ax.plot(res.x_d, res.y_d, "k--", lw=1.2, label="reference", zorder=2)
    _draw_chain(ax, res)
    x, y = chain.coordinates[:2]
    ax.plot(res.column(x)[0], res.column(y)[0], "C0o", ms=5)
    (xt, _), (yt, _), _ = res.structure.tracked_columns
    if xt != x:  # a law that tracks another point than P_N (the look-ahead point): thin, dashed, on top
        ax.plot(res.column(xt), res.column(yt), color="k", lw=0.7, ls=(0, (4, 3)), zorder=5,
                label=f"tracked point {point_label(res.structure.tracking_law.tracked_point)}")
    cx, cy = 0.5 * (np.nanmin(res.x_d) + np.nanmax(res.x_d)), 0.5 * (np.nanmin(res.y_d) + np.nanmax(res.y_d))
    for k, f in enumerate(kit.failures(res)):
        j = min(int(np.searchsorted(res.t, f.time)), len(res.t) - 1)
        px, py = res.column(x)[j], res.column(y)[j]
        ax.plot(px, py, "kX", ms=7, mec="white", mew=0.8, zorder=6,
                label=f"failure starts (at {point_label(chain.tracked_point)})" if k == 0 else None)
        dx, dy = (-8 if px > cx else 8), (-8 if py > cy else 8)
        ax.annotate(f"{f.time:g} s: σ = {f.pattern.label}", (px, py), xytext=(dx, dy), textcoords="offset points",
                    ha="right" if dx < 0 else "left", va="top" if dy < 0 else "bottom", fontsize=7.5, zorder=7,
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85})
    ax.set_xlabel(f"{label(x)} [{units[x]}]")
    ax.set_ylabel(f"{label(y)} [{units[y]}]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.08)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncols=3, fontsize=8, frameon=False)
    ax.grid(alpha=0.3)
    save(fig, "fig4_trajectories.png")
