"""The cache of compiled closed loops: shared libraries that are verified before they are mapped.

The folder is ``$LINKEDFTC_CACHE`` (default ``~/.cache/linkedftc``); what an entry is made from and
how its key is computed is :mod:`linkedftc.loop.compiled`'s business.

A cache entry heals itself.  Beside ``loop-<key>.so`` its record ``loop-<key>.json`` holds the
key, size and SHA-256 the library had when it was written; the library is mapped
(``ctypes.CDLL``) only when it matches its record, because mapping a file cut short crashes
the process with SIGBUS.  An entry that is missing its record, cut short, garbled or from
another key is rebuilt with one notice.  Writers hold ``loop-<key>.lock`` (so two processes
never compile the same entry twice) and replace the library, then its record, atomically, so a
reader without the lock never loads a half-written file: it sees a library that does not match
its record and waits for the lock.  A cache folder that cannot be written is not an error:
the loop is compiled into a private temporary folder, removed when the process ends, with one
notice saying how to make the cache stick (``LINKEDFTC_CACHE``).
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import json
import os
import re
import shutil
import tempfile
from pathlib import Path

from ..locks import FileLock


def cache_dir() -> Path:
    """The compiled-loop cache: $LINKEDFTC_CACHE, else $XDG_CACHE_HOME/linkedftc or ~/.cache/linkedftc."""
    env = os.environ.get("LINKEDFTC_CACHE")
    base = Path(env) if env else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "linkedftc"
    return base


ENTRY_NAME = re.compile(r"loop-([0-9a-f]{24})\.so")
_PRIVATE: dict = {}  # this process's fallback folder when the cache cannot be written: {"folder", "pid"}


class CacheNotWritable(Exception):
    """The cache folder refused a lock or a write (read-only, below a file, full, no permission)."""

    def __init__(self, folder: Path, exc: OSError):
        super().__init__(f"{folder}: {exc.strerror or exc}")
        self.folder, self.reason = folder, exc.strerror or str(exc)


def sha256_hex(data: bytes) -> str:
    """The SHA-256 of ``data`` as hex text."""
    return hashlib.sha256(data).hexdigest()


def _record_path(so: Path) -> Path:
    return so.with_suffix(".json")


def verify_entry(so: Path, key: str) -> tuple[str | None, str | None]:
    """``(problem, sha256)``: why the cache entry ``so`` must not be mapped, or its digest.

    problem "missing" means there is nothing to load (a cold cache: no notice); any other
    problem is damage; None means the library matches its record and may be mapped.
    """
    try:
        data = so.read_bytes()
    except FileNotFoundError:
        return "missing", None
    except OSError as exc:
        if not so.parent.is_dir():
            return "missing", None
        return f"unreadable: {exc.strerror or exc}", None
    try:
        record = json.loads(_record_path(so).read_text())
    except FileNotFoundError:
        return "no record of its size and hash", None
    except (OSError, ValueError):
        return "its record is unreadable", None
    if not isinstance(record, dict) or record.get("key") != key:
        return "its record belongs to another entry", None
    if len(data) != record.get("size"):
        return f"{len(data)} bytes, {record.get('size')} recorded", None
    sha = sha256_hex(data)
    if sha != record.get("sha256"):
        return "its SHA-256 differs from the one recorded", None
    return None, sha


def _atomic_write(path: Path, data: bytes) -> None:
    partial = path.with_name(f".{path.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")
    try:
        with open(partial, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(partial, path)
    except BaseException:
        with contextlib.suppress(OSError):
            partial.unlink()
        raise


def install_entry(so: Path, key: str, data: bytes) -> str:
    """Write ``data`` as the entry ``so`` and then its record, each atomically; its SHA-256.

    Raises :class:`CacheNotWritable` when the folder refuses the write.
    """
    sha = sha256_hex(data)
    try:
        so.parent.mkdir(parents=True, exist_ok=True)
        _atomic_write(so, data)
        record = {"key": key, "size": len(data), "sha256": sha}
        _atomic_write(_record_path(so), json.dumps(record, indent=1).encode())
    except OSError as exc:
        raise CacheNotWritable(so.parent, exc) from None
    return sha


@contextlib.contextmanager
def _entry_lock(folder: Path, key: str):
    """Hold ``loop-<key>.lock`` (waiting for it): one builder per entry across processes.

    Without fcntl (Windows) there is no lock: two processes may compile the same entry, and
    the atomic replace still keeps every read whole.
    """
    lock = FileLock(folder / f"loop-{key}.lock")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        lock.acquire(wait=True)
    except OSError as exc:
        raise CacheNotWritable(folder, exc) from None
    with lock:
        yield


def _private_folder() -> Path:
    """A folder of this process only, removed at exit (ctypes keeps its libraries mapped till then)."""
    if _PRIVATE.get("pid") != os.getpid():  # a forked child makes its own; it may reuse the parent's entries
        inherited = _PRIVATE.get("folder")
        folder = Path(tempfile.mkdtemp(prefix="linkedftc-loops-"))
        _PRIVATE.update(folder=folder, pid=os.getpid(), inherited=inherited)
        pid = os.getpid()
        atexit.register(lambda: shutil.rmtree(folder, ignore_errors=True) if os.getpid() == pid else None)
    return _PRIVATE["folder"]


def _private_candidates(name: str) -> list[Path]:
    return [Path(f) / name for f in (_PRIVATE.get("folder"), _PRIVATE.get("inherited")) if f]


def cached_loop(key: str, produce, load, log):
    """The verified cache entry ``key``, loaded with ``load(path, sha256) -> (loop, None) or (None,
    why)``; built with ``produce() -> bytes`` when missing or damaged.

    Raises what ``produce`` raises (RuntimeError, OSError) when building fails, and
    RuntimeError when the loader refuses even a freshly built library.
    """
    name = f"loop-{key}.so"
    so = cache_dir() / name
    for candidate in (so, *_private_candidates(name)):
        problem, sha = verify_entry(candidate, key)
        if problem is None:
            loop, refused = load(candidate, sha)
            if loop is not None:
                return loop
            problem = f"the loader refused it: {refused}"
            break
    else:
        problem, _ = verify_entry(so, key)
    data = None
    try:
        with _entry_lock(so.parent, key):
            again, sha = verify_entry(so, key)
            if again is None and not str(problem).startswith("the loader"):
                loop, refused = load(so, sha)  # another process built it while we waited
                if loop is not None:
                    return loop
                problem = f"the loader refused it: {refused}"
            data = produce()
            sha = install_entry(so, key, data)
            if problem != "missing":
                log(f"linkedftc: the cached loop {so} was damaged ({problem}); rebuilt it")
    except CacheNotWritable as exc:
        damage = "" if problem == "missing" else f"the cached loop {so} is damaged ({problem}) and "
        if "noticed" not in _PRIVATE:
            log(f"linkedftc: {damage}the cache folder {exc.folder} cannot be written ({exc.reason}); "
                "compiling into a temporary folder for this run only. To keep compiled loops, set "
                "LINKEDFTC_CACHE to a writable folder")
            _PRIVATE["noticed"] = True
        so = _private_folder() / name
        data = produce() if data is None else data
        try:
            sha = install_entry(so, key, data)
        except CacheNotWritable as exc2:
            raise RuntimeError(f"no writable folder for the compiled loop ({exc2})") from None
    if str(problem).startswith("the loader") and so == cache_dir() / name:
        so = _private_folder() / name  # the refused file stays mapped under this name: load under another
        sha = install_entry(so, key, data)
    loop, refused = load(so, sha)
    if loop is None:
        raise RuntimeError(f"the loader refused the freshly built {so}: {refused}")
    return loop
