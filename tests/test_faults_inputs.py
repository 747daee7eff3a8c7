"""Fault injection: damaged run folders, strange user files, and the .mat of a partial fault.

* A run with a partial fault (paper-hardware: wheel 2l at 60 % from its second window) writes a
  trajectory.mat that SciPy's ``loadmat`` reads back whole: nothing dropped (no MatWriteWarning),
  every column equal to the CSV, the partial fault as numbers.
* Its folder, damaged: ``trajectory.npz`` or ``trajectory.csv`` cut at several offsets, a byte
  flipped, emptied, removed; ``summary.json`` likewise.  A damaged trajectory file is read from
  its intact sibling with a one-line notice (the same numbers); with no intact one, or a damaged
  summary, ``report`` and ``animate`` print one line and exit 2, and write nothing.
* A sweep folder whose runs.csv or aggregate.csv was cut short: one line, exit 2; `--resume`
  repairs it.
* A scenario or sweep spec that is a FIFO, a device, a folder, a file over the size bound or not
  UTF-8 is refused in one line, exit 2, before anything is read.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from linkedftc.cli import main as cli_main
from linkedftc.errors import UsageError
from linkedftc.outputs.run_reader import read_run
from linkedftc.user_files import MAX_USER_FILE_BYTES, read_user_text


def _one_line(text: str) -> str:
    lines = text.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in text, text
    return lines[0]


@pytest.fixture(scope="module")
def hardware_run(tmp_path_factory) -> Path:
    """3 s of paper-hardware, its partial fault (2l at 60 %) from t = 1 s, written with --mat."""
    from scipy.io.matlab import MatWriteWarning

    out = tmp_path_factory.mktemp("inputs") / "hw"
    with warnings.catch_warnings():
        warnings.simplefilter("error", MatWriteWarning)  # SciPy drops a field it cannot name: an error here
        code = cli_main(["simulate", "paper-hardware", "--duration", "3", "--set", "failures[1].time=1.0", "--mat",
                         "--no-plots", "--quiet", "--out", str(out)])
    assert code == 0
    return out


def test_the_mat_of_a_partial_fault_run_reads_back_whole(hardware_run):
    from scipy.io import loadmat

    mat = loadmat(hardware_run / "trajectory.mat", simplify_cells=True)
    header = (hardware_run / "trajectory.csv").read_text().splitlines()[0].split(",")
    csv = np.loadtxt(hardware_run / "trajectory.csv", delimiter=",", skiprows=1)
    assert list(mat["columns"]) == header
    for i, name in enumerate(header):
        np.testing.assert_allclose(mat[name], csv[:, i], rtol=1e-11, atol=1e-12, err_msg=name)
    assert list(mat["wheels"]) == ["1r", "1l", "2r", "2l"]
    np.testing.assert_array_equal(mat["true_sigma"][1], [0, 1, 1, 1])
    np.testing.assert_array_equal(mat["true_gain"][1], [0, 1, 1, 0.6])  # 2l delivers 60 % of its command
    np.testing.assert_array_equal(mat["true_gain"][0], [1, 1, 1, 1])
    assert mat["stuck_torque"].shape == (5, 4) and not mat["stuck_torque"].any()
    failures = mat["scenario"]["failures"]
    assert list(failures["pattern"]) == ["1111", "0111", "0101", "0110", "1100"]
    np.testing.assert_array_equal(failures["time"], [0, 1, 200, 300, 400])
    effectiveness = failures["effectiveness"]  # only window 2 has one: empty elsewhere, in place
    assert len(effectiveness) == 5 and effectiveness[1].x2l == 0.6  # the key "2l" as MATLAB names it
    assert all(np.size(effectiveness[k]) == 0 for k in (0, 2, 3, 4))
    summary = json.loads((hardware_run / "summary.json").read_text())
    assert json.loads(mat["scenario_json"]) == summary["scenario"]


# ---------------------------------------------------------------------------- damaged run folders
@pytest.fixture
def run(hardware_run, tmp_path) -> Path:
    """A copy of the run folder that a test may damage."""
    return Path(shutil.copytree(hardware_run, tmp_path / "run"))


def _truncate(path: Path, fraction: float) -> None:
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * fraction)])


def _flip(path: Path, offset: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0xFF
    path.write_bytes(bytes(data))


def _npz_offsets(path: Path) -> dict[str, int]:
    """Offsets in trajectory.npz: its signature, a member's .npy header, inside the time column."""
    with zipfile.ZipFile(path) as z:
        info = {i.filename: i for i in z.infolist()}
    t = info["t.npy"].header_offset + 30 + len("t.npy")
    last = info["_run.npy"].header_offset + 60
    return {"signature": 0, "npy-header": t + 20, "time-data": t + 200, "last-member": last}


DAMAGE = {**{f"cut at {f:g}": ("cut", f) for f in (0.0, 0.001, 0.3, 0.7, 0.999)},
          **{f"byte flipped: {k}": ("flip", k) for k in ("signature", "npy-header", "time-data", "last-member")}}


def _damage(path: Path, how) -> None:
    kind, where = how
    if kind == "cut":
        _truncate(path, where)
    else:
        _flip(path, _npz_offsets(path)[where])


@pytest.mark.parametrize("case", list(DAMAGE))
def test_a_damaged_npz_is_read_from_the_csv_with_a_notice(case, run, hardware_run):
    _damage(run / "trajectory.npz", DAMAGE[case])
    heard: list[str] = []
    got = read_run(run, notice=heard.append)
    assert len(heard) == 1 and "trajectory.npz is damaged or incomplete" in heard[0]
    assert "read trajectory.csv instead" in heard[0]
    intact = read_run(hardware_run)
    assert list(got.columns) == list(intact.columns) and got.switch_time is None
    for name, values in intact.columns.items():
        np.testing.assert_allclose(got.columns[name], values, rtol=1e-11, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("case", list(DAMAGE))
def test_a_damaged_npz_alone_is_one_line(case, run):
    (run / "trajectory.csv").unlink()
    _damage(run / "trajectory.npz", DAMAGE[case])
    with pytest.raises(UsageError) as info:
        read_run(run)
    text = str(info.value)
    assert "\n" not in text and "trajectory.npz is damaged or incomplete" in text
    assert "copy the run folder again" in text


CSV_DAMAGE = {"cut inside a row": 0.5, "cut inside the header": 0.001, "emptied": 0.0, "a byte flipped": "flip",
              "cut at a row's end": "row"}


@pytest.mark.parametrize("case", list(CSV_DAMAGE))
def test_a_damaged_csv_alone_is_one_line_and_beside_an_intact_npz_unused(case, run, hardware_run):
    csv = run / "trajectory.csv"
    how = CSV_DAMAGE[case]
    if how == "flip":
        _flip(csv, len(csv.read_bytes()) // 2)
    elif how == "row":
        text = csv.read_text()
        csv.write_text(text[:text.index("\n", len(text) // 2) + 1])  # whole rows, half of them
    else:
        _truncate(csv, how)
    assert read_run(run, notice=pytest.fail).switch_time is not None  # the intact npz is read, no notice
    (run / "trajectory.npz").unlink()
    with pytest.raises(UsageError) as info:
        read_run(run)
    text = str(info.value)
    assert "\n" not in text and "trajectory.csv is damaged or incomplete" in text, text


def test_both_trajectories_damaged_is_one_line_naming_both(run):
    _truncate(run / "trajectory.npz", 0.5)
    _truncate(run / "trajectory.csv", 0.5)
    with pytest.raises(UsageError, match="both trajectory files are damaged or incomplete") as info:
        read_run(run)
    assert "\n" not in str(info.value)


SUMMARY_DAMAGE = {"emptied": b"", "cut": None, "a byte flipped": "flip", "steps not a number": "steps"}


@pytest.mark.parametrize("case", list(SUMMARY_DAMAGE))
def test_a_damaged_summary_is_one_line_and_exit_2(case, run, capsys):
    path = run / "summary.json"
    how = SUMMARY_DAMAGE[case]
    if how == "flip":
        _flip(path, 1)  # the first key's quote
    elif how == "steps":
        path.write_text(json.dumps({**json.loads(path.read_text()), "steps": "many"}))
    elif how is None:
        _truncate(path, 0.5)
    else:
        path.write_bytes(how)
    before = (run / "report.html").read_bytes()
    assert cli_main(["report", str(run)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith(f"linkedftc report: error: {path} is damaged"), line
    assert (run / "report.html").read_bytes() == before  # nothing rewritten


def test_report_and_animate_on_damaged_files(run, capsys):
    _truncate(run / "trajectory.npz", 0.5)
    assert cli_main(["report", str(run)]) == 0  # from the intact CSV
    err = capsys.readouterr().err
    assert _one_line(err).startswith(f"linkedftc: notice: {run / 'trajectory.npz'} is damaged or incomplete")
    (run / "trajectory.csv").unlink()
    before = sorted(p.name for p in run.iterdir())
    assert cli_main(["animate", str(run), "--gif", "--quiet"]) == 2
    assert "trajectory.npz is damaged or incomplete" in _one_line(capsys.readouterr().err)
    assert sorted(p.name for p in run.iterdir()) == before  # no animation, no partial file
    (run / "trajectory.npz").unlink()
    assert cli_main(["report", str(run)]) == 2
    assert "has neither trajectory.npz nor trajectory.csv" in _one_line(capsys.readouterr().err)


# ---------------------------------------------------------------------------- strange user files
def test_a_fifo_or_a_device_as_scenario_is_refused_before_reading(tmp_path):
    """In a child process with a timeout: reading either, as before, blocks or eats memory."""
    fifo = tmp_path / "scenario.toml"
    os.mkfifo(fifo)
    script = ("import sys\nfrom linkedftc.cli import main\n"
              "for p in sys.argv[1:]: print(main(['simulate', p, '--out', p + '.out']))")
    proc = subprocess.run([sys.executable, "-c", script, str(fifo), "/dev/zero"], capture_output=True, text=True,
                          timeout=60, cwd=tmp_path)
    assert proc.stdout.split() == ["2", "2"], proc
    lines = proc.stderr.strip().splitlines()
    assert lines == [f"linkedftc simulate: error: scenario file {fifo}: is a FIFO (named pipe), not a regular file; "
                     "give a text file",
                     "linkedftc simulate: error: scenario file /dev/zero: is a character device, not a regular file; "
                     "give a text file"], proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scenario.toml"]


@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_a_folder_a_huge_file_or_binary_as_scenario_or_spec_is_one_line(command, tmp_path, capsys):
    what = "scenario file" if command == "simulate" else "sweep spec"
    big = tmp_path / "big.toml"
    with big.open("wb") as fh:
        fh.truncate(MAX_USER_FILE_BYTES + 1)  # sparse: nothing is written, and nothing must be read
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b'base = "paper"\n\xff\xfe')
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    cases = {big: "is 1.0 MiB, more than the 1.0 MiB limit for a", binary: "is not UTF-8 text (byte 15)",
             folder: "is a folder, not a regular file"}
    for path, needle in cases.items():
        assert cli_main([command, str(path), "--out", str(tmp_path / "out")]) == 2
        line = _one_line(capsys.readouterr().err)
        assert line.startswith(f"linkedftc {command}: error: {what} {path}: {needle}"), line
    assert not (tmp_path / "out").exists()


def test_read_user_text_bounds_what_it_reads(tmp_path):
    link = tmp_path / "zero.toml"
    link.symlink_to("/dev/zero")  # a link is followed, and what it points to is checked
    with pytest.raises(UsageError, match="is a character device"):
        read_user_text(link, "scenario file")
    # A file whose size stat does not tell (as in /proc) is read no further than the bound.
    with pytest.raises(UsageError, match="more than the 10 bytes limit"):
        read_user_text("/proc/self/status", "scenario file", limit=10)
    with pytest.raises(UsageError, match="not found"):
        read_user_text(tmp_path / "absent.toml", "scenario file")
    (tmp_path / "ok.toml").write_text("a = 1\n")
    assert read_user_text(tmp_path / "ok.toml", "scenario file") == "a = 1\n"


# ---------------------------------------------------------------------------- damaged sweep folders
@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("sweep")
    spec = folder / "s.toml"
    spec.write_text('base = "paper-noise-free"\n[set]\nduration = 1.0\n[monte_carlo]\nseeds = 2\n', encoding="utf-8")
    assert cli_main(["sweep", str(spec), "--out", str(folder / "out"), "--workers", "1", "--quiet", "--no-plots"]) == 0
    return folder / "out"


@pytest.mark.parametrize("name, fraction", [("runs.csv", 0.75), pytest.param("runs.csv", 0.0, marks=pytest.mark.slow),
                                            pytest.param("aggregate.csv", 0.0, marks=pytest.mark.slow)])
def test_a_cut_sweep_table_is_one_line_and_resume_repairs_it(name, fraction, sweep_dir, tmp_path, capsys):
    folder = Path(shutil.copytree(sweep_dir, tmp_path / "sweep"))
    _truncate(folder / name, fraction)
    before = (folder / "report.html").read_bytes()
    assert cli_main(["report", str(folder)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith(f"linkedftc report: error: {folder / name} is damaged") and "--resume" in line, line
    assert (folder / "report.html").read_bytes() == before
    assert cli_main(["sweep", "--resume", str(folder), "--quiet", "--no-plots", "--workers", "1"]) == 0
    assert cli_main(["report", str(folder)]) == 0
    capsys.readouterr()
    for table in ("runs.csv", "aggregate.csv"):
        assert len((folder / table).read_text().splitlines()) == len((sweep_dir / table).read_text().splitlines())
