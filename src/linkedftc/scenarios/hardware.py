"""[sampling] and [slip]: a digital controller and the no-slip check (issue 10, items 4 and 6).
Both are off when their table is absent: the paper's continuous controller, no check.

    [sampling]
    period = 0.01      # s, T_s: the controller acts every T_s, a whole multiple of dt
    delay = 1          # whole samples of measurement delay (default 0)

    [slip]
    mu = 0.7           # tyre-ground friction coefficient (default 0.7)
    load_share = 1.0   # share of each robot's weight on its driven axle (default 1.0), or
                       # one per robot: { "1" = 0.8, "2" = 0.8 }

The digital controller is loop/digital.py; the check loop/slip.py.  Defaults of [slip]: mu = 0.7
is a rubber tyre on dry concrete at the low end of the usual 0.7-0.9 (a conservative choice: a
lower mu warns earlier); load_share = 1.0 puts all of a robot's weight on its driven axle, the
most friction it can have, so a warning is never an artefact of a guessed castor load (give the
real share where it is known).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..model.chain import Chain
from .tables import Table, is_number

#: [slip] defaults (see the module's docstring).
MU_DEFAULT, LOAD_SHARE_DEFAULT = 0.7, 1.0


@dataclass(frozen=True)
class Sampling:
    """[sampling]: a digital controller sampled every ``period`` with a ``delay`` of whole samples."""

    period: float  # s, T_s
    delay: int     # whole samples

    def steps(self, dt: float) -> int:
        """T_s / dt, the steps dt per sample."""
        return round(self.period / dt)

    def to_dict(self) -> dict[str, Any]:
        """The [sampling] table as written."""
        return {"period": self.period, "delay": self.delay}


@dataclass(frozen=True)
class Slip:
    """[slip]: the no-slip check, with friction coefficient ``mu`` and each robot's share of the load."""

    mu: float
    load_share: tuple[float, ...]  # per robot, robot 1 first

    def to_dict(self) -> dict[str, Any]:
        """The [slip] table as written (one load share when all robots have the same)."""
        same = len(set(self.load_share)) == 1
        share = self.load_share[0] if same else {str(i + 1): s for i, s in enumerate(self.load_share)}
        return {"mu": self.mu, "load_share": share}


def read_sampling(t: Table, dt: float) -> Sampling | None:
    """The [sampling] table ``t`` (its period a whole multiple of ``dt``); None when the scenario has none."""
    if not t.data:
        return None
    period = t.number("period", gt=0, example=0.01, unit="s")
    steps = max(1, round(period / dt))
    if abs(period - steps * dt) > 1e-9 * period or period < dt * (1 - 1e-9):
        raise t.fail("period", f"not a whole multiple of dt = {dt!r} s; e.g. period = {steps * dt:g}", period)
    delay = t.integer("delay", 0, ge=0, example=1)
    return Sampling(period, delay)


def read_slip(t: Table, chain: Chain) -> Slip | None:
    """The [slip] table ``t`` (mu, and a load share per robot of ``chain``); None when the scenario has none."""
    if not t.data:
        return None
    mu = t.number("mu", MU_DEFAULT, gt=0, example=MU_DEFAULT)
    robots = [str(i + 1) for i in range(len(chain.robot_parameters))]
    value = t.get("load_share", LOAD_SHARE_DEFAULT)
    if is_number(value):
        shares = (_share(t, "load_share"),) * len(robots)
    else:
        per = t.child(value, t.name("load_share"), robots)
        shares = tuple(_share(per, r, LOAD_SHARE_DEFAULT) for r in robots)
    return Slip(mu, shares)


def _share(t: Table, key: str, default: float = LOAD_SHARE_DEFAULT) -> float:
    share = t.number(key, default, gt=0, example=LOAD_SHARE_DEFAULT)
    if share > 1:
        raise t.fail(key, "a share of the robot's weight: must be in (0, 1]; e.g. 0.8", share)
    return share


__all__ = ["Sampling", "Slip", "read_sampling", "read_slip", "MU_DEFAULT", "LOAD_SHARE_DEFAULT"]
