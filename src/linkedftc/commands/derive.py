"""Derive the model symbolically, check it and write generated/ (CasADi functions, C, manifest).

With --check, regenerate into a temporary folder and compare with generated/ instead of
writing: exit 1, naming the stale files, when they differ.  The default folder is the one
the runtime reads: $LINKEDFTC_GENERATED, else the checkout's generated/; an installed
linkedftc's own copy is never rewritten (pass --out DIR, then LINKEDFTC_GENERATED=DIR).
Only files linkedftc wrote are ever replaced or removed, and only inside the folder.

The models are the shipped descriptions (derivation/models/*.toml, by name with --model), a
user's description file (--description FILE) or a uniform chain of N of the paper's robots
(--chain N, no file); a mistake in a description is one line naming the file and the field.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..errors import UsageError
from ..model.generated import CHECKOUT_FOLDER, generated_root, is_installed_copy
from ..scenarios.tables import suggest
from ._derivation import import_derivation

HELP = "derive the equations and (re)write generated/"


def setup_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``linkedftc derive``."""
    p.add_argument("--model", action="append", metavar="NAME",
                   help="shipped model to derive (repeatable; default: all, unless --description or --chain "
                        "is given; `linkedftc models` lists them)")
    p.add_argument("--description", action="append", metavar="FILE", type=Path,
                   help="derive the model a TOML description FILE describes (repeatable; the format: README, "
                        "'add your own model'); it is written to DIR/NAME, NAME = its name or the file's stem")
    p.add_argument("--chain", action="append", metavar="N",
                   help="derive a uniform chain of N of the paper's robots, no file needed (repeatable; the "
                        "model chain-N; N from 1 to 10)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="folder to write (default: $LINKEDFTC_GENERATED, else the checkout's generated/)")
    p.add_argument("--force", action="store_true",
                   help="write into --out even if it holds other files (they are kept)")
    p.add_argument("--timings", action="store_true",
                   help="print the seconds each derivation step and the emission of each model take")
    p.add_argument("--check", action="store_true",
                   help="do not write: fail if --out is stale with respect to the derivation")


def chain_length(text: str, desc) -> int:
    """N of ``--chain N``: an integer 1..MAX_ROBOTS (one line naming the problem otherwise)."""
    try:
        n = int(text)
    except ValueError:
        raise UsageError(f"--chain {text!r}: must be a whole number of robots, e.g. --chain 3") from None
    if n < 1:
        raise UsageError(f"--chain {n}: a chain needs at least one robot; e.g. --chain 3")
    if n > desc.MAX_ROBOTS:
        raise UsageError(f"--chain {n}: {desc.TOO_LONG}")
    return n


def selected_models(args: argparse.Namespace, mdl) -> list[str]:
    """The names to derive: --model names, then the models of --description files and --chain N
    (registered with the derivation); all shipped models when none is given.  A shipped model whose
    file is refused fails with its one line when named, and is left out (with a line) of "all"."""
    desc = import_derivation("description.reader")
    known = list(mdl.MODELS) + sorted(mdl.BROKEN)
    models = []
    for name in args.model or []:
        if name in mdl.BROKEN:
            raise UsageError(mdl.BROKEN[name])
        if name not in mdl.MODELS:
            raise UsageError(f"unknown model '{name}'{suggest(name, known)}; available models: {', '.join(known)}"
                             "; or derive your own with --description FILE")
        models.append(name)
    extra = [(desc.load_description(path), str(path)) for path in args.description or []]
    extra += [(mdl.uniform_chain(n), f"--chain {n}") for n in (chain_length(c, desc) for c in args.chain or [])]
    for model, source in extra:
        models.append(mdl.register(model, source).name)
    if not (args.model or args.description or args.chain):
        for line in mdl.BROKEN.values():
            print(f"linkedftc derive: skipped: {line}", file=sys.stderr)
        models = [m for m in mdl.MODELS if m in mdl.shipped_files()]
    return list(dict.fromkeys(models))


def run(args: argparse.Namespace) -> int:
    """``linkedftc derive``: derive the models and write generated/ (``--check``: only say what is stale); the exit
    code."""
    emit = import_derivation("emission.emit")
    models = selected_models(args, emit.mdl)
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
    output = import_derivation("emission.output")
    derive = import_derivation("derive")
    # Each derivation is also kept for `linkedftc verify --model` (derivation_cache).
    cache = import_derivation("emission.derivation_cache")
    cache.keep_derivations(notice=lambda s: print(s, file=sys.stderr), timing=print if args.timings else None)
    try:
        emit.write_generated(out, tuple(models), log=print, force=args.force, timings=args.timings)
    except output.OutputError as exc:
        raise UsageError(str(exc)) from None
    except (derive.DescriptionError, derive.DerivationError) as exc:
        where = ", ".join(dict.fromkeys(emit.mdl.source_of(m) for m in models))
        raise UsageError(f"{exc}; nothing was written (fix the description: {where})") from None
    print(f"done in {time.perf_counter() - t0:.1f} s")
    if emit.mdl.BROKEN and not (args.model or args.description or args.chain):
        print(f"linkedftc derive: error: {len(emit.mdl.BROKEN)} shipped model description(s) refused "
              f"({', '.join(emit.mdl.BROKEN)}), see above; the others were written", file=sys.stderr)
        return 2
    return 0
