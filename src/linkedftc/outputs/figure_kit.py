"""What every figure of a run shares: a figure without pyplot, series reduced to their envelope,
typeset (mathtext) labels and the failure instants on a time axis."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .law_errors import tex

if TYPE_CHECKING:
    from ..outputs.result import SimulationResult

#: Points per plotted series: longer series are reduced to the min and max of each bucket,
#: which keeps every spike visible and makes drawing a 500 s run cheap.
MAX_POINTS = 3000


def new_figure(**kw):
    """A figure without pyplot (no global state, and a faster import)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kw)
    FigureCanvasAgg(fig)
    return fig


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


def band(t: np.ndarray, y: np.ndarray, n: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, lo, hi): the min and max of ``y`` over n buckets of rows, at each bucket's middle time."""
    if len(t) <= n:
        return t, y, y
    m = len(t) // n
    cut = m * n
    tb, yb = t[:cut].reshape(n, m), y[:cut].reshape(n, m)
    return tb.mean(axis=1), np.nanmin(yb, axis=1), np.nanmax(yb, axis=1)


def label(name: str) -> str:
    """A logged column's name typeset: ``theta2`` -> ``$\\theta_{2}$``, ``tau_1r`` -> ``$\\tau_{1r}$``."""
    return f"${tex(name)}$"


def failures(res: SimulationResult) -> list:
    """The failures after the first entry that start inside the logged run."""
    return [f for f in res.scenario.failures[1:] if f.time <= res.t[-1]]


#: The width of one character of a 7.5-pt label (pt): whether a label fits between its neighbours.
CHAR_PT = 0.6 * 7.5


def failure_lines(ax, res: SimulationResult, *, labelled: bool = False) -> None:
    """A dotted line at each failure instant; ``labelled``: the new true pattern above the axes, as
    sigma_(k) of the bank where the patterns written out would run into each other (a long chain's)."""
    fs = failures(res)
    for f in fs:
        ax.axvline(f.time, color="0.35", lw=0.9, ls=":", zorder=1)
    if not labelled or not fs:
        return
    times = [0.0, *(f.time for f in fs), float(res.t[-1])]
    gap = min(b - a for a, b in zip(times, times[1:], strict=False)) / max(times[-1], 1e-12)
    width_pt = ax.get_window_extent().width * 72 / ax.figure.dpi  # as laid out so far (a figure or a subfigure)
    bank = [p.label for p in res.scenario.bank]
    short = max((len(f.pattern.label) + 4) * CHAR_PT for f in fs) > gap * width_pt
    for f in fs:
        k = bank.index(f.pattern.label) + 1 if f.pattern.label in bank else 0
        text = (rf"$\sigma_{{({k})}}$" if k else r"$\sigma$ not in the bank") if short else \
            rf"$\sigma$ = {f.pattern.label}"
        ax.text(f.time, 1.01, text, transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=7.5,
                color="0.25")
