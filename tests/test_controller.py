"""[controller] and [gains]: choosing a tracking law, its gains, and what is refused before a run."""

from __future__ import annotations

import pytest

from linkedftc.errors import UsageError
from linkedftc.model.generated import model_chain
from linkedftc.model.laws import hurwitz_problem, pole_gains
from linkedftc.scenarios.scenario import load_scenario, load_scenario_dict


def test_every_shipped_model_has_a_tracking_law_and_the_paper_s_stays_the_default_for_two_robots():
    assert model_chain("nominal").law_names == ("paper", "flat")
    assert model_chain("massive-link").law_names == ("paper", "flat")
    assert model_chain("single").law_names == ("flat",)
    assert model_chain("chain-3").law_names == ("flat", "lookahead")  # the flat law stays the default
    assert model_chain("offset-chain-3").law_names == ("lookahead",)
    assert model_chain("offset-hitch").law_names == ("lookahead",)
    assert load_scenario("paper").law == "paper"
    flat = model_chain("chain-3").law("flat")
    assert flat.gains == ("kappa0", "kappa1", "kappa2", "kappa3") and flat.n_states == 3 and flat.ref_order == 4


def test_pole_gains_are_the_coefficients_of_a_repeated_root():
    assert pole_gains(3, 2.0) == (8.0, 12.0, 6.0)  # (s + 2)^3 = s^3 + 6 s^2 + 12 s + 8
    assert hurwitz_problem(pole_gains(4, 0.5)) is None
    assert "not Hurwitz" in hurwitz_problem((1.0, -1.0, 1.0))  # s^3 + s^2 - s + 1 has a root with Re > 0
    assert "not Hurwitz" in hurwitz_problem((0.0, 1.0))  # s^2 + s: a root at 0


def test_a_gain_set_that_is_not_hurwitz_is_refused_with_the_root():
    sc = load_scenario("chain-3-noise-free")
    with pytest.raises(UsageError, match=r"\[gains\] kappa0 = 1, kappa1 = 4, kappa2 = 6, kappa3 = -4: .*root at .*"
                                         r"not Hurwitz.*e\.g\. pole = 1\.0"):
        sc.with_overrides({"controller.kinematic": "flat", "gains.kappa0": 1, "gains.kappa1": 4,
                           "gains.kappa2": 6, "gains.kappa3": -4})


def test_explicit_gains_replace_the_pole_and_both_at_once_are_refused():
    sc = load_scenario("chain-3-noise-free")
    data = sc.to_dict()
    assert data["gains"] == {"pole": 1.0, "k4": 3.0}
    one = sc.with_overrides({"gains.pole": 2.0, "gains.kappa0": 10.0})  # (s + 2)^4, then kappa0
    assert one.gains.values == (10.0, 32.0, 24.0, 8.0, 3.0) and one.gains.pole is None
    data["gains"] = {"pole": 2.0, "kappa0": 1.0, "k4": 3.0}
    with pytest.raises(UsageError, match="give either pole or kappa0 .. kappa3, not both"):
        load_scenario_dict(data, "test")


def test_switching_the_law_starts_from_its_own_gains_and_keeps_k4():
    sc = load_scenario("paper-noise-free").with_overrides({"controller.kinematic": "flat", "gains.k4": 5.0})
    assert sc.law == "flat" and sc.gains.pole == 1.0 and sc.gains.k4 == 5.0
    assert sc.gains.values == (1.0, 3.0, 3.0, 5.0)  # (s + 1)^3, then k4
    back = load_scenario("paper-noise-free").with_overrides({"controller.kinematic": "paper"})
    assert back.gains.values == load_scenario("paper-noise-free").gains.values


def test_a_law_the_model_does_not_have_is_refused_with_the_laws_it_has():
    with pytest.raises(UsageError, match="not a tracking law of model 'offset-hitch'.*its laws: lookahead"):
        load_scenario("offset-hitch").with_overrides({"controller.kinematic": "flat"})
    with pytest.raises(UsageError, match="did you mean 'flat'"):
        load_scenario("paper").with_overrides({"controller.kinematic": "flta"})


def test_a_reference_too_tight_for_the_chain_is_refused_with_the_time_and_the_link():
    sc = load_scenario("chain-3-noise-free")
    with pytest.raises(UsageError, match=r"the chain cannot follow it: at t = 0 s link 2 would need "
                                         r"\|theta2 - theta3\| = 1\.42.* rad, beyond the limit 1\.396 rad"):
        sc.with_overrides({"reference.kind": "circle", "reference.radius": 0.25})
    assert sc.with_overrides({"reference.kind": "circle", "reference.radius": 2.0}).reference.kind == "circle"


def test_a_single_robot_has_no_compensable_failure():
    sc = load_scenario("single")
    with pytest.raises(UsageError, match="not compensable: rank.* < 2"):
        sc.with_overrides({"failures[0].pattern": "10"})
    with pytest.raises(UsageError, match="not compensable"):
        sc.with_overrides({"bank": ["11", "01"]})


def test_the_heading_checked_at_the_start_is_that_of_the_law_s_robot():
    """The look-ahead law tracks a point of robot 1: its heading, not theta2, must start within pi/2."""
    sc = load_scenario("offset-hitch-noise-free")
    with pytest.raises(UsageError, match=r"theta1 = 2\.0: \|theta1\(0\) - theta_d\(0\)\|"):
        sc.with_overrides({"initial.theta1": 2.0, "initial.theta2": 1.2})
