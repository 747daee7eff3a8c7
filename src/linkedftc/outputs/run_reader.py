"""Read a run folder back from its files: what ``linkedftc animate`` and the run report use.

:func:`read_run` needs only the folder that ``linkedftc simulate`` wrote (no scenario file,
no compiled loop): the marker :data:`~linkedftc.outputs.run_folder.MARKER`, ``summary.json``
(the resolved scenario, the failure windows) and the trajectory, from ``trajectory.npz``
(exact, with units and every switch) or, where that is missing, ``trajectory.csv`` (switches
then only as seen at the logging rate).  A folder that is not a run, or one written by a
version that lacked what is needed, is refused with one line naming the version and the fix.

Damaged files (a partial copy, an interrupted sync, flipped bytes): a ``trajectory.npz`` that
cannot be read whole (its zip structure, a CRC, an array cut short, columns of unequal
length) is replaced by an intact ``trajectory.csv`` beside it, with a one-line notice, and the
other way round; when neither is intact, or ``summary.json`` is damaged, the folder is refused
with one line naming the file and the fix (:class:`~linkedftc.errors.UsageError`, exit 2).

    >>> run = read_run("runs/paper")
    >>> run.t, run.column("x"), run.scenario["model"], run.law_segments()
"""

from __future__ import annotations

import json
import struct
import sys
import warnings
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import UsageError
from .metrics import law_segments
from .run_folder import MARKER

#: Version of the layout of a run folder, written as summary.json's "format" (absent: written
#: before the number existed, read when the keys below are there).
RUN_FORMAT = 1
#: Version of trajectory.npz's layout that this reader knows (writers/npz_table.NPZ_FORMAT writes it).
NPZ_FORMAT_READ = 1
#: What summary.json must hold for a report or an animation.
SUMMARY_KEYS = ("scenario", "status", "steps", "windows")
#: The data files of a run, in the order the report lists them.
DATA_FILES = ("trajectory.csv", "trajectory.npz", "summary.json", "trajectory.mat")
#: The animation ``linkedftc animate`` writes, first found first.
ANIMATIONS = ("animation.mp4", "animation.gif")


@dataclass(frozen=True)
class RunRecord:
    """A run folder as read from disk.  ``columns``: name -> array, in the CSV's order (the
    integer columns ``true_pattern`` and ``active_law`` as integers); ``switch_time`` [s] and
    ``switch_law`` (1-based) are every switch of the loop, or None when only the CSV was there."""

    path: Path
    summary: dict = field(repr=False)
    scenario: dict = field(repr=False)
    columns: dict[str, np.ndarray] = field(repr=False)
    units: dict[str, str] = field(repr=False)
    switch_time: np.ndarray | None = field(repr=False)
    switch_law: np.ndarray | None = field(repr=False)
    figures: tuple[Path, ...]
    version: str
    marker: dict = field(repr=False)

    @property
    def t(self) -> np.ndarray:
        """The logged times [s]."""
        return self.columns["t"]

    def column(self, name: str) -> np.ndarray:
        """The column ``name`` of the trajectory; one usage error line, naming the columns there are, if it has
        none."""
        try:
            return self.columns[name]
        except KeyError:
            raise UsageError(f"{self.path}: the trajectory has no column '{name}' (it has "
                             f"{', '.join(self.columns)})") from None

    @property
    def duration(self) -> float:
        """The simulated time: steps * dt (shorter than the scenario's duration if the run diverged)."""
        return self.summary["steps"] * self.scenario["dt"]

    @property
    def data_files(self) -> tuple[Path, ...]:
        """The data files of the folder that exist (trajectory.npz, trajectory.csv, ...)."""
        return tuple(self.path / n for n in DATA_FILES if (self.path / n).is_file())

    @property
    def animation(self) -> Path | None:
        """The folder's animation (MP4 or GIF), or None."""
        return next((self.path / n for n in ANIMATIONS if (self.path / n).is_file()), None)

    def law_segments(self) -> np.ndarray:
        """Rows (t_start, t_end, law) of the law in force (1-based) over [0, duration): exact
        from the recorded switches, else from the logged ``active_law``."""
        if self.switch_time is not None:
            dt = self.scenario["dt"]
            events = np.column_stack([np.rint(self.switch_time / dt), self.switch_law - 1]).astype(np.int64)  # type: ignore[list-item, operator]
            return law_segments(events.reshape(-1, 2), self.summary["steps"], dt)
        t, law = self.t, self.columns.get("active_law", np.zeros(0))
        if not len(t):
            return law_segments(np.zeros((0, 2), np.int64), self.summary["steps"], self.scenario["dt"])
        change = np.flatnonzero(np.diff(law) != 0) + 1
        starts = np.concatenate([[0.0], t[change]])
        ends = np.concatenate([starts[1:], [max(self.duration, float(t[-1]))]])
        return np.column_stack([starts, ends, np.concatenate([[law[0]], law[change]])]).astype(float)

    def load_scenario(self):
        """The run's scenario as a :class:`~linkedftc.scenarios.scenario.Scenario` (read strictly)."""
        from ..scenarios.scenario import load_scenario_dict

        return load_scenario_dict(self.scenario, str(self.path / "summary.json"))


def _fix(version: str) -> str:
    return (f"it was written by linkedftc {version}; re-run `linkedftc simulate` with this version "
            f"({__version__}) to get one")


def _read_json(path: Path, what: str) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise UsageError(f"{path}: cannot read {what} ({exc.strerror or exc}); "
                         "re-run `linkedftc simulate` to write the folder again") from None
    except (UnicodeDecodeError, ValueError) as exc:
        why = "it is empty" if not path.stat().st_size else _why(exc)
        raise UsageError(f"{path} is damaged or incomplete ({why}); copy the run folder again, or re-run "
                         "`linkedftc simulate` to write it again") from None
    if not isinstance(data, dict):
        raise UsageError(f"{path}: {what} is not a JSON object; re-run `linkedftc simulate` to write it again")
    return data


def _check_format(value, known: int, path: Path, version: str) -> None:
    if value is not None and (not isinstance(value, int) or value > known):
        raise UsageError(f"{path}: format {value}, written by linkedftc {version}, is newer than this "
                         f"linkedftc ({__version__}) reads; upgrade linkedftc to read it")


class DamagedFile(UsageError):
    """A data file of the run that cannot be read whole (cut short, bytes changed, empty)."""

    def __init__(self, path: Path, why: str):
        super().__init__(f"{path} is damaged or incomplete ({why}); copy the run folder again, or re-run "
                         "`linkedftc simulate` to write it again")
        self.path, self.why = path, why


#: What reading a damaged zip (trajectory.npz) can raise: its structure, a CRC, a short member.
_ZIP_ERRORS = (OSError, ValueError, EOFError, KeyError, IndexError, TypeError, RuntimeError, NotImplementedError,
               MemoryError, struct.error, zipfile.BadZipFile, zlib.error)


def _why(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text if len(text) <= 120 else text[:117] + "..."


def read_npz_arrays(path: Path) -> dict[str, np.ndarray]:
    """Every array of the ``trajectory.npz`` at ``path``, each member read whole (so every CRC is
    checked); :class:`DamagedFile` (one line naming the file and the fix) when it cannot be."""
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:  # closed even when np.load fails
            return {k: z[k] for k in z.files}
    except _ZIP_ERRORS as exc:
        raise DamagedFile(path, _why(exc)) from None


def _read_npz(path: Path, version: str) -> tuple[dict, dict, np.ndarray, np.ndarray]:
    arrays = read_npz_arrays(path)
    try:
        fmt = int(arrays["_format"]) if "_format" in arrays else None
    except (TypeError, ValueError) as exc:
        raise DamagedFile(path, f"_format: {_why(exc)}") from None
    _check_format(fmt, NPZ_FORMAT_READ, path, version)
    missing = [k for k in ("_format", "_columns", "_units", "_switch_step", "_switch_law") if k not in arrays]
    if missing:
        raise UsageError(f"{path} lacks {', '.join(missing)}: {_fix(version)}")
    names = [str(n) for n in np.atleast_1d(arrays["_columns"])]
    absent = [n for n in names if n not in arrays]
    if absent or len(np.atleast_1d(arrays["_units"])) != len(names):
        raise DamagedFile(path, f"the column{'s' * (len(absent) > 1)} {', '.join(absent)} listed but absent"
                          if absent else "a unit per column expected")
    columns = {n: arrays[n] for n in names}
    _check_columns(path, columns)
    if arrays["_switch_step"].shape != arrays["_switch_law"].shape or arrays["_switch_step"].ndim != 1:
        raise DamagedFile(path, "the switching events are not pairs of step and law")
    units = dict(zip(names, (str(u) for u in np.atleast_1d(arrays["_units"])), strict=True))
    return columns, units, arrays["_switch_step"], arrays["_switch_law"]


def _check_columns(path: Path, columns: dict[str, np.ndarray]) -> None:
    """Every column one-dimensional and as long as the others, the time finite and increasing."""
    lengths = {c.shape for c in columns.values()}
    if len(lengths) > 1 or any(len(s) != 1 for s in lengths):
        raise DamagedFile(path, "its columns are not of one length")
    t = columns.get("t")
    if t is not None and len(t) and (not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0)):
        raise DamagedFile(path, "its time column is not increasing")


def _read_csv(path: Path, version: str) -> dict[str, np.ndarray]:
    try:
        with path.open(encoding="utf-8") as fh:
            header = fh.readline()
            names = header.strip().split(",")
            if not header:
                raise ValueError("it is empty")
            if not header.endswith("\n") and "t" in names:
                raise ValueError("it ends inside its header")
            with warnings.catch_warnings():  # a header and no row: a run that logged nothing
                warnings.simplefilter("ignore", UserWarning)
                data = np.loadtxt(fh, delimiter=",", ndmin=2)
    except UnicodeDecodeError as exc:
        raise DamagedFile(path, f"not UTF-8 text at byte {exc.start}") from None
    except ValueError as exc:  # without NumPy's advice to its own callers ("; use `usecols` to ...")
        raise DamagedFile(path, _why(ValueError(str(exc).partition("; use `usecols`")[0]))) from None
    except OSError as exc:
        raise UsageError(f"{path}: cannot read it ({exc.strerror or exc}); re-run `linkedftc simulate` to write it "
                         "again") from None
    if "t" not in names:
        if not header.strip():
            raise DamagedFile(path, "it is empty")
        raise UsageError(f"{path} is not a trajectory.csv of linkedftc: {_fix(version)}")
    if len(data) and data.shape[1] != len(names):
        raise DamagedFile(path, f"{data.shape[1]} values a row for {len(names)} columns")
    data = data.reshape(-1, len(names))
    columns = {n: data[:, i].astype(np.int64) if n in ("true_pattern", "active_law") else data[:, i]
               for i, n in enumerate(names)}
    _check_columns(path, columns)
    return columns


def _check_length(path: Path, columns: dict[str, np.ndarray], summary: dict) -> None:
    """A trajectory cut at a row boundary reads well: its last time must reach the run's end
    (``steps * dt``, less one logging interval)."""
    t, sc = columns.get("t"), summary["scenario"]
    interval = (sc.get("logging") or {}).get("interval") if isinstance(sc.get("logging"), dict) else None
    if t is None or not isinstance(interval, int | float) or not summary["steps"]:
        return
    end = summary["steps"] * sc["dt"]
    last = float(t[-1]) if len(t) else 0.0
    if last < end - interval - 2 * sc["dt"] - 1e-9 * end:
        raise DamagedFile(path, f"it ends at t = {last:g} s; the run logged until {end:g} s")


def _notice(line: str) -> None:
    print(f"linkedftc: notice: {line}", file=sys.stderr)


def _read_trajectory(path: Path, summary: dict, version: str, notice) -> tuple:
    """(columns, units, switch_time, switch_law) from trajectory.npz, else trajectory.csv; a
    damaged one is replaced by an intact other with a notice (see the module's docstring)."""
    npz, csv = path / "trajectory.npz", path / "trajectory.csv"
    damaged = None
    if npz.is_file():
        try:
            columns, units, steps, laws = _read_npz(npz, version)
            _check_length(npz, columns, summary)
            return columns, units, steps.astype(float) * summary["scenario"]["dt"], laws.astype(np.int64)
        except DamagedFile as exc:
            if not csv.is_file():
                raise
            damaged = exc
    if csv.is_file():
        try:
            columns = _read_csv(csv, version)
            _check_length(csv, columns, summary)
        except DamagedFile as exc:
            if damaged is not None:
                raise UsageError(f"{path}: both trajectory files are damaged or incomplete (trajectory.npz: "
                                 f"{damaged.why}; trajectory.csv: {exc.why}); copy the run folder again, or "
                                 "re-run `linkedftc simulate` to write it again") from None
            raise
        if damaged is not None:
            notice(f"{npz} is damaged or incomplete ({damaged.why}); read trajectory.csv instead (switches only "
                   "as logged)")
        return columns, {}, None, None
    raise UsageError(f"{path} has neither trajectory.npz nor trajectory.csv; re-run `linkedftc simulate`")


def _check_summary(summary: dict, path: Path) -> None:
    """The types of what summary.json must hold, so that a damaged one is one line, not a traceback."""
    kinds: dict[str, type | tuple[type, ...]] = {"scenario": dict, "status": (dict, int), "steps": int, "windows": list}
    wrong = [k for k, kind in kinds.items() if not isinstance(summary[k], kind) or isinstance(summary[k], bool)]
    if not wrong and not (summary["steps"] >= 0 and isinstance(summary["scenario"].get("dt"), int | float)
                          and not isinstance(summary["scenario"].get("dt"), bool) and summary["scenario"]["dt"] > 0):
        wrong = ["steps" if summary["steps"] < 0 else "scenario.dt"]
    if wrong:
        raise UsageError(f"{path} is damaged ({', '.join(wrong)} not what linkedftc writes); copy the run folder "
                         "again, or re-run `linkedftc simulate` to write it again")


def read_run(path, notice=None) -> RunRecord:
    """The run in folder ``path``; :class:`~linkedftc.errors.UsageError` (one line) when it is
    not a run folder, lacks what this version needs or is damaged.  ``notice(line)`` hears that a
    damaged trajectory file was replaced by its intact sibling (default: a line on stderr)."""
    path = Path(path)
    if not path.is_dir():
        what = "does not exist" if not path.exists() else "is a file, not a folder"
        raise UsageError(f"{path} {what}; give a folder that `linkedftc simulate` wrote")
    marker_path = path / MARKER
    marker = _read_json(marker_path, MARKER) if marker_path.is_file() else {}
    if marker.get("tool") == "linkedftc" and (kind := marker.get("kind", "simulate")) != "simulate":
        raise UsageError(f"{path} is not a run folder: `linkedftc {kind}` wrote it; give a folder that "
                         "`linkedftc simulate` wrote")
    if marker.get("tool") != "linkedftc":
        hint = " (a sweep folder: open its report.html)" if (path / "sweep.json").is_file() else ""
        raise UsageError(f"{path} is not a run folder of linkedftc (no {MARKER} marker){hint}; "
                         "give a folder that `linkedftc simulate` wrote")
    summary_path = path / "summary.json"
    if not summary_path.is_file():
        raise UsageError(f"{path} has no summary.json (not a complete run); re-run `linkedftc simulate` to write it")
    summary = _read_json(summary_path, "summary.json")
    version = str((summary.get("versions") or {}).get("linkedftc") or marker.get("version") or "of unknown version")
    _check_format(summary.get("format"), RUN_FORMAT, summary_path, version)
    missing = [k for k in SUMMARY_KEYS if k not in summary]
    if missing:
        raise UsageError(f"{summary_path} lacks {', '.join(repr(k) for k in missing)}: {_fix(version)}")
    _check_summary(summary, summary_path)
    columns, units, switch_time, switch_law = _read_trajectory(path, summary, version, notice or _notice)
    if "t" not in columns:
        raise UsageError(f"{path}: the trajectory has no time column: {_fix(version)}")
    figures = tuple(sorted(p for p in path.glob("*.png") if p.is_file()))
    return RunRecord(path=path, summary=summary, scenario=summary["scenario"], columns=columns, units=units,
                     switch_time=switch_time, switch_law=switch_law, figures=figures, version=version,
                     marker=marker)

