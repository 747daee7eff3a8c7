"""Issue 17, items 3 and 4: every value of a run with its source; a model changed by an override
starts from its own defaults, with a notice per table of what was dropped and what carried; the
overrides are applied before anything is checked (a model found only in LINKEDFTC_GENERATED);
failures after the end and options without effect are said, in stderr and in summary.json.

The user model ``hetero-2`` (robot 2 twice as heavy) is the nominal model's generated folder under
a new name with its manifest's defaults changed: the emitted functions take p as an input, so a
derivation of that description emits the same functions (``test_derived_hetero_model_runs``, slow,
derives it and checks this file by file).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from linkedftc.cli import main
from linkedftc.model.generated import CHECKOUT_FOLDER
from linkedftc.scenarios.provenance import parameter_record
from linkedftc.scenarios.scenario import load_scenario, shipped_scenarios

#: hetero-2's defaults that differ from the paper's: robot 2 twice as heavy.
HETERO = {"m2": 60.0, "Im2": 31.25}


def make_hetero(root: Path) -> Path:
    """``root/hetero-2``: the nominal model's generated files, robot 2's defaults doubled."""
    folder = root / "hetero-2"
    shutil.copytree(CHECKOUT_FOLDER, folder, ignore=lambda d, names: [
        n for n in names if Path(d) == CHECKOUT_FOLDER and (CHECKOUT_FOLDER / n / "manifest.json").is_file()])
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["model"] = "hetero-2"
    manifest["description"] = "The paper's chain with robot 2 twice as heavy (a user model)."
    for e in manifest["parameter_info"]:
        e["default"] = HETERO.get(e["name"], e["default"])
    (folder / "manifest.json").write_text(json.dumps(manifest, indent=2))
    return folder


@pytest.fixture
def only_hetero(tmp_path, monkeypatch) -> Path:
    """LINKEDFTC_GENERATED -> a folder that holds only hetero-2."""
    root = tmp_path / "gen"
    make_hetero(root)
    monkeypatch.setenv("LINKEDFTC_GENERATED", str(root))
    return root


def simulate(capsys, tmp_path, *args) -> tuple[int, str, Path]:
    """``linkedftc simulate ARGS --no-plots --quiet --out tmp/run`` in this process: (exit code, stderr, folder)."""
    out = tmp_path / "run"
    code = main(["simulate", *map(str, args), "--no-plots", "--quiet", "--out", str(out), "--force"])
    return code, capsys.readouterr().err, out


def summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


def test_failures_after_the_end_are_said(capsys, tmp_path):
    code, err, out = simulate(capsys, tmp_path, "paper", "--duration", 50)
    assert code == 0
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("linkedftc simulate: notice: 4 of 5 failures start at or after the end of the run")
    for i, (label, t) in enumerate([("0111", 100), ("0101", 200), ("0110", 300), ("1100", 400)], start=1):
        assert f"failures[{i}] ({label} at {t} s)" in line
    s = summary(out)
    assert s["notices"] == [line.removeprefix("linkedftc simulate: notice: ")]
    assert len(s["windows"]) == 1  # what was said is what the table shows
    html = (out / "report.html").read_text()
    assert "Notices" in html and "never happen" in html


def test_summary_records_every_value_with_its_source(capsys, tmp_path):
    code, err, out = simulate(capsys, tmp_path, "paper", "--duration", 1, "--seed", 7, "--set", "gains.k1=2")
    assert code == 0 and "notice" in err  # the failures after 1 s
    p = summary(out)["parameters"]
    assert p["parameters.m2"] == {"value": 30.0, "unit": "kg", "source": "scenario paper.toml"}
    assert p["duration"] == {"value": 1.0, "unit": "s", "source": "--duration"}
    assert p["noise.seed"]["source"] == "--seed" and p["noise.seed"]["value"] == 7
    assert p["gains.k1"] == {"value": 2.0, "unit": "", "source": "--set"}
    assert p["monitor.c1"]["source"] == "default"
    assert p["switching.gamma"] == {"value": 3.0, "unit": "1/s", "source": "scenario paper.toml"}
    # every value that enters the compiled step's parameter vector P is there
    sc = load_scenario("paper")
    for key in [f"parameters.{n}" for n in sc.parameter_dict()] + [
            "gains.k2", "gains.k3", "gains.k4", "switching.T_min", "dt", "monitor.c2", "monitor.lambda",
            "monitor.hysteresis_factor", "monitor.hysteresis_margin", "reference.Ax", "reference.Ay", "reference.w"]:
        assert key in p, key
    html = (out / "report.html").read_text()
    assert "Parameters and their sources" in html and "<code>parameters.m2</code>" in html


def test_plant_and_hardware_values_are_recorded():
    p = parameter_record(load_scenario("paper-hardware"))
    assert p["plant.m1"] == {"value": 33.0, "unit": "kg", "source": "scenario paper-hardware.toml"}
    assert p["plant.a1"]["source"] == "parameters.a1 (not in [plant])"
    assert p["limits.tau_max"] == {"value": 5.0, "unit": "N m", "source": "scenario paper-hardware.toml"}
    assert p["sampling.period"]["unit"] == "s" and p["slip.mu"]["value"] == 0.7
    assert p["noise.std"]["unit"] == ""  # one std for signals of different units
    assert p["initial.theta2"]["unit"] == "rad"


def test_values_written_out_by_an_override_keep_their_source():
    """One number for every signal, or the flat law's pole: setting one of them writes the others out."""
    sc = load_scenario("chain-3", {"gains.kappa0": 2.0, "noise.std.x": 0.0})
    p = parameter_record(sc)
    assert p["gains.kappa0"]["source"] == p["noise.std.x"]["source"] == "override"
    assert p["gains.kappa3"]["source"] == p["noise.std.omega1"]["source"] == "scenario chain-3.toml"
    assert p["noise.std.theta1"]["unit"] == "rad" and sc.notices == ()


def test_the_override_order_is_the_order_applied(capsys, tmp_path, only_hetero):
    """A folder with only the user model: the base's own model is never read."""
    code, err, out = simulate(capsys, tmp_path, "paper", "--set", "model=hetero-2", "--duration", 1)
    assert code == 0, err
    s = summary(out)
    assert s["scenario"]["model"] == "hetero-2"
    p = s["parameters"]
    assert p["parameters.m2"] == {"value": 60.0, "unit": "kg", "source": "model default"}
    assert p["parameters.Im2"]["value"] == 31.25 and p["model"]["source"] == "--set"
    notices = [n.removeprefix("linkedftc simulate: notice: ") for n in err.strip().splitlines()]
    assert notices == s["notices"]
    dropped = [n for n in notices if "[parameters]" in n]
    assert len(dropped) == 1
    assert dropped[0].startswith("model nominal -> hetero-2: [parameters] of scenario paper.toml for nominal do not "
                                 "carry: ")
    assert "m2 = 30 (now 60, model default)" in dropped[0] and "d = 1.7 (now 1.7, model default)" in dropped[0]
    carried = "\n".join(notices)
    assert "[gains] from scenario paper.toml still applies: gains.k1 = 1, gains.k2 = 2, gains.k3 = 0.5" in carried
    assert "[[failures]] from scenario paper.toml still applies" in carried


def test_a_new_models_parameter_given_by_set(capsys, tmp_path, only_hetero):
    code, err, out = simulate(capsys, tmp_path, "paper", "--set", "model=hetero-2", "--set", "parameters.m2=45",
                              "--duration", 1)
    assert code == 0, err
    assert summary(out)["parameters"]["parameters.m2"] == {"value": 45.0, "unit": "kg", "source": "--set"}
    assert "m2 = 30 (now 45, --set)" in err


def test_a_key_only_the_validated_scenario_lists_is_applied_to_it(monkeypatch):
    """A key of a table that the file leaves out and the raw file's keys do not list (as a table
    added later may be): applied after the check, to the scenario's full dict, with its source."""
    from linkedftc.scenarios import overrides

    monkeypatch.setattr(overrides, "FIXED_KEYS", tuple(k for k in overrides.FIXED_KEYS if k != "monitor.c1"))
    sc = load_scenario("paper", {"monitor.c1": 2.0, "monitor.name": "memory"}, source="--set")
    assert sc.monitor.c1 == 2.0 and sc.monitor.name == "memory"
    assert parameter_record(sc)["monitor.c1"]["source"] == "--set"


def test_the_base_model_missing_is_one_line(capsys, tmp_path, only_hetero):
    code, err, out = simulate(capsys, tmp_path, "paper", "--duration", 1)
    assert code == 2
    assert err.strip().splitlines() == ["linkedftc simulate: error: scenario paper.toml (with overrides): "
                                        "model = 'nominal': unknown model; available: hetero-2"]
    assert not out.exists()


def test_python_with_overrides_drops_the_old_models_values():
    sc = load_scenario("paper-hardware").with_overrides({"model": "friction", "parameters.c1": 0.2})
    assert sc.plant == () and sc.parameter_dict()["c1"] == 0.2
    assert any("[plant] of scenario paper-hardware.toml for nominal do not carry: m1 = 33" in n for n in sc.notices)
    # the same through load_scenario's overrides, applied before the check
    assert sc == load_scenario("paper-hardware", {"model": "friction", "parameters.c1": 0.2})
    # a model that is not changed keeps its values, with no notice
    same = load_scenario("paper-hardware").with_overrides({"model": "nominal"})
    assert same == load_scenario("paper-hardware") and same.notices == ()


def test_values_a_new_monitor_or_law_resets_are_said():
    (line,) = load_scenario("intermittent", {"monitor.name": "instantaneous"}).notices
    assert line.startswith("monitor.name 'memory' -> 'instantaneous': no longer applies: ")
    assert "monitor.hysteresis_factor = 0.25 (scenario intermittent.toml; now 0, default)" in line
    (line,) = load_scenario("paper", {"controller.kinematic": "flat"}).notices
    assert "gains.k3 = 0.5 (scenario paper.toml; not a key for controller.kinematic = 'flat')" in line
    assert load_scenario("paper", {"monitor.name": "memory"}).notices == ()  # it set nothing of [monitor] else


def test_shipped_scenarios_have_no_notice():
    assert {n: load_scenario(n).notices for n in shipped_scenarios()} == dict.fromkeys(shipped_scenarios(), ())


@pytest.mark.parametrize(("args", "said"), [
    (("paper", "--set", "monitor.c1=2"), "[monitor] c1 = 2 (--set): no effect on the instantaneous monitor"),
    (("paper-noise-free", "--seed", 3), "noise.seed = 3 (--seed): no effect, every noise std is 0"),
])
def test_an_option_without_effect_is_said(capsys, tmp_path, args, said):
    code, err, out = simulate(capsys, tmp_path, *args, "--duration", 1)
    assert code == 0
    mine = [n for n in summary(out)["notices"] if said in n]
    assert len(mine) == 1 and f"linkedftc simulate: notice: {mine[0]}" in err.splitlines()


@pytest.mark.parametrize(("args", "line"), [
    (("chain-3", "--set", "gains.k1=2"), "override 'gains.k1': unknown key"),
    (("paper", "--set", "parameters.m_L=3"), "override 'parameters.m_L': unknown key"),
])
def test_an_option_the_model_or_law_lacks_is_refused(capsys, tmp_path, args, line):
    code, err, out = simulate(capsys, tmp_path, *args, "--duration", 1)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and line in lines[0], err
    assert not out.exists()


@pytest.mark.slow
def test_derived_hetero_model_runs(tmp_path, capsys, monkeypatch):
    """Derive hetero-2 from its description: the same functions as the copy above, and the run
    uses its defaults."""
    from linkedftc.derivation.derive import derive
    from linkedftc.derivation.description.chain import ChainModel
    from linkedftc.derivation.description.model import PAPER_LINK, robot
    from linkedftc.derivation.emission.emit import emit_model

    model = ChainModel("hetero-2", "robot 2 twice as heavy", robots=(robot(1), robot(2, **{
        "m": HETERO["m2"], "Im": HETERO["Im2"]})), links=(PAPER_LINK,))
    root = tmp_path / "derived"
    emit_model(derive(model), root / "hetero-2")
    copy = make_hetero(tmp_path / "copied")
    derived_files = json.loads((root / "hetero-2" / "manifest.json").read_text())["files"]
    copied_files = json.loads((copy / "manifest.json").read_text())["files"]
    casadi = sorted(f for f in derived_files if f.endswith(".casadi"))
    assert casadi and {f: derived_files[f] for f in casadi} == {f: copied_files[f] for f in casadi}
    monkeypatch.setenv("LINKEDFTC_GENERATED", str(root))
    code, err, out = simulate(capsys, tmp_path, "paper", "--set", "model=hetero-2", "--duration", 1)
    assert code == 0, err
    assert summary(out)["parameters"]["parameters.m2"] == {"value": 60.0, "unit": "kg", "source": "model default"}


# ---------------------------------------------------------------------------- sweeps
def _sweep(**tables):
    from linkedftc.batch.spec import sweep_from_dict

    return sweep_from_dict({"base": "paper-noise-free", **tables}, "study.toml")


def test_sweep_points_that_give_the_same_run_are_said():
    # friction's c1 is 0 in the base: scaling it changes nothing, the three points are one run
    spec = _sweep(set={"model": "friction", "duration": 400.5},
                  grid={"fric": {"fields": ["parameters.c1"], "scale": [0.5, 1.0, 2.0]}})
    same = [n for n in spec.notices if "give the same run" in n]
    assert same == ["sweep study.toml: point 0 (fric = 0.5), point 1 (fric = 1.0), point 2 (fric = 2.0) give the "
                    "same run (their values differ only where they have no effect); each still runs, and their "
                    "rows agree"]
    # the change of model is said once for every point
    dropped = [n for n in spec.run_notices if "[parameters]" in n]
    assert dropped == ["sweep study.toml: model nominal -> friction: [parameters] of scenario paper-noise-free.toml "
                       "for nominal do not carry: " + ", ".join(
                           f"{k} = {v:g} (now {v:g}, model default)" for k, v in load_scenario("paper").parameter_dict()
                           .items())]
    assert spec.point_scenarios[0].sources and dict(spec.point_scenarios[0].sources)["parameters.c1"] == \
        "sweep study.toml axis fric"


def test_sweep_points_whose_failures_never_happen_are_said():
    spec = _sweep(grid={"duration": [50.0, 350.0, 500.0]})
    late = [n for n in spec.run_notices if "never happen" in n]
    assert len(late) == 2
    assert late[0].startswith("sweep study.toml: point 0 (duration = 50.0): 4 of 5 failures start at or after")
    assert late[1].startswith("sweep study.toml: point 1 (duration = 350.0): 1 of 5 failures start at or after")


def test_sweep_with_a_user_model_only(only_hetero):
    spec = _sweep(set={"model": "hetero-2", "duration": 1.0}, grid={"parameters.m1": [30.0, 40.0]})
    sc = spec.point_scenarios[1]
    assert sc.parameter_dict()["m2"] == 60.0 and sc.parameter_dict()["m1"] == 40.0
    assert dict(sc.sources)["parameters.m1"] == "sweep study.toml axis parameters.m1"
    assert any("model nominal -> hetero-2: [parameters]" in n for n in spec.run_notices)


def test_sweep_says_what_its_runs_do_not_do_after_they_finish(tmp_path, capsys):
    spec = tmp_path / "short.toml"
    spec.write_text('base = "paper"\n[set]\nduration = 2.0\n[grid]\n"gains.k1" = [1.0, 2.0]\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet", "--no-plots"]) == 0
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == ["linkedftc sweep: notice: sweep short.toml: 4 of 5 failures start at or after the end of the run "
                     "(duration = 2 s) and never happen: failures[1] (0111 at 100 s), failures[2] (0101 at 200 s), "
                     "failures[3] (0110 at 300 s), failures[4] (1100 at 400 s); set duration > 400 s (e.g. 400.001) "
                     "to include them"]
    meta = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert meta["notices"] == [lines[0].removeprefix("linkedftc sweep: notice: ")]
    p = meta["parameters"]
    assert p["gains.k1"] == {"value": "varied (runs.csv)", "unit": "", "source": "sweep short.toml axis gains.k1"}
    assert p["duration"] == {"value": 2.0, "unit": "s", "source": "sweep short.toml [set]"}
    assert p["parameters.m2"]["source"] == "scenario paper.toml"
