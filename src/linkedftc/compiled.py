"""Compile the closed-loop step to C, cache the shared library, run the time loop in C.

The step function's C code (CasADi codegen) and ``loop.c`` are compiled with the system
C compiler into ``$LINKEDFTC_CACHE`` (default ``~/.cache/linkedftc``).  The file name is a
hash of everything the C code is made from — the loop structure, the SHA-256 of every file
in generated/, the runtime sources that compose the step, ``loop.c`` — and of the compiler,
its flags and the CasADi version, so a warm cache skips code generation as well as
compilation.  Without a working C compiler, :class:`VirtualMachineLoop` runs the same step
in CasADi's virtual machine, with a one-line notice.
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

from .closed_loop import LoopStructure, build_step
from .generated import load_model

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
    """The C time loop of one :class:`LoopStructure`, loaded with ctypes."""

    def __init__(self, st: LoopStructure, so_path: Path):
        self.structure, self.path = st, so_path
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
    """The same step in CasADi's virtual machine (no C compiler); a chunk per call."""

    backend = "CasADi virtual machine"

    def __init__(self, st: LoopStructure):
        self.structure, self.step = st, build_step(st)
        self._maps: dict[int, ca.Function] = {}

    def run(self, x, P, U, i0, dt, log_every, n_log):
        n = U.shape[0]
        F = self._maps.get(n) or self._maps.setdefault(n, self.step.mapaccum("chunk", n))
        t = (i0 + np.arange(n)) * dt
        X, logs, flags = (np.array(v) for v in F(x, np.tile(np.asarray(P)[:, None], (1, n)), t[None, :], U.T))
        bad = np.flatnonzero(flags[0] != 0)
        done = int(bad[0]) if bad.size else n
        status = int(flags[0, done]) if bad.size else 0
        steps = i0 + np.arange(done)
        logs = logs[:, :done].T[steps % log_every == 0]
        sw = np.flatnonzero(flags[1, :done] != 0)
        X_all = np.column_stack([np.asarray(x, dtype=float), X[:, :done]])
        events = np.column_stack([i0 + sw, X_all[-2, sw + 1]]).astype(np.int_)
        return X_all[:, done].copy(), done, status, logs, events


def _codegen_and_compile(st: LoopStructure, cc: str, dest: Path) -> None:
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
        dest.parent.mkdir(parents=True, exist_ok=True)
        partial = dest.with_suffix(f".{os.getpid()}.tmp")
        shutil.copy(out, partial)
        os.replace(partial, dest)  # atomic: concurrent workers never load a half-written file


def get_loop(st: LoopStructure, log=lambda s: print(s, file=sys.stderr)):
    """The fastest available loop for ``st``: cached compiled C, freshly compiled C, or the VM."""
    cc = find_compiler()
    if cc is None:
        log("linkedftc: no C compiler found (set CC); running in CasADi's virtual machine (slower)")
        return VirtualMachineLoop(st)
    so = cache_dir() / f"loop-{structure_key(st, cc)}.so"
    if not so.exists():
        try:
            _codegen_and_compile(st, cc, so)
        except (RuntimeError, OSError) as exc:
            first = str(exc).strip().splitlines()[0]
            log(f"linkedftc: compiling the closed loop with {cc} failed ({first}); "
                "running in CasADi's virtual machine (slower)")
            return VirtualMachineLoop(st)
    return CompiledLoop(st, so)
