"""[controller] and [gains]: which kinematic tracking law runs, and its gains (issue 9).

``[controller] kinematic`` names one of the model's laws (the manifest's ``kinematic_laws``;
default: its first, the paper's (46) where it holds).  ``[gains]`` holds that law's gains and
k4 of the dynamic laws (52):

* ``paper``: k1, k2, k3 > 0 of (46);
* ``flat``: kappa0 .. kappaN, the coefficients of the error dynamics
  s^(N+1) + kappa_N s^N + ... + kappa_0, which must be Hurwitz; or ``pole`` = lambda > 0, which
  puts all N + 1 roots at -lambda;
* ``lookahead``: kappa0 > 0 (the error's rate) and ell > 0 (m, the look-ahead distance).

The feasibility of the reference for the chain is checked before a run where the law's
configuration along the reference is algebraic (the flat law's ``ideal`` function): every link
angle |theta_i - theta_{i+1}| must stay below LINK_ANGLE_LIMIT (< pi/2) along the whole reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import UsageError
from ..loop.feasibility import ideal_motion
from ..model.chain import Chain
from ..model.generated import model_chain
from ..model.laws import Law, hurwitz_problem, pole_gains
from .tables import Table, suggest

#: Gains a new law starts from (``--set controller.kinematic=...``) and examples in messages.
LAW_GAIN_DEFAULTS: dict[str, dict[str, float]] = {
    "paper": {"k1": 1, "k2": 2, "k3": 0.5},
    "flat": {"pole": 1.0},
    "lookahead": {"kappa0": 1.0, "ell": 0.5},
}
K4_EXAMPLE = 3.0
#: The largest link angle |theta_i - theta_{i+1}| (rad) the ideal configuration along a reference
#: may need.  It always stays below pi/2 (phi_i = atan(d_i omega_{i+1} / v_{i+1}), flat_reference.py),
#: but as it nears pi/2 the robot ahead must move 1 / cos(phi_i) times faster and the flat law's
#: decoupling term D22 ~ cos^k(phi) vanishes: 80 deg (robot ahead at most 5.8 times faster per
#: link) is the limit (docs/choices.md).
LINK_ANGLE_LIMIT = math.radians(80.0)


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


def check_feasible(origin: str, law: Law, model: str, kind: str, params: tuple, parameters: tuple,
                   duration: float, dt: float, chain: Chain) -> None:
    """Refuse a reference the chain cannot follow with bounded link angles: where the law's
    configuration along the reference is algebraic (flat law), |theta_i - theta_{i+1}| <
    LINK_ANGLE_LIMIT at every grid time (the grid of the reference check: 10 dt, at most 10001 points)."""
    if "ideal" not in law.functions:
        return
    problem = _feasibility_problem(law.name, model, kind, params, parameters, duration, dt)
    if problem is None:
        return
    t, link, angle = problem
    _, front, rear = chain.link_headings[link - 1]
    raise UsageError(f"{origin}: [reference] kind = {kind!r}: the chain cannot follow it: at t = {t:g} s link "
                     f"{link} would need |{front} - {rear}| = {angle:.4g} rad, beyond the limit "
                     f"{LINK_ANGLE_LIMIT:.4g} rad "
                     "(80 deg; a turn too tight for the chain at that speed); choose a wider or faster reference, "
                     "or shorter links")


@lru_cache(maxsize=64)
def _feasibility_problem(law: str, model: str, kind: str, params: tuple, parameters: tuple,
                         duration: float, dt: float) -> tuple[float, int, float] | None:
    """(time, link, |angle|) of the first grid time where a link angle of the ideal
    configuration reaches LINK_ANGLE_LIMIT or is not finite; None when the whole reference is feasible."""
    n = max(min(math.ceil(duration / (10 * dt)) + 1, 10001), 2)
    times = np.linspace(0.0, duration, n)
    _, q, _ = ideal_motion(model, model_chain(model).law(law), kind, params, parameters, times)
    rows = q.T  # [x, y, theta_N .. theta_1]
    N = rows.shape[1] - 2
    theta = rows[:, 2:2 + N][:, ::-1]  # theta_1 .. theta_N
    angles = np.abs(theta[:, :-1] - theta[:, 1:])  # link i: theta_i - theta_{i+1}
    bad = ~(angles < LINK_ANGLE_LIMIT)
    if bad.any():
        k = int(bad.any(axis=1).argmax())
        link = int(bad[k].argmax())
        return float(times[k]), link + 1, float(angles[k, link])
    return None


__all__ = ["Gains", "read_controller", "read_gains", "gain_keys", "check_feasible", "LAW_GAIN_DEFAULTS"]
