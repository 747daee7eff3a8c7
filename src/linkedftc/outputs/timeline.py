"""The switching timeline of a run as an inline SVG that stays readable at any number of switches.

Fig. 8 draws every switch, so 48,000 switches (the ``paper`` run) fill it with colour.  Here
time is cut into at most :data:`MAX_BINS` bins (widths 1, 2 or 5 x 10^k s) and each bin shows
the share of its time spent on each law of the bank, stacked (law 1 at the bottom), computed
exactly from the segments of the law in force; a band above gives the true pattern's law of
each failure window, dashed lines the failure instants.
"""

from __future__ import annotations

import math

import numpy as np

from .html_page import esc

MAX_BINS = 500
#: One colour per law of the bank (matplotlib's tab10, then tab20's light tones).
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
           "#17becf", "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5", "#c49c94")
NOT_IN_BANK = "#c3c7cc"
#: The outline of a window whose verdict failed (the report's .bad colour).
FAILED_STROKE = "#b3261e"
W, LEFT, RIGHT, BAND, TOP, H = 1000, 46, 12, 16, 30, 130


def law_colour(law: int) -> str:
    """The colour of law ``law`` (1-based) in every figure and page; grey for 0 (not in the bank)."""
    return PALETTE[(law - 1) % len(PALETTE)] if law >= 1 else NOT_IN_BANK


def nice(raw: float) -> float:
    """The smallest of 1, 2, 5 x 10^k that is >= raw (raw > 0)."""
    e = math.floor(math.log10(raw))
    for m in (1, 2, 5, 10):
        if m * 10.0**e >= raw * (1 - 1e-9):
            return m * 10.0**e
    return 10.0 ** (e + 1)


def bin_edges(duration: float, max_bins: int = MAX_BINS) -> np.ndarray:
    """Edges of at most ``max_bins`` bins of a round width over [0, ``duration``]."""
    w = nice(duration / max_bins)
    n = max(1, math.ceil(duration / w - 1e-9))
    return np.minimum(np.arange(n + 1) * w, duration)


def shares(segs: np.ndarray, edges: np.ndarray, n_laws: int) -> np.ndarray:
    """(n_laws, n_bins): the share of each bin's time on law k (row k-1), from sorted segments
    (t_start, t_end, law) that cover [edges[0], edges[-1]]."""
    starts, ends, laws = segs[:, 0], segs[:, 1], segs[:, 2].astype(np.int64)
    i = np.clip(np.searchsorted(starts, edges, side="right") - 1, 0, len(starts) - 1)
    into = np.clip(edges - starts[i], 0.0, ends[i] - starts[i])
    out = np.zeros((n_laws, len(edges) - 1))
    for k in range(1, n_laws + 1):
        on = laws == k
        before = np.concatenate([[0.0], np.cumsum((ends - starts) * on)])  # time on k before segment i
        total = before[i] + into * on[i]
        out[k - 1] = np.diff(total) / np.diff(edges)
    return out


def _x(t: float, duration: float) -> float:
    return LEFT + (W - LEFT - RIGHT) * t / duration


def _area(xs: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> str:
    """A step-shaped band between lo and hi (pixel y per bin) as a compact SVG path."""
    parts = [f"M{xs[0]:.1f},{hi[0]:.1f}"]
    for j in range(len(hi)):
        if j and hi[j] != hi[j - 1]:
            parts.append(f"V{hi[j]:.1f}")
        parts.append(f"H{xs[j + 1]:.1f}")
    parts.append(f"V{lo[-1]:.1f}")
    for j in range(len(lo) - 1, -1, -1):
        parts.append(f"H{xs[j]:.1f}")
        if j and lo[j - 1] != lo[j]:
            parts.append(f"V{lo[j - 1]:.1f}")
    return "".join(parts) + "Z"


def timeline_svg(segs: np.ndarray, duration: float, bank: list[str], windows: list[dict],
                 failed: frozenset[int] = frozenset()) -> tuple[str, float]:
    """The SVG and the bin width [s]; the band of each window in ``failed`` (numbers of windows
    whose verdict failed) is outlined in red."""
    edges = bin_edges(duration)
    sh = shares(segs, edges, len(bank))
    xs = np.array([_x(t, duration) for t in edges])
    y0, y1 = TOP + H, TOP
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {W} {TOP + H + 34}" width="100%" '
           'role="img" aria-label="share of each law per time bin" font-size="11" font-family="sans-serif">']
    for w in windows:  # the true law of each failure window
        xa, xb = _x(w["start"], duration), _x(w["end"], duration)
        bad = w["window"] in failed
        outline = f' stroke="{FAILED_STROKE}" stroke-width="3"' if bad else ""
        out.append(f'<rect x="{xa:.1f}" y="6" width="{max(xb - xa, 0.5):.1f}" height="{BAND}" '
                   f'fill="{law_colour(w["true_law"])}"{outline}><title>window {w["window"]}: true pattern '
                   f'{esc(w["true_pattern"])} (law {w["true_law"] or "none: not in the bank"})'
                   f'{": verdict FAILED" if bad else ""}</title></rect>')
        if xb - xa > 60:
            out.append(f'<text x="{(xa + xb) / 2:.1f}" y="18" text-anchor="middle" fill="#fff">'
                       f'true {esc(w["true_pattern"])}</text>')
    out.append(f'<text x="{LEFT - 4}" y="18" text-anchor="end">true</text>')
    below = np.zeros(sh.shape[1])
    for k in range(len(bank)):
        if not sh[k].any():
            continue
        lo, hi = y0 - (y0 - y1) * below, y0 - (y0 - y1) * (below + sh[k])
        out.append(f'<path d="{_area(xs, lo, hi)}" fill="{law_colour(k + 1)}">'
                   f"<title>law {k + 1} ({esc(bank[k])}): {100 * float(np.dot(sh[k], np.diff(edges))) / duration:.1f}"
                   " % of the run</title></path>")
        below = below + sh[k]
    for w in windows[1:]:
        xa = _x(w["start"], duration)
        out.append(f'<line x1="{xa:.1f}" x2="{xa:.1f}" y1="{y1}" y2="{y0}" stroke="#000" stroke-dasharray="4 3"/>')
    out.append(f'<rect x="{LEFT}" y="{y1}" width="{W - LEFT - RIGHT}" height="{H}" fill="none" stroke="#555"/>')
    for s, label in ((0.0, "0"), (0.5, "0.5"), (1.0, "1")):
        out.append(f'<text x="{LEFT - 4}" y="{y0 - H * s + 4:.1f}" text-anchor="end">{label}</text>')
    step = nice(duration / 10)
    for t in np.arange(0.0, duration + 1e-9 * duration, step):
        x = _x(float(t), duration)
        out.append(f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{y0}" y2="{y0 + 4}" stroke="#555"/>'
                   f'<text x="{x:.1f}" y="{y0 + 16}" text-anchor="middle">{float(t):g}</text>')
    out.append(f'<text x="{(W + LEFT) / 2:.0f}" y="{y0 + 31}" text-anchor="middle">t [s]</text>')
    out.append("</svg>")
    return "\n".join(out), float(edges[1] - edges[0]) if len(edges) > 1 else duration


def legend(bank: list[str], windows: list[dict]) -> str:
    """The HTML legend of the timeline: a swatch per law of ``bank``, and one for a true pattern not in the bank."""
    items = [f'<span class="swatch" style="background:{law_colour(k + 1)}"></span>law {k + 1} = {esc(p)}'
             for k, p in enumerate(bank)]
    if any(w["true_law"] == 0 for w in windows):
        items.append(f'<span class="swatch" style="background:{NOT_IN_BANK}"></span>true pattern not in the bank')
    return "<p>" + " ".join(items) + "</p>"


def time_on_true(segs: np.ndarray, starts: np.ndarray, true_laws: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The time in [segs[0, 0], t] that the true pattern's law was in force, at each of ``times``:
    exact, from the segments (t_start, t_end, law) of the law in force cut at each window's
    ``starts`` (with its 1-based ``true_laws``; 0, not in the bank, is never in force)."""
    cuts = np.unique(np.concatenate([segs[:, 0], segs[-1:, 1], starts[(starts > segs[0, 0]) & (starts < segs[-1, 1])]]))
    a, b = cuts[:-1], cuts[1:]
    law = segs[np.clip(np.searchsorted(segs[:, 0], a, side="right") - 1, 0, len(segs) - 1), 2]
    true = true_laws[np.clip(np.searchsorted(starts, a, side="right") - 1, 0, len(starts) - 1)]
    on = (law == true) & (true > 0)
    before = np.concatenate([[0.0], np.cumsum((b - a) * on)])
    i = np.clip(np.searchsorted(a, times, side="right") - 1, 0, len(a) - 1)
    return before[i] + np.clip(times - a[i], 0.0, b[i] - a[i]) * on[i]


def recent_share(segs: np.ndarray, starts: np.ndarray, true_laws: np.ndarray, times: np.ndarray,
                 width: float) -> np.ndarray:
    """At each of ``times``, the share of the last ``width`` seconds (less at the run's start)
    on the true pattern's law (see :func:`time_on_true`)."""
    lo = np.maximum(times - width, segs[0, 0])
    span = times - lo
    got = time_on_true(segs, starts, true_laws, times) - time_on_true(segs, starts, true_laws, lo)
    return np.where(span > 0, got / np.where(span > 0, span, 1.0), 0.0)
