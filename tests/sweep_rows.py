"""Reading a sweep folder's runs.csv in tests: the rows, and the rows two sweeps must share."""

from __future__ import annotations

import csv
from pathlib import Path

#: The only columns of runs.csv that differ between two identical runs.
TIMING = ("steps_per_s", "wall_time_s")


def write_file(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def read_runs(folder: Path) -> list[dict]:
    with (folder / "runs.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def comparable(folder: Path) -> list[dict]:
    """runs.csv by run id, without the timing columns."""
    ordered = sorted(read_runs(folder), key=lambda r: int(r["run_id"]))
    return [{k: v for k, v in r.items() if k not in TIMING} for r in ordered]
