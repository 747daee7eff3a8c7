"""Sweep dashboards that do not mislead (issue 22, item 4): the axes fit the data (categorical
fields as boxes or bars, log axes for geometric gains and for counts), one line per value of a
second field instead of bands drawn from it, quantiles only over replicates, a table with units
and definitions, and best/worst runs with a command that really reruns them."""

from __future__ import annotations

import json
import re
import shlex
from html import unescape

import numpy as np
import pytest
from sweep_rows import read_runs

from linkedftc.batch.catalogue import CATALOGUE, geometric, spans_decades
from linkedftc.batch.engine import run_sweep
from linkedftc.batch.metrics import RUN_METRICS
from linkedftc.batch.plots import curve_figure, sweep_layout
from linkedftc.batch.rerun import rerun_command, toml_value
from linkedftc.batch.spec import sweep_from_dict
from linkedftc.cli import main as cli_main
from linkedftc.scenarios.overrides import parse_override

#: Two monitors over two noise seeds, 20 s of `paper` with its first failure at 10 s: 4 runs.
MONITORS = """base = "paper"
description = "two monitors, two seeds"
[set]
duration = 20.0
"failures[1].time" = 10.0
[grid]
"monitor.name" = ["instantaneous", "memory"]
[monte_carlo]
seeds = 2
seed_start = 7
[analysis]
success_time = 5.0
curves = ["identification_rate", "max_abs_error", "n_switches"]
"""


@pytest.fixture(scope="module")
def monitors(tmp_path_factory):
    spec = tmp_path_factory.mktemp("spec") / "monitors.toml"
    spec.write_text(MONITORS)
    return run_sweep(spec, out=tmp_path_factory.mktemp("sweep") / "out", workers=2, progress=False)


def _gains_spec(seeds: int = 0) -> object:
    raw = {"base": "paper-noise-free", "grid": {"gains.k1": [0.5, 1.0, 2.0], "gains.k4": [1.5, 3.0, 6.0],
                                                "gains.k2": [1.0, 2.0]},
           "analysis": {"curves": ["max_abs_error", "n_switches"]}}
    if seeds:
        raw["monte_carlo"] = {"seeds": seeds}
        del raw["grid"]["gains.k2"]
    return sweep_from_dict(raw, "gains.toml")


def _rows(spec, metric) -> list[dict]:
    """Synthetic runs.csv rows of ``spec``: status ok, each metric from ``metric(overrides)``."""
    out = []
    for r in spec.runs():
        row = {"run_id": str(r.run_id), "status": "0", **{k: str(r.value(k)) for k in spec.varied}}
        row.update({m: str(metric(r.overrides, m)) for m in RUN_METRICS})
        out.append(row)
    return out


# ---------------------------------------------------------------------------- axes that fit
def test_the_catalogue_describes_every_run_metric():
    assert set(CATALOGUE) == set(RUN_METRICS)
    assert all(m.definition and m.label and m.kind for m in CATALOGUE.values())
    assert CATALOGUE["n_switches"].kind == "count" and CATALOGUE["passed"].higher_is_better


def test_geometric_spacing_and_decades():
    assert geometric([0.5, 1.0, 2.0]) and geometric([1.5, 3.0, 6.0])
    assert geometric([0.001, 0.002, 0.005, 0.01, 0.02, 0.05])  # a factor of 50
    assert not geometric([0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3]) and not geometric([1.0, 2.0, 3.0, 4.0])
    assert not geometric([0.5, 1.0]) and not geometric([-1.0, 1.0, 3.0])
    assert spans_decades([5, 48_000]) and not spans_decades([3, 5, 7]) and not spans_decades([0, 5, 48_000])


def test_gains_get_log_axes_and_one_line_per_second_gain():
    """k1 doubles: a log x axis; one line per k4 value, not a band made of k4's values; n_switches
    spanning 5 to 48,000: a log y axis; k2 folded in and said so; no band (no replicates)."""
    spec = _gains_spec()
    rows = _rows(spec, lambda ov, m: 5 * 10 ** (ov["gains.k4"]) if m == "n_switches" else ov["gains.k1"] * 0.01)
    lay = sweep_layout(spec, rows, "gains.k1")
    assert lay["log_x"] and lay["second"] == "gains.k4" and lay["rest"] == ["gains.k2"] and not lay["replicates"]
    fig = curve_figure(spec, rows, "gains.k1")
    err, switches = fig.axes
    assert err.get_xscale() == "log" and err.get_yscale() == "linear" and switches.get_yscale() == "log"
    lines = [ln for ln in err.get_lines() if ln.get_label().startswith("gains.k4")]
    assert [ln.get_label() for ln in lines] == ["gains.k4 = 1.5", "gains.k4 = 3", "gains.k4 = 6"]
    np.testing.assert_allclose(lines[0].get_ydata(), [0.005, 0.01, 0.02])
    assert not err.collections  # no band without replicates
    title = fig.texts[0].get_text() if fig.texts else fig._suptitle.get_text()
    assert "median over gains.k2 (2 combinations)" in title.replace("\n", " ")


def test_bands_only_over_replicates():
    spec = _gains_spec(seeds=12)
    rows = _rows(spec, lambda ov, m: ov["gains.k1"] + 0.01 * ov["noise.seed"])
    lay = sweep_layout(spec, rows, "gains.k1")
    assert lay["replicates"] == 12 and lay["rest"] == []
    err = curve_figure(spec, rows, "gains.k1").axes[0]
    assert len(err.collections) == 3  # one 5-95 % band per k4 line
    band = err.collections[0].get_paths()[0].vertices[:, 1]
    seeds = 0.01 * np.arange(1, 13)
    assert band.min() == pytest.approx(0.5 + np.percentile(seeds, 5))
    assert band.max() == pytest.approx(2.0 + np.percentile(seeds, 95))


def test_random_draws_are_points_not_lines_of_many_colours():
    """[random] fields: markers against each drawn value, and no line per value of the other draw."""
    raw = {"base": "paper-noise-free", "random": {"n": 12, "gains.k1": {"low": 0.5, "high": 2.0},
                                                  "gains.k4": {"low": 1.5, "high": 6.0}},
           "analysis": {"curves": ["max_abs_error"]}}
    spec = sweep_from_dict(raw, "random.toml")
    rows = _rows(spec, lambda ov, m: ov["gains.k1"] * ov["gains.k4"])
    lay = sweep_layout(spec, rows, "gains.k1")
    assert lay["second"] is None and lay["rest"] == ["gains.k4"] and lay["scatter"]
    (line,) = curve_figure(spec, rows, "gains.k1").axes[0].get_lines()
    assert line.get_linestyle() == "None" and len(line.get_xdata()) == 12


def test_a_categorical_field_is_drawn_as_boxes_or_bars(monitors):
    """monitor.name over seeds: boxes (one per monitor), never a line; without seeds: bars."""
    fig = curve_figure(monitors.spec, read_runs(monitors.folder), "monitor.name")
    ident, err, switches = fig.axes
    assert [t.get_text() for t in switches.get_xticklabels()] == ["instantaneous", "memory"]
    assert not [ln for ln in err.get_lines() if ln.get_linestyle() == "-" and len(ln.get_xdata()) == 2
                and ln.get_xdata()[0] == 0 and ln.get_xdata()[1] == 1]  # no line joining the monitors
    assert len(err.patches) == 2  # two boxes
    assert switches.get_yscale() in ("log", "symlog")
    raw = {"base": "paper-noise-free", "grid": {"monitor.name": ["instantaneous", "memory"]},
           "analysis": {"curves": ["max_abs_error"]}}
    spec = sweep_from_dict(raw, "one.toml")
    rows = _rows(spec, lambda ov, m: 0.01 if ov["monitor.name"] == "memory" else 0.03)
    ax = curve_figure(spec, rows, "monitor.name").axes[0]
    assert sorted(p.get_height() for p in ax.patches) == pytest.approx([0.01, 0.03])  # bars


# ---------------------------------------------------------------------------- the report
def _section(text: str, name: str) -> str:
    return text.split(f"<h2>{name}</h2>")[1].split("<h2>")[0]


def test_the_table_has_units_definitions_and_quantiles_over_seeds(monitors):
    text = (monitors.folder / "report.html").read_text()
    agg = _section(text, "Aggregate")
    assert "max |e| [m]" in agg and "<code>max_abs_error</code> mean (p5–p95)" in agg
    assert re.search(r"\d\.\d&nbsp;%", agg)  # two runs a point: rates
    assert "passed</code> rate" in agg and "switches<br>" in agg
    assert agg.split("</table>")[0].count("<tr>") == 1 + 2
    assert "largest |e_x| or |e_y| of the tracked point" in text and "What the metrics are" in text


def test_toml_values_read_back_as_they_were():
    for v in (2, 0.5, 1e-5, -3.0, True, "memory", "0111", "true", "1.5", [0, 1, 1, 1], "a b", ""):
        key, back = parse_override(shlex.split(shlex.quote(f"k={toml_value(v)}"))[0])
        assert back == v and type(back) is type(v), (v, back)
    assert rerun_command("paper", {"monitor.name": "memory", "bank[0]": "0111"}) == \
        "linkedftc simulate paper --set monitor.name=memory --set 'bank[0]=\"0111\"'"


def test_best_and_worst_runs_rerun_to_the_same_metrics(monitors, tmp_path, capsys):
    """The command under a ranked run, run as printed, gives that run's windows and switches."""
    ranked = _section((monitors.folder / "report.html").read_text(), "Best and worst runs")
    commands = [unescape(c) for c in re.findall(r"rerun: <code>([^<]+)</code>", ranked)]
    ids = re.findall(r"<tr><td>(\d+)</td>", ranked)
    assert len(commands) == len(ids) == 4
    rows = {r["run_id"]: r for r in read_runs(monitors.folder)}
    for run_id, command in list(zip(ids, commands, strict=True))[::3]:  # the best and the worst
        row = rows[run_id]
        argv = shlex.split(command)
        assert argv[:3] == ["linkedftc", "simulate", "paper"] and f"noise.seed={row['noise.seed']}" in argv
        out = tmp_path / f"run{run_id}"
        assert cli_main([*argv[1:], "--out", str(out), "--no-plots", "--quiet"]) == 0
        capsys.readouterr()
        summary = json.loads((out / "summary.json").read_text())
        assert summary["n_switches"] == int(row["n_switches"])
        for w in summary["windows"]:
            for m in ("max_abs_e_x", "max_abs_e_y", "rms_e_x", "final_e_y"):
                assert w[m] == pytest.approx(float(row[f"w{w['window']}_{m}"]), rel=1e-9, abs=1e-15)
        assert summary["verdict"]["passed"] == (row["passed"] == "1")


def test_a_sweep_too_large_to_check_again_says_why(monitors, tmp_path, monkeypatch):
    import shutil

    from linkedftc.batch import rerun
    from linkedftc.batch.report import write_sweep_report

    copy = tmp_path / "copy"
    shutil.copytree(monitors.folder, copy, ignore=shutil.ignore_patterns(".sweep.lock"))
    monkeypatch.setattr(rerun, "MAX_POINTS", 1)
    ranked = _section(write_sweep_report(copy).read_text(), "Best and worst runs")
    assert "rerun: <code>" not in ranked and "No rerun command" in ranked and "more than 1 parameter points" in ranked


@pytest.mark.slow  # a second chromium (7 s); the default run checks the other sweep's page the same way
def test_the_monitor_sweep_report_renders_uncut(monitors, tmp_path_factory):
    """In chromium at 1400 px: no console error, nothing wider than the page, the boxes' figure
    shown; the screenshot is kept beside the other reports' (tests/artifacts/)."""
    from browser import Chromium, available
    from test_report import _keep

    if not available():
        pytest.skip("chromium is not installed (/usr/bin/chromium)")
    with Chromium(tmp_path_factory.mktemp("chromium-profile")) as browser:
        page = browser.open(monitors.folder / "report.html", width=1400)
    assert page.errors == [] and page.info["scripts"] == 0, page.errors
    assert page.info["cut"] == [] and page.info["page_width"] <= 1400, page.info["cut"]
    assert len(page.info["images"]) == 1 and all(ok and w > 0 for ok, w, _ in page.info["images"])
    assert "Best and worst runs" in page.info["h2"]
    _keep(page, "report-sweep-monitors.png")
