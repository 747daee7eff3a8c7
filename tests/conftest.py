"""Shared fixtures: the derivation is computed once per test session; one cache of compiled loops."""

from __future__ import annotations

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


_DERIVED: dict = {}


@pytest.fixture(scope="session")
def derived():
    """``derived(name)``: the model's derivation, computed once per test session."""
    from linkedftc.derivation.derive import derive

    def get(name: str):
        if name not in _DERIVED:
            _DERIVED[name] = derive(name)
        return _DERIVED[name]

    return get


@pytest.fixture(scope="session")
def nominal(derived):
    return derived("nominal")


@pytest.fixture(scope="session")
def friction(derived):
    return derived("friction")


@pytest.fixture(scope="session")
def paper_sections(nominal):
    """The paper check of the nominal derivation, by section (verify.run_sections), computed once
    for test_verify.py and test_verify_render.py (about 15 s)."""
    from linkedftc.derivation.checks.paper import verify

    return verify.run_sections(nominal)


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
def loop_cache(tmp_path_factory) -> Path:
    """The session's cache of compiled loops, shared by every test that runs the loop."""
    folder = tmp_path_factory.getbasetemp() / "linkedftc-cache"
    folder.mkdir(exist_ok=True)
    return folder


@pytest.fixture(scope="session", autouse=True)
def _session_loop_cache(loop_cache):
    """LINKEDFTC_CACHE -> loop_cache for the whole session (and the processes it starts): no
    test compiles into the user's ~/.cache; a test that needs another cache sets its own."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("LINKEDFTC_CACHE", str(loop_cache))
        yield
