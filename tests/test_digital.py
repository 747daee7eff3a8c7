"""Digital control ([sampling], loop/digital.py): torques held between samples, the measurement
delay, the exact discretisation of the filters and the monitor, and the convergence to the
continuous loop as T_s -> dt (issue 10, item 4)."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import quad

import linkedftc.runs.simulation as simulation
from linkedftc.loop.closed_loop import build_step
from linkedftc.loop.monitors import _memory_step
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.loop_inputs import initial_state, loop_structure, pack_parameters
from linkedftc.scenarios.scenario import load_scenario, load_scenario_dict


def scenario(sampling=None, **overrides):
    """paper-noise-free, 20 s, one window (no failure: no switching ties among laws)."""
    data = load_scenario("paper-noise-free").to_dict()
    data.update(duration=20.0, failures=[{"time": 0.0, "pattern": "1111"}], **overrides)
    if sampling is not None:
        data["sampling"] = sampling
    return load_scenario_dict(data, "test")


def run(sc, monkeypatch=None, **structure):
    """simulate(sc) with fields of its LoopStructure replaced (e.g. filter_inputs)."""
    if not structure:
        return simulate(sc, progress=False)
    st = dataclasses.replace(loop_structure(sc), **structure)
    with monkeypatch.context() as m:
        m.setattr(simulation, "loop_structure", lambda _: st)
        return simulate(sc, progress=False)


def distance(a, b) -> float:
    return float(np.max(np.hypot(a.column("x") - b.column("x"), a.column("y") - b.column("y"))))


def test_as_the_period_shrinks_to_dt_the_digital_loop_converges_to_the_continuous_one(monkeypatch):
    dt = 0.001
    held = run(scenario(), monkeypatch, filter_inputs="sampled")  # the filters fed the step's start
    errors = [distance(run(scenario({"period": m * dt, "delay": 0})), held) for m in (16, 8, 4, 2)]
    assert all(a > 1.6 * b for a, b in zip(errors, errors[1:], strict=False)), errors  # about first order in T_s
    assert errors[-1] < 5e-3
    same = run(scenario({"period": dt, "delay": 0}))
    assert distance(same, held) < 1e-10  # T_s = dt: only RK4 against the exact filter solution
    # The default continuous loop feeds the filters the measured signals along the RK4 stages; its
    # costs differ by O(dt) and the laws' switching (among laws that all work here) a little.
    assert distance(same, run(scenario())) < 1e-5


def test_torques_are_held_between_samples_and_change_only_at_them():
    sc = scenario({"period": 0.005, "delay": 0}, noise={"std": 0.025, "seed": 3}, logging={"interval": 0.001})
    res = run(sc)
    tau, steps = res.tau, np.rint(res.column("t") / sc.dt).astype(int)
    changed = np.flatnonzero(np.any(np.diff(tau, axis=0) != 0, axis=1)) + 1
    assert len(changed) > 100
    assert np.all(steps[changed] % 5 == 0)


def step_function(delay):
    sc = scenario({"period": 0.002, "delay": delay})
    st = loop_structure(sc)
    P = pack_parameters(sc, st)
    X = initial_state(sc, st, np.zeros(st.n_noise))
    U = np.concatenate([np.zeros(st.n_noise), np.ones(st.n_wheels)])
    return st, build_step(st), P, X, U, sc.dt


def advance(step, X, P, U, dt, i0, n):
    """X after n steps from step i0, and the torques logged at each."""
    taus = []
    for i in range(i0, i0 + n):
        X, log, _ = (np.array(v).ravel() for v in step(X, P, i * dt, U))
        taus.append(log[10:14])
    return X, taus


@pytest.mark.parametrize("delay", [1, 2])
def test_the_controller_sees_the_measurement_of_delay_samples_before(delay):
    st, step, P, X, U, dt = step_function(delay)
    n_s = 2  # steps per sample
    X, _ = advance(step, X, P, U, dt, 0, n_s)  # sample 0
    kicked = X.copy()
    kicked[st.x_layout["q"]][2] += 0.05  # the robots' heading, just before sample 1
    kicked_X = kicked
    for k in range(1, delay + 2):
        X, t_plain = advance(step, X, P, U, dt, k * n_s, n_s)
        kicked_X, t_kicked = advance(step, kicked_X, P, U, dt, k * n_s, n_s)
        same = np.allclose(t_plain[0], t_kicked[0], rtol=0, atol=1e-12)
        assert same == (k < 1 + delay), (k, t_plain[0], t_kicked[0])  # seen at sample 1 + delay


def test_without_delay_the_kick_is_seen_at_the_next_sample():
    st, step, P, X, U, dt = step_function(0)
    X, _ = advance(step, X, P, U, dt, 0, 2)
    kicked = X.copy()
    kicked[2] += 0.05
    _, a = advance(step, X, P, U, dt, 2, 1)
    _, b = advance(step, kicked, P, U, dt, 2, 1)
    assert not np.allclose(a[0], b[0])


@pytest.mark.parametrize("lam, gamma", [(1.0, 3.0), (3.0, 3.0), (6.0, 3.0), (0.5, 0.25), (2.0, 1e-7)])
def test_the_memory_monitor_s_exact_step_is_the_integral(lam, gamma):
    """mu(T) for eta_tilde(s) = a + b exp(-gamma s), against quadrature (lam = gamma and
    lam = 2 gamma hit the series branch of the integrals)."""
    rng = np.random.default_rng(7)
    a, b, mu0, T = rng.normal(size=2), rng.normal(size=2), 0.3, 0.01

    def integrand(s):
        e = a + b * np.exp(-gamma * s)
        return np.exp(-lam * (T - s)) * (e @ e)

    expected = np.exp(-lam * T) * mu0 + quad(integrand, 0, T, epsabs=1e-16, epsrel=1e-13)[0]
    args = ca.SX.sym("args", 7)
    step = ca.Function("step", [args], [_memory_step(*ca.vertsplit(args))])
    got = float(step([a @ a, a @ b, b @ b, gamma, mu0, lam, T]))
    assert got == pytest.approx(expected, rel=1e-11, abs=1e-16)


def test_a_digital_memory_monitor_keeps_the_true_law_under_noise():
    data = load_scenario("paper").to_dict()
    data.update(duration=200.0, failures=data["failures"][:2], sampling={"period": 0.01, "delay": 1},
                monitor={"name": "memory"})
    res = simulate(load_scenario_dict(data, "test"), progress=False)
    assert res.status == 0
    assert [w["dominant_law"] for w in res.windows] == [1, 2]
    assert min(w["share_on_true_law_after_settle"] for w in res.windows) > 0.9


@pytest.mark.parametrize("setting, message", [
    ("sampling.period=0.0015", "[sampling] period = 0.0015: not a whole multiple of dt"),
    ("sampling.delay=-1", "[sampling] delay = -1: must be >= 0"),
    ("slip.mu=0", "[slip] mu = 0: must be > 0"),
    ("slip.load_share=1.5", "[slip] load_share = 1.5: a share of the robot's weight: must be in (0, 1]"),
])
def test_bad_sampling_and_slip_settings_are_refused_in_one_line(tmp_path, main_here, setting, message):
    """In-process (main_here), the first also as a ``python -m linkedftc`` process."""
    extra = ["--set", "sampling.period=0.01"] if setting.startswith("sampling.delay") else []
    args = ["simulate", "paper-noise-free", *extra, "--set", setting, "--out", str(tmp_path / "run"), "--quiet"]
    if setting == "sampling.period=0.0015":
        proc = subprocess.run([sys.executable, "-m", "linkedftc", *args], capture_output=True, text=True,
                              env=dict(os.environ), timeout=120)
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and message in proc.stderr, proc.stderr
    proc = main_here(*args)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert message in proc.stderr
    assert not (tmp_path / "run").exists()


def test_the_virtual_machine_runs_the_digital_step_as_the_compiled_loop_does():
    """Without a C compiler the conditional step runs in CasADi's VM: the same rows, slip check included."""
    from linkedftc.loop.compiled import VirtualMachineLoop

    sc = load_scenario("paper-hardware").with_overrides({"duration": 3.0})
    compiled = simulate(sc, progress=False)
    vm = simulate(sc, progress=False, loop=VirtualMachineLoop(loop_structure(sc)))
    assert vm.backend != compiled.backend
    np.testing.assert_array_equal(vm.logs, compiled.logs)
    assert vm.slip == compiled.slip
