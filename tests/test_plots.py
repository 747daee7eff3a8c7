"""The figures read at a glance: each says what it shows, has units on its axes, marks the
failure instants, lays a chain's wheels out in a grid, and Fig. 8 gives the exact share of
each bin of time on each law however often the law switches."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from linkedftc.batch.plots import field_label, metric_label
from linkedftc.loop.simulation import simulate
from linkedftc.outputs import plots
from linkedftc.outputs.metrics import law_segments
from linkedftc.outputs.timeline import bin_edges, shares
from linkedftc.scenarios.scenario import load_scenario, true_pattern_at


@pytest.fixture(scope="module")
def paper():
    """20 s of the noisy paper scenario (the law chatters) with failures at 7 s and 14 s."""
    sc = load_scenario("paper").with_overrides({"duration": 20.0, "failures[1].time": 7.0,
                                                "failures[2].time": 14.0})
    return simulate(sc, progress=False)


@pytest.fixture(scope="module")
def chain3():
    sc = load_scenario("chain-3-noise-free").with_overrides({"duration": 6.0, "failures[1].time": 3.0})
    return simulate(sc, progress=False)


def _figures(res, folder, monkeypatch) -> dict:
    """plot_all's figures, by file name (each recorded as it is made)."""
    made = []
    real = plots.new_figure

    def record(**kw):
        made.append(real(**kw))
        return made[-1]

    monkeypatch.setattr(plots, "new_figure", record)
    paths = plots.plot_all(res, folder)
    assert [p.name for p in paths] == list(plots.FIGURES) and all(p.stat().st_size > 5000 for p in paths)
    return dict(zip(plots.FIGURES, made, strict=True))


def _has_line_at(ax, t: float) -> bool:
    return any(len(ln.get_xdata()) == 2 and np.allclose(ln.get_xdata(), t) for ln in ax.lines)


@pytest.mark.parametrize("which", ["paper", "chain3"])
def test_titles_units_and_failure_instants(which, request, tmp_path, monkeypatch):
    res = request.getfixturevalue(which)
    figs = _figures(res, tmp_path, monkeypatch)
    failures = [f.time for f in res.scenario.failures[1:] if f.time <= res.t[-1]]
    assert failures
    for k, (name, fig) in enumerate(figs.items(), start=4):
        title = fig._suptitle.get_text()
        assert title.startswith(f"Fig. {k}:") and f"scenario '{res.scenario.name}'" in title, title
        for ax in fig.axes:
            ylabel = ax.get_ylabel()
            assert ylabel == "" or "[" in ylabel, (name, ylabel)  # every quantity with its unit
            if ax.get_xlabel():
                assert ax.get_xlabel().endswith("]"), (name, ax.get_xlabel())
            if name != "fig4_trajectories.png":  # every time axis marks every failure instant
                assert all(_has_line_at(ax, t) for t in failures), (name, ylabel)
    # Fig. 4 marks where each failure starts, with the new pattern
    notes = [t.get_text() for t in figs["fig4_trajectories.png"].axes[0].texts]
    assert notes == [f"{f.time:g} s: σ = {f.pattern.label}" for f in res.scenario.failures[1:] if f.time <= res.t[-1]]
    # Fig. 7: a row per robot, its right wheel then its left
    chain = res.structure.chain
    grid = [ax.get_ylabel().split(" ")[0] for ax in figs["fig7_torques.png"].axes]
    assert grid == [plots.label(t) for t in chain.torques] and len(grid) == 2 * chain.n_robots


def test_fig8_gives_the_exact_share_of_each_bin_on_each_law(paper):
    """Against an independent route: the law of every step, from the switching events, binned."""
    res, sc = paper, paper.scenario
    assert len(res.events) > 500  # the noisy paper run chatters
    duration = res.steps * sc.dt
    edges = bin_edges(duration, plots.SWITCHING_BINS)
    assert len(edges) - 1 <= plots.SWITCHING_BINS
    segs = law_segments(res.events, res.steps, sc.dt)
    steps = np.arange(res.steps)
    law = np.ones(res.steps, dtype=int)
    for step, new in res.events:  # in step order
        law[int(step):] = int(new) + 1
    t = steps * sc.dt
    b = np.clip(np.searchsorted(edges, t + 0.5 * sc.dt, side="right") - 1, 0, len(edges) - 2)
    per_bin = np.bincount(b)
    got = shares(segs, edges, len(sc.bank))
    for k in range(1, len(sc.bank) + 1):
        np.testing.assert_allclose(got[k - 1], np.bincount(b, weights=law == k, minlength=len(per_bin)) / per_bin,
                                   atol=1e-9)
    true_law = np.asarray(res.bank_index)[true_pattern_at(sc, t)]
    want = np.bincount(b, weights=law == true_law) / per_bin
    np.testing.assert_allclose(plots._share_on_true(segs, edges, res.windows, len(sc.bank)), want, atol=1e-9)


def test_sweep_figures_carry_units():
    for base, torque in (("paper", "N m"), ("chain-3", "N m")):
        spec = SimpleNamespace(base=load_scenario(base))
        assert metric_label(spec, "max_abs_error") == "max_abs_error [m]"
        assert metric_label(spec, "max_abs_e_theta") == "max_abs_e_theta [rad]"
        assert metric_label(spec, "peak_torque") == f"peak_torque [{torque}]"
        assert metric_label(spec, "worst_time_to_hold") == "worst_time_to_hold [s]"
        assert field_label(spec, "parameters.m1") == "parameters.m1 [kg]"
        assert field_label(spec, "failures[1].time") == "failures[1].time [s]"
        assert field_label(spec, "gains.k1") == "gains.k1"
