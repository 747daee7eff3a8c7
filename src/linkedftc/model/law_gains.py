"""A law's gains from one of its shorthands, by the function the law emits for it.

A shorthand (the manifest's ``kinematic_laws[].shorthands``) is a value that stands for all of
a law's gains, e.g. the flat law's ``pole = p`` for the coefficients of (s + p)^(N+1).  The
derivation emits the map from the value to the gains as a function of the law (its role
``shorthand.role``); the runtime calls it without knowing what it computes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .generated import load_model
from .laws import Law


def shorthand_gains(model: str, law: Law, name: str, value: float | Sequence[float]) -> tuple[float, ...]:
    """The gains of ``law`` (in the order of ``law.gains``) that its shorthand ``name`` = ``value`` stands for."""
    shorthand = law.shorthand(name)
    if shorthand is None:
        raise KeyError(f"law {law.name!r} has no shorthand {name!r} (its shorthands: {law.shorthand_names})")
    f = load_model(model)[law.functions[shorthand.role]]
    out = np.asarray(f(np.atleast_1d(np.asarray(value, dtype=float)))).ravel()
    return tuple(float(v) for v in out)


__all__ = ["shorthand_gains"]
