"""The kinematic tracking laws a model has, as its manifest lists them (``kinematic_laws``).

Each law supplies the dynamic laws (52) with eta_c and its exact derivative eta_c_dot
(derivation/laws/tracking_laws.py).  The runtime reads from here which functions compute them,
the names of the law's gains and states, how many reference derivatives it needs and which
point it tracks; the first law is the model's default.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The functions every law has (its eta_c and eta_c_dot); the paper's adds T_alpha and f_eta.
REQUIRED_ROLES = ("eta_c", "eta_c_dot")


@dataclass(frozen=True)
class Law:
    """One kinematic tracking law of a model."""

    name: str
    doc: str
    functions: dict  # role -> generated function name
    gains: tuple[str, ...]  # its gain inputs k (the dynamic laws' k4 comes after them)
    states: tuple[str, ...]  # its own states xi (empty: none)
    ref_order: int  # the reference derivatives it needs: 5 + 2 ref_order signals
    tracked_point: str
    tracked_heading: str  # the heading in q of the robot whose point is tracked
    cross_term: bool  # the paper's -T_alpha^T f_eta term of (52)
    gain_doc: str

    @classmethod
    def from_entry(cls, e: dict) -> Law:
        return cls(e["name"], e["doc"], dict(e["functions"]), tuple(e["gains"]), tuple(e["states"]),
                   int(e["ref_order"]), e["tracked_point"], e["tracked_heading"], bool(e["cross_term"]),
                   e.get("gain_doc", ""))

    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def is_paper(self) -> bool:
        return self.name == "paper"


def hurwitz_problem(coefficients) -> str | None:
    """Why s^n + c_{n-1} s^{n-1} + ... + c_0 (``coefficients`` = c_0..c_{n-1}) is not Hurwitz
    (None when every root has a negative real part)."""
    roots = np.roots([1.0, *reversed([float(c) for c in coefficients])])
    bad = [r for r in roots if r.real >= 0]
    if not bad:
        return None
    worst = max(bad, key=lambda r: r.real)
    shown = f"{worst.real:.3g}" + (f" {'+' if worst.imag >= 0 else '-'} {abs(worst.imag):.3g}i" if worst.imag else "")
    return f"the error dynamics have a root at {shown} (not Hurwitz: every root needs a negative real part)"


def pole_gains(n_gains: int, pole: float) -> tuple[float, ...]:
    """kappa_0..kappa_{n-1} of (s + pole)^n: every root of the error dynamics at -pole."""
    from math import comb

    return tuple(float(comb(n_gains, j) * pole ** (n_gains - j)) for j in range(n_gains))


def laws_problem(m: dict) -> str | None:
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
                and "cross_term" in e):
            return f"'kinematic_laws'[{i}] needs name, doc, functions, gains, states, ref_order, tracked_point"
        missing = [r for r in REQUIRED_ROLES if r not in fns] + [f for f in fns.values() if f not in names]
        if missing:
            return f"'kinematic_laws'[{i}] ({e['name']}): functions {missing} are not emitted"
    return None


__all__ = ["Law", "laws_problem", "hurwitz_problem", "pole_gains"]
