"""Fault injection for `simulate`: divergence on both backends, output folders that are never
lost or half-written, bad sizes and names refused before any work, Ctrl-C at random moments.

Every guard is made to trip; each test runs a few simulated seconds without figures (the
Ctrl-C tests draw figures, to have a long write phase to interrupt).  All runs share the
session's cache of compiled loops, except where a test needs an empty one.
"""

from __future__ import annotations

import io
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from linkedftc.errors import LinkedFTCError, UsageError
from linkedftc.loop.compiled import CompiledLoop, VirtualMachineLoop, get_loop
from linkedftc.loop.structure import STATUS_HEADING, STATUS_JACKKNIFE, STATUS_NON_FINITE
from linkedftc.outputs.progress import Progress
from linkedftc.outputs.result import SimulationResult, csv_columns
from linkedftc.outputs.run_folder import MARKER, RunFolder
from linkedftc.outputs.writers import FORMATS, Format
from linkedftc.runs.simulation import check_run_size, run_bytes, simulate
from linkedftc.scenarios.loop_inputs import loop_structure
from linkedftc.scenarios.scenario import SCENARIO_DIR, load_scenario

BASE_FILES = {MARKER, "trajectory.csv", "trajectory.npz", "summary.json", "report.html"}


@pytest.fixture
def cache(loop_cache) -> Path:
    """The session's cache of compiled loops (conftest.py), which LINKEDFTC_CACHE names."""
    return loop_cache


def cli(*args, cwd: Path, env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-m", "linkedftc", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def one_line(proc: subprocess.CompletedProcess) -> str:
    # (a short run of a shipped scenario also says that its later failures never happen: a notice)
    lines = [line for line in proc.stderr.strip().splitlines() if ": notice: " not in line]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def hidden(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


# ---------------------------------------------------------------------------- divergence

#: id -> (status, overrides, duration): a run that trips each stop within a few seconds.
FAILED_AT_HALF_SECOND = {"allow_noncompensable": True}
STOPS = {
    # gamma dt = 3 puts the RK4 step of the filters (59) outside its stability region: eta_hat
    # grows by 1.375 per step until it overflows, while the plant stays sane.
    "non-finite": (STATUS_NON_FINITE, {"switching.gamma": 3000.0}, 3.0),
    # Only tau_1r works from t = 0.5 s: the link folds.
    "jackknife": (STATUS_JACKKNIFE, {**FAILED_AT_HALF_SECOND, "failures": [
        {"time": 0.0, "pattern": "1111"}, {"time": 0.5, "pattern": "1000"}]}, 6.0),
    # Every wheel fails at t = 0.5 s: the robots coast while the figure eight turns away.
    "heading": (STATUS_HEADING, {**FAILED_AT_HALF_SECOND, "failures": [
        {"time": 0.0, "pattern": "1111"}, {"time": 0.5, "pattern": "0000"}]}, 6.0),
}


def stop_scenario(name: str):
    _, overrides, duration = STOPS[name]
    return load_scenario("paper-noise-free").with_overrides({"duration": duration, **overrides})


def _check_stopped(res, code: int):
    sc = res.scenario
    assert res.status == code and res.status_text == res.structure.status_texts[code]
    assert res.t_fail is not None and 0.5 < res.t_fail < sc.duration
    assert res.steps == round(res.t_fail / sc.dt)
    assert len(res.t) > 10 and res.t[-1] <= res.t_fail and res.t[-1] > res.t_fail - sc.logging.interval - 1e-9
    assert np.isfinite(res.logs).all()  # the step that went wrong is not logged
    assert res.windows[-1]["end"] == pytest.approx(res.t_fail)


@pytest.mark.parametrize("stop", list(STOPS))
def test_each_stop_trips_on_both_backends(stop):
    code = STOPS[stop][0]
    sc = stop_scenario(stop)
    st = loop_structure(sc)
    compiled = get_loop(st)
    assert isinstance(compiled, CompiledLoop)
    c = simulate(sc, progress=False, loop=compiled)
    vm = simulate(sc, progress=False, loop=VirtualMachineLoop(st))
    for res in (c, vm):
        _check_stopped(res, code)
    assert vm.backend == "CasADi virtual machine" and c.backend == "compiled C"
    assert (vm.steps, vm.t_fail) == (c.steps, c.t_fail)
    np.testing.assert_allclose(vm.logs, c.logs, rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(vm.events, c.events)


def test_a_stop_in_a_later_chunk_is_found(monkeypatch):
    """The stop falls in the 3rd chunk: the rows of the earlier chunks are kept, none after."""
    import linkedftc.runs.simulation as simulation

    whole = simulate(stop_scenario("non-finite"), progress=False)
    monkeypatch.setattr(simulation, "CHUNK_STEPS", 500)
    chunked = simulate(stop_scenario("non-finite"), progress=False)
    assert chunked.steps == whole.steps == 1140 and chunked.status == STATUS_NON_FINITE
    assert np.array_equal(chunked.logs, whole.logs)


@pytest.mark.parametrize("backend", ["compiled", "vm"])
def test_non_finite_at_the_first_step(backend):
    """m1 = 1e200 overflows the first step (issue 7: it used to exit 0 with all-NaN rows)."""
    sc = load_scenario("paper").with_overrides({"duration": 2.0, "parameters.m1": 1e200})
    st = loop_structure(sc)
    res = simulate(sc, progress=False, loop=get_loop(st) if backend == "compiled" else VirtualMachineLoop(st))
    assert res.status == STATUS_NON_FINITE and res.status_text == "non-finite state"
    assert res.steps == 0 and res.t_fail == 0.0 and res.logs.shape == (0, len(st.log_names))
    json.dumps(res.summary())


@pytest.mark.parametrize("stop", list(STOPS))
def test_cli_exits_3_and_keeps_what_was_computed(stop, tmp_path):
    code, overrides, duration = STOPS[stop]
    sets = []
    for key, value in overrides.items():
        if key == "failures":
            items = ", ".join(f'{{time = {f["time"]}, pattern = "{f["pattern"]}"}}' for f in value)
            sets += ["--set", f"failures=[{items}]"]
        else:
            sets += ["--set", f"{key}={str(value).lower()}"]
    out = tmp_path / "run"
    proc = cli("simulate", "paper-noise-free", "--duration", duration, *sets, "--out", out, "--quiet", "--no-plots",
               cwd=tmp_path)
    assert proc.returncode == 3, proc.stderr
    line = one_line(proc)
    text = loop_structure(stop_scenario(stop)).status_texts[code]
    assert "diverged" in line and text in line and str(out) in line
    status = json.loads((out / "summary.json").read_text())["status"]
    assert status["code"] == code and status["text"] == text and 0.5 < status["time"] < duration
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert len(data) > 10 and np.isfinite(data).all()
    assert data[-1, 0] <= status["time"] and data[-1, 0] > status["time"] - 0.011
    back = SimulationResult.load(out)
    assert back.status == code and back.t_fail == status["time"] and len(back.t) == len(data)
    assert set(p.name for p in out.iterdir()) == BASE_FILES and hidden(tmp_path) == []


def test_cli_m1_1e200_exits_3_with_an_empty_trajectory(tmp_path):
    """Issue 7's case, with figures: a run with no row writes no figure, and no traceback."""
    out = tmp_path / "run"
    proc = cli("simulate", "paper", "--duration", 20, "--set", "parameters.m1=1e200", "--out", out, "--quiet",
               cwd=tmp_path)
    assert proc.returncode == 3, proc.stderr
    assert "non-finite state" in one_line(proc)
    columns = csv_columns(loop_structure(load_scenario("paper")))
    assert (out / "trajectory.csv").read_text().strip().split(",")[: len(columns)] == list(columns)
    assert json.loads((out / "summary.json").read_text())["status"] == {"code": 1, "text": "non-finite state",
                                                                        "time": 0.0}


# ---------------------------------------------------------------------------- run folders


@pytest.fixture(scope="module")
def short_result():
    return simulate(load_scenario("paper").with_overrides({"duration": 2.0}), progress=False)


def test_save_writes_the_folder_and_load_reads_it_back(short_result, tmp_path):
    res = short_result
    files = res.save(tmp_path / "run", plots=False, mat=True)
    assert {f.name for f in files} == BASE_FILES - {MARKER} | {"trajectory.mat"}
    assert all(f.parent == tmp_path / "run" and f.is_file() for f in files)
    assert json.loads((tmp_path / "run" / MARKER).read_text())["tool"] == "linkedftc"
    back = SimulationResult.load(tmp_path / "run")
    assert np.array_equal(back.logs, res.logs) and np.array_equal(back.events, res.events)
    assert back.scenario == res.scenario and back.windows == res.windows
    assert (back.steps, back.status, back.backend) == (res.steps, res.status, res.backend)
    with np.load(tmp_path / "run" / "trajectory.npz", allow_pickle=False) as z:
        columns, units = list(z["_columns"]), list(z["_units"])
        assert columns == res.table()[0] and len(units) == len(columns)
        assert units[columns.index("omega1")] == "rad/s" and units[columns.index("tau_1r")] == "N m"
        assert z["active_law"].dtype == np.int16 and np.array_equal(z["active_law"], res.active_law)
        assert json.loads(str(z["_scenario"]))["name"] == "paper"
    assert hidden(tmp_path) == []


def test_load_refuses_what_linkedftc_did_not_write(tmp_path):
    (tmp_path / "trajectory.npz").write_bytes(b"not a zip file")
    with pytest.raises(UsageError, match="not a trajectory.npz written by linkedftc"):
        SimulationResult.load(tmp_path)


def test_force_replaces_only_a_linkedftc_folder(short_result, tmp_path):
    res = short_result
    res.save(tmp_path / "run", plots=False)
    with pytest.raises(UsageError, match="exists; choose another --out or pass --force"):
        res.save(tmp_path / "run", plots=False)
    (tmp_path / "run" / "old-only.txt").write_text("from the first run")
    res.save(tmp_path / "run", plots=False, force=True)
    assert {p.name for p in (tmp_path / "run").iterdir()} == BASE_FILES  # replaced, not merged
    thesis = tmp_path / "thesis"
    thesis.mkdir()
    (thesis / "chapter1.tex").write_text("years of work")
    with pytest.raises(UsageError, match=r"not written by linkedftc .*not even with --force"):
        res.save(thesis, plots=False, force=True)
    assert snapshot(thesis) == {"chapter1.tex": b"years of work"}
    empty = tmp_path / "empty"
    empty.mkdir()
    res.save(empty, plots=False)  # an empty folder holds nothing to lose
    assert {p.name for p in empty.iterdir()} == BASE_FILES
    assert hidden(tmp_path) == []


def test_cli_force_refuses_a_user_folder(tmp_path):
    user = tmp_path / "mine"
    user.mkdir()
    (user / "notes.txt").write_text("keep me")
    proc = cli("simulate", "paper-noise-free", "--duration", 1, "--out", user, "--force", "--quiet", cwd=tmp_path)
    assert proc.returncode == 2
    line = one_line(proc)
    assert "not written by linkedftc" in line and MARKER in line
    assert snapshot(user) == {"notes.txt": b"keep me"} and hidden(tmp_path) == []


def test_a_failed_write_keeps_the_folder_it_was_to_replace(short_result, tmp_path, monkeypatch):
    res = short_result
    res.save(tmp_path / "run", plots=False)
    before = snapshot(tmp_path / "run")

    def disk_full(path):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setitem(FORMATS, "npz", Format("trajectory.npz", lambda res, folder: disk_full(folder / "x.npz")))
    with pytest.raises(LinkedFTCError, match="No space left on device.*left as it was"):
        res.save(tmp_path / "run", plots=False, force=True)
    assert snapshot(tmp_path / "run") == before and hidden(tmp_path) == []


def test_a_swap_cut_short_is_healed(short_result, tmp_path):
    """Killed between the two renames: the old folder waits as .run.replaced and is put back."""
    res = short_result
    res.save(tmp_path / "run", plots=False)
    before = snapshot(tmp_path / "run")
    os.rename(tmp_path / "run", tmp_path / ".run.replaced")
    stale = tmp_path / ".run.partial"
    stale.mkdir()
    (stale / MARKER).write_text('{"tool": "linkedftc"}')
    with pytest.raises(UsageError, match="exists"):
        RunFolder(tmp_path / "run")
    assert snapshot(tmp_path / "run") == before
    with RunFolder(tmp_path / "run", force=True) as f:  # the stale .partial (ours) is started afresh
        assert f.path == stale and os.listdir(stale) == [MARKER]
        (stale / "new.txt").write_text("new")
    assert set(os.listdir(tmp_path / "run")) == {MARKER, "new.txt"} and hidden(tmp_path) == []


def _immutable(folder: Path):
    """Make ``folder`` unwritable, for root too (chattr +i); None when this system cannot."""
    if os.geteuid() != 0:
        folder.chmod(0o555)
        return lambda: folder.chmod(0o755)
    if shutil.which("chattr") is None:
        return None
    if subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode != 0:
        return None
    return lambda: subprocess.run(["chattr", "-i", str(folder)], check=True)


BAD_OUT = {
    "below-a-file": (lambda tmp: tmp / "a-file" / "run", "is a file, not a folder"),
    "is-a-file": (lambda tmp: tmp / "a-file", "is a file; choose a folder"),
    "not-creatable": (lambda tmp: Path("/proc/linkedftc-no-such/run"), "cannot write there"),
    "read-only": (lambda tmp: tmp / "locked" / "run", "cannot write there"),
}


@pytest.mark.parametrize(("case", "how"), [(c, "in-process") for c in BAD_OUT] + [("is-a-file", "subprocess")])
def test_bad_out_is_refused_before_any_work(case, how, tmp_path, main_here, monkeypatch):
    """Refused at once: the empty cache given to the run stays empty (nothing was compiled).  Each case
    in-process (main_here), one also as a ``python -m linkedftc`` process."""
    (tmp_path / "a-file").write_text("x")
    (tmp_path / "locked").mkdir()
    undo = _immutable(tmp_path / "locked") if case == "read-only" else (lambda: None)
    if undo is None:
        pytest.skip("cannot make a folder read-only here")
    fresh = tmp_path / "fresh-cache"
    fresh.mkdir()
    path, words = BAD_OUT[case]
    try:
        t0 = time.perf_counter()
        args = ("simulate", "paper", "--out", path(tmp_path), "--quiet")
        if how == "subprocess":
            proc = cli(*args, cwd=tmp_path, env={"LINKEDFTC_CACHE": str(fresh)})
        else:
            monkeypatch.setenv("LINKEDFTC_CACHE", str(fresh))
            proc = main_here(*args, cwd=tmp_path)
        elapsed = time.perf_counter() - t0
    finally:
        undo()
    assert proc.returncode == 2, proc.stderr
    assert words in one_line(proc)
    assert list(fresh.iterdir()) == [] and elapsed < 30
    assert (tmp_path / "a-file").read_text() == "x" and list((tmp_path / "locked").iterdir()) == []
    assert hidden(tmp_path) == []


def test_missing_parents_are_created_and_removed_again_on_failure(short_result, tmp_path, monkeypatch):
    res = short_result
    with monkeypatch.context() as m:
        m.setitem(FORMATS, "summary", Format("summary.json", lambda res, folder: 1 / 0))
        with pytest.raises(ZeroDivisionError):
            res.save(tmp_path / "a" / "b" / "run", plots=False)
    assert list(tmp_path.iterdir()) == []
    res.save(tmp_path / "a" / "b" / "run", plots=False)
    assert {p.name for p in (tmp_path / "a" / "b" / "run").iterdir()} == BASE_FILES


# ---------------------------------------------------------------------------- bad input


BAD_INPUT = {
    "shorter-than-a-step": (("--duration", "0.0004"), ("duration", "shorter than one step", "dt = 0.001")),
    "not-whole-steps": (("--duration", "2.0005"), ("not a whole number of steps", "2 s or 2.001 s")),
    "not-whole-steps-dt": (("--dt", "0.0007"), ("not a whole number of steps", "499.9995 s or 500.0002 s")),
    "huge": (("--duration", "1e9"), ("would need about", "TiB", "limit of 2 GiB", "shorten the duration")),
    "name-slash": (("--set", 'name="../../outside"'), ("name", "'../../outside'", "letters, digits")),
    "name-dots": (("--set", 'name="a..b"'), ("name", "no '..'")),
    "name-space": (("--set", 'name="my run"'), ("name", "e.g. name = \"my-run\"")),
    "name-empty": (("--set", 'name=""'), ("name",)),
}


@pytest.mark.parametrize(("case", "how"), [(c, "in-process") for c in BAD_INPUT] + [("huge", "subprocess")])
def test_bad_input_is_one_line_exit_2_before_any_work(case, how, tmp_path, main_here, monkeypatch):
    """Each case in-process (main_here), one also as a ``python -m linkedftc`` process."""
    args, words = BAD_INPUT[case]
    fresh = tmp_path / "fresh-cache"
    fresh.mkdir()
    if how == "subprocess":
        proc = cli("simulate", "paper", *args, "--quiet", cwd=tmp_path, env={"LINKEDFTC_CACHE": str(fresh)})
    else:
        monkeypatch.setenv("LINKEDFTC_CACHE", str(fresh))
        proc = main_here("simulate", "paper", *args, "--quiet", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    line = one_line(proc)
    assert line.startswith("linkedftc simulate: error: ")
    for w in words:
        assert w in line, (w, line)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fresh-cache"] and list(fresh.iterdir()) == []


def test_a_scenario_file_cannot_name_its_way_out_of_runs(tmp_path):
    text = (SCENARIO_DIR / "paper-noise-free.toml").read_text()
    assert text.count('\nname = "paper-noise-free"\n') == 1
    (tmp_path / "evil.toml").write_text(text.replace('\nname = "paper-noise-free"\n', '\nname = "../../evil"\n'))
    proc = cli("simulate", "evil.toml", "--duration", 1, "--quiet", cwd=tmp_path)
    assert proc.returncode == 2 and "name = '../../evil'" in one_line(proc)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["evil.toml"]


def test_run_size_limit_is_measured_and_adjustable(monkeypatch):
    sc = load_scenario("paper")
    n_log = len(loop_structure(sc).log_names)
    rows = sc.duration / sc.logging.interval
    assert run_bytes(sc) >= rows * n_log * 8 and run_bytes(sc) < 50e6  # the paper: about 19 MB
    check_run_size(sc)
    monkeypatch.setenv("LINKEDFTC_MAX_RUN_GB", "0.01")
    with pytest.raises(UsageError, match=r"above the limit of 10.2 MiB.*at most \d+(\.\d+)? s.*logging.interval"):
        check_run_size(sc)
    with pytest.raises(UsageError, match="above the limit"):
        simulate(sc, progress=False)  # the library refuses too, before any work
    monkeypatch.setenv("LINKEDFTC_MAX_RUN_GB", "lots")
    with pytest.raises(UsageError, match="LINKEDFTC_MAX_RUN_GB = 'lots'"):
        check_run_size(sc)


# ---------------------------------------------------------------------------- progress


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def _drive(seconds_per_percent: float, mode="lines") -> str:
    clock, out = FakeClock(), io.StringIO()
    bar = Progress(100_000, mode, dt=0.001, stream=out, clock=clock)
    for done in range(1_000, 100_001, 1_000):
        clock.now += seconds_per_percent
        bar.update(done)
    bar.close()
    return out.getvalue()


def test_progress_lines_off_a_terminal_only_for_long_runs():
    assert _drive(0.04) == ""  # a 4 s run: silent (and so are the tests' captured outputs)
    lines = _drive(1.0).splitlines()  # 100 s: a line at each tenth after the first 5 s
    assert len(lines) == 9 and lines[0].startswith("linkedftc: 10% of the run (10 of 100 s simulated)")
    late = _drive(0.15).splitlines()  # 15 s: silent up to 33 %, then at 40, 50, ... 90 %
    assert [line.split("%")[0] for line in late] == ["linkedftc: 40", *(f"linkedftc: {k}" for k in range(50, 100, 10))]
    assert all(line.startswith("linkedftc: ") and "left" in line for line in lines)
    hours = _drive(300.0).splitlines()  # 30000 s: the tenths are 50 min apart, so a line every minute too
    assert len(hours) == 99


def test_progress_bar_on_a_terminal_is_redrawn_in_place():
    text = _drive(0.01, mode="bar")
    assert text.count("\r") == 100 and "100.0%" in text and text.endswith("\n") and text.count("\n") == 1


def test_cli_short_run_off_a_terminal_prints_no_progress(tmp_path):
    proc = cli("simulate", "paper-noise-free", "--duration", 2, "--out", tmp_path / "run", "--no-plots", cwd=tmp_path)
    assert proc.returncode == 0
    assert [line for line in proc.stderr.splitlines() if ": notice: " not in line] == []  # the notice: 4 failures


# ---------------------------------------------------------------------------- Ctrl-C


def _wait_for(path: Path, proc: subprocess.Popen, timeout: float = 60.0) -> bool:
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        if path.exists():
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.005)
    return False


#: (seconds after the run folder was opened, empty cache): the first catches the compile (an
#: empty cache) or the run, the others the run and the writing of the figures; the delays are
#: drawn from a seeded generator printed with any failure (one seed per test run: pytest-xdist's
#: workers collect the same delays from the run's shared id).
SEED = (int(os.environ["PYTEST_XDIST_TESTRUNUID"][:7], 16) if "PYTEST_XDIST_TESTRUNUID" in os.environ
        else random.randrange(1 << 30))
DELAYS = [(round(random.Random(SEED + i).uniform(lo, hi), 3), fresh)
          for i, (lo, hi, fresh) in enumerate([(0.0, 1.0, True), (0.0, 1.5, False), (0.5, 3.0, False)])]


@pytest.mark.parametrize(("delay", "fresh_cache"), DELAYS, ids=[f"{d}s{'-fresh' if f else ''}" for d, f in DELAYS])
def test_ctrl_c_at_a_random_moment_loses_nothing(delay, fresh_cache, tmp_path, cache):
    out = tmp_path / "run"
    first = cli("simulate", "paper-noise-free", "--duration", 1, "--out", out, "--quiet", "--no-plots", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    before = snapshot(out)
    env = {**os.environ, "LINKEDFTC_CACHE": str(tmp_path / "fresh-cache" if fresh_cache else cache)}
    proc = subprocess.Popen([sys.executable, "-m", "linkedftc", "simulate", "paper", "--duration", "300",
                             "--out", str(out), "--force", "--quiet"], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        opened = _wait_for(tmp_path / ".run.partial", proc)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    where = f"seed {SEED}, delay {delay} s"
    assert opened, (where, err)
    assert "Traceback" not in err, (where, err)
    assert hidden(tmp_path) == [], where  # no .run.partial, no .run.replaced
    assert proc.returncode in (0, 130), (where, proc.returncode, err)
    if proc.returncode == 130:
        lines = err.strip().splitlines()
        assert lines[-1] == "linkedftc simulate: interrupted" and (fresh_cache or len(lines) == 1), (where, err)
    # Either the folder it was replacing, intact, or the new one, complete: never a mix.
    if snapshot(out) != before:
        assert {p.name for p in out.iterdir()} >= BASE_FILES and len(list(out.glob("*.png"))) == 5, where
        assert json.loads((out / "summary.json").read_text())["scenario"]["duration"] == 300.0, where
    else:
        assert proc.returncode == 130, where


# ------------------------------------------------------------------------ two runs at once
def test_a_folder_being_written_is_refused_and_left_alone(tmp_path):
    """Another run holds the folder's lock: refused at once, its staging folder untouched."""
    from linkedftc.locks import FileLock

    other = FileLock(tmp_path / ".run.lock", remove=True)
    assert other.acquire()
    staging = tmp_path / ".run.partial"
    staging.mkdir()
    (staging / MARKER).write_text('{"tool": "linkedftc"}')
    (staging / "trajectory.csv").write_text("being written")
    try:
        proc = cli("simulate", "paper-noise-free", "--duration", 1, "--no-plots", "--quiet", "--out",
                   tmp_path / "run", cwd=tmp_path)
    finally:
        other.release()
    assert proc.returncode == 2
    assert "being written by another linkedftc run" in one_line(proc) and f"pid {os.getpid()}" in proc.stderr
    assert (staging / "trajectory.csv").read_text() == "being written" and not (tmp_path / "run").exists()


def run_together(args: list, cwd: Path, n: int = 2) -> list[tuple[int, str]]:
    """Start ``n`` CLI processes at once; their (exit code, stderr)."""
    procs = [subprocess.Popen([sys.executable, "-m", "linkedftc", *map(str, args)], cwd=cwd, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(n)]
    errs = [p.communicate(timeout=120)[1] for p in procs]
    return [(p.returncode, err) for p, err in zip(procs, errs, strict=True)]


def test_two_runs_to_one_folder_at_once(tmp_path):
    """Started together on one --out: one writes the folder, the other is refused (exit 2); the
    folder is whole, and no lock or staging folder is left."""
    results = run_together(["simulate", "paper-noise-free", "--duration", 2, "--no-plots", "--quiet", "--out",
                            tmp_path / "run"], tmp_path)
    assert sorted(code for code, _ in results) == [0, 2], results
    refused = next(err for code, err in results if code == 2)
    assert "Traceback" not in refused and ("being written by another" in refused or "exists" in refused)
    assert set(os.listdir(tmp_path / "run")) >= BASE_FILES and hidden(tmp_path) == []
    assert SimulationResult.load(tmp_path / "run").steps == 2000


def test_default_folders_of_runs_in_the_same_second_differ(tmp_path):
    """Without --out, runs started in the same second get runs/<name>-<time>, then -2, -3."""
    results = run_together(["simulate", "paper-noise-free", "--duration", 1, "--no-plots", "--quiet"], tmp_path)
    assert [code for code, _ in results] == [0, 0], results
    runs = sorted(os.listdir(tmp_path / "runs"))
    assert len(runs) == 2 and all(r.startswith("paper-noise-free-") for r in runs), runs
