"""Derive the model symbolically, check it and write generated/ (CasADi functions, C, manifest).

With --check, regenerate into a temporary folder and compare with generated/ instead of
writing: exit 1, naming the stale files, when they differ.  The default folder is the one
the runtime reads: $LINKEDFTC_GENERATED, else the checkout's generated/; an installed
linkedftc's own copy is never rewritten (pass --out DIR, then LINKEDFTC_GENERATED=DIR).
Only files linkedftc wrote are ever replaced or removed, and only inside the folder.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..errors import UsageError
from ..model.generated import CHECKOUT_FOLDER, generated_root, is_installed_copy
from ._derivation import import_derivation

HELP = "derive the equations and (re)write generated/"


def setup_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", action="append", metavar="NAME",
                   help="model to derive (repeatable; default: all; `linkedftc models` lists them)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="folder to write (default: $LINKEDFTC_GENERATED, else the checkout's generated/)")
    p.add_argument("--force", action="store_true",
                   help="write into --out even if it holds other files (they are kept)")
    p.add_argument("--timings", action="store_true",
                   help="print the seconds each derivation step and the emission of each model take")
    p.add_argument("--check", action="store_true",
                   help="do not write: fail if --out is stale with respect to the derivation")


def run(args: argparse.Namespace) -> int:
    emit = import_derivation("emit")
    known = list(emit.mdl.MODELS)
    models = args.model or known
    unknown = [m for m in models if m not in known]
    if unknown:
        raise UsageError(f"unknown model '{unknown[0]}'; available models: {', '.join(known)}")
    out = (args.out or generated_root()).resolve()
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file, not a folder; choose a folder")
    if not args.check and is_installed_copy(out):
        raise UsageError(
            f"{out} is the generated folder inside the installed linkedftc and is not rewritten; "
            "pass --out DIR, then run with LINKEDFTC_GENERATED=DIR to use the files written there"
        )
    t0 = time.perf_counter()
    if args.check:
        problems = emit.stale_files(out, tuple(models))
        if problems:
            print(f"{out} is stale with respect to the derivation:", file=sys.stderr)
            for line in problems:
                print(f"  {line}", file=sys.stderr)
            in_checkout = out == CHECKOUT_FOLDER.resolve()
            fix = "run `make generate` and commit the result" if in_checkout else f"run `linkedftc derive --out {out}`"
            print(fix, file=sys.stderr)
            return 1
        print(f"{out} is up to date ({', '.join(models)}; {time.perf_counter() - t0:.1f} s)")
        return 0
    output = import_derivation("output")
    derive = import_derivation("derive")
    try:
        emit.write_generated(out, tuple(models), log=print, force=args.force, timings=args.timings)
    except output.OutputError as exc:
        raise UsageError(str(exc)) from None
    except (derive.DescriptionError, derive.DerivationError) as exc:
        raise UsageError(f"{exc}; nothing was written (fix the description in derivation/model.py)") from None
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0
