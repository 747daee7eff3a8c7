"""The redundancy (21) of a long on-axle chain from its structure, for any failure pattern.

A chain derived by the structured route (issue 19.2) does not list all 2^(2N) patterns in its
manifest (2^20 at N = 10): it carries ``redundancy_rule`` instead, which this module evaluates.
Why the rule holds: column j of Bbar = S^T B is d phi_dot_j / d eta, and wheel j of robot i
turns at (v_i +- b_i omega_i) / r_i.  With every hinge on an axle the chain's recursion
(derivation/structured.py) gives v_i = v_N / prod cos(phi_k) and omega_i = v_i tan(phi_{i-1}) /
d_{i-1} for i >= 2: the trailing robots move with v_N alone, and omega_1 reaches robot 1 only.
So robot 1's columns are [k_1, +-b_1] / r_1 (k_1 != 0) and every other wheel's column is
[k_i (1 +- b_i tan(phi_{i-1}) / d_{i-1}), 0] / r_i, which vanishes where tan(phi_{i-1}) = -+d_{i-1} / b_i:

* no robot-1 wheel works: rank <= 1, never compensable; both work: always;
* one robot-1 wheel: rank 2 unless every working wheel of robots 2..N stops, i.e. on the set where
  each of their conditions holds (none works: never; both wheels of one robot: always).

A chain with hinge offsets has a rule of its own (:mod:`.redundancy_offsets`, kind ``OFF_AXLE``);
:data:`RULES` holds both.  The derivation checks the rule against the numeric rank of Bbar sigma at random points
(derivation/redundancy_structure.py); the manifest lists the rows of the patterns with at most
two failed wheels as well.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .redundancy_offsets import OFF_AXLE, offset_row

#: The rule's kind this module evaluates (manifest ``redundancy_rule.kind``).
ON_AXLE = "on-axle chain"


def rule_row(label: str, wheels: tuple[str, ...], rule: dict[str, Any]) -> tuple[int, str, str]:
    """``(rank, kind, singular_set)`` of the pattern ``label`` (one digit per wheel of ``wheels``), by the rule's
    kind: :data:`ON_AXLE` (this module) or :data:`OFF_AXLE` (:mod:`.redundancy_offsets`)."""
    row = RULES.get(str(rule.get("kind")))
    if row is None:
        raise ValueError(f"redundancy rule of kind {rule.get('kind')!r}: only {', '.join(map(repr, RULES))} are known")
    return row(label, wheels, rule)


def on_axle_row(label: str, wheels: tuple[str, ...], rule: dict[str, Any]) -> tuple[int, str, str]:
    """``(rank, kind, singular_set)`` of the pattern ``label`` by the rule of kind :data:`ON_AXLE`."""
    healthy = [w for w, c in zip(wheels, label, strict=True) if c == "1"]
    front = [w for w in healthy if w in rule["front_wheels"]]
    rest = [w for w in healthy if w not in rule["front_wheels"]]
    if not healthy:
        return 0, "never", "everywhere"
    if not front or (len(front) == 1 and not rest):
        return 1, "never", "everywhere"
    if len(front) == 2:
        return 2, "always", ""
    robots = [w[:-1] for w in rest]
    if len(set(robots)) < len(robots):  # both wheels of one trailing robot: they never stop together
        return 2, "always", ""
    conditions = {rule["wheels"][w]["angle"]: rule["wheels"][w] for w in rest}
    shown = [f"tan({a}) = {conditions[a]['tan']} ({conditions[a]['value']:.6g})" if a in conditions else f"any {a}"
             for a in rule["angles"]]
    return 2, "generic", "[" + ", ".join(shown) + "]" if len(shown) > 1 else shown[0]


#: The rules by kind (the manifest's ``redundancy_rule.kind``).
RULES: dict[str, Callable[[str, tuple[str, ...], dict[str, Any]], tuple[int, str, str]]] = {
    ON_AXLE: on_axle_row, OFF_AXLE: offset_row}

__all__ = ["rule_row", "on_axle_row", "RULES", "ON_AXLE", "OFF_AXLE"]
