"""Check the derivation: the paper's printed equations, or any model's model-independent checks.

Without --model, each equation the paper prints is compared with the derivation of the
nominal model: every item is `verified`, `erratum` (the printed form is inconsistent with
the rest of the paper; the detail gives the consistent form and the evidence) or `failed`
(the derivation disagrees and nothing in the paper explains it).

With --model NAME, the model is derived and checked without the paper: M and M1bar
symmetric positive definite, S^T A^T = 0 and the ranks of A and S, the energy balance of
the unforced motion, a second route through Kane's method, the generated CasADi functions
against SymPy, and the redundancy table against numerical ranks.  Exit 0 when nothing
failed, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from ..errors import UsageError
from ._derivation import import_derivation

HELP = "verify the derivation: the paper's printed equations, or --model NAME's model-independent checks"


def setup_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", metavar="NAME", default=None,
                   help="run the model-independent checks of this model (`linkedftc models` lists them) "
                        "instead of the paper check")
    p.add_argument("--json", action="store_true", help="print a JSON list of {id, equation, status, detail}")


def run(args: argparse.Namespace) -> int:
    if args.model is not None:
        return _run_model(args.model, args.json)
    verify = import_derivation("verify")
    records = verify.run_verification()
    if args.json:
        print(json.dumps([r.as_dict() for r in records], indent=2))
    else:
        print(verify.format_table(records))
    return 1 if any(r.status == "failed" for r in records) else 0


def _run_model(name: str, as_json: bool) -> int:
    model = import_derivation("model")
    if name not in model.MODELS:
        raise UsageError(f"unknown model '{name}'; available models: {', '.join(model.MODELS)}")
    derive = import_derivation("derive")
    generic = import_derivation("verify_generic")
    log = None if as_json else (lambda line: print(line, file=sys.stderr, flush=True))
    t0 = time.perf_counter()
    dv = derive.derive(name, check=False, log=log)
    t1 = time.perf_counter()
    records = generic.run_model_checks(dv, log=log)
    t2 = time.perf_counter()
    if as_json:
        print(json.dumps([r.as_dict() for r in records], indent=2))
    else:
        print(generic.format_table(records, title=f"model '{name}': derived in {t1 - t0:.1f} s, "
                                                  f"checked in {t2 - t1:.1f} s"))
    return 1 if any(r.status == "failed" for r in records) else 0
