"""Partial faults of a failure window (issue 10, item 5): a loss of effectiveness, a stuck motor.

A ``[[failures]]`` entry may add to its 0/1 ``pattern``

* ``effectiveness = { "2r" = 0.5 }``: that (working) wheel delivers that fraction of its command,
  tau_j = e_j u_j with 0 <= e_j <= 1;
* ``stuck = { "1l" = 3.0 }``: that wheel's motor delivers a constant torque (N m) whatever it is
  commanded; it counts as failed, so its digit in the pattern must be 0.

The bank stays the paper's 0/1 patterns: the plant receives tau = diag(sigma_true) u + tau_stuck,
where sigma_true is the pattern's digits times the effectiveness, and the monitor chooses among
the bank's laws as before; the window summary names the partial faults beside the pattern.
"""

from __future__ import annotations

from ..model.chain import Chain
from ..model.patterns import Pattern
from .tables import Table


def read_partial(t: Table, chain: Chain, pattern: Pattern) -> tuple[tuple[tuple[str, float], ...], ...]:
    """(effectiveness, stuck) of one [[failures]] entry, as (wheel, value) pairs in wheel order."""
    wheels = chain.wheels
    digit = dict(zip(wheels, pattern.sigma, strict=True))
    eff = t.child(t.get("effectiveness", {}), t.name("effectiveness"), wheels)
    effectiveness = []
    for w in (w for w in wheels if w in eff.data):
        value = eff.number(w, ge=0.0, example=0.5)
        if value > 1.0:
            raise eff.fail(w, "must be <= 1 (the fraction of its command the motor delivers); e.g. 0.5", value)
        if digit[w] == 0:
            raise eff.fail(w, f"wheel {w} is failed in pattern {pattern.label!r}; a loss of effectiveness is for "
                              "a working wheel (write 1 for it, or leave it out here)", value)
        effectiveness.append((w, value))
    st = t.child(t.get("stuck", {}), t.name("stuck"), wheels)
    stuck = []
    for w in (w for w in wheels if w in st.data):
        value = st.number(w, example=2.0, unit="N m")
        if digit[w] == 1:
            raise st.fail(w, f"a stuck motor does not follow its command, so wheel {w} is failed: write 0 for it in "
                             f"the pattern (now {pattern.label!r})", value)
        stuck.append((w, value))
    return tuple(effectiveness), tuple(stuck)


def true_gains(pattern: Pattern, effectiveness, wheels) -> tuple[float, ...]:
    """sigma_true per wheel: the pattern's digit times its effectiveness (19)-(20)."""
    eff = dict(effectiveness)
    return tuple(s * eff.get(w, 1.0) for w, s in zip(wheels, pattern.sigma, strict=True))


def stuck_torques(stuck, wheels) -> tuple[float, ...]:
    """The constant torque of each wheel (0 where its motor is not stuck)."""
    given = dict(stuck)
    return tuple(given.get(w, 0.0) for w in wheels)


def describe(effectiveness, stuck) -> str:
    """``"2r at 50 %, 1l stuck at 3 N m"`` (empty when the window has no partial fault)."""
    parts = [f"{w} at {100 * e:g} %" for w, e in effectiveness] + [f"{w} stuck at {v:g} N m" for w, v in stuck]
    return ", ".join(parts)


__all__ = ["read_partial", "true_gains", "stuck_torques", "describe"]
