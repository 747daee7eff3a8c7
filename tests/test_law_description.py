"""Laws and monitors describe themselves (issue 18, item 2): the runtime reads each law's gains,
defaults, shorthands and conditions from the manifest and holds no law name; the monitors are one
registry.  The flat law's second shorthand, ``poles``, was added in derivation/ alone."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import linkedftc
from linkedftc.cli import main
from linkedftc.errors import UsageError
from linkedftc.loop.monitors import DEFAULT_MONITOR, MONITORS
from linkedftc.model.generated import available_models, model_chain
from linkedftc.model.law_gains import shorthand_gains
from linkedftc.model.laws import CONDITION_KINDS
from linkedftc.scenarios.scenario import load_scenario

SRC = Path(linkedftc.__file__).parent
SHORT = {"duration": 4.0}  # s: long enough for the law to act, short enough for the default run


def _laws():
    return [(m, law) for m in available_models() for law in model_chain(m).laws]


def test_every_law_describes_its_gains_shorthands_and_conditions_in_the_manifest():
    assert _laws()
    for model, law in _laws():
        assert [g.name for g in law.gain_info] == list(law.gains), (model, law.name)
        assert all(c.kind in CONDITION_KINDS and set(c.gains) <= set(law.gains) for c in law.conditions)
        assert all(s.role in law.functions for s in law.shorthands)
        assert dict(law.defaults) and set(dict(law.defaults)) <= {*law.gains, *law.shorthand_names}
        assert law.cross_term == ("T_alpha" in law.functions and "f_eta" in law.functions)
        assert law.error_cite and law.applies


@pytest.mark.parametrize("scenario", ["paper-noise-free", "offset-hitch-noise-free", "chain-3-noise-free"])
def test_switching_to_each_law_starts_from_its_own_described_defaults(scenario):
    base = load_scenario(scenario).with_overrides({"gains.k4": 4.0})
    for law in model_chain(base.model).laws:
        sc = base.with_overrides({"controller.kinematic": law.name})
        assert sc.law == law.name and sc.gains.k4 == 4.0
        assert {k: v for k, v in sc.gains.as_dict().items() if k != "k4"} == dict(law.defaults)


def test_the_runtime_names_no_law():
    """No law name is a string constant of the runtime's code (``paper`` only as the name of a
    shipped scenario, where ``diagnose`` picks one)."""
    names = {law.name for _, law in _laws()}
    found = []
    for path in sorted(SRC.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and node.value in names:
                found.append((path.relative_to(SRC).as_posix(), node.value))
    assert set(found) <= {("commands/diagnose.py", "paper")}, found
    assert not any("is_paper" in p.read_text() for p in SRC.rglob("*.py"))


def test_poles_put_the_roots_of_the_error_dynamics_where_asked():
    for model in ("single", "nominal", "chain-3"):
        law = model_chain(model).law("flat")
        poles = [0.5 + 0.75 * i for i in range(len(law.gains))]
        k = shorthand_gains(model, law, "poles", poles)
        assert np.allclose(np.poly([-p for p in poles])[::-1][:-1], k, rtol=1e-12)  # prod (s + p_i)
        same = [1.3] * len(law.gains)
        assert shorthand_gains(model, law, "poles", same) == pytest.approx(shorthand_gains(model, law, "pole", 1.3))


def test_a_scenario_run_with_poles_is_the_run_with_the_gains_they_stand_for():
    sc = load_scenario("single-noise-free").with_overrides(SHORT)
    with_poles = sc.with_overrides({"gains.poles": [1.0, 3.0]})  # (s + 1)(s + 3) = s^2 + 4 s + 3
    assert with_poles.gains.values == (3.0, 4.0, 3.0) and with_poles.gains.poles == (1.0, 3.0)
    assert with_poles.to_dict()["gains"] == {"poles": [1.0, 3.0], "k4": 3.0}
    explicit = sc.with_overrides({"gains.kappa0": 3.0, "gains.kappa1": 4.0})
    a, b = linkedftc.simulate(with_poles), linkedftc.simulate(explicit)
    assert np.array_equal(a.logs, b.logs)
    default = linkedftc.simulate(sc)  # pole = 1: (s + 1)^2, a slower error
    err = lambda r: np.hypot(r.column("x") - r.column("x_d"), r.column("y") - r.column("y_d"))  # noqa: E731
    assert err(a)[-1] < err(default)[-1] < err(default)[0]


def test_a_shorthand_and_gains_replace_each_other_and_a_bad_one_is_refused_in_one_line(capsys):
    sc = load_scenario("chain-3-noise-free")
    assert sc.with_overrides({"gains.poles": [1, 2, 3, 4]}).to_dict()["gains"] == {"poles": [1, 2, 3, 4], "k4": 3.0}
    assert sc.with_overrides({"gains.poles": [1, 2, 3, 4], "gains.kappa0": 5.0}).gains.values == (5.0, 50, 35, 10, 3.0)
    data = sc.to_dict()
    data["gains"] = {"pole": 1.0, "poles": [1, 2, 3, 4], "k4": 3.0}
    with pytest.raises(UsageError, match="give either pole or kappa0 .. kappa3, not both \\(poles given too\\)"):
        linkedftc.scenarios.scenario.load_scenario_dict(data, "test")
    for bad in ([1, 2], [1, 2, 3, -4], "fast"):
        with pytest.raises(UsageError, match=r"\[gains\] poles = .*: must be an array of 4 numbers > 0 \(1/s\)"):
            sc.with_overrides({"gains.poles": bad})
    assert main(["simulate", "chain-3-noise-free", "--set", "gains.poles=[1, 2]", "--no-plots"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "e.g. poles = [1, 2, 3, 4]" in err[0], err


def test_the_monitors_are_one_registry_with_one_default():
    assert DEFAULT_MONITOR in MONITORS and load_scenario("paper").monitor.name == DEFAULT_MONITOR
    for m in MONITORS.values():
        assert set(m.uses) <= {"c1", "c2", "lambda"} and set(m.defaults) >= {"c1", "c2", "lambda"}
        assert (m.n_states > 0) == (m.rate is not None) == (m.start is not None)
    sc = load_scenario("paper", {"monitor.lambda": 2.0}, source="--set")
    unused = [line for line in linkedftc.scenarios.provenance.scenario_notices(sc) if line.startswith("[monitor]")]
    users = [m.name for m in MONITORS.values() if "lambda" in m.uses]
    assert unused and all(f'monitor.name = "{u}"' in unused[0] for u in users)


def test_every_law_module_has_the_whole_interface():
    """Each module of LAW_MODULES defines every name of LAW_INTERFACE (skipped_laws calls ``skipped`` on each)."""
    from linkedftc.derivation.description import model as mdl
    from linkedftc.derivation.laws.tracking_laws import LAW_INTERFACE, LAW_MODULES, skipped_laws

    for m in LAW_MODULES:
        assert [n for n in LAW_INTERFACE if not hasattr(m, n)] == [], m.__name__
    assert skipped_laws(mdl.MODELS["nominal"]) == []
    assert [s["name"] for s in skipped_laws(mdl.uniform_chain(5))] == ["flat"]
