"""The run-folder reader (linkedftc.outputs.run_reader): a run read back from its files alone,
and one line naming the problem and the fix for a folder it cannot read."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from linkedftc.errors import UsageError
from linkedftc.outputs.metrics import law_segments
from linkedftc.outputs.run_folder import MARKER
from linkedftc.outputs.run_reader import RUN_FORMAT, RunRecord, read_run
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.scenario import load_scenario


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """20 s of paper-noise-free with a failure at 10 s, saved with its figures: (result, folder)."""
    sc = load_scenario("paper-noise-free").with_overrides({"duration": 20.0, "failures[1].time": 10.0})
    res = simulate(sc, progress=False)
    folder = tmp_path_factory.mktemp("reader") / "run"
    res.save(folder)
    return res, folder


@pytest.fixture
def copy(saved, tmp_path):
    """A copy of the saved run that a test may damage."""
    return Path(shutil.copytree(saved[1], tmp_path / "run"))


def test_a_run_reads_back_from_its_files(saved):
    res, folder = saved
    run = read_run(folder)
    assert isinstance(run, RunRecord) and run.path == folder and run.version == res.version
    assert run.summary["format"] == RUN_FORMAT and run.scenario == res.scenario.to_dict()
    names, data = res.table()
    assert list(run.columns) == names
    for i, n in enumerate(names):
        np.testing.assert_array_equal(run.columns[n], data[:, i], err_msg=n)
    assert run.column("active_law").dtype.kind == "i" and run.units["x"] == "m"
    np.testing.assert_array_equal(run.t, res.t)
    # every switch, exactly: the same law segments as the metrics of the run use
    np.testing.assert_array_equal(run.switch_time, res.events[:, 0] * res.scenario.dt)
    np.testing.assert_array_equal(run.law_segments(), law_segments(res.events, res.steps, res.scenario.dt))
    assert run.duration == pytest.approx(20.0)
    assert [p.name for p in run.figures] == sorted(p.name for p in folder.glob("fig*.png")) and len(run.figures) == 5
    assert [p.name for p in run.data_files] == ["trajectory.csv", "trajectory.npz", "summary.json"]
    assert run.animation is None
    assert run.load_scenario() == res.scenario


def test_without_the_npz_the_csv_is_read(saved, copy):
    res, _ = saved
    (copy / "trajectory.npz").unlink()
    run = read_run(copy)
    assert run.switch_time is None and run.units == {}
    names, data = res.table()
    assert list(run.columns) == names
    np.testing.assert_allclose(np.column_stack(list(run.columns.values())), data, rtol=1e-11, atol=1e-12)
    # the law in force as seen at the logging rate: each logged row lies in a segment of its active_law
    segs = run.law_segments()
    k = np.searchsorted(segs[:, 0], run.t, side="right") - 1
    np.testing.assert_array_equal(segs[k, 2], run.column("active_law"))
    assert segs[-1, 1] == pytest.approx(run.duration) and np.all(segs[1:, 0] == segs[:-1, 1])


def test_an_animation_is_found(copy):
    (copy / "animation.gif").write_bytes(b"GIF89a")
    assert read_run(copy).animation == copy / "animation.gif"
    (copy / "animation.mp4").write_bytes(b"\0")
    assert read_run(copy).animation == copy / "animation.mp4"


def _refused(path, *phrases) -> str:
    with pytest.raises(UsageError) as info:
        read_run(path)
    text = str(info.value)
    assert "\n" not in text and all(p in text for p in phrases), text
    return text


def test_what_is_not_a_run_is_refused(tmp_path, copy):
    _refused(tmp_path / "absent", "does not exist", "`linkedftc simulate`")
    (tmp_path / "file").write_text("x")
    _refused(tmp_path / "file", "is a file", "`linkedftc simulate`")
    (tmp_path / "empty").mkdir()
    _refused(tmp_path / "empty", f"no {MARKER} marker", "give a folder that `linkedftc simulate` wrote")
    (tmp_path / "sweep").mkdir()
    (tmp_path / "sweep" / "sweep.json").write_text("{}")
    _refused(tmp_path / "sweep", "a sweep folder: open its report.html")
    (copy / MARKER).write_text('{"tool": "someone else"}')
    _refused(copy, f"no {MARKER} marker")


def test_an_incomplete_or_damaged_run_is_refused(copy):
    (copy / "summary.json").write_text("{not json")
    _refused(copy, "summary.json is damaged or incomplete", "re-run `linkedftc simulate`")
    (copy / "summary.json").unlink()
    _refused(copy, "has no summary.json", "re-run `linkedftc simulate`")


def test_a_run_of_an_older_version_names_it(copy):
    summary = json.loads((copy / "summary.json").read_text())
    del summary["windows"], summary["format"]
    summary["versions"]["linkedftc"] = "0.0.9"
    (copy / "summary.json").write_text(json.dumps(summary))
    _refused(copy, "lacks 'windows'", "written by linkedftc 0.0.9", "re-run `linkedftc simulate` with this version")
    # a summary without "format" that has every key is read (runs from before the number)
    summary["windows"] = []
    (copy / "summary.json").write_text(json.dumps(summary))
    assert read_run(copy).version == "0.0.9"
    # a trajectory.npz without the switches (an older layout)
    with np.load(copy / "trajectory.npz") as z:
        arrays = {k: z[k] for k in z.files if k not in ("_switch_step", "_switch_law")}
    with open(copy / "trajectory.npz", "wb") as fh:
        np.savez(fh, **arrays)
    _refused(copy, "trajectory.npz lacks _switch_step, _switch_law", "written by linkedftc 0.0.9")
    (copy / "trajectory.npz").unlink()
    (copy / "trajectory.csv").unlink()
    _refused(copy, "neither trajectory.npz nor trajectory.csv")


def test_a_run_of_a_newer_version_asks_for_an_upgrade(copy):
    summary = json.loads((copy / "summary.json").read_text())
    summary["format"] = RUN_FORMAT + 1
    summary["versions"]["linkedftc"] = "9.0"
    (copy / "summary.json").write_text(json.dumps(summary))
    _refused(copy, f"format {RUN_FORMAT + 1}, written by linkedftc 9.0", "upgrade linkedftc")


@pytest.mark.parametrize("damage", ["cut", "flipped"])
def test_the_python_api_refuses_a_damaged_npz_in_one_line(copy, damage):
    """SimulationResult.load reads trajectory.npz as read_run does: a cut or changed file is one
    usage error naming it and the fix, not zipfile.BadZipFile."""
    from linkedftc.outputs.result import SimulationResult

    npz = copy / "trajectory.npz"
    data = npz.read_bytes()
    if damage == "cut":
        npz.write_bytes(data[: len(data) // 2])
    else:  # a byte inside the first member's data: its CRC no longer matches
        middle = len(data) // 4
        npz.write_bytes(data[:middle] + bytes([data[middle] ^ 0xFF]) + data[middle + 1:])
    with pytest.raises(UsageError) as err:
        SimulationResult.load(copy)
    text = str(err.value)
    assert "\n" not in text and str(npz) in text and "damaged or incomplete" in text, text
    assert "re-run `linkedftc simulate`" in text and "read_run" in text, text
