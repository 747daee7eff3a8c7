"""Derive the model symbolically, check it and write generated/ (CasADi functions, C, manifest).

With --check, regenerate into a temporary folder and compare with generated/ instead of
writing: exit 1, naming the stale files, when they differ.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..errors import UsageError
from ..generated import generated_root
from ._derivation import import_derivation

HELP = "derive the equations and (re)write generated/"


def setup_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", action="append", metavar="NAME",
                   help="model variant to derive (repeatable; default: all)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="folder to write (default: the checkout's generated/)")
    p.add_argument("--force", action="store_true",
                   help="write into --out even if it holds files that are not generated ones")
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
    t0 = time.perf_counter()
    if args.check:
        problems = emit.stale_files(out, tuple(models))
        if problems:
            print(f"{out} is stale with respect to derivation/:", file=sys.stderr)
            for line in problems:
                print(f"  {line}", file=sys.stderr)
            print(f"run `make generate` (or `linkedftc derive --out {out}`) and commit the result",
                  file=sys.stderr)
            return 1
        print(f"{out} is up to date ({', '.join(models)}; {time.perf_counter() - t0:.1f} s)")
        return 0
    foreign = emit.foreign_files(out)
    if foreign and not args.force:
        raise UsageError(
            f"--out {out} holds files that linkedftc did not generate (e.g. {foreign[0]}); "
            "choose an empty folder or pass --force"
        )
    emit.write_generated(out, tuple(models), log=print)
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0
