"""Compile, cache and call the lane loop: W runs of one loop structure per call (:mod:`.lanes`).

The library is ``loop-<key>.so`` in the same verified cache as the scalar loop
(:mod:`.cache`).  Its key covers what the scalar key covers (:func:`.compiled.structure_key`)
plus the lane sources, the lane width, the math mode and the instruction set it is compiled
for: ``-march=x86-64-v4`` (AVX-512, 8 lanes) or ``-march=x86-64-v3`` (AVX2 + FMA, 4 lanes)
where the CPU has it (read from /proc/cpuinfo), else the compiler's default (2 lanes).  A
library built on one CPU is thus never taken for another's: a Dask worker whose CPU gives
another key builds its own (:func:`worker_lane_loop`).  ``LINKEDFTC_LANE_ISA`` (v4, v3, base)
picks a lower set, e.g. to compare them.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UsageError
from .cache import ENTRY_NAME, cached_loop, sha256_hex
from .closed_loop import build_step
from .compiled import CFLAGS, HERE, PACKAGE, find_compiler, structure_key
from .lanes import LaneUnsupported, emit_lane_step
from .structure import LoopStructure

#: The lane sources that the key covers beside the scalar loop's.
LANE_SOURCES = ("loop/lanes.py", "loop/lanes.c", "loop/lane_loop.py")
#: No FMA contraction: a*b+c stays two roundings, as in the scalar loop (x86-64 has no FMA
#: without -march), so each lane's arithmetic equals the scalar loop's.
LANE_CFLAGS = (*CFLAGS, "-ffp-contract=off")
#: Instruction sets, best first: (name, CPU flags it needs, -march, lanes).
ISAS = (("v4", ("avx512f", "avx512dq", "avx512bw", "avx512vl", "avx2", "fma"), "-march=x86-64-v4", 8),
        ("v3", ("avx2", "fma", "bmi2", "movbe"), "-march=x86-64-v3", 4),
        ("base", (), None, 2))
MATH_MODES = ("exact", "vector")


@dataclass(frozen=True)
class LaneTarget:
    """What a lane library is compiled for."""

    isa: str
    march: str | None
    width: int
    math: str = "exact"

    @property
    def flags(self) -> tuple[str, ...]:
        """The compiler flags of the lane build (with -march where the target names one)."""
        return (*LANE_CFLAGS, *((self.march,) if self.march else ()))


def cpu_flags() -> set[str]:
    """The CPU's feature flags (Linux /proc/cpuinfo; empty elsewhere)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith("flags"):
            return set(line.partition(":")[2].split())
    return set()


def lane_target(math_mode: str = "exact") -> LaneTarget:
    """The best instruction set of this CPU (or ``LINKEDFTC_LANE_ISA``'s) for the lane loop."""
    if math_mode not in MATH_MODES:
        raise UsageError(f"lane math {math_mode!r}: give one of {', '.join(MATH_MODES)}")
    wanted = os.environ.get("LINKEDFTC_LANE_ISA")
    names = [i[0] for i in ISAS]
    if wanted is not None and wanted not in names:
        raise UsageError(f"LINKEDFTC_LANE_ISA={wanted!r}: give one of {', '.join(names)} (or unset it)")
    x86 = platform.machine() in ("x86_64", "AMD64")
    have = cpu_flags() if x86 else set()
    start = names.index(wanted) if wanted else 0
    for name, needs, march, width in ISAS[start:]:
        if march is None or set(needs) <= have:
            vector_ok = math_mode == "exact" or (x86 and sys.platform.startswith("linux"))  # glibc's libmvec
            return LaneTarget(name, march, width, math_mode if vector_ok else "exact")
    raise AssertionError  # pragma: no cover - "base" always matches


def lane_key(st: LoopStructure, cc: str, target: LaneTarget) -> str:
    """The cache key of a lane build of the loop: the scalar loop's key, the lane sources and the target."""
    h = hashlib.sha256(structure_key(st, cc).encode())
    for name in LANE_SOURCES:
        h.update((PACKAGE / name).read_bytes())
    h.update(repr((target, target.flags)).encode())
    return h.hexdigest()[:24]


class LaneLoop:
    """The compiled lane loop of one structure: :meth:`run` advances W runs' states at once."""

    def __init__(self, st: LoopStructure, so_path: Path, target: LaneTarget, sha256: str | None = None):
        self.structure, self.path, self.target, self.sha256 = st, so_path, target, sha256
        self.width = target.width
        self.lib = ctypes.CDLL(str(so_path))
        dp, lp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_long), ctypes.POINTER(ctypes.c_int)
        L = ctypes.c_long
        f = self.lib.lf_run_lanes
        f.restype = None
        f.argtypes = [dp, L, dp, dp, L, L, L, dp, lp, L, dp, L, L, lp, lp, L, lp, ip, lp]
        self.backend = f"compiled C, {target.width} lanes ({target.isa}, {target.math} math)"

    def run(self, x, P, U, i0, dt, limit, log_every, n_log, status, n_logs, n_events, logs, events):
        """One chunk: ``x`` (n_x, W) and ``P`` (n_P, W) in lane layout, ``U`` (n, n_u, W),
        ``dt`` (W), ``limit`` (W: steps each lane may run), ``status`` (W, in/out); rows and
        events are appended to ``logs`` (W, max_rows, n_log) and ``events`` (W, max_events, 2)
        after the ``n_logs``, ``n_events`` (W, in/out) already there.  Returns the steps each
        lane committed."""
        dp, lp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_long), ctypes.POINTER(ctypes.c_int)
        done = np.zeros(self.width, dtype=np.int_)
        n, n_u = U.shape[0], U.shape[1]
        self.lib.lf_run_lanes(
            x.ctypes.data_as(dp), x.shape[0], P.ctypes.data_as(dp), U.ctypes.data_as(dp), n_u, n, i0,
            dt.ctypes.data_as(dp), limit.ctypes.data_as(lp), log_every, logs.ctypes.data_as(dp), logs.shape[1],
            n_log, n_logs.ctypes.data_as(lp), events.ctypes.data_as(lp), events.shape[1],
            n_events.ctypes.data_as(lp), status.ctypes.data_as(ip), done.ctypes.data_as(lp))
        return done


def lane_source(st: LoopStructure, target: LaneTarget) -> str:
    """The C of the lane loop: the emitted step, then lanes.c."""
    return emit_lane_step(build_step(st), target.width, target.math) + (HERE / "lanes.c").read_text()


def _compile(st: LoopStructure, cc: str, target: LaneTarget) -> bytes:
    source = lane_source(st, target)
    with tempfile.TemporaryDirectory(prefix="linkedftc-lanes-") as tmp:
        (Path(tmp) / "lanes_step.c").write_text(source)
        out = Path(tmp) / "lanes.so"
        libs = ["-lmvec"] if target.math == "vector" else []
        cmd = [cc, *target.flags, "lanes_step.c", "-o", str(out), *libs, "-lm"]
        proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"C compilation failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
        return out.read_bytes()


def _load(st, so, sha, target):
    try:
        return LaneLoop(st, so, target, sha), None
    except (OSError, AttributeError) as exc:
        return None, (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def get_lane_loop(st: LoopStructure, math_mode: str = "exact", log=lambda s: print(s, file=sys.stderr)):
    """The lane loop of ``st`` (cached or compiled now), or None where there is none: no C
    compiler, a step the emitter cannot reproduce (:class:`~.lanes.LaneUnsupported`), or a
    failed compilation (one notice); the caller then runs the scalar loop."""
    cc = find_compiler()
    if cc is None:
        return None
    target = lane_target(math_mode)
    try:
        return cached_loop(lane_key(st, cc, target), lambda: _compile(st, cc, target),
                           lambda so, sha: _load(st, so, sha, target), log)
    except LaneUnsupported:
        return None
    except (RuntimeError, OSError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        log(f"linkedftc: compiling the lane loop with {cc} failed ({first}); running the scalar loop")
        return None


def worker_lane_loop(st: LoopStructure, so_name: str, blob=None, math_mode: str = "exact",
                     log=lambda s: print(s, file=sys.stderr)):
    """A sweep worker's lane loop: the parent's entry ``so_name`` where this CPU gives the same
    key (installed from ``blob`` = (bytes, sha256) when missing here), else one built here."""
    cc = find_compiler()
    if cc is None or ENTRY_NAME.fullmatch(so_name) is None:
        return get_lane_loop(st, math_mode, log)
    target = lane_target(math_mode)
    key = lane_key(st, cc, target)
    data, sha = blob if isinstance(blob, tuple) else (blob, None)
    if f"loop-{key}.so" != so_name or data is None or (sha is not None and sha256_hex(data) != sha):
        return get_lane_loop(st, math_mode, log)
    try:
        return cached_loop(key, lambda: data, lambda so, s: _load(st, so, s, target), log)
    except (RuntimeError, OSError):
        return get_lane_loop(st, math_mode, log)
