"""Actuator failure patterns sigma, eqs. (19)-(21).

A motor that loses its power produces no torque: tau = sigma u (19) with
sigma = diag{sigma_1r, sigma_1l, sigma_2r, sigma_2l} and sigma_j = 0 when motor j fails, 1
otherwise (20).  A pattern is compensable when rank(B_bar sigma) = 2 (21); whether that
holds everywhere, generically (off a singular set of configurations) or never was decided
by the derivation and is read here from the manifest's ``redundancy`` table, never
recomputed.

Patterns are written in three interchangeable ways (:func:`parse_pattern`):

* four digits sigma_1r sigma_1l sigma_2r sigma_2l, 1 = healthy, 0 = failed: ``"0111"``;
* a list of those digits: ``[0, 1, 1, 1]``;
* the failed wheels by name: ``"1r"``, ``"1r,2l"``, or ``"none"`` for no failure.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .errors import GeneratedFilesError, UsageError

#: Wheel names in the order of sigma (and of tau, u): Robot 1 right/left, Robot 2 right/left.
WHEELS: tuple[str, str, str, str] = ("1r", "1l", "2r", "2l")

_HOW = (
    'write 4 digits sigma_1r sigma_1l sigma_2r sigma_2l (1 = healthy, 0 = failed) like "0111", '
    'a list like [0, 1, 1, 1], or the failed wheels like "1r,2l" or "none"'
)


@dataclass(frozen=True, order=True)
class Pattern:
    """One failure pattern matrix sigma (20), stored as its diagonal in the order 1r, 1l, 2r, 2l."""

    sigma: tuple[int, int, int, int]

    def __post_init__(self) -> None:
        s = tuple(self.sigma)
        if len(s) != 4 or any(type(v) is not int or v not in (0, 1) for v in s):
            raise ValueError(f"Pattern.sigma must be four 0/1 ints (1r, 1l, 2r, 2l), got {self.sigma!r}")
        object.__setattr__(self, "sigma", s)

    @classmethod
    def from_label(cls, label: str) -> Pattern:
        """``Pattern.from_label("0111")``; use :func:`parse_pattern` for user input."""
        return cls(tuple(int(c) for c in label))  # type: ignore[arg-type]

    @property
    def label(self) -> str:
        """The four digits, e.g. ``"0111"`` (as in the manifest's redundancy table)."""
        return "".join(str(v) for v in self.sigma)

    @property
    def failed(self) -> tuple[str, ...]:
        """Names of the failed motors, e.g. ``("1r", "2l")``; empty for no failure."""
        return tuple(w for w, v in zip(WHEELS, self.sigma, strict=True) if v == 0)

    @property
    def working(self) -> tuple[str, ...]:
        """Names of the motors that still work."""
        return tuple(w for w, v in zip(WHEELS, self.sigma, strict=True) if v == 1)

    @property
    def healthy(self) -> bool:
        return not self.failed

    def describe(self) -> str:
        """The paper's wording (Section 4.1): ``"no failure"``, ``"τ1r fails"``, ``"τ1r, τ2r fail"``."""
        if not self.failed:
            return "no failure"
        names = ", ".join(f"τ{w}" for w in self.failed)
        return f"{names} {'fails' if len(self.failed) == 1 else 'fail'}"

    def __str__(self) -> str:
        return self.label


HEALTHY = Pattern((1, 1, 1, 1))


def parse_pattern(value: object, where: str) -> Pattern:
    """Read a pattern written as ``"0111"``, ``[0, 1, 1, 1]``, ``"1r,2l"`` or ``"none"``.

    ``where`` names the key in error messages (e.g. ``"scenario paper.toml: bank[2]"``).
    """
    if isinstance(value, Pattern):
        return value
    if isinstance(value, str):
        text = value.strip()
        if re.fullmatch(r"[01]{4}", text):
            return Pattern.from_label(text)
        if text.lower() in ("none", "healthy"):
            return HEALTHY
        tokens = [t for t in re.split(r"[,\s+]+", text.lower()) if t]
        names = [t.removeprefix("τ").removeprefix("tau").removeprefix("_") for t in tokens]
        if names and all(n in WHEELS for n in names):
            if len(set(names)) != len(names):
                raise UsageError(f"{where} = {value!r}: a wheel is named twice; name each failed wheel once")
            return Pattern(tuple(0 if w in names else 1 for w in WHEELS))  # type: ignore[arg-type]
        bad = [t for t, n in zip(tokens, names, strict=True) if n not in WHEELS]
        what = f"unknown wheel {bad[0]!r} (wheels: {', '.join(WHEELS)})" if bad else "not a failure pattern"
        raise UsageError(f"{where} = {value!r}: {what}; {_HOW}")
    if isinstance(value, list | tuple):
        if len(value) == 4 and all(type(v) is int and v in (0, 1) for v in value):
            return Pattern(tuple(value))  # type: ignore[arg-type]
        raise UsageError(f"{where} = {value!r}: a list pattern needs exactly four 0/1 integers; {_HOW}")
    raise UsageError(f"{where} = {value!r}: not a failure pattern ({type(value).__name__}); {_HOW}")


def compensability(pattern: Pattern, manifest: dict) -> tuple[int, str, str]:
    """``(rank, kind, singular_set)`` of ``pattern`` from the derivation's redundancy table (21).

    ``kind`` is ``"always"`` (rank(B_bar sigma) = 2 everywhere), ``"generic"`` (rank 2 except
    on ``singular_set``) or ``"never"``; ``rank`` is the generic rank.
    """
    for row in manifest.get("redundancy", ()):
        if row["sigma"] == pattern.label:
            return int(row["rank"]), str(row["compensable"]), str(row["singular_set"])
    from .generated import model_folder, regenerate_hint

    model = manifest.get("model", "?")
    raise GeneratedFilesError(
        f"generated manifest of model '{model}' has no redundancy entry for sigma = {pattern.label}; "
        f"{regenerate_hint(model_folder(model))}"
    )


def noncompensable_reason(pattern: Pattern, rank: int) -> str:
    """Why rank(B_bar sigma) < 2 (21), in words (Remark 1), for an error message."""
    s1r, s1l, s2r, s2l = pattern.sigma
    if not any(pattern.sigma):
        return "every motor failed: no torque at all"
    if s1r == s1l == 0:
        return "both Robot 1 wheels failed: nothing can turn omega1"
    if s2r == s2l == 0 and s1r + s1l == 1:
        return f"only τ{pattern.working[0]} works: one torque cannot drive v2 and omega1 independently"
    return f"rank(B_bar sigma) = {rank} < 2"

