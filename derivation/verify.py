"""Compare each equation the paper prints (derivation.paper) with what the derivation gives.

A record is ``verified`` (the printed item equals the derived one), ``erratum`` (the printed
item is inconsistent with the rest of the paper; ``detail`` names the consistent form and
the evidence) or ``failed`` (the derivation disagrees and nothing in the paper explains it).
Every status comes from a comparison made here: symbolically (``is_zero`` of the
difference) where SymPy manages it, else at random points with NumPy; ``detail`` says which.
"""
from __future__ import annotations

import textwrap

from .derive import Derived, derive
from .verify_checks import STATUSES, Record, _Checker  # noqa: F401 - Record is public
from .verify_control import _appendix_c, _lyapunov, _tracking, _z_coordinates
from .verify_model import _dynamics, _kinematics, _redundancy
from .verify_simulation import _simulation

# --- entry points ---------------------------------------------------------------------------------
SECTIONS = (_kinematics, _dynamics, _redundancy, _tracking, _z_coordinates, _appendix_c, _lyapunov,
            _simulation)


def run_verification(dv: Derived | None = None) -> list[Record]:
    """Every comparison, in the order of the paper."""
    checker = _Checker(derive("nominal") if dv is None else dv)
    return [rec for section in SECTIONS for rec in section(checker)]


def format_table(records: list[Record]) -> str:
    """An aligned table (id, status, equation; detail wrapped below) and a summary line."""
    wid = max((len(r.id) for r in records), default=2)
    lines = [f"{'id':<{wid}}  {'status':<8}  equation", "-" * (wid + 60)]
    for r in records:
        lines.append(f"{r.id:<{wid}}  {r.status:<8}  {r.equation}")
        if r.status != "verified":
            lines += textwrap.wrap(r.detail, 108, initial_indent=" " * (wid + 12),
                                   subsequent_indent=" " * (wid + 12))
    lines.append("-" * (wid + 60))
    lines.append(summary_line(records))
    return "\n".join(lines)


def summary_line(records: list[Record]) -> str:
    """'N items: a verified, b erratum, c failed'."""
    counts = {s: sum(r.status == s for r in records) for s in STATUSES}
    return f"{len(records)} items: " + ", ".join(f"{counts[s]} {s}" for s in STATUSES)
