"""The wheel is the product: built from the working tree, installed in a fresh venv, run from an
empty folder (issue 7, item 1).

Slow tier: building and installing take ~40 s, the first compile of the closed loop in the
venv's own cache tens of seconds, and the derivation in the venv ~20 s.  See wheel_env.py
for how the venv is kept away from the checkout and offline after the first run.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from wheel_env import ROOT, installed_wheel

pytestmark = pytest.mark.slow

GENERATED = ROOT / "generated"
#: A tiny sweep on the paper scenario: 2 gain values x 2 noise seeds, 5 simulated seconds.
TINY_SPEC = """
base = "paper"
description = "test: tiny sweep from the wheel"
[set]
duration = 5.0
"failures[1].time" = 2.0
[grid]
"gains.k1" = [1.0, 2.0]
[monte_carlo]
seeds = 2
seed_start = 3
[analysis]
success_time = 2.0
"""


@pytest.fixture(scope="module")
def we(tmp_path_factory):
    return installed_wheel(tmp_path_factory.getbasetemp() / "wheel-env")


def one_error_line(res: subprocess.CompletedProcess, code: int, prefix: str) -> str:
    assert res.returncode == code, (res.returncode, res.stdout[-2000:], res.stderr[-2000:])
    assert "Traceback" not in res.stderr + res.stdout
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"linkedftc {prefix}: error: "), res.stderr
    return lines[0]


def tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# --- what the wheel holds ------------------------------------------------------------------
def test_wheel_holds_runtime_derivation_and_generated(we):
    names = set(zipfile.ZipFile(we.wheel).namelist())
    tops = {n.split("/")[0] for n in names}
    assert tops == {"linkedftc", f"{we.wheel.name.split('-py3')[0]}.dist-info"}, "no top-level derivation/"
    generated = {f"linkedftc/_generated/{rel}" for rel in tree(GENERATED)}
    assert generated <= names, sorted(generated - names)[:5]
    derivation = {f"linkedftc/derivation/{p.relative_to(ROOT / 'derivation').as_posix()}"
                  for p in (ROOT / "derivation").rglob("*.py") if "__pycache__" not in p.parts}
    assert derivation <= names, sorted(derivation - names)
    tracked = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "src/linkedftc"],
                             cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    runtime = {rel.removeprefix("src/") for rel in tracked if (ROOT / rel).is_file()}
    assert runtime <= names, f"files of src/linkedftc missing from the wheel: {sorted(runtime - names)}"


def test_sympy_is_only_an_extra(we):
    with zipfile.ZipFile(we.wheel) as z:
        meta = z.read(next(n for n in z.namelist() if n.endswith("dist-info/METADATA"))).decode()
    requires = [line for line in meta.splitlines() if line.startswith("Requires-Dist:")]
    sympy = [r for r in requires if "sympy" in r]
    assert sympy and all('extra == "derive"' in r for r in sympy), sympy
    assert any("dask" in r and 'extra == "dask"' in r for r in requires)


def test_venv_does_not_see_the_checkout(we):
    code = ("import sys, linkedftc, linkedftc.model.generated as g, importlib.util as u; "
            "print(linkedftc.__file__); print(g.generated_root()); print(g.running_from_checkout()); "
            f"print(u.find_spec('derivation')); print([p for p in sys.path if p.startswith({str(ROOT)!r})])")
    res = we.python(code, cwd=we.empty_folder("probe"))
    assert res.returncode == 0, res.stderr
    init, root, in_checkout, top_derivation, checkout_paths = res.stdout.splitlines()
    assert Path(init).is_relative_to(we.venv) and Path(root) == Path(init).parent / "_generated"
    assert (in_checkout, top_derivation, checkout_paths) == ("False", "None", "[]")


# --- the bare install (no extras): hints that do not assume a checkout --------------------
@pytest.mark.parametrize("command", ["verify", "derive"])
def test_bare_install_names_the_derive_extra(we, command):
    line = one_error_line(we.bare[command], 2, command)
    assert "pip install 'linkedftc[derive]'" in line and "sympy" in line
    assert "pip install -e" not in line


def test_bare_install_names_the_dask_extra(we):
    line = one_error_line(we.bare["sweep-dask"], 2, "sweep")
    assert "linkedftc[dask]" in line and "pip install -e" not in line, line


def test_bare_install_wrote_nothing(we):
    assert we.bare["leftovers"] == []


# --- the README's commands from an empty folder --------------------------------------------
def test_scenarios_and_models(we):
    here = we.empty_folder("list")
    res = we.run("scenarios", cwd=here)
    assert res.returncode == 0 and "paper" in res.stdout and "circle" in res.stdout, res.stderr
    res = we.run("models", "--json", cwd=here)
    assert res.returncode == 0, res.stderr
    items = {it["model"]: it for it in json.loads(res.stdout)}
    from linkedftc.derivation.description.model import MODELS
    from linkedftc.derivation.emission import emit

    assert sorted(items) == sorted(MODELS), "the wheel ships every model of the checkout"
    assert Path(items["nominal"]["folder"]).is_relative_to(we.venv)
    for name, it in items.items():
        assert [p["name"] for p in it["parameters"]] == [p.name for p in MODELS[name].declarations]
        assert it["functions"] == emit.function_names(name)
    assert "installed with linkedftc" in we.run("models", cwd=here).stdout
    assert sorted(p.name for p in here.iterdir()) == []


def test_simulate_paper_equals_the_checkout(we, tmp_path):
    here = we.empty_folder("simulate")
    res = we.run("simulate", "paper", "--duration", "5", "--out", "r", cwd=here)
    assert res.returncode == 0, res.stderr[-3000:]
    summary = json.loads((here / "r" / "summary.json").read_text())
    assert summary["status"]["text"] == "ok" and summary["status"]["code"] == 0
    assert len(list((here / "r").glob("fig*.png"))) == 5
    # The same run from the checkout: the wheel computes the same trajectory, to the last digit.
    ref = subprocess.run([sys.executable, "-m", "linkedftc", "simulate", "paper", "--duration", "5", "--out",
                          str(tmp_path / "ref"), "--no-plots", "--quiet"], capture_output=True, text=True,
                         timeout=300, cwd=tmp_path)
    assert ref.returncode == 0, ref.stderr
    assert (here / "r" / "trajectory.csv").read_bytes() == (tmp_path / "ref" / "trajectory.csv").read_bytes()


def test_small_sweep(we):
    here = we.empty_folder("sweep")
    (here / "tiny.toml").write_text(TINY_SPEC)
    res = we.run("sweep", "tiny.toml", "--out", "s", "--workers", "2", "--no-plots", cwd=here)
    assert res.returncode == 0, res.stderr[-3000:]
    with open(here / "s" / "runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and {r["status_text"] for r in rows} == {"ok"}, rows
    assert float(rows[0]["max_abs_error"]) > 0
    assert (here / "s" / "aggregate.csv").is_file()


# --- with the [derive] extra ---------------------------------------------------------------
@pytest.fixture(scope="module")
def derived(we):
    """verify, derive --out, derive --check and derive without --out, side by side (~20 s each)."""
    here = we.empty_folder("derive")
    procs = {
        "verify": ["verify"],
        "out": ["derive", "--out", "gen"],
        "check": ["derive", "--check"],
        "default": ["derive"],
    }
    started = {k: subprocess.Popen([str(we.bin / "linkedftc"), *a], cwd=here, env=we.env(), text=True,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE) for k, a in procs.items()}
    done = {}
    for k, p in started.items():
        try:
            out, err = p.communicate(timeout=1200)  # all models: make generate took 971 s, cores shared
        except subprocess.TimeoutExpired:
            p.kill()
            out, err = p.communicate()
        done[k] = subprocess.CompletedProcess(p.args, p.returncode, out, err)
    return here, done


def test_verify_in_the_wheel(derived):
    res = derived[1]["verify"]
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert "verified" in res.stdout and "failed" not in res.stdout.split("verified", 1)[0]


def test_derive_out_writes_what_the_checkout_has(derived):
    here, res = derived
    assert res["out"].returncode == 0, res["out"].stderr[-3000:]
    assert tree(here / "gen") == tree(GENERATED), "same files, byte for byte, as generated/"


def test_derive_check_of_the_installed_copy(derived):
    res = derived[1]["check"]
    assert res.returncode == 0, res.stderr[-3000:]
    assert "up to date" in res.stdout and "_generated" in res.stdout


def test_derive_refuses_to_rewrite_the_installed_copy(derived, we):
    line = one_error_line(derived[1]["default"], 2, "derive")
    assert "--out DIR" in line and "LINKEDFTC_GENERATED=DIR" in line and "installed" in line
    assert sorted(p.name for p in derived[0].iterdir()) == ["gen"]


def test_generated_override_reads_the_derived_folder(derived, we):
    here = derived[0]
    res = we.run("models", cwd=here, LINKEDFTC_GENERATED=str(here / "gen"))
    assert res.returncode == 0 and f"models in {here / 'gen'} ($LINKEDFTC_GENERATED)" in res.stdout, res.stderr


def test_damaged_installed_file_says_reinstall(we):
    """Last: damages the venv's copy for one command, then restores it."""
    path = next(we.venv.glob("lib/python*/site-packages/linkedftc/_generated/eta_dot.casadi"))
    data = path.read_bytes()
    try:
        path.write_bytes(data[:-10] + b"0123456789")
        res = we.run("simulate", "paper", "--duration", "1", "--out", "r", cwd=we.empty_folder("damaged"))
        line = one_error_line(res, 2, "simulate")
        assert str(path) in line and "pip install --force-reinstall linkedftc" in line
        assert "make generate" not in line
    finally:
        path.write_bytes(data)

