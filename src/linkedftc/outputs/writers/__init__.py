"""The writers of a run folder, one module per format, and their registry :data:`FORMATS`.

A :class:`~linkedftc.outputs.result.SimulationResult` holds a run's data; the writers here turn
it into files: ``trajectory.csv`` (:mod:`.csv_table`), ``trajectory.npz`` (:mod:`.npz_table`),
``summary.json`` (:mod:`.summary_json`), ``trajectory.mat`` (:mod:`.mat_table`), the paper's
figures (:func:`~linkedftc.outputs.plots.plot_all`) and ``report.html``
(:func:`~linkedftc.outputs.report.write_run_report`, last: it reads the files before it).
:func:`save_run` writes the folder whole or not at all; ``SimulationResult.save`` calls it.

A new format is one module with a ``write(res, folder) -> list[Path]`` function and one entry
of :data:`FORMATS` (with the ``save_run`` option that turns it on, or None: always written).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ...errors import LinkedFTCError
from ..plots import plot_all
from ..report import write_run_report
from ..run_folder import RunFolder
from . import csv_table, mat_table, npz_table, summary_json

if TYPE_CHECKING:
    from ..result import SimulationResult


def _report(res: SimulationResult, folder: Path) -> list[Path]:
    """report.html, read from the files written before it (:mod:`linkedftc.outputs.report`)."""
    return [write_run_report(folder)]


@dataclass(frozen=True)
class Format:
    """One kind of file of a run folder."""

    #: What it writes, for messages and the README (e.g. ``"trajectory.csv"``).
    files: str
    #: ``write(res, folder)``: writes into the existing ``folder``, returns the paths written.
    write: Callable[[SimulationResult, Path], list[Path]]
    #: The keyword of :func:`save_run` that turns it on (``"mat"``, ``"plots"``); None: always.
    option: str | None = None


#: The formats of a run folder, in the order they are written (the report last: it reads the others).
FORMATS: dict[str, Format] = {
    "csv": Format("trajectory.csv", csv_table.write),
    "npz": Format("trajectory.npz", npz_table.write),
    "summary": Format("summary.json", summary_json.write),
    "mat": Format("trajectory.mat", mat_table.write, option="mat"),
    "figures": Format("fig*.png", plot_all, option="plots"),
    "report": Format("report.html", _report),
}


def write_run(res: SimulationResult, folder: Path, *, plots: bool = True, mat: bool = False) -> list[Path]:
    """Write the run's files into the existing ``folder`` (no swap; see :func:`save_run`): every
    format of :data:`FORMATS` whose option is on. Returns the paths written; a failed write is one
    :class:`~linkedftc.errors.LinkedFTCError` line."""
    options = {"plots": plots, "mat": mat}
    files: list[Path] = []
    try:
        for fmt in FORMATS.values():
            if fmt.option is None or options[fmt.option]:
                files += fmt.write(res, folder)
    except OSError as exc:
        raise LinkedFTCError(f"cannot write the results ({exc.strerror or exc}: {exc.filename}); "
                             "the output folder was left as it was") from None
    return files


def save_run(res: SimulationResult, folder: str | Path | RunFolder, *, plots: bool = True, mat: bool = False,
             force: bool = False) -> list[Path]:
    """Write what ``linkedftc simulate`` writes into ``folder``, whole or not at all:
    trajectory.csv, trajectory.npz, summary.json (with the resolved scenario), the figures
    (``plots``), trajectory.mat (``mat``) and report.html.  Returns the paths of the files written.

    ``folder`` is a path, or a :class:`~linkedftc.outputs.run_folder.RunFolder` that the
    caller has entered before the run (``linkedftc simulate`` does, so that a bad
    destination is refused before any work): the files then appear when the caller's
    ``with`` block ends.  ``force`` replaces a folder that an earlier linkedftc run wrote
    (it carries the marker ``.linkedftc-run``); any other existing, non-empty folder is
    refused.
    """
    if isinstance(folder, RunFolder):
        return [folder.out / f.name for f in write_run(res, folder.path, plots=plots, mat=mat)]
    with RunFolder(folder, force=force) as staging:
        files = save_run(res, staging, plots=plots, mat=mat)
    return files
