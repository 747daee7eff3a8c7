"""Torque limits and their allocation (issue 10, item 1), against scipy's box-constrained least
squares (lsq_linear) on the paper's G = M1bar^-1 Bbar sigma at random configurations."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import lsq_linear

from linkedftc import simulate
from linkedftc.errors import UsageError
from linkedftc.loop.allocation import exact_allocation, rpi_allocation
from linkedftc.model.generated import load_model
from linkedftc.scenarios.scenario import load_scenario, load_scenario_dict

P = np.array([0.3, 0.3, 0.75, 0.75, 0.15, 0.15, 30.0, 30.0, 15.625, 15.625, 1.7])
TAU_MAX = np.full(4, 10.0)


def _allocator(fn):
    G, v, w, t = ca.SX.sym("G", 2, 4), ca.SX.sym("v", 2), ca.SX.sym("w", 4), ca.SX.sym("t", 4)
    f = ca.Function("alloc", [G, v, w, t], [fn(G, v, w, t)])
    return lambda *a: np.array(f(*a)).ravel()


def _requests(pattern: str, n: int, seed: int):
    """(G, v, the least-squares optimum's residual) at random configurations and requests."""
    f, rng = load_model("nominal"), np.random.default_rng(seed)
    sig = np.array([float(c) for c in pattern])
    for _ in range(n):
        th2 = rng.uniform(-3, 3)
        q = np.array([0.0, 0.0, th2, th2 + rng.uniform(-1.2, 1.2)])
        G = np.linalg.solve(np.array(f["M1bar"](q, P)), np.array(f["Bbar"](q, P))) * sig
        v = rng.normal(0, 1, 2) * rng.uniform(0.2, 3.0) * np.abs(G).sum(axis=1).max() * 10
        cols = sig > 0
        best = lsq_linear(G[:, cols], v, bounds=(-TAU_MAX[cols], TAU_MAX[cols]), tol=1e-12)
        yield G, v, sig, float(np.linalg.norm(G[:, cols] @ best.x - v))


@pytest.mark.parametrize("pattern", ["1111", "0111", "0110"])
def test_a_request_the_wheels_can_meet_is_met_exactly_and_one_they_cannot_in_the_least_squares_sense(pattern):
    exact, rpi = _allocator(exact_allocation), _allocator(rpi_allocation)
    feasible = infeasible = 0
    for G, v, sig, best in _requests(pattern, 300, seed=len(pattern) + int(pattern, 2)):
        u = exact(G, v, sig, TAU_MAX)
        assert np.all(np.abs(u) <= TAU_MAX * (1 + 1e-12)) and np.all(u[sig == 0] == 0.0)  # failed: exactly 0
        residual = np.linalg.norm(G @ u - v)
        if best <= 1e-8 * max(1.0, np.linalg.norm(v)):
            feasible += 1
            assert residual <= 1e-8 * max(1.0, np.linalg.norm(v))
            assert np.linalg.norm(G @ rpi(G, v, sig, TAU_MAX) - v) <= 1e-8 * max(1.0, np.linalg.norm(v))
        else:
            infeasible += 1
            assert residual <= best * (1 + 1e-6), (residual, best)
    assert feasible > 30 and infeasible > 30  # both kinds were tried


def test_clipping_the_minimum_norm_torques_misses_requests_the_wheels_could_meet():
    missed = 0
    for G, v, _sig, best in _requests("1111", 300, seed=5):
        if best <= 1e-8 * max(1.0, np.linalg.norm(v)):
            u = np.clip(np.linalg.pinv(G) @ v, -TAU_MAX, TAU_MAX)
            missed += np.linalg.norm(G @ u - v) > 1e-8 * max(1.0, np.linalg.norm(v))
    assert missed > 0


def test_a_run_with_limits_keeps_every_torque_within_them_and_logs_the_residual():
    sc = load_scenario("paper-noise-free").with_overrides({"duration": 20.0, "limits.tau_max": 8.0})
    assert sc.limits.allocation == "exact" and sc.limits.tau_max == (8.0,) * 4
    res = simulate(sc, progress=False)
    taus = np.column_stack([res.column(w) for w in ("tau_1r", "tau_1l", "tau_2r", "tau_2l")])
    assert np.abs(taus).max() <= 8.0 * (1 + 1e-12)
    residual, n_sat = res.column("alloc_residual"), res.column("n_saturated")
    assert residual[0] > 0 and n_sat[0] == 4  # the start asks for more than 8 N m per wheel: flagged
    assert np.all(residual[n_sat == 0] < 1e-9)  # within the limits the request is met
    plain = simulate(load_scenario("paper-noise-free").with_overrides({"duration": 20.0}), progress=False)
    assert "alloc_residual" not in plain.structure.log_names


@pytest.mark.parametrize(("overrides", "says"), [
    ({"limits.tau_max": 0.0}, "[limits] tau_max = 0.0: must be > 0 (N m)"),
    ({"limits.tau_max": 5.0, "limits.allocation": "magic"}, "allocation = 'magic': unknown; choose one of exact"),
    ({"limits.tau_max": {"1r": 5.0}}, "[limits] tau_max 1l: missing; give every wheel a limit"),
])
def test_bad_limits_are_refused(overrides, says):
    with pytest.raises(UsageError) as exc:
        load_scenario("paper-noise-free").with_overrides(overrides)
    assert says in str(exc.value), str(exc.value)


def _stuck_scenario(torque: float, tau_max: float):
    data = load_scenario("paper-noise-free").to_dict()
    data.update(bank=["1111", "1011"], limits={"tau_max": tau_max},
                failures=[{"time": 0.0, "pattern": "1111"},
                          {"time": 100.0, "pattern": "1011", "stuck": {"1l": torque}}])
    return load_scenario_dict(data, "stuck.toml")


def test_limits_that_cannot_hold_the_robots_at_rest_against_a_stuck_motor_are_refused():
    assert _stuck_scenario(3.0, 5.0).limits is not None  # 3 N m is cancelled within 5 N m
    with pytest.raises(UsageError) as err:
        _stuck_scenario(8.0, 5.0)
    msg = str(err.value)
    assert "[limits] tau_max = 5: in [[failures]][1] the stuck motors (1l at 8 N m)" in msg
    need = float(msg.split("tau_max >= ")[1].split(" N m")[0])
    assert 8.0 < need < 9.0
    assert _stuck_scenario(8.0, need * 1.001).limits is not None  # the limit it names is enough
