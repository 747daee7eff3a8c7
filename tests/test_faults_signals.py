"""Fault injection: SIGTERM and SIGHUP, sent to a running command, are handled like Ctrl-C.

A real ``python -m linkedftc`` process receives the real signal once it is past start-up (the
compiled loop mapped, or a sweep's workers running, polled for, never slept for): it exits
143 (SIGTERM) or 129 (SIGHUP) with one line, no traceback, and leaves no ``.NAME.lock``, no
``.NAME.partial`` and no half-written output (a sweep: its folder resumable, its workers gone).
A stop signal that the process inherited as ignored (``nohup``) stays ignored.  ``simulate``
and ``sweep`` run in the default suite; ``animate`` (no partial file, no ffmpeg left) and
``derive`` (the folder as it was) are marked slow.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from linkedftc import interrupts
from linkedftc.batch.files import SweepLock

linux_only = pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="reads /proc (Linux)")
CODES = {signal.SIGTERM: (143, "stopped by SIGTERM"), signal.SIGHUP: (129, "stopped by SIGHUP")}


@pytest.fixture(scope="module")
def env(tmp_path_factory) -> dict:
    """A cache holding the loop of paper-noise-free (compiled once for the file)."""
    cache = tmp_path_factory.mktemp("signals-cache")
    env = {**{k: v for k, v in os.environ.items() if not k.startswith("LINKEDFTC_TEST_")},
           "LINKEDFTC_CACHE": str(cache)}
    proc = subprocess.run([sys.executable, "-m", "linkedftc", "simulate", "paper-noise-free", "--duration", "0.01",
                           "--no-plots", "--quiet", "--out", cache.parent / "signals-warm-out"], env=env,
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    return env


def _start(args, env, cwd) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "linkedftc", *map(str, args)], cwd=cwd, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for(proc: subprocess.Popen, ready, what: str, timeout: float = 90.0) -> None:
    t0 = time.monotonic()
    while not ready():
        assert proc.poll() is None, f"finished before {what}: {proc.stderr.read()}"
        assert time.monotonic() - t0 < timeout, f"no {what} within {timeout} s"
        time.sleep(0.005)


def _mapped(pid: int, fragment: str):
    def ready() -> bool:
        try:
            return fragment in Path(f"/proc/{pid}/maps").read_text()
        except OSError:
            return False

    return ready


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        try:
            text = (d / "stat").read_text() if d.name.isdigit() else ""
        except OSError:
            continue
        if text:
            state, ppid = text[text.rindex(")") + 2:].split()[:2]
            if int(ppid) == pid and state != "Z":
                out.append(int(d.name))
    return out


def _alive(pids) -> list[int]:
    alive = []
    for pid in pids:
        try:
            text = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            continue
        if text[text.rindex(")") + 2] not in "ZX":
            alive.append(pid)
    return alive


def _stopped(proc: subprocess.Popen, sig: int, who: str) -> str:
    """Send ``sig`` to the process alone (as ``kill`` does); its exit code and its one line."""
    proc.send_signal(sig)
    try:
        err = proc.communicate(timeout=60)[1]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    code, word = CODES[sig]
    assert proc.returncode == code, err
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{who}: {word}"), err
    return lines[0]


@linux_only
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_a_stop_signal_during_a_run_cleans_up_like_ctrl_c(sig, env, tmp_path):
    old = tmp_path / "out"  # SIGTERM: a folder of an earlier run, being replaced, must stay as it was
    if sig == signal.SIGTERM:
        proc = subprocess.run([sys.executable, "-m", "linkedftc", "simulate", "paper-noise-free", "--duration", "0.5",
                               "--no-plots", "--quiet", "--out", old], env=env, capture_output=True, text=True,
                              timeout=120)
        assert proc.returncode == 0, proc.stderr
    before = {p.name: p.read_bytes() for p in old.iterdir()} if old.exists() else None
    proc = _start(["simulate", "paper-noise-free", "--duration", "3000", "--no-plots", "--quiet", "--out", old,
                   "--force"], env, tmp_path)
    _wait_for(proc, _mapped(proc.pid, "loop-"), "the time loop")  # past start-up: the compiled loop runs
    _wait_for(proc, lambda: (tmp_path / ".out.lock").exists() and (tmp_path / ".out.partial").exists(),
              "the staged folder")
    assert _stopped(proc, sig, "linkedftc simulate") == f"linkedftc simulate: {CODES[sig][1]}"
    left = sorted(p.name for p in tmp_path.iterdir())  # no .out.lock, no .out.partial
    if before is None:
        assert left == []
    else:
        assert left == ["out"] and {p.name: p.read_bytes() for p in old.iterdir()} == before


LONG_SWEEP = 'base = "paper-noise-free"\n[set]\nduration = 3000.0\n[monte_carlo]\nseeds = 6\n'


@linux_only
def test_sigterm_to_a_sweep_stops_its_workers_and_leaves_it_resumable(env, tmp_path):
    spec, out = tmp_path / "long.toml", tmp_path / "sweep"
    spec.write_text(LONG_SWEEP, encoding="utf-8")
    proc = _start(["sweep", spec, "--out", out, "--workers", "2", "--no-plots"], env, tmp_path)
    workers: list[int] = []
    try:
        _wait_for(proc, lambda: len(_children(proc.pid)) == 2 and (out / "runs.csv").exists(), "two workers")
        workers = _children(proc.pid)
        line = _stopped(proc, signal.SIGTERM, "linkedftc sweep")
        assert line == (f"linkedftc sweep: stopped by SIGTERM; what finished is in {out / 'runs.csv'}; continue "
                        f"with `linkedftc sweep --resume {out}`")
        deadline = time.monotonic() + 5
        while _alive(workers) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert not _alive(workers), "workers outlived the stopped sweep"
    finally:
        for pid in _alive(workers):
            os.kill(pid, signal.SIGKILL)
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]
    with SweepLock(out):
        pass  # its lock (the file stays inside the folder, by design) is free again
    assert (out / "runs.csv").read_text().startswith("run_id,")  # the header, whole


def test_a_stop_signal_inherited_as_ignored_stays_ignored():
    old = signal.signal(signal.SIGHUP, signal.SIG_IGN)  # as under nohup
    try:
        with interrupts.watching_interrupts():
            assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
            assert signal.getsignal(signal.SIGTERM) is interrupts._remember_and_raise
        with interrupts.FirstInterrupt():
            assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    finally:
        signal.signal(signal.SIGHUP, old)


def test_the_first_stop_signal_names_the_exit_and_a_second_is_ignored_during_cleanup():
    with interrupts.watching_interrupts():
        with pytest.raises(KeyboardInterrupt), interrupts.FirstInterrupt():
            try:
                signal.raise_signal(signal.SIGTERM)
            finally:  # the cleanup: a second signal arrives and changes nothing
                signal.raise_signal(signal.SIGINT)
        assert interrupts.interrupted()
        assert interrupts.stop_exit_code() == 143
        assert interrupts.stop_line("linkedftc sweep") == "linkedftc sweep: stopped by SIGTERM"
        interrupts._seen = 0  # what is remembered must not stop the next test's run folders
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_a_terminal_that_hung_up_does_not_stop_the_cleanup():
    """After SIGHUP, writing to the terminal's stderr raises EIO: the messages are dropped, as for a
    reader of a pipe that left, so the cleanup and the exit code are not lost to a traceback."""
    import errno

    from linkedftc.cli import _ForgivingStderr

    class HungUp:
        def write(self, text):
            raise OSError(errno.EIO, "Input/output error")

        flush = write

    err = _ForgivingStderr(HungUp())
    assert err.write("linkedftc sweep: stopped by SIGHUP\n") == 35 and err.broken
    err.flush()

    class Other(HungUp):
        def write(self, text):
            raise OSError(errno.EBADF, "Bad file descriptor")

    with pytest.raises(OSError):  # any other error is not a reader that left
        _ForgivingStderr(Other()).write("x")


@linux_only
@pytest.mark.slow
def test_sigterm_during_an_animation_leaves_no_partial_file_and_no_ffmpeg(env, tmp_path):
    run = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "linkedftc", "simulate", "paper-noise-free", "--duration", "20",
                           "--no-plots", "--quiet", "--out", run], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    before = sorted(p.name for p in run.iterdir())
    proc = _start(["animate", run, "--speed", "0.5", "--size", "320x180", "--quiet"], env, tmp_path)
    _wait_for(proc, lambda: any(p.name.startswith(".animation.") for p in run.iterdir()), "the partial file")
    encoders = _children(proc.pid)  # ffmpeg (or none: a GIF)
    _stopped(proc, signal.SIGTERM, "linkedftc animate")
    assert sorted(p.name for p in run.iterdir()) == before
    assert not _alive(encoders)


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process, from /proc (SymPy, pure Python, maps no library to wait for)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return 0.0
    fields = text[text.rindex(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@linux_only
@pytest.mark.slow
def test_sighup_during_a_derivation_leaves_the_folder_as_it_was(env, tmp_path):
    out = tmp_path / "gen"
    proc = _start(["derive", "--model", "friction", "--out", out], env, tmp_path)
    _wait_for(proc, lambda: _cpu_seconds(proc.pid) > 4.0, "4 s of derivation", timeout=180)  # past the imports
    _stopped(proc, signal.SIGHUP, "linkedftc derive")
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == []
