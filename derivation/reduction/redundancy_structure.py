"""The redundancy table (21) of a chain derived by the structured route: from the chain's structure,
not by enumerating 2^(2N) patterns (issue 19.2).

* Every hinge on an axle: the rule of :mod:`linkedftc.model.redundancy_rule` (the manifest's
  ``redundancy_rule``, which the runtime evaluates for any pattern), with each trailing wheel's
  singular condition tan(theta_{i-1} - theta_i) = -+d_{i-1} / b_i in the parameters.  The rule is
  checked here, not assumed: for every pattern with at most two failed wheels and CHECKED_RANDOM
  random others, the generic rank of Bbar sigma at random admissible points must be the rule's, and
  at a point of a 'generic' row's singular set (default parameters, the other angles random)
  Bbar sigma must lose rank.  The rows of the patterns with at most ROWS_FAILED failed wheels are
  listed in the manifest as well.
* With a hinge offset: the rule of :mod:`linkedftc.model.redundancy_offsets` (kind ``OFF_AXLE``, built by
  :mod:`.offset_redundancy`), checked the same way: the generic ranks at random points, and at points
  built on each generic row's singular sets A and B, Bbar sigma must lose rank.
"""

from __future__ import annotations

import itertools
import math
import random

import numpy as np

from linkedftc.model.redundancy_offsets import offset_row
from linkedftc.model.redundancy_rule import ON_AXLE, rule_row

from ..description.chain import ChainModel
from .offset_redundancy import offset_rule, singular_configurations
from .redundancy import PatternRank, all_patterns
from .structured import StructuredModel
from .structured_checks import sample_points

#: Patterns with at most this many failed wheels are listed as rows of the manifest.
ROWS_FAILED = 2
#: Further random patterns the on-axle rule is checked on.
CHECKED_RANDOM = 200
#: And, for a chain with hinge offsets, random patterns with at most one working wheel per robot (whose rows
#: are mostly generic: a uniformly random pattern of 20 wheels leaves both wheels of no robot with p = 0.06).
CHECKED_GENERIC = 50
TRIES = 5  # points drawn on a singular set before giving up on it (each must keep S regular)
RANK_TOL = 1e-8  # sigma_2 / sigma_1 below this: rank < 2 (as redundancy.RANK_TOL)


def listed_patterns(n_wheels: int, failed: int = ROWS_FAILED) -> list[tuple[int, ...]]:
    """Patterns with at most ``failed`` failed wheels, in the order of redundancy.all_patterns."""
    if n_wheels <= 2 * failed:
        return all_patterns(n_wheels)
    out = [tuple(0 if j in off else 1 for j in range(n_wheels))
           for k in range(failed + 1) for off in itertools.combinations(range(n_wheels), k)]
    return sorted(out, key=lambda s: (-sum(s), [-v for v in s]))


def on_axle_rule(model: ChainModel) -> dict:
    """The manifest's ``redundancy_rule`` of an on-axle chain (redundancy_rule.py)."""
    angles = [f"{a} - {b}" for a, b in zip(model.theta[:-1], model.theta[1:], strict=True)]
    wheels = {}
    for i in range(2, model.n_robots + 1):
        d, b = model.links[i - 2].d, model.robots[i - 1].b
        for side, sign in (("r", -1), ("l", 1)):
            wheels[f"{i}{side}"] = {"angle": angles[i - 2], "tan": f"{'-' if sign < 0 else ''}{d.name}/{b.name}",
                                    "value": sign * d.default / b.default}
    return {"kind": ON_AXLE, "front_wheels": list(model.wheels[:2]), "angles": angles, "wheels": wheels,
            "doc": "rank(Bbar sigma) from the chain's structure (linkedftc/model/redundancy_rule.py): robot 1's "
                   "wheels reach omega_1, each trailing wheel stops where tan(theta_{i-1} - theta_i) = -+d_{i-1}/b_i"}


def _rank(Bs: np.ndarray) -> int:
    sv = np.linalg.svd(Bs, compute_uv=False)
    return 0 if sv[0] < 1e-12 else (2 if len(sv) > 1 and sv[1] / sv[0] >= RANK_TOL else 1)


def structural_table(st: StructuredModel) -> tuple[list[PatternRank], dict]:
    """(the rows listed in the manifest, the manifest's ``redundancy_method``); for an on-axle chain the
    rule goes into ``redundancy_method["rule"]`` (emit writes it as ``redundancy_rule``)."""
    model = st.model
    fB = st.numeric("Bbar", ("q", "p"))
    points = sample_points(st, 6)[1:]
    bbars = [np.array(fB(q, p)) for q, p in points]
    listed = listed_patterns(len(model.wheels))

    def generic_rank(sigma) -> int:
        cols = [j for j, s in enumerate(sigma) if s]
        return max(_rank(B[:, cols]) if cols else 0 for B in bbars)

    if not model.on_axle:
        return _offset_table(st, fB, generic_rank, listed, len(bbars))
    rule = on_axle_rule(model)
    rng = random.Random(19)
    n = len(model.wheels)
    checked = list(listed) + [tuple(rng.randint(0, 1) for _ in range(n)) for _ in range(CHECKED_RANDOM)]
    q0, p0 = sample_points(st, 0)[0]
    for sigma in checked:
        label = "".join(map(str, sigma))
        rank, kind, _ = rule_row(label, model.wheels, rule)
        if generic_rank(sigma) != rank:
            raise RuntimeError(f"model {model.name!r}: the structural redundancy rule gives rank {rank} for sigma = "
                               f"{label}, Bbar sigma has rank {generic_rank(sigma)} at random points")
        if kind == "generic" and not _singular_at(fB, rule, sigma, model, q0, p0, rng):
            raise RuntimeError(f"model {model.name!r}: Bbar sigma keeps rank 2 on the rule's singular set of "
                               f"sigma = {label}")
    rows = []
    for sigma in listed:
        rank, kind, where = rule_row("".join(map(str, sigma)), model.wheels, rule)
        rows.append(PatternRank(sigma, rank, kind, where, model.wheels, "structure (on-axle chain)"))
    return rows, {"method": "structure (on-axle chain)", "patterns": f"all 2^{n} by the rule; {len(rows)} rows listed "
                  f"(at most {ROWS_FAILED} failed wheels)", "checked": f"{len(checked)} patterns against the numeric "
                  "rank of Bbar sigma at random points and on their singular sets", "rule": rule}


def _offset_table(st: StructuredModel, fB, generic_rank, listed, n_points: int) -> tuple[list[PatternRank], dict]:
    """The rows and ``redundancy_method`` of a chain with hinge offsets: the rule of offset_redundancy.py, checked
    against the generic rank at random points and against the rank at points of each generic row's sets A, B."""
    model = st.model
    rule = offset_rule(model)
    rng = random.Random(19)
    n = len(model.wheels)
    checked = list(listed) + [tuple(rng.randint(0, 1) for _ in range(n)) for _ in range(CHECKED_RANDOM)]
    checked += [_one_per_robot(model.n_robots, rng) for _ in range(CHECKED_GENERIC)]  # mostly generic rows
    params = [sample_points(st, 0)[0][1], sample_points(st, 1)[1][1]]  # the defaults, then random values
    names = [p.name for p in model.declarations]
    pars = [(p, dict(zip(names, map(float, p), strict=True))) for p in params]
    on_sets = 0
    for sigma in checked:
        label = "".join(map(str, sigma))
        rank, kind, _ = offset_row(label, model.wheels, rule)
        if generic_rank(sigma) != rank:
            raise RuntimeError(f"model {model.name!r}: the structural redundancy rule gives rank {rank} for sigma = "
                               f"{label}, Bbar sigma has rank {generic_rank(sigma)} at {n_points} random points")
        for p, par in pars if kind == "generic" else ():
            for which in "AB":
                for _ in range(TRIES):  # a point where S itself is (nearly) singular proves nothing: draw again
                    phi = dict(singular_configurations(model, sigma, par, rng)).get(which)
                    lost = None if phi is None else _loses_rank(fB, sigma, phi, p, rng)
                    if phi is None or lost is not None:
                        break
                if lost is False:
                    raise RuntimeError(f"model {model.name!r}: Bbar sigma keeps rank 2 on the singular set {which} "
                                       f"of sigma = {label} (phi = {np.round(phi, 4).tolist()})")
                on_sets += lost is True
    rows = []
    for sigma in listed:
        rank, kind, where = offset_row("".join(map(str, sigma)), model.wheels, rule)
        rows.append(PatternRank(sigma, rank, kind, where, model.wheels, "structure (hinge offsets)"))
    return rows, {"method": "structure (hinge offsets)", "patterns": f"all 2^{n} by the rule; {len(rows)} rows "
                  f"listed (at most {ROWS_FAILED} failed wheels)", "checked": f"{len(checked)} patterns against the "
                  f"numeric rank of Bbar sigma at random points, and {on_sets} points of their singular sets",
                  "rule": rule}


def _one_per_robot(n_robots: int, rng: random.Random) -> tuple[int, ...]:
    """A random pattern with at most one working wheel per robot (r, l or none)."""
    return tuple(v for _ in range(n_robots) for v in rng.choice(((1, 0), (0, 1), (0, 0))))


def _loses_rank(fB, sigma, phi: np.ndarray, p, rng: random.Random) -> bool | None:
    """rank(Bbar sigma) < 2 at the link angles ``phi`` (theta_N and P_N random); None where Bbar itself has
    (nearly) rank < 2 there (S singular: no evidence either way)."""
    N = len(phi) + 1
    theta = [0.0] * (N + 1)
    theta[N] = rng.uniform(-math.pi, math.pi)
    for i in range(N - 1, 0, -1):
        theta[i] = theta[i + 1] + phi[i - 1]
    q = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), *[theta[i] for i in range(N, 0, -1)]])
    B = np.array(fB(q, p))
    full = np.linalg.svd(B, compute_uv=False)
    if not np.all(np.isfinite(B)) or full[1] / full[0] < 1e-6:
        return None
    cols = [j for j, s in enumerate(sigma) if s]
    sv = np.linalg.svd(B[:, cols], compute_uv=False)
    return bool(len(sv) < 2 or sv[1] / sv[0] < RANK_TOL)


def _singular_at(fB, rule: dict, sigma, model: ChainModel, q0, p0, rng: random.Random) -> bool:
    """Bbar sigma loses rank where every condition of the rule's singular set holds (others random)."""
    q = np.array(q0, dtype=float)
    label = "".join(map(str, sigma))
    rel = [rng.uniform(-1.0, 1.0) for _ in rule["angles"]]
    for w, c in zip(model.wheels, label, strict=True):
        if c == "1" and w in rule["wheels"]:
            rel[rule["angles"].index(rule["wheels"][w]["angle"])] = math.atan(rule["wheels"][w]["value"])
    N = model.n_robots  # q = [x, y, theta_N, ..., theta_1]; theta_i = theta_{i+1} + rel[i-1]
    theta = [0.0] * (N + 1)
    for i in range(N - 1, 0, -1):
        theta[i] = theta[i + 1] + rel[i - 1]
    q[2:] = [theta[i] for i in range(N, 0, -1)]
    B = np.array(fB(q, p0))
    cols = [j for j, s in enumerate(sigma) if s]
    sv = np.linalg.svd(B[:, cols], compute_uv=False)
    return len(sv) < 2 or sv[1] / sv[0] < RANK_TOL


__all__ = ["structural_table", "on_axle_rule", "listed_patterns", "ROWS_FAILED"]
