"""`linkedftc simulate` and `linkedftc scenarios` as a user runs them (subprocesses).

Outputs (files, --mat, --no-plots), --force, one-line usage errors (exit 2, nothing written; in-process,
a few also as subprocesses), a diverging run (exit 3, results kept).  All runs share one cache of
compiled loops.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from linkedftc.model.generated import model_chain
from linkedftc.outputs.result import csv_columns
from linkedftc.scenarios.loop_inputs import loop_structure
from linkedftc.scenarios.scenario import SCENARIO_DIR, load_scenario

FIGURES = ("fig4", "fig5", "fig6", "fig7", "fig8")
#: The first columns of the paper scenario's trajectory.csv (its model's names).
CSV_COLUMNS = csv_columns(loop_structure(load_scenario("paper")))
#: What every run folder holds besides the figures and trajectory.mat.
BASE_FILES = {".linkedftc-run", "trajectory.csv", "trajectory.npz", "summary.json", "report.html"}


@pytest.fixture(scope="session")
def cli_env(loop_cache) -> dict:
    """The environment of the subprocesses: LINKEDFTC_CACHE -> the session's shared cache."""
    return {**os.environ, "LINKEDFTC_CACHE": str(loop_cache)}


@pytest.fixture
def cli(cli_env, tmp_path):
    """Run ``python -m linkedftc ARGS`` in tmp_path; returns the CompletedProcess."""

    def run(*args, cwd=None):
        return subprocess.run([sys.executable, "-m", "linkedftc", *map(str, args)], cwd=cwd or tmp_path,
                              env=cli_env, capture_output=True, text=True, timeout=120)

    return run


def _files(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


def _pngs(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.glob("*.png"))


def _no_leftovers(parent: Path) -> None:
    hidden = [p.name for p in parent.iterdir() if p.name.startswith(".")]
    assert not hidden, f"left behind: {hidden}"


def _snapshot(folder: Path) -> dict[str, tuple[bytes, int]]:
    return {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in folder.iterdir()}


# ---------------------------------------------------------------------------- outputs


@pytest.fixture(scope="module")
def plain_run(cli_env, tmp_path_factory):
    """`simulate paper-noise-free --duration 5 --out DIR --quiet` (module-wide, read only)."""
    parent = tmp_path_factory.mktemp("cli-plain")
    out = parent / "run"
    proc = subprocess.run([sys.executable, "-m", "linkedftc", "simulate", "paper-noise-free", "--duration", "5",
                           "--out", str(out), "--quiet"], cwd=parent, env=cli_env, capture_output=True,
                          text=True, timeout=120)
    return proc, out


def test_simulate_writes_results_and_figures(plain_run):
    proc, out = plain_run
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("verdict: PASSED — ") and proc.stdout.count("\n") == 1  # --quiet: the verdict only
    assert "Traceback" not in proc.stderr
    pngs = _pngs(out)
    assert len(pngs) == 5 and [p[:4] for p in pngs] == list(FIGURES), pngs
    assert _files(out) == {*BASE_FILES, *pngs}
    assert json.loads((out / ".linkedftc-run").read_text())["tool"] == "linkedftc"
    for p in pngs:
        assert (out / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (out / p).stat().st_size > 10_000
    _no_leftovers(out.parent)
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert tuple(header[: len(CSV_COLUMNS)]) == CSV_COLUMNS
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert data.shape[0] == 500 and data[-1, 0] == pytest.approx(4.99)
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == {"code": 0, "text": "ok", "time": None}
    assert s["scenario"]["name"] == "paper-noise-free" and s["scenario"]["duration"] == 5.0
    assert s["dominant_sequence"] == "1"


def test_save_from_python_writes_what_the_cli_writes(plain_run, tmp_path):
    """`linkedftc simulate` calls SimulationResult.save: the same files, the same table and summary."""
    from linkedftc import load_scenario, simulate

    _, cli_out = plain_run
    res = simulate(load_scenario("paper-noise-free").with_overrides({"duration": 5.0}), progress=False)
    files = res.save(tmp_path / "run")
    assert {f.name for f in files} | {".linkedftc-run"} == _files(tmp_path / "run") == _files(cli_out)
    assert (tmp_path / "run" / "trajectory.csv").read_bytes() == (cli_out / "trajectory.csv").read_bytes()
    timing = ("wall_time_s", "loop_time_s", "steps_per_s")
    ours, cli_summary = (json.loads((f / "summary.json").read_text()) for f in (tmp_path / "run", cli_out))
    assert {k: v for k, v in ours.items() if k not in timing} == {k: v for k, v in cli_summary.items()
                                                                  if k not in timing} | {
        "parameters": ours["parameters"]}  # the same values; their sources: --duration there, override here
    assert {k: e["value"] for k, e in ours["parameters"].items()} == {
        k: e["value"] for k, e in cli_summary["parameters"].items()}
    assert (ours["parameters"]["duration"]["source"], cli_summary["parameters"]["duration"]["source"]) == (
        "override", "--duration")


def test_simulate_mat_and_no_plots(cli, tmp_path):
    out = tmp_path / "run"
    proc = cli("simulate", "paper-noise-free", "--duration", "2", "--out", out, "--quiet", "--mat", "--no-plots")
    assert proc.returncode == 0, proc.stderr
    assert _files(out) == {*BASE_FILES, "trajectory.mat"}
    from scipy.io import loadmat

    mat = loadmat(out / "trajectory.mat", simplify_cells=True)
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    csv = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert list(mat["columns"]) == header
    for i, name in enumerate(header):
        np.testing.assert_allclose(mat[name], csv[:, i], rtol=1e-11, atol=1e-12, err_msg=name)
    # What a MATLAB user needs beside the numbers: units, the patterns, the scenario.
    assert mat["units"]["x"] == "m" and mat["units"]["tau_2l"] == "N m" and mat["units"]["t"] == "s"
    assert set(mat["units"]) == set(header)
    assert list(mat["bank"]) == ["1111", "0111", "0101", "0110", "1100"]
    np.testing.assert_array_equal(mat["bank_sigma"][1], [0, 1, 1, 1])
    assert list(mat["true_patterns"]) == ["1111", "0111", "0101", "0110", "1100"]
    np.testing.assert_array_equal(mat["failure_times"], [0, 100, 200, 300, 400])
    assert mat["status"]["code"] == 0 and mat["status"]["text"] == "ok" and np.isnan(mat["status"]["time"])
    assert mat["scenario"]["name"] == "paper-noise-free" and mat["scenario"]["duration"] == 2.0
    assert mat["scenario"]["gains"]["k4"] == 3.0 and list(mat["scenario"]["failures"]["pattern"])[1] == "0111"
    assert json.loads(mat["scenario_json"]) == json.loads((out / "summary.json").read_text())["scenario"]
    _no_leftovers(tmp_path)


def test_existing_folder_needs_force(cli, plain_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(plain_run[1], out)
    before = _snapshot(out)
    proc = cli("simulate", "paper-noise-free", "--duration", "2", "--out", out, "--quiet")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "exists" in lines[0] and "--force" in lines[0] and "Traceback" not in proc.stderr
    assert _snapshot(out) == before  # untouched
    proc = cli("simulate", "paper-noise-free", "--duration", "3", "--out", out, "--quiet", "--no-plots", "--force")
    assert proc.returncode == 0, proc.stderr
    assert _files(out) == BASE_FILES  # replaced, not merged
    assert json.loads((out / "summary.json").read_text())["scenario"]["duration"] == 3.0
    _no_leftovers(tmp_path)


def test_diverging_run_exits_3_and_keeps_results(cli, tmp_path):
    out = tmp_path / "run"
    proc = cli("simulate", "paper-noise-free", "--duration", "40", "--out", out, "--quiet", "--no-plots",
               "--set", "allow_noncompensable=true", "--set", 'failures[1].pattern="0011"',
               "--set", "failures[1].time=1")
    assert proc.returncode == 3, proc.stderr
    assert "Traceback" not in proc.stderr and "diverged" in proc.stderr
    assert _files(out) == BASE_FILES
    status = json.loads((out / "summary.json").read_text())["status"]
    assert status["code"] not in (0, None) and status["text"] and status["text"] != "ok"
    assert 1.0 < status["time"] < 40.0
    assert status["text"] in proc.stderr
    t = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1, usecols=0)
    assert t[-1] <= status["time"] and t[-1] > status["time"] - 0.011
    _no_leftovers(tmp_path)


def test_scenarios_lists_the_shipped_ones(cli):
    proc = cli("scenarios")
    assert proc.returncode == 0, proc.stderr
    names = {line.split()[0] for line in proc.stdout.splitlines() if line.strip() and not line.startswith("(")}
    assert {"paper", "paper-noise-free", "intermittent", "circle"} <= names


# ---------------------------------------------------------------------------- usage errors


def _edited(text: str, *edits: tuple[str, str]) -> str:
    for old, new in edits:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    return text


def _base() -> str:
    """The shipped paper-noise-free.toml, shortened to 2 s."""
    return _edited((SCENARIO_DIR / "paper-noise-free.toml").read_text(), ("duration = 500.0", "duration = 2.0"))


def _circle() -> str:
    return _edited((SCENARIO_DIR / "circle.toml").read_text(), ("duration = 120.0", "duration = 2.0"))


#: id -> (scenario file text or None for a shipped name, extra arguments, words the message must contain)
BAD = {
    "unknown-key": (lambda: _edited(_base(), ("dt = 0.001 ", "dt = 0.001\nfoo = 1 ")), (), ("foo",)),
    "wrong-type": (lambda: _edited(_base(), ("k1 = 1.0", 'k1 = "one"')), (), ("k1", "number")),
    "dt-zero": (lambda: _edited(_base(), ("dt = 0.001 ", "dt = 0.0 ")), (), ("dt", "> 0")),
    "dt-negative": (None, ("paper-noise-free", "--dt", "-0.001"), ("dt", "> 0")),
    "dt-above-T_min": (lambda: _edited(_base(), ("dt = 0.001 ", "dt = 0.02 ")), (), ("dt", "T_min")),
    "duration-zero": (lambda: _edited(_base(), ("duration = 2.0", "duration = 0.0")), (), ("duration",)),
    "duration-option": (None, ("paper-noise-free", "--duration", "-1"), ("duration",)),
    "gain-negative": (lambda: _edited(_base(), ("k3 = 0.5", "k3 = -0.5")), (), ("k3", "> 0")),
    "gain-zero": (None, ("paper-noise-free", "--set", "gains.k4=0"), ("k4", "> 0")),
    "gamma-zero": (None, ("paper-noise-free", "--gamma", "0"), ("gamma",)),
    "noise-negative": (None, ("paper-noise-free", "--noise-std", "-1"), ("std",)),
    "bank-noncompensable": (lambda: _edited(_base(), ('bank = ["1111", "0111", "0101", "0110", "1100"]',
                                                      'bank = ["1111", "0011"]')), (),
                            ("bank[1]", "0011", "compensable")),
    "theta1-theta2": (lambda: _edited(_base(), ("theta1 = 0.0", "theta1 = 1.8")), (), ("theta1", "theta2", "pi/2")),
    "theta2-theta_d": (lambda: _edited(_base(), ("theta2 = 0.17453292519943295", "theta2 = 1.7"),
                                       ("theta1 = 0.0", "theta1 = 1.6")), (), ("theta2", "theta_d", "pi/2")),
    "circle-speed-zero": (lambda: _edited(_circle(), ("speed = 1.0 ", "speed = 0.0 ")), (),
                          ("[reference]", "speed")),
    "line-speed-zero": (None, ("paper-noise-free", "--set", "reference.kind=line", "--set", "reference.speed=0"),
                        ("[reference]", "speed", "v_d")),
    "true-noncompensable": (lambda: _edited(_base(), ('pattern = "0101"', 'pattern = "0011"')), (),
                            ("failures", "0011", "allow_noncompensable")),
    "unknown-scenario": (None, ("no-such-scenario",), ("no-such-scenario", "paper-noise-free", "intermittent",
                                                        "circle")),
    "unknown-monitor": (None, ("paper-noise-free", "--monitor", "nonexistent"), ("nonexistent", "memory")),
    "unknown-override": (None, ("paper-noise-free", "--set", "gains.k5=1"), ("gains.k5", "gains.k4")),
    "parameter-below-bound": (None, ("paper-noise-free", "--set", "parameters.m1=-5"),
                              ("[parameters] m1 = -5: must be > 0 (kg); e.g. m1 = 30.0",)),
    "friction-below-bound": (None, ("paper-noise-free", "--set", "model=friction", "--set", "parameters.c2=-0.1"),
                             ("[parameters] c2 = -0.1: must be >= 0 (N m s/rad); e.g. c2 = 0.0",)),
    "link-mass-below-bound": (None, ("paper", "--set", "model=massive-link", "--set", "parameters.m_L=-5"),
                              ("[parameters] m_L = -5: must be >= 0 (kg); e.g. m_L = 5.0",)),
    "law-of-another-model": (None, ("offset-hitch", "--set", "controller.kinematic=paper"),
                             ("[controller] kinematic = 'paper'", "not a tracking law of model 'offset-hitch'",
                              "lookahead")),
    "flat-gains-not-hurwitz": (None, ("chain-3-noise-free", "--set", "gains.kappa3=-1"),
                               ("kappa3 = -1", "not Hurwitz", "pole = 1.0")),
    "reference-too-tight": (None, ("chain-3-noise-free", "--set", "reference.kind=circle", "--set",
                                   "reference.radius=0.25"),
                            ("the chain cannot follow it", "link 2", "choose a wider or faster reference")),
    "single-robot-failure": (None, ("single", "--set", 'failures[0].pattern="01"'),
                             ("not compensable", "allow_noncompensable")),
    # a physics check after reading (scenarios/physics.py, the linear programme of loop/holding.py)
    "stuck-motor-not-holdable": (lambda: _edited(_base(), ('pattern = "0111"',
                                                           'pattern = "0111"\nstuck = { "1r" = 8.0 }')),
                                 ("--set", "limits.tau_max=5"),
                                 ("[limits] tau_max = 5: in [[failures]][1] the stuck motors (1r at 8 N m)",
                                  "raise tau_max")),
}


#: The cases also run as ``python -m linkedftc`` processes (a file's mistake, an option's, an unknown name);
#: every case runs in-process (``main_here``: the same messages, exit codes and files, ~1 s less each).
SUBPROCESS_CASES = ("wrong-type", "gain-zero", "unknown-scenario")


@pytest.mark.parametrize(("case", "how"), [(c, "in-process") for c in BAD]
                         + [(c, "subprocess") for c in SUBPROCESS_CASES])
def test_bad_input_is_a_one_line_usage_error(cli, main_here, tmp_path, case, how):
    text, args, words = BAD[case]
    if text is not None:
        path = tmp_path / "bad.toml"
        path.write_text(text())
        args = (path.name, *args)
    out = tmp_path / "out"
    run = cli if how == "subprocess" else lambda *a: main_here(*a, cwd=tmp_path)
    proc = run("simulate", *args, "--out", out, "--quiet")
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr and lines[0].startswith("linkedftc simulate: error: ")
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert proc.stdout == ""
    assert not out.exists()
    assert _files(tmp_path) <= {"bad.toml"}  # no output folder, no .partial sibling


# ---------------------------------------------------------------------------- other models


@pytest.mark.parametrize(("model", "key", "value"), [("massive-link", "m_L", 8.0), ("friction-per-wheel", "c_1r", 0.1)])
def test_other_models_run_end_to_end(cli, tmp_path, model, key, value):
    """A model of the same chain with link mass or per-wheel friction: a 5 s noise-free run,
    its parameter set from the command line, the columns and figures of its manifest."""
    out = tmp_path / "run"
    proc = cli("simulate", "paper-noise-free", "--duration", "5", "--set", f"parameters.{key}={value}",
               "--set", f"model={model}", "--out", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"]["code"] == 0 and summary["scenario"]["model"] == model
    assert summary["scenario"]["parameters"][key] == value
    chain = model_chain(model)
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[1:1 + len(chain.measured_signals)] == list(chain.measured_signals)
    assert set(chain.torques) <= set(header) and len(_pngs(out)) == 5
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert len(data) == 500 and np.isfinite(data).all()
    w = summary["windows"][0]
    assert {f"peak_tau_{wheel}" for wheel in chain.wheels} <= set(w)
    assert abs(w["final_e_x"]) < abs(w["max_abs_e_x"])  # it tracks


def test_a_sweep_with_a_law_its_model_lacks_is_refused(cli, tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('base = "offset-hitch-noise-free"\ndescription = "x"\n'
                    '[grid]\n"controller.kinematic" = ["lookahead", "flat"]\n')
    proc = cli("sweep", spec, "--out", tmp_path / "out", "--quiet")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "not a tracking law of model 'offset-hitch'" in lines[0], lines
    assert not (tmp_path / "out").exists()
