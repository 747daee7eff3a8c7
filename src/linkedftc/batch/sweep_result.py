"""The result of a sweep: typed, immutable data (the folder, the spec, the rows of runs.csv and
aggregate.csv, timings and counts).  The files themselves are written by the engine as the runs
finish (:mod:`linkedftc.batch.engine`, :mod:`linkedftc.batch.files`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .metrics import is_number_text

if TYPE_CHECKING:
    import pandas

    from .spec import SweepSpec


@dataclass(frozen=True)
class SweepResult:
    """What ``sweep(spec)`` returns once every run of the spec has a row."""

    #: The sweep folder (sweep.json, runs.csv, aggregate.csv, the figures and report.html).
    folder: Path
    #: The sweep's specification (the axes, the base scenario, the analysis).
    spec: SweepSpec = field(repr=False)
    #: One dict per run, as the rows of runs.csv (column -> value; numbers as text or float).
    rows: list[dict[str, Any]] = field(repr=False)
    #: One dict per parameter point, as the rows of aggregate.csv (statistics over its seeds).
    aggregate: list[dict[str, Any]] = field(repr=False)
    #: The wall-clock time of this invocation of the sweep, compilation included [s].
    wall_time: float = 0.0
    #: How many runs were done, failed, skipped, resumed... (sweep.json's ``counts``).
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def table(self) -> np.ndarray:
        """runs.csv as a structured NumPy array (numbers as float, the rest as str)."""
        return structured(self.rows)

    def to_pandas(self) -> pandas.DataFrame:
        """runs.csv as a pandas DataFrame (pandas is not a dependency: install it for this)."""
        import pandas as pd

        return pd.read_csv(self.folder / "runs.csv")


def structured(rows: list[dict[str, Any]]) -> np.ndarray:
    """``rows`` as a structured array: a column whose every cell is a number (or empty) is float
    (an empty cell NaN), any other an object column."""
    if not rows:
        return np.zeros(0)
    names = list(rows[0])
    numeric = {n: all(_isnum(r.get(n)) for r in rows) for n in names}
    dtype = [(n, float if numeric[n] else object) for n in names]
    return np.array([tuple(_cell(r.get(n), numeric[n]) for n in names) for r in rows], dtype=dtype)


def _cell(v: Any, numeric: bool) -> Any:
    """A value of the structured table: an empty cell of a numeric column is NaN."""
    if not numeric:
        return v
    return math.nan if v in (None, "") else float(v)


def _isnum(v: Any) -> bool:
    return v in (None, "") or is_number_text(v)
