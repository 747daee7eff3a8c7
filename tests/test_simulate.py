"""The closed-loop simulation: the paper's results, agreement of the three loop backends
(compiled C, CasADi VM, the independent NumPy baseline), exact zero torque on failed wheels,
intermittent failures, divergence, the no-compiler fallback, chunking, and SimulationResult.

All runs share one cache of compiled loops (a session temporary folder), so each loop
structure is compiled once per test session.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

import linkedftc.loop.compiled as compiled
import linkedftc.loop.simulation as simulate_module
from linkedftc.loop.compiled import CompiledLoop, VirtualMachineLoop, get_loop
from linkedftc.loop.inputs import loop_structure
from linkedftc.loop.monitors import MONITORS
from linkedftc.loop.simulation import simulate
from linkedftc.outputs.result import csv_columns
from linkedftc.scenarios.scenario import load_scenario, load_scenario_dict, shipped_scenarios, true_pattern_at

ROOT = Path(__file__).resolve().parents[1]
SEQUENCE = "1->2->3->4->5"
#: The first columns of trajectory.csv of the paper's model (nominal), as README documents them.
PAPER_COLUMNS = ("t", "x", "y", "theta2", "theta1", "v2", "omega1", "x_d", "y_d", "theta_d",
                 "tau_1r", "tau_1l", "tau_2r", "tau_2l", "true_pattern", "active_law")


def _numpy_loop_class():
    """benchmarks/numpy_loop.py is not installed: load it from the checkout."""
    spec = importlib.util.spec_from_file_location("linkedftc_bench_numpy_loop", ROOT / "benchmarks" / "numpy_loop.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.NumpyLoop


def _after_first_window(res) -> np.ndarray:
    return res.t >= res.scenario.failures[1].time


# ---------------------------------------------------------------------------- full paper runs


@pytest.fixture(scope="module")
def noise_free():
    return simulate(load_scenario("paper-noise-free"), progress=False)


@pytest.fixture(scope="module", params=[1, 2, 3], ids=lambda seed: f"seed{seed}")
def paper_memory(request):
    """The paper with the memory monitor (c1 = 0, its other defaults); seed 1 is paper.toml's."""
    overrides = {"monitor.name": "memory", "monitor.c1": 0.0, "noise.seed": request.param}
    return simulate(load_scenario("paper").with_overrides(overrides), progress=False)


@pytest.fixture(scope="module")
def paper_instantaneous():
    return simulate(load_scenario("paper"), progress=False)


def test_noise_free_identifies_every_failure_and_tracks(noise_free):
    res = noise_free
    assert res.status == 0 and res.status_text == "ok" and res.t_fail is None
    assert res.steps == 500_000 and res.t[-1] == pytest.approx(499.99)
    assert res.dominant_sequence == SEQUENCE
    assert [w["dominant_law"] for w in res.windows] == [1, 2, 3, 4, 5]
    for w in res.windows:
        for e in ("final_e_x", "final_e_y", "final_e_theta"):
            assert abs(w[e]) <= 1e-3, (w["window"], e, w[e])
        assert w["share_on_true_law_after_settle"] >= 0.99, w


def test_noise_free_signals_finite_and_bounded(noise_free):
    res = noise_free
    assert np.isfinite(res.logs).all()
    assert np.abs(res.v2).max() < 5.0
    assert np.abs(res.omega1).max() < 5.0
    assert np.abs(res.tau).max() < 200.0
    assert np.abs(res.errors[_after_first_window(res)]).max() < 0.1
    assert set(np.unique(res.active_law)) <= {1.0, 2.0, 3.0, 4.0, 5.0}


def test_failed_wheels_get_exactly_zero_torque(noise_free):
    """tau = sigma_true u (19): a failed wheel's logged torque is exactly 0.0, every sample."""
    res, sc = noise_free, noise_free.scenario
    sigma = np.array([f.pattern.sigma for f in sc.failures])[true_pattern_at(sc, res.t)]
    assert np.all(res.tau[sigma == 0] == 0.0)
    for i, f in enumerate(sc.failures):
        rows = true_pattern_at(sc, res.t) == i
        for j, healthy in enumerate(f.pattern.sigma):
            if healthy:  # a working wheel is used (it carries torque somewhere in the window)
                assert np.any(res.tau[rows, j] != 0.0), (f.pattern.label, j)
            else:
                assert np.all(res.tau[rows, j] == 0.0), (f.pattern.label, j)


def test_paper_memory_monitor(paper_memory):
    res = paper_memory
    assert res.status == 0
    assert res.dominant_sequence == SEQUENCE
    for w in res.windows:
        assert w["share_on_true_law_after_settle"] >= 0.9, w
    for w in res.windows[1:]:
        assert w["max_abs_e_x"] < 0.2 and w["max_abs_e_y"] < 0.2, w
    assert np.isfinite(res.logs).all()


def test_paper_instantaneous_cost_runs_and_stays_bounded(paper_instantaneous):
    """With noise the instantaneous cost (63) chatters (no sequence asserted); tracking holds."""
    res = paper_instantaneous
    assert res.status == 0 and res.status_text == "ok"
    assert np.isfinite(res.logs).all()
    assert np.abs(res.errors[_after_first_window(res)][:, :2]).max() < 0.5
    assert np.abs(res.tau).max() < 200.0
    for w in res.windows[1:]:
        assert w["max_abs_e_x"] < 0.5 and w["max_abs_e_y"] < 0.5, w


# ---------------------------------------------------------------------------- backends agree


def test_compiled_loop_matches_numpy_baseline():
    """The NumPy per-step implementation (written independently of the SX step) agrees."""
    sc = load_scenario("paper").with_overrides({"duration": 1.0, "logging.interval": 0.001})
    res = simulate(sc, progress=False)
    assert res.backend == "compiled C"
    n = round(sc.duration / sc.dt)
    rows = _numpy_loop_class()(sc).run_steps(n)
    assert res.logs.shape[0] == n
    np.testing.assert_allclose(res.logs[:, :7], rows, rtol=1e-9, atol=1e-9)
    assert len(res.events) > 0  # the noisy run switches: the comparison covers switching


def test_compiled_loop_matches_virtual_machine():
    sc = load_scenario("paper").with_overrides({"duration": 0.5, "logging.interval": 0.001})
    st = loop_structure(sc)
    c = simulate(sc, progress=False, loop=get_loop(st))
    vm = simulate(sc, progress=False, loop=VirtualMachineLoop(st))
    assert c.backend == "compiled C" and vm.backend == "CasADi virtual machine"
    assert c.logs.shape == vm.logs.shape == (500, len(st.log_names))
    np.testing.assert_allclose(vm.logs, c.logs, rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(vm.events, c.events)
    assert vm.steps == c.steps == 500 and vm.status == c.status == 0


def test_chunking_does_not_change_results(monkeypatch):
    sc = load_scenario("paper").with_overrides({"duration": 3.0})
    whole = simulate(sc, progress=False)
    monkeypatch.setattr(simulate_module, "CHUNK_STEPS", 777)
    chunked = simulate(sc, progress=False)
    assert chunked.logs.shape == whole.logs.shape == (300, len(whole.structure.log_names))
    assert np.array_equal(chunked.logs, whole.logs)
    assert np.array_equal(chunked.events, whole.events)
    assert chunked.steps == whole.steps == 3000


def test_no_compiler_falls_back_to_the_virtual_machine(monkeypatch, capsys):
    sc = load_scenario("paper-noise-free").with_overrides({"duration": 0.05})
    monkeypatch.setattr(compiled, "find_compiler", lambda: None)
    loop = get_loop(loop_structure(sc))
    assert isinstance(loop, VirtualMachineLoop)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "compiler" in err[0] and "virtual machine" in err[0]
    res = simulate(sc, progress=False)  # simulate() picks the fallback too
    assert res.backend == "CasADi virtual machine" and res.status == 0 and res.steps == 50
    monkeypatch.undo()
    assert isinstance(get_loop(loop_structure(sc)), CompiledLoop)


# ---------------------------------------------------------------------------- failure schedules


def _window(res, a, b):
    return (res.t >= a) & (res.t < b)


def _check_failed_motors_get_zero_torque(res):
    # tau1r off 60-120 s, both Robot 2 motors off 180-260 s: exactly zero torque.
    assert np.all(res.tau_1r[_window(res, 60, 120)] == 0.0)
    assert np.all(res.tau_2r[_window(res, 180, 260)] == 0.0)
    assert np.all(res.tau_2l[_window(res, 180, 260)] == 0.0)


def _check_recovered_motors_work_again(res):
    for col, (a, b) in (("tau_1r", (120, 180)), ("tau_2r", (260, 300)), ("tau_2l", (260, 300))):
        tau = getattr(res, col)[_window(res, a, b)]
        assert np.count_nonzero(tau) > 0.3 * tau.size, col
        assert np.abs(tau).max() > 0.1, col


@pytest.fixture(scope="module")
def intermittent_shipped():
    return simulate(load_scenario("intermittent"), progress=False)


def test_intermittent_shipped_runs_and_tracks(intermittent_shipped):
    res = intermittent_shipped
    assert res.status == 0 and np.isfinite(res.logs).all()
    _check_failed_motors_get_zero_torque(res)
    assert np.abs(res.errors[res.t >= 60][:, :2]).max() < 0.2


def test_intermittent_shipped_recovered_motors_work_again(intermittent_shipped):
    _check_recovered_motors_work_again(intermittent_shipped)
    assert intermittent_shipped.dominant_sequence == "1->2->1->3->1"


def test_memory_defaults_keep_an_admissible_law_after_a_recovery():
    """With the memory defaults (c1 = 0, hysteresis 1) a recovery is unobservable: the law in
    force gives the recovered motor u = 0, so the models that differ only on it predict alike.
    The scheme then keeps a law that drives only working motors, which acts as designed."""
    defaults = MONITORS["memory"].defaults
    sc = load_scenario("intermittent").with_overrides({f"monitor.{k}": v for k, v in defaults.items()})
    assert sc.monitor.c1 == 0.0 and sc.monitor.hysteresis_factor == 1.0
    res = simulate(sc, progress=False)
    assert res.status == 0
    for w in res.windows:  # inadmissible at most for the first 5 s after a change (identification)
        assert w["share_on_admissible_law"] >= 1 - 5.0 / (w["end"] - w["start"]), w
    assert np.abs(res.errors[res.t >= 60][:, :2]).max() < 0.2


def test_intermittent_recovered_motors_work_again_with_a_chattering_monitor():
    """With c1 = 1 and no hysteresis (intermittent.toml's original monitor) the noise keeps the
    switching alive, so the controller returns to the healthy law and uses the motors again."""
    sc = load_scenario("intermittent").with_overrides({"monitor.c1": 1.0, "monitor.c2": 1.0, "monitor.lambda": 1.0,
                                                      "monitor.hysteresis_factor": 0.0})
    res = simulate(sc, progress=False)
    assert res.status == 0 and np.isfinite(res.logs).all()
    assert res.dominant_sequence == "1->2->1->3->1"
    _check_failed_motors_get_zero_torque(res)
    _check_recovered_motors_work_again(res)
    assert np.abs(res.errors[res.t >= 60][:, :2]).max() < 0.2


@pytest.mark.parametrize("name", sorted(shipped_scenarios()))
def test_shipped_scenario_smoke(name):
    sc = load_scenario(name).with_overrides({"duration": 2.0})
    res = simulate(sc, progress=False)
    assert res.status == 0, res.status_text
    assert res.steps == round(2.0 / sc.dt)
    assert res.logs.shape == (round(2.0 / sc.logging.interval), len(res.structure.log_names))
    assert np.isfinite(res.logs).all()
    assert len(res.windows) == 1 and res.windows[0]["end"] == pytest.approx(2.0)
    json.dumps(res.summary())


def _diverging_scenario(duration=60.0):
    """The true pattern 0011 (both Robot 1 wheels failed) is not compensable and not in the bank."""
    data = load_scenario("paper-noise-free").to_dict()
    data.update(duration=duration, allow_noncompensable=True,
                failures=[{"time": 0.0, "pattern": "1111"}, {"time": 1.0, "pattern": "0011"}])
    return load_scenario_dict(data, "diverging")


def test_divergence_is_reported_and_rows_kept():
    sc = _diverging_scenario()
    res = simulate(sc, progress=False)
    assert res.status != 0
    assert res.status_text and res.status_text != "ok"
    assert res.t_fail is not None and 1.0 < res.t_fail < sc.duration
    assert res.steps == round(res.t_fail / sc.dt)
    # Rows are kept up to the failure: every logged time <= t_fail, the last within one interval.
    assert res.t[-1] <= res.t_fail
    assert res.t[-1] > res.t_fail - sc.logging.interval - 1e-9
    assert np.isfinite(res.logs).all()
    assert res.windows[-1]["end"] == pytest.approx(res.t_fail)
    # The true pattern is not in the bank: its index is 0.
    assert res.bank_index == (1, 0)
    assert set(np.unique(res.true_pattern[res.t >= 1.0])) == {0}
    s = json.loads(json.dumps(res.summary()))
    assert s["status"] == {"code": res.status, "text": res.status_text, "time": res.t_fail}


# ---------------------------------------------------------------------------- SimulationResult API


@pytest.fixture(scope="module")
def short_run():
    """2 s of the paper (noise), no [logging] table (the default interval), bank {1111, 0111}:
    the true pattern goes 1 -> 2 -> 0 (not in the bank)."""
    data = load_scenario("paper").with_overrides({
        "duration": 2.0, "bank": ["1111", "0111"], "failures[1].time": 1.0, "failures[2].time": 1.5,
    }).to_dict()
    del data["logging"]
    sc = load_scenario_dict(data, "short")
    assert sc.logging.interval == 0.01
    return simulate(sc, progress=False)


def test_named_columns_and_properties(short_run):
    res = short_run
    names = res.structure.log_names
    for i, n in enumerate(names):
        assert np.array_equal(getattr(res, n), res.logs[:, i])
    assert np.array_equal(res.q, np.column_stack([res.x, res.y, res.theta2, res.theta1]))
    assert np.array_equal(res.eta, np.column_stack([res.v2, res.omega1]))
    assert np.array_equal(res.tau, np.column_stack([res.tau_1r, res.tau_1l, res.tau_2r, res.tau_2l]))
    assert np.array_equal(res.J, np.column_stack([res.J_1, res.J_2]))
    assert np.array_equal(res.errors[:, 0], res.x - res.x_d)
    assert res.steps_per_second > 0
    with pytest.raises(AttributeError):
        res.no_such_column  # noqa: B018


def test_to_csv_contract(short_run, tmp_path):
    res = short_run
    path = res.to_csv(tmp_path / "trajectory.csv")
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    assert csv_columns(res.structure) == PAPER_COLUMNS
    assert header == [*PAPER_COLUMNS, "v2_c", "omega1_c", "J_1", "J_2"]
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (200, len(header))
    assert np.allclose(np.diff(data[:, 0]), 0.01)  # logged every 10 ms by default
    assert data[0, 0] == 0.0 and data[-1, 0] == pytest.approx(1.99)
    ip, ia = header.index("true_pattern"), header.index("active_law")
    for line in lines[1:]:
        cells = line.split(",")
        assert cells[ip].isdigit() and cells[ia].isdigit(), line
    t = data[:, 0]
    tp = data[:, ip]
    assert set(tp[t < 1.0]) == {1} and set(tp[(t >= 1.0) & (t < 1.5)]) == {2} and set(tp[t >= 1.5]) == {0}
    assert set(data[:, ia]) <= {1, 2}
    signals = slice(1, 1 + res.structure.n_noise)  # t, then the measured signals q, eta
    np.testing.assert_allclose(data[:, signals], res.logs[:, signals], rtol=1e-11, atol=1e-12)


def test_summary_is_json_and_complete(short_run):
    res = short_run
    s = res.summary()
    text = json.dumps(s, allow_nan=False)  # plain JSON, no numpy objects, no NaN
    back = json.loads(text)
    for key in ("scenario", "versions", "status", "wall_time_s", "steps_per_s", "windows", "dominant_sequence"):
        assert key in back, key
    assert back["status"] == {"code": 0, "text": "ok", "time": None}
    assert {"linkedftc", "casadi", "numpy"} <= set(back["versions"])
    assert back["wall_time_s"] > 0 and back["steps_per_s"] > 0
    assert [w["true_pattern"] for w in back["windows"]] == ["1111", "0111", "0101"]
    assert [w["true_law"] for w in back["windows"]] == [1, 2, 0]
    # The recorded scenario reads back into the scenario that was run.
    assert load_scenario_dict(back["scenario"], "summary.json") == res.scenario
    assert math.isfinite(back["wall_time_s"])


def test_the_log_layout_names_the_step_log_row():
    """One named layout of the log row: its groups, its column names and the step's output agree."""
    from linkedftc.loop.closed_loop import build_step

    st = loop_structure(load_scenario("paper"))
    assert build_step(st).size1_out("log") == len(st.log_names) == list(st.log_layout.values())[-1].stop
    for name, cols in st.log_groups:
        assert st.log_names[st.log_layout[name]] == list(cols)
    assert len(set(st.log_names)) == len(st.log_names)


# ----------------------------------------------------------------------------- any chain


@pytest.mark.parametrize("model", ["chain-3", "offset-hitch", "nominal"])
def test_figures_draw_the_true_points_of_the_chain(model, rng):
    """The points of Fig. 4 are the chain's (derivation/description/chain.py): H_i = P_{i+1} + d_i h(theta_{i+1}),
    P_i = H_i + e_i h(theta_i), the wheels at P_i -+ b_i n(theta_i); every row in one call."""
    from types import SimpleNamespace

    from linkedftc.model.generated import model_chain
    from linkedftc.outputs.plots import _draw_chain, chain_points, new_figure, point_label
    from linkedftc.scenarios.scenario import parameter_defaults

    chain, p = model_chain(model), parameter_defaults(model)
    n = 40
    Q = np.column_stack([rng.uniform(-5, 5, (n, 2)), rng.uniform(-0.7, 0.7, (n, chain.n_robots)).cumsum(axis=1)])
    res = SimpleNamespace(structure=SimpleNamespace(chain=chain), q=Q, t=np.arange(n) * 0.1,
                          scenario=SimpleNamespace(model=model, parameters=tuple(p.values())),
                          column=lambda name: Q[:, chain.coordinates.index(name)])
    pts = chain_points(res, np.arange(n))
    assert set(pts) == set(chain.points) and all(v.shape == (n, 2) for v in pts.values())

    def h(robot):
        th = Q[:, chain.coordinates.index(chain.heading(robot))]
        return np.column_stack([np.cos(th), np.sin(th)])

    np.testing.assert_allclose(pts[chain.tracked_point], Q[:, :2], atol=1e-12)
    for link in chain.links:
        front, rear = link["front"], link["rear"]
        hinge = pts[f"P{rear}"] + p[link["d"]] * h(rear)
        np.testing.assert_allclose(pts[f"H{link['link']}"], hinge, atol=1e-12)
        np.testing.assert_allclose(pts[f"P{front}"], hinge + p.get(link["e"], 0.0) * h(front), atol=1e-12)
    for i, rp in enumerate(chain.robot_parameters, 1):
        right, left = (pts[f"W{w}"] for w in chain.wheels_of(i))
        np.testing.assert_allclose(np.hypot(*(right - left).T), 2 * p[rp["b"]], rtol=1e-12)
    ax = new_figure().subplots()
    _draw_chain(ax, res)
    assert {f"Robot {i} ({point_label(f'P{i}')})" for i in range(1, chain.n_robots + 1)} <= {
        ln.get_label() for ln in ax.lines}


def test_the_structure_of_a_chain_of_three_holds_the_flat_law_s_states():
    from linkedftc.loop.closed_loop import build_step
    from linkedftc.loop.structure import LoopStructure
    from linkedftc.model.generated import model_chain

    chain = model_chain("chain-3")
    st = LoopStructure("chain-3", ((1,) * len(chain.wheels),), "instantaneous", "figure_eight")
    assert st.tracking_law.name == "flat" and st.n_xi == 3  # the model's default law
    assert st.n_q == chain.n_robots + 2 and st.n_u == len(chain.measured_signals) + 2 * chain.n_robots
    assert st.log_names[st.log_layout["q"]] == list(chain.coordinates)
    assert st.x_layout["eta"] == slice(st.n_q, st.n_q + 2)
    filled = [k for k, v in st.x_layout.items() if v.stop > v.start]
    assert filled[-3:] == ["xi", "active", "since"]  # loop.c reads active at n_X - 2
    assert st.p_layout["k"].stop - st.p_layout["k"].start == 5  # kappa0..kappa3, k4
    assert st.status_texts[2] == "|theta1 - theta2| reached pi/2 (link 1)"
    assert st.status_texts[4] == "|theta2 - theta3| reached pi/2 (link 2)"
    f = build_step(st)
    assert f.size1_in("X") == st.n_X and f.size1_out("log") == len(st.log_names)


def test_a_structure_without_a_tracking_law_builds_no_step(monkeypatch):
    import dataclasses

    import linkedftc.loop.closed_loop as closed_loop
    from linkedftc.errors import UsageError

    real = closed_loop.model_chain
    monkeypatch.setattr(closed_loop, "model_chain", lambda m: dataclasses.replace(real(m), laws=()))
    with pytest.raises(UsageError, match="model 'chain-3': no tracking law for this model"):
        closed_loop.check_law("chain-3")


def test_the_paper_model_keeps_its_status_texts():
    st = loop_structure(load_scenario("paper"))
    assert st.status_texts == {0: "ok", 1: "non-finite state", 2: "|theta1 - theta2| reached pi/2",
                               3: "cos(e_theta) reached 0"}
