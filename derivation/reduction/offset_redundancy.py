"""The redundancy rule (21) of a structured chain with hinge offsets, and its check (issue 19, item 5).

:func:`offset_rule` writes the manifest's ``redundancy_rule`` of kind
:data:`linkedftc.model.redundancy_offsets.OFF_AXLE` (the runtime evaluates it for any of the 2^(2N)
patterns; that module's docstring derives it).  :func:`singular_configurations` builds points of a
generic row's singular sets A and B by solving each condition for its own link angle, front to back:
robot i+1's curvature kappa_{i+1} = tan(phi_i - atan(e_i kappa_i)) / d_i equals c (-1/b for a right
wheel, +1/b for a left one, inf for "turns about P") where

    phi_i = atan(e_i kappa_i) + atan(d_i c)   (mod pi; + pi/2 for c = inf),

every other angle random.  ``redundancy_structure.structural_table`` checks at such points that
Bbar sigma loses rank, and at random points that its rank is the rule's.
"""

from __future__ import annotations

import math
import random

import numpy as np

from linkedftc.model.redundancy_offsets import OFF_AXLE, offset_row, singular_sets

from ..description.chain import ChainModel

FREE = 0.8  # rad: the free link angles are drawn from (-FREE, FREE)


def reached(model: ChainModel) -> int:
    """k: omega_1 reaches robots 1..k, k the first link on an axle (no offset, or a zero default), N if none."""
    for i, lk in enumerate(model.links, 1):
        if lk.e is None or float(lk.e.default) == 0:
            return i
    return model.n_robots


def offset_rule(model: ChainModel) -> dict:
    """The manifest's ``redundancy_rule`` of a chain with hinge offsets (linkedftc/model/redundancy_offsets.py)."""
    wheels = {}
    for i, rb in enumerate(model.robots, 1):
        for side, sign in (("r", -1), ("l", 1)):
            wheels[f"{i}{side}"] = {"robot": i, "stops_at": f"{'-' if sign < 0 else ''}1/{rb.b.name}",
                                    "value": sign / float(rb.b.default)}
    links = [{"angle": f"{a} - {b}", "d": lk.d.name, "e": lk.e.name if lk.e is not None else None}
             for lk, a, b in zip(model.links, model.theta[:-1], model.theta[1:], strict=True)]
    k = reached(model)
    offsets = [lk.e.name for lk in model.links[:k - 1] if lk.e is not None]  # the reach rests on these != 0
    return {"kind": OFF_AXLE, "robots": model.n_robots, "reached": k, "offsets": offsets, "wheels": wheels,
            "links": links,
            "doc": f"rank(Bbar sigma) from the chain's structure (linkedftc/model/redundancy_offsets.py): omega_1 "
                   f"reaches robots 1..{k} (the hinges ahead of them are off the axles); a wheel stops where its "
                   "robot's curvature kappa_i = omega_i/v_i is -1/b_i (r) or +1/b_i (l), and kappa_(i+1) = "
                   "tan(theta_i - theta_(i+1) - atan(e_i kappa_i))/d_i in one motion of the chain"}


def _wrap(phi: float) -> float:
    return phi - math.pi * round(phi / math.pi)


def _solve(kappa: float, c: float, d: float, e: float) -> float:
    alpha = 0.0 if e == 0 else (math.pi / 2 if math.isinf(kappa) else math.atan(e * kappa))
    return _wrap(alpha + (math.pi / 2 if math.isinf(c) else math.atan(d * c)))


def _next(kappa: float, phi: float, d: float, e: float) -> float:
    alpha = 0.0 if e == 0 else (math.pi / 2 if math.isinf(kappa) else math.atan(e * kappa))
    return math.tan(phi - alpha) / d


def singular_configurations(model: ChainModel, sigma: tuple[int, ...], par: dict[str, float],
                            rng: random.Random) -> list[tuple[str, np.ndarray]]:
    """``("A" | "B", phi)`` for each singular set of the generic row ``sigma`` (module docstring), at the
    parameter values ``par`` (by name); ``phi[i-1] = theta_i - theta_(i+1)``."""
    rule = offset_rule(model)
    label = "".join(map(str, sigma))
    if offset_row(label, model.wheels, rule)[1] != "generic":
        return []
    N, k = model.n_robots, rule["reached"]
    d = [par[lk.d.name] for lk in model.links]
    e = [par[lk.e.name] if lk.e is not None else 0.0 for lk in model.links]
    stop: dict[int, float] = {}  # robot -> the curvature that stops its working wheel
    for w, s in zip(model.wheels, sigma, strict=True):
        if s:
            i = rule["wheels"][w]["robot"]
            stop[i] = (-1 if w.endswith("r") else 1) / par[model.robots[i - 1].b.name]
    first, last = min(stop), max(i for i in stop if i <= k)
    out = []
    for which in singular_sets(label, model.wheels, rule):
        phi = [rng.uniform(-FREE, FREE) for _ in range(N - 1)]
        kappa = stop[first]  # the motion: robot `first` turns about its working wheel
        for i in range(first, N if which == "A" else k):  # link i: robot i+1 behind robot i
            if which == "A":
                target = stop.get(i + 1)
            else:  # B: the working wheels up to `last`, then robot k turns about P_k
                target = stop.get(i + 1) if i + 1 <= last else (math.inf if i + 1 == k else None)
            if i == k:  # the first link on an axle: the trailing curvatures are the configuration's
                kappa = 0.0
            if target is not None:
                phi[i - 1] = _solve(kappa, target, d[i - 1], e[i - 1])
            kappa = _next(kappa, phi[i - 1], d[i - 1], e[i - 1])
        out.append((which, np.array(phi)))
    return out


__all__ = ["offset_rule", "reached", "singular_configurations"]
