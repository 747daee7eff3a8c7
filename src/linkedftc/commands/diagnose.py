"""Diagnose a recorded run offline: the scheme's monitor (instantaneous or with memory, its
numbers as in a scenario) on the recorded measurements and commanded torques.

LOG is a ROS 2 bag (a rosbag2 folder or an .mcap file; topics mapped by --odom-topics,
--command-topics or --mapping FILE), a CSV (its columns are listed below) or a run folder of
``linkedftc simulate --bag``.  Prints the identified pattern per window of the true schedule
(where the log has it) with its detection delays, and writes diagnosis.json, identified.csv
and report.html to --out (default diagnoses/<log>-<time>); --json prints diagnosis.json
instead of the table.  Exit 0 when diagnosed, 2 for a log that cannot be diagnosed (one line
says why), 4 when the truth is known and a failure was not identified by the end of its window.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ..errors import UsageError

HELP = "run the monitor offline on a recorded run (bag, CSV or run folder)"
EXIT_NOT_IDENTIFIED = 4


def setup_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``linkedftc diagnose``."""
    from ..logs.recording import CSV_DOC

    p.add_argument("log", type=Path, metavar="LOG", help="a ROS 2 bag, a CSV or a run folder")
    p.add_argument("--model", metavar="NAME", help="the model of the recorded robots (default: the scenario's)")
    p.add_argument("--scenario", metavar="NAME|FILE.toml",
                   help="where the monitor's numbers come from (default: the shipped scenario of the model; paper)")
    p.add_argument("--monitor", metavar="NAME", help="instantaneous or memory (with its defaults)")
    p.add_argument("--gamma", type=float, metavar="G", help="the filter pole gamma of (59)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set monitor.lambda=0.5 (repeatable)")
    p.add_argument("--odom-topics", metavar="T1,T2,...", help="nav_msgs/Odometry topics, robot 1 first")
    p.add_argument("--command-topics", metavar="T1,T2,...",
                   help="sensor_msgs/JointState topics of the commanded torques (effort), robot 1 first")
    p.add_argument("--offset", action="append", default=[], metavar="TOPIC=SECONDS",
                   help="add SECONDS to the stamps of TOPIC (a clock offset; repeatable)")
    p.add_argument("--mapping", type=Path, metavar="FILE.toml",
                   help="topics and offsets in a file ([topics], [offsets])")
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default diagnoses/<log>-<timestamp>)")
    p.add_argument("--force", action="store_true", help="replace DIR if a diagnosis wrote it")
    p.add_argument("--json", action="store_true", help="print diagnosis.json to stdout instead of the table")
    p.epilog = f"CSV columns: {CSV_DOC}."


def _scenario(args):
    from ..scenarios.overrides import parse_override
    from ..scenarios.scenario import load_scenario, shipped_scenarios

    name = args.scenario
    if name is None:
        name = "paper"
        if args.model:
            for cand in shipped_scenarios():
                if cand != "paper" and not cand.endswith("-noise-free") and load_scenario(cand).model == args.model:
                    name = cand
                    break
    sc = load_scenario(name)
    ov = {}
    if args.model and args.model != sc.model:
        ov["model"] = args.model
    for key, val in (("monitor.name", args.monitor), ("switching.gamma", args.gamma)):
        if val is not None:
            ov[key] = val
    for item in args.set:
        key, val = parse_override(item)
        ov[key] = val
    return sc.with_overrides(ov) if ov else sc


def _bag_options(args):
    from ..logs.bag_reader import BagOptions

    opt = BagOptions.from_file(args.mapping) if args.mapping else BagOptions()
    offsets = dict(opt.offsets)
    for item in args.offset:
        topic, sep, sec = item.partition("=")
        try:
            offsets[topic] = float(sec)
        except ValueError:
            sep = ""
        if not sep or not topic:
            raise UsageError(f"--offset {item!r}: write TOPIC=SECONDS, e.g. --offset /robot1/odom=-0.02")
    split = lambda s: tuple(x for x in s.split(",") if x) if s else None  # noqa: E731
    return BagOptions(split(args.odom_topics) or opt.odom, split(args.command_topics) or opt.commands,
                      opt.diagnostics, offsets)


def print_table(s: dict) -> None:
    """Print the diagnosis summary ``s`` as a table: the log, the monitor, and one line per window."""
    sp = s["sampling"]
    print(f"{s['log']}: {s['samples']} samples over {s['t_end'] - s['t_start']:.3f} s"
          f" (period {sp['median_period']:.4g} s,"
          f" {sp['min_period']:.4g}-{sp['max_period']:.4g}); monitor {s['monitor']['name']} of scenario "
          f"'{s['monitor']['scenario']}'; {s['switches']} switches; {s['speed']['monitor_time_s']:.2f} s"
          f" ({s['speed']['backend']})")
    if not s["windows"]:
        print("the true pattern is not in the log: identified " + " -> ".join(
            f"{x['pattern']} at {x['t_start']:.3f} s" for x in s["identified"][:20]))
        return
    print(f"{'window':>6} {'true':>5} {'ident.':>6} {'first [s]':>9} {'hold [s]':>9} {'on true':>8}"
          f" {'run hold [s]':>12}")
    fmt = lambda v: "-" if v is None else f"{v:.3f}"  # noqa: E731
    for w in s["windows"]:
        ident = s["bank"][w["identified_law"] - 1] if w["identified_law"] else "-"
        print(f"{w['window']:>6} {w['true_pattern']:>5} {ident:>6} {fmt(w['time_to_true_law']):>9}"
              f" {fmt(w['time_to_hold_true_law']):>9} {100 * w['share_on_true_law']:7.1f}%"
              f" {fmt(w.get('recorded_time_to_hold_true_law')):>12}")


def run(args: argparse.Namespace) -> int:
    """``linkedftc diagnose``: run the monitor offline over a recorded log and write the diagnosis; the exit code."""
    from ..logs.diagnosis import diagnose
    from ..logs.page import write_diagnosis
    from ..logs.reading import read_recording

    sc = _scenario(args)
    out = args.out or Path("diagnoses") / f"{args.log.stem or 'log'}-{time.strftime('%Y%m%d-%H%M%S')}"
    rec = read_recording(args.log, sc.model, [b.label for b in sc.bank], _bag_options(args))
    d = diagnose(rec, sc)
    s = d.summary()
    write_diagnosis(d, out, force=args.force)
    if args.json:
        json.dump(s, sys.stdout, indent=1)
        print()
    else:
        print_table(s)
        print(f"wrote {out}")
    return EXIT_NOT_IDENTIFIED if s["all_identified"] is False else 0
