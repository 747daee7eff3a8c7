"""Compare each equation the paper prints (derivation.checks.paper.equations) with what the derivation gives.

A record is ``verified`` (the printed item equals the derived one), ``erratum`` (the printed
item is inconsistent with the rest of the paper; ``detail`` names the consistent form and
the evidence) or ``failed`` (the derivation disagrees and nothing in the paper explains it).
Every status comes from a comparison made here: symbolically (``is_zero`` of the
difference) where SymPy manages it, else at random points with NumPy; ``detail`` says which.
"""
from __future__ import annotations

import textwrap

from ...derive import Derived, derive
from ..records import STATUSES, Record, _Checker  # noqa: F401 - Record is public
from .control import _appendix_c, _lyapunov, _tracking, _z_coordinates
from .model import _dynamics, _kinematics, _redundancy
from .simulation import _simulation

# --- entry points ---------------------------------------------------------------------------------
SECTIONS = (_kinematics, _dynamics, _redundancy, _tracking, _z_coordinates, _appendix_c, _lyapunov,
            _simulation)
#: The part of the paper each of SECTIONS checks, for the rendered report (verify_render).
SECTION_TITLES = (
    "2.1-2.2 Kinematic model and system constraints (1)-(14)",
    "2.3 Dynamic model (15)-(18)",
    "2.5 Actuation redundancy: Remark 1 and (21)",
    "2.6 and 3.1.1 Reference and tracking errors (22)-(30), Appendix A",
    "3.1.1 The z coordinates (31)-(39), Appendix B",
    "3.1.1 Appendix C and the virtual control law (40)-(46)",
    "3.1.2 and 3.2 Lyapunov functions (47)-(49), (51)-(55)",
    "4.1 Simulation conditions",
)


def run_sections(dv: Derived | None = None) -> list[tuple[str, list[Record]]]:
    """Every comparison, in the order of the paper, grouped by SECTION_TITLES."""
    checker = _Checker(derive("nominal") if dv is None else dv)
    return [(title, list(section(checker))) for title, section in zip(SECTION_TITLES, SECTIONS, strict=True)]


def run_verification(dv: Derived | None = None) -> list[Record]:
    """Every comparison, in the order of the paper."""
    return [rec for _, records in run_sections(dv) for rec in records]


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
