"""Scenarios (TOML, strict) and failure patterns (19)-(21)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from linkedftc.errors import UsageError
from linkedftc.model.generated import available_models, load_model, model_chain, model_folder, read_manifest
from linkedftc.model.patterns import Pattern, compensability, noncompensable_reason, parse_pattern
from linkedftc.scenarios.overrides import parse_override
from linkedftc.scenarios.scenario import (
    Scenario,
    bank_index_of_failures,
    load_scenario,
    load_scenario_dict,
    parameter_defaults,
    shipped_scenarios,
    true_pattern_at,
)
from linkedftc.scenarios.sections import MONITOR_NAMES, Failure

SHIPPED = ("paper", "paper-noise-free", "intermittent", "circle")
#: The wheels of the paper's model (nominal), as its manifest names them: the patterns below are the paper's.
WHEELS = model_chain("nominal").wheels
HEALTHY = Pattern.none_failed(WHEELS)
#: Its measured signals (x, y, theta2, theta1, v2, omega1): the keys of [initial] and [noise].
SIGNALS = model_chain("nominal").measured_signals
#: The models that run the paper's scenario as it is written (their default law is the paper's (46)).
WITH_LAW = [m for m in available_models() if model_chain(m).laws and model_chain(m).law().cross_term]


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario("paper")


# ----------------------------------------------------------------------------- patterns


@pytest.mark.parametrize(
    ("value", "label"),
    [("0111", "0111"), (" 1100 ", "1100"), ([0, 1, 1, 1], "0111"), ((1, 1, 0, 0), "1100"), ("1r", "0111"),
     ("1r,2l", "0110"), ("2L, 1R", "0110"), ("τ2r τ2l", "1100"), ("tau1l+tau2r", "1001"), ("none", "1111"),
     ("healthy", "1111"), (Pattern((0, 1, 0, 1), WHEELS), "0101")],
)
def test_parse_pattern_forms(value, label):
    assert parse_pattern(value, "here", WHEELS).label == label


@pytest.mark.parametrize("value", ["011", "01112", "1x", "1r,3l", "1r,1r", "", [0, 1, 1], [0, 1, 2, 1],
                                   [True, 1, 1, 1], [0.0, 1, 1, 1], 111, None, 1.5])
def test_parse_pattern_rejects(value):
    with pytest.raises(UsageError, match=r"^scenario x\.toml: bank\[0\] = ") as exc:
        parse_pattern(value, "scenario x.toml: bank[0]", WHEELS)
    assert "\n" not in str(exc.value)


def test_patterns_have_a_digit_per_wheel_of_their_model():
    """A chain of three robots has six wheels: six digits, its own wheel names."""
    wheels = model_chain("chain-3").wheels
    assert len(wheels) == 6 and wheels[-1] not in WHEELS
    assert parse_pattern(wheels[-1], "here", wheels).label == "111110"
    assert parse_pattern(f"{wheels[0]},{wheels[-1]}", "here", wheels).label == "011110"
    assert parse_pattern([1, 1, 0, 1, 1, 1], "here", wheels).failed == (wheels[2],)
    assert parse_pattern("none", "here", wheels) == Pattern.none_failed(wheels)
    for bad, says in (("0111", "4 digits, but the model has 6 wheels"), ([0, 1, 1, 1], "exactly 6 0/1 integers"),
                      (wheels[-1], "unknown wheel")):
        with pytest.raises(UsageError, match=re.escape(says)) as exc:
            parse_pattern(bad, "here", wheels if bad != wheels[-1] else WHEELS)
        assert "\n" not in str(exc.value)


def test_pattern_properties():
    p = Pattern((0, 1, 0, 1), WHEELS)
    assert p.label == "0101" and str(p) == "0101"
    assert p.failed == (WHEELS[0], WHEELS[2]) and p.working == (WHEELS[1], WHEELS[3])
    assert p.describe() == f"τ{WHEELS[0]}, τ{WHEELS[2]} fail"
    assert Pattern((0, 1, 1, 1), WHEELS).describe() == f"τ{WHEELS[0]} fails"
    assert HEALTHY.describe() == "no failure" and HEALTHY.healthy and HEALTHY.failed == ()
    assert Pattern.from_label("0101", WHEELS) == p and hash(Pattern.from_label("0101", WHEELS)) == hash(p)
    with pytest.raises(ValueError):
        Pattern((0, 1, 2, 1), WHEELS)
    with pytest.raises(ValueError):
        Pattern((0, 1, 1), WHEELS)


def test_compensability_from_manifest():
    manifest = read_manifest(model_folder("nominal"))
    assert compensability(HEALTHY, manifest) == (2, "always", "")
    rank, kind, singular = compensability(parse_pattern("0101", "x", WHEELS), manifest)
    assert (rank, kind) == (2, "generic") and "theta1 - theta2" in singular
    assert compensability(parse_pattern("1r,1l", "x", WHEELS), manifest)[:2] == (1, "never")
    assert compensability(parse_pattern("0000", "x", WHEELS), manifest)[:2] == (0, "never")
    # Remark 1: compensable iff both Robot 1 motors are not failed and at least two motors work.
    for row in manifest["redundancy"]:
        p = Pattern.from_label(row["sigma"], WHEELS)
        ok = compensability(p, manifest)[1] != "never"
        assert ok == (p.sigma[:2] != (0, 0) and sum(p.sigma) >= 2 and p.label not in ("1000", "0100"))


# ----------------------------------------------------------------------------- shipped scenarios


def test_shipped_list():
    names = shipped_scenarios()
    assert set(SHIPPED) <= set(names)
    assert all(d for d in names.values())


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_loads_and_round_trips(name):
    s = load_scenario(name)
    assert s.name == name and s.description == shipped_scenarios()[name]
    assert load_scenario_dict(s.to_dict(), "round trip") == s
    assert all(k > 0 for k in bank_index_of_failures(s))  # every true pattern has its control law
    assert len(s.parameters) == len(s.parameter_dict()) == len(load_model(s.model).parameters)


def test_paper_is_section_4_1(paper):
    assert paper.parameter_dict() == parameter_defaults("nominal")  # Section 4.1's values are the defaults
    assert paper.reference.kind == "figure_eight" and paper.reference.params == (9.0, 15.0, 0.075)
    assert (paper.gains.k1, paper.gains.k2, paper.gains.k3, paper.gains.k4) == (1, 2, 0.5, 3)
    assert paper.switching.T_min == 0.01 and paper.dt == 0.001 and paper.duration == 500
    i = paper.initial
    assert (i.x, i.y, i.theta1, i.v2, i.omega1) == (0, 1, 0, 0, 0)
    assert i.theta2 == pytest.approx(math.radians(10), abs=1e-15)
    assert [p.label for p in paper.bank] == ["1111", "0111", "0101", "0110", "1100"]
    assert paper.failures == tuple(Failure(100.0 * k, p) for k, p in enumerate(paper.bank))
    assert paper.noise.std == (0.025,) * len(SIGNALS) and paper.noise.seed == 1
    assert paper.monitor.name == "instantaneous" and paper.logging.interval == 0.01


def test_noise_free_differs_only_in_noise(paper):
    a, b = paper.to_dict(), load_scenario("paper-noise-free").to_dict()
    assert b["noise"]["std"] == 0.0
    for d in (a, b):
        del d["name"], d["description"], d["noise"]["std"]
    assert a == b


def test_intermittent_schedule():
    s = load_scenario("intermittent")
    assert [f.pattern.label for f in s.failures] == ["1111", "0111", "1111", "1100", "1111"]
    assert bank_index_of_failures(s) == (1, 2, 1, 3, 1)
    assert s.monitor.name == "memory"
    t = np.array([0.0, 59.999, 60.0, 119.0, 120.0, 200.0, 260.0, 299.0, 1e6])
    assert true_pattern_at(s, t).tolist() == [0, 0, 1, 1, 2, 3, 4, 4, 4]
    # k*dt round-off never delays a failure by one step
    assert true_pattern_at(s, np.array([60.0 - 1e-12]))[0] == 1


def test_load_by_path_and_default_name(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(BASE)
    assert load_scenario(path).name == "t"
    path.write_text(BASE.replace('name = "t"\n', ""))
    assert load_scenario(str(path)).name == "mine"


def test_unknown_shipped_name_lists_them():
    with pytest.raises(UsageError, match=r"unknown scenario 'papr' \(did you mean 'paper'\?\); shipped: .*"):
        load_scenario("papr")


def test_missing_file(tmp_path):
    with pytest.raises(UsageError, match="not found"):
        load_scenario(tmp_path / "nope.toml")


def test_not_toml(tmp_path):
    (tmp_path / "bad.toml").write_text("name = \n")
    with pytest.raises(UsageError, match="not valid TOML"):
        load_scenario(tmp_path / "bad.toml")


# ----------------------------------------------------------------------------- overrides


@pytest.mark.parametrize(
    ("overrides", "check"),
    [
        ({"gains.k1": 2}, lambda s: s.gains.k1 == 2.0),
        ({"switching.gamma": np.float64(4.5)}, lambda s: s.switching.gamma == 4.5),
        ({"noise.seed": 7}, lambda s: s.noise.seed == 7),
        ({"noise.std": 0.0}, lambda s: s.noise.std == (0.0,) * len(SIGNALS)),
        ({"noise.std.theta2": 0.1},
         lambda s: s.noise.std == tuple(0.1 if k == "theta2" else 0.025 for k in SIGNALS)),
        ({"monitor.name": "memory", "monitor.lambda": 2},
         lambda s: (s.monitor.name, s.monitor.lam) == ("memory", 2)),
        ({"duration": 50}, lambda s: s.duration == 50.0),
        ({"dt": 0.002, "logging.interval": 0.02}, lambda s: (s.dt, s.logging.interval) == (0.002, 0.02)),
        ({"failures[1].time": 50.0}, lambda s: s.failures[1].time == 50.0),
        ({"failures[4].pattern": "2l"}, lambda s: s.failures[4].pattern.label == "1110"),
        ({"bank[1]": [1, 1, 1, 0]},
         lambda s: s.bank[1].label == "1110" and bank_index_of_failures(s)[1] == 0),
        ({"bank": ["1111"]}, lambda s: len(s.bank) == 1),
        ({"reference.Ax": 12}, lambda s: s.reference.params == (12.0, 15.0, 0.075)),
        ({"reference.kind": "circle", "reference.radius": 6},
         lambda s: s.reference.params == (6.0, 1.0, 0.0)),
        ({"parameters.m1": 40}, lambda s: s.parameter_dict()["m1"] == 40.0),
        ({"initial.y": -0.5}, lambda s: s.initial.y == -0.5),
        ({"model": "friction", "parameters.c2": 0.3}, lambda s: s.parameters[-2:] == (0.0, 0.3)),
        ({"allow_noncompensable": True, "failures[4].pattern": "0011"},
         lambda s: s.failures[4].pattern.label == "0011" and bank_index_of_failures(s)[4] == 0),
    ],
)
def test_with_overrides(paper, overrides, check):
    s = paper.with_overrides(overrides)
    assert check(s)
    assert load_scenario_dict(s.to_dict(), "x") == s
    assert paper == load_scenario("paper")  # the original is untouched


def test_model_override_back_drops_friction(paper):
    s = paper.with_overrides({"model": "friction", "parameters.c1": 0.1}).with_overrides({"model": "nominal"})
    assert s == paper


@pytest.mark.parametrize(
    ("key", "message"),
    [
        ("gains.k5", "did you mean 'gains.k"),
        ("gain.k1", "did you mean 'gains.k1'"),
        ("monitor.lamda", "did you mean 'monitor.lambda'"),
        ("switching.Tmin", "did you mean 'switching.T_min'"),
        ("parameters.c1", "unknown key"),
        ("failures[9].time", "index out of range; failures has 5 entries"),
        ("reference.radius", "unknown key"),
    ],
)
def test_override_unknown_keys(paper, key, message):
    with pytest.raises(UsageError, match="^override " + re.escape(f"'{key}'")) as exc:
        paper.with_overrides({key: 1})
    assert message in str(exc.value)


def test_override_values_are_validated(paper):
    with pytest.raises(UsageError, match=r"\[gains\] k1 = -1: must be > 0"):
        paper.with_overrides({"gains.k1": -1})
    with pytest.raises(UsageError, match=r"\[\[failures\]\]\[2\] time = 200.0: not after"):
        paper.with_overrides({"failures[1].time": 250})


def test_parse_override():
    assert parse_override("gains.k1=2") == ("gains.k1", 2)
    assert parse_override(" noise.std = 0.5 ") == ("noise.std", 0.5)
    assert parse_override("monitor.name=memory") == ("monitor.name", "memory")
    assert parse_override('bank[0]="0111"') == ("bank[0]", "0111")
    assert parse_override("bank[0]=0111") == ("bank[0]", "0111")
    assert parse_override("allow_noncompensable=true") == ("allow_noncompensable", True)
    with pytest.raises(UsageError, match="KEY=VALUE"):
        parse_override("gains.k1")


# ----------------------------------------------------------------------------- validation

BASE = """\
name = "t"
duration = 10.0
dt = 0.001
bank = ["1111", "0111"]

[reference]
kind = "figure_eight"

[gains]
k1 = 1.0
k2 = 2.0
k3 = 0.5
k4 = 3.0

[switching]
gamma = 10.0
T_min = 0.01

[[failures]]
time = 0.0
pattern = "1111"

[[failures]]
time = 5.0
pattern = "0111"
"""


def write(tmp_path, old: str, new: str) -> str:
    text = BASE + new if old == "+" else BASE.replace(old, new, 1)
    assert text != BASE
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


MODEL_NAMES = tuple(WITH_LAW)
#: (model, parameter entry of its manifest) for every declared parameter.
DECLARED = [(m, e) for m in MODEL_NAMES for e in read_manifest(model_folder(m))["parameter_info"]]


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_scenario_defaults_are_the_manifests(tmp_path, model):
    """A scenario that sets no parameter gets exactly the manifest's defaults, in p's order."""
    s = load_scenario(write(tmp_path, 'name = "t"\n', f'name = "t"\nmodel = "{model}"\n'))
    info = read_manifest(model_folder(model))["parameter_info"]
    assert s.parameter_dict() == {e["name"]: e["default"] for e in info} == parameter_defaults(model)
    assert list(s.parameter_dict()) == read_manifest(model_folder(model))["parameters"]


@pytest.mark.parametrize(("model", "entry"), [c for c in DECLARED if c[1]["bound"] != "real"],
                         ids=lambda v: v if isinstance(v, str) else v["name"])
def test_parameter_out_of_bound_is_refused(paper, model, entry):
    """Every bounded parameter: a value across its bound is refused with the key, the value,
    the bound, the unit and an admissible example; the bound itself is accepted when nonnegative."""
    name, default, unit = entry["name"], entry["default"], entry["unit"]
    bad = (0.0, -5.0) if entry["bound"] == "positive" else (-5.0,)
    sign = ">" if entry["bound"] == "positive" else ">="
    for value in bad:
        with pytest.raises(UsageError) as exc:
            paper.with_overrides({"model": model, f"parameters.{name}": value})
        assert str(exc.value) == (f"scenario paper (with overrides): [parameters] {name} = {value!r}: "
                                  f"must be {sign} 0 ({unit}); e.g. {name} = {default!r}")
    if entry["bound"] == "nonnegative":
        s = paper.with_overrides({"model": model, f"parameters.{name}": 0.0})
        assert s.parameter_dict()[name] == 0.0


def test_parameter_out_of_bound_in_a_file_is_refused(tmp_path):
    with pytest.raises(UsageError, match=re.escape("[parameters] d = 0: must be > 0 (m); e.g. d = 1.7")):
        load_scenario(write(tmp_path, "+", "[parameters]\nd = 0\n"))


def test_base_is_valid(tmp_path):
    s = load_scenario(write(tmp_path, "+", "\n"))
    assert s.parameters == tuple(parameter_defaults("nominal").values())
    assert s.noise.std == (0.0,) * len(SIGNALS) and s.monitor.name == "instantaneous"
    assert s.logging.interval == 0.01


CASES = [
    # unknown keys, with the closest valid key
    ("top-level", 'name = "t"', 'name = "t"\ndurations = 3', ["unknown key 'durations'", "'duration'"]),
    ("table-name", "[gains]", "[gain]", ["unknown key 'gain'", "did you mean 'gains'"]),
    ("gains-key", "k4 = 3.0", "k44 = 3.0", ["[gains] unknown key 'k44'", "'k4'"]),
    ("monitor-key", "+", "[monitor]\nlamda = 2.0\n", ["[monitor] unknown key 'lamda'", "'lambda'"]),
    ("reference-key", 'kind = "figure_eight"', 'kind = "figure_eight"\nradius = 3.0',
     ["[reference] unknown key 'radius'", "valid keys: kind, Ax, Ay, w"]),
    ("parameters-key", "+", "[parameters]\nc1 = 0.1\n", ["[parameters] unknown key 'c1'"]),
    ("noise-std-key", "+", "[noise]\nstd = {theta3 = 0.1}\n",
     ["[noise.std] unknown key 'theta3'", "'theta2'"]),
    ("failure-key", 'time = 5.0', 'tim = 5.0', ["[[failures]][1] unknown key 'tim'", "'time'"]),
    # missing
    ("missing-duration", "duration = 10.0\n", "", ["duration: missing; add duration = 500.0"]),
    ("missing-gains", "[gains]", "[other]", ["unknown key 'other'"]),
    ("missing-k2", "k2 = 2.0\n", "", ["[gains] k2: missing; add k2 = 2 under [gains]"]),
    ("missing-kind", 'kind = "figure_eight"', "Ax = 9.0", ["[reference] kind: missing"]),
    # wrong types (bool is not a number)
    ("type-duration", "duration = 10.0", 'duration = "10"', ["duration = '10': must be a number, not str"]),
    ("type-bool", "k1 = 1.0", "k1 = true", ["[gains] k1 = True: must be a number, not bool"]),
    ("type-seed", "+", "[noise]\nstd = 0.0\nseed = 1.5\n", ["[noise] seed = 1.5: must be an integer"]),
    ("type-allow", 'name = "t"', 'name = "t"\nallow_noncompensable = 1',
     ["allow_noncompensable = 1: must be true"]),
    ("type-name", 'name = "t"', "name = 3", ["name = 3: must be a string"]),
    # the name names the run folder: nothing that leaves runs/ or troubles a file system
    ("name-empty", 'name = "t"', 'name = ""', ["name = '': may hold only letters, digits"]),
    ("name-slash", 'name = "t"', 'name = "../up"', ["name = '../up'", 'e.g. name = "my-run"']),
    ("name-dots", 'name = "t"', 'name = "a..b"', ["name = 'a..b'", "no '..'"]),
    ("name-space", 'name = "t"', 'name = "my run"', ["name = 'my run'", "letters, digits and . _ - +"]),
    ("name-control", 'name = "t"', 'name = "a\\tb"', ["name = 'a\\tb'"]),
    ("name-too-long", 'name = "t"', f'name = "{"a" * 101}"', ["at most 100 characters"]),
    # a whole number of steps
    ("duration-below-dt", "duration = 10.0", "duration = 0.0005", ["duration = 0.0005: shorter than one step"]),
    ("duration-not-whole", "duration = 10.0", "duration = 10.0004",
     ["duration = 10.0004: not a whole number of steps dt = 0.001 s", "10 s or 10.001 s"]),
    ("type-table", "[gains]\nk1 = 1.0\nk2 = 2.0\nk3 = 0.5\nk4 = 3.0\n", "", ["[gains] missing"]),
    ("type-bank", 'bank = ["1111", "0111"]', 'bank = "1111"', ["bank = '1111': must be an array"]),
    ("nan", "k1 = 1.0", "k1 = nan", ["[gains] k1 = nan: must be finite"]),
    # bounds
    ("dt-zero", "dt = 0.001", "dt = 0.0", ["dt = 0.0: must be > 0"]),
    ("dt-negative", "dt = 0.001", "dt = -0.001", ["dt = -0.001: must be > 0"]),
    ("dt-above-T_min", "dt = 0.001", "dt = 0.02", ["dt = 0.02: larger than [switching] T_min = 0.01"]),
    ("duration-zero", "duration = 10.0", "duration = 0", ["duration = 0: must be > 0"]),
    ("gain-zero", "k3 = 0.5", "k3 = 0", ["[gains] k3 = 0: must be > 0"]),
    ("gain-negative", "k4 = 3.0", "k4 = -3.0", ["[gains] k4 = -3.0: must be > 0"]),
    ("gamma-zero", "gamma = 10.0", "gamma = 0.0", ["[switching] gamma = 0.0: must be > 0"]),
    ("T_min-zero", "T_min = 0.01", "T_min = 0.0",
     ["[switching] T_min = 0.0: must be > 0 (s); e.g. T_min = 0.01"]),
    ("noise-negative", "+", "[noise]\nstd = -0.1\n", ["[noise] std = -0.1: must be >= 0"]),
    ("noise-table-negative", "+", "[noise]\nstd = {x = 0.1, v2 = -1}\n",
     ["[noise.std] v2 = -1: must be >= 0"]),
    ("noise-no-std", "+", "[noise]\nseed = 3\n", ["[noise] std: missing"]),
    ("mass-zero", "+", "[parameters]\nm2 = 0.0\n", ["[parameters] m2 = 0.0: must be > 0"]),
    ("monitor-name", "+", '[monitor]\nname = "memroy"\n',
     ["[monitor] name = 'memroy': unknown monitor", "memory"]),
    ("monitor-c-zero", "+", "[monitor]\nc1 = 0\nc2 = 0.0\n", ["[monitor] c1 = 0.0, c2 = 0.0: both 0"]),
    ("monitor-c-negative", "+", "[monitor]\nc2 = -1.0\n", ["[monitor] c2 = -1.0: must be >= 0"]),
    ("monitor-lambda", "+", "[monitor]\nlambda = 0.0\n", ["[monitor] lambda = 0.0: must be > 0"]),
    ("monitor-hysteresis", "+", "[monitor]\nhysteresis_margin = -0.1\n",
     ["[monitor] hysteresis_margin = -0.1"]),
    ("logging-multiple", "+", "[logging]\ninterval = 0.0015\n",
     ["[logging] interval = 0.0015: not a multiple of dt = 0.001; e.g. interval = 0.002"]),
    ("logging-zero", "+", "[logging]\ninterval = 0.0\n", ["[logging] interval = 0.0: must be > 0"]),
    # the bank
    ("bank-rank1", 'bank = ["1111", "0111"]', 'bank = ["1111", "0011"]',
     ["bank[1] = '0011': not compensable: rank(B_bar sigma) = 1", "both Robot 1 wheels failed"]),
    ("bank-rank0", 'bank = ["1111", "0111"]', 'bank = ["0000"]',
     ["bank[0] = '0000'", "rank(B_bar sigma) = 0"]),
    ("bank-one-wheel", 'bank = ["1111", "0111"]', 'bank = ["1r,2r,2l"]',
     ["bank[0] = '1r,2r,2l'", "only τ1l works"]),
    ("bank-duplicate", 'bank = ["1111", "0111"]', 'bank = ["0111", "1r"]',
     ["bank[1] = '1r': duplicate of bank[0]"]),
    ("bank-empty", 'bank = ["1111", "0111"]', "bank = []", ["bank = []: must not be empty"]),
    ("bank-garbage", 'bank = ["1111", "0111"]', 'bank = ["1111", "abcd"]', ["bank[1] = 'abcd'", "4 digits"]),
    # Theorem 1's initial conditions (radians)
    ("theta1-theta2", "+", "[initial]\ntheta1 = 1.6\n", ["[initial] theta1 = 1.6, theta2 = 0.0", "pi/2"]),
    ("theta2-theta_d", "+", "[initial]\ntheta1 = 1.6\ntheta2 = 1.6\n",
     ["[initial] theta2 = 1.6: |theta2(0) - theta_d(0)|", "radians"]),
    ("theta2-degrees", "+", "[initial]\ntheta2 = 10\ntheta1 = 10\n",
     ["[initial] theta2 = 10.0", "10 deg = 0.174533"]),
    # the reference
    ("v_d-zero", 'kind = "figure_eight"', 'kind = "line"\nspeed = 0.0',
     ["[reference] kind = 'line' (speed = 0.0, heading = 0.0): v_d = 0", "(46) divides by v_d"]),
    ("reference-not-finite", 'kind = "figure_eight"', 'kind = "circle"\nradius = 0.0', ["not finite"]),
    ("reference-kind", 'kind = "figure_eight"', 'kind = "eight"',
     ["[reference] kind = 'eight': unknown reference", "figure_eight, circle, line"]),
    ("model", 'name = "t"', 'name = "t"\nmodel = "frictionless"', ["model = 'frictionless': unknown model",
                                                                  "did you mean 'friction'", "massive-link"]),
    # the true failures
    ("failure-noncompensable", 'pattern = "0111"', 'pattern = "0011"',
     ["[[failures]][1] pattern = '0011': not compensable", "allow_noncompensable = true"]),
    ("failure-not-increasing", "time = 5.0", "time = 0.0", ["[[failures]][1] time = 0.0: not after"]),
    ("failure-not-at-zero", "time = 0.0", "time = 1.0",
     ["[[failures]][0] time = 1.0: the first entry must be at 0"]),
    ("failure-negative", "time = 0.0", "time = -1.0", ["[[failures]][0] time = -1.0: must be >= 0"]),
    ("failure-pattern", 'pattern = "0111"', 'pattern = "0112"', ["[[failures]][1] pattern = '0112'"]),
    ("failures-missing", BASE[BASE.index("[[failures]]"):], "", ["failures: missing"]),
]


@pytest.mark.parametrize(("old", "new", "fragments"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_validation_errors(tmp_path, old, new, fragments):
    path = write(tmp_path, old, new)
    with pytest.raises(UsageError) as exc:
        load_scenario(path)
    message = str(exc.value)
    assert message.startswith(f"scenario {path}: ")
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message, message


def test_noncompensable_truth_allowed_on_request(tmp_path):
    path = tmp_path / "allow.toml"
    path.write_text(BASE.replace('pattern = "0111"', 'pattern = "0011"')
                    .replace('name = "t"', 'name = "t"\nallow_noncompensable = true'))
    s = load_scenario(path)
    assert s.allow_noncompensable and s.failures[1].pattern.label == "0011"
    assert bank_index_of_failures(s) == (1, 0)


def test_failure_beyond_horizon_is_allowed(tmp_path):
    s = load_scenario(write(tmp_path, "time = 5.0", "time = 50.0"))
    assert s.failures[1].time == 50.0
    assert true_pattern_at(s, np.linspace(0, 10, 11)).tolist() == [0] * 11


def test_noise_table_and_friction(tmp_path):
    path = write(tmp_path, 'name = "t"', 'name = "t"\nmodel = "friction"')
    extra = "\n[parameters]\nc1 = 0.5\n\n[noise]\nstd = {theta2 = 0.01}\nseed = 4\n"
    path.write_text(path.read_text() + extra)
    s = load_scenario(path)
    assert s.parameter_dict()["c1"] == 0.5 and s.parameter_dict()["c2"] == 0.0
    assert s.noise.std == tuple(0.01 if k == "theta2" else 0.0 for k in SIGNALS) and s.noise.seed == 4
    assert load_scenario_dict(s.to_dict(), "x") == s


def test_monitor_registry():
    assert set(MONITOR_NAMES) == {"instantaneous", "memory"}
    assert "(63)" in MONITOR_NAMES["instantaneous"]


def test_monitor_names_match_the_loop():
    monitors = pytest.importorskip("linkedftc.loop.monitors")
    assert set(MONITOR_NAMES) == set(monitors.MONITORS)


# ----------------------------------------------------------------------------- any chain


def test_noncompensable_reasons_come_from_the_redundancy_table():
    """Every pattern that a model's table marks 'never' is refused with that table's rank; one
    that it marks compensable is accepted, whatever wheels it lost (offset-hitch: 0011 works)."""
    for model in available_models():
        manifest, chain = read_manifest(model_folder(model)), model_chain(model)
        for row in manifest["redundancy"]:
            p = Pattern.from_label(row["sigma"], chain.wheels)
            entry = compensability(p, manifest)
            why = noncompensable_reason(p, entry, chain)
            assert why.startswith(f"rank(B_bar sigma) = {row['rank']} < {len(chain.eta)}"), (model, why)
            assert "\n" not in why and all(e in why for e in chain.eta) or not p.working
    nominal = read_manifest(model_folder("nominal"))
    p = Pattern.from_label("0011", WHEELS)
    assert "both Robot 1 wheels failed" in noncompensable_reason(p, compensability(p, nominal), model_chain("nominal"))
    hitch = read_manifest(model_folder("offset-hitch"))
    assert compensability(Pattern.from_label("0011", model_chain("offset-hitch").wheels), hitch)[1] != "never"


def test_a_model_without_a_tracking_law_is_refused(paper, monkeypatch):
    """No scenario of a model whose manifest lists no tracking law (none is shipped: every chain
    has one since issue 9): the reason, in one line, before any run."""
    import dataclasses

    import linkedftc.scenarios.scenario as scenario_module

    real = scenario_module.model_chain

    def without_laws(model):
        chain = real(model)
        return dataclasses.replace(chain, laws=()) if model == "chain-3" else chain

    monkeypatch.setattr(scenario_module, "model_chain", without_laws)
    with pytest.raises(UsageError) as exc:
        load_scenario("chain-3")
    msg = str(exc.value)
    assert "model = 'chain-3'" in msg and "no tracking law for this model" in msg and "\n" not in msg
    assert "models with a law: " in msg and "nominal" in msg


@pytest.mark.parametrize(("model", "key", "value"), [("friction-per-wheel", "c_1r", 0.1), ("massive-link", "m_L", 8.0)])
def test_every_parameter_of_a_model_can_be_set(paper, model, key, value):
    s = paper.with_overrides({f"parameters.{key}": value, "model": model})  # the model is applied first
    assert s.parameter_dict()[key] == value and s.model == model
    assert list(s.parameter_dict()) == list(load_model(model).parameters)
    assert load_scenario_dict(s.to_dict(), "x") == s


def test_a_negative_link_mass_is_refused(paper):
    with pytest.raises(UsageError, match=re.escape("[parameters] m_L = -5: must be >= 0 (kg)")):
        paper.with_overrides({"model": "massive-link", "parameters.m_L": -5})


def test_initial_and_noise_keys_are_the_models_signals(paper):
    """[initial] and [noise.std] take the measured signals of the scenario's model."""
    for model in WITH_LAW:
        s = paper.with_overrides({"model": model})
        assert s.initial.signals == model_chain(model).measured_signals == s.noise.signals
        assert s.initial.named() == paper.initial.named()


def test_lemma_1_is_checked_for_every_link():
    """A chain of three robots: the second link's jackknife at t = 0 is named too."""
    from linkedftc.scenarios.sections import Initial, check_initial
    from linkedftc.scenarios.tables import Table

    chain = model_chain("chain-3")
    start = dict.fromkeys(chain.measured_signals, 0.0)
    t = Table({}, "[initial]", "x.toml")
    check_initial(t, Initial(chain.measured_signals, tuple(start.values())), 0.0, chain)
    start[chain.heading(3)] = 1.6
    with pytest.raises(UsageError) as exc:
        check_initial(t, Initial(chain.measured_signals, tuple(start.values())), 0.0, chain)
    rear, front = chain.heading(3), chain.heading(2)
    assert f"|{front}(0) - {rear}(0)| = 1.6 >= pi/2" in str(exc.value)
