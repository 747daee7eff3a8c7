"""A run's output folder, written whole or not at all, and replaced only when linkedftc wrote it.

Everything is written into a hidden sibling ``.<name>.partial`` that becomes ``<name>`` only
when complete, so a failure, a full disk or a Ctrl-C leaves either the folder that was there
before or the new one, never half of one.  Each folder carries a marker file
:data:`MARKER` (a small JSON); ``force`` replaces an existing folder only when it has that
marker, because a folder without it may be anybody's (a thesis, a home directory).

:class:`RunFolder` checks the destination when it is made and creates the hidden sibling when
entered, so that an output folder below a file, on a read-only disk or otherwise not
creatable is refused at once, before any simulation work.

While a run writes, it holds the lock ``.<name>.lock`` beside the folder (removed when done):
a second run to the same folder is refused at once instead of mixing or replacing the first's
files, and the checks above are repeated under the lock.

A process killed at the worst moment (between the two renames that swap the folders) leaves
the old folder as ``.<name>.replaced``: the next :class:`RunFolder` of the same destination
puts it back first, and removes leftovers that carry the marker.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
from pathlib import Path
from typing import Literal

from .. import __version__
from ..errors import LinkedFTCError, UsageError
from ..interrupts import deferred_interrupts, raise_if_interrupted
from ..locks import FileLock

#: The marker file of a folder that linkedftc wrote.
MARKER = ".linkedftc-run"


class FolderBusy(UsageError):
    """Another process holds the lock of the output folder."""


def new_run_folder(stem: Path) -> RunFolder:
    """A fresh run folder, entered: ``stem``, else ``stem-2``, ``stem-3``, ... (runs started in the
    same second by several processes each get their own)."""
    for n in range(1, 1000):
        candidate = stem if n == 1 else stem.with_name(f"{stem.name}-{n}")
        if candidate.exists():
            continue
        try:
            return RunFolder(candidate).__enter__()
        except FolderBusy:
            continue
    raise UsageError(f"no free output folder next to {stem}; choose one with --out")


def is_run_folder(folder: Path) -> bool:
    """True when ``folder`` holds linkedftc's marker (a JSON object naming linkedftc)."""
    try:
        data = json.loads((folder / MARKER).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(data, dict) and data.get("tool") == "linkedftc"


def folder_kind(folder: Path) -> str:
    """What wrote a folder of linkedftc's, from its marker: ``"simulate"`` (also for markers older
    than the kinds), ``"export controller"``, ..."""
    try:
        data = json.loads((folder / MARKER).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return "simulate"
    kind = data.get("kind", "simulate") if isinstance(data, dict) else "simulate"
    return kind if isinstance(kind, str) else "simulate"


def _remove(path: Path) -> None:
    """Remove a folder of ours (it carries the marker) or an empty one; leave anything else."""
    if path.is_dir() and not path.is_symlink() and (is_run_folder(path) or not any(path.iterdir())):
        shutil.rmtree(path, ignore_errors=True)


class RunFolder:
    """``with RunFolder(out, force=...) as f:`` write into ``f.path``; on leaving the block
    without an exception the folder becomes ``out`` (replacing the old one), otherwise it is
    removed and ``out`` is left as it was."""

    def __init__(self, out: Path | str, *, force: bool = False, kind: str = "simulate"):
        self.out, self.force, self.kind = Path(out), force, kind
        self.path = self.out.parent / f".{self.out.name}.partial"
        self._replaced = self.out.parent / f".{self.out.name}.replaced"
        self._created: list[Path] = []
        self._lock = FileLock(self.out.parent / f".{self.out.name}.lock", remove=True)
        if self.out.parent.is_dir():  # what a killed run left is put right first, if nobody is writing
            with contextlib.suppress(OSError), deferred_interrupts():
                if self._lock.acquire():
                    self._heal()
                    self._lock.release()
        self._check()

    # --- before any work ----------------------------------------------------------------
    def _heal(self) -> None:
        """Undo what a killed run left: an old folder parked as .replaced, a stale .partial."""
        with contextlib.suppress(OSError):
            if not self.out.exists() and is_run_folder(self._replaced):
                os.rename(self._replaced, self.out)
            elif self.out.exists():
                _remove(self._replaced)

    def _check(self) -> None:
        out = self.out
        if out.name in ("", ".", ".."):
            raise UsageError(f"output folder {out}: name a folder, e.g. --out runs/my-run")
        for parent in (out, *out.parents):
            if parent.exists() or parent.is_symlink():
                if parent != out and not parent.is_dir():
                    raise UsageError(f"output folder {out}: {parent} is a file, not a folder; choose another --out")
                break
        if not out.exists():
            return
        if not out.is_dir():
            raise UsageError(f"output folder {out} is a file; choose a folder")
        if not any(out.iterdir()):
            return  # an empty folder: nothing to lose
        if not is_run_folder(out):
            raise UsageError(f"output folder {out} exists and was not written by linkedftc (it has no {MARKER}); "
                             "it is never replaced, not even with --force: choose another --out")
        if (kind := folder_kind(out)) != self.kind:  # a run is not replaced by an export, nor the other way
            raise UsageError(f"output folder {out} holds what `linkedftc {kind}` wrote, not `linkedftc {self.kind}`; "
                             "--force replaces only a folder of the same kind: choose another --out")
        if not self.force:
            raise UsageError(f"output folder {out} exists; choose another --out or pass --force to replace it")

    def __enter__(self) -> RunFolder:
        """Create the hidden sibling now: this is the probe that the destination is writable."""
        if self._lock.fd >= 0:
            return self  # entered already (see new_run_folder)
        try:
            with deferred_interrupts():
                self._make_parents()
                if not self._lock.acquire():
                    raise FolderBusy(f"output folder {self.out} is being written by another linkedftc run "
                                     f"(pid {self._lock.holder}); wait for it or choose another --out")
                self._heal()
                self._check()  # again, under the lock: another run may have finished meanwhile
                _remove(self.path)
                self.path.mkdir()
                self._write_marker(self.path)
        except OSError as exc:
            self._abort()
            why = exc.strerror or str(exc)
            raise UsageError(f"output folder {self.out}: cannot write there ({why}); "
                             "choose a writable place with --out") from None
        except BaseException:
            self._abort()
            raise
        return self

    def _make_parents(self) -> None:
        missing = [p for p in (self.out.parent, *self.out.parent.parents) if not p.exists()]
        for p in reversed(missing):
            try:
                p.mkdir()
            except FileExistsError:  # another run made it meanwhile (two runs into a new runs/): not ours
                continue
            self._created.append(p)

    def _write_marker(self, folder: Path) -> None:
        info = {"tool": "linkedftc", "version": __version__, "kind": self.kind,
                "written": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        (folder / MARKER).write_text(json.dumps(info) + "\n", encoding="utf-8")

    # --- after the work -----------------------------------------------------------------
    def __exit__(self, exc_type, exc, tb) -> Literal[False]:
        try:
            if exc_type is None:
                self._commit()
                return False
        except BaseException:
            self._abort()
            raise
        self._abort()
        return False

    def _commit(self) -> None:
        raise_if_interrupted()  # results of a run the user stopped are never moved into place
        try:
            with deferred_interrupts():
                if not self.out.exists():
                    os.rename(self.path, self.out)
                else:
                    os.rename(self.out, self._replaced)
                    try:
                        os.rename(self.path, self.out)
                    except OSError:
                        os.rename(self._replaced, self.out)  # put the old folder back
                        raise
        except OSError as exc:
            raise LinkedFTCError(f"output folder {self.out}: cannot move the results into place "
                                 f"({exc.strerror or exc}); nothing was replaced") from None
        shutil.rmtree(self._replaced, ignore_errors=True)
        self._created.clear()
        self._lock.release()

    def _abort(self) -> None:
        with deferred_interrupts():
            if self._lock.fd >= 0:  # the staging folder is ours only while we hold the lock
                shutil.rmtree(self.path, ignore_errors=True)
            self._lock.release()
            for p in reversed(self._created):  # the parents this run made, if still empty
                with contextlib.suppress(OSError):
                    p.rmdir()
            self._created.clear()
