"""The redundancy (21) of a long chain with hinge offsets, from its structure, for any failure pattern.

A chain derived by the structured route with hinge offsets carries ``redundancy_rule`` of kind
:data:`OFF_AXLE`, which this module evaluates (the runtime, no SymPy).  Why the rule holds:

* rank(Bbar sigma) < 2 at q exactly where one motion of the chain (a direction of eta) stops every
  working wheel, since column j of Bbar is d phi_dot_j / d eta.  Wheel r (l) of robot i turns at
  (v_i + b_i omega_i) / r_i ((v_i - b_i omega_i) / r_i): it stops where robot i turns about it, its
  curvature kappa_i = omega_i / v_i = -1/b_i (+1/b_i), or where robot i is at rest.
* Link i's no-slip rows fix robot i+1's motion from robot i's: kappa_{i+1} = tan(phi_i -
  atan(e_i kappa_i)) / d_i (phi_i = theta_i - theta_{i+1}), a bijection of kappa_i when e_i != 0 and
  the constant tan(phi_i) / d_i on an axle (e_i = 0).  So omega_1 reaches robots 1..k (``reached``),
  k the first link on an axle (N if none; derivation/reduction/structured.py: g_{i+1} = 0 behind it):
  the wheels of robots k+1..N ("trailing") have Bbar columns [t_j, 0], and their curvatures are the
  configuration's, the same in every motion but one.
* A robot at rest holds the hinge behind it (H_i, on robot i) at rest, so the robots behind it rest
  too (d > 0: robot i+1 could only turn about H_i, which its no-slip row forbids); a hinge off the
  axle at rest puts the robot ahead of it at rest (e_i != 0).  So a reached robot rests only if the
  chain does, and a trailing robot rests only in the motion v_N = 0 (call it the omega_1-motion):
  there robots k+1..N rest and robot k turns about its axle midpoint P_k (kappa_k = inf).

Hence, for the working wheels of a pattern:

* none: rank 0; only trailing wheels, or a single wheel: rank 1, never (the omega_1-motion, or the
  motion orthogonal to the one column, stops them);
* both wheels of a reached robot: always (stopping both would rest the whole chain);
* a wheel of robot k and both wheels of a trailing robot: always (these rest only in the
  omega_1-motion, where robot k turns about P_k and so both its wheels turn);
* otherwise generic, singular on A or B: A, one motion gives every working wheel's robot the
  curvature that stops it (impossible if a trailing robot has both wheels working); B, only if
  trailing wheels work and no wheel of robot k does, the omega_1-motion stops the reached robots'
  working wheels.  Each condition fixes one link angle (mod pi) given those ahead of it, so A and B
  are graphs over the other angles and never the whole admissible set; they may miss it, where the
  closed-form route's numeric search would say "always" (docs/choices.md).

The derivation checks the rule against the numeric rank of Bbar sigma at random points and at
points it constructs on A and B (derivation/reduction/offset_redundancy.py).
"""

from __future__ import annotations

from typing import Any

#: The rule's kind this module evaluates (manifest ``redundancy_rule.kind``).
OFF_AXLE = "chain with hinge offsets"


def _stop(wheel: str, rule: dict[str, Any]) -> str:
    w = rule["wheels"][wheel]
    return f"kappa_{w['robot']} = {w['stops_at']} ({w['value']:.6g})"


def _sets(working: list[str], rule: dict[str, Any], a_exists: bool, b_exists: bool) -> str:
    """The singular set A or B of a generic row, in words (module docstring)."""
    k, n = int(rule["reached"]), int(rule["robots"])
    reached = [w for w in working if rule["wheels"][w]["robot"] <= k]
    parts = []
    if a_exists:
        parts.append("[" + ", ".join(_stop(w, rule) for w in working) + " in one motion]")
    if b_exists:
        rest = f"robot {n}" if k + 1 == n else f"robots {k + 1}-{n}"
        parts.append(f"[the motion v{n} = 0 ({rest} at rest, kappa_{k} = inf): "
                     + ", ".join(_stop(w, rule) for w in reached) + "]")
    return " or ".join(parts) + (" (kappa_i = omega_i/v_i; kappa_(i+1) = tan(theta_i - theta_(i+1) - atan(e_i kappa_i))"
                                 "/d_i)")


def zeroed_offsets(rule: dict[str, Any], values: dict[str, float]) -> list[str]:
    """The hinge offsets the rule's reach rests on (``rule["offsets"]``: those of links 1..k-1) that the
    parameter ``values`` (by name) set to 0: with e_i = 0 omega_1 no longer reaches past link i."""
    return [e for e in rule.get("offsets", ()) if float(values.get(e, 1.0)) == 0.0]


def singular_sets(label: str, wheels: tuple[str, ...], rule: dict[str, Any]) -> tuple[str, ...]:
    """Which of the singular sets A and B (module docstring) a pattern with >= 2 working wheels, one of a reached
    robot at least and no reached robot with both, has: ``("A", "B")``, ``("A",)``, ``("B",)`` or ``()``
    (always compensable)."""
    working = [w for w, c in zip(wheels, label, strict=True) if c == "1"]
    k = int(rule["reached"])
    robots = [int(rule["wheels"][w]["robot"]) for w in working]
    both = {i for i in robots if robots.count(i) == 2}
    a = not both  # a trailing robot with both wheels working rests only in the omega_1-motion
    b = any(i > k for i in robots) and all(i < k for i in robots if i <= k)
    return ("A",) * a + ("B",) * b


def offset_row(label: str, wheels: tuple[str, ...], rule: dict[str, Any]) -> tuple[int, str, str]:
    """``(rank, kind, singular_set)`` of the pattern ``label`` (one digit per wheel of ``wheels``) by the rule of
    kind :data:`OFF_AXLE` (module docstring)."""
    working = [w for w, c in zip(wheels, label, strict=True) if c == "1"]
    k = int(rule["reached"])
    robots = [int(rule["wheels"][w]["robot"]) for w in working]
    if not working:
        return 0, "never", "everywhere"
    if all(i > k for i in robots) or len(working) == 1:
        return 1, "never", "everywhere"
    if any(i <= k and robots.count(i) == 2 for i in robots):
        return 2, "always", ""
    sets = singular_sets(label, wheels, rule)
    if not sets:
        return 2, "always", ""
    return 2, "generic", _sets(working, rule, "A" in sets, "B" in sets)


__all__ = ["offset_row", "singular_sets", "zeroed_offsets", "OFF_AXLE"]
