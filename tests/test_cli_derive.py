"""``linkedftc derive`` as a user runs it: exit codes, one-line errors, what it writes.

Each generating subprocess takes ~7 s per model, so only the friction model is generated,
three times in all: one write (module fixture), then a fresh --check and a --check of an
edited copy, side by side.  Every call passes --out, so the checkout's generated/ is never touched.
The refusals before any derivation run in-process (``main_here``: the same lines and exit codes
without ~2.5 s of imports each); the first usage error and every generating call stay processes.
The write and the checks run under different PYTHONHASHSEEDs: the output must not depend
on hash order.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from linkedftc.derivation.description.model import MODELS

ROOT = Path(__file__).resolve().parents[1]


def start(*args: str, seed: str = "0") -> subprocess.Popen:
    env = {**os.environ, "PYTHONHASHSEED": seed}
    env.pop("LINKEDFTC_GENERATED", None)
    return subprocess.Popen(
        [sys.executable, "-m", "linkedftc", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, cwd=ROOT, env=env,
    )


def finish(proc: subprocess.Popen) -> subprocess.CompletedProcess:
    try:
        out, err = proc.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def linkedftc(*args: str, seed: str = "0") -> subprocess.CompletedProcess:
    return finish(start(*args, seed=seed))


def assert_clean_error(res: subprocess.CompletedProcess, code: int, prefix: str) -> str:
    """Exit ``code``; stderr ends in one ``prefix: error: ...`` line and holds no traceback."""
    assert res.returncode == code, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr and "Traceback" not in res.stdout
    lines = res.stderr.strip().splitlines()
    assert lines, "an error message on stderr"
    assert lines[-1].startswith(f"{prefix}: error: "), res.stderr
    return lines[-1]


def files_under(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# --- usage errors (no generation) ---------------------------------------------------------
def test_no_subcommand_is_a_usage_error():
    line = assert_clean_error(linkedftc(), 2, "linkedftc")
    assert "COMMAND" in line


@pytest.mark.parametrize("args", [["--bogus"], ["derive", "--bogus"], ["frobnicate"]])
def test_unknown_option_or_command_is_a_usage_error(args, main_here):
    assert_clean_error(main_here(*args), 2, "linkedftc")


def test_unknown_model_lists_the_models(tmp_path, main_here):
    out = tmp_path / "out"
    res = main_here("derive", "--model", "nonexistent", "--out", str(out))
    line = assert_clean_error(res, 2, "linkedftc derive")
    assert res.stderr.strip() == line, "exactly one line"
    assert "nonexistent" in line and "nominal" in line and "friction" in line
    assert not out.exists()


def test_out_that_is_a_file_is_refused(tmp_path, main_here):
    target = tmp_path.resolve() / "a_file"
    target.write_text("keep me\n")
    for extra in ([], ["--force"]):
        res = main_here("derive", "--model", "friction", "--out", str(target), *extra, cwd=ROOT)
        line = assert_clean_error(res, 2, "linkedftc derive")
        assert res.stderr.strip() == line and str(target) in line
    assert target.read_text() == "keep me\n"


# --- writing, refusing and checking -------------------------------------------------------
#: A hostile manifest in the output folder: it lists a file outside the folder and the user's notes.
HOSTILE = {"_generated": "by linkedftc derivation; do not edit", "files": {"../elsewhere.txt": "0" * 64,
                                                                           "notes.txt": "0" * 64}}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A folder with an unrelated file and a hostile manifest: first refused, then written with
    --force (friction only)."""
    out = tmp_path_factory.mktemp("derive-out").resolve()  # the CLI names resolved paths
    (out / "notes.txt").write_text("my notes\n")
    (out / "manifest.json").write_text(json.dumps(HOSTILE))
    (out.parent / "elsewhere.txt").write_text("precious\n")
    refused = linkedftc("derive", "--model", "friction", "--out", str(out))
    after_refusal = files_under(out)
    forced = linkedftc("derive", "--model", "friction", "--out", str(out), "--force", seed="1")
    return {"out": out, "refused": refused, "after_refusal": after_refusal, "forced": forced}


def test_foreign_folder_is_refused_and_untouched(written):
    res = written["refused"]
    line = assert_clean_error(res, 2, "linkedftc derive")
    assert res.stderr.strip() == line, "exactly one line"
    assert "--force" in line and "notes.txt" in line
    assert written["after_refusal"] == {"notes.txt": b"my notes\n", "manifest.json": json.dumps(HOSTILE).encode()}


def test_force_writes_friction_only(written):
    res, out = written["forced"], written["out"]
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    assert (out / "notes.txt").read_text() == "my notes\n"
    assert (out.parent / "elsewhere.txt").read_text() == "precious\n", "a manifest never sends derive outside"
    manifest = json.loads((out / "friction" / "manifest.json").read_text())
    assert manifest["model"] == "friction"
    assert manifest["parameters"] == [str(s) for s in MODELS["friction"].parameters]
    assert manifest["parameter_info"] == [p.info() for p in MODELS["friction"].declarations]
    # nothing for nominal: only the user's files and friction/ at the top, no temporary leftovers
    assert sorted(p.name for p in out.iterdir()) == ["friction", "manifest.json", "notes.txt"]
    assert not [p for p in out.parent.iterdir() if ".derive-" in p.name]
    listed = set(manifest["files"]) | {"manifest.json"}
    assert set(files_under(out / "friction")) == listed


@pytest.fixture(scope="module")
def checks(written, tmp_path_factory):
    """--check of the written folder and of an edited copy, run side by side (~7 s each)."""
    edited_out = tmp_path_factory.mktemp("derive-edited").resolve() / "out"
    shutil.copytree(written["out"], edited_out)
    edited = edited_out / "friction" / "c" / "eta_dot.c"
    edited.write_text(edited.read_text() + "/* hand edit */\n")
    before = files_under(edited_out)
    procs = [
        start("derive", "--check", "--out", str(written["out"]), "--model", "friction", seed="2"),
        start("derive", "--check", "--out", str(edited_out), "--model", "friction", seed="3"),
    ]
    fresh, stale = (finish(p) for p in procs)
    return {"fresh": fresh, "stale": stale, "edited": edited, "before": before, "edited_out": edited_out}


def test_check_passes_on_fresh_output(checks):
    res = checks["fresh"]
    assert res.returncode == 0, res.stderr
    assert "up to date" in res.stdout


def test_check_fails_naming_the_edited_file(checks):
    res = checks["stale"]
    assert res.returncode == 1, (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr
    problems = [line.strip() for line in res.stderr.splitlines() if line.startswith("  ")]
    assert problems == [f"differs: {checks['edited']}"], res.stderr
    assert f"linkedftc derive --out {checks['edited_out']}" in res.stderr, "the fix for that folder"
    assert files_under(checks["edited_out"]) == checks["before"], "--check writes nothing"
