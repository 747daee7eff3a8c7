"""The kinematic tracking laws a model has, as its manifest describes them (``kinematic_laws``).

Each law supplies the dynamic laws (52) with eta_c and its exact derivative eta_c_dot
(derivation/laws/tracking_laws.py), and describes itself: the functions that compute them (by
role), its gains with their units, examples and the [gains] a new scenario starts from
(``defaults``), its shorthands (one value that stands for all its gains, e.g. the flat law's
``pole``: an emitted function computes the gains from it), the conditions its gains must meet
(of the kinds of :data:`CONDITION_KINDS`), whether it has the cross term of (52), how its error
is written, and where it holds.  The runtime reads all of it from here and knows no law by
name; the first law is the model's default.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

#: The functions every law has (its eta_c and eta_c_dot); a law with the cross term also T_alpha and f_eta.
REQUIRED_ROLES = ("eta_c", "eta_c_dot")
CROSS_TERM_ROLES = ("T_alpha", "f_eta")


def hurwitz_problem(coefficients: Sequence[float]) -> str | None:
    """Why s^n + c_{n-1} s^{n-1} + ... + c_0 (``coefficients`` = c_0..c_{n-1}) is not Hurwitz
    (None when every root has a negative real part)."""
    roots = np.roots([1.0, *reversed([float(c) for c in coefficients])])
    bad = [r for r in roots if r.real >= 0]
    if not bad:
        return None
    worst = max(bad, key=lambda r: r.real)
    shown = f"{worst.real:.3g}" + (f" {'+' if worst.imag >= 0 else '-'} {abs(worst.imag):.3g}i" if worst.imag else "")
    return f"the error dynamics have a root at {shown} (not Hurwitz: every root needs a negative real part)"


@dataclass(frozen=True)
class ConditionKind:
    """A kind of validity condition on some of a law's gains, as the manifest names it."""

    doc: str
    #: The bound each gain it names is read with (:meth:`linkedftc.scenarios.tables.Table.number`).
    bound: dict[str, float]
    #: Why the named gains' values together fail it (None: they meet it); None: the bound says all.
    problem: Callable[[Sequence[float]], str | None] | None = None


#: Every kind of condition a law may put on its gains (the manifest's ``conditions[].kind``).
CONDITION_KINDS: dict[str, ConditionKind] = {
    "positive": ConditionKind("every gain it names is > 0", {"gt": 0.0}),
    "hurwitz": ConditionKind("the gains it names, g_0..g_{n-1}, make s^n + g_{n-1} s^{n-1} + ... + g_0 Hurwitz",
                             {}, hurwitz_problem),
}


@dataclass(frozen=True)
class Condition:
    """One validity condition of a law: its kind, the gains it names (in order) and a hint for the fix."""

    kind: str
    gains: tuple[str, ...]
    hint: str = ""

    def problem(self, values: dict[str, float]) -> str | None:
        """Why the gains ``values`` (name -> value) fail this condition (None: they meet it)."""
        check = CONDITION_KINDS[self.kind].problem
        return check([values[g] for g in self.gains]) if check else None


@dataclass(frozen=True)
class Gain:
    """One gain of a law: its name, unit, what it is and an example value (for messages)."""

    name: str
    unit: str
    doc: str
    example: float  # as the manifest writes it (1 or 1.0), for messages


@dataclass(frozen=True)
class Shorthand:
    """A value that stands for all of a law's gains (``pole = 1.0``): ``size`` numbers, each
    ``> gt``, from which the law's function ``role`` computes its gains."""

    name: str
    size: int  # 1: one number; more: an array of that many
    unit: str
    doc: str
    role: str  # the law's function computing its gains from the value
    example: float | tuple[float, ...]
    gt: float | None = None


@dataclass(frozen=True)
class Law:
    """One kinematic tracking law of a model, as it describes itself."""

    name: str
    doc: str
    functions: dict[str, str]  # role -> generated function name
    gains: tuple[str, ...]  # its gain inputs k (the dynamic laws' k4 comes after them)
    states: tuple[str, ...]  # its own states xi (empty: none)
    ref_order: int  # the reference derivatives it needs: 5 + 2 ref_order signals
    tracked_point: str
    tracked_heading: str  # the heading in q of the robot whose point is tracked
    cross_term: bool  # the -T_alpha^T f_eta term of (52) (its functions T_alpha, f_eta)
    gain_doc: str
    gain_info: tuple[Gain, ...] = ()
    #: The [gains] a scenario starts from when it switches to this law (k4 aside).
    defaults: tuple[tuple[str, object], ...] = ()
    shorthands: tuple[Shorthand, ...] = ()
    conditions: tuple[Condition, ...] = ()
    error_cite: str = ""  # where its error coordinates come from (figure labels)
    heading_error: bool = True  # whether its error has a heading coordinate theta_N - theta_d
    applies: str = ""  # the chains it is derived for

    @classmethod
    def from_entry(cls, e: dict[str, Any]) -> Law:
        """The law of one checked entry of a manifest's ``kinematic_laws``."""
        err = e["error"]
        return cls(e["name"], e["doc"], dict(e["functions"]), tuple(e["gains"]), tuple(e["states"]),
                   int(e["ref_order"]), e["tracked_point"], e["tracked_heading"], bool(e["cross_term"]),
                   e.get("gain_doc", ""),
                   tuple(Gain(g["name"], g["unit"], g["doc"], g["example"]) for g in e["gain_info"]),
                   tuple(e["defaults"].items()),
                   tuple(Shorthand(s["name"], int(s["size"]), s["unit"], s["doc"], s["role"],
                                   tuple(s["example"]) if isinstance(s["example"], list) else float(s["example"]),
                                   s.get("gt")) for s in e["shorthands"]),
                   tuple(Condition(c["kind"], tuple(c["gains"]), c.get("hint", "")) for c in e["conditions"]),
                   err["cite"], bool(err["heading"]), e.get("applies", ""))

    @property
    def n_states(self) -> int:
        """The number of the law's own states xi."""
        return len(self.states)

    def gain(self, name: str) -> Gain:
        """The description of gain ``name``."""
        return next(g for g in self.gain_info if g.name == name)

    def shorthand(self, name: str) -> Shorthand | None:
        """The shorthand ``name`` (None: the law has none of that name)."""
        return next((s for s in self.shorthands if s.name == name), None)

    @property
    def shorthand_names(self) -> tuple[str, ...]:
        """The names of the law's gain shorthands (the keys [gains] may hold instead of its gains)."""
        return tuple(s.name for s in self.shorthands)

    def bound(self, gain: str) -> dict[str, float]:
        """The bound (``gt``/``ge``) gain ``gain`` is read with, from the conditions naming it."""
        out: dict[str, float] = {}
        for c in self.conditions:
            if gain in c.gains:
                out |= CONDITION_KINDS[c.kind].bound
        return out

    def condition_problem(self, values: dict[str, float]) -> tuple[Condition, str] | None:
        """The first condition the gains ``values`` fail, with why (None: they meet every one)."""
        for c in self.conditions:
            if (why := c.problem(values)) is not None:
                return c, why
        return None


def _entry_problem(e: dict[str, Any], names: list[str]) -> str | None:
    """What is wrong with the description of one law (None when usable)."""
    fns = e["functions"]
    missing = [r for r in REQUIRED_ROLES + (CROSS_TERM_ROLES if e["cross_term"] else ()) if r not in fns]
    missing += [f for f in fns.values() if f not in names]
    if missing:
        return f"functions {missing} are not emitted"
    info = e.get("gain_info")
    if not (isinstance(info, list) and [g.get("name") for g in info if isinstance(g, dict)] == e["gains"]
            and all({"unit", "doc", "example"} <= set(g) for g in info)):
        return "'gain_info' must describe each of its gains, in order (name, unit, doc, example)"
    shorthands = e.get("shorthands")
    if not (isinstance(shorthands, list) and all(
            isinstance(s, dict) and {"name", "size", "unit", "doc", "role", "example"} <= set(s)
            and s["role"] in fns for s in shorthands)):
        return "'shorthands' must be a list of {name, size, unit, doc, role (one of its functions), example}"
    conditions = e.get("conditions")
    if not (isinstance(conditions, list) and all(
            isinstance(c, dict) and c.get("kind") in CONDITION_KINDS and isinstance(c.get("gains"), list)
            and set(c["gains"]) <= set(e["gains"]) for c in conditions)):
        kinds = ", ".join(CONDITION_KINDS)
        return f"'conditions' must be a list of {{kind: one of {kinds}, gains: some of its gains}} (a newer linkedftc?)"
    keys = {*e["gains"], *(s["name"] for s in shorthands)}
    if not (isinstance(e.get("defaults"), dict) and set(e["defaults"]) <= keys):
        return "'defaults' must give some of its gains or shorthands"
    err = e.get("error")
    if not (isinstance(err, dict) and isinstance(err.get("cite"), str) and isinstance(err.get("heading"), bool)):
        return "'error' must be {cite: text, heading: true or false}"
    return None


def laws_problem(m: dict[str, Any]) -> str | None:
    """What is wrong with a manifest's ``kinematic_laws`` (None when usable)."""
    laws = m.get("kinematic_laws")
    if not isinstance(laws, list) or not all(isinstance(e, dict) for e in laws):
        return "'kinematic_laws' must be a list of laws (regenerate with `linkedftc derive`)"
    names = [f["name"] for f in m.get("functions", []) if isinstance(f, dict) and "name" in f]
    for i, e in enumerate(laws):
        fns = e.get("functions")
        if not (isinstance(e.get("name"), str) and isinstance(fns, dict) and isinstance(e.get("ref_order"), int)
                and isinstance(e.get("gains"), list) and isinstance(e.get("states"), list)
                and isinstance(e.get("tracked_point"), str) and isinstance(e.get("doc"), str)
                and isinstance(e.get("tracked_heading"), str)
                and isinstance(e.get("cross_term"), bool)):
            return f"'kinematic_laws'[{i}] needs name, doc, functions, gains, states, ref_order, tracked_point"
        if (why := _entry_problem(e, names)) is not None:
            return f"'kinematic_laws'[{i}] ({e['name']}): {why}"
    return None


__all__ = ["Law", "Gain", "Shorthand", "Condition", "ConditionKind", "CONDITION_KINDS", "laws_problem",
           "hurwitz_problem"]
