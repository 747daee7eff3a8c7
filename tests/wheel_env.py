"""A fresh virtual environment with only the built wheel: what a stranger gets from ``pip install``.

Shared by test_wheel.py and test_cluster.py and built once per test process
(:func:`installed_wheel`): the working tree is copied (tracked and untracked, not ignored
files, so no stale ``build/``), the wheel is built from the copy, and a venv in a temporary
folder gets it with its dependencies.  The venv never sees the checkout: no PYTHONPATH, no
editable hook, every command runs from an empty folder with a clean environment.

Offline-friendly: dependencies come from a local wheelhouse (``$LINKEDFTC_WHEELHOUSE``,
default ``~/.cache/linkedftc-test-wheelhouse``) filled from PyPI the first time only.  Before
the ``[derive,dask]`` extras go in, the bare install's answers to the commands that need them
are recorded, so the tests can check the hints a user without SymPy or Dask gets.
"""

from __future__ import annotations

import functools
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
WHEELHOUSE = Path(os.environ.get("LINKEDFTC_WHEELHOUSE", Path.home() / ".cache" / "linkedftc-test-wheelhouse"))
PIP_TIMEOUT = 900  # s; the first fill of the wheelhouse downloads ~150 MB
RUN_TIMEOUT = 300  # s; any single linkedftc command (a first compile takes tens of seconds)


@dataclass
class WheelEnv:
    root: Path
    wheel: Path
    venv: Path
    cache: Path
    timings: dict = field(default_factory=dict)
    bare: dict = field(default_factory=dict)  # command -> CompletedProcess, before the extras

    @property
    def bin(self) -> Path:
        return self.venv / "bin"

    def env(self, **extra: str) -> dict[str, str]:
        """A clean environment: the venv first on PATH, nothing that points at the checkout."""
        path = [str(self.bin)] + [p for p in os.environ.get("PATH", "").split(os.pathsep)
                                  if p and not p.startswith(str(ROOT))]
        env = {"PATH": os.pathsep.join(path), "HOME": os.environ.get("HOME", str(self.root)),
               "LANG": "C.UTF-8", "LINKEDFTC_CACHE": str(self.cache), "MPLBACKEND": "Agg",
               "MPLCONFIGDIR": str(self.root / "mpl"), "TMPDIR": os.environ.get("TMPDIR", "/tmp")}
        env.update(extra)
        return env

    def empty_folder(self, name: str) -> Path:
        folder = self.root / "work" / name
        folder.mkdir(parents=True)
        return folder

    def run(self, *args: str, cwd: Path, timeout: float = RUN_TIMEOUT, **env: str) -> subprocess.CompletedProcess:
        """``linkedftc ARGS`` (the console script of the venv) from ``cwd``."""
        return subprocess.run([str(self.bin / "linkedftc"), *args], cwd=cwd, env=self.env(**env),
                              capture_output=True, text=True, timeout=timeout)

    def python(self, code: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
        return subprocess.run([str(self.bin / "python"), "-c", code], cwd=cwd, env=self.env(),
                              capture_output=True, text=True, timeout=timeout)


def _pip(*args: str, python: str = sys.executable) -> subprocess.CompletedProcess:
    return subprocess.run([python, "-m", "pip", "--disable-pip-version-check", *args],
                          capture_output=True, text=True, timeout=PIP_TIMEOUT)


def copy_working_tree(dest: Path) -> Path:
    """The files git would commit now (tracked and untracked, not ignored) into ``dest``."""
    listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                            capture_output=True, text=True, timeout=60, check=True).stdout.split("\0")
    for rel in filter(None, listed):
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    return dest


def _offline(*args: str, python: str = sys.executable) -> subprocess.CompletedProcess:
    return _pip(*args, "--no-index", "--find-links", str(WHEELHOUSE), python=python)


def _fill_wheelhouse(*requirements: str) -> None:
    WHEELHOUSE.mkdir(parents=True, exist_ok=True)
    res = _pip("download", "--dest", str(WHEELHOUSE), *requirements)
    for copy in WHEELHOUSE.glob("linkedftc-*.whl"):  # the wheel under test is always the fresh one
        copy.unlink()
    if res.returncode != 0:
        tail = (res.stderr.strip().splitlines() or ["?"])[-1]
        pytest.skip(f"the wheel's dependencies are neither in {WHEELHOUSE} nor downloadable from PyPI ({tail})")


def _retrying(step, fill: tuple[str, ...]) -> subprocess.CompletedProcess:
    """Run ``step`` offline; if the wheelhouse lacks something, fill it from PyPI once and retry."""
    res = step()
    if res.returncode != 0:
        _fill_wheelhouse(*fill)
        res = step()
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return res


@functools.cache
def installed_wheel(root: Path) -> WheelEnv:
    """Build the wheel, install it bare, record the bare answers, then add [derive,dask]."""
    t0 = time.perf_counter()
    src = copy_working_tree(root / "src-copy")
    dist = root / "dist"
    _retrying(lambda: _offline("wheel", str(src), "--no-deps", "--wheel-dir", str(dist)), ("setuptools>=77",))
    wheel = next(dist.glob("linkedftc-*.whl"))
    t1 = time.perf_counter()
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = str(venv / "bin" / "python")
    we = WheelEnv(root=root, wheel=wheel, venv=venv, cache=root / "cache")
    _retrying(lambda: _offline("--python", python, "install", str(wheel)), (f"{wheel}[derive,dask]",))
    t2 = time.perf_counter()
    bare_dir = we.empty_folder("bare")
    we.bare["verify"] = we.run("verify", cwd=bare_dir)
    we.bare["derive"] = we.run("derive", "--out", "gen", cwd=bare_dir)
    we.bare["sweep-dask"] = we.run("sweep", "paper-gains", "--scheduler", "tcp://127.0.0.1:9", "--out", "s",
                                   cwd=bare_dir)
    we.bare["leftovers"] = sorted(p.name for p in bare_dir.iterdir())
    _retrying(lambda: _offline("--python", python, "install", f"{wheel}[derive,dask]"), (f"{wheel}[derive,dask]",))
    we.timings = {"build wheel": t1 - t0, "install bare": t2 - t1, "install extras": time.perf_counter() - t2}
    return we
