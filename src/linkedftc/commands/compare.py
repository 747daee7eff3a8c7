"""Compare two or more saved runs of one model in one self-contained page.

Writes --out FILE.html (default compare.html) from the runs' folders alone: each run's verdict,
what differs between their scenarios, the failure windows side by side with each run's
difference to the first (A), and figures on the same axes (identification per window with the
switch counts, the tracking error, the torques).  The file appears whole or not at all; an
existing one is replaced only with --force.  Exit 0 when written, 2 for fewer than two runs, a
folder that is not a run, runs of different models or an --out that cannot be written.

    linkedftc compare runs/paper runs/paper-memory --out paper-vs-memory.html
    linkedftc compare sweeps/gains sweeps/gains-memory --out gains.html

Sweep folders (``linkedftc sweep``'s) are compared as sweeps (batch/compare.py): their verdicts,
what differs between the specs, the matching grid points side by side and their curves on the
same axes; a run folder among sweep folders, or sweeps sharing no varied key, exit 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "compare two or more saved runs of one model, or two or more sweeps, side by side (one HTML page)"


def setup_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``linkedftc compare``."""
    p.add_argument("runs", type=Path, nargs="*", metavar="RUN_DIR",
                   help="two or more folders that `linkedftc simulate` (or all `linkedftc sweep`) wrote "
                        "(the first is the baseline A)")
    p.add_argument("--out", type=Path, default=Path("compare.html"), metavar="FILE.html",
                   help="the page to write (default compare.html)")
    p.add_argument("--force", action="store_true", help="replace FILE.html if it exists")


def run(args: argparse.Namespace) -> int:
    """``linkedftc compare``: one page comparing run folders (or sweep folders); the exit code."""
    from ..batch.compare import is_sweep_folder, write_sweep_compare
    from ..outputs.compare import write_compare

    paths = list(args.runs)
    write = write_sweep_compare if any(is_sweep_folder(p) for p in paths) else write_compare
    path = write(paths, args.out, force=args.force)
    print(f"wrote {path}")
    return 0
