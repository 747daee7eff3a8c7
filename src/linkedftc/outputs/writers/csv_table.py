"""trajectory.csv: the run's table as text, the public contract (:func:`~..result.csv_columns` first)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..columns import INTEGER_COLUMNS

if TYPE_CHECKING:
    from ..result import SimulationResult

#: The file this writer writes into a run folder.
FILE = "trajectory.csv"


def write_csv(res: SimulationResult, path: str | Path) -> Path:
    """trajectory.csv: the :func:`~linkedftc.outputs.result.csv_columns` first, then eta_c (v2_c,
    omega1_c) and the costs J_k; integer columns as %d, the rest as %.12g."""
    names, data = res.table()
    fmt = ["%d" if n in INTEGER_COLUMNS else "%.12g" for n in names]
    np.savetxt(path, data, fmt=fmt, delimiter=",", header=",".join(names), comments="")
    return Path(path)


def write(res: SimulationResult, folder: Path) -> list[Path]:
    """:data:`FILE` into the run folder ``folder``."""
    return [write_csv(res, folder / FILE)]
