"""Actuation redundancy (21): rank(Bbar sigma) for all 16 failure patterns (Remark 1).

A pattern sigma = diag(s_1r, s_1l, s_2r, s_2l) (eqs. 19-20) is

* ``always`` compensable when the 2x2 minors of Bbar sigma never vanish together on the
  admissible set |theta1 - theta2| < pi/2;
* ``generic`` when rank 2 holds except where every 2x2 minor vanishes together
  (reported as values of tan(theta1 - theta2));
* ``never`` when rank(Bbar sigma) < 2 identically.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import sympy as sp

from .model import theta1, theta2
from .symbolic import phi

WHEEL_NAMES = ("1r", "1l", "2r", "2l")


@dataclass(frozen=True)
class PatternRank:
    sigma: tuple[int, int, int, int]
    generic_rank: int
    compensable: str  # "always" | "generic" | "never"
    singular_set: str  # where the rank drops, in phi = theta1 - theta2 ("" if nowhere)

    @property
    def failed(self) -> tuple[str, ...]:
        return tuple(n for n, s in zip(WHEEL_NAMES, self.sigma, strict=True) if s == 0)


def all_patterns() -> list[tuple[int, int, int, int]]:
    """The 16 failure patterns, fault-free first."""
    return sorted(itertools.product((1, 0), repeat=4), key=lambda s: (-sum(s), [-v for v in s]))


def pattern_rank(Bbar: sp.Matrix, sigma) -> PatternRank:
    Bs = (Bbar * sp.diag(*sigma)).subs(theta1, phi + theta2)
    cols = [j for j in range(4) if sigma[j]]
    minors = [sp.simplify(sp.Matrix.hstack(Bs[:, i], Bs[:, j]).det()) for i, j in itertools.combinations(cols, 2)]
    minors = [m for m in minors if m != 0]
    if not minors:
        rank = Bs.rank(simplify=True)
        return PatternRank(tuple(sigma), rank, "never", "everywhere")
    # Rank drops where every nonzero minor vanishes; sp.solve gives the roots in phi as
    # atan(...) of positive parameters, all inside the admissible |phi| < pi/2.
    common = None
    for m in minors:
        roots = sp.solve(sp.numer(sp.together(m)), phi)
        common = roots if common is None else [r for r in common if any(sp.simplify(r - o) == 0 for o in roots)]
    if not common:
        return PatternRank(tuple(sigma), 2, "always", "")
    where = " or ".join(f"tan(theta1 - theta2) = {sp.simplify(sp.tan(r))}" for r in common)
    return PatternRank(tuple(sigma), 2, "generic", where)


def redundancy_table(Bbar: sp.Matrix) -> list[PatternRank]:
    return [pattern_rank(Bbar, s) for s in all_patterns()]
