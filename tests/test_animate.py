"""`linkedftc animate`: a saved run as an MP4 (or a GIF), the chain drawn to scale, and one line
with the right exit code, nothing half-written, for every bad input."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from linkedftc.errors import UsageError
from linkedftc.model.generated import model_chain
from linkedftc.outputs import animate as animate_module
from linkedftc.outputs.animate import animate_run
from linkedftc.outputs.drawing import FAILED, HEALTHY, PARTIAL, STUCK, chain_shapes, driven_wheels, wheel_states
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.scenario import load_scenario, load_scenario_dict

imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
SMALL = (320, 240)


def _frames(speed: float, fps: float, start: float, end: float) -> int:
    """Frames of the window: one at start, then one every speed / fps simulated seconds."""
    return int(np.floor((end - start) * fps / speed + 1e-9)) + 1


def _partial_faults(duration: float):
    """paper-noise-free with, from 2 s, 1r failed and stuck at 1 N m and 2r at 50 %."""
    data = load_scenario("paper-noise-free").to_dict()
    data.update(duration=duration)
    data["failures"] = [{"time": 0.0, "pattern": "1111"},
                        {"time": 2.0, "pattern": "0111", "effectiveness": {"2r": 0.5}, "stuck": {"1r": 1.0}}]
    return load_scenario_dict(data, "test")


SCENARIOS = {
    "nominal": lambda: load_scenario("paper").with_overrides({"duration": 4.0}),
    "chain-3": lambda: load_scenario("chain-3").with_overrides({"duration": 4.0}),
    "offset-hitch": lambda: load_scenario("offset-hitch").with_overrides({"duration": 4.0}),
    "partial": lambda: _partial_faults(4.0),
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Run folders of 4 s (no figures) of the scenarios above, by name."""
    base = tmp_path_factory.mktemp("animate")
    out = {}
    for name, make in SCENARIOS.items():
        folder = base / name
        simulate(make(), progress=False).save(folder, plots=False)
        out[name] = folder
    return out


@pytest.fixture
def run_copy(runs, tmp_path):
    """A copy of the nominal run that a test may change."""
    return Path(shutil.copytree(runs["nominal"], tmp_path / "run"))


def _cli(*args, env=None, **kw):
    return subprocess.run([sys.executable, "-m", "linkedftc", "animate", *map(str, args)], capture_output=True,
                          text=True, env={**os.environ, **(env or {})}, **kw)


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".partial" in p.name)


@pytest.mark.parametrize("name", ["nominal", "chain-3", "offset-hitch", "partial"])
def test_an_mp4_of_a_time_window_has_one_frame_per_step(runs, tmp_path, name):
    out = tmp_path / "a.mp4"
    path = animate_run(runs[name], speed=2.0, fps=10.0, size=SMALL, start=1.0, end=3.0, out=out)
    assert path == out and out.stat().st_size > 0
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    failures = [f["time"] for f in json.loads((runs[name] / "summary.json").read_text())["scenario"]["failures"][1:]]
    if name == "partial":  # its failure at 2 s is shown at real speed
        assert frames == len(animate_module.frame_times(1.0, 3.0, 2.0, 10.0, failures)) > 11
    else:
        assert frames == _frames(2.0, 10.0, 1.0, 3.0) == 11
    assert seconds == pytest.approx(frames / 10.0, abs=0.11)
    assert _leftovers(tmp_path) == [] and _leftovers(runs[name]) == []


def test_the_default_is_the_whole_run_into_the_run_folder(run_copy, capsys):
    path = animate_run(run_copy, speed=8.0, size=SMALL, progress="bar")
    assert path == run_copy / "animation.mp4"
    t_last = float(np.load(run_copy / "trajectory.npz")["t"][-1])
    assert imageio_ffmpeg.count_frames_and_secs(str(path))[0] == _frames(8.0, 25.0, 0.0, t_last)
    assert "100.0%" in capsys.readouterr().err  # the progress bar, on stderr


def test_a_gif_on_request(runs, tmp_path):
    from PIL import Image

    out = animate_run(runs["chain-3"], gif=True, speed=4.0, size=SMALL, out=tmp_path / "c3.gif")
    with Image.open(out) as im:
        assert im.format == "GIF" and im.size == SMALL
        assert im.n_frames == _frames(4.0, 10.0, 0.0, 3.99)


def test_without_ffmpeg_a_gif_after_one_notice(run_copy):
    proc = _cli(run_copy, "--end", "2", "--size", "320x240", env={"IMAGEIO_FFMPEG_EXE": "/nonexistent/ffmpeg"})
    assert proc.returncode == 0, proc.stderr
    notices = proc.stderr.strip().splitlines()
    assert len(notices) == 1 and "no ffmpeg" in notices[0] and "GIF" in notices[0], proc.stderr
    assert (run_copy / "animation.gif").is_file() and not (run_copy / "animation.mp4").exists()


def test_the_drawing_is_to_the_scale_of_the_run(runs):
    """Wheels 2 r long, 2 b apart on their axle, links d long from the hinge to P_{i+1}."""
    for name in ("nominal", "chain-3", "offset-hitch"):
        sc = SCENARIOS[name]()
        chain, p = model_chain(sc.model), sc.parameter_dict()
        q = np.load(runs[name] / "trajectory.npz")
        q = np.column_stack([q[c][::50] for c in chain.coordinates])
        shapes = chain_shapes(chain, sc.model, q, p)
        for i in range(1, chain.n_robots + 1):
            robot = chain.robot(i)
            right, left = (chain.wheels.index(w) for w in robot["wheels"])
            centres = shapes.wheels.mean(axis=2)
            np.testing.assert_allclose(np.linalg.norm(centres[:, right] - centres[:, left], axis=1), 2 * p[robot["b"]])
            edge = np.linalg.norm(shapes.wheels[:, right, 1] - shapes.wheels[:, right, 0], axis=1)
            np.testing.assert_allclose(edge, 2 * p[robot["r"]])
        for k, link in enumerate(chain.links):
            np.testing.assert_allclose(np.linalg.norm(np.diff(shapes.links[:, k], axis=1)[:, 0], axis=1),
                                       p[link["d"]], rtol=1e-9)


def test_wheel_states_and_the_wheels_the_law_drives():
    sc = _partial_faults(4.0)
    window = np.array([0, 1])  # before 2 s, after
    assert wheel_states(sc, window).tolist() == [[HEALTHY] * 4, [STUCK, HEALTHY, PARTIAL, HEALTHY]]
    one = load_scenario("paper").with_overrides({"duration": 4.0})
    assert wheel_states(one, np.array([2])).tolist() == [[FAILED, HEALTHY, FAILED, HEALTHY]]  # 0101
    # the bank is 1111, 0111, 0101, 0110, 1100: law k drives the 1 digits of sigma_(k); 0: none
    assert driven_wheels(one, np.array([1, 3, 5, 0])).astype(int).tolist() == [
        [1, 1, 1, 1], [0, 1, 0, 1], [1, 1, 0, 0], [0, 0, 0, 0]]


def test_not_a_run_folder(tmp_path, main_here):
    (tmp_path / "notes.txt").write_text("mine")
    for target in (tmp_path, tmp_path / "missing"):
        proc = main_here("animate", target)
        assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert "linkedftc animate: error:" in proc.stderr and "linkedftc simulate" in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_a_run_of_an_older_version_names_it_and_the_fix(run_copy):
    summary = json.loads((run_copy / "summary.json").read_text())
    summary["versions"]["linkedftc"] = "0.0.1"
    (run_copy / "summary.json").write_text(json.dumps(summary))
    z = dict(np.load(run_copy / "trajectory.npz"))
    z["_columns"] = np.array([c for c in z["_columns"] if c != "active_law"])  # before the column existed
    z["_units"] = z["_units"][: len(z["_columns"])]
    del z["active_law"]
    with open(run_copy / "trajectory.npz", "wb") as fh:
        np.savez(fh, **z)
    with pytest.raises(UsageError, match=r"lacks the column active_law; it was written by linkedftc 0\.0\.1: "
                                         r"re-run `linkedftc simulate`"):
        animate_run(run_copy, size=SMALL)
    del summary["scenario"]
    (run_copy / "summary.json").write_text(json.dumps(summary))
    proc = _cli(run_copy)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "0.0.1" in proc.stderr and "linkedftc simulate" in proc.stderr
    assert not (run_copy / "animation.mp4").exists() and _leftovers(run_copy) == []


def test_an_existing_file_is_replaced_only_with_force(run_copy):
    out = run_copy / "animation.mp4"
    out.write_bytes(b"earlier")
    proc = _cli(run_copy, "--end", "1", "--size", "320x240")
    assert proc.returncode == 2 and "--force" in proc.stderr and out.read_bytes() == b"earlier", proc.stderr
    proc = _cli(run_copy, "--end", "1", "--size", "320x240", "--force", "--quiet")
    assert proc.returncode == 0 and proc.stdout == "" and proc.stderr == "", proc.stderr
    assert imageio_ffmpeg.count_frames_and_secs(str(out))[0] == _frames(20.0, 25.0, 0.0, 1.0)


@pytest.mark.parametrize("args, says", [
    (["--start", "3", "--end", "2"], "start < end"),
    (["--end", "99"], "start < end"),
    (["--speed", "0"], "--speed"),
    (["--fps", "0"], "--fps"),
    (["--size", "10x10"], "--size"),
    (["--size", "big"], "WIDTHxHEIGHT"),
    (["--out", "x.avi"], ".mp4 or a .gif"),
    (["--gif", "--out", "x.mp4"], "--gif"),
])
def test_bad_options(run_copy, main_here, args, says):
    """In-process (main_here); the process's own exit 2 is test_a_run_of_an_older_version_names_it_and_the_fix's."""
    proc = main_here("animate", run_copy, *args, cwd=run_copy)
    assert proc.returncode == 2 and says in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (run_copy / "animation.mp4").exists() and _leftovers(run_copy) == []


def test_an_interrupted_render_leaves_nothing(run_copy):
    """Ctrl-C in the middle of the frames: exit 130, one line, no file, no temporary, no ffmpeg."""
    proc = subprocess.Popen([sys.executable, "-m", "linkedftc", "animate", str(run_copy), "--speed", "0.05",
                             "--size", "640x480"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not _leftovers(run_copy) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert _leftovers(run_copy), "the render never started"
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err.strip() == "linkedftc animate: interrupted", err
    assert _leftovers(run_copy) == [] and not (run_copy / "animation.mp4").exists()


def test_an_existing_report_is_written_again_to_show_the_animation(run_copy, monkeypatch):
    report = pytest.importorskip("linkedftc.outputs.report")
    calls = []
    monkeypatch.setattr(report, "write_run_report", lambda folder: calls.append(Path(folder)))
    (run_copy / "report.html").unlink(missing_ok=True)
    animate_run(run_copy, end=1.0, size=SMALL)
    assert calls == []  # no report.html: none is written
    (run_copy / "report.html").write_text("<html></html>")
    animate_run(run_copy, end=1.0, size=SMALL, force=True)
    assert calls == [run_copy]


def test_the_notice_names_the_gif_written_instead(run_copy, monkeypatch):
    monkeypatch.setattr(animate_module, "find_ffmpeg", lambda: None)
    lines = []
    out = animate_run(run_copy, end=1.0, size=SMALL, out=run_copy / "film.mp4", notice=lines.append)
    assert out == run_copy / "film.gif" and out.is_file() and len(lines) == 1 and str(out) in lines[0]


@pytest.mark.parametrize("scenario, model", [("single", None), ("chain-4", None), ("paper", "friction"),
                                             ("paper", "friction-per-wheel"), ("paper", "massive-link")])
def test_every_model_the_runtime_simulates(tmp_path, scenario, model):
    sc = load_scenario(scenario).with_overrides({"duration": 2.0, **({"model": model} if model else {})})
    simulate(sc, progress=False).save(tmp_path / "run", plots=False)
    out = animate_run(tmp_path / "run", speed=1.0, fps=2.0, size=SMALL)
    assert imageio_ffmpeg.count_frames_and_secs(str(out))[0] == _frames(1.0, 2.0, 0.0, 1.99)


# ------------------------------------------------------------ an honest animation (issue 22, item 2)
def test_the_video_slows_to_real_speed_around_each_failure():
    times = animate_module.frame_times(0.0, 60.0, 20.0, 25.0, [20.0, 40.0])
    steps = np.diff(times)
    assert times[0] == 0.0 and times[-1] <= 60.0 and np.all(steps > 0)
    before, after = animate_module.SLOW_BEFORE_S, animate_module.SLOW_AFTER_S
    for tf in (20.0, 40.0):
        slow = (times[:-1] >= tf - before) & (times[:-1] < tf + after - 1e-9)
        assert np.allclose(steps[slow], 1 / 25)  # real speed: a second of video per simulated second
        assert slow.sum() == pytest.approx((before + after) * 25, abs=1)
        assert np.any(np.isclose(times, tf - before))  # lands on the slow span's start
    far = times[:-1] < 19.0
    assert np.allclose(steps[far], 20 / 25)
    # no failure in the window: one frame every speed / fps, as before
    assert len(animate_module.frame_times(1.0, 3.0, 2.0, 10.0, [100.0])) == _frames(2.0, 10.0, 1.0, 3.0)


def test_the_share_of_recent_time_on_the_true_law_is_exact():
    from linkedftc.outputs.timeline import recent_share

    dt = 0.001
    rng = np.random.default_rng(3)
    law = rng.integers(1, 4, 6000)  # the law of every step, chattering
    law[3000:] = np.where(rng.random(3000) < 0.8, 2, 1)
    change = np.flatnonzero(np.diff(law)) + 1
    events = np.column_stack([change, law[change] - 1])
    from linkedftc.outputs.metrics import law_segments

    segs = law_segments(events, len(law), dt, first_law=int(law[0]))
    starts, true_laws = np.array([0.0, 3.0]), np.array([1, 2])
    times = np.array([0.5, 2.0, 3.0, 3.7, 5.999])
    got = recent_share(segs, starts, true_laws, times, 2.0)
    t = np.arange(len(law)) * dt
    true = np.where(t >= 3.0, 2, 1)
    for g, tt in zip(got, times, strict=True):
        rows = (t >= max(tt - 2.0, 0.0) - 1e-12) & (t < tt - 1e-12)
        assert g == pytest.approx(np.mean(law[rows] == true[rows]), abs=2e-3)


def test_each_frame_says_the_share_on_the_true_law_and_the_verdict(tmp_path):
    from linkedftc.outputs.run_reader import read_run
    from linkedftc.outputs.scene import Scene
    from linkedftc.outputs.timeline import recent_share

    sc = load_scenario("paper").with_overrides({"duration": 6.0, "failures[1].time": 3.0})
    res = simulate(sc, progress=False)
    res.save(tmp_path / "run", plots=False)
    run = read_run(tmp_path / "run")
    times = animate_module.frame_times(0.0, 5.9, 4.0, 10.0, [3.0])
    frames, labels = animate_module.frames_of(run, run.load_scenario(), times)
    true_laws = np.array([1, 2])
    share = recent_share(run.law_segments(), np.array([0.0, 3.0]), true_laws, times, animate_module.RECENT_S)
    need = res.verdict["criteria"]["share"]
    for j, (_, _, law, ok, now, verdict) in enumerate(frames.status):
        assert now.startswith("now law ")
        assert law.startswith(f"on the true law: {int(np.floor(100 * share[j] + 1e-9))} % of the last 2 s")
        assert ok == (share[j] >= need)
        w = res.verdict["windows"][int(times[j] >= 3.0)]
        word = "not judged" if w["passed"] is None else ("passed" if w["passed"] else "FAILED")
        assert word in verdict and verdict.endswith(f"run: {res.verdict['word']}")
    assert frames.trace is not None and frames.trace[-1, 0] <= res.t[-1]
    scene = Scene(frames, (640, 360), span=(0.0, 5.9), **labels)
    for j in (0, len(times) - 1):
        scene.render(j)
        ring = scene.over_artists[-1]  # a ring around each wheel the active law drives
        centres = frames.shapes.wheels[j][frames.driven[j]].mean(axis=1)
        np.testing.assert_allclose(np.column_stack(ring.get_data()), centres)
        n = int(np.searchsorted(frames.trace[:, 0], times[j], side="right"))
        assert len(scene.trace_artists[0].get_xdata()) == n  # the error trace, drawn up to the frame
