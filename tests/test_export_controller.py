"""The controller as embeddable C (issue 20): `linkedftc export controller`.

The exported library is built with its own Makefile under the strict flags, with gcc and clang,
linked into a software-in-the-loop program against the exported plant, and its torques and
trajectory compared with `linkedftc simulate` of the same scenario: they must be identical (the
same operations on the same doubles; docs/choices.md, "The controller as embeddable C").
Fast tests shorten the schedule of failures (every window within 8 s); the slow ones run the
whole 500 s of paper-hardware and paper.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from linkedftc.export import sil
from linkedftc.export.codegen import rule_problems
from linkedftc.export.controller_c import FILES, controller_files
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.scenario import load_scenario

#: paper-hardware's five windows, each 1.6 s, so that a short run switches through all of them.
SHORT = {"duration": 8.0, **{f"failures[{i}].time": 1.6 * i for i in range(1, 5)}}


def short(name: str, **extra):
    return load_scenario(name).with_overrides({**SHORT, **extra})


def sil_against_simulate(sc, folder, cc="gcc", twin=None, cflags="-O2"):
    program = sil.build(sc, folder, cc, cflags)
    return sil.compare(sil.run(sc, program), simulate(twin or sc, progress=False))


@pytest.fixture(scope="module")
def hardware_files():
    return controller_files(short("paper-hardware"))


@pytest.fixture(scope="module")
def hardware_build(tmp_path_factory):
    """The short paper-hardware exported and built with gcc (its Makefile, -O2), with its SIL program."""
    sc, folder = short("paper-hardware"), tmp_path_factory.mktemp("paper-hardware")
    return sc, sil.build(sc, folder, "gcc")


def test_the_generated_c_keeps_the_embedded_rules(hardware_files):
    for name in ("linkedftc_controller.h", "linkedftc_controller.c", "lfc_casadi.c"):
        assert rule_problems(hardware_files[name]) == [], name
    includes = set(re.findall(r"#include\s*[<\"]([^>\"]+)", hardware_files["lfc_casadi.c"]
                              + hardware_files["linkedftc_controller.c"]))
    assert includes == {"math.h", "linkedftc_controller.h"}


@pytest.mark.skipif(shutil.which("objdump") is None, reason="objdump (binutils) is not installed")
def test_the_built_library_has_no_writable_data(hardware_build):
    """No mutable globals, as the linker sees them: the objects have no .data or .bss at all."""
    folder = hardware_build[1].parent
    text = subprocess.run(["objdump", "-h", "linkedftc_controller.o", "lfc_casadi.o"], cwd=folder,
                          capture_output=True, text=True, check=True).stdout
    sections = dict(re.findall(r"^\s*\d+\s+(\.\S+)\s+([0-9a-f]+)", text, re.M))
    assert int(sections.get(".data", "0"), 16) == 0 and int(sections.get(".bss", "0"), 16) == 0, sections
    symbols = subprocess.run(["nm", "liblinkedftc_controller.a"], cwd=folder, capture_output=True, text=True,
                             check=True).stdout
    undefined = {line.split()[-1] for line in symbols.splitlines() if line.strip().startswith("U ")}
    undefined -= {line.split()[-1] for line in symbols.splitlines() if " T " in line}  # its own functions
    assert "malloc" not in undefined and "free" not in undefined
    assert undefined <= {"sin", "cos", "exp", "expm1", "sqrt", "atan2", "fabs", "fmax", "fmin", "tan", "atan",
                         "pow", "log", "sincos", "floor"}, undefined  # libm only


def test_the_rule_check_finds_what_is_forbidden():
    assert rule_problems("static double last = 0;\n")[0].startswith("a mutable global")
    assert rule_problems("  w = malloc(8);\n")[0].startswith("dynamic memory")
    assert rule_problems("#include <stdio.h>\n")[0].startswith("a header other")
    assert rule_problems("static const casadi_int casadi_s0[3] = {1, 1, 1};\n") == []


def test_the_header_names_every_signal_from_the_manifest(hardware_files):
    head = hardware_files["linkedftc_controller.h"]
    signals = json.loads(hardware_files["signals.json"])
    assert [s["name"] for s in signals["measurement"]] == ["x", "y", "theta2", "theta1", "v2", "omega1"]
    for s in signals["measurement"]:
        assert f"#define LFC_Y_{s['name']}" in head and f"{s['name']} [{s['unit']}]" in head
    for s in signals["torques"]:
        assert f"#define LFC_U_{s['name']}" in head and "[N m]" in head
    for p in signals["parameters"]:
        group, name = p["name"].split(".")
        assert f"double {name};" in head
    assert "sigma(4) = 0110" in head and "1 sample of measurement" in head


def test_paper_hardware_in_the_loop_is_identical_to_simulate(hardware_build):
    """Sampled, delayed, limited, with plant mismatch and a partial fault: every logged column
    (pose, headings, eta, applied torques, active law, eta_c, costs, allocation) bit for bit."""
    sc, program = hardware_build
    cmp = sil.compare(sil.run(sc, program), simulate(sc, progress=False))
    assert cmp.rows == 800
    assert cmp.max_abs == dict.fromkeys(cmp.max_abs, 0.0), cmp.max_abs
    assert set(cmp.max_abs) >= {"x", "theta1", "tau_2l", "active_law", "J_5", "n_saturated"}


@pytest.mark.skipif(shutil.which("clang") is None, reason="clang is not installed (apt-get install clang)")
def test_clang_builds_it_with_the_strict_flags_and_gets_the_same(tmp_path):
    sc = short("paper-hardware", duration=2.0)
    cmp = sil_against_simulate(sc, tmp_path, cc="clang", cflags="-O1")
    assert cmp.max_abs == dict.fromkeys(cmp.max_abs, 0.0), cmp.max_abs


def test_the_example_program_filters_measurements(hardware_build):
    sc, program = hardware_build
    tmp_path = program.parent
    y0 = " ".join(map(repr, sc.initial.values))
    out = subprocess.run([str(tmp_path / "example")], input=f"0 {y0}\n0.01 {y0}\n", capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    rows = [line.split() for line in out.stdout.splitlines()]
    assert len(rows) == 2 and all(len(r) == 1 + 4 + 1 for r in rows)
    assert rows[0][-1] == "1" and all(abs(float(v)) <= 5.0 for v in rows[0][1:5])  # tau_max = 5 N m
    bad = subprocess.run([str(tmp_path / "example")], input="0 1 2\n", capture_output=True, text=True)
    assert bad.returncode == 2 and "needs t and 6 measured values" in bad.stderr


def test_an_out_of_bound_parameter_is_refused_by_init(hardware_build):
    tmp_path = hardware_build[1].parent
    (tmp_path / "bad.c").write_text(
        '#include <stdio.h>\n#include "linkedftc_controller.h"\n'
        "int main(void) { static lfc_state s; lfc_params p; int bad;\n"
        "  lfc_default_params(&p); p.switching.gamma = -1; bad = lfc_init(&s, &p);\n"
        '  printf("%d %s %s\\n", bad, lfc_parameter_name(bad - 1), lfc_parameter_bound(bad - 1)); return 0; }\n')
    subprocess.run(["gcc", *sil.STRICT, "bad.c", "liblinkedftc_controller.a", "-lm", "-o", "bad"], cwd=tmp_path,
                   check=True)
    out = subprocess.run([str(tmp_path / "bad")], capture_output=True, text=True, check=True).stdout.split()
    assert out[1:] == ["switching.gamma", ">", "0"] and int(out[0]) > 0


def test_the_continuous_paper_is_exported_as_its_digital_twin(tmp_path):
    """paper has no [sampling]: its export is the digital controller at T_s = dt, identical to
    `simulate paper --set sampling.period=dt`."""
    sc = short("paper", duration=3.0)
    cmp = sil_against_simulate(sc, tmp_path, twin=sc.with_overrides({"sampling.period": sc.dt}), cflags="-O0")
    assert cmp.max_abs == dict.fromkeys(cmp.max_abs, 0.0), cmp.max_abs
    assert "exported as digital with T_s = dt" in controller_files(sc)["linkedftc_controller.h"]


def test_the_command_writes_the_folder_and_refuses_to_overwrite(tmp_path):
    out = tmp_path / "ctl"
    cmd = [sys.executable, "-m", "linkedftc", "export", "controller", "paper", "--out", str(out),
           "--set", "duration=1"]
    first = subprocess.run(cmd, capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    assert {p.name for p in out.iterdir()} >= set(FILES)
    assert "continuous controller, exported as digital" in first.stderr
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 2 and "exists" in again.stderr and "Traceback" not in again.stderr
    assert subprocess.run([*cmd, "--force"], capture_output=True, text=True).returncode == 0


def test_every_reference_has_the_c_form_of_its_derived_constants():
    """A new reference kind must say, in C, how its derived constants are computed, or its
    scenarios are refused by the export (with that reason)."""
    from linkedftc.export.parameters import REFERENCE_DERIVED_C
    from linkedftc.loop.reference import REFERENCES

    assert set(REFERENCE_DERIVED_C) == set(REFERENCES)
    for kind, ref in REFERENCES.items():
        assert len(REFERENCE_DERIVED_C[kind]) == len(ref.derived(ref.defaults)), kind


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed")
def test_cmake_builds_the_same_library(tmp_path):
    from linkedftc.export.controller_c import write_controller

    write_controller(short("paper-hardware"), tmp_path)
    subprocess.run(["cmake", "-S", ".", "-B", "build"], cwd=tmp_path, check=True, capture_output=True)
    subprocess.run(["cmake", "--build", "build"], cwd=tmp_path, check=True, capture_output=True)
    assert (tmp_path / "build" / "liblinkedftc_controller.a").is_file() and (tmp_path / "build" / "example").is_file()


def test_what_the_export_cannot_represent_is_refused_with_its_reason(monkeypatch, capsys):
    from linkedftc.cli import main
    from linkedftc.export import parameters
    from linkedftc.export.controller import export_problem

    assert export_problem(load_scenario("paper")) is None
    monkeypatch.delitem(parameters.REFERENCE_DERIVED_C, "figure_eight")  # a kind without its C form
    assert main(["export", "controller", "paper", "--out", "never-written"]) == 2
    err = capsys.readouterr().err
    assert "scenario 'paper' cannot be exported: reference 'figure_eight' has no C form" in err
    assert "Traceback" not in err


@pytest.mark.slow
@pytest.mark.parametrize("name, model", [("paper", "massive-link"), ("paper", "friction-per-wheel"),
                                         ("circle-limits", None), ("offset-hitch", None), ("single", None),
                                         ("chain-4", None), ("intermittent", None)])
def test_every_model_with_a_law_exports_and_matches(tmp_path, name, model):
    sc = load_scenario(name).with_overrides({"duration": 5.0, **({"model": model} if model else {})})
    twin = sc if sc.sampling else sc.with_overrides({"sampling.period": sc.dt})
    cmp = sil_against_simulate(sc, tmp_path, twin=twin, cflags="-O1")
    assert cmp.max_abs == dict.fromkeys(cmp.max_abs, 0.0), cmp.max_abs


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper-hardware", "paper"])
def test_the_whole_run_in_the_loop_is_identical(tmp_path, name):
    sc = load_scenario(name)
    twin = sc if sc.sampling else sc.with_overrides({"sampling.period": sc.dt})
    cmp = sil_against_simulate(sc, tmp_path, twin=twin)
    assert cmp.rows == 50_000
    assert cmp.max_abs == dict.fromkeys(cmp.max_abs, 0.0), cmp.max_abs
    assert np.isfinite(list(cmp.max_abs.values())).all()
