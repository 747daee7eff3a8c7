"""Simulate a scenario with the compiled closed loop and write its results.

Writes, into DIR (default runs/<scenario>-<timestamp>): trajectory.csv, trajectory.npz (the
same table, binary, with units and the scenario), summary.json, the paper's figures (Figs.
4-8) as PNG and, with --mat, trajectory.mat.  The folder appears only when complete, and
--force replaces only a folder that linkedftc wrote (it holds a .linkedftc-run marker).  The
output folder, the scenario and the run's size (at most 2 GiB of logged rows and 10^10 time
steps; LINKEDFTC_MAX_RUN_GB and LINKEDFTC_MAX_RUN_STEPS change them) are checked before any
work.  The last line printed is the run's fault-tolerance verdict (outputs/verdict.py; the
criteria of the scenario's [verdict] table).  Exit 0 when the run completed (whatever its
verdict), 3 when it diverged (what was computed is kept and summary.json says when and why), 4
with --expect-verdict when the verdict is not the one expected, 2 for a mistake in the scenario
or the options, 130 on Ctrl-C, 143 on SIGTERM, 129 on SIGHUP (nothing is left half-written, and
a folder being replaced stays as it was).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from ..outputs.run_folder import RunFolder, new_run_folder
from ..outputs.verdict import FAILED, PASSED
from ..runs.simulation import check_run_size, simulate
from ..scenarios.overrides import parse_override
from ..scenarios.scenario import load_scenario

if TYPE_CHECKING:
    from ..outputs.result import SimulationResult

HELP = "simulate a scenario (a shipped name or a .toml file)"
EXIT_DIVERGED = 3
#: --expect-verdict was given and the run's verdict is another one (the run itself completed).
EXIT_VERDICT = 4
#: --expect-verdict's values -> the verdict word each expects.
EXPECTED = {"pass": PASSED, "fail": FAILED}


def setup_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``linkedftc simulate``."""
    p.add_argument("scenario", metavar="NAME|FILE.toml", help="shipped scenario (see `linkedftc scenarios`) or a file")
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default runs/<scenario>-<timestamp>)")
    p.add_argument("--duration", type=float, metavar="T", help="override the duration [s]")
    p.add_argument("--dt", type=float, metavar="DT", help="override the step [s]")
    p.add_argument("--seed", type=int, metavar="N", help="override the noise seed")
    p.add_argument("--noise-std", type=float, metavar="S", help="override the noise std of every measured signal")
    p.add_argument("--monitor", metavar="NAME", help="override the monitor (instantaneous, memory)")
    p.add_argument("--gamma", type=float, metavar="G", help="override the filter pole gamma of (59)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any scenario key, e.g. --set gains.k1=2 (repeatable)")
    p.add_argument("--no-plots", action="store_true", help="do not write the figures")
    p.add_argument("--mat", action="store_true", help="also write trajectory.mat (MATLAB)")
    p.add_argument("--bag", action="store_true",
                   help="also write bag/, a ROS 2 bag (MCAP), and log the commanded torques (needs linkedftc[ros])")
    p.add_argument("--force", action="store_true", help="replace DIR if it exists")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no summary table (the verdict line stays)")
    p.add_argument("--expect-verdict", choices=tuple(EXPECTED), metavar="pass|fail",
                   help=f"exit {EXIT_VERDICT} when the run's fault-tolerance verdict is not this one "
                        "(for CI: 'pass' that a scheme works, 'fail' that a known failure stays one)")


#: The options that override one scenario key: key -> option (its source in summary.json).
OPTION_KEYS = {"duration": "--duration", "dt": "--dt", "noise.seed": "--seed", "noise.std": "--noise-std",
               "monitor.name": "--monitor", "switching.gamma": "--gamma"}


def _overrides(args) -> tuple[dict, list[str]]:
    """The overrides the options ask for, and one notice per value asked for that another one of the
    same key replaces (``--gamma 5 --set switching.gamma=4``: the ``--set`` wins; of a ``--set``
    repeated, the last wins)."""
    out, given, dropped = {}, {}, []
    for key, option in OPTION_KEYS.items():
        if (val := getattr(args, option[2:].replace("-", "_"))) is not None:
            out[key], given[key] = val, f"{option} {val:g}" if isinstance(val, float) else f"{option} {val}"
    for item in args.set:
        key, val = parse_override(item)
        if key in out and out[key] != val:
            dropped.append(f"{given[key]} not used: --set {item.strip()} sets {key} as well, and wins")
        out[key], given[key] = val, f"--set {item.strip()}"
    return out, dropped


def _source(args, key: str) -> str:
    """The option that set ``key``: its own option where one was given, else --set."""
    if key in {parse_override(item)[0] for item in args.set}:  # --set comes after the options and wins
        return "--set"
    return OPTION_KEYS.get(key, "--set")


def _output_folder(args, name: str) -> RunFolder:
    """--out, else runs/<scenario>-<timestamp> (-2, -3, ... for runs started in the same second)."""
    if args.out:
        return RunFolder(args.out, force=args.force)
    return new_run_folder(Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}")


def print_summary(res: SimulationResult, out: Path, files: list[Path]) -> None:
    """Print what a run did: how far it ran and how fast, its switches, and one line per failure window with its
    verdict."""
    # "ran" is not "worked": the loop's status says only that the run reached its end (the
    # verdict, printed last, says whether the faults were identified and compensated).
    ran = (f"ran to t = {res.steps * res.scenario.dt:g} s" if not res.status
           else f"{res.status_text} at t = {res.t_fail:.3f} s")
    print(f"scenario '{res.scenario.name}': {ran}"
          + f"; {res.steps} steps in {res.loop_time:.2f} s ({res.steps_per_second / 1e6:.2f} M steps/s, {res.backend})")
    print(f"dominant switching sequence {res.dominant_sequence}; {len(res.events)} switches")
    print(f"{'window':>6} {'true':>5} {'law':>4} {'on true':>8} {'hold [s]':>9} {'max|ex|':>9} {'max|ey|':>9}"
          f" {'max|eth|':>9} {'final |e|':>9} {'verdict':>10}")
    judged = {v["window"]: v["passed"] for v in res.verdict.get("windows", [])}
    for w in res.windows:
        hold = "never" if w["time_to_hold_true_law"] is None else f"{w['time_to_hold_true_law']:.3f}"
        fin = math.hypot(w["final_e_x"], w["final_e_y"])  # the tracked point's distance to the reference
        passed = judged.get(w["window"])
        verdict = "not judged" if passed is None else ("passed" if passed else "FAILED")
        print(f"{w['window']:>6} {w['true_pattern']:>5} {w['dominant_law']!s:>4} {100 * w['share_on_true_law']:7.1f}%"
              f" {hold:>9} {w['max_abs_e_x']:9.2e} {w['max_abs_e_y']:9.2e} {w['max_abs_e_theta']:9.2e} {fin:9.2e}"
              f" {verdict:>10}" + (f"  ({w['partial_faults']})" if w.get("partial_faults") else ""))
    print(f"wrote {len(files)} files to {out}")


def slip_warning(slip: dict | None) -> str | None:
    """One line where the run's no-slip check failed ([slip]: loop/slip.py), else None."""
    if slip is None or slip["valid"]:
        return None
    worst = [f"robot {i + 1} needed up to {p:.3g} times its friction (above it for {a:.3g} s)"
             for i, (p, a) in enumerate(zip(slip["peak"], slip["time_above_1_s"], strict=True)) if p > 1]
    return (f"the no-slip model was not valid in this run (mu = {slip['mu']:g}): " + "; ".join(worst)
            + "; its results hold only where slip_i <= 1 (trajectory.csv)")


def run(args: argparse.Namespace) -> int:
    """``linkedftc simulate``: run a scenario and write its folder; the exit code (0, 3 diverged, 4 unexpected
    verdict)."""
    ov, dropped = _overrides(args)
    if args.bag:  # the bag carries the commands a diagnosis needs; refused now if rosbags is missing
        from ..logs.bag_writer import rosbags_modules

        rosbags_modules()
        ov["logging.commanded"] = True
    sc = load_scenario(args.scenario, ov, source=lambda key: _source(args, key))
    if dropped:  # said beside the scenario's own notices (stderr, summary.json, the report)
        sc = dataclasses.replace(sc, change_notices=(*dropped, *sc.change_notices))
    check_run_size(sc)
    with _output_folder(args, sc.name) as folder:  # refuses a bad --out now, before the run
        out = folder.out
        res = simulate(sc, progress=None if not args.quiet else False)
        files = res.save(folder, plots=not args.no_plots, mat=args.mat)
        if args.bag:
            from ..logs.bag_writer import write_run_bag

            files.append(out / write_run_bag(folder.path).name)
    for notice in sc.notices:  # what the run did not do as asked (scenarios/provenance.py; in summary.json)
        print(f"linkedftc simulate: notice: {notice}", file=sys.stderr)
    if not args.quiet:
        print_summary(res, out, files)
    if (warning := slip_warning(res.slip)) is not None:
        print(f"linkedftc simulate: warning: {warning}", file=sys.stderr)
    if res.status:
        print(f"linkedftc simulate: the run diverged at t = {res.t_fail:.3f} s ({res.status_text});"
              f" results up to then are in {out}", file=sys.stderr)
    print(res.verdict["text"], flush=True)  # the last line, quiet or not: "ran" is not "worked"
    if res.status:
        return EXIT_DIVERGED
    if args.expect_verdict and res.verdict["word"] != EXPECTED[args.expect_verdict]:
        return EXIT_VERDICT
    return 0
