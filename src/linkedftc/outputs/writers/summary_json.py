"""summary.json: the run's record (scenario, provenance, status, per-window metrics, verdict)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ...scenarios.provenance import parameter_record
from ..run_reader import RUN_FORMAT

if TYPE_CHECKING:
    from ..result import SimulationResult

#: The file this writer writes into a run folder.
FILE = "summary.json"


def summary(res: SimulationResult) -> dict[str, Any]:
    """The content of summary.json: the scenario and every value's source, notices, versions,
    status, steps and timings, switches, the per-window metrics, the slip check and the verdict."""
    sc = res.scenario
    return {
        "format": RUN_FORMAT,
        "scenario": sc.to_dict(),
        "parameters": parameter_record(sc),  # every value with its unit and source (scenarios/provenance.py)
        "notices": list(sc.notices),
        "versions": {"linkedftc": res.version, **versions()},
        "status": {"code": res.status, "text": res.status_text, "time": res.t_fail},
        "steps": res.steps,
        "backend": res.backend,
        "wall_time_s": res.wall_time,
        "loop_time_s": res.loop_time,
        "steps_per_s": res.steps_per_second,
        "n_switches": int(len(res.events)),
        "dominant_sequence": res.dominant_sequence,
        "windows": res.windows,
        **({"slip": res.slip} if res.slip is not None else {}),
        "verdict": res.verdict,
    }


def versions() -> dict[str, str]:
    """The versions of CasADi and NumPy that ran (summary.json's ``versions``, with linkedftc's)."""
    import casadi
    import numpy

    return {"casadi": str(casadi.__version__), "numpy": numpy.__version__}  # type: ignore[attr-defined]  # not in CasADi's stubs


def json_default(o: object) -> object:
    """``json.dumps``'s ``default``: NumPy scalars and arrays as Python numbers and lists."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def write_summary(res: SimulationResult, path: str | Path) -> Path:
    """summary.json at ``path``: :func:`summary`, indented by 2, with a final newline."""
    Path(path).write_text(json.dumps(summary(res), indent=2, default=json_default) + "\n")
    return Path(path)


def write(res: SimulationResult, folder: Path) -> list[Path]:
    """:data:`FILE` into the run folder ``folder``."""
    return [write_summary(res, folder / FILE)]
