"""`linkedftc feasibility`: the torques each pattern needs along the ideal motion (issue 10, item 2),
checked against the closed loop itself once it has converged onto the reference."""

from __future__ import annotations

import numpy as np
import pytest

from linkedftc import load_scenario, simulate
from linkedftc.cli import main
from linkedftc.errors import UsageError
from linkedftc.loop.feasibility import ideal_torques, pattern_needs

WHEELS = ("tau_1r", "tau_1l", "tau_2r", "tau_2l")


def test_the_ideal_torques_are_those_the_converged_closed_loop_applies():
    """Inverse dynamics along the ideal motion against the paper's own laws (46), (52) on the
    figure eight, healthy, 40-100 s (the start's offset long gone): the same torques."""
    sc = load_scenario("paper-noise-free").with_overrides({"duration": 100.0})
    t, needs = ideal_torques(sc, 10001)
    res = simulate(sc, progress=False)
    late = res.t >= 40.0
    sim = np.column_stack([res.column(w)[late] for w in WHEELS])
    ideal = np.column_stack([np.interp(res.t[late], t, needs["1111"][0][:, j]) for j in range(4)])
    assert np.abs(sim - ideal).max() < 0.01 * np.abs(ideal).max()


def test_failed_wheels_need_nothing_and_the_limits_give_the_verdict(capsys):
    sc = load_scenario("paper-noise-free")
    for need in pattern_needs(sc, 501):
        failed = [i for i, c in enumerate(need.pattern) if c == "0"]
        assert all(need.peak[i] == 0.0 for i in failed) and need.unmet < 1e-9
    assert main(["feasibility", "paper-noise-free", "--set", "limits.tau_max=1.0"]) == 0
    out = capsys.readouterr().out.splitlines()
    verdicts = {line.split()[0]: line.split("  ")[-1].strip() for line in out[2:]}
    assert verdicts["1111"] == "within the limits" and verdicts["0110"] == "exceeds on 2r"


def test_a_chain_without_an_algebraic_ideal_motion_is_refused(capsys):
    with pytest.raises(UsageError, match="model 'offset-hitch': its configuration along a reference is not algebraic"):
        pattern_needs(load_scenario("offset-hitch"))
    assert main(["feasibility", "offset-hitch"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("linkedftc feasibility: error: ")
