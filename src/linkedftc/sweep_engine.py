"""Batch studies: ``sweep(spec) -> SweepResult`` over all local cores or a Dask cluster.

Each run's row is appended to ``runs.csv`` (flushed and synced) the moment it finishes, so
an interrupted sweep (Ctrl-C, a killed worker, a lost machine) restarts with ``--resume DIR``
and runs only what is missing.  At the end, ``aggregate.csv`` holds the statistics per
parameter point and the plots are drawn (see :mod:`linkedftc.sweep_plots`).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import sys
import time
from collections import Counter, deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .compiled import get_loop
from .errors import UsageError
from .simulation import loop_structure
from .sweep_metrics import aggregate, columns, failed_row, is_number_text
from .sweep_runner import DaskPool, LocalPool
from .sweep_spec import RUN_METRICS, SweepSpec, load_sweep, sweep_from_dict

MAX_ATTEMPTS = 2  # a run whose worker died is retried once


@dataclass
class SweepResult:
    folder: Path
    spec: SweepSpec = field(repr=False)
    rows: list[dict] = field(repr=False)
    aggregate: list[dict] = field(repr=False)
    wall_time: float = 0.0
    counts: dict = field(default_factory=dict)

    @property
    def table(self) -> np.ndarray:
        """runs.csv as a structured NumPy array (numbers as float, the rest as str)."""
        return _structured(self.rows)

    def to_pandas(self):
        import pandas as pd

        return pd.read_csv(self.folder / "runs.csv")


def _structured(rows: list[dict]) -> np.ndarray:
    if not rows:
        return np.zeros(0)
    names = list(rows[0])
    numeric = {n: all(_isnum(r.get(n)) for r in rows) for n in names}
    dtype = [(n, float if numeric[n] else object) for n in names]
    return np.array([tuple(_cell(r.get(n), numeric[n]) for n in names) for r in rows], dtype=dtype)


def _cell(v, numeric: bool):
    """A value of the structured table: an empty cell of a numeric column is NaN."""
    if not numeric:
        return v
    return math.nan if v in (None, "") else float(v)


def _isnum(v) -> bool:
    return v in (None, "") or is_number_text(v)


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


class RunsFile:
    """runs.csv: header once, then one complete line per run, appended and synced."""

    def __init__(self, path: Path, cols: list[str]):
        self.path, self.cols = path, cols
        done: dict[int, dict] = {}
        if path.exists():
            text = path.read_text()
            lines = text.splitlines(keepends=True)
            if lines and lines[0].rstrip("\r\n").split(",") != cols:
                raise UsageError(f"{path} has other columns than this sweep writes; it belongs to another spec")
            good = len(lines[0]) if lines else 0
            for line in lines[1:]:
                if not line.endswith("\n"):
                    break  # a line cut by a crash: dropped, the run is redone
                row = next(csv.DictReader(io.StringIO(lines[0] + line)))
                done[int(row["run_id"])] = row
                good += len(line)
            with path.open("r+") as fh:
                fh.truncate(good)
        self.done = done
        self.fh = path.open("a", newline="")
        if not done and path.stat().st_size == 0:
            self._write(cols)

    def _write(self, values: list) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(values)
        self.fh.write(buf.getvalue())
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def append(self, row: dict) -> None:
        self._write([_fmt(row.get(c)) for c in self.cols])
        self.done[int(row["run_id"])] = {c: _fmt(row.get(c)) for c in self.cols}

    def close(self) -> None:
        self.fh.close()


class RunProgress:
    def __init__(self, total: int, already: int, enabled: bool):
        self.total, self.done, self.enabled, self.t0, self.start = total, already, enabled, time.perf_counter(), already

    def step(self) -> None:
        self.done += 1
        if not self.enabled:
            return
        rate = (self.done - self.start) / max(time.perf_counter() - self.t0, 1e-9)
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        print(f"\r  runs {self.done}/{self.total}  {rate:5.2f} runs/s  ETA {eta:6.1f} s ", end="", file=sys.stderr,
              flush=True)

    def close(self) -> None:
        if self.enabled:
            print(file=sys.stderr)


def _compile_loops(spec: SweepSpec, log) -> tuple[dict, dict]:
    """Compile each distinct closed-loop structure once; names of the shared libraries."""
    names, blobs = {}, {}
    for sc in spec.point_scenarios:
        st = loop_structure(sc)
        if repr(st) in names:
            continue
        loop = get_loop(st, log=log)
        path = getattr(loop, "path", None)
        names[repr(st)] = path.name if path else None
        if path:
            blobs[path.name] = path.read_bytes()
    return names, blobs


def _prepare(spec_path, out, resume) -> tuple[SweepSpec, Path]:
    if resume is not None:
        out = Path(resume)
        meta = out / "sweep.json"
        if not meta.is_file():
            raise UsageError(f"--resume {out}: no sweep.json there; give the folder of an earlier sweep")
        saved = json.loads(meta.read_text())
        spec = sweep_from_dict(saved["spec"], saved["source"], Path(saved["base_dir"]))
        if spec_path is not None and load_sweep(spec_path).fingerprint() != spec.fingerprint():
            raise UsageError(f"--resume {out}: {spec_path} is not the spec this sweep was started with")
        if saved.get("fingerprint") != spec.fingerprint():
            raise UsageError(f"--resume {out}: the spec or its base scenario changed since the sweep started "
                             "(its rows would mix two settings); start a new sweep with another --out")
        return spec, out
    if spec_path is None:
        raise UsageError("give a sweep spec (SPEC.toml) or --resume DIR")
    spec = spec_path if isinstance(spec_path, SweepSpec) else load_sweep(spec_path)
    name = Path(spec.source).stem
    out = Path(out) if out is not None else Path("sweeps") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    if (out / "runs.csv").exists():
        raise UsageError(f"{out} already holds a sweep; continue it with --resume {out} or choose another --out")
    return spec, out


def run_sweep(spec=None, out=None, workers: int | None = None, scheduler: str | None = None,
              resume=None, progress: bool | None = None, plots: bool = True,
              log=lambda s: print(s, file=sys.stderr)) -> SweepResult:
    """Run (or resume) a sweep; see :mod:`linkedftc.sweep_spec` for the spec."""
    t0 = time.perf_counter()
    spec, out = _prepare(spec, out, resume)
    runs = spec.runs()
    varied = spec.varied
    n_windows = len(spec.base.with_overrides(spec.fixed).failures)
    cols = columns(varied, n_windows)
    if workers is not None and workers < 1:
        raise UsageError(f"--workers {workers}: give at least 1")
    pool = DaskPool(scheduler, {}) if scheduler else None  # connect first: an absent scheduler fails fast
    try:
        out.mkdir(parents=True, exist_ok=True)
        rf = RunsFile(out / "runs.csv", cols)
        keys = {r.run_id: r.key for r in runs}
        stale = [i for i, row in rf.done.items() if keys.get(i) != row.get("key")]
        if stale:
            rf.close()
            raise UsageError(f"{out}/runs.csv: run {stale[0]} was made with other settings than this spec gives")
        loops, blobs = _compile_loops(spec, log)
    except BaseException:
        if pool is not None:
            pool.client.close()
        raise
    if pool is not None:
        pool.blobs = pool.client.scatter(blobs, broadcast=True) if blobs else {}
    else:
        pool = LocalPool(workers or os.cpu_count() or 1)
    meta = {"source": spec.source, "base_dir": str(spec.base_dir), "spec": spec.raw, "fingerprint": spec.fingerprint(),
            "versions": _versions(), "backend": f"dask {scheduler}" if scheduler else f"local pool, {pool.n} workers",
            "total_runs": len(runs), "status": "running"}
    (out / "sweep.json").write_text(json.dumps(meta, indent=2, default=str) + "\n")
    todo = deque(r for r in runs if r.run_id not in rf.done)
    bar = RunProgress(len(runs), len(runs) - len(todo), sys.stderr.isatty() if progress is None else progress)
    attempts: Counter = Counter()
    status = "complete"
    t_runs = time.perf_counter()
    n_new = 0
    try:
        with pool:
            while todo or pool.busy():
                while todo and pool.capacity():
                    r = todo.popleft()
                    pool.submit({"run_id": r.run_id, "point_id": r.point_id, "key": r.key, "overrides": r.overrides,
                                 "varied": {k: r.overrides.get(k) for k in varied}, "base": spec.base,
                                 "loops": loops, "success_time": spec.success_time})
                for task, kind, payload in pool.wait_any():
                    if kind == "ok":
                        rf.append(payload)
                    else:
                        attempts[task["run_id"]] += 1
                        if kind == "died" and attempts[task["run_id"]] < MAX_ATTEMPTS:
                            todo.appendleft(next(r for r in runs if r.run_id == task["run_id"]))
                            continue
                        rf.append(failed_row(task, f"{payload} (attempt {attempts[task['run_id']]})"))
                    n_new += 1
                    bar.step()
    except KeyboardInterrupt:
        status = "interrupted"
        log(f"\ninterrupted: what finished is in {out / 'runs.csv'}; continue with "
            f"`linkedftc sweep --resume {out}`")
        raise
    finally:
        bar.close()
        rf.close()
        elapsed = time.perf_counter() - t_runs
        rows = sorted(rf.done.values(), key=lambda r: int(r["run_id"]))
        counts = Counter("failed" if int(r["status"]) < 0 else ("diverged" if int(r["status"]) > 0 else "ok")
                         for r in rows)
        meta.update(status=status if len(rows) == len(runs) or status != "complete" else "incomplete",
                    counts={"done": len(rows), **counts}, wall_time_s=time.perf_counter() - t0,
                    runs_wall_time_s=elapsed, runs_per_s=n_new / elapsed if elapsed > 0 else None)
        (out / "sweep.json").write_text(json.dumps(meta, indent=2, default=str) + "\n")
    agg = aggregate(rows, varied, RUN_METRICS)
    _write_csv(out / "aggregate.csv", agg)
    if plots:
        from .sweep_plots import plot_sweep

        plot_sweep(spec, rows, agg, out)
    return SweepResult(out, spec, rows, agg, time.perf_counter() - t0, meta["counts"])


def _write_csv(path: Path, rows: list[dict]) -> None:
    if not rows:
        path.write_text("")
        return
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: _fmt(v) for k, v in r.items()})


def _versions() -> dict:
    import casadi

    return {"linkedftc": __version__, "casadi": casadi.__version__, "numpy": np.__version__}


def sweep(spec, **kwargs) -> SweepResult:
    """Python API: ``linkedftc.sweep("spec.toml", workers=2)`` (the CLI's keywords)."""
    return run_sweep(spec, **kwargs)
