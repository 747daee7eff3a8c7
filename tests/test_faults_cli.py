"""Fault injection on the command line itself: Ctrl-C, a reader of stderr that leaves, a disk
that refuses the results.

SIGINT reaches ``python -m linkedftc simulate`` while NumPy loads, while CasADi loads, at
random moments after that, during a cold compile and during the run: the process exits 130
with the one line ``linkedftc simulate: interrupted`` — never a traceback — and leaves neither
a half-written output folder nor a damaged cache entry.  (The interpreter's own start, before
any linkedftc code runs, is outside the program and not tested.)  OS errors on the user's
disk print the path and the fix; a bug keeps its traceback.
"""

from __future__ import annotations

import errno
import os
import random
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import linkedftc.cli as cli
from linkedftc.loop.compiled import find_compiler

needs_proc = pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="reads /proc/PID/maps (Linux)")


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory) -> Path:
    """A cache holding the loop of paper-noise-free (compiled once for the file)."""
    folder = tmp_path_factory.mktemp("cli-cache")
    proc = subprocess.run([sys.executable, "-m", "linkedftc", "simulate", "paper-noise-free", "--duration", "0.01",
                           "--no-plots", "--quiet", "--out", folder.parent / "warm-out"],
                          env={**os.environ, "LINKEDFTC_CACHE": str(folder)}, capture_output=True, text=True,
                          timeout=180)
    assert proc.returncode == 0, proc.stderr
    return folder


def _start(args, cache: Path, cwd: Path, program=(sys.executable, "-m", "linkedftc")) -> subprocess.Popen:
    return subprocess.Popen([*program, *map(str, args)], cwd=cwd, env={**os.environ, "LINKEDFTC_CACHE": str(cache)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _wait_for(proc: subprocess.Popen, ready, timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while not ready():
        assert proc.poll() is None, f"finished before the moment to interrupt it: {proc.stderr.read()}"
        assert time.monotonic() - t0 < timeout, "the moment to interrupt never came"
        time.sleep(0.002)


def _mapped(proc: subprocess.Popen, fragment: str):
    def ready() -> bool:
        try:
            return fragment in Path(f"/proc/{proc.pid}/maps").read_text()
        except OSError:
            return False

    return ready


def _interrupted(proc: subprocess.Popen, out: Path) -> None:
    """SIGINT now; then exit 130, the one line, no traceback, nothing half-written."""
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    assert err.strip().splitlines() == ["linkedftc simulate: interrupted"], err
    assert not out.exists()
    assert not [p.name for p in out.parent.iterdir() if p.name.startswith(".")]


def _long_run(out: Path) -> list:
    return ["simulate", "paper-noise-free", "--duration", "2000", "--no-plots", "--quiet", "--out", out]


@needs_proc
@pytest.mark.parametrize("fragment", ["_multiarray_umath", "libcasadi"], ids=["numpy", "casadi"])
def test_ctrl_c_while_the_libraries_load(fragment, warm_cache, tmp_path):
    out = tmp_path / "out"
    proc = _start(_long_run(out), warm_cache, tmp_path)
    _wait_for(proc, _mapped(proc, fragment))
    _interrupted(proc, out)


@needs_proc
@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_ctrl_c_at_a_random_moment(seed, warm_cache, tmp_path):
    out = tmp_path / "out"
    proc = _start(_long_run(out), warm_cache, tmp_path)
    _wait_for(proc, _mapped(proc, "_multiarray_umath"))  # from here on the program's own code runs
    time.sleep(random.Random(seed).uniform(0.0, 1.5))
    _interrupted(proc, out)


@needs_proc
def test_ctrl_c_during_the_run(warm_cache, tmp_path):
    out = tmp_path / "out"
    proc = _start(_long_run(out), warm_cache, tmp_path)
    _wait_for(proc, _mapped(proc, "loop-"))  # the compiled loop is mapped: the time loop runs
    time.sleep(0.2)
    _interrupted(proc, out)


@needs_proc
def test_ctrl_c_from_the_installed_command(warm_cache, tmp_path):
    program = Path(sys.executable).with_name("linkedftc")
    if not program.exists():
        pytest.skip("no console script beside this interpreter")
    out = tmp_path / "out"
    proc = _start(_long_run(out), warm_cache, tmp_path, program=(str(program),))
    _wait_for(proc, _mapped(proc, "libcasadi"))
    _interrupted(proc, out)


@pytest.mark.skipif(find_compiler() is None, reason="needs a C compiler")
def test_ctrl_c_during_a_cold_compile_leaves_a_cache_that_works(tmp_path):
    cache, out = tmp_path / "cache", tmp_path / "out"
    proc = _start(_long_run(out), cache, tmp_path)
    _wait_for(proc, lambda: any(cache.glob("loop-*.lock")))  # the lock is taken just before compiling
    time.sleep(0.05)
    _interrupted(proc, out)
    assert not [p.name for p in cache.iterdir() if p.name.endswith(".tmp")]
    again = subprocess.run([sys.executable, "-m", "linkedftc", "simulate", "paper-noise-free", "--duration", "1",
                            "--no-plots", "--quiet", "--out", out], env={**os.environ, "LINKEDFTC_CACHE": str(cache)},
                           capture_output=True, text=True, timeout=180)
    assert again.returncode == 0 and "Traceback" not in again.stderr, again.stderr
    assert len(again.stderr.strip().splitlines()) <= 1  # at most the notice of a rebuilt entry
    assert (out / "trajectory.csv").is_file()


def test_ctrl_c_while_the_commands_load(monkeypatch, capsys):
    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert cli.main(["simulate", "paper"]) == 130
    assert capsys.readouterr().err == "linkedftc simulate: interrupted\n"
    assert cli.main(["--version"]) == 130
    assert capsys.readouterr().err == "linkedftc: interrupted\n"


def test_the_package_imports_without_numpy_or_casadi():
    code = ("import sys, linkedftc, linkedftc.cli\n"
            "assert not {'numpy', 'casadi'} & set(sys.modules), sorted(sys.modules)\n"
            "assert 'simulate' in dir(linkedftc) and 'sweep' in linkedftc.__all__\n"
            "from linkedftc import load_scenario, simulate\n"
            "assert linkedftc.simulate is simulate and callable(linkedftc.sweep) and linkedftc.SimulationResult\n"
            "try:\n    linkedftc.no_such_name\nexcept AttributeError as e:\n    print(e)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "module 'linkedftc' has no attribute 'no_such_name'\n"


# ---------------------------------------------------------------------- stderr whose reader left
def test_a_closed_stderr_does_not_stop_the_run(warm_cache, tmp_path):
    cache = tmp_path / "cache"
    shutil.copytree(warm_cache, cache)
    for so in cache.glob("loop-*.so"):
        so.write_bytes(b"")  # so that the run has a notice to print
    out = tmp_path / "out"
    proc = _start(["simulate", "paper-noise-free", "--duration", "1", "--no-plots", "--out", out], cache, tmp_path)
    proc.stderr.close()  # the reader leaves before the first line
    assert proc.wait(timeout=180) == 0
    assert (out / "trajectory.csv").is_file() and (out / "summary.json").is_file()


# ---------------------------------------------------------------------- a disk that refuses the results
def _cli(args, cache: Path, cwd: Path, prefix=()):
    return subprocess.run([*prefix, sys.executable, "-m", "linkedftc", *map(str, args)], cwd=cwd,
                          env={**os.environ, "LINKEDFTC_CACHE": str(cache)}, capture_output=True, text=True,
                          timeout=180)


def _one_line(proc) -> str:
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


def test_an_output_below_a_file(warm_cache, tmp_path):
    (tmp_path / "a-file").write_text("mine")
    proc = _cli(["simulate", "paper-noise-free", "--duration", "1", "--no-plots", "--quiet",
                 "--out", tmp_path / "a-file" / "out"], warm_cache, tmp_path)
    assert proc.returncode == 2
    line = _one_line(proc)
    assert line.startswith("linkedftc simulate: error: ") and "a-file" in line
    assert (tmp_path / "a-file").read_text() == "mine"


def _namespace_mount(tmp_path: Path, mount: str) -> list[str] | None:
    """A prefix that runs a command in a mount namespace where ``mount`` is done; None if impossible."""
    if shutil.which("unshare") is None:
        return None
    probe = subprocess.run(["unshare", "-m", "sh", "-c", f"{mount} && true"], capture_output=True)
    return ["unshare", "-m", "sh", "-c", f'{mount} && exec "$@"', "sh"] if probe.returncode == 0 else None


@pytest.mark.parametrize("fault", ["read-only", "disk-full"])
def test_a_disk_that_refuses_the_results(fault, warm_cache, tmp_path):
    folder = tmp_path / "disk"
    folder.mkdir()
    mount = (f"mount --bind {folder} {folder} && mount -o remount,bind,ro {folder}" if fault == "read-only"
             else f"mount -t tmpfs -o size=32k tmpfs {folder}")
    prefix = _namespace_mount(tmp_path, mount)
    if prefix is None:
        pytest.skip("no mount namespace (unshare -m) to make a read-only or a full disk")
    proc = _cli(["simulate", "paper-noise-free", "--duration", "20", "--no-plots", "--quiet", "--out", folder / "out"],
                warm_cache, tmp_path, prefix=prefix)
    # the command may catch the error itself or leave it to main(): one line naming it either way
    line = _one_line(proc)
    assert line.startswith("linkedftc simulate: error: ")
    if fault == "read-only":
        assert proc.returncode == 2
        assert str(folder) in line and "Read-only file system" in line
    else:
        assert proc.returncode in (1, 2)
        assert "No space left on device" in line
    assert list(folder.iterdir()) == []  # outside the namespace: nothing was written here


def _raising(exc: BaseException):
    def run(args):
        raise exc

    return run


def test_an_os_error_that_is_a_bug_keeps_its_traceback(monkeypatch):
    monkeypatch.setattr("linkedftc.commands.scenarios.run", _raising(OSError(errno.EBADF, "Bad file descriptor")))
    with pytest.raises(OSError, match="Bad file descriptor"):
        cli.main(["scenarios"])
    monkeypatch.setattr("linkedftc.commands.scenarios.run", _raising(ZeroDivisionError("a bug")))
    with pytest.raises(ZeroDivisionError):
        cli.main(["scenarios"])


def test_a_ctrl_c_inside_an_extension_is_an_interrupt(monkeypatch, capsys):
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise SystemError("<method 'get' of 'dict' objects> returned a result with an exception set")  # noqa: B904
    except SystemError as exc:
        wrapped = exc
    monkeypatch.setattr("linkedftc.commands.scenarios.run", _raising(wrapped))
    assert cli.main(["scenarios"]) == 130
    assert capsys.readouterr().err == "linkedftc scenarios: interrupted\n"


def test_an_os_error_on_the_disk_names_the_path_and_the_fix(monkeypatch, capsys):
    full = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "/data/run/trajectory.csv")
    monkeypatch.setattr("linkedftc.commands.simulate.run", _raising(full))
    assert cli.main(["simulate", "paper"]) == 1
    assert capsys.readouterr().err == ("linkedftc simulate: error: /data/run/trajectory.csv: No space left on device; "
                                       "free some space or write to another disk (--out DIR)\n")


FINALIZER_INTERRUPT = textwrap.dedent("""
    import sys, time
    import linkedftc.cli as cli
    import linkedftc.commands.scenarios as scenarios

    class Finalized:
        def __del__(self):
            raise KeyboardInterrupt  # as a Ctrl-C landing in a finalizer or weakref callback

    def run(args):
        Finalized()  # collected at once: Python can only report the interrupt as unraisable
        for _ in range(500):
            time.sleep(0.01)
        print("not interrupted")
        return 0

    scenarios.run = run
    sys.exit(cli.main(["scenarios"]))
""")


def test_a_ctrl_c_inside_a_finalizer_still_ends_the_command_in_one_line():
    proc = subprocess.run([sys.executable, "-c", FINALIZER_INTERRUPT], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 130, proc
    assert proc.stderr.strip() == "linkedftc scenarios: interrupted", proc.stderr
    assert "not interrupted" not in proc.stdout


def test_other_unraisable_exceptions_are_reported_as_usual(monkeypatch):
    from types import SimpleNamespace

    import linkedftc.cli as cli

    seen = []
    monkeypatch.setattr(sys, "__unraisablehook__", seen.append)
    report = SimpleNamespace(exc_type=ValueError, exc_value=ValueError("x"), exc_traceback=None, object=None,
                             err_msg=None)
    cli._redeliver_interrupts(report)
    assert seen == [report]


def test_a_ctrl_c_that_third_party_code_swallows_still_ends_the_command(monkeypatch, capsys):
    """NumPy's lazy import of numpy.random clears a KeyboardInterrupt raised inside it: the
    remembered SIGINT ends the command anyway, before anything is reported as done."""
    def run(args):
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            pass  # as the third-party code does
        print("finished")
        return 0

    monkeypatch.setattr("linkedftc.commands.scenarios.run", run)
    assert cli.main(["scenarios"]) == 130
    assert capsys.readouterr().err == "linkedftc scenarios: interrupted\n"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the watch is over
    monkeypatch.setattr("linkedftc.commands.scenarios.run", lambda args: 0)
    assert cli.main(["scenarios"]) == 0  # the next command starts with nothing remembered


EXEC_INTERRUPT = textwrap.dedent("""
    import linkedftc.cli as cli

    def main():
        try:
            exec("raise KeyboardInterrupt")  # a Ctrl-C inside a namedtuple's or dataclass's exec
        except KeyboardInterrupt:
            return 130
    cli.main = main
    raise SystemExit(cli.console_main())
""")


def test_an_interrupt_inside_exec_of_a_string_still_exits_130_under_dash_m(tmp_path):
    (tmp_path / "exec_interrupt.py").write_text(EXEC_INTERRUPT, encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "exec_interrupt"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=60, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert proc.returncode == 130, proc  # CPython alone would kill itself with SIGINT: -2


def test_a_ctrl_c_that_third_party_code_turns_into_another_error_is_an_interrupt(monkeypatch, capsys):
    """NumPy's import of its C part raises ImportError ("PyCapsule_Import could not import module
    'datetime'") when the Ctrl-C lands inside it: after a Ctrl-C, the error is that Ctrl-C."""
    def run(args):
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            raise ImportError('PyCapsule_Import could not import module "datetime"') from None

    monkeypatch.setattr("linkedftc.commands.scenarios.run", run)
    assert cli.main(["scenarios"]) == 130
    assert capsys.readouterr().err == "linkedftc scenarios: interrupted\n"
    monkeypatch.setattr("linkedftc.commands.scenarios.run", _raising(ImportError("a real bug")))
    with pytest.raises(ImportError, match="a real bug"):  # without a Ctrl-C it keeps its traceback
        cli.main(["scenarios"])
