"""`linkedftc sweep`: spec expansion, refusals, local pool, a real Dask cluster, resume, dead workers.

Every run is short (a few simulated seconds).  All runs, in-process and in subprocesses, share
one cache of compiled loops (LINKEDFTC_CACHE), so each loop structure is compiled once.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from sweep_rows import TIMING, comparable, read_runs, write_file

import linkedftc
from linkedftc.batch.engine import SweepResult, run_sweep
from linkedftc.batch.engine import sweep as sweep_api
from linkedftc.batch.metrics import RUN_METRICS
from linkedftc.batch.spec import load_sweep, sweep_from_dict
from linkedftc.cli import main as cli_main
from linkedftc.errors import UsageError

# 2 x 2 grid points x 2 noise seeds on the noisy paper scenario, 5 s each, a failure at 2 s.
SMALL = """
base = "paper"
description = "test: small grid x Monte Carlo"
[set]
duration = 5.0
"failures[1].time" = 2.0
[grid]
"gains.k1" = [1.0, 2.0]
"gains.k4" = [2.0, 3.0]
[monte_carlo]
seeds = 2
seed_start = 7
[analysis]
success_time = 2.0
"""
SMALL_RUNS = 8




@pytest.fixture(scope="session")
def cli_env(loop_cache) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("LINKEDFTC_TEST_")}
    return {**env, "LINKEDFTC_CACHE": str(loop_cache)}


def _cli(args, env, timeout=120, **kw):
    return subprocess.run([sys.executable, "-m", "linkedftc", "sweep", *map(str, args)], env=env,
                          capture_output=True, text=True, timeout=timeout, **kw)








def _data_lines(path: Path) -> int:
    if not path.exists():
        return 0
    return max(path.read_bytes().count(b"\n") - 1, 0)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ---------------------------------------------------------------------------- spec expansion
def _spec(**tables):
    return sweep_from_dict({"base": "paper-noise-free", **tables}, "test.toml")


def test_grid_times_monte_carlo_counts_and_order():
    spec = _spec(set={"duration": 5.0}, grid={"gains.k1": [1.0, 2.0], "gains.k4": [2.0, 3.0, 4.0]},
                 monte_carlo={"seeds": 3, "seed_start": 5})
    runs = spec.runs()
    assert len(runs) == 2 * 3 * 3
    assert [r.run_id for r in runs] == list(range(18))
    assert spec.varied == ["gains.k1", "gains.k4", "noise.seed"]
    # The first grid field varies slowest, the seed fastest; a point's seeds are consecutive runs.
    expected = [(k1, k4, s) for k1 in (1.0, 2.0) for k4 in (2.0, 3.0, 4.0) for s in (5, 6, 7)]
    assert [(r.overrides["gains.k1"], r.overrides["gains.k4"], r.overrides["noise.seed"]) for r in runs] == expected
    assert [r.point_id for r in runs] == [i // 3 for i in range(18)]
    assert len(spec.points()) == 6
    # [set] is in every run, and the scenario built from a run's overrides has it.
    assert all(r.overrides["duration"] == 5.0 for r in runs)
    sc = spec.base.with_overrides(runs[-1].overrides)
    assert sc.duration == 5.0 and sc.gains.k1 == 2.0 and sc.gains.k4 == 4.0 and sc.noise.seed == 7


def test_monte_carlo_alone_and_default_seed_start():
    runs = _spec(monte_carlo={"seeds": 4}).runs()
    assert [r.overrides for r in runs] == [{"noise.seed": s} for s in (1, 2, 3, 4)]
    assert {r.point_id for r in runs} == {0}


def test_ranges_num_and_step():
    def grid(key, rng):
        return _spec(grid={key: rng}).grid[key]

    assert grid("gains.k1", {"start": 1.0, "stop": 2.0, "num": 5}) == pytest.approx([1.0, 1.25, 1.5, 1.75, 2.0])
    assert grid("gains.k4", {"start": 1.0, "stop": 2.0, "step": 0.25}) == pytest.approx([1.0, 1.25, 1.5, 1.75, 2.0])
    # 0.3 / 0.1 < 3 in floats: the stop is still reached
    assert grid("initial.x", {"start": 0.0, "stop": 0.3, "step": 0.1}) == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert grid("gains.k3", {"start": 3.0, "stop": 1.0, "step": -1.0}) == pytest.approx([3.0, 2.0, 1.0])
    assert grid("gains.k2", {"start": 1.0, "stop": 2.2, "step": 0.5}) == pytest.approx([1.0, 1.5, 2.0])  # stop not hit
    spec = _spec(grid={"gains.k1": {"start": 1.0, "stop": 2.0, "num": 3}, "gains.k4": {"start": 2.0, "stop": 3.0,
                                                                                        "step": 1.0}})
    assert len(spec.runs()) == 6


def test_range_with_num_one_and_single_values():
    spec = _spec(grid={"gains.k1": {"start": 1.5, "stop": 9.0, "num": 1}, "gains.k4": 2.5})
    assert spec.grid == {"gains.k1": [1.5], "gains.k4": [2.5]}
    assert len(spec.runs()) == 1


def test_random_sampling_is_reproducible_with_its_seed():
    def spec(seed, log=False):
        return _spec(random={"n": 8, "seed": seed, "switching.gamma": {"low": 0.1, "high": 100.0, "log": log},
                             "gains.k4": {"low": 2.0, "high": 4.0}})

    def draws(s):
        return [(p["switching.gamma"], p["gains.k4"]) for p in s.points()]

    s3 = spec(3)
    a, b, c = draws(s3), draws(spec(3)), draws(spec(4))
    assert a == b and a != c and len(a) == 8 and len(set(a)) == 8
    assert s3.varied == ["switching.gamma", "gains.k4"]
    assert [r.overrides for r in s3.runs()] == [{"switching.gamma": g, "gains.k4": k} for g, k in a]

    # log = true draws uniformly in log: about half below the geometric mean sqrt(0.1 * 100),
    # where a linear draw puts ~3 %.  (Many draws without validating each point: points() only.)
    def below(s):
        pts = draws(replace(s, n_random=1000))
        assert all(0.1 <= g <= 100.0 and 2.0 <= k <= 4.0 for g, k in pts)
        return np.mean([g < math.sqrt(10.0) for g, _ in pts])

    assert 0.45 < below(spec(3, log=True)) < 0.55
    assert below(s3) < 0.05


def test_random_points_combine_with_grid_and_seeds():
    spec = _spec(grid={"gains.k1": [1.0, 2.0]}, random={"n": 3, "seed": 0, "gains.k4": {"low": 2.0, "high": 4.0}},
                 monte_carlo={"seeds": 2})
    runs = spec.runs()
    assert len(runs) == 2 * 3 * 2
    assert spec.varied == ["gains.k1", "gains.k4", "noise.seed"]
    # every grid point sees the same random draws
    k4 = [[r.overrides["gains.k4"] for r in runs if r.overrides["gains.k1"] == k1] for k1 in (1.0, 2.0)]
    assert k4[0] == k4[1]


def test_run_keys_are_stable():
    grid = {"gains.k1": [1.0, 2.0], "gains.k4": [2.0, 3.0]}
    a, b = _spec(set={"duration": 5.0}, grid=grid).runs(), _spec(set={"duration": 5.0}, grid=grid).runs()
    assert [r.key for r in a] == [r.key for r in b]
    assert len({r.key for r in a}) == len(a)
    # The key is what the run does, not where it sits: the same overrides, written in another
    # order or shifted to another run id by an extra grid value, keep their key.
    c = _spec(set={"duration": 5.0}, grid={"gains.k4": [2.0, 3.0], "gains.k1": [0.5, 1.0, 2.0]}).runs()
    by_ov = {tuple(sorted(r.overrides.items())): r.key for r in c}
    assert all(by_ov[tuple(sorted(r.overrides.items()))] == r.key for r in a)
    # ... and a different [set] value changes every key.
    d = _spec(set={"duration": 6.0}, grid=grid).runs()
    assert not {r.key for r in a} & {r.key for r in d}


def test_shipped_specs_load():
    gains = load_sweep("paper-gains")
    assert len(gains.runs()) == 81 and gains.base_name == "paper-noise-free"
    mc = load_sweep("paper-monte-carlo")
    assert len(mc.runs()) == 200 and mc.seeds == tuple(range(1, 101))


def test_base_path_is_relative_to_the_spec(tmp_path):
    (tmp_path / "sub").mkdir()
    data = (Path(linkedftc.__file__).parent / "scenarios" / "paper-noise-free.toml").read_text()
    write_file(tmp_path / "sub", "mine.toml", data.replace('name = "paper-noise-free"', 'name = "mine"'))
    spec = load_sweep(write_file(tmp_path / "sub", "s.toml", 'base = "mine.toml"\n[grid]\n"gains.k1" = [1.0, 2.0]\n'))
    assert spec.base.name == "mine" and len(spec.runs()) == 2


# ---------------------------------------------------------------------------- refusals
BAD_SPECS = {
    "unknown field": ('[grid]\n"gains.k5" = [1.0]\n', ["gains.k5", "did you mean 'gains.k4'"]),
    "unknown [set] field": ('[set]\n"switching.gama" = 2.0\n[grid]\n"gains.k4" = [1.0]\n',
                            ["switching.gama", "switching.gamma"]),
    "empty grid list": ('[grid]\n"gains.k4" = []\n', ["gains.k4", "empty list"]),
    "stop before start": ('[grid]\n"gains.k4" = { start = 5.0, stop = 1.0, step = 1.0 }\n',
                          ["gains.k4", "does not lead from start = 5.0 to stop = 1.0"]),
    "zero step": ('[grid]\n"gains.k4" = { start = 1.0, stop = 5.0, step = 0.0 }\n', ["gains.k4", "step"]),
    "num 0": ('[grid]\n"gains.k4" = { start = 1.0, stop = 5.0, num = 0 }\n', ["gains.k4", "num = 0"]),
    "num and step": ('[grid]\n"gains.k4" = { start = 1.0, stop = 5.0, num = 3, step = 1.0 }\n',
                     ["gains.k4", "exactly one of num or step"]),
    "random low >= high": ('[random]\nn = 3\n"gains.k4" = { low = 2.0, high = 2.0 }\n',
                           ["[random]", "gains.k4", "low = 2.0, high = 2.0"]),
    "random log with low <= 0": ('[random]\nn = 3\n"gains.k4" = { low = 0.0, high = 2.0, log = true }\n',
                                 ["gains.k4", "log needs low > 0"]),
    "random without n": ('[random]\n"gains.k4" = { low = 1.0, high = 2.0 }\n', ["[random] n"]),
    "unknown top-level key": ('[grdi]\n"gains.k4" = [1.0]\n', ["unknown key 'grdi'", "did you mean 'grid'"]),
    "unknown curves metric": ('[grid]\n"gains.k4" = [1.0, 2.0]\n[analysis]\ncurves = ["max_abs_eror"]\n',
                              ["curves", "max_abs_eror"]),
    "unknown heatmap metric": ('[grid]\n"gains.k1" = [1.0]\n"gains.k4" = [1.0]\n'
                               '[analysis]\nheatmap = { x = "gains.k1", y = "gains.k4", metric = "rms" }\n',
                               ["[analysis.heatmap] metric = 'rms'", "rms_error"]),
    "heatmap axis not in grid": ('[grid]\n"gains.k1" = [1.0]\n"gains.k4" = [1.0]\n'
                                 '[analysis]\nheatmap = { x = "gains.k1", y = "gains.k2", metric = "max_abs_error" }\n',
                                 ["[analysis.heatmap] y = 'gains.k2': not a [grid] field"]),
    "invalid point": ('[grid]\n"gains.k1" = [1.0, -1.0]\n', ["point 1", "gains.k1 = -1.0", "must be > 0"]),
    "invalid [set] value": ('[set]\n"gains.k1" = -1.0\n[monte_carlo]\nseeds = 2\n', ["[set]", "must be > 0"]),
    "nothing varies": ('[set]\nduration = 5.0\n', ["nothing varies"]),
    "unknown [monte_carlo] key": ('[monte_carlo]\nseed = 3\n', ["[monte_carlo]", "'seed'"]),
    "seed varied twice": ('[grid]\n"noise.seed" = [1, 2]\n[monte_carlo]\nseeds = 2\n', ["noise.seed"]),
    "bad success_time": ('[grid]\n"gains.k4" = [1.0]\n[analysis]\nsuccess_time = 0.0\n', ["success_time"]),
}


@pytest.mark.parametrize("case", list(BAD_SPECS))
def test_bad_spec_is_refused_before_any_run(case, tmp_path, capsys):
    body, needles = BAD_SPECS[case]
    spec = write_file(tmp_path, "bad.toml", 'base = "paper-noise-free"\n' + body)
    out = tmp_path / "out"
    with pytest.raises(UsageError) as exc:
        run_sweep(spec, out=out, workers=1, progress=False)
    msg = str(exc.value)
    assert msg.startswith("sweep bad.toml: ") and "\n" not in msg
    for needle in needles:
        assert needle in msg, msg
    assert not out.exists()
    # The CLI: exit 2, the same message on one line, nothing written.
    assert cli_main(["sweep", str(spec), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"linkedftc sweep: error: {msg}"
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_unreadable_specs_are_refused(tmp_path):
    with pytest.raises(UsageError, match="no such file; shipped specs: chain-3-monte-carlo, paper-gains"):
        load_sweep(tmp_path / "absent.toml")
    with pytest.raises(UsageError, match="not valid TOML"):
        load_sweep(write_file(tmp_path, "broken.toml", "base = \n"))
    with pytest.raises(UsageError, match="unknown scenario 'nope'"):
        load_sweep(write_file(tmp_path, "nobase.toml", 'base = "nope"\n[grid]\n"gains.k1" = [1.0]\n'))
    with pytest.raises(UsageError, match="--workers 0"):
        run_sweep(write_file(tmp_path, "ok.toml", 'base = "paper"\n[monte_carlo]\nseeds = 2\n'), out=tmp_path / "o",
                  workers=0, progress=False)
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------------------- a small local sweep
@pytest.fixture(scope="module")
def small_spec(tmp_path_factory) -> Path:
    return write_file(tmp_path_factory.mktemp("spec"), "small.toml", SMALL)


@pytest.fixture(scope="module")
def small_local(small_spec, tmp_path_factory) -> SweepResult:
    """The small spec on a local pool of 2 workers, through the Python API."""
    res = sweep_api(small_spec, out=tmp_path_factory.mktemp("local") / "out", workers=2, progress=False)
    return res


def test_package_level_sweep_is_the_function():
    import linkedftc.batch.engine  # noqa: F401
    import linkedftc.runs.simulation  # noqa: F401 - what any use of the runtime does

    assert callable(linkedftc.sweep) and callable(linkedftc.simulate)


def test_python_api_in_a_fresh_interpreter(small_spec, tmp_path, cli_env):
    code = ("import sys, linkedftc\n"
            "res = linkedftc.sweep(sys.argv[1], out=sys.argv[2], workers=2, progress=False, plots=False)\n"
            "print(type(res).__name__, res.counts['done'], res.table.shape[0])\n")
    proc = subprocess.run([sys.executable, "-c", code, str(small_spec), str(tmp_path / "out")], env=cli_env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["SweepResult", str(SMALL_RUNS), str(SMALL_RUNS)]


def test_python_api_returns_a_sweep_result(small_local):
    assert isinstance(small_local, SweepResult)
    assert small_local.counts == {"done": SMALL_RUNS, "ok": SMALL_RUNS}
    assert small_local.spec.source == "small.toml" and small_local.wall_time > 0


def test_local_sweep_writes_every_run_once(small_local):
    folder = small_local.folder
    rows = read_runs(folder)
    assert sorted(int(r["run_id"]) for r in rows) == list(range(SMALL_RUNS))
    runs = {r.run_id: r for r in small_local.spec.runs()}
    header = (folder / "runs.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["run_id", "point_id", "key", "gains.k1"] and "noise.seed" in header
    assert {"w1_max_abs_e_x", "w2_time_to_hold_true_law", *RUN_METRICS, *TIMING} <= set(header)
    for r in rows:
        spec_run = runs[int(r["run_id"])]
        assert r["key"] == spec_run.key and int(r["point_id"]) == spec_run.point_id
        assert float(r["gains.k1"]) == spec_run.overrides["gains.k1"]
        assert int(r["noise.seed"]) == spec_run.overrides["noise.seed"]
        assert r["status"] == "0" and r["status_text"] == "ok" and r["error"] == "" and r["t_fail"] == ""
        for m in ("max_abs_error", "max_abs_e_theta", "max_final_error", "rms_error", "peak_torque",
                  "identification_rate", "min_share_after_settle", "steps_per_s", "wall_time_s"):
            assert math.isfinite(float(r[m])), (m, r[m])
        assert 0.0 <= float(r["identification_rate"]) <= 1.0
        assert int(r["n_switches"]) >= 0 and r["dominant_sequence"].startswith("1")
        assert r["w3_max_abs_e_x"] == ""  # window 3 starts at 200 s, after the 5 s run
    # Different noise seeds give different runs.
    errors = {r["max_abs_error"] for r in rows}
    assert len(errors) == SMALL_RUNS


def test_local_sweep_aggregate_json_plots_and_table(small_local):
    folder = small_local.folder
    with (folder / "aggregate.csv").open(newline="") as fh:
        agg = list(csv.DictReader(fh))
    assert [(float(a["gains.k1"]), float(a["gains.k4"])) for a in agg] == [(1.0, 2.0), (1.0, 3.0), (2.0, 2.0),
                                                                           (2.0, 3.0)]
    assert all(a["n_runs"] == "2" and a["n_failed"] == "0" and a["n_diverged"] == "0" for a in agg)
    assert "noise.seed" not in agg[0]
    rows = read_runs(folder)
    for a in agg:
        vals = [float(r["max_abs_error"]) for r in rows if (r["gains.k1"], r["gains.k4"]) == (a["gains.k1"],
                                                                                               a["gains.k4"])]
        assert float(a["max_abs_error_mean"]) == pytest.approx(np.mean(vals))
        assert float(a["max_abs_error_std"]) == pytest.approx(np.std(vals, ddof=1))
        assert float(a["max_abs_error_p5"]) <= float(a["max_abs_error_p50"]) <= float(a["max_abs_error_p95"])
    assert len(small_local.aggregate) == 4 and small_local.aggregate[0]["n_runs"] == 2

    meta = json.loads((folder / "sweep.json").read_text())
    assert meta["status"] == "complete" and meta["total_runs"] == SMALL_RUNS
    assert meta["counts"] == {"done": SMALL_RUNS, "ok": SMALL_RUNS}
    assert meta["backend"] == "local pool, 2 workers" and meta["runs_per_s"] > 0
    assert meta["spec"]["grid"] == {"gains.k1": [1.0, 2.0], "gains.k4": [2.0, 3.0]}
    assert set(meta["versions"]) >= {"linkedftc", "casadi", "numpy"}

    pngs = sorted(p.name for p in folder.glob("*.png"))
    assert pngs == ["curves_gains_k1.png", "curves_gains_k4.png", "heatmap_max_abs_error.png"]
    assert all((folder / p).stat().st_size > 1000 for p in pngs)

    table = small_local.table
    assert table.shape == (SMALL_RUNS,)
    assert sorted(table["run_id"].tolist()) == list(range(SMALL_RUNS))
    assert table["max_abs_error"].dtype == float and np.isfinite(table["max_abs_error"]).all()
    assert (table["status"] == 0).all() and set(table["status_text"]) == {"ok"}


def test_to_pandas(small_local):
    pytest.importorskip("pandas")
    df = small_local.to_pandas()
    assert len(df) == SMALL_RUNS and "max_abs_error" in df.columns


def test_local_pool_equals_one_worker(small_spec, small_local, tmp_path):
    one = run_sweep(small_spec, out=tmp_path / "one", workers=1, progress=False, plots=False)
    assert one.counts == small_local.counts
    assert comparable(one.folder) == comparable(small_local.folder)
    assert not list(one.folder.glob("*.png"))  # plots=False
    # rows are appended as runs finish; with one worker that is run order
    assert [int(r["run_id"]) for r in read_runs(one.folder)] == list(range(SMALL_RUNS))


def test_out_folder_with_a_sweep_is_refused(small_spec, small_local):
    before = (small_local.folder / "runs.csv").read_bytes()
    with pytest.raises(UsageError, match="already holds a sweep; continue it with --resume"):
        run_sweep(small_spec, out=small_local.folder, workers=1, progress=False)
    assert (small_local.folder / "runs.csv").read_bytes() == before


# ---------------------------------------------------------------------------- resume
RESUME = """
base = "paper"
[set]
duration = 150.0
[monte_carlo]
seeds = 12
"""


def test_resume_after_a_kill_runs_only_what_is_missing(tmp_path, cli_env):
    spec = write_file(tmp_path, "resume.toml", RESUME)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "linkedftc", "sweep", str(spec), "--out", str(out), "--workers",
                             "1", "--no-plots", "--quiet"], env=cli_env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while _data_lines(out / "runs.csv") < 3:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no 3 runs within 60 s"
            time.sleep(0.01)
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        proc.stderr.close()
    runs_csv = out / "runs.csv"
    text = runs_csv.read_bytes()
    kept = text[: text.rfind(b"\n") + 1]  # the complete lines (a kill mid-write leaves a partial one)
    n_before = kept.count(b"\n") - 1
    assert 3 <= n_before < 12, "the sweep finished before it was killed: give its runs more time"
    # A crash in the middle of writing a line: half a row, no newline.
    with runs_csv.open("ab") as fh:
        fh.write(b"11,0,deadbeef,12,0,ok,,,1->2,99")

    res = _cli(["--resume", out, "--no-plots"], cli_env)
    assert res.returncode == 0, res.stderr
    assert "12 runs (12 ok" in res.stdout
    final = runs_csv.read_bytes()
    assert final.startswith(kept)  # the earlier rows are untouched ...
    rows = read_runs(out)
    ids = [int(r["run_id"]) for r in rows]
    assert sorted(ids) == list(range(12))  # ... every run is there exactly once: only the missing ones ran
    assert final.count(b"\n") == 13 and b"deadbeef" not in final
    assert all(r["status"] == "0" for r in rows)
    keys = {r.run_id: r.key for r in load_sweep(spec).runs()}
    assert all(r["key"] == keys[int(r["run_id"])] for r in rows)
    assert '"status": "complete"' in (out / "sweep.json").read_text()

    # Resuming a complete sweep runs nothing and changes no row.
    again = run_sweep(resume=out, progress=False, plots=False)
    assert again.counts == {"done": 12, "ok": 12} and runs_csv.read_bytes() == final


def test_resume_refuses_a_different_spec(tmp_path, capsys):
    spec = write_file(tmp_path, "a.toml", 'base = "paper"\n[set]\nduration = 2.0\n[monte_carlo]\nseeds = 2\n')
    out = tmp_path / "out"
    run_sweep(spec, out=out, workers=1, progress=False, plots=False)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    other = write_file(tmp_path, "b.toml", 'base = "paper"\n[set]\nduration = 3.0\n[monte_carlo]\nseeds = 2\n')
    assert cli_main(["sweep", str(other), "--resume", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.endswith(f"{other} is not the spec this sweep was started with")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    # The same spec (any file with the same content) is accepted.
    same = write_file(tmp_path, "c.toml", spec.read_text())
    assert cli_main(["sweep", str(same), "--resume", str(out), "--quiet"]) == 0
    # A folder without a sweep is refused.
    assert cli_main(["sweep", "--resume", str(tmp_path)]) == 2
    assert "no sweep.json there" in capsys.readouterr().err


def test_resume_refuses_rows_made_with_other_settings(tmp_path):
    spec = write_file(tmp_path, "a.toml", 'base = "paper"\n[set]\nduration = 2.0\n[monte_carlo]\nseeds = 2\n')
    out = tmp_path / "out"
    run_sweep(spec, out=out, workers=1, progress=False, plots=False)
    text = (out / "runs.csv").read_text()
    key = read_runs(out)[0]["key"]
    (out / "runs.csv").write_text(text.replace(key, "0" * 12))
    with pytest.raises(UsageError, match="other settings than this spec gives"):
        run_sweep(resume=out, progress=False)


# ---------------------------------------------------------------------------- failures
CRASH = 'base = "paper"\n[set]\nduration = 2.0\n[monte_carlo]\nseeds = 5\n'


def test_a_worker_that_dies_is_retried_once_then_recorded(tmp_path, monkeypatch):
    monkeypatch.setenv("LINKEDFTC_TEST_CRASH_RUN", "1")
    res = run_sweep(write_file(tmp_path, "crash.toml", CRASH), out=tmp_path / "out", workers=2, progress=False,
                    plots=False)
    rows = {int(r["run_id"]): r for r in read_runs(res.folder)}
    assert sorted(rows) == [0, 1, 2, 3, 4]
    bad = rows.pop(1)
    assert bad["status"] == "-1" and bad["status_text"] == "failed"
    assert bad["error"] == "worker process died (exit code 1) while running it (attempt 2)"
    assert bad["noise.seed"] == "2" and bad["max_abs_error"] == ""
    assert all(r["status"] == "0" for r in rows.values())  # the sweep went on
    assert res.counts == {"done": 5, "ok": 4, "failed": 1}
    with (res.folder / "aggregate.csv").open() as fh:
        agg = next(csv.DictReader(fh))
    assert agg["n_runs"] == "5" and agg["n_failed"] == "1"


def test_a_worker_that_dies_once_is_rerun(tmp_path, monkeypatch):
    markers = tmp_path / "markers"
    markers.mkdir()
    monkeypatch.setenv("LINKEDFTC_TEST_CRASH_RUN", "0,3")
    monkeypatch.setenv("LINKEDFTC_TEST_CRASH_ONCE_DIR", str(markers))
    res = run_sweep(write_file(tmp_path, "crash.toml", CRASH), out=tmp_path / "out", workers=2, progress=False,
                    plots=False)
    assert sorted(p.name for p in markers.iterdir()) == ["crash-0", "crash-3"]  # both died once
    rows = read_runs(res.folder)
    assert sorted(int(r["run_id"]) for r in rows) == [0, 1, 2, 3, 4]
    assert all(r["status"] == "0" and r["error"] == "" for r in rows)
    assert res.counts == {"done": 5, "ok": 5}


def test_cli_reports_failed_runs(tmp_path, cli_env):
    env = {**cli_env, "LINKEDFTC_TEST_CRASH_RUN": "0"}
    proc = _cli([write_file(tmp_path, "crash.toml", CRASH), "--out", tmp_path / "out", "--workers", "1", "--no-plots"],
                env)
    assert proc.returncode == 1, proc.stderr  # failed runs: exit 1, after every other run finished
    assert "5 runs (4 ok, 0 diverged, 1 failed)" in proc.stdout
    assert "1 runs failed; see the error column of" in proc.stderr


DIVERGE = """
base = "paper-noise-free"
[set]
duration = 30.0
allow_noncompensable = true
"failures[1].time" = 1.0
[grid]
# 0011 (both wheels of Robot 1 failed) is not compensable and not in the bank: it diverges
"failures[1].pattern" = ["0011", "0111"]
"""


def test_a_diverging_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    res = run_sweep(write_file(tmp_path, "diverge.toml", DIVERGE), out=tmp_path / "out", workers=2, progress=False)
    rows = {int(r["run_id"]): r for r in read_runs(res.folder)}
    assert sorted(rows) == [0, 1]
    bad, good = rows[0], rows[1]
    assert bad["failures[1].pattern"] == "0011" and good["failures[1].pattern"] == "0111"
    assert int(bad["status"]) > 0 and bad["status_text"] not in ("", "ok", "failed") and bad["error"] == ""
    assert 1.0 < float(bad["t_fail"]) < 30.0
    assert math.isfinite(float(bad["max_abs_error"]))  # the rows up to the divergence are measured
    assert good["status"] == "0" and good["t_fail"] == ""
    assert res.counts == {"done": 2, "diverged": 1, "ok": 1}
    with (res.folder / "aggregate.csv").open() as fh:
        agg = {a["failures[1].pattern"]: a for a in csv.DictReader(fh)}
    assert agg["0011"]["n_diverged"] == "1" and agg["0111"]["n_diverged"] == "0"
    assert (res.folder / "curves_failures1_pattern.png").is_file()  # a non-numeric field still plots


def test_a_sweep_over_the_parameters_of_its_model(tmp_path):
    """[set] model = ... brings that model's parameters: a [grid] over one of them runs, and a
    value across its bound is refused before any run."""
    spec = _spec(set={"model": "massive-link", "duration": 1.0}, grid={"parameters.m_L": [2.0, 8.0]})
    assert [sc.parameter_dict()["m_L"] for sc in spec.point_scenarios] == [2.0, 8.0]
    res = run_sweep(spec, out=tmp_path / "out", workers=1, progress=False, plots=False)
    rows = read_runs(res.folder)
    assert [r["parameters.m_L"] for r in rows] == ["2.0", "8.0"] and {r["status"] for r in rows} == {"0"}
    with pytest.raises(UsageError, match=re.escape("[parameters] m_L = -5.0: must be >= 0 (kg)")):
        _spec(set={"model": "massive-link", "duration": 1.0}, grid={"parameters.m_L": [2.0, -5.0]})


# ---------------------------------------------------------------------------- Dask
# Last in the file: a closed LocalCluster leaves a thread behind, and forking a threaded process
# (the local pool's workers) warns on Python >= 3.12.
def test_dask_cluster_matches_local_pool(small_spec, small_local, tmp_path, cli_env):
    distributed = pytest.importorskip("distributed")
    # The workers start with an empty cache of their own: the compiled loop reaches them as
    # bytes scattered by the client and is installed there.
    worker_cache = tmp_path / "worker-cache"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, env={"LINKEDFTC_CACHE": str(worker_cache)}) as cluster:
        address = cluster.scheduler_address
        res = run_sweep(small_spec, out=tmp_path / "dask", scheduler=address, progress=False, plots=False)
        proc = _cli([small_spec, "--out", tmp_path / "dask-cli", "--scheduler", address, "--quiet", "--no-plots"],
                    cli_env)
    assert proc.returncode == 0, proc.stderr
    assert res.counts == {"done": SMALL_RUNS, "ok": SMALL_RUNS}
    local = comparable(small_local.folder)
    assert comparable(res.folder) == local
    assert comparable(tmp_path / "dask-cli") == local
    assert f"dask {address}" in (res.folder / "sweep.json").read_text()
    assert list(worker_cache.glob("loop-*.so")), "the workers did not install the scattered loop"


def test_absent_scheduler_fails_fast_and_runs_nothing(small_spec, tmp_path, cli_env):
    pytest.importorskip("distributed")
    address = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.monotonic()
    proc = _cli([small_spec, "--out", tmp_path / "out", "--scheduler", address], cli_env, timeout=60)
    elapsed = time.monotonic() - t0
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("linkedftc sweep: error: no Dask scheduler answers at " + address)
    assert elapsed < 12, elapsed
    assert not (tmp_path / "out").exists()


def test_heatmap_over_noise_seeds_reads_the_runs(tmp_path):
    """A heatmap with noise.seed as an axis: the aggregated points average the seeds away, so each cell is
    read from the runs (it used to end the sweep with KeyError 'noise.seed' after the runs)."""
    from linkedftc.batch.plots import heatmap

    spec = load_sweep(write_file(tmp_path, "s.toml", 'base = "paper-noise-free"\n[grid]\n"noise.seed" = [1, 2]\n'
                                 '"switching.gamma" = [1.0, 3.0]\n[analysis]\nheatmap = { x = "switching.gamma", '
                                 'y = "noise.seed", metric = "max_final_error" }\n'))
    rows = [{"noise.seed": s, "switching.gamma": g, "max_final_error": 0.1 * s + g} for s in (1, 2) for g in (1.0, 3.0)]
    agg = [{"switching.gamma": g, "max_final_error_mean": 0.15 + g} for g in (1.0, 3.0)]  # no seed: averaged
    path = heatmap(spec, agg, tmp_path, rows)
    assert path is not None and path.stat().st_size > 1000
