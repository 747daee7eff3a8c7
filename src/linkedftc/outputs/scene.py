"""The animation's picture: one matplotlib figure on an Agg canvas, drawn whole once, then
only its moving artists each frame (blitting: restore the saved background, draw the
artists, read the pixels), never re-created.

Panels: the whole scene (reference path, the tracked point's trail, the chain to scale), a
close-up that follows the chain (a ring around each wheel the active law drives), a status
panel (time, true pattern, the share of the last seconds on the true law, the window's verdict,
the legend), a live trace of the error |e| and two strips over time with a cursor: the true
pattern's law of each failure window and, under it, the share of each bin on each law.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .drawing import WHEEL_STATES, ChainShapes
from .figure_kit import label, new_figure
from .timeline import bin_edges, law_colour, shares

#: Pixels per inch of the canvas (the size is given in pixels).
DPI = 100
BODY_FACE, BODY_EDGE, LINK = "#cfd8e3", "#3d4b5c", "#8c564b"
REFERENCE, TRAIL = "0.55", "#1f77b4"
#: The ring around a wheel that the active law drives.
DRIVEN = "#ffb000"
#: Bins of the active-law strip.
STRIP_BINS = 400


@dataclass
class Frames:
    """What every frame shows, precomputed for all frames (n of them)."""

    times: np.ndarray  # (n,) s
    shapes: ChainShapes  # the chain at each frame
    states: np.ndarray  # (n, wheels) codes of drawing.WHEEL_STATES
    driven: np.ndarray  # (n, wheels) bool: driven by the active law
    status: list[tuple[str, str, str, bool, str, str]]  # per frame: pattern, partial faults, share on the
    # true law, whether that share meets the verdict's, the law in force now, the window's verdict
    reference: np.ndarray  # (m, 2) the reference path
    trail_t: np.ndarray  # (k,) times of the trail's points
    trail: np.ndarray  # (k, 2) the tracked point, decimated
    tracked: np.ndarray  # (n, 2) the tracked point at each frame
    windows: list[tuple[float, str]]  # (start time, pattern label) of each failure window
    true_laws: tuple[int, ...] = ()  # the true pattern's law of each window (0: not in the bank)
    segments: np.ndarray | None = None  # (t_start, t_end, law) of the law in force
    n_laws: int = 0
    trace: np.ndarray | None = None  # (k, 2) times and |e| of the error trace
    bound: float = 0.2  # the verdict's max_error [m]
    error_settle: float = 10.0  # the trace is scaled to |e| after this time [s]


class Scene:
    """``Scene(frames, size, title, ...)``; ``scene.render(j)`` -> the RGBA pixels of frame j."""

    def __init__(self, frames: Frames, size: tuple[int, int], *, title: str, span: tuple[float, float],
                 units: tuple[str, str], axis_names: tuple[str, str], tracked_name: str):
        self.f = frames
        W, H = size
        self.fig = new_figure(figsize=(W / DPI, H / DPI), dpi=DPI)
        self.canvas = self.fig.canvas
        fs = max(6.0, 9.5 * min(W / 1280, H / 720))
        self.wheel_edge: dict = {}  # axes -> outline width of a driven wheel
        over, close, status, trace, line = _layout(W, H)
        self.ax = self.fig.add_axes(over)
        self.close = self.fig.add_axes(close)
        self.panel = self.fig.add_axes(status)
        self.trace_ax = self.fig.add_axes(trace)
        self.timeline = self.fig.add_axes(line)
        self.fig.text(0.5, 0.985, title, ha="center", va="top", fontsize=fs * 1.15, weight="bold")
        self._overview(units, axis_names, fs)
        self._closeup(fs)
        self._panel(tracked_name, fs)
        self._timeline(span, fs)
        self._trace(span, fs)
        self.moving = [(self.ax, a) for a in self.over_artists] + [(self.close, a) for a in self.close_artists] + \
            [(self.panel, self.texts[0]), (self.timeline, self.cursor)] + \
            [(self.trace_ax, a) for a in self.trace_artists]
        # The status lines change only when the true pattern or the law does: their pixels are
        # kept per distinct status (text is most of a frame's drawing).
        self._status_pixels: dict[tuple, object] = {}
        for artist in [a for _, a in self.moving] + self.texts[1:]:
            artist.set_animated(True)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)

    # --- the static parts -----------------------------------------------------------------
    def _overview(self, units, names, fs) -> None:
        ax, f = self.ax, self.f
        ax.plot(f.reference[:, 0], f.reference[:, 1], "--", color=REFERENCE, lw=1.0)
        lo = np.minimum(f.reference.min(axis=0), f.shapes.extent[:, 0].min(axis=0))
        hi = np.maximum(f.reference.max(axis=0), f.shapes.extent[:, 1].max(axis=0))
        _equal_limits(ax, lo - 1.0, hi + 1.0)
        ax.set_xlabel(f"{label(names[0])} [{units[0]}]", fontsize=fs)
        ax.set_ylabel(f"{label(names[1])} [{units[1]}]", fontsize=fs)
        ax.tick_params(labelsize=fs * 0.85)
        ax.grid(alpha=0.25)
        ax.set_title("the whole path (to scale)", fontsize=fs)
        self.over_artists = self._chain_artists(ax, link_width=1.2, wheel_edge=0.9, trail_width=1.0)

    def _closeup(self, fs) -> None:
        ax, f = self.close, self.f
        ax.set_xticks([])
        ax.set_yticks([])
        ext = f.shapes.extent
        size = np.max(ext[:, 1] - ext[:, 0])  # the chain's largest extent over the frames
        self.radius = 0.5 * size + 1.2
        w, h = ax.get_position().width * self.fig.bbox.width, ax.get_position().height * self.fig.bbox.height
        self.half = self.radius * np.array([max(1.0, w / h), max(1.0, h / w)])
        # a scale bar of 1 m (or of the model's length unit), fixed in the axes' corner
        bar = 1.0 / (2 * self.half[0])
        ax.plot([0.04, 0.04 + bar], [0.05, 0.05], color="k", lw=2, transform=ax.transAxes)
        ax.text(0.04 + bar / 2, 0.07, "1 m", transform=ax.transAxes, ha="center", va="bottom", fontsize=fs * 0.85)
        ax.set_title("close-up: following the chain", fontsize=fs)
        ax.set_xlim(-self.half[0], self.half[0])  # the size of the view (it moves with the chain)
        ref = ax.plot(f.reference[:, 0], f.reference[:, 1], "--", color=REFERENCE, lw=1.2)[0]
        self.close_artists = [ref, *self._chain_artists(ax, link_width=3.0, wheel_edge=2.0, trail_width=1.6)]

    def _chain_artists(self, ax, *, link_width, wheel_edge, trail_width) -> list:
        from matplotlib.collections import LineCollection, PolyCollection

        f = self.f
        n_robots = f.shapes.bodies.shape[1] // 2
        trail = ax.plot([], [], "-", color=TRAIL, lw=trail_width)[0]
        faces = [BODY_FACE] * n_robots + [BODY_EDGE] * n_robots
        bodies = PolyCollection(f.shapes.bodies[0], facecolors=faces, edgecolors=BODY_EDGE, linewidths=0.8, zorder=3)
        links = LineCollection(f.shapes.links[0], colors=LINK, linewidths=link_width, zorder=4)
        hinges = ax.plot([], [], "o", color="white", mec=LINK, mew=1.2, ms=2.2 * link_width, zorder=5)[0]
        wheels = PolyCollection(f.shapes.wheels[0], zorder=6)
        for c in (bodies, links, wheels):
            ax.add_collection(c, autolim=False)
        # the outline stays thinner than a quarter of the wheel's drawn width, so its colour shows
        metres = np.diff(ax.get_xlim())[0]
        width = np.min(np.linalg.norm(f.shapes.wheels[0][:, 2] - f.shapes.wheels[0][:, 1], axis=-1))  # 2nd edge: across
        wheel_px = width * ax.get_position().width * self.fig.bbox.width / metres
        self.wheel_edge[ax] = float(np.clip(0.25 * wheel_px * 72 / DPI, 0.4, wheel_edge))
        ring = ax.plot([], [], "o", mfc="none", mec=DRIVEN, mew=max(1.2, 0.9 * wheel_edge),
                       ms=float(np.clip(2.2 * wheel_px * 72 / DPI, 5.0, 26.0)), zorder=7)[0]
        return [trail, bodies, links, hinges, wheels, ring]

    def _panel(self, tracked_name, fs) -> None:
        from matplotlib.artist import Artist
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch

        ax = self.panel
        ax.set_axis_off()
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        self.texts = [ax.text(0.02, 0.99, "", fontsize=fs * 1.4, va="top", family="monospace", weight="bold"),
                      ax.text(0.02, 0.81, "", fontsize=fs, va="top"),
                      ax.text(0.02, 0.71, "", fontsize=fs, va="top", color=WHEEL_STATES[1][1]),
                      ax.text(0.02, 0.60, "", fontsize=fs, va="top"),
                      ax.text(0.98, 0.60, "", fontsize=fs, va="top", ha="right", color="0.25"),
                      ax.text(0.02, 0.50, "", fontsize=fs, va="top")]
        handles: list[Artist] = [Patch(facecolor=c, edgecolor=c, label=f"wheel {n}") for n, c in WHEEL_STATES]
        handles += [Line2D([], [], ls="", marker="o", mfc="none", mec=DRIVEN, mew=2, ms=9,
                           label="ringed: driven by the active law"),
                    Line2D([], [], ls="--", color=REFERENCE, label="reference path"),
                    Line2D([], [], color=TRAIL, label=f"trail of the tracked point {tracked_name}"),
                    Line2D([], [], color=LINK, lw=2.5, marker="o", mfc="white", label="link and hinge")]
        ax.legend(handles=handles, loc="lower left", fontsize=fs * 0.85, ncol=2, frameon=False,
                  bbox_to_anchor=(0.0, 0.0), handlelength=1.6, columnspacing=1.0)

    def _timeline(self, span, fs) -> None:
        """Two strips: above, the true pattern's law of each window; below, the share of each
        bin on each law in force (law colours; where they match, the true law is in force)."""
        ax, f = self.timeline, self.f
        ax.set_xlim(*span)
        ax.set_ylim(0, 2)
        ax.set_yticks([0.5, 1.5], ["active", "true"], fontsize=fs * 0.75)
        ax.tick_params(labelsize=fs * 0.8)
        ax.set_xlabel("t [s]  (strips: the true pattern's law, the law in force; same colour: identified)",
                      fontsize=fs * 0.85)
        starts = [s for s, _ in f.windows] + [np.inf]
        for k, (s, pattern) in enumerate(f.windows):
            a, b = max(s, span[0]), min(starts[k + 1], span[1])
            if b <= a:
                continue
            law = f.true_laws[k] if k < len(f.true_laws) else k + 1
            ax.axvspan(a, b, 0.5, 1.0, color=law_colour(law), lw=0)
            if s > span[0]:
                ax.axvline(s, color="0.2", lw=1.0)
            ax.text((a + b) / 2, 1.5, pattern, ha="center", va="center", fontsize=fs * 0.8, clip_on=True,
                    color="white", weight="bold")
        if f.segments is not None and f.n_laws:
            edges = span[0] + bin_edges(span[1] - span[0], STRIP_BINS)
            sh = shares(f.segments, edges, f.n_laws)
            below = np.zeros(len(edges) - 1)
            for k in range(f.n_laws):
                if sh[k].any():
                    top = below + sh[k]
                    ax.fill_between(edges, np.append(below, below[-1]), np.append(top, top[-1]), step="post",
                                    color=law_colour(k + 1), lw=0)
                    below = top
        self.cursor = ax.axvline(span[0], color="k", lw=2)

    def _trace(self, span, fs) -> None:
        """The error |e| so far (the whole run faint), scaled after the start-up transient."""
        ax, f = self.trace_ax, self.f
        ax.set_xlim(*span)
        ax.tick_params(labelsize=fs * 0.75, labelbottom=False)
        ax.set_ylabel("|e| [m]", fontsize=fs * 0.8)
        ax.grid(alpha=0.25)
        tr = f.trace if f.trace is not None and len(f.trace) else np.zeros((1, 2))
        after = tr[:, 0] >= min(f.error_settle, 0.5 * tr[-1, 0])
        top = 1.2 * float(np.nanmax(tr[after, 1])) if after.any() else 1.0
        ax.set_ylim(0, max(top, 1e-6))
        ax.plot(tr[:, 0], tr[:, 1], color="0.82", lw=0.8)
        if f.bound <= top:
            ax.axhline(f.bound, color="#c62828", lw=0.8, ls="-.")
        for s, _ in f.windows[1:]:
            ax.axvline(s, color="0.3", lw=0.8, ls=":")
        self.trace_xy = tr
        line = ax.plot([], [], color=TRAIL, lw=1.1)[0]
        clipped = float(np.nanmax(tr[:, 1])) > top
        ax.set_title("error |e| of the tracked point" + (" (start-up transient off scale)" if clipped else ""),
                     fontsize=fs * 0.8, loc="left", pad=2)
        self.trace_artists = [line]

    # --- each frame -----------------------------------------------------------------------
    def _update_chain(self, ax, artists, j) -> None:
        f = self.f
        trail, bodies, links, hinges, wheels, ring = artists
        n = int(np.searchsorted(f.trail_t, f.times[j], side="right"))
        trail.set_data(np.append(f.trail[:n, 0], f.tracked[j, 0]), np.append(f.trail[:n, 1], f.tracked[j, 1]))
        bodies.set_verts(f.shapes.bodies[j])
        links.set_segments(f.shapes.links[j])
        hinges.set_data(f.shapes.hinges[j, :, 0], f.shapes.hinges[j, :, 1])
        wheels.set_verts(f.shapes.wheels[j])
        face = [WHEEL_STATES[s][1] for s in f.states[j]]
        wheels.set_facecolor(face)
        wheels.set_edgecolor(["k" if d else c for d, c in zip(f.driven[j], face, strict=True)])
        wheels.set_linewidth([self.wheel_edge[ax] if d else 0.3 for d in f.driven[j]])
        centres = f.shapes.wheels[j][f.driven[j]].mean(axis=1)
        ring.set_data(centres[:, 0], centres[:, 1])

    def render(self, j: int) -> memoryview:
        """Draw frame ``j`` over the kept background; its RGBA pixels."""
        f = self.f
        self.canvas.restore_region(self.background)
        self._update_chain(self.ax, self.over_artists, j)
        self._update_chain(self.close, self.close_artists[1:], j)
        lo, hi = f.shapes.extent[j]
        centre = (lo + hi) / 2
        self.close.set_xlim(centre[0] - self.half[0], centre[0] + self.half[0])
        self.close.set_ylim(centre[1] - self.half[1], centre[1] + self.half[1])
        self._draw_status(f.status[j])
        self.texts[0].set_text(f"t = {f.times[j]:8.2f} s")
        self.cursor.set_xdata([f.times[j], f.times[j]])
        n = int(np.searchsorted(self.trace_xy[:, 0], f.times[j], side="right"))
        self.trace_artists[0].set_data(self.trace_xy[:n, 0], self.trace_xy[:n, 1])
        for ax, artist in self.moving:
            ax.draw_artist(artist)
        return self.canvas.buffer_rgba()


    def _draw_status(self, status: tuple[str, str, str, bool, str, str]) -> None:
        """The status lines (true pattern, partial faults, share on the true law, the law in force
        now, the window's verdict), each from the pixels kept for that text if it was drawn
        before: a text changes rarely, even when the law in force changes at every frame."""
        pattern, partial, law, on_true, now, verdict = status
        colours = (None, None, "#1a7f37" if on_true else "#c62828", None,
                   "#c62828" if "FAILED" in verdict else "#1a7f37" if "passed" in verdict else "0.3")
        for k, (text, value, colour) in enumerate(zip(self.texts[1:], (pattern, partial, law, now, verdict), colours,
                                                      strict=True)):
            key = (k, value, colour)
            kept = self._status_pixels.get(key)
            if kept is not None:
                self.canvas.restore_region(kept)
                continue
            text.set_text(value)
            if colour:
                text.set_color(colour)
            self.panel.draw_artist(text)
            self._status_pixels[key] = self.canvas.copy_from_bbox(self._text_box(text))

    def _text_box(self, text):
        """The pixels of a status text (within the panel; the background under it is static)."""
        from matplotlib.transforms import Bbox

        box, panel = text.get_window_extent(), self.panel.bbox
        return Bbox([[max(panel.x0, box.x0 - 2), box.y0 - 1], [min(panel.x1, box.x1 + 2), box.y1 + 1]])


def _equal_limits(ax, lo: np.ndarray, hi: np.ndarray) -> None:
    """Limits that hold [lo, hi] with one scale on both axes for the axes' shape in pixels."""
    pos = ax.get_position()
    w, h = pos.width * ax.figure.bbox.width, pos.height * ax.figure.bbox.height
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    scale = max(half[0] / w, half[1] / h)
    ax.set_xlim(centre[0] - scale * w, centre[0] + scale * w)
    ax.set_ylim(centre[1] - scale * h, centre[1] + scale * h)


def _layout(W: int, H: int) -> tuple[list[float], ...]:
    """[left, bottom, width, height] (figure fractions) of the whole-path view, the close-up,
    the status panel, the error trace and the timeline: the whole path in a square on the left (on top for a
    tall picture), the others beside (below) it."""
    top = 1 - 34 / H  # room for the title
    if W >= H:
        side = min(H - 34 - 28 - 44, 0.56 * W)  # pixels of the square: room for the titles and tick labels
        over = [58 / W, 44 / H, side / W, side / H]
        x0 = (58 + side + 30) / W
        width = 1 - x0 - 12 / W
        close = [x0, 0.55, width, top - 0.55 - 22 / H]
        status = [x0, 0.285, width, 0.25]
        trace = [x0, 0.165, width, 0.095]
        line = [x0, 44 / H, width, 0.07]
    else:
        side = min(W - 70, 0.56 * H)
        over = [58 / W, 1 - (34 + 22 + side) / H, side / W, side / H]
        y1 = over[1] - 40 / H
        close = [58 / W, y1 * 0.55, 0.5 - 58 / W, y1 * 0.45]
        status = [0.52, y1 * 0.42, 0.46, y1 * 0.58]
        trace = [0.56, y1 * 0.22, 0.42, y1 * 0.17]
        line = [0.56, 40 / H, 0.42, 0.06]
    return over, close, status, trace, line
