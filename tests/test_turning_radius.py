"""The reference against the trailers' smallest turn (issue 19 item 5): loop/turning.py and its
refusal in scenarios/physics.py (check_turns)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from linkedftc import load_scenario, simulate
from linkedftc.cli import main
from linkedftc.errors import UsageError
from linkedftc.loop import reference as ref
from linkedftc.loop.turning import (
    _kinematic_functions,
    has_trailer_bound,
    lookahead_distance,
    steady_turn_bound,
    tightest_turn,
    trailer_problem,
)
from linkedftc.model.generated import model_manifest
from linkedftc.scenarios.scenario import parameter_defaults

D, E, ELL = 1.7, 0.15, 0.5  # offset-chain-3's links and the look-ahead law's default ell
HITCH_Q0 = (-2.4, 0.2, 0.17453292519943295, 0.0)  # offset-hitch.toml's [initial]
CHAIN3_Q0 = (-4.18919506, 0.23782173, 0.1, 0.05, 0.0)  # offset-chain-3.toml's [initial]


def _p(model: str, **edits: float) -> tuple[float, ...]:
    values = parameter_defaults(model) | edits
    return tuple(values.values())


def _circle(R: float, duration: float = 80.0, **more) -> dict:
    return {"reference.kind": "circle", "reference.radius": R, "reference.speed": 1.0, "duration": duration, **more}


def test_the_bound_is_carried_by_the_look_ahead_law_only():
    assert has_trailer_bound("offset-chain-3", "lookahead") and has_trailer_bound("chain-10", "lookahead")
    assert not has_trailer_bound("chain-3", "flat") and not has_trailer_bound("nominal", "paper")


def test_the_steady_bound_where_the_hinges_are_behind_is_the_links_lengths_and_ell():
    # e > 0: phi_i passes pi/2 at R_i = d_i, before R_{i+1} reaches 0: R_1^2 > d_1^2, then d_2^2 + d_1^2 - e_1^2
    hitch = steady_turn_bound("offset-hitch", "lookahead", (1.0, ELL), _p("offset-hitch"))
    assert (hitch.radius, hitch.link) == (pytest.approx(math.hypot(D, ELL), abs=1e-12), 1)
    chain = steady_turn_bound("offset-chain-3", "lookahead", (1.0, ELL), _p("offset-chain-3"))
    assert (chain.radius, chain.link) == (pytest.approx(math.sqrt(ELL**2 + 2 * D**2 - E**2), abs=1e-12), 2)
    # a longer look-ahead distance: R^2 = R_1^2 + ell^2, ell read from the law's own output function
    assert lookahead_distance("offset-chain-3", "lookahead", (1.0, 0.8), _p("offset-chain-3")) == pytest.approx(0.8)
    wide = steady_turn_bound("offset-chain-3", "lookahead", (1.0, 0.8), _p("offset-chain-3"))
    assert wide.radius == pytest.approx(math.sqrt(0.64 + 2 * D**2 - E**2), abs=1e-12)


def test_on_the_axle_or_ahead_of_it_the_steady_bound_is_the_manifests_radius_with_ell():
    links = next(e for e in model_manifest("chain-10")["kinematic_laws"] if e["name"] == "lookahead")
    r1 = links["zero_dynamics"]["links"][-1]["min_radius_P1_m"]
    bound = steady_turn_bound("chain-10", "lookahead", (1.0, ELL), _p("chain-10"))
    assert (bound.radius, bound.link) == (pytest.approx(math.hypot(r1, ELL), abs=1e-5), 9)
    ahead = steady_turn_bound("offset-hitch", "lookahead", (1.0, ELL), _p("offset-hitch", e=-0.2))
    assert ahead.radius == pytest.approx(math.sqrt(D**2 - 0.04 + ELL**2), abs=1e-12)  # R_2^2 = R_1^2 + e^2 - d^2 > 0


def test_the_tightest_turn_of_a_reference():
    assert tightest_turn("circle", (3.0, 1.0), 50.0, 0.001) == (0.0, pytest.approx(3.0))
    assert tightest_turn("line", (1.0, 0.0), 50.0, 0.001)[1] == math.inf
    t, R = tightest_turn("figure_eight", (9.0, 15.0, 0.075), 500.0, 0.001)
    assert 2.75 < R < 2.76  # docs/choices.md: the paper's figure eight turns at 2.75 m


def test_the_kinematic_loop_settles_on_the_steady_circle_and_its_link_angle():
    # offset-hitch on a circle of 3 m: R_1^2 = R^2 - ell^2, R_2^2 = R_1^2 + e^2 - d^2,
    # phi = atan2(d, R_2) + atan2(e, R_1)
    p, n = _p("offset-hitch"), 3000
    steps, _ = _kinematic_functions("offset-hitch", "lookahead", "circle", n)
    q = np.array(steps(HITCH_Q0, (np.arange(n) * 0.02)[None, :], 0.02, ref.reference_inputs("circle", (3.0, 1.0)),
                       (1.0, ELL), p, p))
    R1 = math.sqrt(9.0 - ELL**2)
    R2 = math.sqrt(R1**2 + 0.2**2 - D**2)
    assert abs(q[3, -1] - q[2, -1]) == pytest.approx(math.atan2(D, R2) + math.atan2(0.2, R1), abs=1e-4)
    assert math.hypot(q[0, -1], q[1, -1] - 3.0) == pytest.approx(R2, abs=1e-4)  # P_2 about the circle's centre


@pytest.mark.parametrize(("model", "q0", "edits", "link"), [
    ("offset-hitch", HITCH_Q0, {}, 1), ("offset-hitch", HITCH_Q0, {"e": -0.2}, 1),
    ("offset-chain-3", CHAIN3_Q0, {}, 2)])
def test_a_circle_just_below_the_bound_jack_knifes_and_just_above_it_does_not(model, q0, edits, link):
    p = _p(model, **edits)
    bound = steady_turn_bound(model, "lookahead", (1.0, ELL), p).radius
    below = trailer_problem(model, "lookahead", "circle", (0.99 * bound, 1.0), (1.0, ELL), p, p, q0, 120.0)
    assert below is not None and below.link == link
    assert trailer_problem(model, "lookahead", "circle", (1.01 * bound, 1.0), (1.0, ELL), p, p, q0, 120.0) is None


def test_a_scenario_below_the_bound_is_refused_in_one_line_naming_the_radius_the_bound_and_the_fix():
    with pytest.raises(UsageError) as err:
        load_scenario("offset-chain-3", _circle(2.4))
    text = str(err.value)
    assert "\n" not in text
    for part in ("[reference] kind = 'circle' turns at radius 2.4 m", "a steady turn needs >= 2.451 m (link 2, "
                 "ell = 0.5 m)", "link 2 would jack-knife at t = 23.3 s", "its radii x 1.022", "shorter links",
                 "allow_tight_turns = true"):
        assert part in text, text
    load_scenario("offset-chain-3", _circle(2.4 * 1.022))  # the fix it names


def test_a_trailer_that_would_back_before_the_run_ends_is_refused_too():
    # hinge ahead of the axle (e < 0) just below the bound: robot 2 backs from 66 s, jack-knifes at 109 s
    # (benchmarks/turning_results.py); a 100 s run would end first, drifting
    p = _p("offset-hitch", e=-0.2)
    R = 0.997 * steady_turn_bound("offset-hitch", "lookahead", (1.0, ELL), p).radius
    with pytest.raises(UsageError, match=r"robot 2 would move backward from t = 66\.4 s \(link 1 then unstable"):
        load_scenario("offset-hitch", _circle(R, duration=100.0, **{"parameters.e": -0.2}))


def test_allow_tight_turns_runs_it_anyway_and_survives_the_round_trip():
    sc = load_scenario("offset-chain-3", _circle(2.4, allow_tight_turns=True))
    assert sc.allow_tight_turns and sc.to_dict()["allow_tight_turns"] is True
    assert sc.with_overrides({"gains.k4": 3.0}).allow_tight_turns
    assert "allow_tight_turns" not in load_scenario("offset-chain-3").to_dict()  # unchanged where not set


def test_allow_tight_turns_without_a_trailer_bound_says_it_has_no_effect():
    notices = load_scenario("paper", {"allow_tight_turns": True}).notices
    assert any(n.startswith("allow_tight_turns = true (override): no effect, the paper law") for n in notices), notices
    assert not any("allow_tight_turns" in n for n in load_scenario("offset-hitch", {"allow_tight_turns": True}).notices)


def test_a_tight_turn_too_short_to_fold_the_chain_is_not_refused():
    load_scenario("offset-chain-3", _circle(2.4, duration=20.0))  # the jackknife would come at 23.3 s
    # the paper's figure eight on ten robots: 2.75 m against a steady bound of 5.12 m, but only briefly
    load_scenario("chain-10", {"reference.Ax": 9.0, "reference.Ay": 15.0, "reference.w": 0.075})


def test_simulate_refuses_it_with_exit_2_and_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = main(["simulate", "offset-hitch", "--set", "reference.kind=circle", "--set", "reference.radius=1.7",
                 "--set", "duration=60"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "a steady turn needs >= 1.772 m" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize(("model", "factor", "stops"), [
    ("offset-hitch", 0.99, True), ("offset-hitch", 1.01, False),
    ("offset-chain-3", 0.99, True), ("offset-chain-3", 1.01, False)])
def test_the_bound_against_full_simulations(model, factor, stops):
    p = _p(model)
    bound = steady_turn_bound(model, "lookahead", (1.0, ELL), p).radius
    res = simulate(load_scenario(f"{model}-noise-free", {**_circle(factor * bound, 120.0), "allow_tight_turns": True,
                                                         "failures": [{"time": 0.0, "pattern": "1" * (2 * (
                                                             2 if model == "offset-hitch" else 3))}]}),
                   progress=False)
    assert (res.status != 0) == stops, res.status_text
