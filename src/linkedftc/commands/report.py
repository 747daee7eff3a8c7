"""Write the report.html of a run folder (``linkedftc simulate``) or a sweep folder
(``linkedftc sweep``) again, from the folder's files alone.

``simulate`` and ``sweep`` write it themselves; this rebuilds it, for example after files were
added (an animation) or removed.  The new report replaces the old one whole (a temporary file
renamed over it).  Exit 0 when written, 2 for a folder that is neither a run nor a sweep, a
run written by a version that lacked what the report needs (re-run it), or a damaged one (a
damaged trajectory file is read from its intact sibling, with a notice).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..outputs.run_folder import MARKER

HELP = "write the report.html of a run or sweep folder again, from its files"


def setup_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``linkedftc report``."""
    p.add_argument("folder", type=Path, metavar="DIR", help="a folder that `linkedftc simulate` or `sweep` wrote")


def run(args: argparse.Namespace) -> int:
    """``linkedftc report``: write report.html of a run or sweep folder again; the exit code."""
    folder = args.folder
    if (folder / "sweep.json").is_file() and not (folder / MARKER).exists():
        from ..batch.report import write_sweep_report

        path = write_sweep_report(folder)
    else:
        from ..outputs.report import write_run_report

        path = write_run_report(folder)
    print(f"wrote {path}")
    return 0
