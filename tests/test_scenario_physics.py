"""The physics checks of a scenario run after reading it (scenarios/physics.py), on the loop
layer's physics (loop/holding.py, loop/feasibility.py), which takes plain data."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from linkedftc.errors import UsageError
from linkedftc.loop.feasibility import LINK_ANGLE_LIMIT, link_angle_problem
from linkedftc.loop.holding import holding_torque, unholdable_window
from linkedftc.loop.input_stream import FailureSchedule
from linkedftc.model.generated import load_model
from linkedftc.scenarios.limits import Limits
from linkedftc.scenarios.physics import check_physics
from linkedftc.scenarios.scenario import load_scenario, load_scenario_dict

HOLD = ("[limits] tau_max = 5: in [[failures]][1] the stuck motors (1l at 8 N m) push the robots and they need "
        "tau_max >= ")


def _stuck(tau_max: float | None = None, **edits):
    data = load_scenario("paper-noise-free").to_dict()
    data.update(bank=["1111", "1011"], failures=[{"time": 0.0, "pattern": "1111"},
                                                 {"time": 100.0, "pattern": "1011", "stuck": {"1l": 8.0}}], **edits)
    if tau_max is not None:
        data["limits"] = {"tau_max": tau_max}
    return data


def test_the_holding_check_of_the_loop_takes_a_plain_schedule():
    sc = load_scenario_dict(_stuck(), "stuck.toml")  # no limits: nothing to check
    model = load_model("nominal")
    q0 = sc.initial.values[:len(model.chain.coordinates)]
    Bbar = np.array(model["Bbar"](q0, sc.parameters))
    need = holding_torque(Bbar, np.array([1.0, 0.0, 1.0, 1.0]), np.array([0.0, 8.0, 0.0, 0.0]))
    assert 8.0 < need < 9.0
    schedule = FailureSchedule((0.0, 100.0), ((1, 1, 1, 1, 0, 0, 0, 0), (1, 0, 1, 1, 0, 8.0, 0, 0)))
    assert unholdable_window("nominal", sc.parameters, q0, schedule, 5.0) == (1, need)
    assert unholdable_window("nominal", sc.parameters, q0, schedule, need * 1.001) is None
    no_stuck = FailureSchedule((0.0, 100.0), ((1, 1, 1, 1), (1, 0, 1, 1)))
    assert unholdable_window("nominal", sc.parameters, q0, no_stuck, 1e-6) is None
    # every working wheel failed: nothing can cancel a stuck torque
    assert holding_torque(Bbar, np.zeros(4), np.array([0.0, 8.0, 0.0, 0.0])) == math.inf


def test_a_read_scenario_is_checked_with_the_same_message_as_while_loading():
    sc = load_scenario_dict(_stuck(), "stuck.toml")
    limited = dataclasses.replace(sc, limits=Limits((5.0,) * 4, "exact"))
    with pytest.raises(UsageError) as err:
        check_physics(limited, "scenario stuck.toml")
    with pytest.raises(UsageError) as loading:
        load_scenario_dict(_stuck(5.0), "stuck.toml")
    assert str(err.value) == str(loading.value)
    assert str(err.value).startswith("scenario stuck.toml: " + HOLD)


def test_a_mistake_in_the_tables_is_named_before_the_physics():
    """Physics runs on a scenario read whole: a table's mistake wins over a physics refusal."""
    data = _stuck(5.0)
    data["bank"] = ["1111", "1011", "1x11"]
    with pytest.raises(UsageError, match="1x11") as err:
        load_scenario_dict(data, "stuck.toml")
    assert "tau_max" not in str(err.value)
    circle = {"reference.kind": "circle", "reference.radius": 2.0}
    tight = load_scenario("chain-3-noise-free").with_overrides(circle).to_dict()
    tight["reference"]["radius"] = 0.25
    with pytest.raises(UsageError, match="cannot follow"):
        load_scenario_dict(dict(tight), "tight.toml")
    tight["bank"] = [*tight["bank"], "1x1111"]
    with pytest.raises(UsageError, match="1x1111") as err:
        load_scenario_dict(tight, "tight.toml")
    assert "cannot follow" not in str(err.value)


def test_the_feasibility_of_a_reference_is_the_loop_s_on_plain_numbers():
    sc = load_scenario("chain-3-noise-free").with_overrides({"reference.kind": "circle", "reference.radius": 2.0})
    args = (sc.model, "circle", sc.reference.params, sc.parameters, sc.duration, sc.dt)
    assert link_angle_problem(sc.law, *args) is None
    tight = dataclasses.replace(sc.reference, params=tuple(0.25 if v == 2.0 else v for v in sc.reference.params))
    t, link, angle = link_angle_problem(sc.law, sc.model, "circle", tight.params, sc.parameters, sc.duration, sc.dt)
    assert (t, link) == (0.0, 2) and angle >= LINK_ANGLE_LIMIT
    with pytest.raises(UsageError, match=r"^x: \[reference\] kind = 'circle': the chain cannot follow it: at t = 0 s "
                                         r"link 2"):
        check_physics(dataclasses.replace(sc, reference=tight), "x")
