"""Speed of `linkedftc animate`: the 500-s paper run at 20x speed, as an MP4 (1280x720, 25 fps).

    python benchmarks/bench_animate.py [--speed 20] [--gif]      (part of `make bench`)

Simulates the paper scenario once into a temporary folder (not timed), then times the whole
command in a subprocess, as a user runs it: the import, the reading of the run, the drawing
of the 625 frames and their encoding by ffmpeg.  Target: at most 60 s on this machine.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 60.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--speed", type=float, default=20.0)
    ap.add_argument("--gif", action="store_true", help="time a GIF (800x450, 10 fps) instead")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "paper"
        subprocess.run([sys.executable, "-m", "linkedftc", "simulate", "paper", "--out", str(run), "--no-plots",
                        "--quiet"], check=True)
        cmd = [sys.executable, "-m", "linkedftc", "animate", str(run), "--speed", str(args.speed), "--quiet",
               *(["--gif"] if args.gif else [])]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        wall = time.perf_counter() - t0
        out = next(run.glob("animation.*"))
        size = out.stat().st_size / 2**20
    what = f"animate paper (500 s) at {args.speed:g}x, {out.suffix[1:]} ({size:.1f} MiB)"
    target = f"<= {TARGET_S:g} s" if args.speed == 20.0 and not args.gif else ""
    print(f"{'animation':<52} {'wall [s]':>10} {'target':>10}")
    print(f"{what:<52} {wall:10.1f} {target:>10}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
