"""The typed data (issue 18, item 4): Scenario, SimulationResult and SweepResult are frozen
dataclasses with every field documented, and a result's files come from the writers of
outputs/writers/ (registry FORMATS), which the result's own thin calls reach.

The result here is built from a synthetic log (no compiled loop): the writers and the registry are
under test, not the simulation (tests/test_simulate.py and the anchors cover that).
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import json

import numpy as np
import pytest

from linkedftc.batch.sweep_result import SweepResult
from linkedftc.errors import LinkedFTCError
from linkedftc.outputs import writers
from linkedftc.outputs.result import SimulationResult
from linkedftc.outputs.writers import FORMATS, Format, save_run
from linkedftc.outputs.writers.csv_table import write_csv
from linkedftc.scenarios.loop_inputs import loop_structure
from linkedftc.scenarios.scenario import Scenario, load_scenario

TYPED = (Scenario, SimulationResult, SweepResult)


def _undocumented_fields(cls: type) -> list[str]:
    """Fields of ``cls`` with neither a ``#:`` comment above them nor a comment on their line."""
    lines, _ = inspect.getsourcelines(cls)
    node = ast.parse("".join(lines)).body[0]
    assert isinstance(node, ast.ClassDef)
    out = []
    for st in node.body:
        if isinstance(st, ast.AnnAssign) and isinstance(st.target, ast.Name):
            above, line = lines[st.lineno - 2].strip(), lines[st.lineno - 1]
            if not above.startswith("#:") and "#" not in line:
                out.append(st.target.id)
    return out


@pytest.mark.parametrize("cls", TYPED, ids=lambda c: c.__name__)
def test_the_typed_data_is_frozen_and_every_field_documented(cls):
    assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen
    assert cls.__doc__ and _undocumented_fields(cls) == []


@pytest.fixture(scope="module")
def res() -> SimulationResult:
    """A 1 s paper-noise-free result from a synthetic log: the reference itself, one switch."""
    sc = load_scenario("paper-noise-free", {"duration": 1.0})
    st = loop_structure(sc)
    t = np.arange(0.0, 1.0, sc.logging.interval)
    logs = np.zeros((len(t), len(st.log_names)))
    logs[:, st.log_names.index("t")] = t
    logs[:, st.log_names.index("active_law")] = np.where(t < 0.5, 1, 2)
    return SimulationResult.from_run(scenario=sc, structure=st, logs=logs, events=np.array([[500, 1]]),
                                     steps=1000, loop_time=0.5, backend="synthetic", version="test")


def test_a_result_cannot_be_changed_in_place_only_copied(res):
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.steps = 3  # type: ignore[misc]
    copy = dataclasses.replace(res, status=3, status_text="diverged")
    assert (copy.status, res.status) == (3, 0) and copy.logs is res.logs
    assert res.windows and res.verdict  # from_run added the metrics and the verdict


def test_the_registry_writes_every_format_in_order(res, tmp_path):
    assert list(FORMATS)[-1] == "report"  # last: it reads the files before it
    assert all(callable(f.write) for f in FORMATS.values())
    files = save_run(res, tmp_path / "run", plots=False, mat=True)
    assert [f.name for f in files] == ["trajectory.csv", "trajectory.npz", "summary.json", "trajectory.mat",
                                       "report.html"]
    assert all(f.is_file() for f in files)
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["backend"] == "synthetic"
    back = SimulationResult.load(tmp_path / "run")
    assert np.array_equal(back.logs, res.logs) and np.array_equal(back.events, res.events)


def test_the_results_thin_calls_write_what_the_writers_write(res, tmp_path):
    a, b = res.to_csv(tmp_path / "a.csv"), write_csv(res, tmp_path / "b.csv")
    assert a.read_bytes() == b.read_bytes()
    assert json.dumps(res.summary(), default=str) == json.dumps(writers.summary_json.summary(res), default=str)
    one = res.save(tmp_path / "one", plots=False)
    two = save_run(res, tmp_path / "two", plots=False)
    for x, y in zip(one, two, strict=True):
        if x.name != "report.html":  # the report carries the time it was written
            assert x.read_bytes() == y.read_bytes(), x.name


def test_a_new_format_is_one_entry_and_a_failed_write_leaves_nothing(res, tmp_path, monkeypatch):
    def notes(r, folder):
        (folder / "notes.txt").write_text(f"{r.scenario.name}\n")
        return [folder / "notes.txt"]

    monkeypatch.setitem(FORMATS, "notes", Format("notes.txt", notes))
    files = save_run(res, tmp_path / "run", plots=False)
    assert files[-1].name == "notes.txt" and files[-1].read_text() == "paper-noise-free\n"

    def full(r, folder):
        raise OSError(28, "No space left on device", str(folder / "notes.txt"))

    monkeypatch.setitem(FORMATS, "notes", Format("notes.txt", full))
    with pytest.raises(LinkedFTCError, match="No space left on device"):
        save_run(res, tmp_path / "other", plots=False)
    assert not (tmp_path / "other").exists()
