"""The files of a sweep folder, written so that no crash can leave one half-written.

* ``sweep.json`` and ``aggregate.csv`` are written whole to a temporary file and renamed over
  the old one (:func:`write_atomic`): a reader sees the old file or the new one, never a mix.
* ``runs.csv`` is append-only: one complete, synced line per run.  A line cut by a crash has
  no newline; it is cut off when the folder is opened again and its run is redone.
* ``.sweep.lock`` is held (``flock``) for the whole life of a sweep: a second process on the
  same folder is refused at once.  The kernel drops the lock when its holder dies, however it
  dies, so a lock left by a killed sweep never blocks.

Cells are plain text: floats as the shortest text that reads back to the same float
(``repr`` of a Python float, ``inf`` included), whole numbers as integers, a missing value
as an empty cell.  NumPy scalars are converted first (NumPy 2 writes ``np.float64(1.5)``).
"""

from __future__ import annotations

import csv
import io
import math
import numbers
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UsageError
from ..locks import FileLock

LOCK_NAME = ".sweep.lock"


def plain(v):
    """A NumPy scalar as the Python number (or bool, or str) it holds; anything else unchanged."""
    return v.item() if isinstance(v, np.generic) else v


def fmt(v) -> str:
    """One CSV cell (see the module docstring)."""
    v = plain(v)
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        v = float(v)
        return "" if math.isnan(v) else repr(v)
    return str(v)


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a synced temporary file renamed over it."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with tmp.open("w", newline="") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def csv_text(rows: list[dict]) -> str:
    """``rows`` as CSV text (a header from the first row's keys, cells as :func:`fmt` writes them); empty for no
    row."""
    if not rows:
        return ""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: fmt(v) for k, v in r.items()})
    return buf.getvalue()


def remove_stale_temporaries(folder: Path) -> None:
    """Temporary files of a writer that died before its rename: never read, removed."""
    for p in folder.glob(".*.tmp"):
        p.unlink(missing_ok=True)


class FolderInUse(UsageError):
    """Another process holds the sweep folder's lock."""


class SweepLock(FileLock):
    """The exclusive lock of a sweep folder, ``DIR/.sweep.lock`` (see :mod:`linkedftc.locks`)."""

    def __init__(self, folder: Path):
        super().__init__(folder / LOCK_NAME)
        try:
            held = self.acquire()
        except OSError as exc:
            raise UsageError(f"cannot write in {folder} ({exc.strerror}); choose another --out") from None
        if not held:
            raise FolderInUse(f"{folder} is in use by another sweep (pid {self.holder}); wait for it to end or stop "
                             f"it, then continue with `linkedftc sweep --resume {folder}`")

    def close(self) -> None:
        """Release the lock; a forked worker calls it on its inherited copy (the file stays:
        removing it would race with a new holder), so the lock dies with the parent."""
        self.release()


class RunsFile:
    """runs.csv: header once, then one complete line per run, appended and synced.

    Reading (the constructor) writes nothing; :meth:`open` cuts a torn last line and any
    repeated run id (kept once, the first row) and then appends.
    """

    def __init__(self, path: Path, cols: list[str]):
        self.path, self.cols = path, cols
        self.fh: Any = None
        self.done: dict[int, dict] = {}
        self._good = 0  # bytes of complete lines
        self._repeats = False
        if not path.exists():
            return
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise UsageError(f"{path}: cannot read it ({exc}); it is not a sweep's runs.csv: move it away, "
                             "or choose another --out") from None
        lines = text.splitlines(keepends=True)
        if not lines or not lines[0].endswith("\n"):
            return  # empty, or a header cut by a crash: rewritten
        if lines[0].rstrip("\r\n").split(",") != cols:
            raise UsageError(f"{path} has other columns than this sweep writes; it belongs to another spec")
        self._good = len(lines[0])
        for line in lines[1:]:
            if not line.endswith("\n"):
                break  # a line cut by a crash: dropped, the run is redone
            row = next(csv.DictReader(io.StringIO(lines[0] + line)))
            try:
                run_id = int(row["run_id"])
            except (TypeError, ValueError):
                raise UsageError(f"{path}: a row without a run id ({line.strip()[:60]!r}); it was edited by "
                                 "hand: remove that line, then resume") from None
            if run_id in self.done:
                self._repeats = True
            else:
                self.done[run_id] = row
            self._good += len(line)

    def open(self) -> None:
        """Open runs.csv for appending, first cutting a partial last line (or rewriting a file with repeated runs)."""
        if self._repeats:  # written by an older version without a lock: keep each run once
            write_atomic(self.path, ",".join(self.cols) + "\n" + "".join(
                _line([row[c] for c in self.cols]) for row in self.done.values()))
        elif self.path.exists():
            with self.path.open("r+") as fh:
                fh.truncate(self._good)
        self.fh = self.path.open("a", newline="")
        if self.path.stat().st_size == 0:
            self._write(self.cols)

    def _write(self, values: list) -> None:
        self.fh.write(_line(values))
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def append(self, row: dict) -> None:
        """Append one run's row (flushed and synced before it returns) and remember it as done."""
        cells = [fmt(row.get(c)) for c in self.cols]
        self._write(cells)
        self.done[int(row["run_id"])] = dict(zip(self.cols, cells, strict=True))

    def close(self) -> None:
        """Close runs.csv (nothing is lost: every row was synced when appended)."""
        if self.fh is not None:
            self.fh.close()
            self.fh = None


def _line(values: list) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()
