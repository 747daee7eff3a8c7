"""An animation of a saved run: ``animate_run(run_dir) -> path`` of an MP4 (or a GIF).

The run is read back from its folder alone (:func:`linkedftc.outputs.run_reader.read_run`:
the resolved scenario in summary.json, the trajectory); the chain is drawn to the scale of
the run's own parameters through the model's generated ``points(q, p)``
(:mod:`linkedftc.outputs.drawing`), every wheel in its true state and ringed while the law in
force drives it; the status gives the share of the last RECENT_S seconds on the true law and the
window's verdict, a live trace the error |e|.  The frames are ``speed / fps`` simulated seconds
apart, and ``1 / fps`` (real speed) from SLOW_BEFORE_S before to SLOW_AFTER_S after each failure
(:func:`frame_times`).

The picture is drawn by matplotlib on an Agg canvas with blitting (:mod:`.scene`), and each
frame's pixels go straight into the pipe of an ffmpeg process (the binary that the PyPI
package ``imageio-ffmpeg`` ships, or a system one), which encodes H.264; without ffmpeg, a
GIF is written with Pillow instead, after one notice.  The file is written under a hidden
temporary name beside the destination and renamed when complete: an error or a Ctrl-C
leaves nothing (ffmpeg, in a session of its own, is killed and waited for first).
"""

from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import UsageError
from ..interrupts import deferred_interrupts, raise_if_interrupted
from .drawing import chain_shapes, driven_wheels, wheel_states
from .law_errors import distance, smoothed
from .run_reader import read_run
from .scene import Frames, Scene
from .timeline import recent_share
from .verdict import judge_saved
from .video import FFmpegWriter, GifWriter, find_ffmpeg

if TYPE_CHECKING:
    from ..scenarios.scenario import Scenario

#: Defaults of an MP4 and of a GIF (a GIF is held in memory until written: smaller, slower).
DEFAULTS: dict[str, dict[str, Any]] = {"mp4": {"fps": 25.0, "size": (1280, 720)},
                                      "gif": {"fps": 10.0, "size": (800, 450)}}
#: Points of the trail and of the reference path (decimated; the path is smooth at that scale).
MAX_PATH_POINTS = 6000
#: The picture sizes the layout of :mod:`.scene` draws (each side, pixels; 8K UHD at most; below
#: about 480x270 its text crowds, but every panel is there).
SIZE_RANGE = {"width": (320, 7680), "height": (180, 4320)}
#: Frame rates: at least one frame a second (a GIF stores a frame's duration in 1/100 s).
FPS_RANGE = (1.0, 120.0)
#: The most frames an animation may have (67 min of video at 25 fps), and the most memory the
#: frames of a GIF may take (held until written, one byte a pixel): refused before any drawing.
MAX_FRAMES = 100_000
MAX_GIF_BYTES = 2 << 30

#: Around each failure the video plays at real speed, from SLOW_BEFORE_S before it to
#: SLOW_AFTER_S after it (a 1-3 s identification would otherwise pass in one or two frames).
SLOW_BEFORE_S, SLOW_AFTER_S = 0.5, 2.0
#: The status shows the share of this many seconds before each frame on the true law.
RECENT_S = 2.0
#: Points of the error trace.
TRACE_POINTS = 1500


def frame_times(a: float, b: float, speed: float, fps: float, failures: list[float],
                slow: tuple[float, float] = (SLOW_BEFORE_S, SLOW_AFTER_S)) -> np.ndarray:
    """The simulated time of each frame over [a, b]: ``speed`` simulated seconds per second of
    video, and real speed (1; or ``speed`` where slower) from slow[0] before to slow[1] after each
    of ``failures``."""
    spans = sorted((max(a, f - slow[0]), min(b, f + slow[1])) for f in failures if a < f + slow[1] and f - slow[0] < b)
    fast, real = speed / fps, 1.0 / fps
    out, t, k = [], a, 0
    while t <= b + 1e-9:
        out.append(t)
        while k < len(spans) and spans[k][1] <= t:
            k += 1
        inside = k < len(spans) and spans[k][0] <= t < spans[k][1]
        step = min(real, fast) if inside else fast  # never faster than asked
        if not inside and k < len(spans) and t + step > spans[k][0]:
            step = max(spans[k][0] - t, 1e-12)  # land on the start of the slow span
        t += step
    return np.asarray(out)


@dataclass(frozen=True)
class Plan:
    """Where and how an animation is written: ``kind`` "mp4" or "gif", the frame times."""

    out: Path
    kind: str
    fps: float
    size: tuple[int, int]
    times: np.ndarray
    speed: float
    window: tuple[float, float]  # [start, end] of the simulated time shown


def plan(run, *, speed: float, fps: float | None, size: tuple[int, int] | None, start: float | None,
         end: float | None, gif: bool, out: Path | None, force: bool, ffmpeg: str | None, notice) -> Plan:
    """Check the options against the run and the disk, before any drawing."""
    if not (speed > 0 and np.isfinite(speed)):
        raise UsageError(f"--speed {speed:g}: must be a positive speed-up, e.g. --speed 20")
    kind = "gif" if gif or (out is not None and out.suffix.lower() == ".gif") else "mp4"
    if out is not None and out.suffix.lower() not in (".mp4", ".gif"):
        raise UsageError(f"--out {out}: name an .mp4 or a .gif file")
    if gif and out is not None and out.suffix.lower() == ".mp4":
        raise UsageError(f"--gif with --out {out}: name a .gif file, or leave out --gif for an MP4")
    fallback = kind == "mp4" and ffmpeg is None
    if fallback:
        out, kind = (out or run.path / "animation.mp4").with_suffix(".gif"), "gif"
    out = out if out is not None else run.path / f"animation.{kind}"
    fps = DEFAULTS[kind]["fps"] if fps is None else fps
    if not (FPS_RANGE[0] <= fps <= FPS_RANGE[1]):
        raise UsageError(f"--fps {fps:g}: must be a frame rate from {FPS_RANGE[0]:g} to {FPS_RANGE[1]:g}, "
                         "e.g. --fps 25")
    W, H = DEFAULTS[kind]["size"] if size is None else size
    (w0, w1), (h0, h1) = SIZE_RANGE["width"], SIZE_RANGE["height"]
    if not (w0 <= W <= w1 and h0 <= H <= h1):
        raise UsageError(f"--size {W}x{H}: the width must be {w0} to {w1} pixels and the height {h0} to {h1}, "
                         "e.g. --size 1280x720")
    t = run.t
    if not len(t):
        raise UsageError(f"{run.path}: the run logged no row (it stopped at t = 0); nothing to animate")
    t0, t1 = float(t[0]), float(t[-1])
    a = t0 if start is None else start
    b = t1 if end is None else end
    if not (t0 <= a < b <= t1 + 1e-9):
        raise UsageError(f"--start {a:g} --end {b:g}: must satisfy {t0:g} <= start < end <= {t1:g} "
                         "(the logged times of this run)")
    size = (W + W % 2, H + H % 2)
    failures = [t for f in run.scenario.get("failures", [])[1:]
                if a < (t := float(f["time"])) + SLOW_AFTER_S and t - SLOW_BEFORE_S < b]  # slow spans in view
    # refused before a frame time is made: the fast frames, and at most (before + after) s at real speed per failure
    _check_frames(b - a, speed, fps, kind, size, extra=len(failures) * (SLOW_BEFORE_S + SLOW_AFTER_S) * fps)
    times = frame_times(a, b, speed, fps, failures)
    _check_destination(out, force)
    if fallback:  # once every option is known to be right
        notice(f"no ffmpeg found (pip install imageio-ffmpeg, or install ffmpeg); writing a GIF instead: {out}")
    return Plan(out=out, kind=kind, fps=float(fps), size=size, times=times, speed=speed, window=(a, b))


def _check_frames(span: float, speed: float, fps: float, kind: str, size: tuple[int, int], extra: float = 0.0) -> int:
    """The number of frames of ``span`` simulated seconds (+ ``extra`` frames played at real speed
    around the failures), refused (with what would fit) when more than :data:`MAX_FRAMES` or, for a
    GIF, more than :data:`MAX_GIF_BYTES` of frames."""
    frames = span * fps / speed + extra  # a float: a tiny --speed must not overflow an integer first
    limit = MAX_FRAMES if kind == "mp4" else min(MAX_FRAMES, MAX_GIF_BYTES // (size[0] * size[1]))
    if not frames + 1 <= limit:
        count = f"{frames + 1:,.0f}" if frames < 1e15 else f"{frames + 1:.3g}"
        need = f"{count} frames ({frames / fps / 3600:,.3g} h of video at {fps:g} fps"
        need += f", {(frames + 1) * size[0] * size[1] / 2**30:,.3g} GiB held until written)" if kind == "gif" else ")"
        what = "an MP4 may have" if kind == "mp4" else \
            f"a {size[0]}x{size[1]} GIF may have in {MAX_GIF_BYTES >> 30} GiB"
        least = span * fps / max(limit - 1 - extra, 1.0) * 1.005  # rounded up below, never under what fits
        raise UsageError(f"--speed {speed:g}: the animation would need {need}, more than the {limit:,} frames {what}; "
                         f"use --speed {least:.3g} or more, fewer --fps, or a shorter --start/--end"
                         + (", or a smaller --size or an MP4" if kind == "gif" else ""))
    return int(np.floor(frames + 1e-9)) + 1


def _check_destination(out: Path, force: bool) -> None:
    if out.is_dir():
        raise UsageError(f"--out {out} is a folder; name a file, e.g. {out / 'animation.mp4'}")
    if out.exists() and not force:
        raise UsageError(f"{out} exists; pass --force to replace it, or choose another --out")
    if not out.parent.is_dir():
        raise UsageError(f"--out {out}: the folder {out.parent} does not exist; create it or choose another --out")
    probe = out.with_name(f".{out.stem}.{os.getpid()}.probe")
    try:  # the folder must take the file now, not after the drawing (a read-only disk, no permission)
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
        os.unlink(probe)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot write in {out.parent} ({exc.strerror or exc}); choose a writable "
                         "folder with --out") from None


REQUIRED = ("t", "x_d", "y_d", "active_law")


def frames_of(run, sc: Scenario, times: np.ndarray) -> tuple[Frames, dict]:
    """Everything the frames show, for the frame ``times``, from the run's columns."""
    from ..model.generated import model_chain
    from ..scenarios.faults import describe
    from ..scenarios.loop_inputs import loop_structure
    from ..scenarios.scenario import true_pattern_at

    chain = model_chain(sc.model)
    st = loop_structure(sc)
    (xt, _), (yt, _), _ = st.tracked_columns
    columns = [*REQUIRED, *chain.coordinates, xt, yt]
    missing = [c for c in dict.fromkeys(columns) if c not in run.columns]
    if missing:
        raise UsageError(f"{run.path}: the trajectory lacks the column{'s' * (len(missing) > 1)} "
                         f"{', '.join(missing)}; it was written by linkedftc {run.version}: re-run "
                         "`linkedftc simulate` with this version to animate it")
    col, t = run.columns, run.t
    rows = np.clip(np.searchsorted(t, times - 1e-9), 0, len(t) - 1)
    q = np.column_stack([col[c][rows] for c in chain.coordinates]).astype(float)
    params = dict(zip(sc.parameter_dict(), sc.plant_parameters, strict=True))  # the true robots: the plant's p
    window = true_pattern_at(sc, times)
    law = np.asarray(col["active_law"])[rows].astype(int)
    bank = {k + 1: p for k, p in enumerate(sc.bank)}
    segs = run.law_segments()
    true_laws = np.array([sc.bank.index(f.pattern) + 1 if f.pattern in sc.bank else 0 for f in sc.failures])
    starts = np.array([f.time for f in sc.failures])
    recent = recent_share(segs, starts, true_laws, times, RECENT_S)
    verdict = judge_saved(run)
    need = float(verdict["criteria"]["share"])  # the share of the true law the verdict needs
    judged = {v["window"]: v for v in verdict["windows"]}
    status = []
    for w, k, share in zip(window, law, recent, strict=True):
        f = sc.failures[w]
        true_k = int(true_laws[w])
        head = f"true pattern σ = {f.pattern.label} ({f.pattern.describe()}), window {w + 1} of {len(sc.failures)}"
        partial = describe(f.effectiveness, f.stuck)
        pct = int(np.floor(100 * share + 1e-9))
        now = f"now law {k}: σ({k}) = {bank[k].label}" if k in bank else "no law in force now"
        law_text = (f"on the true law: {pct} % of the last {RECENT_S:g} s" if true_k
                    else "the true pattern is not in the bank")
        status.append((head, f"partial faults: {partial}" if partial else "", law_text, true_k > 0 and share >= need,
                       now, _window_verdict(judged.get(w + 1), verdict["word"])))
    span = slice(int(rows[0]), int(rows[-1]) + 1)
    every = max(1, (span.stop - span.start) // MAX_PATH_POINTS)
    path_rows = np.arange(span.start, span.stop, every)
    ref_every = max(1, len(t) // MAX_PATH_POINTS)
    frames = Frames(
        times=times, shapes=chain_shapes(chain, sc.model, q, params), states=wheel_states(sc, window),
        driven=driven_wheels(sc, law), status=status,
        reference=np.column_stack([col["x_d"][::ref_every], col["y_d"][::ref_every]]).astype(float),
        trail_t=t[path_rows], trail=np.column_stack([col[xt][path_rows], col[yt][path_rows]]).astype(float),
        tracked=np.column_stack([col[xt][rows], col[yt][rows]]).astype(float),
        windows=[(f.time, f.pattern.label) for f in sc.failures],
        true_laws=tuple(int(k) for k in true_laws), segments=segs, n_laws=len(sc.bank),
        trace=_trace(run, t), bound=float(verdict["criteria"]["max_error"]),
        error_settle=float(verdict["criteria"]["error_settle"]),
    )
    units = run.units or st.log_units
    tracked = st.tracking_law.tracked_point if xt != chain.coordinates[0] else chain.tracked_point
    return frames, {"units": (units.get(chain.coordinates[0], "m"), units.get(chain.coordinates[1], "m")),
                    "axis_names": chain.coordinates[:2], "tracked_name": tracked,
                    "title": f"'{sc.name}': {chain.n_robots} robot{'s' * (chain.n_robots > 1)} (model {sc.model}, "
                             f"law {sc.law})"}


def _window_verdict(v: dict | None, run_word: str) -> str:
    """The status line of a window's verdict (and the run's)."""
    if v is None or v["passed"] is None:
        return f"window not judged; run: {run_word}"
    why = "" if v["passed"] else (" (not identified)" if v["identified"] is False else
                                  " (not compensated)" if v["compensated"] is False else "")
    return f"window verdict: {'passed' if v['passed'] else 'FAILED'}{why}; run: {run_word}"


def _trace(run, t: np.ndarray) -> np.ndarray:
    """(k, 2): the times and |e| of the error trace (the law's own error, decimated)."""
    d = distance(run)
    every = max(1, len(t) // TRACE_POINTS)
    return np.column_stack([t[::every], smoothed(t, d, every * float(np.median(np.diff(t))) if len(t) > 1 else 0.0)
                            [::every]]).astype(float)


def animate_run(run_dir, *, speed: float = 20.0, fps: float | None = None, size: tuple[int, int] | None = None,
                start: float | None = None, end: float | None = None, gif: bool = False, out=None,
                force: bool = False, progress: str | None = None, notice=None) -> Path:
    """Write the animation of the run in ``run_dir``; return its path (see the module's docstring).

    ``speed``: simulated seconds per second of video; ``fps``, ``size`` (width, height in
    pixels): defaults :data:`DEFAULTS`; ``start``, ``end``: the time window [s]; ``out``: the
    file (default ``run_dir/animation.mp4``, or ``.gif``); ``force``: replace it; ``progress``:
    "bar", "lines" or None (see :class:`linkedftc.outputs.progress.Progress`); ``notice``: a
    function that prints one line (default: to stderr)."""
    from .progress import Progress

    notice = notice or (lambda line: print(f"linkedftc animate: {line}", file=sys.stderr))
    run = read_run(run_dir, notice=notice)
    try:
        sc = run.load_scenario()
    except UsageError as exc:
        raise UsageError(f"{run.path}: its scenario cannot be read by this version ({exc}); it was written by "
                         f"linkedftc {run.version}: re-run `linkedftc simulate` to animate it") from None
    ffmpeg = None if gif or (out is not None and Path(out).suffix.lower() == ".gif") else find_ffmpeg()
    p = plan(run, speed=speed, fps=fps, size=size, start=start, end=end, gif=gif,
             out=None if out is None else Path(out), force=force, ffmpeg=ffmpeg, notice=notice)
    frames, labels = frames_of(run, sc, p.times)
    scene = Scene(frames, p.size, span=p.window, **labels)
    tmp = p.out.with_name(f".{p.out.stem}.{os.getpid()}.partial{p.out.suffix}")
    bar = Progress(len(p.times), progress, p.speed / p.fps)
    writer = None
    try:
        writer = FFmpegWriter(str(ffmpeg), tmp, p.size, p.fps) if p.kind == "mp4" else GifWriter(tmp, p.size, p.fps)
        every = max(1, len(p.times) // 200)
        for j in range(len(p.times)):
            writer.write(scene.render(j))
            if j % every == 0 or j == len(p.times) - 1:
                bar.update(j + 1)
                raise_if_interrupted()
        writer.finish()
        raise_if_interrupted()
        with deferred_interrupts():
            os.replace(tmp, p.out)
    except BaseException:
        if writer is not None:
            writer.kill()
        with deferred_interrupts():
            with contextlib.suppress(OSError):
                tmp.unlink()
        raise
    finally:
        bar.close()
    _refresh_report(run.path)
    return p.out


def _refresh_report(run_dir: Path) -> None:
    """If the run already has its report.html, write it again so that it embeds the animation.
    The report is helper code of linkedftc.outputs.report (``write_run_report``); a linkedftc
    without it, or a run without a report, is left as it is."""
    if not (run_dir / "report.html").is_file():
        return
    try:
        from .report import write_run_report  # optional: the run report (issue 11, item 2)
    except ImportError:
        return
    write_run_report(run_dir)
