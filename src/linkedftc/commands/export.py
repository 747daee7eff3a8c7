"""Export a scenario's controller as embeddable C, or its plant or controller as an FMU.

``linkedftc export controller SCENARIO --out DIR`` writes a standalone C99 library of the
sampled multiple-model controller exactly as the scenario configures it (header, sources, a
Makefile building a static library and an example program with -std=c99 -Wall -Wextra -Werror
-pedantic, signals.json); ``--check`` then builds it with every C compiler found (gcc, clang)
and runs it in the loop against the exported plant, comparing with ``linkedftc simulate``.

``linkedftc export fmu SCENARIO --part plant|controller --out FILE.fmu`` writes an FMI 2.0
co-simulation unit with its C sources and a Linux x86-64 binary.

``linkedftc export bag RUN_DIR [--out BAG]`` writes a run folder of ``linkedftc simulate`` as a
ROS 2 bag (rosbag2, MCAP storage; default RUN_DIR/bag); topics, message types and frames are
listed in the README ("ROS 2 bags and offline diagnosis").  A run that did not log the commanded
torques (``simulate --bag`` or ``--set logging.commanded=true`` do) gives a bag without the
/robotN/joint_commands topics, which ``linkedftc diagnose`` then refuses.  Needs the ``ros``
extra (rosbags).

A folder is written whole or not at all, and replaced (--force) only when linkedftc wrote it;
a scenario the export cannot represent is refused with the reason (exit 2).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import UsageError
from ..loop.monitors import MONITORS
from ..scenarios.overrides import parse_override
from ..scenarios.scenario import load_scenario

if TYPE_CHECKING:
    from ..scenarios.scenario import Scenario

HELP = "export the controller as C99, or the plant or controller as an FMI 2.0 FMU"


def setup_arguments(p: argparse.ArgumentParser) -> None:
    """The subcommands and arguments of ``linkedftc export`` (controller, fmu, bag)."""
    sub = p.add_subparsers(dest="what", metavar="WHAT", required=True)
    c = sub.add_parser("controller", help="the sampled controller as a C99 library (a folder)",
                       description="the sampled controller as a C99 library: header, sources, Makefile, example")
    c.add_argument("scenario", metavar="NAME|FILE.toml", help="shipped scenario or a file")
    c.add_argument("--out", type=Path, required=True, metavar="DIR", help="the folder to write")
    c.add_argument("--check", action="store_true",
                   help="build with gcc and clang (those found) and run it in the loop against the plant: "
                        "the differences from `linkedftc simulate` of the scenario")
    f = sub.add_parser("fmu", help="the plant or the controller as an FMI 2.0 co-simulation FMU",
                       description="an FMI 2.0 co-simulation FMU with C sources and a Linux x86-64 binary")
    f.add_argument("scenario", metavar="NAME|FILE.toml", help="shipped scenario or a file")
    f.add_argument("--part", choices=("plant", "controller"), required=True, help="which part")
    f.add_argument("--out", type=Path, required=True, metavar="FILE.fmu", help="the FMU to write")
    for q in (c, f):
        q.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override any scenario key, e.g. --set gains.k1=2 (repeatable)")
        q.add_argument("--force", action="store_true", help="replace the output if linkedftc wrote it")
    b = sub.add_parser("bag", help="a run folder as a ROS 2 bag (MCAP; needs linkedftc[ros])",
                       description="a run folder of `linkedftc simulate` as a ROS 2 bag (rosbag2, MCAP storage)")
    b.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a folder that `linkedftc simulate` wrote")
    b.add_argument("--out", type=Path, metavar="BAG", help="the bag folder to write (default RUN_DIR/bag)")
    b.add_argument("--force", action="store_true", help="replace BAG if linkedftc wrote it")


#: The scenario's tables (and top-level keys) each exported part is made of; a --set of another one
#: has no effect on it -> why, said in one notice.
PART_USES = {
    "controller": frozenset({"name", "description", "model", "dt", "allow_noncompensable", "allow_tight_turns",
                             "bank", "parameters", "reference", "controller", "gains", "switching", "monitor",
                             "limits", "sampling", "initial", "noise"}),
    "plant": frozenset({"name", "description", "model", "dt", "duration", "parameters", "plant", "initial",
                        "failures", "allow_tight_turns"}),
}
#: What --check adds to the controller's: the run in the loop it compares with `linkedftc simulate`.
CHECK_USES = frozenset({"duration", "failures", "noise", "logging", "plant"})
#: Why a table is in no exported part, or in the other one.
NOT_EXPORTED = {
    "verdict": "the verdict judges a simulated run; `linkedftc simulate` uses it",
    "slip": "the no-slip check is the simulation's",
    "logging": "an export logs nothing; the caller samples the outputs",
    "noise": "no sensor noise is exported: add yours between the plant and the controller",
    "duration": "the caller steps it as long as it wants",
    "failures": "the fault schedule is the plant's (`export fmu --part plant`)",
    "plant": "the simulated plant's values are the plant's (`export fmu --part plant`); the controller keeps "
             "[parameters]",
}


def _table(key: str) -> str:
    return key.split(".", 1)[0].split("[", 1)[0]


def unused_override(part: str, key: str, sc: Scenario, check: bool = False) -> str | None:
    """Why an override of ``key`` has no effect on the exported ``part`` (``"controller"`` or
    ``"plant"``) of scenario ``sc``, or None when the part uses it (``check``: controller --check)."""
    table = _table(key)
    uses = PART_USES[part] | (CHECK_USES if check else frozenset())
    if table not in uses:
        return NOT_EXPORTED.get(table, "that is the controller's: `export fmu --part controller` or "
                                       "`export controller`" if part == "plant" else "")
    name = key.partition(".")[2]
    if part == "plant" and table == "parameters" and name in (plant := dict(sc.plant)):
        return f"the scenario's [plant] gives the simulated plant {name} = {plant[name]:g}: set plant.{name}"
    memory = MONITORS[sc.monitor.name].start is not None  # a monitor whose states start at the noise's level
    if table == "noise" and not check and (key == "noise.seed" or not memory):
        return NOT_EXPORTED["noise"] + (f" (the {sc.monitor.name} monitor's start takes the noise std, not the seed)"
                                        if memory else "")
    return None


def _scenario(args, part: str):
    """The scenario with the --set overrides (applied as `linkedftc simulate` applies them), after one
    notice per override the exported part does not use and per value a changed model does not carry."""
    overrides = dict(parse_override(item) for item in args.set)
    sc = load_scenario(args.scenario, overrides, source="--set")
    command = f"linkedftc export {args.what}"
    for notice in sc.change_notices:  # e.g. a new model: the old one's [parameters] do not carry
        print(f"{command}: notice: {notice}", file=sys.stderr)
    for item in args.set:
        key = parse_override(item)[0]
        if (why := unused_override(part, key, sc, check=getattr(args, "check", False))) is not None:
            print(f"{command}: notice: --set {item.strip()}: no effect on the exported {part}"
                  + (f" ({why})" if why else ""), file=sys.stderr)
    return sc


def _refuse_if_not_exportable(sc: Scenario) -> None:
    from ..export.controller import export_problem

    if (why := export_problem(sc)) is not None:
        raise UsageError(f"scenario '{sc.name}' cannot be exported: {why}")


def _note_continuous(sc: Scenario, command: str) -> None:
    if sc.sampling is None:
        print(f"linkedftc export {command}: note: scenario '{sc.name}' has a continuous controller, exported as "
              f"digital with T_s = dt = {sc.dt:g} s; it is what `linkedftc simulate {sc.name} --set "
              f"sampling.period={sc.dt:g}` runs (the continuous loop feeds its filters the plant's RK4 stages, "
              "which no controller apart from the plant sees)", file=sys.stderr)


def run_controller(args) -> int:
    """``linkedftc export controller``: the sampled controller as a C99 library (``--check``: built and run in the
    loop); the exit code."""
    from ..export import sil
    from ..export.controller_c import write_controller
    from ..outputs.run_folder import RunFolder

    sc = _scenario(args, "controller")
    _refuse_if_not_exportable(sc)
    if args.check and not sil.compilers():
        raise UsageError("--check needs gcc or clang on PATH; install one, or export without --check")
    with RunFolder(args.out, force=args.force, kind="export controller") as folder:
        files = write_controller(sc, folder.path)
    print(f"wrote {len(files)} files to {args.out} (make: liblinkedftc_controller.a and example)")
    _note_continuous(sc, "controller")
    if not args.check:
        return 0
    from ..runs.simulation import simulate

    # A continuous scenario's export is its digital twin at T_s = dt (see _note_continuous).
    twin = sc if sc.sampling else sc.with_overrides({"sampling.period": sc.dt})
    result = simulate(twin, progress=False)
    worst_all = 0.0
    for cc in sil.compilers():
        with tempfile.TemporaryDirectory(prefix="linkedftc-sil-") as tmp:
            program = sil.build(sc, Path(tmp), cc)
            cmp = sil.compare(sil.run(sc, program), result)
        name, worst = cmp.worst
        worst_all = max(worst_all, worst)
        verdict = "identical in every column" if worst == 0 else f"largest difference {worst:.3g} ({name})"
        print(f"{cc}: built with {' '.join(sil.STRICT)}; in the loop against the plant over {cmp.rows} logged rows, "
              f"against `linkedftc simulate`: {verdict}")
    return 0 if worst_all == 0.0 else 1


def run_fmu(args) -> int:
    """``linkedftc export fmu``: the plant or the controller as an FMI 2.0 co-simulation FMU; the exit code."""
    from ..export.fmu import write_fmu

    sc = _scenario(args, args.part)
    _refuse_if_not_exportable(sc)
    from ..export.fmu import binary_platform

    write_fmu(sc, args.part, args.out, force=args.force)
    where = binary_platform()
    print(f"wrote {args.out} (FMI 2.0 co-simulation, {args.part} of scenario '{sc.name}'; C sources and "
          + (f"a {where} binary)" if where else "no binary: this is not Linux x86-64, build the sources there)"))
    if args.part == "controller":
        _note_continuous(sc, "fmu")
    return 0


def run_bag(args) -> int:
    """``linkedftc export bag``: a run folder as a ROS 2 bag (MCAP); the exit code."""
    from ..logs.bag_writer import export_bag, rosbags_modules

    rosbags_modules()
    print(f"wrote {export_bag(args.run_dir, args.out, force=args.force)}")
    return 0


def run(args: argparse.Namespace) -> int:
    """``linkedftc export WHAT``: the exporter of ``args.what``; the exit code."""
    return {"controller": run_controller, "fmu": run_fmu, "bag": run_bag}[args.what](args)
