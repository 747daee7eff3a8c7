"""trajectory.npz: the run's table in NumPy's binary format, with units, switches and the scenario.

35x faster to write than the CSV and two thirds of its size (docs/choices.md); read back by
:meth:`~linkedftc.outputs.result.SimulationResult.load` and :mod:`linkedftc.outputs.run_reader`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..columns import INTEGER_COLUMNS, column_units

if TYPE_CHECKING:
    from ..result import SimulationResult

#: The file this writer writes into a run folder.
FILE = "trajectory.npz"
#: Version of the layout of trajectory.npz, stored in it (run_reader.NPZ_FORMAT_READ reads it).
NPZ_FORMAT = 1


def write_npz(res: SimulationResult, path: str | Path) -> Path:
    """trajectory.npz (uncompressed, read with ``np.load`` and no pickle): one array per
    column of the CSV (exact float64; the integer columns int16), and ``_columns``,
    ``_units``, ``_switch_step``, ``_switch_law`` (1-based), ``_scenario`` (JSON text of
    the scenario, as in summary.json) and ``_run`` (JSON: steps, status, backend...)."""
    names, data = res.table()
    units = column_units(res.structure)
    arrays = {n: data[:, i].astype(np.int16) if n in INTEGER_COLUMNS else data[:, i]
              for i, n in enumerate(names)}
    arrays.update(_format=np.array(NPZ_FORMAT), _columns=np.array(names),
                  _units=np.array([units[n] for n in names]),
                  _switch_step=res.events[:, 0].astype(np.int64),
                  _switch_law=res.events[:, 1].astype(np.int64) + 1,
                  _scenario=np.array(json.dumps(res.scenario.to_dict())),
                  _run=np.array(json.dumps(res.run_record())))
    path = Path(path)
    with open(path, "wb") as fh:  # a file object: np.savez would append .npz to another name
        np.savez(fh, **arrays)  # type: ignore[arg-type]
    return path


def write(res: SimulationResult, folder: Path) -> list[Path]:
    """:data:`FILE` into the run folder ``folder``."""
    return [write_npz(res, folder / FILE)]
