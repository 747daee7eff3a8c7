"""The shipped studies, whole (slow: run by `make test-slow`, about 1.5 minutes on 2 cores)."""

from __future__ import annotations

import collections

import numpy as np
import pytest

from linkedftc.batch.engine import run_sweep

pytestmark = pytest.mark.slow


def _rows(res, **where):
    return [r for r in res.rows if all(r[k] == v for k, v in where.items())]


def test_paper_monte_carlo_memory_monitor_identifies_every_seed(tmp_path):
    """Section 4 over 100 noise seeds: with the memory monitor every seed gives 1->2->3->4->5
    and keeps the true law >= 90 % of each failure window after its first 2 s; the paper's
    instantaneous cost (63) tracks but does not identify."""
    res = run_sweep("paper-monte-carlo", out=tmp_path / "mc", workers=2, progress=False, plots=False)
    assert res.counts == {"done": 200, "ok": 200}
    memory = _rows(res, **{"monitor.name": "memory"})
    assert len(memory) == 100
    assert collections.Counter(r["dominant_sequence"] for r in memory) == {"1->2->3->4->5": 100}
    assert min(float(r["min_share_after_settle"]) for r in memory) >= 0.9
    assert max(float(r["max_abs_error"]) for r in memory) < 0.1
    # aggregate.csv has the time to hold the true law (empty columns before plain-number cells)
    agg = {a["monitor.name"]: a for a in res.aggregate}
    assert 0 < agg["memory"]["worst_time_to_hold_p50"] <= agg["memory"]["worst_time_to_hold_p95"] < 5.0
    inst = _rows(res, **{"monitor.name": "instantaneous"})
    assert max(float(r["max_abs_error"]) for r in inst) < 0.1
    assert np.median([float(r["n_switches"]) for r in inst]) > 1000  # it chatters at every T_min


def test_paper_gain_study_runs_and_tracks(tmp_path):
    """Remark 4's grid over k1..k4: every gain set tracks, and larger k4 shrinks the error."""
    res = run_sweep("paper-gains", out=tmp_path / "gains", workers=2, progress=False)
    assert res.counts == {"done": 81, "ok": 81}
    assert all(float(r["max_final_error"]) < 1e-3 for r in res.rows)
    by_k4 = collections.defaultdict(list)
    for r in res.rows:
        by_k4[float(r["gains.k4"])].append(float(r["max_abs_error"]))
    means = [np.mean(by_k4[k]) for k in sorted(by_k4)]
    assert means == sorted(means, reverse=True), means
    assert (tmp_path / "gains" / "heatmap_max_abs_error.png").is_file()
