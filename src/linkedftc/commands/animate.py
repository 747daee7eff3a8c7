"""Animate a saved run: every robot of the chain to scale, its wheels in their true state.

Writes RUN_DIR/animation.mp4 (or --out FILE; a GIF with --gif or an --out ending in .gif)
from the run's own files (summary.json and the trajectory): the whole path with the chain,
a close-up that follows it, each wheel coloured by its true state (healthy, partial, failed,
stuck) and outlined while the law in force drives it, the reference, the tracked point's
trail, the time, the true pattern and the active law.  Without ffmpeg (the package
imageio-ffmpeg ships one) a GIF is written instead, after one notice.  The file appears only
when complete.  Exit 0 when written, 2 for a folder that is not a run (or one from an older
version, or damaged: a damaged trajectory file is read from its intact sibling, with a
notice), an existing file without --force, an --out folder that cannot be written, a bad option
or an animation too long (checked before any drawing), 130 on Ctrl-C, 143 on SIGTERM, 129 on
SIGHUP (nothing is left).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "animate a saved run (MP4, or GIF) with the chain drawn to scale"


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: write WIDTHxHEIGHT in pixels, e.g. 1280x720") from None
    return w, h


def setup_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``linkedftc animate``."""
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a folder that `linkedftc simulate` wrote")
    p.add_argument("--speed", type=float, default=20.0, metavar="X",
                   help="simulated seconds per second of video (default 20; at most 100,000 frames, a GIF's in 2 GiB)")
    p.add_argument("--fps", type=float, metavar="N", help="frames per second, 1 to 120 (default 25; GIF 10)")
    p.add_argument("--size", type=_size, metavar="WxH",
                   help="picture size in pixels, 320x180 to 7680x4320 (default 1280x720; GIF 800x450)")
    p.add_argument("--start", type=float, metavar="T", help="first simulated time shown [s] (default: the run's start)")
    p.add_argument("--end", type=float, metavar="T", help="last simulated time shown [s] (default: the run's end)")
    p.add_argument("--gif", action="store_true", help="write a GIF (Pillow) instead of an MP4")
    p.add_argument("--out", type=Path, metavar="FILE",
                   help="the file to write (.mp4 or .gif; default RUN_DIR/animation.mp4)")
    p.add_argument("--force", action="store_true", help="replace FILE if it exists")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def run(args: argparse.Namespace) -> int:
    """``linkedftc animate``: an MP4 (or GIF) of a run folder; the exit code."""
    from ..outputs.animate import animate_run

    progress = None if args.quiet else ("bar" if sys.stderr.isatty() else "lines")
    path = animate_run(args.run_dir, speed=args.speed, fps=args.fps, size=args.size, start=args.start,
                       end=args.end, gif=args.gif, out=args.out, force=args.force, progress=progress)
    if not args.quiet:
        print(f"wrote {path}")
    return 0
