"""The figures read at a glance: each says what it shows, has units on its axes, marks the
failure instants, lays a chain's wheels out in a grid, and Fig. 8 gives the exact share of
each bin of time on each law however often the law switches."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from linkedftc.batch.plots import field_label, metric_label
from linkedftc.outputs import figure_kit, plot_torques, plots
from linkedftc.outputs.law_errors import error_coordinates, reconvergence
from linkedftc.outputs.metrics import law_segments
from linkedftc.outputs.timeline import bin_edges, shares
from linkedftc.runs.simulation import simulate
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


@pytest.fixture(scope="module")
def paper_figures(paper, tmp_path_factory):
    """plot_all's figures of the paper fixture, made once for the tests that read them."""
    with pytest.MonkeyPatch.context() as mp:
        return _figures(paper, tmp_path_factory.mktemp("paper-figures"), mp)


def _figures(res, folder, monkeypatch) -> dict:
    """plot_all's figures, by file name (each recorded as it is made)."""
    made = []
    real = figure_kit.new_figure

    def record(**kw):
        made.append(real(**kw))
        return made[-1]

    monkeypatch.setattr(figure_kit, "new_figure", record)
    paths = plots.plot_all(res, folder)
    assert [p.name for p in paths] == list(plots.FIGURES) and all(p.stat().st_size > 5000 for p in paths)
    return dict(zip(plots.FIGURES, made, strict=True))


def _has_line_at(ax, t: float) -> bool:
    return any(len(ln.get_xdata()) == 2 and np.allclose(ln.get_xdata(), t) for ln in ax.lines)


@pytest.mark.parametrize("which", ["paper", "chain3"])
def test_titles_units_and_failure_instants(which, request, tmp_path, monkeypatch):
    res = request.getfixturevalue(which)
    figs = request.getfixturevalue("paper_figures") if which == "paper" else _figures(res, tmp_path, monkeypatch)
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
            if ax.get_gid() == "zoom":  # a zoom of Fig. 5 marks its own failure instant
                assert sum(_has_line_at(ax, t) for t in failures) == 1, (name, ax.get_title())
            elif name != "fig4_trajectories.png":  # every time axis marks every failure instant
                assert all(_has_line_at(ax, t) for t in failures), (name, ylabel)
    # Fig. 4 marks where each failure starts, with the new pattern
    notes = [t.get_text() for t in figs["fig4_trajectories.png"].axes[0].texts if "σ" in t.get_text()]
    assert notes == [f"{f.time:g} s: σ = {f.pattern.label}" for f in res.scenario.failures[1:] if f.time <= res.t[-1]]
    # Fig. 7: a row per robot, its right wheel then its left
    chain = res.structure.chain
    grid = [ax.get_ylabel().split(" ")[0] for ax in figs["fig7_torques.png"].axes]
    assert all(g.startswith(r"$\tau_{") for g in grid)  # typeset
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
    np.testing.assert_allclose(plots.share_on_true(segs, edges, res.windows, len(sc.bank)), want, atol=1e-9)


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


def test_fig5_scales_to_the_errors_after_the_transient_and_zooms_on_each_failure(paper, paper_figures):
    res = paper
    fig = paper_figures["fig5_tracking_errors.png"]
    assert "(25)" in fig._suptitle.get_text()  # the paper's law: its error coordinates are those of (25)
    full = [ax for ax in fig.axes if ax.get_gid() != "zoom"]
    zooms = [ax for ax in fig.axes if ax.get_gid() == "zoom"]
    errors = error_coordinates(res)
    assert [ax.get_ylabel() for ax in full] == [f"${e.tex}$ [{e.unit}]" for e in errors]
    after = res.t >= 0.5 * res.t[-1] if res.t[-1] < 20 else res.t >= 10
    for ax, e in zip(full, errors, strict=True):
        lo, hi = ax.get_ylim()
        assert hi == pytest.approx(1.15 * np.max(np.abs(e.values[after])) + 1e-9, rel=1e-6)
        if np.max(np.abs(e.values)) > hi:  # the start-up transient is cut and says its peak
            assert any("off scale (peak" in t.get_text() for t in ax.texts)
    fails = [f for f in res.scenario.failures[1:] if f.time <= res.t[-1]]
    assert [ax.get_title().split(" —")[0] for ax in zooms] == [rf"{f.time:g} s: $\sigma$ = {f.pattern.label}"
                                                            for f in fails]
    dist = np.hypot(errors[0].values, errors[1].values)
    for i, (ax, f) in enumerate(zip(zooms, fails, strict=True)):
        end = fails[i + 1].time if i + 1 < len(fails) else res.t[-1]
        rc = reconvergence(res.t, dist, f.time, end)
        note = " ".join(t.get_text() for t in ax.texts)
        if rc.time:
            assert f"settled after {rc.time:.3g} s" in note and _has_line_at(ax, f.time + rc.time)
        else:
            assert "no rise above" in note
        assert ax.get_xlim()[0] == pytest.approx(max(0.0, f.time - 5.0))
        a, b = ax.get_xlim()  # the zoom's scale is that of |e| in its own span
        assert ax.get_ylim()[1] == pytest.approx(1.12 * np.max(dist[(res.t >= a) & (res.t <= b)]))


def test_reconvergence_finds_when_the_error_settles():
    t = np.arange(0, 60, 0.01)
    base = 0.002 * np.ones_like(t)
    bump = np.where((t >= 20) & (t < 26), 0.05 * np.sin(np.pi * (t - 20) / 6), 0.0)
    rc = reconvergence(t, base + bump, 20.0, 60.0)
    # the 1-s mean stays above 1.1 x 0.002 + 1 mm until the bump has faded, about 0.5 s after it ends
    assert 5.5 < rc.time < 6.6 and rc.peak == pytest.approx(0.002 + 0.05 * np.sinc(1 / 6), rel=0.05)
    assert reconvergence(t, base, 20.0, 60.0).time == 0.0  # a failure without effect


def test_lookahead_law_has_no_heading_error_and_cites_its_own_law(tmp_path, monkeypatch):
    sc = load_scenario("offset-hitch-noise-free").with_overrides({"duration": 8.0, "failures[1].time": 4.0})
    res = simulate(sc, progress=False)
    errors = error_coordinates(res)
    assert [e.name for e in errors] == ["x_tracked - x_d", "y_tracked - y_d"]  # theta1 - theta_d is geometry
    figs = _figures(res, tmp_path, monkeypatch)
    title = figs["fig5_tracking_errors.png"]._suptitle.get_text().replace("\n", " ")
    assert "(25)" not in title and "look-ahead law's own error" in title
    legend = [t.get_text() for t in figs["fig4_trajectories.png"].legends[0].get_texts()]
    assert r"tracked point $P_{1} + \ell\,h(\theta_{1})$" in legend and "Robot 1 ($P_{1}$)" in legend


def test_fig7_keeps_the_true_range_one_scale_per_robot_and_draws_the_limits():
    sc = load_scenario("paper-hardware").with_overrides({"duration": 6.0, "failures[1].time": 3.0})
    res = simulate(sc, progress=False)
    made = {}
    plot_torques.torques(res, lambda fig, name, **more: made.update({name: (fig, more)}), res.structure.log_units)
    fig, more = made["fig7_torques.png"]
    axes = fig.axes
    assert "at the limit" in more["legend"]
    tau_max = sc.limits.tau_max
    for i in range(2):
        right, left = axes[2 * i], axes[2 * i + 1]
        assert right.get_ylim() == left.get_ylim()  # one scale per robot
        peak = np.max(np.abs(res.tau[:, 2 * i:2 * i + 2]))
        assert right.get_ylim()[1] >= peak  # nothing clipped
        for ax, j in ((right, 2 * i), (left, 2 * i + 1)):
            flat = [ln.get_ydata()[0] for ln in ax.lines if len(set(ln.get_ydata())) == 1 and len(ln.get_ydata()) == 2]
            assert {tau_max[j], -tau_max[j]} <= set(flat)  # +-tau_max drawn
            assert any(t.get_text().startswith("peak ") for t in ax.texts)
    # the start saturates (paper-hardware's comment): marked in red along the top
    assert np.any(np.abs(res.tau) >= 0.999999 * np.asarray(tau_max))
    assert any(len(c.get_paths()) for ax in axes for c in ax.collections if c.get_facecolor()[0][0] > 0.8)
