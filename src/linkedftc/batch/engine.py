"""Batch studies: ``sweep(spec) -> SweepResult`` over all local cores or a Dask cluster.

Each run's row is appended to ``runs.csv`` (flushed and synced) the moment it finishes, so
an interrupted sweep (Ctrl-C, a killed worker, a lost machine) restarts with ``--resume DIR``
and runs only what is missing.  At the end, ``aggregate.csv`` holds the statistics per
parameter point and the plots are drawn (see :mod:`linkedftc.batch.plots`).

A sweep folder cannot be corrupted (see :mod:`linkedftc.batch.files`): one process at a time
holds it (a second is refused, naming the holder); ``sweep.json`` is written before anything
else, so a folder stopped at any moment, even during the first compilation, can be resumed
(or, if it holds no ``sweep.json`` yet, started again with the same ``--out``); every file is
replaced whole or appended line by line.  Local workers die with their parent, however it
dies.  Losing every Dask worker or the scheduler stops the sweep with one line and the
resume command (:class:`~linkedftc.batch.cluster.ClusterLost`, exit 1).

``sweep.json`` says where a sweep stands: ``starting`` (compiling its loops), ``running``
(also what a killed sweep leaves), ``interrupted`` (Ctrl-C, a lost cluster, a failed write),
``complete``.  Any of them resumes.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from collections import Counter, deque
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import LinkedFTCError, UsageError
from ..interrupts import FirstInterrupt, stop_line
from ..loop.compiled import get_loop
from ..scenarios.loop_inputs import loop_structure
from .cluster import ClusterLost, DaskPool
from .files import FolderInUse, RunsFile, SweepLock, csv_text, remove_stale_temporaries, write_atomic
from .lanes import LANE_MODES, Batcher, check_lanes, lane_libraries, lane_summary
from .metrics import RUN_METRICS, aggregate, columns, failed_row
from .plots import plot_sweep
from .report import write_sweep_report
from .runner import LocalPool
from .spec import MAX_RUNS, SweepSpec, load_sweep, sweep_from_dict
from .sweep_result import SweepResult as SweepResult

MAX_ATTEMPTS = 2  # a run whose worker died is retried once
MAX_REQUEUES = 5  # a Dask run dropped unrun (its workers and the loop's bytes lost) is sent again
MAX_WORKERS = 1024  # local worker processes; more is a typo (each is a process with its own memory)
PROGRESS_EVERY_S = 10.0  # off a terminal: one progress line this often


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM, SIGHUP) during a sweep, after the sweep said where its results are and how to resume."""


class SweepWriteError(LinkedFTCError):
    """The sweep folder stopped accepting writes (disk full, read-only): what was written stays."""

    exit_code = 1


class RunProgress:
    """A bar redrawn in place on a terminal; elsewhere (nohup, CI) a line every PROGRESS_EVERY_S."""

    def __init__(self, total: int, already: int, mode: str | None):
        self.total, self.done, self.mode, self.start = total, already, mode, already
        self.t0 = self.last = time.perf_counter()
        self.drawn = False

    def step(self) -> None:
        """Count one finished run and redraw the bar (or print a line, at most every PROGRESS_EVERY_S)."""
        self.done += 1
        if self.mode is None:
            return
        now = time.perf_counter()
        if self.mode == "lines" and now - self.last < PROGRESS_EVERY_S and self.done < self.total:
            return
        self.last = now
        rate = (self.done - self.start) / max(now - self.t0, 1e-9)
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        if self.mode == "bar":
            print(f"\r  runs {self.done}/{self.total}  {rate:5.2f} runs/s  ETA {eta:6.1f} s ", end="",
                  file=sys.stderr, flush=True)
            self.drawn = True
        else:
            print(f"linkedftc sweep: {self.done}/{self.total} runs, {rate:.2f} runs/s, ETA {eta:.0f} s",
                  file=sys.stderr, flush=True)

    def close(self) -> None:
        """End the bar's line on a terminal."""
        if self.drawn:
            print(file=sys.stderr)
            self.drawn = False


def _compile_loops(spec: SweepSpec, log) -> tuple[dict, dict]:
    """Compile each distinct closed-loop structure once; names of the shared libraries and
    their bytes with the digest they were verified against (for Dask workers)."""
    names, blobs = {}, {}
    for sc in spec.point_scenarios:
        st = loop_structure(sc)
        if repr(st) in names:
            continue
        loop = get_loop(st, log=log)
        path = getattr(loop, "path", None)
        names[repr(st)] = path.name if path else None
        if path:
            data = path.read_bytes()
            blobs[path.name] = (data, getattr(loop, "sha256", None) or hashlib.sha256(data).hexdigest())
    return names, blobs


def _check_out(out: Path) -> None:
    """Refuse an --out that cannot become a folder, before any work (the spec's checks included)."""
    p = out
    while not p.exists() and p.parent != p:
        p = p.parent
    if not p.is_dir():
        raise UsageError(f"--out {out}: {p} is a file, not a folder; choose another --out")
    if not os.access(p, os.W_OK | os.X_OK):
        raise UsageError(f"--out {out}: {p} is not writable; choose another --out")


def _make_folder(out: Path) -> SweepLock:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot create the folder ({exc.strerror}); choose another --out") from None
    return SweepLock(out)


def _resume_spec(out: Path, spec_path, max_runs: int, log) -> tuple[SweepSpec, int]:
    """The spec saved in DIR/sweep.json, and the run limit it was started with (if larger)."""
    try:
        saved = json.loads((out / "sweep.json").read_text())
        raw, source, base_dir = saved["spec"], saved["source"], Path(saved["base_dir"])
        max_runs = max(max_runs, int(saved.get("max_runs", MAX_RUNS)))
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise UsageError(f"--resume {out}: sweep.json cannot be read ({type(exc).__name__}: {exc}); it was edited "
                         "or belongs to another tool: start the sweep again with another --out") from None
    spec = sweep_from_dict(raw, source, base_dir, max_runs=max_runs, log=log)
    if spec_path is not None and load_sweep(spec_path, max_runs=max_runs).fingerprint() != spec.fingerprint():
        raise UsageError(f"--resume {out}: {spec_path} is not the spec this sweep was started with")
    if saved.get("fingerprint") != spec.fingerprint():
        raise UsageError(f"--resume {out}: the spec or its base scenario changed since the sweep started "
                         "(its rows would mix two settings); start a new sweep with another --out")
    return spec, max_runs


def _resume_lanes(out: Path, lanes: str | None) -> str:
    """The lane mode of the sweep in ``out`` (a folder from before lane batches: "exact", the
    numbers of the scalar loop); an other ``lanes`` asked for is refused (its rows would mix)."""
    saved = json.loads((out / "sweep.json").read_text()).get("lanes")
    mode = saved.get("mode") if isinstance(saved, dict) and saved.get("mode") in LANE_MODES else "exact"
    if lanes is not None and lanes != mode and {lanes, mode} != {"exact", "off"}:  # exact = off, bit for bit
        raise UsageError(f"--resume {out}: the sweep ran with --lanes {mode}; drop --lanes {lanes} "
                         f"(or start a new sweep with another --out)")
    return str(lanes or mode)


def _free_name(stem: Path, n: int = 1) -> tuple[Path, int]:
    """The first of ``stem`` (n = 1), ``stem-2``, ``stem-3``, ... from ``n`` on that does not exist."""
    while True:
        candidate = stem if n == 1 else stem.with_name(f"{stem.name}-{n}")
        if not candidate.exists():
            return candidate, n
        n += 1


def _already(out: Path) -> UsageError:
    return UsageError(f"{out} already holds a sweep; continue it with --resume {out} or choose another --out")


def run_sweep(spec=None, out=None, workers: int | None = None, scheduler: str | None = None,
              resume=None, progress: bool | None = None, plots: bool = True, max_runs: int = MAX_RUNS,
              lanes: str | None = None, log=lambda s: print(s, file=sys.stderr)) -> SweepResult:
    """Run (or resume) a sweep; see :mod:`linkedftc.batch.spec` for the spec.

    ``progress``: None draws a bar on a terminal and prints a line every PROGRESS_EVERY_S
    elsewhere; False prints nothing.  Raises :class:`SweepInterrupted` on Ctrl-C (after
    one line saying how to resume) and :class:`~linkedftc.batch.cluster.ClusterLost` when the
    Dask cluster is gone.  ``lanes``: how runs that share a compiled structure run together
    (:mod:`linkedftc.batch.lanes`: "vector", the default, "exact" or "off"); a resumed sweep
    keeps the mode it was started with.
    """
    t0 = time.perf_counter()
    if lanes is not None:
        check_lanes(lanes)
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise UsageError(f"--workers {workers}: give at least 1 and at most {MAX_WORKERS} "
                         f"(this machine has {os.cpu_count()} cores)")
    if max_runs < 1:
        raise UsageError(f"--max-runs {max_runs}: give at least 1")
    if resume is not None:
        if out is not None and Path(out) != Path(resume):
            raise UsageError(f"--resume {resume} continues the sweep in that folder; drop --out {out}")
        out = Path(resume)
        if not (out / "sweep.json").is_file():
            raise UsageError(f"--resume {out}: no sweep.json there; give the folder of an earlier sweep (one stopped "
                             f"before it wrote sweep.json ran nothing: start it again with SPEC.toml --out {out})")
        lock = SweepLock(out)
        try:
            spec, max_runs = _resume_spec(out, spec, max_runs, log)
            lanes = _resume_lanes(out, lanes)
        except BaseException:
            lock.close()
            raise
    else:
        lanes = lanes or "vector"
        if spec is None:
            raise UsageError("give a sweep spec (SPEC.toml) or --resume DIR")
        auto_named = out is None
        if auto_named:
            name = Path(spec.source if isinstance(spec, SweepSpec) else str(spec)).stem
            stem = Path("sweeps") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
            out, n_name = _free_name(stem)
        out = Path(out)
        _check_out(out)
        if (out / "sweep.json").exists():
            raise _already(out)
        spec = spec if isinstance(spec, SweepSpec) else load_sweep(spec, max_runs=max_runs, log=log)
        lock = None
    for notice in spec.notices:
        log(notice)
    try:
        pool = DaskPool(scheduler) if scheduler else None  # connect first: an absent scheduler fails fast
        try:
            while lock is None:
                try:
                    lock = _make_folder(out)
                    if (out / "sweep.json").exists():  # another process started one while this spec loaded
                        raise _already(out)
                except UsageError as exc:
                    if not (auto_named and (isinstance(exc, FolderInUse) or (out / "sweep.json").exists())):
                        raise
                    if lock is not None:
                        lock.close()
                        lock = None
                    out, n_name = _free_name(stem, n_name + 1)  # a sweep started in the same second: the next name
            with FirstInterrupt():
                return _run(spec, out, lock, pool, workers, scheduler, progress, plots, max_runs, log, t0, lanes)
        finally:
            if pool is not None:
                pool.close()
    finally:
        if lock is not None:
            lock.close()


def _run(spec: SweepSpec, out: Path, lock: SweepLock, pool, workers, scheduler, progress, plots, max_runs, log,
         t0, lanes: str = "vector") -> SweepResult:
    runs = spec.runs()
    by_id = {r.run_id: r for r in runs}
    varied = spec.varied
    n_windows = len(spec.base.with_overrides(spec.fixed).failures)
    rf = RunsFile(out / "runs.csv", columns(varied, n_windows))  # reads; writes nothing
    stale = [i for i, row in rf.done.items() if i not in by_id or by_id[i].key != row.get("key")]
    if stale:
        raise UsageError(f"{out}/runs.csv: run {stale[0]} was made with other settings than this spec gives; "
                         "start this spec with another --out")
    meta = {"source": spec.source, "base_dir": str(spec.base_dir), "spec": spec.raw, "fingerprint": spec.fingerprint(),
            "versions": _versions(), "backend": "", "total_runs": len(runs), "max_runs": max_runs,
            "status": "starting", "lanes": {"mode": lanes},
            # every value of the runs with its source, and what they do not do as asked (batch/spec.py)
            "parameters": spec.parameter_record(), "notices": [*spec.notices, *spec.run_notices]}
    status, t_runs, n_new = "interrupted", time.perf_counter(), 0
    todo = deque(r for r in runs if r.run_id not in rf.done)
    bar = RunProgress(len(runs), len(runs) - len(todo), None if progress is False else
                      ("bar" if progress or sys.stderr.isatty() else "lines"))
    try:
        try:
            with _writing(out):
                remove_stale_temporaries(out)
                _write_meta(out, meta)  # first: from here on the folder can be resumed
                rf.open()
            loops, blobs = _compile_loops(spec, log)
            lane_names, widths, lane_blobs = lane_libraries(spec, lanes, log)
            if pool is not None:
                pool.install({**blobs, **lane_blobs})
            else:
                pool = LocalPool(min(workers or os.cpu_count() or 1, max(len(todo), 1)), inherited=(lock,))
            meta.update(status="running", backend=f"dask {scheduler}" if scheduler else f"local pool, {pool.n} workers",
                        lanes=lane_summary(lanes, lane_names, widths))
            with _writing(out):
                _write_meta(out, meta)
            t_runs = time.perf_counter()
            batcher = Batcher(spec, lanes if lane_names else "off", lane_names, widths,
                              getattr(pool, "n", None) or _dask_workers(pool))
            n_new = _loop(spec, pool, todo, by_id, rf, bar, {"loops": loops, "lanes": lanes, "lane_loops": lane_names},
                          out, batcher)
            status = "complete"
        finally:
            bar.close()
            rf.close()
            rows = sorted(rf.done.values(), key=lambda r: int(r["run_id"]))
            elapsed = time.perf_counter() - t_runs
            counts = Counter("failed" if int(r["status"]) < 0 else ("diverged" if int(r["status"]) > 0 else "ok")
                             for r in rows)
            meta.update(status=status if len(rows) == len(runs) or status != "complete" else "incomplete",
                        counts={"done": len(rows), **counts}, wall_time_s=time.perf_counter() - t0,
                        runs_wall_time_s=elapsed, runs_per_s=n_new / elapsed if elapsed > 0 else None)
            with _writing(out):
                _write_meta(out, meta)
        agg = aggregate(rows, varied, RUN_METRICS)
        with _writing(out):
            write_atomic(out / "aggregate.csv", csv_text(agg))
            if plots:
                plot_sweep(spec, rows, agg, out)
            write_sweep_report(out)  # last: it reads the files above
    except KeyboardInterrupt:
        log(f"{stop_line('linkedftc sweep')}; what finished is in {out / 'runs.csv'}; continue with "
            f"`linkedftc sweep --resume {out}`")
        raise SweepInterrupted from None
    except ClusterLost as exc:
        raise ClusterLost(f"lost {exc}; what finished is in {out / 'runs.csv'}; continue with `linkedftc sweep "
                          f"--resume {out}` (on this machine's cores, or add --scheduler ADDRESS once a cluster is "
                          "back)") from None
    return SweepResult(out, spec, rows, agg, time.perf_counter() - t0, meta["counts"])


def _dask_workers(pool) -> int:
    """The Dask cluster's worker threads (the lane batches are sized to keep them busy)."""
    try:
        return max(1, sum(pool.client.nthreads().values()))
    except Exception:  # noqa: BLE001 - a cluster that does not answer: size the batches for one
        return 1


def _run_task(spec, r) -> dict:
    return {"run_id": r.run_id, "point_id": r.point_id, "key": r.key, "overrides": r.overrides,
            "varied": {k: r.value(k) for k in spec.varied}, "success_time": spec.success_time}


def _task(spec, runs: list, in_lanes: bool, libs: dict) -> dict:
    """A single run's task, or a lane batch's (``batch``: the runs' tasks; ``run_id``: the first's)."""
    if not in_lanes:
        return {**_run_task(spec, runs[0]), "base": spec.base, "loops": libs["loops"]}
    return {"run_id": runs[0].run_id, "batch": [_run_task(spec, r) for r in runs], "base": spec.base,
            "loops": libs["loops"], "lane_loops": libs["lane_loops"], "lanes": libs["lanes"]}


def _loop(spec, pool, todo: deque, by_id: dict, rf: RunsFile, bar: RunProgress, libs: dict, out: Path,
          batcher: Batcher) -> int:
    """Keep the pool busy until every run has a row; the number of rows written."""
    attempts: Counter = Counter()
    requeued: Counter = Counter()
    n_new = 0
    with pool:
        while todo or pool.busy():
            while todo and pool.capacity():
                pool.submit(_task(spec, *batcher.take(todo), libs))
            for task, kind, payload in pool.wait_any():
                batch = [by_id[t["run_id"]] for t in task.get("batch", ())]
                if kind == "requeue":  # the cluster dropped it unrun (see DaskPool.wait_any)
                    requeued[task["run_id"]] += 1
                    if requeued[task["run_id"]] <= MAX_REQUEUES:
                        todo.extendleft(reversed(batch or [by_id[task["run_id"]]]))
                        continue
                    kind, payload = "died", f"dropped by the cluster {MAX_REQUEUES + 1} times"
                if len(batch) > 1 and kind != "ok":  # which run of the batch failed is not known: each runs alone
                    batcher.split(batch, todo)
                    continue
                run_task = task["batch"][0] if batch else task
                if kind == "ok":
                    rows = payload if batch else [payload]
                else:
                    attempts[task["run_id"]] += 1
                    if kind == "died" and attempts[task["run_id"]] < MAX_ATTEMPTS:
                        todo.appendleft(by_id[task["run_id"]])
                        continue
                    rows = [failed_row(run_task, f"{payload} (attempt {attempts[task['run_id']]})")]
                for row in rows:
                    with _writing(out):
                        rf.append(row)
                    n_new += 1
                    bar.step()
    return n_new


class _writing:
    """Turn a failed write in the sweep folder into one line (what is written stays)."""

    def __init__(self, out: Path):
        self.out = out

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None and issubclass(exc_type, OSError) and not isinstance(exc, (BrokenPipeError,)):
            raise SweepWriteError(f"cannot write in {self.out} ({exc.strerror or exc}); what finished is in "
                                  f"{self.out / 'runs.csv'}; make room or fix the folder, then continue with "
                                  f"`linkedftc sweep --resume {self.out}`") from None
        return False


def _write_meta(out: Path, meta: dict) -> None:
    write_atomic(out / "sweep.json", json.dumps(meta, indent=2, default=str) + "\n")


def _versions() -> dict:
    import casadi

    return {"linkedftc": __version__, "casadi": casadi.__version__, "numpy": np.__version__}  # type: ignore[attr-defined]  # not in CasADi's stubs


def sweep(spec, **kwargs) -> SweepResult:
    """Python API: ``linkedftc.sweep("spec.toml", workers=2)`` (the CLI's keywords)."""
    return run_sweep(spec, **kwargs)
