"""[controller] and [gains]: which kinematic tracking law runs, and its gains (issue 9).

``[controller] kinematic`` names one of the model's laws (the manifest's ``kinematic_laws``;
default: its first).  ``[gains]`` holds that law's gains and k4 of the dynamic laws (52), or one
of the law's shorthands instead of its gains (the flat law's ``pole``).  What the gains are, their
bounds and conditions (positive, Hurwitz, ...) and what each shorthand stands for, each law says
of itself in the manifest (:mod:`linkedftc.model.laws`): nothing here knows a law by name.

The feasibility of the reference for the chain is checked after reading, with the scenario's
other physics checks (scenarios/physics.py, on loop/feasibility.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import UsageError
from ..model.chain import Chain
from ..model.law_gains import shorthand_gains
from ..model.laws import Law, Shorthand
from .tables import Table, is_number, suggest

K4_EXAMPLE = 3.0


@dataclass(frozen=True)
class Gains:
    """The kinematic law's gains (``names``, ``law_values``) and k4 of the dynamic laws (52);
    ``shorthand`` = (its name, its value) when the gains were given by one of the law's shorthands."""

    names: tuple[str, ...]
    law_values: tuple[float, ...]
    k4: float
    shorthand: tuple[str, float | tuple[float, ...]] | None = None

    @property
    def values(self) -> tuple[float, ...]:
        """The gains in the order of the step's k input: the law's, then k4."""
        return (*self.law_values, self.k4)

    def __getattr__(self, name: str) -> float | tuple[float, ...]:
        """A gain by its name (``gains.k1``, ``gains.kappa0``) as the scenario's [gains] names it, or
        the shorthand they were given by (``gains.pole``)."""
        names = self.__dict__.get("names", ())
        if name in names:
            return self.law_values[names.index(name)]
        given = self.__dict__.get("shorthand")
        if given is not None and given[0] == name:
            return given[1]
        raise AttributeError(f"no gain {name!r} in this law's [gains]: {', '.join((*names, 'k4'))}")

    def as_dict(self) -> dict[str, object]:
        """The [gains] table as written: the shorthand where one was given, else every gain; then k4."""
        if self.shorthand is not None:
            name, value = self.shorthand
            given: dict[str, object] = {name: list(value) if isinstance(value, tuple) else value}
        else:
            given = dict(zip(self.names, self.law_values, strict=True))
        return {**given, "k4": self.k4}


def read_controller(t: Table, chain: Chain) -> Law:
    """The kinematic law of the [controller] table ``t`` (``kinematic``, default the chain's first law)."""
    names = chain.law_names
    name = t.string("kinematic", names[0], example=f'"{names[0]}"')
    if name not in names:
        raise t.fail("kinematic", f"not a tracking law of model '{chain.model}'{suggest(name, names)}; its laws: "
                                  f"{', '.join(names)}", name)
    return chain.law(name)


def gain_keys(law: Law) -> tuple[str, ...]:
    """The keys [gains] may hold for ``law``: its gains, k4, its shorthands."""
    return (*law.gains, "k4", *law.shorthand_names)


def read_shorthand(t: Table, s: Shorthand) -> float | tuple[float, ...]:
    """The value of shorthand ``s`` in [gains]: one number, or an array of ``s.size`` numbers."""
    if s.size == 1:
        return t.number(s.name, example=s.example, unit=s.unit, **({"gt": s.gt} if s.gt is not None else {}))
    value = t.get(s.name, example=list(s.example) if isinstance(s.example, tuple) else s.example)
    bound = f" > {s.gt:g}" if s.gt is not None else ""
    example = "[" + ", ".join(f"{v:g}" for v in np.atleast_1d(s.example)) + "]"
    if not (isinstance(value, list) and len(value) == s.size and all(is_number(v) and math.isfinite(v) for v in value)
            and all(s.gt is None or v > s.gt for v in value)):
        raise t.fail(s.name, f"must be an array of {s.size} numbers{bound}{f' ({s.unit})' if s.unit else ''}: "
                             f"{s.doc}; e.g. {s.name} = {example}", value)
    return tuple(float(v) for v in value)


def read_gains(t: Table, law: Law, model: str) -> Gains:
    """[gains] of ``law`` (a law of ``model``): its gains or one of its shorthands, and k4."""
    k4 = t.number("k4", gt=0, example=K4_EXAMPLE)
    given = [s for s in law.shorthands if s.name in t.data]
    if given:
        s = given[0]
        also = [k for k in (*law.gains, *(g.name for g in given[1:])) if k in t.data]
        if also:
            raise t.fail(s.name, f"give either {s.name} or {law.gains[0]} .. {law.gains[-1]}, not both "
                                 f"({', '.join(also)} given too)", t.data[s.name])
        value = read_shorthand(t, s)
        values = shorthand_gains(model, law, s.name, value)
        _check_conditions(t, law, values, f"{s.name} = {t.data[s.name]}")
        return Gains(law.gains, values, k4, (s.name, value))
    values = tuple(t.number(k, example=law.gain(k).example, unit=law.gain(k).unit, **law.bound(k)) for k in law.gains)
    _check_conditions(t, law, values)
    return Gains(law.gains, values, k4)


def _check_conditions(t: Table, law: Law, values: tuple[float, ...], given: str = "") -> None:
    """Refuse gains that fail one of the law's conditions, in one line with the condition's hint."""
    named = dict(zip(law.gains, values, strict=True))
    failed = law.condition_problem(named)
    if failed is None:
        return
    condition, why = failed
    shown = ", ".join(f"{k} = {named[k]:g}" for k in condition.gains)
    shown = f"{given} gives {shown}" if given else shown
    raise UsageError(f"{t.origin}: [gains] {shown}: {why}" + (f"; e.g. {condition.hint}" if condition.hint else ""))


__all__ = ["Gains", "read_controller", "read_gains", "read_shorthand", "gain_keys"]
