"""Actuator failure patterns sigma, eqs. (19)-(21), for the wheels of any chain.

A motor that loses its power produces no torque: tau = sigma u (19) with sigma =
diag{sigma_j} over the model's wheels (robot 1 first: 1r, 1l, 2r, 2l for two robots) and
sigma_j = 0 when motor j fails, 1 otherwise (20).  A pattern is compensable when
rank(B_bar sigma) = 2 (21); whether that holds everywhere, generically (off a singular set of
configurations) or never was decided by the derivation and is read here from the manifest's
``redundancy`` table, never recomputed, and so is the reason a pattern cannot be compensated.

Patterns are written in three interchangeable ways (:func:`parse_pattern`), for the wheels of
the model (its manifest's ``chain.wheels``):

* one digit per wheel, 1 = healthy, 0 = failed: ``"0111"`` (sigma_1r sigma_1l sigma_2r sigma_2l);
* a list of those digits: ``[0, 1, 1, 1]``;
* the failed wheels by name: ``"1r"``, ``"1r,2l"``, or ``"none"`` for no failure.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

from ..errors import GeneratedFilesError, UsageError
from .chain import Chain
from .generated import model_folder, regenerate_hint
from .redundancy_rule import rule_row


def _how(wheels: tuple[str, ...]) -> str:
    n = len(wheels)
    digits = " ".join(f"sigma_{w}" for w in wheels)
    example = "0" + "1" * (n - 1)
    return (f'write {n} digits {digits} (1 = healthy, 0 = failed) like "{example}", a list like '
            f'[{", ".join(example)}], or the failed wheels like "{wheels[0]},{wheels[-1]}" or "none"')


@dataclass(frozen=True, order=True)
class Pattern:
    """One failure pattern matrix sigma (20), stored as its diagonal in the order of ``wheels``."""

    sigma: tuple[int, ...]
    #: The model's wheels, in the order of sigma (they name the digits; not compared).
    wheels: tuple[str, ...] = field(compare=False, repr=False)

    def __post_init__(self) -> None:
        s, w = tuple(self.sigma), tuple(self.wheels)
        if len(s) != len(w) or not s or any(type(v) is not int or v not in (0, 1) for v in s):
            raise ValueError(f"Pattern.sigma must be {len(w)} 0/1 ints ({', '.join(w)}), got {self.sigma!r}")
        object.__setattr__(self, "sigma", s)
        object.__setattr__(self, "wheels", w)

    @classmethod
    def from_label(cls, label: str, wheels: tuple[str, ...]) -> Pattern:
        """``Pattern.from_label("0111", wheels)``; use :func:`parse_pattern` for user input."""
        return cls(tuple(int(c) for c in label), wheels)

    @classmethod
    def none_failed(cls, wheels: tuple[str, ...]) -> Pattern:
        """sigma = I: every motor works."""
        return cls((1,) * len(wheels), wheels)

    @property
    def label(self) -> str:
        """One digit per wheel, e.g. ``"0111"`` (as in the manifest's redundancy table)."""
        return "".join(str(v) for v in self.sigma)

    @property
    def failed(self) -> tuple[str, ...]:
        """Names of the failed motors, e.g. ``("1r", "2l")``; empty for no failure."""
        return tuple(w for w, v in zip(self.wheels, self.sigma, strict=True) if v == 0)

    @property
    def working(self) -> tuple[str, ...]:
        """Names of the motors that still work."""
        return tuple(w for w, v in zip(self.wheels, self.sigma, strict=True) if v == 1)

    @property
    def healthy(self) -> bool:
        """Whether no wheel has failed."""
        return not self.failed

    def describe(self) -> str:
        """The paper's wording (Section 4.1): ``"no failure"``, ``"τ1r fails"``, ``"τ1r, τ2r fail"``."""
        if not self.failed:
            return "no failure"
        names = ", ".join(f"τ{w}" for w in self.failed)
        return f"{names} {'fails' if len(self.failed) == 1 else 'fail'}"

    def __str__(self) -> str:
        return self.label


def parse_pattern(value: object, where: str, wheels: tuple[str, ...]) -> Pattern:
    """Read a pattern of the model with ``wheels``, written as ``"0111"``, ``[0, 1, 1, 1]``,
    ``"1r,2l"`` or ``"none"``.  ``where`` names the key in error messages (e.g.
    ``"scenario paper.toml: bank[2]"``).
    """
    wheels = tuple(wheels)
    n = len(wheels)
    if isinstance(value, Pattern):
        if value.wheels != wheels:
            raise UsageError(f"{where} = {value.label!r}: a pattern of the wheels {', '.join(value.wheels)}, "
                             f"but this model's are {', '.join(wheels)}; {_how(wheels)}")
        return value
    if isinstance(value, str):
        text = value.strip()
        if re.fullmatch(r"[01]+", text):
            if len(text) == n:
                return Pattern.from_label(text, wheels)
            raise UsageError(f"{where} = {value!r}: {len(text)} digits, but the model has {n} wheels; {_how(wheels)}")
        if text.lower() in ("none", "healthy"):
            return Pattern.none_failed(wheels)
        tokens = [t for t in re.split(r"[,\s+]+", text.lower()) if t]
        names = [t.removeprefix("τ").removeprefix("tau").removeprefix("_") for t in tokens]
        if names and all(m in wheels for m in names):
            if len(set(names)) != len(names):
                raise UsageError(f"{where} = {value!r}: a wheel is named twice; name each failed wheel once")
            return Pattern(tuple(0 if w in names else 1 for w in wheels), wheels)
        bad = [t for t, m in zip(tokens, names, strict=True) if m not in wheels]
        what = f"unknown wheel {bad[0]!r} (wheels: {', '.join(wheels)})" if bad else "not a failure pattern"
        raise UsageError(f"{where} = {value!r}: {what}; {_how(wheels)}")
    if isinstance(value, list | tuple):
        if len(value) == n and all(type(v) is int and v in (0, 1) for v in value):
            return Pattern(tuple(value), wheels)
        raise UsageError(f"{where} = {value!r}: a list pattern needs exactly {n} 0/1 integers (one per wheel); "
                         f"{_how(wheels)}")
    raise UsageError(f"{where} = {value!r}: not a failure pattern ({type(value).__name__}); {_how(wheels)}")


def compensability(pattern: Pattern, manifest: dict[str, Any]) -> tuple[int, str, str]:
    """``(rank, kind, singular_set)`` of ``pattern`` from the derivation's redundancy table (21).

    ``kind`` is ``"always"`` (rank(B_bar sigma) = 2 everywhere), ``"generic"`` (rank 2 except
    on ``singular_set``) or ``"never"``; ``rank`` is the generic rank.
    """
    for row in manifest.get("redundancy", ()):
        if row["sigma"] == pattern.label:
            return int(row["rank"]), str(row["compensable"]), str(row["singular_set"])
    if "redundancy_rule" in manifest:  # a long chain: every pattern from its structure (redundancy_rule.py)
        return rule_row(pattern.label, pattern.wheels, manifest["redundancy_rule"])
    model = manifest.get("model", "?")
    raise GeneratedFilesError(
        f"generated manifest of model '{model}' has no redundancy entry for sigma = {pattern.label}; "
        f"{regenerate_hint(model_folder(model))}"
    )


def noncompensable_reason(pattern: Pattern, row: tuple[int, str, str], chain: Chain) -> str:
    """Why a pattern is not compensable, from its row ``(rank, kind, singular_set)`` of the
    redundancy table (21), in words (Remark 1), for an error message."""
    rank, _, singular_set = row
    eta = chain.eta
    where = " everywhere" if singular_set == "everywhere" else (f" on {singular_set}" if singular_set else "")
    head = f"rank(B_bar sigma) = {rank} < {len(eta)}{where} in (21)"
    if not pattern.working:
        return f"{head} (every motor failed: no torque at all)"
    if rank == 0:
        return f"{head} ({pattern.describe()}: the other motors do not act on {', '.join(eta)})"
    if len(pattern.working) == 1:
        return f"{head} (only τ{pattern.working[0]} works: one torque cannot drive {' and '.join(eta)} independently)"
    lost = [i for i in range(1, chain.n_robots + 1) if not set(chain.wheels_of(i)) & set(pattern.working)]
    what = (f"both Robot {lost[0]} wheels failed" if len(lost) == 1 else
            f"both wheels of Robots {', '.join(map(str, lost))} failed" if lost else pattern.describe())
    return f"{head} ({what}: the other motors cannot drive {' and '.join(eta)} independently)"
