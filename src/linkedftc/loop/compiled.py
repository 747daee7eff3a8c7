"""Compile the closed-loop step to C, cache the shared library, run the time loop in C.

The step function's C code (CasADi codegen) and ``loop.c`` are compiled with the system
C compiler into ``$LINKEDFTC_CACHE`` (default ``~/.cache/linkedftc``).  The file name is a
hash of everything the C code is made from — the loop structure, the SHA-256 of every file
in generated/ and the model's chain, the runtime sources that compose the step, ``loop.c`` — and of the compiler,
its flags and the CasADi version, so a warm cache skips code generation as well as
compilation.  Without a working C compiler, :class:`VirtualMachineLoop` runs the same step
in CasADi's virtual machine, with a one-line notice.
The cache itself, which verifies and heals its entries, is :mod:`linkedftc.loop.cache`.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import asdict
from pathlib import Path

import casadi as ca
import numpy as np

from ..model.generated import load_model
from .cache import ENTRY_NAME, cached_loop, sha256_hex
from .closed_loop import build_step
from .structure import STATUS_NON_FINITE, LoopStructure

HERE = Path(__file__).resolve().parent
#: -fno-math-errno lets sin and cos of one angle fuse into sincos; -fno-semantic-interposition
#: inlines CasADi's helpers instead of calling them through the PLT (7 % fewer instructions
#: per step, counted with callgrind).  No -ffast-math: the divergence test relies on NaN.
CFLAGS = ("-O3", "-fPIC", "-shared", "-fno-math-errno", "-fno-semantic-interposition")
#: The package linkedftc/ (this module is linkedftc/loop/compiled.py).
PACKAGE = HERE.parent
#: Sources whose change must invalidate the cache of compiled loops: every runtime file that
#: composes the step or its C code, relative to linkedftc/.  The generated functions it calls
#: are covered by the SHA-256 of their files (the manifest's ``files``), the chain it is laid
#: out for by the manifest's ``chain`` and ``measured_signals`` (:data:`MANIFEST_KEYS`).
SOURCES = ("loop/closed_loop.py", "loop/control.py", "loop/digital.py", "loop/plant.py", "loop/slip.py",
           "loop/structure.py", "loop/monitors.py", "loop/reference.py", "loop/loop.c", "loop/compiled.py",
           "loop/allocation.py", "model/chain.py", "model/laws.py")
#: The entries of a model's manifest that shape its compiled step.
MANIFEST_KEYS = ("files", "chain", "measured_signals", "parameters", "kinematic_laws")


def find_compiler() -> str | None:
    """The C compiler to use: $CC, else cc, gcc or clang on the PATH; None when there is none."""
    for cc in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cc and shutil.which(cc):
            return shutil.which(cc)
    return None


def structure_key(st: LoopStructure, cc: str) -> str:
    """The cache key of a closed loop: its structure, the model's manifest, the step's sources, the compiler and
    CasADi."""
    h = hashlib.sha256(json.dumps(asdict(st), sort_keys=True).encode())
    manifest = load_model(st.model).manifest
    h.update(json.dumps({k: manifest[k] for k in MANIFEST_KEYS}, sort_keys=True).encode())
    for name in SOURCES:
        h.update((PACKAGE / name).read_bytes())
    h.update(" ".join((cc, *CFLAGS, ca.__version__)).encode())  # type: ignore[attr-defined]  # not in CasADi's stubs
    return h.hexdigest()[:24]


class CompiledLoop:
    """The C time loop of one :class:`LoopStructure`, loaded with ctypes.

    ``sha256`` is the digest the library was verified against (None when loaded unverified);
    a sweep sends it along with the library's bytes so that a worker can check what it got.
    """

    def __init__(self, st: LoopStructure | None, so_path: Path, sha256: str | None = None):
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

    def __init__(self, st: LoopStructure | None, step: ca.Function | None = None):
        if step is None:
            assert st is not None, "a loop without a structure is given its step"
            step = build_step(st)
        self.structure, self.step = st, step
        self._maps: dict[int, ca.Function] = {}

    def run(self, x, P, U, i0, dt, log_every, n_log):
        """Run the steps of ``U`` (one row each) from state ``x``, as the compiled loop does: the state reached, the
        steps done, the status, the logged rows and the switching events."""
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
    return compile_step(build_step(st), cc)


def compile_step(step: ca.Function, cc: str) -> bytes:
    """The shared library of ``loop.c`` around ``step`` (any function (X, P, t, U) -> (X_next,
    log row, [status, switched]) named ``lf_step``), built in a temporary folder; its bytes."""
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


def _load(st: LoopStructure | None, so: Path, sha: str | None):
    """The loaded loop, or the loader's one-line complaint."""
    try:
        return CompiledLoop(st, so, sha), None
    except (OSError, AttributeError) as exc:  # not a shared library, or one without lf_run
        return None, str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__


def get_loop(st: LoopStructure, log=lambda s: print(s, file=sys.stderr)):
    """The fastest available loop for ``st``: cached compiled C, freshly compiled C, or the VM."""
    cc = find_compiler()
    if cc is None:
        log("linkedftc: no C compiler found (set CC); running in CasADi's virtual machine (slower)")
        return VirtualMachineLoop(st)
    try:
        return cached_loop(structure_key(st, cc), lambda: _codegen_and_compile(st, cc),
                           lambda so, sha: _load(st, so, sha), log)
    except (RuntimeError, OSError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        log(f"linkedftc: compiling the closed loop with {cc} failed ({first}); "
            "running in CasADi's virtual machine (slower)")
        return VirtualMachineLoop(st)


def get_step_loop(what: str, build, sources: tuple[str, ...] = (),
                  log=lambda s: print(s, file=sys.stderr)):
    """The C time loop (loop.c) around another step function than the closed loop's, e.g. the
    offline monitor (logs/monitor.py): ``build()`` gives it, ``what`` (text) names everything it is
    made from, ``sources`` (relative to linkedftc/) the runtime files that compose it.  Cached as a
    closed loop is (the key also covers loop.c, this module, the compiler and CasADi); without a
    compiler, CasADi's virtual machine."""
    cc = find_compiler()
    if cc is None:
        log("linkedftc: no C compiler found (set CC); running in CasADi's virtual machine (slower)")
        return VirtualMachineLoop(None, build())
    h = hashlib.sha256(what.encode())
    for name in (*sources, "loop/loop.c", "loop/compiled.py"):
        h.update((PACKAGE / name).read_bytes())
    h.update(" ".join((cc, *CFLAGS, ca.__version__)).encode())  # type: ignore[attr-defined]  # not in CasADi's stubs
    try:
        return cached_loop(h.hexdigest()[:24], lambda: compile_step(build(), cc), lambda so, sha: _load(None, so, sha),
                           log)
    except (RuntimeError, OSError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        log(f"linkedftc: compiling with {cc} failed ({first}); running in CasADi's virtual machine (slower)")
        return VirtualMachineLoop(None, build())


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
    if data is not None and sha is not None and sha256_hex(data) != sha:
        log(f"linkedftc: the bytes of {so_name} sent to this worker do not match their SHA-256; building the loop here")
        data = None
    if data is None:
        return get_loop(st, log=log)
    try:
        return cached_loop(match.group(1), lambda: data, lambda so, sha: _load(st, so, sha), log)
    except (RuntimeError, OSError) as exc:
        log(f"linkedftc: the compiled loop {so_name} sent to this worker cannot be used ({exc}); building it here")
        return get_loop(st, log=log)
