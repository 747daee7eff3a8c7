"""Fault injection for `linkedftc sweep`: exact cells, one process per folder, workers that die
with their parent, kills and Ctrl-C at random moments, duplicate points, huge requests, a
progress line off a terminal, lost Dask workers and scheduler, and one line (never a
traceback) for each mistake.

Each test asserts that nothing is lost (the rows written stay, a resume completes them to
what an uninterrupted sweep gives) and that the message is one line.  All runs share one
cache of compiled loops (LINKEDFTC_CACHE), so each loop structure is compiled once.
"""

from __future__ import annotations

import csv
import json
import math
import os
import random
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from sweep_rows import TIMING, comparable, read_runs, write_file

from linkedftc.batch.engine import run_sweep
from linkedftc.batch.files import LOCK_NAME, SweepLock, fmt
from linkedftc.batch.metrics import RUN_METRICS, aggregate
from linkedftc.batch.runner import execute
from linkedftc.batch.spec import load_sweep, sweep_from_dict
from linkedftc.cli import main as cli_main
from linkedftc.errors import UsageError
from linkedftc.loop.compiled import get_loop
from linkedftc.loop.lane_loop import get_lane_loop
from linkedftc.scenarios.loop_inputs import loop_structure

#: The tests that find worker processes read /proc.
linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
TEXT_COLUMNS = {"key", "status_text", "error", "dominant_sequence"}

# 2 points x 2 seeds, 5 s each, a failure at 2 s: some runs hold the true law by the end and
# some never do (worst_time_to_hold = inf), so both kinds of cell are written.
EXACT = """
base = "paper"
[set]
duration = 5.0
"failures[1].time" = 2.0
"monitor.name" = "memory"
"monitor.c1" = 1.0
"monitor.hysteresis_factor" = 0.25
[grid]
"gains.k1" = [1.0, 2.0]
[monte_carlo]
seeds = 2
seed_start = 3
[analysis]
success_time = 2.0
"""
# (intermittent's monitor: at k1 = 1, seed 4 holds its true law from the failure on, seed 3
# never does; the instantaneous monitor's chatter never holds a law, issue 17)
# Runs of a few seconds each: long enough to be caught running.
LONG = 'base = "paper"\n[set]\nduration = 3000.0\n[monte_carlo]\nseeds = 6\n'
# Runs of about a second on one Dask worker.
DASK = 'base = "paper"\n[set]\nduration = 1000.0\n[monte_carlo]\nseeds = 6\n'
# Eight short runs on two workers: a whole sweep in about two seconds.
SHORT = 'base = "paper"\n[set]\nduration = 300.0\n[grid]\n"gains.k4" = [2.0, 3.0]\n[monte_carlo]\nseeds = 4\n'


@pytest.fixture(scope="module")
def module_cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("linkedftc-cache")


@pytest.fixture(scope="module", autouse=True)
def _cache_env(module_cache):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("LINKEDFTC_CACHE", str(module_cache))
        for k in [k for k in os.environ if k.startswith("LINKEDFTC_TEST_")]:
            mp.delenv(k)
        yield


@pytest.fixture(scope="module")
def env(module_cache) -> dict:
    base = {k: v for k, v in os.environ.items() if not k.startswith("LINKEDFTC_TEST_")}
    return {**base, "LINKEDFTC_CACHE": str(module_cache)}








def _cli(args, env, timeout=120):
    return subprocess.run([sys.executable, "-m", "linkedftc", "sweep", *map(str, args)], env=env,
                          capture_output=True, text=True, timeout=timeout)


def _popen(args, env, **kw):
    return subprocess.Popen([sys.executable, "-m", "linkedftc", "sweep", *map(str, args)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True, **kw)


def _data_lines(path: Path) -> int:
    return max(path.read_bytes().count(b"\n") - 1, 0) if path.exists() else 0


def _wait_for(cond, timeout: float, what: str, proc=None) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"the sweep ended before {what}: {proc.stderr.read()}")
        assert time.monotonic() < deadline, f"no {what} within {timeout} s"
        time.sleep(0.02)


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of a process, from /proc (None once it is gone)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    state, ppid = text[text.rindex(")") + 2:].split()[:2]
    return state, int(ppid)


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and (st := _stat(int(d.name))) is not None and st[1] == pid and st[0] != "Z":
            out.append(int(d.name))
    return out


def _alive(pids) -> list[int]:
    """The processes of ``pids`` still running (a zombie has ended; only its exit status is left)."""
    return [pid for pid in pids if (st := _stat(pid)) is not None and st[0] not in ("Z", "X")]


def _one_line(text: str) -> str:
    lines = text.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in text, text
    return lines[0]


def _stop(proc) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    if proc.stderr:
        proc.stderr.close()


# ---------------------------------------------------------------------------- exact cells
def test_fmt_writes_plain_numbers():
    assert fmt(np.float64(99.99)) == "99.99" and fmt(np.float32(0.5)) == "0.5"
    assert fmt(np.int64(3)) == "3" and fmt(7) == "7" and fmt(np.bool_(True)) == "True"
    assert fmt(0.1 + 0.2) == "0.30000000000000004"  # the shortest text that reads back the same float
    assert fmt(math.inf) == "inf" and fmt(-math.inf) == "-inf"
    assert fmt(math.nan) == "" and fmt(np.float64("nan")) == "" and fmt(None) == ""
    assert fmt("1->2") == "1->2"


@pytest.fixture(scope="module")
def exact(tmp_path_factory):
    folder = tmp_path_factory.mktemp("exact")
    spec = write_file(folder, "exact.toml", EXACT)
    return run_sweep(spec, out=folder / "out", workers=2, progress=False, plots=False)


def _check_cells(path: Path) -> list[dict]:
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows
    for col in rows[0]:
        cells = [r[col] for r in rows]
        assert not any("np." in c for c in cells), (col, cells)
        if col not in TEXT_COLUMNS and not col.endswith("_dominant_law"):
            for c in cells:
                if c != "":
                    float(c)  # raises for a cell that is not a plain number
    return rows


def test_every_cell_is_a_plain_number_that_reads_back_exactly(exact):
    rows = _check_cells(exact.folder / "runs.csv")
    # The rows as a worker computes them, in memory: each cell reads back to the same value.
    spec = exact.spec
    names, lanes = {}, {}  # the loops of each structure, by name in the shared cache (as the workers got them)
    for sc in spec.point_scenarios:
        loop = get_loop(loop_structure(sc))
        names[repr(loop_structure(sc))] = loop.path.name if getattr(loop, "path", None) else None
        lanes[repr(loop_structure(sc))] = get_lane_loop(loop_structure(sc), "vector").path.name
    by_id = {int(r["run_id"]): r for r in rows}
    for run in spec.runs():
        task = {"run_id": run.run_id, "point_id": run.point_id, "key": run.key, "overrides": run.overrides,
                "varied": {k: run.overrides.get(k) for k in spec.varied}, "success_time": spec.success_time}
        # the sweep ran lane batches (the default): this run alone in a batch of one gives its numbers
        (mem,) = execute({"run_id": run.run_id, "batch": [task], "base": spec.base, "loops": names,
                          "lane_loops": lanes, "lanes": "vector"})
        cells = by_id[run.run_id]
        for col, v in mem.items():
            if col in TIMING:
                continue
            assert type(v).__module__ != "numpy", (col, type(v))
            cell = cells[col]
            if isinstance(v, float) and not math.isnan(v):
                assert float(cell) == v, (col, cell, v)
            assert cell == fmt(v), (col, cell, v)
    held = [float(r["worst_time_to_hold"]) for r in rows]
    assert any(math.isinf(h) for h in held) and any(math.isfinite(h) for h in held), held


def test_aggregate_cells_are_exact_and_time_to_hold_is_filled(exact):
    agg = _check_cells(exact.folder / "aggregate.csv")
    mem = aggregate(read_runs(exact.folder), exact.spec.varied, RUN_METRICS)
    assert len(agg) == len(mem) == 2
    for a, m in zip(agg, mem, strict=True):
        for col, v in m.items():
            if isinstance(v, float) and math.isnan(v):
                assert a[col] == "", (col, a[col])
            elif isinstance(v, float):
                assert float(a[col]) == v, (col, a[col], v)
        for stat in ("mean", "p5", "p50", "p95"):  # empty before: np.float64(...) cells and inf dropped
            assert a[f"worst_time_to_hold_{stat}"] != "", (stat, a)
    # A point where one seed never holds its true law: p95 and the mean are inf, p5 the other seed's time.
    a = next(a for a in agg if a["worst_time_to_hold_p95"] == "inf")
    assert a["worst_time_to_hold_mean"] == "inf" and a["worst_time_to_hold_std"] == ""
    assert math.isfinite(float(a["worst_time_to_hold_p5"]))


# ---------------------------------------------------------------------------- one process per folder
def test_a_second_process_on_the_same_folder_is_refused(exact, tmp_path, env):
    out = exact.folder
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.name != LOCK_NAME}
    lock = SweepLock(out)  # this process holds the folder, as a running sweep does
    try:
        proc = _cli(["--resume", out, "--no-plots"], env, timeout=60)
        assert proc.returncode == 2
        line = _one_line(proc.stderr)
        assert f"is in use by another sweep (pid {os.getpid()})" in line and f"--resume {out}" in line
        with pytest.raises(UsageError, match="in use by another sweep"):
            run_sweep(resume=out, progress=False, plots=False)
    finally:
        lock.close()
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.name != LOCK_NAME} == before
    # A lock file left by a dead process (its pid inside, no flock held) does not block.
    (out / LOCK_NAME).write_text("999999999\n")
    again = run_sweep(resume=out, progress=False, plots=False)
    assert again.counts == exact.counts


def test_two_sweeps_at_once_write_each_run_once(tmp_path, env):
    out = tmp_path / "out"
    spec = write_file(tmp_path, "long.toml", LONG)
    first = _popen([spec, "--out", out, "--workers", "1", "--no-plots", "--quiet"], env)
    try:
        _wait_for(lambda: (out / "runs.csv").exists(), 60, "runs.csv", first)
        t0 = time.monotonic()
        second = _cli(["--resume", out, "--no-plots", "--quiet"], env, timeout=60)
        assert second.returncode == 2 and time.monotonic() - t0 < 15
        assert "is in use by another sweep" in _one_line(second.stderr)
    finally:
        _stop(first)
    ids = [int(r["run_id"]) for r in read_runs(out)]
    assert len(ids) == len(set(ids))


# ---------------------------------------------------------------------------- workers and their parent
@linux_only
def test_workers_die_with_a_killed_parent(tmp_path, env):
    out = tmp_path / "out"
    proc = _popen([write_file(tmp_path, "long.toml", LONG), "--out", out, "--workers", "2", "--no-plots"], env)
    workers = []
    try:
        _wait_for(lambda: len(_children(proc.pid)) == 2 and (out / "runs.csv").exists(), 60, "two workers", proc)
        workers = _children(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)  # the parent alone, as the OOM killer would
        proc.wait(timeout=10)
        deadline = time.monotonic() + 5
        while _alive(workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(workers), "workers outlived their parent"
    finally:
        for pid in _alive(workers):
            os.kill(pid, signal.SIGKILL)
        _stop(proc)
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["status"] == "running"  # what a kill leaves: resumable (the random-moment tests resume it)
    with SweepLock(out):
        pass  # and the lock died with its holders


@linux_only
def test_ctrl_c_prints_one_line_and_stops_every_worker(tmp_path, env):
    out = tmp_path / "out"
    proc = _popen([write_file(tmp_path, "long.toml", LONG), "--out", out, "--workers", "2", "--no-plots"], env)
    try:
        _wait_for(lambda: len(_children(proc.pid)) == 2 and (out / "runs.csv").exists(), 60, "two workers", proc)
        workers = _children(proc.pid)
        os.killpg(proc.pid, signal.SIGINT)  # the whole group, as Ctrl-C in a terminal
        assert proc.wait(timeout=20) == 130
        line = _one_line(proc.stderr.read())
        assert line == (f"linkedftc sweep: interrupted; what finished is in {out / 'runs.csv'}; continue with "
                        f"`linkedftc sweep --resume {out}`")
        assert not _alive(workers)
    finally:
        _stop(proc)
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"


# ---------------------------------------------------------------------------- interrupted at any moment
@pytest.fixture(scope="module")
def short_reference(tmp_path_factory):
    folder = tmp_path_factory.mktemp("short")
    spec = write_file(folder, "short.toml", SHORT)
    res = run_sweep(spec, out=folder / "out", workers=2, progress=False, plots=False)
    assert res.counts == {"done": 8, "ok": 8}
    return spec, comparable(res.folder)


#: One random schedule of kills in the default run (22 s each here); the other three with the slow tests.
@pytest.mark.parametrize("seed", [0, *(pytest.param(s, marks=pytest.mark.slow) for s in (1, 2, 3))])
def test_killed_or_interrupted_at_random_moments_then_resumed(seed, short_reference, tmp_path, env):
    spec, reference = short_reference
    rng = random.Random(seed)
    out = tmp_path / "out"
    for _ in range(3):
        started = (out / "sweep.json").is_file()
        args = ["--resume", out] if started else [spec, "--out", out]
        proc = _popen([*args, "--workers", "2", "--no-plots", "--quiet"], env)
        try:
            time.sleep(rng.uniform(0.0, 2.5))
            sig = rng.choice([signal.SIGINT, signal.SIGKILL])
            if proc.poll() is None:
                if sig == signal.SIGINT:
                    os.killpg(proc.pid, signal.SIGINT)
                else:
                    os.kill(proc.pid, signal.SIGKILL)
            rc = proc.wait(timeout=30)
            err = proc.stderr.read()
        finally:
            _stop(proc)
        assert "Traceback" not in err, err
        assert rc in (0, 130, -signal.SIGKILL), (rc, err)
        if rc == 130:
            assert len(err.strip().splitlines()) == 1, err
    # Whatever state the kills left, the folder resumes (or starts again) to the same result.
    started = (out / "sweep.json").is_file()
    final = _cli([*(["--resume", out] if started else [spec, "--out", out]), "--no-plots", "--quiet"], env)
    assert final.returncode == 0, final.stderr
    ids = [int(r["run_id"]) for r in read_runs(out)]
    assert len(ids) == len(set(ids)) == 8
    assert comparable(out) == reference
    assert json.loads((out / "sweep.json").read_text())["status"] == "complete"
    assert not list(out.glob(".*.tmp"))


def test_folders_left_by_a_crash_before_sweep_json_can_be_started_again(exact, tmp_path, env):
    spec, reference = exact.folder.parent / "exact.toml", comparable(exact.folder)
    # Only the lock file: stopped right after the folder was made.
    out = tmp_path / "lock-only"
    out.mkdir()
    (out / LOCK_NAME).write_text("12345\n")
    proc = _cli(["--resume", out], env)
    assert proc.returncode == 2
    assert "no sweep.json there" in _one_line(proc.stderr) and f"--out {out}" in proc.stderr
    assert _cli([spec, "--out", out, "--quiet", "--no-plots"], env).returncode == 0
    assert comparable(out) == reference
    # runs.csv without sweep.json (what an older version left after a Ctrl-C): its rows are kept.
    (out / "sweep.json").unlink()
    kept = (out / "runs.csv").read_bytes()
    assert _cli([spec, "--out", out, "--quiet", "--no-plots"], env).returncode == 0
    assert (out / "runs.csv").read_bytes() == kept
    # A header cut in the middle: rewritten, every run done.
    other = tmp_path / "torn-header"
    other.mkdir()
    (other / "runs.csv").write_text("run_id,point_id,ke")
    assert _cli([spec, "--out", other, "--quiet", "--no-plots"], env).returncode == 0
    assert comparable(other) == reference


def test_repeated_rows_of_an_old_folder_are_kept_once(exact, tmp_path):
    reference = comparable(exact.folder)
    out = tmp_path / "out"
    run_sweep(exact.folder.parent / "exact.toml", out=out, workers=2, progress=False, plots=False)
    lines = (out / "runs.csv").read_text().splitlines(keepends=True)
    (out / "runs.csv").write_text("".join(lines + lines[1:3]))  # two writers without a lock
    res = run_sweep(resume=out, progress=False, plots=False)
    ids = [int(r["run_id"]) for r in read_runs(out)]
    assert sorted(ids) == list(range(4)) and res.counts["done"] == 4
    assert comparable(out) == reference


def test_ctrl_c_during_the_first_compile_leaves_a_resumable_folder(exact, tmp_path, env):
    spec, reference = exact.folder.parent / "exact.toml", comparable(exact.folder)
    slow_cc = write_file(tmp_path, "slow-cc", "#!/bin/sh\nsleep 30\nexec cc \"$@\"\n")
    slow_cc.chmod(0o755)
    empty = {**env, "LINKEDFTC_CACHE": str(tmp_path / "empty-cache")}
    out = tmp_path / "out"
    proc = _popen([spec, "--out", out, "--workers", "2", "--no-plots"], {**empty, "CC": str(slow_cc)})
    try:
        _wait_for(lambda: (out / "sweep.json").is_file(), 60, "sweep.json", proc)
        time.sleep(0.5)
        assert json.loads((out / "sweep.json").read_text())["status"] == "starting"  # compiling
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=30) == 130
        assert f"--resume {out}" in _one_line(proc.stderr.read())
    finally:
        _stop(proc)
    assert _data_lines(out / "runs.csv") == 0 and (out / "runs.csv").read_text().startswith("run_id,")
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"
    final = _cli(["--resume", out, "--no-plots", "--quiet"], empty)
    assert final.returncode == 0, final.stderr
    assert comparable(out) == reference


# ---------------------------------------------------------------------------- duplicates, huge requests
def _spec(**tables):
    return sweep_from_dict({"base": "paper-noise-free", "set": {"duration": 5.0}, **tables}, "test.toml")


def test_a_value_listed_twice_runs_once_with_a_notice():
    spec = _spec(grid={"gains.k1": [1.0, 2.0, 1.0, 1], "gains.k4": [3.0]})
    assert spec.grid["gains.k1"] == [1.0, 2.0]
    assert [r.overrides["gains.k1"] for r in spec.runs()] == [1.0, 2.0]
    assert spec.notices == ['sweep test.toml: [grid] "gains.k1" lists 1.0 more than once; it runs once',
                            'sweep test.toml: [grid] "gains.k1" lists 1 more than once; it runs once']
    assert len({r.key for r in spec.runs()}) == 2


def test_colliding_random_draws_run_once():
    # A range one float wide: nearly every draw is 1.0.
    spec = _spec(random={"n": 20, "seed": 0, "gains.k1": {"low": 1.0, "high": 1.0000000000000002}})
    pts = [p["gains.k1"] for p in spec.points()]
    assert len(pts) == len(set(pts)) < 20
    assert any("drew" in n and "twice" in n for n in spec.notices)


def test_a_field_in_grid_and_random_is_refused():
    with pytest.raises(UsageError, match=r'\[random\] "gains.k1": is also a \[grid\] field'):
        _spec(grid={"gains.k1": [1.0, 2.0]}, random={"n": 3, "gains.k1": {"low": 1.0, "high": 2.0}})


def test_cli_prints_the_duplicate_notice(tmp_path, capsys):
    spec = write_file(tmp_path, "dup.toml", 'base = "paper"\n[set]\nduration = 2.0\n[grid]\n"gains.k1" = [1.0, 1.0]\n')
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet",
                     "--no-plots"]) == 0
    assert 'lists 1.0 more than once; it runs once' in capsys.readouterr().err
    assert len(read_runs(tmp_path / "out")) == 1


HUGE = {
    "a 10^6-point grid": ('[grid]\n"gains.k1" = { start = 1.0, stop = 2.0, num = 1000 }\n'
                          '"gains.k4" = { start = 1.0, stop = 3.0, num = 1000 }\n', "1,000,000 runs"),
    "a tiny step": ('[grid]\n"gains.k1" = { start = 1.0, stop = 2.0, step = 1e-12 }\n', "runs, more than the limit"),
    "10^9 seeds": ("[monte_carlo]\nseeds = 1000000000\n", "1,000,000,000 runs"),
    "grid x random x seeds": ('[grid]\n"gains.k1" = [1.0, 2.0]\n[random]\nn = 1000\n'
                              '"gains.k4" = { low = 1.0, high = 2.0 }\n[monte_carlo]\nseeds = 100\n',
                              "2 gains.k1 x 1000 random draws x 100 seeds = 200,000 runs"),
}


@pytest.mark.parametrize("case", list(HUGE))
def test_huge_requests_are_refused_at_once(case, tmp_path, capsys):
    body, needle = HUGE[case]
    spec = write_file(tmp_path, "huge.toml", 'base = "paper"\n' + body)
    t0 = time.monotonic()
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    assert time.monotonic() - t0 < 5
    line = _one_line(capsys.readouterr().err)
    assert needle in line and "more than the limit of 100,000" in line and "--max-runs" in line
    assert not (tmp_path / "out").exists()


def test_a_run_too_long_for_memory_is_refused_at_once(tmp_path, capsys):
    spec = write_file(tmp_path, "long.toml", 'base = "paper"\n[set]\nduration = 1e9\n[monte_carlo]\nseeds = 2\n')
    t0 = time.monotonic()
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    assert time.monotonic() - t0 < 5
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("linkedftc sweep: error: sweep long.toml: [set]: duration = 1e+09 s would need about ")
    assert "shorten the duration" in line and not (tmp_path / "out").exists()


def test_checking_many_points_says_how_long_it_takes(monkeypatch):
    import linkedftc.batch.spec as spec_mod

    monkeypatch.setattr(spec_mod, "ESTIMATE_AFTER", 2)
    heard = []
    slow = sweep_from_dict({"base": "paper-noise-free", "grid": {"gains.k1": {"start": 1.0, "stop": 2.0, "num": 6}}},
                           "many.toml", log=heard.append)
    assert len(slow.point_scenarios) == 6
    assert heard == [] or heard[0].startswith("sweep many.toml: checking 6 parameter points before the first run")
    clock = iter([0.0, 10.0])  # the first two points took 10 s: 4 more take about 20 s
    monkeypatch.setattr(spec_mod, "time", SimpleNamespace(perf_counter=clock.__next__))
    sweep_from_dict({"base": "paper-noise-free", "grid": {"gains.k1": {"start": 1.0, "stop": 2.0, "num": 6}}},
                    "many.toml", log=heard.append)
    assert heard[-1] == "sweep many.toml: checking 6 parameter points before the first run (about 20 s more)"


def test_max_runs_moves_the_limit(tmp_path, capsys):
    spec = write_file(tmp_path, "mc.toml", 'base = "paper"\n[set]\nduration = 2.0\n[monte_carlo]\nseeds = 3\n')
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "a"), "--max-runs", "2"]) == 2
    assert "3 seeds = 3 runs, more than the limit of 2; " in capsys.readouterr().err
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "b"), "--max-runs", "3", "--quiet",
                     "--no-plots"]) == 0
    assert len(load_sweep(spec, max_runs=3).runs()) == 3
    # The limit a sweep was started with holds for its resume.
    (tmp_path / "b" / "runs.csv").write_text((tmp_path / "b" / "runs.csv").read_text().splitlines(True)[0])
    assert run_sweep(resume=tmp_path / "b", progress=False, plots=False).counts["done"] == 3


# ---------------------------------------------------------------------------- progress off a terminal
def test_progress_lines_off_a_terminal(exact, tmp_path, capsys, monkeypatch):
    import linkedftc.batch.engine as engine

    spec = exact.folder.parent / "exact.toml"
    monkeypatch.setattr(engine, "PROGRESS_EVERY_S", 0.0)
    run_sweep(spec, out=tmp_path / "a", workers=2, plots=False)  # progress=None: auto; stderr is no terminal
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("linkedftc sweep: ")]
    assert [ln.split()[2] for ln in lines] == [f"{i}/4" for i in range(1, 5)], err
    assert "\r" not in err
    run_sweep(spec, out=tmp_path / "b", workers=2, plots=False, progress=False)
    assert "runs" not in capsys.readouterr().err


def test_progress_lines_every_interval(exact, tmp_path, capsys, monkeypatch):
    import linkedftc.batch.engine as engine

    monkeypatch.setattr(engine, "PROGRESS_EVERY_S", 3600.0)
    run_sweep(exact.folder.parent / "exact.toml", out=tmp_path / "a", workers=2, plots=False)
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("linkedftc sweep: ")]
    assert len(lines) == 1 and lines[0].startswith("linkedftc sweep: 4/4 runs")  # the last one only


# ---------------------------------------------------------------------------- one line, never a traceback
MISTAKES = {
    "--workers 0": (["--workers", "0"], "--workers 0: give at least 1"),
    "--workers 100000": (["--workers", "100000"], "at most 1024"),
    "--max-runs 0": (["--max-runs", "0"], "--max-runs 0: give at least 1"),
}
BAD_VALUES = {
    "text for a gain": ('"gains.k1" = ["fast"]', "gains.k1"),
    "a list in a list": ('"gains.k1" = [[1.0, 2.0]]', "gains.k1"),
    "a bool for a gain": ('"gains.k1" = [true]', "gains.k1"),
    "a negative time": ('"failures[1].time" = [-5.0]', "failures[1].time"),
    "an unknown pattern": ('"failures[1].pattern" = ["2222"]', "2222"),
    "num as text": ('"gains.k1" = { start = 1.0, stop = 2.0, num = "5" }', "num"),
    "num as a float": ('"gains.k1" = { start = 1.0, stop = 2.0, num = 5.5 }', "num"),
    "an infinite step": ('"gains.k1" = { start = 1.0, stop = 2.0, step = inf }', "step = inf: must be finite"),
    "an infinite stop": ('"gains.k1" = { start = 1.0, stop = inf, num = 3 }', "stop = inf: must be finite"),
    "nan in a list": ('"gains.k1" = [nan]', "gains.k1"),
}


@pytest.mark.parametrize("case", list(MISTAKES))
def test_bad_options_are_one_line(case, tmp_path, capsys):
    extra, needle = MISTAKES[case]
    spec = write_file(tmp_path, "ok.toml", 'base = "paper"\n[monte_carlo]\nseeds = 2\n')
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "out"), *extra]) == 2
    assert needle in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("case", list(BAD_VALUES))
def test_bad_values_in_a_spec_are_one_line(case, tmp_path, capsys):
    entry, needle = BAD_VALUES[case]
    spec = write_file(tmp_path, "bad.toml", f'base = "paper"\n[grid]\n{entry}\n')
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("linkedftc sweep: error: ") and needle in line, line
    assert not (tmp_path / "out").exists()


def test_out_below_a_file_is_refused_before_any_work(tmp_path, capsys):
    spec = write_file(tmp_path, "ok.toml", 'base = "paper"\n[monte_carlo]\nseeds = 2\n')
    afile = write_file(tmp_path, "thesis.pdf", "mine")
    for out in (afile, afile / "out", afile / "a" / "b"):
        assert cli_main(["sweep", str(spec), "--out", str(out)]) == 2
        line = _one_line(capsys.readouterr().err)
        assert f"{afile} is a file, not a folder; choose another --out" in line
    assert afile.read_text() == "mine"


def test_a_full_disk_mid_sweep_is_one_line_and_loses_nothing(exact, tmp_path, capsys, monkeypatch):
    import errno

    import linkedftc.batch.files as files

    spec, reference = exact.folder.parent / "exact.toml", comparable(exact.folder)
    out = tmp_path / "out"
    real_write, calls = files.RunsFile._write, []

    def write(self, values):
        calls.append(values)
        if len(calls) == 3:  # the header and one row fit, then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device")
        real_write(self, values)

    monkeypatch.setattr(files.RunsFile, "_write", write)
    assert cli_main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--no-plots", "--quiet"]) == 1
    line = _one_line(capsys.readouterr().err)
    assert f"cannot write in {out} (No space left on device)" in line and f"--resume {out}" in line
    assert len(read_runs(out)) == 1 and json.loads((out / "sweep.json").read_text())["status"] == "interrupted"
    monkeypatch.setattr(files.RunsFile, "_write", real_write)
    assert cli_main(["sweep", "--resume", str(out), "--no-plots", "--quiet"]) == 0
    assert comparable(out) == reference


def test_resume_with_another_out_is_refused(exact, capsys, tmp_path):
    assert cli_main(["sweep", "--resume", str(exact.folder), "--out", str(tmp_path / "x")]) == 2
    assert "drop --out" in _one_line(capsys.readouterr().err)


def test_damaged_folders_are_one_line(exact, tmp_path, capsys):
    spec = exact.folder.parent / "exact.toml"
    out = tmp_path / "out"
    run_sweep(spec, out=out, workers=2, progress=False, plots=False)
    (out / "sweep.json").write_text("{not json")
    assert cli_main(["sweep", "--resume", str(out)]) == 2
    assert "sweep.json cannot be read" in _one_line(capsys.readouterr().err)
    other = tmp_path / "other"
    other.mkdir()
    (other / "runs.csv").mkdir()  # not a file
    assert cli_main(["sweep", str(spec), "--out", str(other)]) == 2
    assert "runs.csv: cannot read it" in _one_line(capsys.readouterr().err)


# ---------------------------------------------------------------------------- Dask: real processes
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """`dask scheduler` and `dask worker` processes on 127.0.0.1, each in its own process group."""

    def __init__(self, tmp: Path, env: dict):
        self.dask = Path(sys.executable).parent / "dask"
        if not self.dask.exists():
            pytest.skip("no dask command in this environment")
        self.port, self.env, self.tmp, self.workers = _free_port(), env, tmp, []
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.scheduler = self._start(["scheduler", "--host", "127.0.0.1", "--port", str(self.port),
                                      "--dashboard-address", ":0"], "scheduler")
        self._wait(lambda: self._answers(), "the scheduler")

    def _start(self, args, name):
        with (self.tmp / f"{name}-{len(self.workers)}.log").open("w") as log:
            return subprocess.Popen([str(self.dask), *args], env=self.env, cwd=self.tmp, stdout=log, stderr=log,
                                    start_new_session=True)

    def _answers(self) -> bool:
        with socket.socket() as s:
            return s.connect_ex(("127.0.0.1", self.port)) == 0

    def _wait(self, cond, what, timeout=60):
        deadline = time.monotonic() + timeout
        while not cond():
            assert time.monotonic() < deadline, f"{what} did not start within {timeout} s"
            time.sleep(0.1)

    def add_worker(self) -> subprocess.Popen:
        w = self._start(["worker", self.address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard"], "worker")
        self.workers.append(w)
        n = len(self.workers)
        self._wait(lambda: self.n_workers() >= n, "a worker")
        return w

    def n_workers(self) -> int:
        """Asked from another process: a Dask client leaves threads here, and the local pool forks."""
        code = ("import sys; from distributed import Client\n"
                "with Client(sys.argv[1], timeout='5s') as c: print(len(c.nthreads()))")
        proc = subprocess.run([sys.executable, "-c", code, self.address], capture_output=True, text=True, timeout=60)
        return int(proc.stdout.strip() or 0)

    def kill(self, proc) -> None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the nanny and its worker process
        except ProcessLookupError:
            pass
        proc.wait(timeout=10)

    def close(self) -> None:
        for p in [*self.workers, self.scheduler]:
            self.kill(p)


@pytest.fixture
def cluster(tmp_path, env):
    pytest.importorskip("distributed")
    c = Cluster(tmp_path, {**env, "LINKEDFTC_CACHE": str(tmp_path / "worker-cache")})
    yield c
    c.close()


def _dask_sweep(tmp_path, cluster, env, out, *extra):
    spec = write_file(tmp_path, "dask.toml", DASK)
    return _popen([spec, "--out", out, "--scheduler", cluster.address, "--no-plots", "--quiet", *extra],
                  {**env, "LINKEDFTC_DASK_LOST_AFTER": "3"})


@pytest.mark.slow
def test_dask_losing_one_of_two_workers_is_survived(tmp_path, cluster, env):
    cluster.add_worker()
    cluster.add_worker()
    out = tmp_path / "out"
    proc = _dask_sweep(tmp_path, cluster, env, out)
    try:
        _wait_for(lambda: _data_lines(out / "runs.csv") >= 1, 120, "a first run", proc)
        cluster.kill(cluster.workers[0])
        assert proc.wait(timeout=120) == 0, proc.stderr.read()
    finally:
        _stop(proc)
    rows = read_runs(out)
    assert sorted(int(r["run_id"]) for r in rows) == list(range(6)) and all(r["status"] == "0" for r in rows)


@pytest.mark.slow
@pytest.mark.parametrize("lose", ["every worker", "the scheduler"])
def test_dask_losing_the_cluster_is_one_line_and_resumes(lose, tmp_path, cluster, env):
    cluster.add_worker()
    out = tmp_path / "out"
    proc = _dask_sweep(tmp_path, cluster, env, out)
    try:
        _wait_for(lambda: _data_lines(out / "runs.csv") >= 1, 120, "a first run", proc)
        kept = (out / "runs.csv").read_bytes()
        t0 = time.monotonic()
        cluster.kill(cluster.workers[0] if lose == "every worker" else cluster.scheduler)
        assert proc.wait(timeout=60) == 1
        assert time.monotonic() - t0 < 30
        line = _one_line(proc.stderr.read())
    finally:
        _stop(proc)
    what = f"every Dask worker of {cluster.address}" if lose == "every worker" else \
        f"the Dask scheduler at {cluster.address}"
    assert line.startswith(f"linkedftc sweep: error: lost {what}; ") and f"--resume {out}" in line
    assert (out / "runs.csv").read_bytes().startswith(kept)  # nothing lost
    done = read_runs(out)
    assert all(r["status"] == "0" for r in done)  # no run of the lost cluster recorded as failed
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"
    # The rest, on the local pool.
    res = _cli(["--resume", out, "--workers", "2", "--no-plots"], env)
    assert res.returncode == 0 and "6 runs (6 ok" in res.stdout, res.stderr
    assert (out / "runs.csv").read_bytes().startswith(kept)


@pytest.mark.parametrize("text", ["soon", "0", "-3", "nan", "inf"])
def test_a_bad_dask_lost_after_is_one_clear_error(text, monkeypatch):
    from linkedftc.batch import cluster

    monkeypatch.setenv("LINKEDFTC_DASK_LOST_AFTER", text)
    with pytest.raises(UsageError, match="LINKEDFTC_DASK_LOST_AFTER = .*positive number of seconds"):
        cluster._lost_after()
    monkeypatch.setenv("LINKEDFTC_DASK_LOST_AFTER", "2.5")
    assert cluster._lost_after() == 2.5


def test_two_sweeps_without_out_started_together_get_two_folders(tmp_path, env):
    """Default folders are sweeps/<spec>-<time>: sweeps started in the same second take -2, -3."""
    spec = write_file(tmp_path, "tiny.toml", 'base = "paper"\n[set]\nduration = 2.0\n[monte_carlo]\nseeds = 2\n')
    procs = [_popen([spec, "--workers", "1", "--no-plots", "--quiet"], env, cwd=tmp_path) for _ in range(2)]
    try:
        errs = [p.communicate(timeout=120)[1] for p in procs]
    finally:
        for p in procs:
            _stop(p)
    assert [p.returncode for p in procs] == [0, 0], errs
    folders = sorted((tmp_path / "sweeps").iterdir())
    assert len(folders) == 2 and all(len(read_runs(f)) == 2 for f in folders), folders
