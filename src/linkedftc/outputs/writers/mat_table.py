"""trajectory.mat: the run for MATLAB (``scipy.io.savemat``; the name rules in :mod:`..matlab`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ...model.generated import model_chain
from ...scenarios.faults import stuck_torques, true_gains
from ..columns import column_units
from ..matlab import cell, mat_name, mat_struct

if TYPE_CHECKING:
    from ..result import SimulationResult

#: The file this writer writes into a run folder.
FILE = "trajectory.mat"


def write_mat(res: SimulationResult, path: str | Path) -> Path:
    """trajectory.mat: every column as a variable (as in the CSV) and, for a MATLAB user,
    ``columns`` (cell), ``units`` (struct: column -> unit), ``bank`` (cell of '1011'-like
    patterns) with ``bank_sigma`` (laws x wheels), the true schedule ``failure_times`` and
    ``true_patterns`` with ``true_sigma``, the partial faults as ``true_gain`` (windows x
    wheels: each wheel's share of its command, the digit times its effectiveness) and
    ``stuck_torque`` (windows x wheels, N m), ``wheels`` (cell), ``switch_time`` and
    ``switch_law``, ``status`` (struct), ``scenario`` (struct; keys that are not MATLAB names
    as :func:`~linkedftc.outputs.matlab.mat_name` writes them, ``2l`` -> ``x2l``) and
    ``scenario_json`` (the exact scenario as text)."""
    from scipy.io import savemat

    names, data = res.table()
    sc = res.scenario
    units = column_units(res.structure)
    wheels = model_chain(sc.model).wheels
    out: dict[str, object] = {mat_name(n): data[:, i] for i, n in enumerate(names)}
    out.update(
        columns=cell(names), units={mat_name(n): units[n] for n in names}, wheels=cell(wheels),
        bank=cell(p.label for p in sc.bank), bank_sigma=np.array([p.sigma for p in sc.bank], dtype=float),
        failure_times=np.array([f.time for f in sc.failures]),
        true_patterns=cell(f.pattern.label for f in sc.failures),
        true_sigma=np.array([f.pattern.sigma for f in sc.failures], dtype=float),
        true_gain=np.array([true_gains(f.pattern, f.effectiveness, wheels) for f in sc.failures], dtype=float),
        stuck_torque=np.array([stuck_torques(f.stuck, wheels) for f in sc.failures], dtype=float),
        switch_time=res.events[:, 0] * sc.dt, switch_law=res.events[:, 1].astype(float) + 1,
        status={"code": float(res.status), "text": res.status_text,
                "time": float("nan") if res.t_fail is None else res.t_fail},
        scenario=mat_struct(sc.to_dict()), scenario_json=json.dumps(sc.to_dict()),
    )
    savemat(path, out, do_compression=True, long_field_names=True)
    return Path(path)


def write(res: SimulationResult, folder: Path) -> list[Path]:
    """:data:`FILE` into the run folder ``folder``."""
    return [write_mat(res, folder / FILE)]
