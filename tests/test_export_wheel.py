"""Issue 20's "done when", from the installed wheel in an empty folder: `export controller
paper-hardware --check` builds the library with the strict flags (gcc, and clang where found)
and its software-in-the-loop run matches `simulate`; `export fmu` of both parts passes fmpy's
validation and the two FMUs reproduce the run (fmpy is the test environment's, not the wheel's).
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from wheel_env import installed_wheel

from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.scenario import load_scenario

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def we(tmp_path_factory):
    return installed_wheel(tmp_path_factory.getbasetemp() / "wheel-env")


def test_the_controller_from_the_wheel_builds_and_matches_simulate(we):
    folder = we.empty_folder("export-controller")
    res = we.run("export", "controller", "paper-hardware", "--out", "ctl", "--check", cwd=folder)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "gcc: built with -std=c99 -Wall -Wextra -Werror -pedantic" in res.stdout
    assert res.stdout.count("identical in every column") == res.stdout.count(": built with"), res.stdout
    assert (folder / "ctl" / "linkedftc_controller.h").is_file()


def test_the_fmus_from_the_wheel_validate_and_reproduce_the_run(we):
    from test_export_fmu import SHORT, cosimulate  # tests/ is on sys.path, as for wheel_env

    folder = we.empty_folder("export-fmu")
    overrides = [a for k, v in SHORT.items() for a in ("--set", f"{k}={v}")]
    for part in ("plant", "controller"):
        res = we.run("export", "fmu", "paper-hardware", "--part", part, "--out", f"{part}.fmu", *overrides,
                     cwd=folder)
        assert res.returncode == 0, res.stdout + res.stderr
        assert validate_fmu(str(folder / f"{part}.fmu")) == []
    sc = load_scenario("paper-hardware").with_overrides(SHORT)
    rows = cosimulate(sc, folder / "plant.fmu", folder / "controller.fmu")
    ref = simulate(sc, progress=False)
    worst = max(float(np.max(np.abs(v - ref.column(k)[:len(v)]))) for k, v in rows.items())
    assert worst <= 1e-9
