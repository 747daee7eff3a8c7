"""Compile the closed-loop step to C, cache the shared library, run the time loop in C.

The step function's C code (CasADi codegen) and ``loop.c`` are compiled with the system
C compiler into ``$LINKEDFTC_CACHE`` (default ``~/.cache/linkedftc``).  The file name is a
hash of everything the C code is made from — the loop structure, the SHA-256 of every file
in generated/, the runtime sources that compose the step, ``loop.c`` — and of the compiler,
its flags and the CasADi version, so a warm cache skips code generation as well as
compilation.  Without a working C compiler, :class:`VirtualMachineLoop` runs the same step
in CasADi's virtual machine, with a one-line notice.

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
import ctypes
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import asdict
from pathlib import Path

import casadi as ca
import numpy as np

from .closed_loop import STATUS_NON_FINITE, LoopStructure, build_step
from .generated import load_model
from .locks import FileLock

HERE = Path(__file__).resolve().parent
#: -fno-math-errno lets sin and cos of one angle fuse into sincos; -fno-semantic-interposition
#: inlines CasADi's helpers instead of calling them through the PLT (7 % fewer instructions
#: per step, counted with callgrind).  No -ffast-math: the divergence test relies on NaN.
CFLAGS = ("-O3", "-fPIC", "-shared", "-fno-math-errno", "-fno-semantic-interposition")
#: Sources whose change must invalidate the cache of compiled loops.
SOURCES = ("closed_loop.py", "monitors.py", "reference.py", "loop.c", "compiled.py")


def cache_dir() -> Path:
    env = os.environ.get("LINKEDFTC_CACHE")
    base = Path(env) if env else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "linkedftc"
    return base


def find_compiler() -> str | None:
    for cc in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cc and shutil.which(cc):
            return shutil.which(cc)
    return None


def structure_key(st: LoopStructure, cc: str) -> str:
    h = hashlib.sha256(json.dumps(asdict(st), sort_keys=True).encode())
    h.update(json.dumps(load_model(st.model).manifest["files"], sort_keys=True).encode())
    for name in SOURCES:
        h.update((HERE / name).read_bytes())
    h.update(" ".join((cc, *CFLAGS, ca.__version__)).encode())
    return h.hexdigest()[:24]


class CompiledLoop:
    """The C time loop of one :class:`LoopStructure`, loaded with ctypes.

    ``sha256`` is the digest the library was verified against (None when loaded unverified);
    a sweep sends it along with the library's bytes so that a worker can check what it got.
    """

    def __init__(self, st: LoopStructure, so_path: Path, sha256: str | None = None):
        self.structure, self.path, self.sha256 = st, so_path, sha256
        self.lib = ctypes.CDLL(str(so_path))
        f = self.lib.lf_run
        dp, lp = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_long)
        f.restype = ctypes.c_long
        f.argtypes = [dp, ctypes.c_long, dp, dp, ctypes.c_long, ctypes.c_long, ctypes.c_long, ctypes.c_double,
                      ctypes.c_long, dp, ctypes.c_long, lp, lp, ctypes.c_long, lp, ctypes.POINTER(ctypes.c_int)]
        self.backend = "compiled C"

    def run(self, x, P, U, i0, dt, log_every, n_log):
        """Advance ``x`` (in place) over len(U) steps; returns (steps, status, logs, events)."""
        n = U.shape[0]
        x = np.ascontiguousarray(x, dtype=float)
        U = np.ascontiguousarray(U, dtype=float)
        P = np.ascontiguousarray(P, dtype=float)
        logs = np.empty((n // log_every + 2, n_log))
        events = np.empty((n + 1, 2), dtype=np.int_)
        n_logs, n_events, status = ctypes.c_long(0), ctypes.c_long(0), ctypes.c_int(0)
        dp = ctypes.POINTER(ctypes.c_double)
        lp = ctypes.POINTER(ctypes.c_long)
        done = self.lib.lf_run(
            x.ctypes.data_as(dp), x.size, P.ctypes.data_as(dp), U.ctypes.data_as(dp), U.shape[1], n, i0, dt,
            log_every, logs.ctypes.data_as(dp), n_log, ctypes.byref(n_logs), events.ctypes.data_as(lp),
            events.shape[0], ctypes.byref(n_events), ctypes.byref(status),
        )
        return x, done, status.value, logs[: n_logs.value], events[: n_events.value]


class VirtualMachineLoop:
    """The same step in CasADi's virtual machine (no C compiler); a chunk per call.

    It stops where loop.c stops: at the first step flagged by the step function (the geometric
    stops), or whose new state, or the row it logs, is not finite (tested here in NumPy).
    """

    backend = "CasADi virtual machine"

    def __init__(self, st: LoopStructure):
        self.structure, self.step = st, build_step(st)
        self._maps: dict[int, ca.Function] = {}

    def run(self, x, P, U, i0, dt, log_every, n_log):
        n = U.shape[0]
        F = self._maps.get(n) or self._maps.setdefault(n, self.step.mapaccum("chunk", n))
        t = (i0 + np.arange(n)) * dt
        X, logs, flags = (np.array(v) for v in F(x, np.tile(np.asarray(P)[:, None], (1, n)), t[None, :], U.T))
        logged = (i0 + np.arange(n)) % log_every == 0
        non_finite = ~np.isfinite(X).all(axis=0) | (logged & ~np.isfinite(logs).all(axis=0))
        codes = np.where(flags[0] != 0, flags[0], np.where(non_finite, STATUS_NON_FINITE, 0))
        bad = np.flatnonzero(codes)
        done = int(bad[0]) if bad.size else n
        status = int(codes[done]) if bad.size else 0
        steps = i0 + np.arange(done)
        logs = logs[:, :done].T[steps % log_every == 0]
        sw = np.flatnonzero(flags[1, :done] != 0)
        X_all = np.column_stack([np.asarray(x, dtype=float), X[:, :done]])
        events = np.column_stack([i0 + sw, X_all[-2, sw + 1]]).astype(np.int_)
        return X_all[:, done].copy(), done, status, logs, events


def _codegen_and_compile(st: LoopStructure, cc: str) -> bytes:
    """The shared library of ``st``, built in a temporary folder; its bytes."""
    step = build_step(st)
    with tempfile.TemporaryDirectory(prefix="linkedftc-build-") as tmp:
        cg = ca.CodeGenerator("lf_step.c", {"with_header": False})
        cg.add(step)
        cg.generate(tmp + os.sep)
        shutil.copy(HERE / "loop.c", Path(tmp) / "loop.c")
        out = Path(tmp) / "loop.so"
        cmd = [cc, *CFLAGS, "lf_step.c", "loop.c", "-o", str(out), "-lm"]
        proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"C compilation failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
        return out.read_bytes()


# ------------------------------------------------------------------------ the cache entries
ENTRY_NAME = re.compile(r"loop-([0-9a-f]{24})\.so")
_PRIVATE: dict = {}  # this process's fallback folder when the cache cannot be written: {"folder", "pid"}


class CacheNotWritable(Exception):
    """The cache folder refused a lock or a write (read-only, below a file, full, no permission)."""

    def __init__(self, folder: Path, exc: OSError):
        super().__init__(f"{folder}: {exc.strerror or exc}")
        self.folder, self.reason = folder, exc.strerror or str(exc)


def _sha256(data: bytes) -> str:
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
    sha = _sha256(data)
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
    sha = _sha256(data)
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
        atexit.register(lambda: os.getpid() == pid and shutil.rmtree(folder, ignore_errors=True))
    return _PRIVATE["folder"]


def _private_candidates(name: str) -> list[Path]:
    return [Path(f) / name for f in (_PRIVATE.get("folder"), _PRIVATE.get("inherited")) if f]


def _load(st: LoopStructure, so: Path, sha: str | None):
    """The loaded loop, or the loader's one-line complaint."""
    try:
        return CompiledLoop(st, so, sha), None
    except (OSError, AttributeError) as exc:  # not a shared library, or one without lf_run
        return None, str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__


def cached_loop(st: LoopStructure, key: str, produce, log) -> CompiledLoop:
    """The verified cache entry ``key``; built with ``produce() -> bytes`` when missing or damaged.

    Raises what ``produce`` raises (RuntimeError, OSError) when building fails, and
    RuntimeError when the loader refuses even a freshly built library.
    """
    name = f"loop-{key}.so"
    so = cache_dir() / name
    for candidate in (so, *_private_candidates(name)):
        problem, sha = verify_entry(candidate, key)
        if problem is None:
            loop, refused = _load(st, candidate, sha)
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
            if again is None and not problem.startswith("the loader"):
                loop, refused = _load(st, so, sha)  # another process built it while we waited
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
    if problem.startswith("the loader") and so == cache_dir() / name:
        so = _private_folder() / name  # the refused file stays mapped under this name: load under another
        sha = install_entry(so, key, data)
    loop, refused = _load(st, so, sha)
    if loop is None:
        raise RuntimeError(f"the loader refused the freshly built {so}: {refused}")
    return loop


def get_loop(st: LoopStructure, log=lambda s: print(s, file=sys.stderr)):
    """The fastest available loop for ``st``: cached compiled C, freshly compiled C, or the VM."""
    cc = find_compiler()
    if cc is None:
        log("linkedftc: no C compiler found (set CC); running in CasADi's virtual machine (slower)")
        return VirtualMachineLoop(st)
    try:
        return cached_loop(st, structure_key(st, cc), lambda: _codegen_and_compile(st, cc), log)
    except (RuntimeError, OSError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        log(f"linkedftc: compiling the closed loop with {cc} failed ({first}); "
            "running in CasADi's virtual machine (slower)")
        return VirtualMachineLoop(st)


def worker_loop(st: LoopStructure, so_name: str, blob=None, log=lambda s: print(s, file=sys.stderr)):
    """A sweep worker's loop: the entry ``so_name`` that the parent compiled, verified before use.

    Where it is missing or damaged here, it is installed from ``blob`` — the library's bytes,
    or ``(bytes, sha256)`` with the digest the parent verified (bytes that do not match it are
    not used) — through the same checked write as any entry; without usable bytes the worker
    builds its own loop (:func:`get_loop`).
    """
    match = ENTRY_NAME.fullmatch(so_name)
    if match is None:
        raise RuntimeError(f"{so_name!r} is not the name of a compiled loop (loop-<24 hex digits>.so)")
    data, sha = blob if isinstance(blob, tuple) else (blob, None)
    if data is not None and sha is not None and _sha256(data) != sha:
        log(f"linkedftc: the bytes of {so_name} sent to this worker do not match their SHA-256; building the loop here")
        data = None
    if data is None:
        return get_loop(st, log=log)
    try:
        return cached_loop(st, match.group(1), lambda: data, log)
    except (RuntimeError, OSError) as exc:
        log(f"linkedftc: the compiled loop {so_name} sent to this worker cannot be used ({exc}); building it here")
        return get_loop(st, log=log)
