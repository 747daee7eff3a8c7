"""Partial faults (issue 10, item 5): a wheel that delivers a fraction of its command, a motor
stuck at a constant torque; the bank stays the paper's 0/1 patterns."""

from __future__ import annotations

import numpy as np
import pytest

from linkedftc import simulate
from linkedftc.errors import UsageError
from linkedftc.scenarios.scenario import load_scenario, load_scenario_dict


def _with(window: int, **partial):
    """paper-noise-free, 12 s, failures at 0, 4, 8 s, with ``partial`` added to window ``window``."""
    data = load_scenario("paper-noise-free").with_overrides({"duration": 12.0}).to_dict()
    data["failures"] = [{"time": 0.0, "pattern": "1111"}, {"time": 4.0, "pattern": "0111"},
                        {"time": 8.0, "pattern": "0101"}]
    data["failures"][window].update(partial)
    return load_scenario_dict(data, "partial")


def test_full_effectiveness_is_no_fault():
    plain, full = _with(1), _with(1, effectiveness={"1l": 1.0})
    assert full.failures[1].effectiveness == (("1l", 1.0),)
    assert np.array_equal(simulate(plain, progress=False).logs, simulate(full, progress=False).logs)


def test_a_stuck_motor_delivers_its_torque_and_a_weak_one_changes_the_run():
    stuck = _with(2, stuck={"2r": 1.5})
    res = simulate(stuck, progress=False)
    window = res.t >= 8.0 + 1e-9
    assert np.all(res.column("tau_2r")[window] == 1.5)  # whatever the law commands
    assert res.windows[2]["partial_faults"] == "2r stuck at 1.5 N m"
    assert "partial_faults" not in res.windows[1]
    weak = simulate(_with(1, effectiveness={"2l": 0.4}), progress=False)
    plain = simulate(_with(1), progress=False)
    late = weak.t > 4.5
    assert not np.allclose(weak.column("tau_2l")[late], plain.column("tau_2l")[late])
    assert load_scenario_dict(stuck.to_dict(), "again").failures == stuck.failures


@pytest.mark.parametrize(("partial", "says"), [
    ({"effectiveness": {"1l": 1.5}}, "effectiveness 1l = 1.5: must be <= 1"),
    ({"effectiveness": {"1l": -0.1}}, "effectiveness 1l = -0.1: must be >= 0"),
    ({"effectiveness": {"1r": 0.5}}, "wheel 1r is failed in pattern '0111'"),
    ({"effectiveness": {"9x": 0.5}}, "unknown key '9x'"),
    ({"stuck": {"2l": 1.0}}, "write 0 for it in the pattern"),
    ({"stuck": {"1r": "a lot"}}, "stuck 1r = 'a lot': must be a number"),
])
def test_bad_partial_faults_are_refused_in_one_line(partial, says):
    with pytest.raises(UsageError) as exc:
        _with(1, **partial)
    assert says in str(exc.value) and "[[failures]][1]" in str(exc.value) and "\n" not in str(exc.value)
