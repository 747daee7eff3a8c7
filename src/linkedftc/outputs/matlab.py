"""trajectory.mat: a run as MATLAB variables (``scipy.io.savemat``, read back by ``loadmat``).

MATLAB names must start with a letter and hold only letters, digits and underscores; SciPy
silently drops a struct field that does not (the wheel keys ``2l`` of a partial fault were
lost so).  Every key of the scenario is therefore written as MATLAB's own
``matlab.lang.makeValidName`` writes it: ``2l`` -> ``x2l``, ``a-b`` -> ``a_b``
(:func:`mat_name`); the exact scenario is also kept as text (``scenario_json``).

A TOML array of tables becomes a struct of arrays (``failures.time``, ``failures.pattern``);
when the tables have different keys (a window with ``effectiveness`` among windows without),
a key that some lack is a cell with an empty matrix in their place, so that every window keeps
its position.  A missing value (None) is an empty matrix.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

import numpy as np

_VALID = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")


def mat_name(key: str) -> str:
    """``key`` as a MATLAB name (as ``matlab.lang.makeValidName``): invalid characters become
    ``_``, and a name that does not start with a letter gets the prefix ``x``."""
    if _VALID.match(key):
        return key
    name = re.sub(r"[^A-Za-z0-9_]", "_", key)
    return name if name[:1].isalpha() else f"x{name}"


def cell(items: Iterable[object]) -> np.ndarray:
    """A MATLAB cell array for savemat (of strings, or of any values)."""
    items = list(items)
    out = np.empty(len(items), dtype=object)
    out[:] = items
    return out


def _empty() -> np.ndarray:
    return np.zeros((0, 0))


def mat_struct(value: object) -> object:
    """A TOML-shaped value for savemat: tables -> structs (keys made MATLAB names), arrays of
    strings -> cells, arrays of numbers -> double arrays, arrays of tables -> a struct of arrays
    (see the module's docstring), None -> an empty matrix."""
    if value is None:
        return _empty()
    if isinstance(value, dict):
        return _unique_fields({mat_name(str(k)): mat_struct(v) for k, v in value.items()}, value)
    if isinstance(value, list | tuple):
        if value and all(isinstance(v, dict) for v in value):
            keys = list(dict.fromkeys(k for v in value for k in v))
            return _unique_fields({mat_name(str(k)): _column([v.get(k) for v in value], all(k in v for v in value))
                                   for k in keys}, dict.fromkeys(keys))
        if all(isinstance(v, str) for v in value):
            return cell(value)
        if _numeric(value):
            try:
                return np.array(value, dtype=float)  # numbers, or a rectangular table of them: a matrix
            except ValueError:
                pass  # ragged
        return cell(mat_struct(v) for v in value)
    return value


def _numeric(value: object) -> bool:
    """Numbers only, at any depth of nested lists."""
    if isinstance(value, list | tuple):
        return all(_numeric(v) for v in value)
    return isinstance(value, int | float)


def _column(values: list[object], complete: bool) -> object:
    """One key of an array of tables: a double array or a cell of strings when every table has
    it with a number or a string, else a cell of the converted values (empty where absent)."""
    if complete and all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=float)
    if complete and all(isinstance(v, str) for v in values):
        return cell(values)
    return cell(mat_struct(v) for v in values)


def _unique_fields(fields: dict[str, object], original: dict[str, object]) -> dict[str, object]:
    """Refuse two keys that become one MATLAB name (silently merging them would lose one)."""
    if len(fields) != len(original):
        seen: dict[str, str] = {}
        for k in original:
            n = mat_name(str(k))
            if n in seen:
                raise ValueError(f"keys {seen[n]!r} and {k!r} are both written as the MATLAB name {n!r}")
            seen[n] = str(k)
    return fields
