"""Shared fixtures: each derivation (and the paper check) is computed once per test run, one cache of
compiled loops; the processes of a run (pytest-xdist's workers) share both, so no worker derives a
model or compiles a loop that another has already (docs/choices.md, "The default test run's time")."""

from __future__ import annotations

import os
import pickle
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

PAPER_P = np.array([0.3, 0.3, 0.75, 0.75, 0.15, 0.15, 30.0, 30.0, 15.625, 15.625, 1.7])


#: Shipped models whose derivation takes more than ~10 s here: their tests are marked slow
#: (nominal and friction keep every model check in the default run).
SLOW_MODELS = frozenset({"offset-hitch", "chain-3", "chain-4", "massive-link", "friction-per-wheel", "offset-chain-3"})


def shipped_models(*, fast_only: bool = False) -> list:
    """Every shipped model derived in closed form as a pytest parameter, the slow-to-derive ones marked slow
    (the structured route's models, e.g. chain-10, have no SymPy closed forms to compare: test_chain10.py and
    test_structured_route.py check them)."""
    from linkedftc.derivation.derive import route_of
    from linkedftc.derivation.description.model import MODELS

    return [pytest.param(m, marks=pytest.mark.slow) if m in SLOW_MODELS else m
            for m in MODELS if not (fast_only and m in SLOW_MODELS) and route_of(MODELS[m]) == "closed form"]


def _run_folder(tmp_path_factory) -> Path:
    """The folder every process of this test run shares: under pytest-xdist each worker's basetemp
    is a folder of the controller's (``popen-gw0``, ...), so its parent; else this process's basetemp."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@pytest.fixture(scope="session")
def shared_folder(tmp_path_factory) -> Path:
    """A folder of this test run's, shared by its processes (derivations, the paper check, loops)."""
    return _run_folder(tmp_path_factory)


def _computed_once(path: Path, compute: Callable[[], object]) -> object:
    """``compute()``, pickled at ``path`` by the first process of the run that asks, loaded by the
    others (waiting for it under ``path``.lock meanwhile)."""
    from linkedftc.locks import FileLock

    with FileLock(path.with_suffix(".lock")) as lock:
        lock.acquire(wait=True)
        if path.exists():
            return pickle.loads(path.read_bytes())
        value = compute()
        tmp = path.with_suffix(".part")
        tmp.write_bytes(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        tmp.replace(path)
        return value


_DERIVED: dict = {}


@pytest.fixture(scope="session")
def derived(shared_folder):
    """``derived(name)``: the model's derivation, computed once per test run: the first process that
    asks derives it (``derive(name)``, identities checked) and keeps it in the run's own derivation
    cache (``derivation_cache.obtain``, its lock and pickle); the other processes load it from there."""
    from linkedftc.derivation.derive import derive
    from linkedftc.derivation.description.model import MODELS
    from linkedftc.derivation.emission import derivation_cache

    folder = shared_folder / "derivations"

    def get(name: str):
        if name not in _DERIVED:
            with pytest.MonkeyPatch.context() as mp:  # the run's folder, not the session's loop cache
                mp.setenv("LINKEDFTC_CACHE", str(folder))
                got = derivation_cache.obtain(MODELS[name], lambda: derive(name))
            _DERIVED[name] = got.derived
        return _DERIVED[name]

    return get


@pytest.fixture(scope="session")
def nominal(derived):
    return derived("nominal")


@pytest.fixture(scope="session")
def friction(derived):
    return derived("friction")


@pytest.fixture(scope="session")
def paper_sections(derived, shared_folder):
    """The paper check of the nominal derivation, by section (verify.run_sections), computed once per
    test run for test_verify.py and test_verify_render.py (about 15 s), which may run in two processes."""
    from linkedftc.derivation.checks.paper import verify

    return _computed_once(shared_folder / "paper-sections.pickle", lambda: verify.run_sections(derived("nominal")))


@pytest.fixture(scope="session")
def paper_p() -> np.ndarray:
    return PAPER_P.copy()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20170627)


#: Sampling range of the paper's parameters, by name without the robot's number.
_RANGES = {"a": (0.05, 0.6), "b": (0.2, 1.0), "r": (0.05, 0.3), "m": (5.0, 60.0), "Im": (0.5, 25.0),
           "d": (0.5, 2.5)}


def random_parameters(rng: np.random.Generator, model: str = "nominal") -> np.ndarray:
    """Random admissible parameters of ``model`` in the order of its p (its declarations): the
    paper's in the ranges above, any other in (0.05, 2) (or (-2, 2) when its bound is ``real``)."""
    from linkedftc.derivation.description.model import MODELS

    def sample(p) -> float:
        lo, hi = _RANGES.get(p.name.rstrip("0123456789"), (-2.0, 2.0) if p.bound == "real" else (0.05, 2.0))
        return float(rng.uniform(lo, hi))

    return np.array([sample(p) for p in MODELS[model].declarations])


@pytest.fixture(scope="session")
def loop_cache(shared_folder) -> Path:
    """The test run's cache of compiled loops, shared by every test that runs the loop and by every
    process of the run (the cache is lock-protected: a loop is compiled once per run, as in CI)."""
    folder = shared_folder / "linkedftc-cache"
    folder.mkdir(exist_ok=True)
    return folder


@pytest.fixture(scope="session", autouse=True)
def _session_loop_cache(loop_cache):
    """LINKEDFTC_CACHE -> loop_cache for the whole session (and the processes it starts): no
    test compiles into the user's ~/.cache; a test that needs another cache sets its own."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("LINKEDFTC_CACHE", str(loop_cache))
        yield


@pytest.fixture
def main_here(monkeypatch, capsys):
    """``main_here(*args, cwd=None)``: ``linkedftc ARGS`` run in this process (``linkedftc.cli.main``,
    argparse's exits included, in ``cwd`` if given), as a ``CompletedProcess`` (returncode, stdout,
    stderr) like the subprocess's.  For tests of what a command says, exits with and writes: the same
    code path without an interpreter's start and imports (~1 s each); what only a process shows
    (signals, the interpreter's exit) keeps its subprocess tests, and each file that moved keeps a few."""
    import subprocess

    from linkedftc.cli import main

    def run(*args, cwd: Path | None = None) -> subprocess.CompletedProcess:
        argv = [str(a) for a in args]
        with monkeypatch.context() as mp:
            if cwd is not None:
                mp.chdir(cwd)
            capsys.readouterr()
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse's usage errors, --help and --version
                code = exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 1
            out, err = capsys.readouterr()
        return subprocess.CompletedProcess(["linkedftc", *argv], code, out, err)

    return run
