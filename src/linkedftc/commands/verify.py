"""Check the derivation: the paper's printed equations, or any model's model-independent checks.

Without --model, each equation the paper prints is compared with the derivation of the
nominal model: every item is `verified`, `erratum` (the printed form is inconsistent with
the rest of the paper; the detail gives the consistent form and the evidence) or `failed`
(the derivation disagrees and nothing in the paper explains it).

With --model NAME, the model is checked without the paper: M and M1bar
symmetric positive definite, S^T A^T = 0 and the ranks of A and S, the energy balance of
the unforced motion, a second route through Kane's method, the generated CasADi functions
against SymPy, and the redundancy table against numerical ranks.  Exit 0 when nothing
failed, 1 otherwise.  The derivation checked is the one `linkedftc derive` cached for
exactly this description and derivation code (derivation/emission/derivation_cache.py: keyed
by both and the SymPy and CasADi versions); without one the model is derived once, saying
so, and cached; --rederive derives it again whatever the cache holds.
against SymPy, and the redundancy table against numerical ranks.  A chain of the structured
route (5 or more robots) has no closed forms: the same checks run numerically on its SX graphs,
with the projection of Lagrange's M and E as the second route against the virtual power of the
bodies, Kane's method up to six robots, the generated files against the graphs derived now and
the redundancy rule against numerical ranks (derivation/checks/chain/structured_verify.py).  Exit 0
when nothing failed, 1 otherwise.

--html FILE and --markdown FILE also write the verification, rendered: every item with the
printed and the derived form typeset (presentation MathML in one self-contained HTML file;
LaTeX for a Markdown page), its status and, for an erratum, what is consistent instead and
why; with --model, the model's M, E, B, A, S, reduced dynamics and redundancy table as well.
An existing FILE is replaced only with --force; the file appears whole or not at all.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from ..errors import UsageError
from ..scenarios.tables import suggest
from ._derivation import import_derivation

HELP = "verify the derivation: the paper's printed equations, or --model NAME's model-independent checks"


def setup_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``linkedftc verify``."""
    p.add_argument("--model", metavar="NAME", default=None,
                   help="run the model-independent checks of this model (`linkedftc models` lists them) "
                        "instead of the paper check")
    p.add_argument("--description", metavar="FILE", type=Path, default=None,
                   help="run the model-independent checks of the model a TOML description FILE describes")
    p.add_argument("--rederive", action="store_true",
                   help="with --model / --description: derive the model again instead of checking its cached "
                        "derivation (the new derivation replaces the cached one)")
    p.add_argument("--json", action="store_true", help="print a JSON list of {id, equation, status, detail}")
    p.add_argument("--html", metavar="FILE", type=Path, default=None,
                   help="also write the verification rendered as one self-contained HTML file (MathML)")
    p.add_argument("--markdown", metavar="FILE", type=Path, default=None,
                   help="also write it as a Markdown page (LaTeX in $$ blocks, as GitHub renders it)")
    p.add_argument("--force", action="store_true", help="replace an existing --html / --markdown FILE")


def _outputs(args: argparse.Namespace) -> dict[str, Path]:
    """The files to write, {format: path}, refused before any work if they cannot be written."""
    out = {fmt: path for fmt, path in (("html", args.html), ("markdown", args.markdown)) if path is not None}
    if args.force and not out:
        raise UsageError("--force replaces an --html or --markdown FILE; give one of them, or drop --force")
    if len(out) == 2 and out["html"].resolve() == out["markdown"].resolve():
        raise UsageError(f"--html and --markdown name the same file {out['html']}; give two different files")
    for fmt, path in out.items():
        if path.is_dir():
            raise UsageError(f"--{fmt} {path} is a folder; give a file name, e.g. {path / f'verification.{_EXT[fmt]}'}")
        if not path.parent.is_dir():
            raise UsageError(f"--{fmt} {path}: the folder {path.parent} does not exist; create it first")
        if path.exists() and not args.force:
            raise UsageError(f"--{fmt} {path} exists; add --force to replace it, or choose another file")
        if not os.access(path.parent, os.W_OK | os.X_OK):
            raise UsageError(f"--{fmt} {path}: the folder {path.parent} is not writable; choose another folder")
    return out


_EXT = {"html": "html", "markdown": "md"}


def _write(outputs: dict[str, Path], doc, force: bool) -> None:
    render = import_derivation("rendering.verification")
    for fmt, path in outputs.items():
        try:
            render.write(doc, path, fmt, force=force)
        except FileExistsError:
            raise UsageError(f"--{fmt} {path} appeared while verifying; add --force to replace it") from None
        print(f"wrote {path}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    """``linkedftc verify``: check the paper's equations (or any model's) and print or write the report; the exit
    code."""
    if args.model is not None and args.description is not None:
        raise UsageError("give --model NAME or --description FILE, not both")
    outputs = _outputs(args)
    if args.description is not None:
        mdl = import_derivation("description.model")
        model = mdl.register(import_derivation("description.reader").load_description(args.description),
                             str(args.description))
        return _run_model(model.name, args.json, outputs, args.force, args.rederive)
    if args.model is not None:
        return _run_model(args.model, args.json, outputs, args.force, args.rederive)
    if args.rederive:
        raise UsageError("--rederive applies to --model NAME or --description FILE (the paper check always derives); "
                         "add one of them, or drop --rederive")
    verify = import_derivation("checks.paper.verify")
    if outputs:
        sections = verify.run_sections()
        records = [r for _, recs in sections for r in recs]
    else:
        records = verify.run_verification()
    if args.json:
        print(json.dumps([r.as_dict() for r in records], indent=2))
    else:
        print(verify.format_table(records))
    if outputs:
        _write(outputs, import_derivation("rendering.verification").paper_report(sections), args.force)
    return 1 if any(r.status == "failed" for r in records) else 0


def _run_model(name: str, as_json: bool, outputs: dict[str, Path] | None = None, force: bool = False,
               rederive: bool = False) -> int:
    model = import_derivation("description.model")
    if name in model.BROKEN:
        raise UsageError(model.BROKEN[name])
    if name not in model.MODELS:
        known = [*model.MODELS, *sorted(model.BROKEN)]
        raise UsageError(f"unknown model '{name}'{suggest(name, known)}; available models: {', '.join(known)}; "
                         "or check your own with --description FILE")
    derive = import_derivation("derive")
    generic = import_derivation("checks.chain.verify")
    cache = import_derivation("emission.derivation_cache")
    log = None if as_json else (lambda line: print(line, file=sys.stderr, flush=True))
    notice = lambda line: print(line, file=sys.stderr, flush=True)  # noqa: E731
    try:
        got = cache.obtain(model.MODELS[name], lambda: _derive_once(derive, name, rederive, notice, log),
                           log=notice, fresh=rederive)
    except (derive.DescriptionError, derive.DerivationError) as exc:
        raise UsageError(f"{exc}; fix the description: {model.source_of(name)}") from None
    dv = got.derived
    t1 = time.perf_counter()
    if dv.route == "structured":  # numeric checks on the SX graphs (checks/chain/structured_verify.py)
        records = import_derivation("checks.chain.structured_verify").run_structured_checks(dv, log=log)
    else:
        records = generic.run_model_checks(dv, log=log)
    t2 = time.perf_counter()
    title = f"model '{name}': {_provenance(got)}, checked in {t2 - t1:.1f} s"
    if as_json:
        notice(f"linkedftc verify: {title}")  # which derivation was checked: stdout stays the JSON list
        print(json.dumps([r.as_dict() for r in records], indent=2))
    else:
        print(generic.format_table(records, title=title))
    if outputs:
        _write(outputs, import_derivation("rendering.verification").model_report(dv, records), force)
    return 1 if any(r.status == "failed" for r in records) else 0


def _derive_once(derive, name: str, rederive: bool, notice, log):
    """The model's derivation, computed now (the cache had none, or --rederive), saying so."""
    why = "--rederive" if rederive else "no cached derivation of this description and derivation code"
    notice(f"linkedftc verify: deriving model '{name}' ({why}); it is cached for the next verify")
    return derive.derive(name, check=False, log=log)


def _provenance(got) -> str:
    """Where the checked derivation came from, for the table's title."""
    if got.cached:
        when = time.strftime("%Y-%m-%d %H:%M", time.localtime(got.entry.written))
        by = "derive" if got.entry.checked else "verify"
        return (f"cached derivation loaded in {got.seconds:.1f} s (derived in {got.entry.seconds:.1f} s by `linkedftc "
                f"{by}` at {when}; {got.path.name})")
    kept = f"cached as {got.path.name}" if got.path is not None else "not cached"
    return f"derived in {got.seconds:.1f} s ({kept})"
