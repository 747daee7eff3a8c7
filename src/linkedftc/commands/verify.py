"""Check each equation the paper prints against the derivation.

Every item is `verified`, `erratum` (the printed form is inconsistent with the rest of the
paper; the detail gives the consistent form and the evidence) or `failed` (the derivation
disagrees and nothing in the paper explains it). Exit 0 when nothing failed.
"""

from __future__ import annotations

import argparse
import json

from ._derivation import import_derivation

HELP = "verify the paper's printed equations against the derivation"


def setup_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print a JSON list of {id, equation, status, detail}")


def run(args: argparse.Namespace) -> int:
    verify = import_derivation("verify")
    records = verify.run_verification()
    if args.json:
        print(json.dumps([r.as_dict() for r in records], indent=2))
    else:
        print(verify.format_table(records))
    return 1 if any(r.status == "failed" for r in records) else 0
