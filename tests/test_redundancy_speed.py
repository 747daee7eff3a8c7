"""The shortcuts that keep the numeric redundancy analysis (21) fast give the quantities they replace.

rho = sigma_2 / sigma_1 is computed from the 2x2 minors of Bbar's column pairs (evaluated once on
the grid) and, in a local search, from a plain-float Bbar; here both are checked against the SVD
of Bbar sigma evaluated with NumPy.  Speed is measured (docs/choices.md), not asserted.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from linkedftc.derivation.description import model as mdl
from linkedftc.derivation.reduction.redundancy import _numeric_table, _rho_of, _Sampled, all_patterns


def _svd_rho(m: np.ndarray) -> np.ndarray:
    s = np.linalg.svd(m, compute_uv=False)
    return s[..., -1] / s[..., 0]


def _gram_rho(m: np.ndarray) -> np.ndarray:
    x, y = m[:, 0, :], m[:, 1, :]
    det = sum((x[:, i] * y[:, j] - x[:, j] * y[:, i]) ** 2 for i, j in itertools.combinations(range(m.shape[2]), 2))
    return _rho_of(np.sum(x * x, 1), np.sum(x * y, 1), np.sum(y * y, 1), det)


@pytest.mark.parametrize("k", [2, 3, 5, 8])
def test_rho_from_minors_is_the_svd_ratio(rng, k):
    m = rng.normal(size=(500, 2, k)) * rng.uniform(0.1, 10, size=(500, 1, k))
    assert np.allclose(_gram_rho(m), _svd_rho(m), rtol=1e-12, atol=0)


def test_rho_from_minors_is_accurate_near_rank_one(rng):
    """sigma_2 / sigma_1 = 1e-10 exactly by construction, and 0 for a rank-1 or zero matrix:
    forming a c - b^2 would lose it (error ~ 1e-8), the sum of squared minors keeps it."""
    for k in (2, 4, 8):
        u, _ = np.linalg.qr(rng.normal(size=(2, 2)))
        v, _ = np.linalg.qr(rng.normal(size=(k, 2)))
        m = (u @ np.diag([3.0, 3e-10]) @ v.T)[None]
        assert _gram_rho(m)[0] == pytest.approx(1e-10, rel=1e-5)
        rank1 = np.outer([0.6, -0.8], rng.normal(size=k))[None]
        assert _gram_rho(rank1)[0] < 1e-15
    assert _gram_rho(np.zeros((1, 2, 3)))[0] == 0.0


def test_grid_and_point_rho_agree_with_the_svd(nominal):
    """On the paper's chain: rho of every pattern at grid points, from the stored minors (grid) and
    from the plain-float Bbar (one point), against the SVD of the NumPy-evaluated Bbar sigma."""
    bbar = _Sampled(nominal["Bbar"], mdl.MODELS["nominal"])
    idx = np.arange(0, len(bbar.grid), 97)
    mats = bbar.matrices(bbar.grid[idx])
    for sigma in all_patterns(4):
        cols = [j for j, s in enumerate(sigma) if s]
        if len(cols) < 2:
            continue
        want = _svd_rho(mats[:, :, cols])
        point = bbar.rank_of(cols)
        assert np.allclose(bbar.grid_rho(cols)[idx], want, rtol=1e-10, atol=1e-15), sigma
        assert np.allclose([point(bbar.grid[i]) for i in idx], want, rtol=1e-10, atol=1e-15), sigma


def test_a_healthy_wheel_more_never_lowers_the_rank(nominal):
    """rank(Bbar sigma) is monotone in sigma: in the numeric table a superset of an ``always``
    pattern is ``always`` and a subset of a ``never`` pattern is ``never``."""
    table = {r.sigma: r.compensable for r in _numeric_table(nominal["Bbar"], mdl.MODELS["nominal"], all_patterns(4))}
    for s, t in itertools.permutations(table, 2):
        if all(a >= b for a, b in zip(s, t, strict=True)):  # s has every healthy wheel of t
            assert not (table[t] == "always" and table[s] != "always"), (s, t)
            assert not (table[s] == "never" and table[t] != "never"), (s, t)
