"""Reading a file that the user named (a scenario, a sweep spec, a model description) safely.

A path on the command line may be anything: a FIFO (the read would block forever), a device
(``/dev/zero`` is read until memory runs out), a folder, a file of gigabytes.  Such a file is
refused before anything is read, with one line naming the path, what it is and the fix:
:func:`read_user_text` takes only a regular file of at most :data:`MAX_USER_FILE_BYTES`.

The check is not fooled by a file that changes under it: the file is opened without blocking
(a FIFO put in its place after the check does not block the open), checked again on the
open descriptor, and read no further than the bound.

    >>> text = read_user_text("my-scenario.toml", "scenario file")
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import UsageError

#: The largest scenario, sweep spec or model description read: 1 MiB.  The shipped ones are
#: under 5 KB; a text file of a megabyte is a mistake (a log, a data file named by accident).
MAX_USER_FILE_BYTES = 1 << 20

#: What the first line calls a file that is not a regular one, by its st_mode kind.
_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def _size_text(n: int) -> str:
    return f"{n / (1 << 20):.1f} MiB" if n >= 1 << 20 else f"{n:,} bytes"


def check_user_file(path: str | Path, what: str, *, limit: int = MAX_USER_FILE_BYTES) -> os.stat_result:
    """The stat of ``path`` when it is a regular file of at most ``limit`` bytes; else
    :class:`~linkedftc.errors.UsageError`, one line: "``what`` PATH: is a FIFO ...; give ...".
    Nothing is opened or read."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise UsageError(f"{what} {path}: not found; check the path") from None
    except OSError as exc:
        raise UsageError(f"{what} {path}: cannot read it ({exc.strerror or exc})") from None
    _check_stat(st, path, what, limit)
    return st


def _check_stat(st: os.stat_result, path, what: str, limit: int) -> None:
    if not stat.S_ISREG(st.st_mode):
        raise UsageError(f"{what} {path}: is {_kind(st.st_mode)}, not a regular file; give a text file")
    if st.st_size > limit:
        raise UsageError(f"{what} {path}: is {_size_text(st.st_size)}, more than the {_size_text(limit)} "
                         f"limit for a {what}; is it the file you meant?")


def read_user_bytes(path: str | Path, what: str, *, limit: int = MAX_USER_FILE_BYTES) -> bytes:
    """The bytes of the regular file ``path`` (at most ``limit``; see :func:`check_user_file`)."""
    check_user_file(path, what, limit=limit)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise UsageError(f"{what} {path}: cannot read it ({exc.strerror or exc})") from None
    try:
        _check_stat(os.fstat(fd), path, what, limit)  # the file opened is the file checked
        chunks, n = [], 0
        while n <= limit:
            chunk = os.read(fd, min(1 << 16, limit + 1 - n))
            if not chunk:
                break
            chunks.append(chunk)
            n += len(chunk)
    except OSError as exc:
        raise UsageError(f"{what} {path}: cannot read it ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if n > limit:  # it grew while read (or its size was not what stat said, as in /proc)
        raise UsageError(f"{what} {path}: is more than the {_size_text(limit)} limit for a {what}; "
                         "is it the file you meant?")
    return b"".join(chunks)


def read_user_text(path: str | Path, what: str, *, limit: int = MAX_USER_FILE_BYTES) -> str:
    """The UTF-8 text of the regular file ``path`` of at most ``limit`` bytes, checked before it is
    read; :class:`~linkedftc.errors.UsageError` (one line naming ``what``, the path and the fix)
    for a missing file, a folder, a FIFO, a device, a socket, a file too large or not UTF-8."""
    data = read_user_bytes(path, what, limit=limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UsageError(f"{what} {path}: is not UTF-8 text (byte {exc.start}); give a text file") from None
