"""Exclusive locks between processes: one lock file per resource, held with ``flock``.

Used for a sweep folder (``.sweep.lock``, refused at once when busy), a cache entry of the
compiled loop (``loop-<key>.lock``, waited for) and a run folder being written
(``.<name>.lock`` beside it, refused at once).  The kernel drops an ``flock`` when its holder
dies, however it dies, so a lock left behind by a killed process never blocks anybody.

The holder writes its pid into the file, so that a refusal can name it.  A lock file that is
removed on release (``remove=True``) is checked after locking to still be the file at
``path``: a process that opened the old file just before it was removed locks a file nobody
else sees, notices, and tries again.  Without ``fcntl`` (Windows) nothing is locked.
"""

from __future__ import annotations

import os
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]


class FileLock:
    """``FileLock(path).acquire(wait=False)``: True when held, False when another process holds it.

    Opening the file may raise ``OSError`` (a read-only or missing folder): callers turn it into
    their own message.
    """

    def __init__(self, path: Path | str, *, remove: bool = False):
        self.path, self.remove, self.fd = Path(path), remove, -1

    def acquire(self, wait: bool = False) -> bool:
        """Take the lock (``wait``: wait for it); False when another process holds it (``holder`` names it)."""
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            if fcntl is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
                except OSError:
                    self._holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "unknown"
                    os.close(fd)
                    return False
            if self.remove and not _same_file(fd, self.path):
                os.close(fd)  # removed by its last holder after we opened it: lock the new one
                continue
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            self.fd = fd
            return True

    @property
    def holder(self) -> str:
        """The pid recorded by the process that holds the lock (after a refused :meth:`acquire`)."""
        return getattr(self, "_holder", "unknown")

    def release(self) -> None:
        """Release the lock (closing the file releases it); a forked child may call it on its copy."""
        if self.fd < 0:
            return
        if self.remove:
            try:
                os.unlink(self.path)
            except OSError:
                pass
        os.close(self.fd)
        self.fd = -1

    def close_inherited(self) -> None:
        """In a forked child: drop the inherited descriptor without touching the file or the lock."""
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1

    def __enter__(self) -> FileLock:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _same_file(fd: int, path: Path) -> bool:
    try:
        a, b = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)
