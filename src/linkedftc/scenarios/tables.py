"""Strict reading of one TOML table: typed values, bounds, unknown keys.

Scenarios and sweep specs are both read through :class:`Table`.  Every mistake becomes a
one-line :class:`~linkedftc.errors.UsageError` that names the kind of file and the file, the
key and the fix, e.g.
``scenario paper.toml: [switching] T_min = 0.0: must be > 0; e.g. T_min = 0.01`` or
``sweep gains.toml: [monte_carlo] unknown key 'seed' (did you mean 'seeds'?); valid keys: seeds, seed_start``.
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Iterable
from typing import Any

from ..errors import UsageError

MISSING = object()


def closest(key: str, valid: Iterable[str]) -> str | None:
    """The valid key closest to ``key`` (difflib), or None when nothing is close."""
    match = difflib.get_close_matches(key, list(valid), n=1, cutoff=0.5)
    return match[0] if match else None


def suggest(key: str, valid: Iterable[str]) -> str:
    """``" (did you mean 'k1'?)"`` or ``""``."""
    match = closest(key, valid)
    return f" (did you mean '{match}'?)" if match else ""


def is_number(value: object) -> bool:
    """Ints and floats (numpy scalars included); bool is not a number."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and type(value).__name__ != "bool_"


def is_integer(value: object) -> bool:
    """Whether ``value`` is an integer number (not a bool)."""
    return isinstance(value, numbers.Integral) and is_number(value)


def _table_holding(data: dict[str, Any], key: str) -> str | None:
    """The name of the table of ``data`` (one level down) that holds ``key``, if one does."""
    return next((name for name, value in data.items() if isinstance(value, dict) and key in value), None)


class Table:
    """One TOML table being read; ``where`` is ``""`` (top level), ``"[gains]"``, ``"[[failures]][1]"``;
    ``kind`` (``"scenario"``, ``"sweep"``) and ``source`` (the file) begin every message."""

    def __init__(self, data: object, where: str, source: str, keys: Iterable[str] | None = None, *,
                 kind: str = "scenario"):
        self.where, self.source, self.kind = where, source, kind
        self.origin = f"{kind} {source}"
        if not isinstance(data, dict):
            raise UsageError(
                f"{self.origin}: {where or 'the file'} must be a table of key = value pairs, "
                f"got {type(data).__name__} {data!r}"
            )
        self.data = data
        if keys is not None:
            self.expect(keys)

    def expect(self, keys: Iterable[str]) -> None:
        """Refuse any key not in ``keys``, suggesting the closest valid one."""
        keys = list(keys)
        for key in self.data:
            if key not in keys:
                raise self.unknown(key, keys)

    def unknown(self, key: object, keys: Iterable[str], listing: str | None = None) -> UsageError:
        """``unknown key 'k5' (did you mean 'k4'?); valid keys: k1, k2, k3, k4`` (or ``listing``
        in place of the list, where the valid keys are too many to list)."""
        keys = list(keys)
        inside = f"{self.where} " if self.where else ""
        listing = f"valid keys: {', '.join(keys)}" if listing is None else listing
        return UsageError(f"{self.origin}: {inside}unknown key '{key}'{suggest(str(key), keys)}; {listing}")

    def name(self, key: str) -> str:
        """``key`` as the user wrote it, with the table it is under."""
        return f"{self.where} {key}" if self.where else key

    def fail(self, key: str, problem: str, value: object = MISSING) -> UsageError:
        """The usage error naming the file, the key, the value given (if any) and the problem with its fix."""
        shown = "" if value is MISSING else f" = {value!r}"
        return UsageError(f"{self.origin}: {self.name(key)}{shown}: {problem}")

    def fail_whole(self, problem: str) -> UsageError:
        """A mistake of the table as a whole (no single key is at fault)."""
        inside = f"{self.where}: " if self.where else ""
        return UsageError(f"{self.origin}: {inside}{problem}")

    def child(self, data: object, where: str, keys: Iterable[str] | None = None) -> Table:
        """Another table of the same file, e.g. the inline table ``[noise.std]``."""
        return Table(data, where, self.source, keys, kind=self.kind)

    def get(self, key: str, default: object = MISSING, example: object = "...") -> object:
        """The value of ``key``, or ``default``; a missing required key is an error with an ``example`` (and the
        table it was found in)."""
        if key in self.data:
            return self.data[key]
        if default is MISSING:
            under = f" under {self.where}" if self.where else ""
            if not self.where and (table := _table_holding(self.data, key)) is not None:
                raise self.fail(key, f"missing at the top of the file: it is inside [{table}] (every key after a "
                                     f"[{table}] header belongs to that table); move {key} = ... above the first "
                                     "[table]")
            raise self.fail(key, f"missing; add {key} = {example}{under}")
        return default

    def number(self, key: str, default: object = MISSING, *, gt: float | None = None,
               ge: float | None = None, example: object = "...", unit: str = "") -> float:
        """A finite float (ints accepted), optionally ``> gt`` or ``>= ge``."""
        value = self.get(key, default, example)
        fix = f"; e.g. {key} = {example}" if example != "..." else ""
        unit = f" ({unit})" if unit else ""
        if not is_number(value):
            raise self.fail(key, f"must be a number, not {type(value).__name__}{fix}", value)
        x = float(value)  # type: ignore[arg-type]
        if not math.isfinite(x):
            raise self.fail(key, f"must be finite{fix}", value)
        if gt is not None and not x > gt:
            raise self.fail(key, f"must be > {gt:g}{unit}{fix}", value)
        if ge is not None and not x >= ge:
            raise self.fail(key, f"must be >= {ge:g}{unit}{fix}", value)
        return x

    def integer(self, key: str, default: object = MISSING, *, ge: int | None = None,
                example: object = "...") -> int:
        """The integer ``key`` (or ``default``), checked to be >= ``ge``."""
        value = self.get(key, default, example)
        if not is_integer(value):
            what = type(value).__name__
            raise self.fail(key, f"must be an integer, not {what}; e.g. {key} = {example}", value)
        if ge is not None and int(value) < ge:  # type: ignore[call-overload]
            raise self.fail(key, f"must be >= {ge}; e.g. {key} = {example}", value)
        return int(value)  # type: ignore[call-overload, no-any-return]

    def string(self, key: str, default: object = MISSING, *, example: object = '"..."') -> str:
        """The string ``key`` (or ``default``)."""
        value = self.get(key, default, example)
        if not isinstance(value, str):
            raise self.fail(key, f"must be a string (in quotes), not {type(value).__name__}; "
                                 f"e.g. {key} = {example}", value)
        return value

    def boolean(self, key: str, default: object = MISSING) -> bool:
        """The boolean ``key`` (or ``default``)."""
        value = self.get(key, default, "false")
        if not isinstance(value, bool):
            raise self.fail(key, f"must be true or false, not {type(value).__name__}", value)
        return value

    def array(self, key: str, example: object = "[...]") -> list[Any]:
        """The non-empty array ``key`` (required)."""
        value = self.get(key, MISSING, example)
        if not isinstance(value, list):
            what = type(value).__name__
            raise self.fail(key, f"must be an array, not {what}; e.g. {key} = {example}", value)
        if not value:
            raise self.fail(key, f"must not be empty; e.g. {key} = {example}", value)
        return value

    def table(self, key: str, keys: Iterable[str] | None = None, *, required: bool = False,
              example: str = "") -> Table:
        """The sub-table ``[key]`` (an empty one when absent and not required)."""
        if key not in self.data and required:
            raise UsageError(f"{self.origin}: [{key}] missing; add a [{key}] table{example}")
        return self.child(self.data.get(key, {}), f"[{key}]", keys)
