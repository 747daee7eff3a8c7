"""A physical parameter: the single declaration the derivation, the manifest and the runtime read.

Units: lengths in m, masses in kg, inertias in kg m^2, viscous wheel friction in N m s/rad.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import sympy as sp

Bound = Literal["positive", "nonnegative", "real"]
#: A bound -> (the SymPy assumption its symbol carries, the test a value must pass).
BOUNDS: dict[str, tuple[str, Callable[[float], bool]]] = {
    "positive": ("positive", lambda v: v > 0),
    "nonnegative": ("nonnegative", lambda v: v >= 0),
    "real": ("real", lambda v: True),
}


class DescriptionError(ValueError):
    """A model description that cannot be derived; the message names the field and the fix."""


@dataclass(frozen=True)
class Parameter:
    """One physical parameter.  ``symbol`` is made from ``name`` with the bound as its SymPy
    assumption (``positive=True`` ...), so the derivation assumes exactly what a scenario is
    allowed to set."""

    name: str
    unit: str
    default: float
    bound: Bound
    description: str
    symbol: sp.Symbol = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise DescriptionError(f"parameter name {self.name!r} is not an identifier; use letters, digits and _")
        if self.bound not in BOUNDS:
            raise DescriptionError(f"parameter {self.name}: bound {self.bound!r} is not one of {', '.join(BOUNDS)}")
        assumption, holds = BOUNDS[self.bound]
        if not (isinstance(self.default, (int, float)) and math.isfinite(self.default) and holds(self.default)):
            raise DescriptionError(f"parameter {self.name}: default {self.default!r} is not {self.bound}; "
                             f"give a {self.bound} default")
        object.__setattr__(self, "symbol", sp.Symbol(self.name, **{assumption: True}))

    def info(self) -> dict[str, object]:
        """The manifest's ``parameter_info`` entry."""
        return {"name": self.name, "unit": self.unit, "default": float(self.default), "bound": self.bound,
                "description": self.description}
