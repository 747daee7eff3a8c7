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

Failed wheels always get exactly zero.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import UsageError
from ..model.chain import Chain
from ..model.generated import load_model
from .faults import stuck_torques, true_gains
from .tables import Table, is_number

if TYPE_CHECKING:
    from .sections import Failure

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


def holding_torque(Bbar: np.ndarray, sigma_true: np.ndarray, tau_stuck: np.ndarray) -> float:
    """The smallest limit max_j |tau_j| with which the working wheels cancel the stuck torques at
    rest: Bbar (sigma_true tau + tau_stuck) = 0 (at rest the reduced dynamics (17) ask nothing
    else); inf when no torque of the working wheels can (a linear programme)."""
    from scipy.optimize import linprog

    working = np.flatnonzero(sigma_true > 0)
    A = Bbar[:, working] * sigma_true[working]
    b = -Bbar @ tau_stuck
    n = len(working)
    if n == 0:
        return 0.0 if np.allclose(b, 0) else float("inf")
    # minimise t subject to A tau = b, -t <= tau_j <= t; the variables are (tau, t)
    c = np.r_[np.zeros(n), 1.0]
    A_ub = np.block([[np.eye(n), -np.ones((n, 1))], [-np.eye(n), -np.ones((n, 1))]])
    res = linprog(c, A_ub=A_ub, b_ub=np.zeros(2 * n), A_eq=np.c_[A, np.zeros(len(b))], b_eq=b,
                  bounds=[(None, None)] * n + [(0, None)], method="highs")
    return float(res.x[-1]) if res.status == 0 else float("inf")


def check_holdable(origin: str, limits: Limits | None, failures: Sequence[Failure], model: str,
                   parameters: Sequence[float], q0: Sequence[float]) -> None:
    """Refuse limits with which the working wheels of a window cannot hold the robots at rest
    against its stuck motors (at the initial configuration q0)."""
    if limits is None or not any(f.stuck for f in failures):
        return
    chain = load_model(model).chain
    Bbar = np.array(load_model(model)["Bbar"](q0, parameters))
    for i, f in enumerate(failures):
        if not f.stuck:
            continue
        sigma = np.array(true_gains(f.pattern, f.effectiveness, chain.wheels))
        need = holding_torque(Bbar, sigma, np.array(stuck_torques(f.stuck, chain.wheels)))
        if need > min(limits.tau_max) * (1 + 1e-9):
            fix = ("no torque of its working wheels can" if need == float("inf")
                   else f"they need tau_max >= {need:.3g} N m to")
            raise UsageError(f"{origin}: [limits] tau_max = {min(limits.tau_max):g}: in [[failures]][{i}] the stuck "
                             f"motors ({', '.join(f'{w} at {v:g} N m' for w, v in f.stuck)}) push the robots and {fix} "
                             "hold them at rest; raise tau_max or lower the stuck torque")


__all__ = ["Limits", "read_limits", "check_holdable", "holding_torque", "ALLOCATIONS"]
