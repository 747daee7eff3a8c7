"""Fault injection: every numeric option works across the range it accepts, and is refused in
one line (exit 2) outside it, before any work.

Probed at the edges: min, max, tiny, huge, 0, negative, nan, inf.  ``animate --size`` at the
four corners of its range (GIF and MP4), ``--fps`` at both ends, a ``--speed`` so small the
animation would never end (refused with the frames it would need and the speed that fits),
a huge one (one frame), an ``--out`` on a read-only disk (refused before the drawing);
``simulate`` and ``sweep`` options at the same edges.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from linkedftc.cli import main as cli_main
from linkedftc.errors import UsageError
from linkedftc.outputs import animate as anim
from linkedftc.outputs.animate import animate_run
from linkedftc.outputs.video import find_ffmpeg


def _one_line(text: str) -> str:
    lines = text.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in text, text
    return lines[0]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ranges") / "run"
    assert cli_main(["simulate", "paper-noise-free", "--duration", "2", "--no-plots", "--quiet", "--out",
                     str(out)]) == 0
    return out


(W0, W1), (H0, H1) = anim.SIZE_RANGE["width"], anim.SIZE_RANGE["height"]
CORNERS = [(W0, H0), (W1, H0), (W0, H1), (W1, H1)]
#: The largest picture takes seconds a frame (33 Mpixel), the two long sides about a second: slow.
_SLOW = {(W1, H1), (W1, H0), (W0, H1)}


@pytest.mark.parametrize("size", [pytest.param(c, marks=pytest.mark.slow) if c in _SLOW else c for c in CORNERS],
                         ids=[f"{w}x{h}" for w, h in CORNERS])
def test_every_corner_of_the_size_range_draws(size, run_dir, tmp_path):
    out = animate_run(run_dir, gif=True, size=size, start=1.0, end=1.01, out=tmp_path / "a.gif")  # one frame
    with Image.open(out) as im:
        assert im.size == size and im.n_frames == 1


@pytest.mark.skipif(find_ffmpeg() is None, reason="no ffmpeg")
@pytest.mark.parametrize("size", [CORNERS[0], pytest.param(CORNERS[-1], marks=pytest.mark.slow)],
                         ids=["smallest", "largest"])
def test_the_smallest_and_largest_mp4_encode(size, run_dir, tmp_path):
    out = animate_run(run_dir, size=size, start=1.0, end=1.1, out=tmp_path / "a.mp4")
    assert out.stat().st_size > 0


@pytest.mark.parametrize("fps", [anim.FPS_RANGE[0], pytest.param(anim.FPS_RANGE[1], marks=pytest.mark.slow)])
def test_both_ends_of_the_frame_rate_work(fps, run_dir, tmp_path):
    out = animate_run(run_dir, gif=True, fps=fps, speed=20.0, size=(W0, H0), out=tmp_path / "a.gif")
    with Image.open(out) as im:
        assert im.n_frames == math.floor(1.99 * fps / 20.0 + 1e-9) + 1  # the run's logged times: 0 to 1.99 s


def test_a_huge_speed_is_one_frame(run_dir, tmp_path):
    out = animate_run(run_dir, gif=True, speed=1e300, size=(W0, H0), out=tmp_path / "a.gif")
    with Image.open(out) as im:
        assert im.n_frames == 1


@pytest.mark.parametrize("gif", [False, True], ids=["mp4", "gif"])
def test_a_tiny_speed_is_refused_with_the_frames_it_needs_and_the_speed_that_fits(gif, run_dir, tmp_path):
    with pytest.raises(UsageError) as info:
        animate_run(run_dir, gif=gif, speed=1e-300, out=tmp_path / ("a.gif" if gif else "a.mp4"))
    text = str(info.value)
    assert "\n" not in text and "the animation would need" in text and "frames" in text
    least = float(text.split("use --speed ")[1].split()[0])
    kind, size = ("gif", anim.DEFAULTS["gif"]["size"]) if gif else ("mp4", anim.DEFAULTS["mp4"]["size"])
    fps = anim.DEFAULTS[kind]["fps"]
    span = 2.0 - 0.01  # the logged times of the run: 0 to 1.99 s
    assert anim._check_frames(span, least, fps, kind, size) <= anim.MAX_FRAMES  # what it suggests fits
    with pytest.raises(UsageError):
        anim._check_frames(span, least / 1.02, fps, kind, size)  # and is about the least that does
    assert list(tmp_path.iterdir()) == []


BAD = {
    "--speed 0": (["--speed", "0"], "--speed"), "--speed -1": (["--speed=-1"], "--speed"),
    "--speed nan": (["--speed", "nan"], "--speed"), "--speed inf": (["--speed", "inf"], "--speed"),
    "--fps 0": (["--fps", "0"], "--fps"), "--fps 0.5": (["--fps", "0.5"], "--fps"),
    "--fps 121": (["--fps", "121"], "--fps"), "--fps nan": (["--fps", "nan"], "--fps"),
    "--fps inf": (["--fps", "inf"], "--fps"), "--size below": ([f"--size={W0 - 1}x{H0}"], "--size"),
    "--size above": ([f"--size={W1}x{H1 + 1}"], "--size"), "--size 0x0": (["--size", "0x0"], "--size"),
    "--size -5x100": (["--size=-5x100"], "--size"), "--start nan": (["--start", "nan"], "--start"),
    "--end inf": (["--end", "inf"], "--end"), "--start=-inf": (["--start=-inf"], "--start"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_animate_outside_its_ranges_is_one_line(case, run_dir, capsys):
    args, needle = BAD[case]
    before = sorted(p.name for p in run_dir.iterdir())
    assert cli_main(["animate", str(run_dir), "--quiet", *args]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("linkedftc animate: error: ") and needle in line, line
    assert sorted(p.name for p in run_dir.iterdir()) == before


def test_an_out_on_a_read_only_disk_is_refused_before_the_drawing(run_dir, tmp_path):
    if shutil.which("unshare") is None:
        pytest.skip("no unshare")
    disk = tmp_path / "disk"
    disk.mkdir()
    mount = f"mount --bind {disk} {disk} && mount -o remount,bind,ro {disk}"
    if subprocess.run(["unshare", "-m", "sh", "-c", mount], capture_output=True).returncode:
        pytest.skip("no mount namespace (unshare -m) to make a read-only folder")
    proc = subprocess.run(["unshare", "-m", "sh", "-c", f'{mount} && exec "$@"', "sh", sys.executable, "-m",
                           "linkedftc", "animate", str(run_dir), "--quiet", "--out", str(disk / "a.mp4")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert _one_line(proc.stderr) == (f"linkedftc animate: error: --out {disk / 'a.mp4'}: cannot write in {disk} "
                                      "(Read-only file system); choose a writable folder with --out")


# ---------------------------------------------------------------------------- simulate and sweep
SIMULATE_BAD = {
    "--duration 0": (["--duration", "0"], "duration = 0.0: must be > 0"),
    "--duration -1": (["--duration=-1"], "duration = -1.0: must be > 0"),
    "--duration nan": (["--duration", "nan"], "duration = nan: must be finite"),
    "--duration inf": (["--duration", "inf"], "duration = inf: must be finite"),
    "--duration tiny": (["--duration", "1e-300"], "shorter than one step"),
    "--duration huge": (["--duration", "1e300"], "of memory for the logged rows"),
    "--dt 0": (["--dt", "0"], "dt = 0.0: must be > 0"), "--dt nan": (["--dt", "nan"], "dt = nan: must be finite"),
    "--dt inf": (["--dt", "inf"], "dt = inf: must be finite"),
    "--dt huge": (["--dt", "1e300"], "shorter than one step"),
    "--dt tiny": (["--dt", "1e-300"], "is 5e+302 steps, more than the 1e+10 a run may take"),
    "--seed -1": (["--seed=-1"], "seed = -1: must be >= 0"),
    "--noise-std -1": (["--noise-std=-1"], "std = -1.0: must be >= 0"),
    "--noise-std nan": (["--noise-std", "nan"], "must be finite"), "--gamma 0": (["--gamma", "0"], "must be > 0"),
    "--gamma inf": (["--gamma", "inf"], "must be finite"),
}


@pytest.mark.parametrize("case", list(SIMULATE_BAD))
def test_simulate_outside_its_ranges_is_one_line_before_any_work(case, tmp_path, capsys):
    args, needle = SIMULATE_BAD[case]
    assert cli_main(["simulate", "paper", "--out", str(tmp_path / "out"), "--quiet", *args]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("linkedftc simulate: error: ") and needle in line, line
    assert list(tmp_path.iterdir()) == []


def test_a_tiny_dt_is_refused_with_the_dt_that_fits(tmp_path, capsys):
    assert cli_main(["simulate", "paper", "--dt", "1e-300", "--duration", "1", "--out", str(tmp_path / "o")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.endswith("use dt = 1.001e-10 s or more, or a duration of at most 1e-290 s"), line


SWEEP_BAD = {
    "--workers 0": (["--workers", "0"], "--workers 0: give at least 1"),
    "--workers huge": (["--workers", "100000"], "at most 1024"),
    "--max-runs 0": (["--max-runs", "0"], "--max-runs 0: give at least 1"),
    "--max-runs huge, 10^9 seeds": (["--max-runs", "99999999999999999999"],
                                    "1,000,000,000 runs would need about 11.2 TiB of memory"),
}


@pytest.mark.parametrize("case", list(SWEEP_BAD))
def test_sweep_outside_its_ranges_is_refused_at_once(case, tmp_path, capsys):
    import time

    args, needle = SWEEP_BAD[case]
    spec = tmp_path / "s.toml"
    spec.write_text('base = "paper"\n[set]\nduration = 1.0\n[monte_carlo]\nseeds = 1000000000\n', encoding="utf-8")
    t0 = time.monotonic()
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "out"), *args]) == 2
    assert time.monotonic() - t0 < 10  # estimated, not built: no hours of "checking"
    line = _one_line(capsys.readouterr().err)
    assert needle in line, line
    assert not (tmp_path / "out").exists()


def test_the_sweep_memory_estimate_tells_what_fits(tmp_path, capsys):
    from linkedftc.batch import spec as spec_mod

    text = 'base = "paper"\n[set]\nduration = 1.0\n[monte_carlo]\nseeds = 1000000\n'
    (tmp_path / "s.toml").write_text(text, encoding="utf-8")
    assert cli_main(["sweep", str(tmp_path / "s.toml"), "--max-runs", "1000000", "--out", str(tmp_path / "o")]) == 2
    line = _one_line(capsys.readouterr().err)
    fits = int(line.split("sweeps of at most ")[1].split()[0].replace(",", ""))
    assert spec_mod.sweep_bytes(1, fits) <= spec_mod.max_sweep_bytes() < spec_mod.sweep_bytes(1, fits + 2)
