"""The no-slip check ([slip], loop/slip.py; issue 10, item 6): the logged ratio is the emitted
constraint force over the friction available, the summary's peak and time above 1 are kept at
every step, and a run whose wheels would have slipped says so."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from linkedftc.loop.slip import GRAVITY
from linkedftc.model.generated import load_model, model_manifest
from linkedftc.outputs.result import SimulationResult
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.scenario import load_scenario


def test_the_logged_ratio_is_the_constraint_force_over_mu_times_the_axle_load():
    sc = load_scenario("paper").with_overrides({
        "duration": 30.0, "slip.mu": 0.6, "slip.load_share": {"1": 0.8, "2": 0.5}, "plant.m1": 33.0,
        "limits.tau_max": 5.0, "logging.interval": 0.005})
    res = simulate(sc, progress=False)
    f, names = load_model(sc.model), model_manifest(sc.model)["parameters"]
    p_plant = np.array(sc.plant_parameters)
    q, eta, tau = res.q, res.eta, res.tau
    lam = np.array(f["constraint_forces"].map(len(q))(q.T, eta.T, tau.T, p_plant))  # 2 x rows
    loads = np.array([0.6 * 0.8 * p_plant[names.index("m1")], 0.6 * 0.5 * p_plant[names.index("m2")]]) * GRAVITY
    expected = np.abs(lam) / loads[:, None]
    got = np.vstack([res.column("slip_1"), res.column("slip_2")])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-14)
    # the run-long peak is kept at every step, so it is at least the largest logged value
    assert np.all(np.array(res.slip["peak"]) >= got.max(axis=1) - 1e-15)
    assert res.slip["load_share"] == [0.8, 0.5] and res.slip["mu"] == 0.6


def test_the_time_above_one_is_counted_at_every_step():
    """Logged at every step, the rows above 1 times dt are the time above 1 of the summary."""
    sc = load_scenario("circle").with_overrides({"duration": 100.0, "slip.mu": 0.7, "logging.interval": 0.001})
    res = simulate(sc, progress=False)
    for i in range(2):
        ratio = res.column(f"slip_{i + 1}")
        assert res.slip["time_above_1_s"][i] == pytest.approx(np.count_nonzero(ratio > 1) * sc.dt, abs=1e-9)
        assert res.slip["peak"][i] == pytest.approx(ratio.max(), rel=1e-12)
    assert not res.slip["valid"] and res.slip["peak"][0] > 1


def test_a_run_that_slipped_warns_and_keeps_the_check_in_its_files(tmp_path):
    out = tmp_path / "circle"
    proc = subprocess.run([sys.executable, "-m", "linkedftc", "simulate", "circle", "--set", "duration=90",
                           "--set", "slip.mu=0.7", "--out", str(out), "--quiet", "--no-plots"],
                          capture_output=True, text=True, env=dict(os.environ), timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("linkedftc simulate: warning: the no-slip model was not valid")
    assert "robot 1 needed up to" in lines[0]
    loaded = SimulationResult.load(out)
    assert loaded.slip["valid"] is False
    assert loaded.summary()["slip"] == loaded.slip
    header = (out / "trajectory.csv").read_text().split("\n", 1)[0].split(",")
    assert header[-2:] == ["slip_1", "slip_2"]
    report = (out / "report.html").read_text()
    assert "no-slip check" in report and "not valid: the wheels would have slipped" in report


def test_without_a_slip_table_nothing_is_checked_or_logged():
    res = simulate(load_scenario("paper-noise-free").with_overrides({"duration": 1.0}), progress=False)
    assert res.slip is None and "slip" not in res.summary()
    assert not any(n.startswith("slip_") for n in res.structure.log_names)
