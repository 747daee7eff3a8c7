"""Fault injection on the cache of compiled loops: it heals.

Each test damages a copy of one warm cache entry (``loop-<key>.so`` and its record
``loop-<key>.json``) in a folder of its own — cut short, emptied, garbled, replaced by another
library, its record lost, garbled or from another key — and runs a short simulation: the
entry is rebuilt with one notice and the result is the one of the undamaged entry.  A cache
that cannot be written (below a file, a read-only mount) still runs, with one notice; two
processes that build the same cold entry at once both succeed and compile it once; a sweep
worker installs the library it receives through the same checked write.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import linkedftc.loop.cache as loop_cache
import linkedftc.loop.compiled as compiled
from linkedftc.batch.runner import _loop_for
from linkedftc.loop.cache import verify_entry
from linkedftc.loop.compiled import CompiledLoop, VirtualMachineLoop, find_compiler, get_loop, worker_loop
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.loop_inputs import loop_structure
from linkedftc.scenarios.scenario import load_scenario

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="needs a C compiler")


@pytest.fixture(autouse=True)
def _fresh_process_state(monkeypatch):
    """Each test as a fresh process: no temporary folder or notice left by an earlier one."""
    monkeypatch.setattr(loop_cache, "_PRIVATE", {})


@contextlib.contextmanager
def _cache(folder: Path):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("LINKEDFTC_CACHE", str(folder))
        yield folder


def _scenario():
    return load_scenario("paper-noise-free").with_overrides({"duration": 1.0})


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """One cold compile for the whole file: the entry's files, its key and the reference run."""
    folder = tmp_path_factory.mktemp("warm-cache")
    with _cache(folder):
        sc = _scenario()
        loop = get_loop(loop_structure(sc))
        assert isinstance(loop, CompiledLoop)
        ref = simulate(sc, progress=False, loop=loop)
    key = loop_cache.ENTRY_NAME.fullmatch(loop.path.name).group(1)
    return {"so": loop.path, "record": loop.path.with_suffix(".json"), "key": key, "ref": ref}


@pytest.fixture(scope="module")
def foreign_library(tmp_path_factory) -> Path:
    """A real shared library that is not a compiled loop (it has no lf_run)."""
    folder = tmp_path_factory.mktemp("foreign")
    (folder / "other.c").write_text("int other(void) { return 42; }\n")
    subprocess.run([find_compiler(), "-shared", "-fPIC", "other.c", "-o", "other.so"], cwd=folder, check=True)
    return folder / "other.so"


def _copy_warm(warm, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(warm["so"], folder)
    shutil.copy(warm["record"], folder)
    return folder / warm["so"].name


def _same_run(res, ref) -> None:
    assert res.backend == "compiled C"
    assert res.steps == ref.steps and res.status == ref.status
    assert np.array_equal(res.logs, ref.logs) and np.array_equal(res.events, ref.events)


def _lines(text: str) -> list[str]:
    """The lines of stderr but the notices (a 1-s run of paper-noise-free says its failures never happen)."""
    return [line for line in text.strip().splitlines() if line and ": notice: " not in line]


def _truncate(so, warm, foreign):
    so.write_bytes(so.read_bytes()[: so.stat().st_size // 2])


def _zero(so, warm, foreign):
    so.write_bytes(b"")


def _garble(so, warm, foreign):
    data = bytearray(so.read_bytes())
    data[len(data) // 3: len(data) // 3 + 64] = bytes(64)
    so.write_bytes(bytes(data))


def _foreign(so, warm, foreign):
    shutil.copy(foreign, so)


def _no_record(so, warm, foreign):
    so.with_suffix(".json").unlink()


def _garbled_record(so, warm, foreign):
    so.with_suffix(".json").write_text('{"key": "')


def _record_of_another_key(so, warm, foreign):
    record = json.loads(so.with_suffix(".json").read_text())
    so.with_suffix(".json").write_text(json.dumps({**record, "key": "0" * 24}))


def _record_of_another_size(so, warm, foreign):
    record = json.loads(so.with_suffix(".json").read_text())
    so.with_suffix(".json").write_text(json.dumps({**record, "size": record["size"] + 1}))


DAMAGE = [_truncate, _zero, _garble, _foreign, _no_record, _garbled_record, _record_of_another_key,
          _record_of_another_size]


@pytest.mark.parametrize("damage", DAMAGE, ids=[d.__name__.strip("_") for d in DAMAGE])
def test_a_damaged_entry_is_rebuilt_with_one_notice(damage, warm, foreign_library, tmp_path, capsys):
    so = _copy_warm(warm, tmp_path / "cache")
    damage(so, warm, foreign_library)
    assert verify_entry(so, warm["key"])[0] not in (None, "missing")
    with _cache(tmp_path / "cache"):
        res = simulate(_scenario(), progress=False)
        first = _lines(capsys.readouterr().err)
        _same_run(res, warm["ref"])
        assert len(first) == 1, first
        assert "damaged" in first[0] and str(so) in first[0] and "rebuilt" in first[0]
        assert verify_entry(so, warm["key"])[0] is None  # healed for good: the next run is silent
        assert so.read_bytes() == warm["so"].read_bytes()
        simulate(_scenario(), progress=False)
        assert capsys.readouterr().err == ""
    assert not [p.name for p in so.parent.iterdir() if p.name.endswith(".tmp")]


def test_a_warm_entry_loads_without_a_notice(warm, tmp_path, capsys):
    so = _copy_warm(warm, tmp_path / "cache")
    mtime = so.stat().st_mtime_ns
    with _cache(tmp_path / "cache"):
        _same_run(simulate(_scenario(), progress=False), warm["ref"])
    assert capsys.readouterr().err == "" and so.stat().st_mtime_ns == mtime


def test_a_library_the_loader_refuses_is_rebuilt(warm, foreign_library, tmp_path, capsys):
    # A foreign library with a forged record that matches it passes the check: the loader
    # (no lf_run) refuses it; the entry is rebuilt, and loaded under another name.
    so = _copy_warm(warm, tmp_path / "cache")
    loop_cache.install_entry(so, warm["key"], foreign_library.read_bytes())
    assert verify_entry(so, warm["key"])[0] is None
    with _cache(tmp_path / "cache"):
        res = simulate(_scenario(), progress=False)
    err = _lines(capsys.readouterr().err)
    _same_run(res, warm["ref"])
    assert len(err) == 1 and "loader refused" in err[0] and "rebuilt" in err[0], err
    assert so.read_bytes() == warm["so"].read_bytes() and verify_entry(so, warm["key"])[0] is None


def test_a_loader_that_always_refuses_falls_back_to_the_virtual_machine(warm, tmp_path, monkeypatch, capsys):
    _copy_warm(warm, tmp_path / "cache")

    def refuse(*args, **kwargs):
        raise OSError("file too short")

    monkeypatch.setattr(compiled, "CompiledLoop", refuse)
    with _cache(tmp_path / "cache"):
        loop = get_loop(loop_structure(_scenario()))
    err = _lines(capsys.readouterr().err)
    assert isinstance(loop, VirtualMachineLoop)
    assert len(err) == 2, err  # the rebuild, then the fallback
    assert "rebuilt" in err[0] and "virtual machine" in err[1] and "file too short" in err[1]


# ---------------------------------------------------------------------- a cache that cannot be written
def test_a_cache_below_a_file_runs_from_a_temporary_folder(warm, tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    with _cache(blocker / "cache"):
        res = simulate(_scenario(), progress=False)
        err = _lines(capsys.readouterr().err)
        _same_run(res, warm["ref"])
        assert len(err) == 1, err
        assert str(blocker / "cache") in err[0] and "cannot be written" in err[0] and "LINKEDFTC_CACHE" in err[0]
        assert not str(res.to_csv(tmp_path / "t.csv")).startswith(str(blocker))
        simulate(_scenario(), progress=False)  # the same process reuses its temporary entry, silently
        assert capsys.readouterr().err == ""
    assert blocker.read_text() == "not a folder"


def _cli(args, env, **kw):
    return subprocess.run([sys.executable, "-m", "linkedftc", *map(str, args)], env=env, capture_output=True,
                          text=True, timeout=180, **kw)


def _simulate_args(out: Path) -> list:
    return ["simulate", "paper-noise-free", "--duration", "1", "--no-plots", "--quiet", "--out", out]


def test_the_temporary_folder_is_removed_at_exit(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "LINKEDFTC_CACHE": str(blocker / "cache"), "TMPDIR": str(tmp)}
    proc = _cli(_simulate_args(tmp_path / "out"), env)
    assert proc.returncode == 0, proc.stderr
    assert len(_lines(proc.stderr)) == 1 and "LINKEDFTC_CACHE" in proc.stderr
    assert (tmp_path / "out" / "trajectory.csv").is_file()
    assert list(tmp.iterdir()) == []


def _read_only_mount_works(folder: Path) -> bool:
    if shutil.which("unshare") is None or shutil.which("mount") is None:
        return False
    probe = subprocess.run(["unshare", "-m", "sh", "-c",
                            f"mount --bind {folder} {folder} && mount -o remount,bind,ro {folder} && "
                            f"! touch {folder}/probe 2>/dev/null"], capture_output=True)
    return probe.returncode == 0


@pytest.mark.parametrize("damaged", [False, True], ids=["warm", "damaged"])
def test_a_read_only_cache(damaged, warm, tmp_path):
    # root ignores file permissions: a read-only bind mount (in a mount namespace of its own)
    # is what refuses a write for everyone.
    so = _copy_warm(warm, tmp_path / "cache")
    if not _read_only_mount_works(tmp_path / "cache"):
        pytest.skip("no mount namespace to make a read-only folder (unshare -m)")
    if damaged:
        _truncate(so, warm, None)
    folder = tmp_path / "cache"
    out = tmp_path / "out"
    script = (f"mount --bind {folder} {folder} && mount -o remount,bind,ro {folder} && "
              f"exec {sys.executable} -m linkedftc simulate paper-noise-free --duration 1 --no-plots --quiet "
              f"--out {out}")
    proc = subprocess.run(["unshare", "-m", "sh", "-c", script], env={**os.environ, "LINKEDFTC_CACHE": str(folder)},
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    assert (out / "trajectory.csv").is_file()
    err = _lines(proc.stderr)
    if damaged:  # one line says both: what is wrong with the entry, and why it stays so
        assert len(err) == 1, err
        assert "damaged" in err[0] and "Read-only file system" in err[0] and "LINKEDFTC_CACHE" in err[0]
    else:  # a valid entry is loaded from a read-only cache without a word
        assert err == []
    assert sorted(p.name for p in folder.iterdir()) == sorted([so.name, so.with_suffix(".json").name])


@pytest.mark.parametrize("damaged", [False, True], ids=["cold", "damaged"])
def test_a_full_disk_under_the_cache(damaged, warm, tmp_path):
    # a 16 KiB file system takes the lock file but not the 40 KiB library: ENOSPC mid-write
    folder, out, spare = tmp_path / "cache", tmp_path / "out", tmp_path / "spare"
    folder.mkdir()
    mount = f"mount -t tmpfs -o size=16k tmpfs {folder}"
    if shutil.which("unshare") is None or subprocess.run(["unshare", "-m", "sh", "-c", mount]).returncode != 0:
        pytest.skip("no mount namespace (unshare -m) to make a full disk")
    if damaged:  # a stub of the entry, cut to 1 KiB, with its record
        _copy_warm(warm, spare).write_bytes(warm["so"].read_bytes()[:1024])
    fill = f"cp {spare}/* {folder}/ && " if damaged else ""
    script = (f"{mount} && {fill}{sys.executable} -m linkedftc simulate paper-noise-free --duration 1 --no-plots "
              f"--quiet --out {out} && ls -a {folder}")
    proc = subprocess.run(["unshare", "-m", "sh", "-c", script], env={**os.environ, "LINKEDFTC_CACHE": str(folder)},
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    err = _lines(proc.stderr)
    assert len(err) == 1 and "No space left on device" in err[0] and "LINKEDFTC_CACHE" in err[0], err
    assert ("damaged" in err[0]) == damaged
    assert (out / "trajectory.csv").is_file()
    assert not [n for n in proc.stdout.split() if n.endswith(".tmp")]  # no partial write left behind


# ---------------------------------------------------------------------- two processes, one cold entry
BUILDER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    import linkedftc.loop.compiled as compiled
    from linkedftc.scenarios.scenario import load_scenario
    from linkedftc.scenarios.loop_inputs import loop_structure
    from linkedftc.runs.simulation import simulate

    go, log = Path(sys.argv[1]), Path(sys.argv[2])
    real = compiled._codegen_and_compile
    def counted(*args):
        with log.open("a") as fh:
            fh.write("built\\n")
        return real(*args)
    compiled._codegen_and_compile = counted
    sc = load_scenario("paper-noise-free").with_overrides({"duration": 1.0})
    st = loop_structure(sc)
    while not go.exists():
        time.sleep(0.005)
    loop = compiled.get_loop(st)
    res = simulate(sc, progress=False, loop=loop)
    print(loop.backend, res.steps, float(res.logs[-1, 0]).hex())
""")


def test_two_processes_building_one_cold_entry(warm, tmp_path):
    cache, go, log = tmp_path / "cache", tmp_path / "go", tmp_path / "builds.log"
    env = {**os.environ, "LINKEDFTC_CACHE": str(cache)}
    procs = [subprocess.Popen([sys.executable, "-c", BUILDER, str(go), str(log)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    go.touch()
    outs = [p.communicate(timeout=180) for p in procs]
    for p, (_, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err
        assert err == ""  # a cold entry is built without a notice
    ref = warm["ref"]
    assert [o for o, _ in outs] == [f"compiled C {ref.steps} {float(ref.logs[-1, 0]).hex()}\n"] * 2
    assert log.read_text() == "built\n"  # the lock: the second process loaded what the first built
    assert verify_entry(cache / warm["so"].name, warm["key"])[0] is None


# ---------------------------------------------------------------------- sweep workers
def test_a_worker_installs_the_library_it_receives(warm, tmp_path, capsys):
    st, name, data = loop_structure(_scenario()), warm["so"].name, warm["so"].read_bytes()
    sha = json.loads(warm["record"].read_text())["sha256"]
    with _cache(tmp_path / "worker-cache"):
        loop = _loop_for(st, name, (data, sha))
        assert isinstance(loop, CompiledLoop) and loop.sha256 == sha
        assert loop.path == tmp_path / "worker-cache" / name
        assert verify_entry(loop.path, warm["key"])[0] is None
        _same_run(simulate(_scenario(), progress=False, loop=loop), warm["ref"])
    assert capsys.readouterr().err == ""


def test_a_worker_reinstalls_a_damaged_entry_from_the_bytes(warm, tmp_path, capsys):
    so = _copy_warm(warm, tmp_path / "worker-cache")
    _truncate(so, warm, None)
    with _cache(tmp_path / "worker-cache"):
        loop = worker_loop(loop_structure(_scenario()), so.name, warm["so"].read_bytes())  # bare bytes work too
    err = _lines(capsys.readouterr().err)
    assert isinstance(loop, CompiledLoop) and so.read_bytes() == warm["so"].read_bytes()
    assert len(err) == 1 and "damaged" in err[0], err


def test_a_worker_refuses_bytes_that_do_not_match_their_hash(warm, tmp_path, capsys):
    data = bytearray(warm["so"].read_bytes())
    data[100] ^= 0xFF
    sha = json.loads(warm["record"].read_text())["sha256"]
    with _cache(tmp_path / "worker-cache"):
        loop = worker_loop(loop_structure(_scenario()), warm["so"].name, (bytes(data), sha))
    err = _lines(capsys.readouterr().err)
    assert len(err) == 1 and "do not match their SHA-256" in err[0], err
    # the worker built its own loop instead: the same library as the parent's
    assert isinstance(loop, CompiledLoop) and loop.path.read_bytes() == warm["so"].read_bytes()


def test_a_worker_without_bytes_builds_a_missing_entry(warm, tmp_path, capsys):
    with _cache(tmp_path / "worker-cache"):
        loop = worker_loop(loop_structure(_scenario()), warm["so"].name, None)
    assert isinstance(loop, CompiledLoop) and loop.path == tmp_path / "worker-cache" / warm["so"].name
    assert capsys.readouterr().err == ""


def test_a_worker_rejects_a_name_that_is_no_cache_entry(warm):
    with pytest.raises(RuntimeError, match="not the name of a compiled loop"):
        worker_loop(loop_structure(_scenario()), "../../etc/passwd", warm["so"].read_bytes())


@pytest.mark.parametrize("entry", ["files", "chain", "measured_signals"])
def test_the_key_changes_with_the_generated_model(monkeypatch, entry):
    """A regenerated model (another SHA-256 of a generated file, another chain) gets another
    entry: the key covers every entry of the manifest that shapes the step."""
    import dataclasses

    st = loop_structure(_scenario())
    key = compiled.structure_key(st, "cc")
    real = compiled.load_model(st.model)
    manifest = json.loads(json.dumps(real.manifest))
    if entry == "files":
        manifest["files"]["eta_dot.casadi"] = "0" * 64
    elif entry == "chain":
        manifest["chain"]["kinematic_law_reason"] += "."
    else:
        manifest["measured_signals"] = manifest["measured_signals"][::-1]
    monkeypatch.setattr(compiled, "load_model", lambda model: dataclasses.replace(real, manifest=manifest))
    assert compiled.structure_key(st, "cc") != key
    monkeypatch.setattr(compiled, "load_model", lambda model: real)
    assert compiled.structure_key(st, "cc") == key
