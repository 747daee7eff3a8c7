"""The shipped studies of issue 10, item 7: paper-hardware and circle-limits are what their
headers say (limits chosen from the feasibility table, every hardware table on)."""

from __future__ import annotations

import numpy as np

from linkedftc.loop.feasibility import pattern_needs
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.scenario import load_scenario, load_scenario_dict


def test_paper_hardware_is_the_paper_with_every_hardware_table():
    hw, paper = load_scenario("paper-hardware"), load_scenario("paper")
    assert load_scenario_dict(hw.to_dict(), "round trip") == hw
    assert (hw.reference, hw.gains, hw.noise, hw.bank, hw.parameters) == (
        paper.reference, paper.gains, paper.noise, paper.bank, paper.parameters)
    assert [f.pattern for f in hw.failures] == [f.pattern for f in paper.failures]
    assert hw.sampling.period == 0.01 and hw.sampling.delay == 1
    assert hw.limits.allocation == "exact" and hw.slip.mu == 0.7 and hw.monitor.name == "memory"
    plant = dict(hw.plant)
    assert plant == {"m1": 33.0, "m2": 33.0, "Im1": 17.1875, "Im2": 17.1875}  # +10 %
    assert [f.effectiveness for f in hw.failures if f.effectiveness] == [(("2l", 0.6),)]


def test_paper_hardware_limits_hold_every_window_but_not_the_start():
    hw = load_scenario("paper-hardware")
    tau_max = min(hw.limits.tau_max)
    needs = max(max(n.peak) for n in pattern_needs(load_scenario("paper")))
    assert needs < tau_max / 2  # every window's ideal motion, with a margin for noise and errors
    start = simulate(load_scenario("paper-noise-free").with_overrides({"duration": 2.0}), progress=False)
    assert np.abs(start.tau).max() > tau_max  # the start, unlimited, asks for more


def test_circle_limits_are_the_feasibility_peak():
    sc = load_scenario("circle-limits")
    needs = max(max(n.peak) for n in pattern_needs(load_scenario("circle")))
    assert needs <= min(sc.limits.tau_max) < 1.05 * needs
    assert sc.slip is not None
