"""[plant]: the simulated plant's own parameters (issue 10, plant-model mismatch).

The controller, the reconstruction filters (59) and the monitor keep the scenario's p; only the
plant's rhs (7), (50) takes the [plant] values.
"""

from __future__ import annotations

import numpy as np
import pytest

from linkedftc import simulate
from linkedftc.errors import UsageError
from linkedftc.scenarios.scenario import load_scenario, load_scenario_dict

SHORT = {"duration": 3.0}


@pytest.fixture(scope="module")
def base():
    return load_scenario("paper-noise-free").with_overrides(SHORT)


def test_a_plant_equal_to_the_model_changes_nothing(base):
    same = base.with_overrides({"plant.m1": 30.0, "plant.d": 1.7})
    assert dict(same.plant) == {"m1": 30.0, "d": 1.7} and same.plant_parameters == base.parameters
    a, b = simulate(base, progress=False), simulate(same, progress=False)
    assert np.array_equal(a.logs, b.logs)


def test_a_heavier_plant_is_simulated_while_the_controller_keeps_its_model(base):
    heavy = base.with_overrides({"plant.m1": 40.0, "plant.Im2": 20.0})
    plant = dict(zip(heavy.parameter_dict(), heavy.plant_parameters, strict=True))
    assert heavy.parameter_dict()["m1"] == 30.0 and plant["m1"] == 40.0 and plant["Im2"] == 20.0
    a, b = simulate(base, progress=False), simulate(heavy, progress=False)
    assert a.logs.shape == b.logs.shape and not np.allclose(a.eta, b.eta, atol=1e-6)
    # the first step's torques are the controller's, from the same measured state and the same p
    assert np.array_equal(a.logs[0], b.logs[0])
    assert load_scenario_dict(heavy.to_dict(), "again").plant == heavy.plant


def test_plant_keys_are_the_model_s_parameters_within_their_bounds(base):
    with pytest.raises(UsageError, match=r"override 'plant\.m9': unknown key \(did you mean 'plant\.m[12]'"):
        base.with_overrides({"plant.m9": 3.0})
    with pytest.raises(UsageError, match=r"\[plant\] m1 = -3: must be > 0 \(kg\); e\.g\. m1 = 30\.0"):
        base.with_overrides({"plant.m1": -3})
    data = base.to_dict()
    data["plant"] = {"mass": 3.0}
    with pytest.raises(UsageError, match=r"\[plant\].*mass"):
        load_scenario_dict(data, "test")


def test_a_new_model_drops_the_plant_values_with_a_notice():
    # issue 17: values given for the old model do not carry to a new one (its defaults apply)
    sc = load_scenario("circle").with_overrides({"plant.c1": 4.0, "plant.m1": 31.0, "duration": 1.0})
    moved = sc.with_overrides({"model": "nominal"})
    assert moved.plant == ()
    (line,) = [n for n in moved.notices if "[plant]" in n]
    assert line.startswith("model friction -> nominal: [plant] of override for friction do not carry: ")
    assert "m1 = 31" in line and "c1 = 4" in line
