"""[limits]: per-wheel torque limits |tau_j| <= tau_max,j and how the request of (52) is allocated
within them (issue 10, item 1).  Off when the table is absent: the paper's u = G^+ v, unlimited.

    [limits]
    tau_max = 20.0                 # N m, every wheel; or { "1r" = 20.0, "1l" = 15.0, ... }
    allocation = "exact"           # or "rpi", "clip"

* ``clip``: the minimum-norm u = G^+ v of (52), each torque saturated (the naive baseline);
* ``rpi``: the redistributed pseudo-inverse (Virnig and Bodden 1994; Bodson 2002, "Evaluation of
  optimization methods for control allocation"): the wheels that exceed their limit are held at
  it, and what they no longer give is asked again of the others by the pseudo-inverse of their
  columns, until none exceeds (at most one round per wheel);
* ``exact`` (default): RPI where it meets the request, else the least-squares optimum on the box
  (loop/allocation.py).  docs/choices.md measures both against scipy's lsq_linear.

The residual |G u - v| and the number of wheels at their limit are logged.

Failed wheels always get exactly zero.  Limits that cannot hold the robots at rest against a
stuck motor are refused once the scenario is read (scenarios/physics.py, on loop/holding.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..model.chain import Chain
from .tables import Table, is_number

if TYPE_CHECKING:
    pass

ALLOCATIONS = {"exact": "redistributed pseudo-inverse, least squares on the box beyond the limits",
               "rpi": "redistributed pseudo-inverse", "clip": "saturate the minimum-norm G^+ v"}


@dataclass(frozen=True)
class Limits:
    """[limits]: each wheel's torque limit and how the command is allocated within them."""

    tau_max: tuple[float, ...]  # per wheel, in the chain's wheel order (N m)
    allocation: str

    def to_dict(self, wheels: Sequence[str]) -> dict[str, Any]:
        """The [limits] table as written (one tau_max when all ``wheels`` have the same)."""
        same = len(set(self.tau_max)) == 1
        return {"tau_max": self.tau_max[0] if same else dict(zip(wheels, self.tau_max, strict=True)),
                "allocation": self.allocation}


def read_limits(t: Table, chain: Chain) -> Limits | None:
    """The [limits] table ``t`` (one tau_max or one per wheel of ``chain``, and the allocation); None when absent."""
    if not t.data:
        return None
    wheels = chain.wheels
    value = t.get("tau_max", example="20.0")
    if is_number(value):
        one = t.number("tau_max", gt=0, example=20.0, unit="N m")
        tau_max = (one,) * len(wheels)
    else:
        per = t.child(value, t.name("tau_max"), wheels)
        missing = [w for w in wheels if w not in per.data]
        if missing:
            raise per.fail(missing[0], f"missing; give every wheel a limit ({', '.join(wheels)}) or one number "
                                       "for all, e.g. tau_max = 20.0")
        tau_max = tuple(per.number(w, gt=0, example=20.0, unit="N m") for w in wheels)
    allocation = t.string("allocation", "exact", example='"exact"')
    if allocation not in ALLOCATIONS:
        raise t.fail("allocation", f"unknown; choose one of {', '.join(ALLOCATIONS)}", allocation)
    return Limits(tau_max, allocation)


__all__ = ["Limits", "read_limits", "ALLOCATIONS"]
