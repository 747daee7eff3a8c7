"""[controller] and [gains]: which kinematic tracking law runs, and its gains (issue 9).

``[controller] kinematic`` names one of the model's laws (the manifest's ``kinematic_laws``;
default: its first, the paper's (46) where it holds).  ``[gains]`` holds that law's gains and
k4 of the dynamic laws (52):

* ``paper``: k1, k2, k3 > 0 of (46);
* ``flat``: kappa0 .. kappaN, the coefficients of the error dynamics
  s^(N+1) + kappa_N s^N + ... + kappa_0, which must be Hurwitz; or ``pole`` = lambda > 0, which
  puts all N + 1 roots at -lambda;
* ``lookahead``: kappa0 > 0 (the error's rate) and ell > 0 (m, the look-ahead distance).

The feasibility of the reference for the chain is checked after reading, with the scenario's
other physics checks (scenarios/physics.py, on loop/feasibility.py).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import UsageError
from ..model.chain import Chain
from ..model.laws import Law, hurwitz_problem, pole_gains
from .tables import Table, suggest

#: Gains a new law starts from (``--set controller.kinematic=...``) and examples in messages.
LAW_GAIN_DEFAULTS: dict[str, dict[str, float]] = {
    "paper": {"k1": 1, "k2": 2, "k3": 0.5},
    "flat": {"pole": 1.0},
    "lookahead": {"kappa0": 1.0, "ell": 0.5},
}
K4_EXAMPLE = 3.0


@dataclass(frozen=True)
class Gains:
    """The kinematic law's gains (``names``, ``law_values``) and k4 of the dynamic laws (52);
    ``pole`` when the flat law's gains were given as one pole."""

    names: tuple[str, ...]
    law_values: tuple[float, ...]
    k4: float
    pole: float | None = None

    @property
    def values(self) -> tuple[float, ...]:
        """The gains in the order of the step's k input: the law's, then k4."""
        return (*self.law_values, self.k4)

    def __getattr__(self, name: str) -> float:
        """A gain by its name (``gains.k1``, ``gains.kappa0``) as the scenario's [gains] names it."""
        names = self.__dict__.get("names", ())
        if name in names:
            return self.law_values[names.index(name)]
        raise AttributeError(f"no gain {name!r} in this law's [gains]: {', '.join((*names, 'k4'))}")

    def as_dict(self) -> dict[str, float]:
        """The [gains] table as written: ``pole`` or the law's gains, and k4."""
        given = {"pole": self.pole} if self.pole is not None else dict(zip(self.names, self.law_values, strict=True))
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
    """The keys the [gains] table of ``law`` may hold."""
    return (*law.gains, "k4", *(("pole",) if law.name == "flat" else ()))


def read_gains(t: Table, law: Law) -> Gains:
    """The gains of ``law`` read from the [gains] table ``t`` (the law's gains or its ``pole`` shorthand, and k4),
    checked."""
    k4 = t.number("k4", gt=0, example=K4_EXAMPLE)
    if law.name == "flat" and "pole" in t.data:
        given = [k for k in law.gains if k in t.data]
        if given:
            raise t.fail("pole", f"give either pole or {law.gains[0]} .. {law.gains[-1]}, not both "
                                 f"({', '.join(given)} given too)", t.data["pole"])
        pole = t.number("pole", gt=0, example=1.0, unit="1/s")
        return Gains(law.gains, pole_gains(len(law.gains), pole), k4, pole)
    example = LAW_GAIN_DEFAULTS.get(law.name, {})
    if law.name == "flat":
        values = tuple(t.number(k, example=1.0) for k in law.gains)
        if (why := hurwitz_problem(values)) is not None:
            shown = ", ".join(f"{k} = {v:g}" for k, v in zip(law.gains, values, strict=True))
            raise UsageError(f"{t.origin}: [gains] {shown}: {why}; e.g. pole = 1.0 puts every root at -1")
        return Gains(law.gains, values, k4)
    values = tuple(t.number(k, gt=0, example=example.get(k, 1.0)) for k in law.gains)
    return Gains(law.gains, values, k4)


__all__ = ["Gains", "read_controller", "read_gains", "gain_keys", "LAW_GAIN_DEFAULTS"]
