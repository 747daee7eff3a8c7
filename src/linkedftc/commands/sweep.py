"""Run a gain sweep or a Monte Carlo study: every run of a spec, on all cores or a Dask cluster.

Results go to DIR (default sweeps/<spec>-<timestamp>): runs.csv (a row per run, appended as
runs finish), aggregate.csv (statistics per parameter point), sweep.json and the plots.
An interrupted sweep continues with --resume DIR and runs only what is missing; one process
at a time works in a folder.  Exit 0 when every run finished (diverged runs included: they
are results), 1 when some failed or the Dask cluster was lost (resume it), 2 for a mistake in
the spec or the options, 130 on Ctrl-C, 143 on SIGTERM, 129 on SIGHUP (resume it).  The last
line printed is the sweep's verdict: how many runs passed their fault-tolerance verdict;
--expect-verdict pass exits 4 unless every run passed (fail: unless every run failed; a run not
judged is neither).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..batch.engine import SweepInterrupted, run_sweep
from ..batch.lanes import LANE_MODES
from ..batch.metrics import sweep_verdict
from ..batch.spec import MAX_RUNS, shipped_sweeps
from ..interrupts import stop_exit_code

HELP = "run a sweep spec (grid, random sampling, Monte Carlo) on all cores or a Dask cluster"
#: --expect-verdict was given and some run's verdict is not the one expected.
EXIT_VERDICT = 4


def setup_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``linkedftc sweep``."""
    p.add_argument("spec", nargs="?", metavar="SPEC.toml",
                   help=f"sweep spec file, or a shipped one: {', '.join(shipped_sweeps())}")
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default sweeps/<spec>-<timestamp>)")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask cluster, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--resume", type=Path, metavar="DIR", help="continue the sweep in DIR")
    p.add_argument("--max-runs", type=int, default=MAX_RUNS, metavar="N",
                   help=f"refuse a spec of more than N runs (default {MAX_RUNS})")
    p.add_argument("--no-plots", action="store_true", help="do not draw the sweep figures")
    p.add_argument("--lanes", choices=LANE_MODES, default=None,
                   help="runs of one compiled structure run several at once in the lane loop: 'vector' "
                        "(default; vector sin/cos, results within 1e-9 of the scalar loop, docs/choices.md), "
                        "'exact' (bit for bit the scalar loop's), 'off' (one run at a time); --resume keeps "
                        "the sweep's own")
    p.add_argument("--quiet", action="store_true", help="no progress and no summary")
    p.add_argument("--expect-verdict", choices=("pass", "fail"), metavar="pass|fail",
                   help=f"exit {EXIT_VERDICT} unless every run passed its verdict (pass) or every run failed it (fail)")


def run(args: argparse.Namespace) -> int:
    """``linkedftc sweep``: run a sweep spec (or resume one) and write its folder; the exit code."""
    try:
        res = run_sweep(args.spec, out=args.out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                        progress=False if args.quiet else None, plots=not args.no_plots, max_runs=args.max_runs,
                        lanes=args.lanes)
    except SweepInterrupted:  # the sweep has said where its results are and how to resume
        return stop_exit_code()
    for notice in res.spec.run_notices:  # what the runs did not do as asked (batch/spec.py)
        print(f"linkedftc sweep: notice: {notice}", file=sys.stderr)
    if not args.quiet:
        c = res.counts
        print(f"sweep {res.spec.source}: {c.get('done', 0)} runs ({c.get('ok', 0)} ok, {c.get('diverged', 0)} diverged,"
              f" {c.get('failed', 0)} failed) in {res.wall_time:.1f} s; results in {res.folder}")
    failed = res.counts.get("failed", 0)
    if failed:  # a diverged run is a result; a failed one is not (exit 1, like a failing tool)
        print(f"linkedftc sweep: {failed} runs failed; see the error column of {res.folder / 'runs.csv'}",
              file=sys.stderr)
    verdict = sweep_verdict(res.rows)
    print(verdict["text"], flush=True)  # the last line: "ran" is not "worked"
    if failed:
        return 1
    # as simulate's: a run that was not judged is neither the pass nor the known failure expected
    expected = {"pass": verdict["n_passed"] == verdict["n_runs"],
                "fail": verdict["n_passed"] == 0 and verdict["n_unjudged"] == 0}
    if args.expect_verdict and not expected[args.expect_verdict]:
        return EXIT_VERDICT
    return 0
