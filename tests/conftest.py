"""Shared fixtures: the derivation is computed once per test session."""

from __future__ import annotations

import numpy as np
import pytest

PAPER_P = np.array([0.3, 0.3, 0.75, 0.75, 0.15, 0.15, 30.0, 30.0, 15.625, 15.625, 1.7])


@pytest.fixture(scope="session")
def nominal():
    from linkedftc.derivation.derive import derive

    return derive("nominal")


@pytest.fixture(scope="session")
def friction():
    from linkedftc.derivation.derive import derive

    return derive("friction")


@pytest.fixture(scope="session")
def paper_p() -> np.ndarray:
    return PAPER_P.copy()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20170627)


def random_parameters(rng: np.random.Generator, n: int = 11) -> np.ndarray:
    """Random positive physical parameters in the order of PARAMETERS (+ c1, c2 when n = 13)."""
    p = np.concatenate(
        [
            rng.uniform(0.05, 0.6, 2),  # a1 a2
            rng.uniform(0.2, 1.0, 2),  # b1 b2
            rng.uniform(0.05, 0.3, 2),  # r1 r2
            rng.uniform(5.0, 60.0, 2),  # m1 m2
            rng.uniform(0.5, 25.0, 2),  # Im1 Im2
            rng.uniform(0.5, 2.5, 1),  # d
        ]
    )
    return np.concatenate([p, rng.uniform(0.05, 2.0, n - 11)]) if n > 11 else p
