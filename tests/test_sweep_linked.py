"""Linked axes of a sweep's [grid] (batch/linked.py): one value that scales several fields."""

from __future__ import annotations

import csv

import pytest

from linkedftc.batch.engine import run_sweep
from linkedftc.batch.spec import load_sweep, sweep_from_dict
from linkedftc.errors import UsageError

MASSES = ["plant.m1", "plant.m2", "plant.Im1", "plant.Im2"]


def spec(**grid):
    return sweep_from_dict({"base": "paper-noise-free", "set": {"duration": 2.0}, "grid": grid}, "linked.toml")


def test_a_linked_axis_scales_each_field_from_the_model_s_parameters():
    s = spec(plant_scale={"fields": MASSES, "scale": [0.8, 1.2]}, **{"gains.k4": [2.0, 3.0]})
    assert s.varied == ["plant_scale", "gains.k4"]
    runs = s.runs()
    assert len(runs) == 4
    first = runs[0]
    assert first.values == {"plant_scale": 0.8, "gains.k4": 2.0}
    assert first.overrides == {"duration": 2.0, "plant.m1": 24.0, "plant.m2": 24.0, "plant.Im1": 12.5,
                               "plant.Im2": 12.5, "gains.k4": 2.0}
    assert [sc.plant_parameters[6] for sc in s.point_scenarios] == [24.0, 24.0, 36.0, 36.0]  # m1
    assert all(sc.parameters[6] == 30.0 for sc in s.point_scenarios)  # the controller keeps the model


def test_a_linked_axis_is_a_column_of_the_runs(tmp_path):
    s = spec(plant_scale={"fields": MASSES, "scale": [0.9, 1.1]})
    res = run_sweep(s, out=tmp_path / "sweep", workers=1, progress=False, plots=False)
    assert res.counts["ok"] == 2
    with open(tmp_path / "sweep" / "runs.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["plant_scale"]) for r in rows] == [0.9, 1.1]
    assert rows[0]["max_abs_error"] != rows[1]["max_abs_error"]  # a different plant, a different run


@pytest.mark.parametrize("axis, message", [
    ({"fields": ["plant.m9"], "scale": [1.0]}, "'plant.m9' has no numeric value in the base scenario"),
    ({"fields": [], "scale": [1.0]}, "fields = []: must not be empty"),
    ({"fields": MASSES, "scale": []}, "scale = []: must not be empty"),
    ({"fields": MASSES, "scale": [1.0], "offset": 2}, "unknown key 'offset'"),
    ({"fields": ["noise.seed"], "scale": [0.5]}, "[noise] seed = 0.5: must be an integer"),
])
def test_a_bad_linked_axis_is_refused_before_any_run(axis, message):
    with pytest.raises(UsageError) as err:
        spec(plant_scale=axis)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_the_shipped_hardware_studies_load():
    mismatch = load_sweep("paper-hardware-mismatch")
    assert mismatch.varied == ["plant_scale", "noise.seed"] and len(mismatch.runs()) == 140
    assert {r.overrides["plant.m1"] for r in mismatch.runs()} == {21.0, 24.0, 27.0, 30.0, 33.0, 36.0, 39.0}
    sampling = load_sweep("paper-hardware-sampling")
    assert len(sampling.runs()) == 120
