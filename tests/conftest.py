"""Shared fixtures: the derivation is computed once per test session."""

from __future__ import annotations

import numpy as np
import pytest

PAPER_P = np.array([0.3, 0.3, 0.75, 0.75, 0.15, 0.15, 30.0, 30.0, 15.625, 15.625, 1.7])


@pytest.fixture(scope="session")
def nominal():
    from derivation.derive import derive

    return derive("nominal")


@pytest.fixture(scope="session")
def friction():
    from derivation.derive import derive

    return derive("friction")


@pytest.fixture(scope="session")
def paper_p() -> np.ndarray:
    return PAPER_P.copy()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20170627)
