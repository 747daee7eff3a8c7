"""`linkedftc compare`: two or more runs of one model in one page that says why one works and
another does not (the paper's instantaneous monitor against the memory monitor), with bad input
refused in one line."""

from __future__ import annotations

import contextlib
import csv
import io
import os
import re
from pathlib import Path

import pytest
from browser import Chromium, available

from linkedftc.cli import main
from linkedftc.outputs.compare import _windows_section, letters_of, read_runs, scenario_differences
from linkedftc.outputs.run_reader import read_run
from linkedftc.outputs.verdict import judge_saved
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.scenario import load_scenario


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """12 s of `paper` (instantaneous monitor: the law chatters) and of `paper --monitor memory`."""
    root = tmp_path_factory.mktemp("compare")
    base = load_scenario("paper").with_overrides({"duration": 12.0, "failures[1].time": 6.0})
    out = []
    for name, sc in (("paper", base), ("memory", base.with_overrides({"monitor.name": "memory"}))):
        res = simulate(sc, progress=False)
        res.save(root / name, plots=False)
        out.append((res, root / name))
    return out


@pytest.fixture(scope="module")
def page(runs, tmp_path_factory):
    """The page of `linkedftc compare paper memory --out cmp.html`, and what it printed."""
    (_, pa), (_, pb) = runs
    out = tmp_path_factory.mktemp("page") / "cmp.html"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["compare", str(pa), str(pb), "--out", str(out)]) == 0
    return out, printed.getvalue()


def test_the_page_shows_why_one_monitor_works_and_the_other_does_not(runs, page):
    (a, pa), (b, pb) = runs
    assert a.verdict["passed"] is False and b.verdict["passed"] is True  # the premise
    out, printed = page
    assert printed.strip() == f"wrote {out}"
    text = out.read_text()
    assert "<script" not in text and "http" not in text.replace("http-equiv", "")
    assert re.findall(r"<h2>([^<]+)</h2>", text) == [
        "Verdicts", "What differs", "Failure windows", "Identification", "Tracking errors", "Torques"]
    assert text.count('src="data:image/png;base64,') == 3
    # each run's verdict line, and what differs between the scenarios: the monitor
    assert a.verdict["text"].split(" — ", 1)[1] in text.replace("&gt;", ">")
    assert b.verdict["text"].split(" — ", 1)[1] in text.replace("&gt;", ">")
    diffs = dict(scenario_differences([read_run(pa), read_run(pb)]))
    assert diffs["monitor.name"] == ["instantaneous", "memory"]
    assert "<code>monitor.name</code>" in text
    # the windows side by side: the share on the true law after settling, its difference, switches
    for wa, wb, va, vb in zip(a.windows, b.windows, a.verdict["windows"], b.verdict["windows"], strict=True):
        if va["share_identified"] is None:
            continue
        cells = f"{100 * va['share_identified']:.1f}&nbsp;%", f"{100 * vb['share_identified']:.1f}&nbsp;%"
        delta = 100 * (vb["share_identified"] - va["share_identified"])
        row = next(r for r in text.split("<tr>") if r.startswith(f"<td>{wa['window']} ("))
        assert all(c in row for c in cells) and f"+{abs(delta):.1f} %" in row, row
        assert f"{wa['n_switches']:,}" in row and f">{wb['n_switches']:,}<" in row
    assert not list(out.parent.glob(".*tmp"))  # written through a temporary file, none left


def test_bad_input_is_one_line_and_exit_2(runs, tmp_path, capsys):
    (_, pa), (_, pb) = runs
    out = tmp_path / "c.html"

    def refused(args, words):
        assert main(["compare", *map(str, args)]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and err.startswith("linkedftc compare: error:") and words in err, err

    refused([pa, "--out", out], "two or more run folders")
    refused([pa, tmp_path, "--out", out], "is not a run folder")
    refused([pa, tmp_path / "nope", "--out", out], "does not exist")
    other = load_scenario("single-noise-free").with_overrides({"duration": 1.0})
    simulate(other, progress=False).save(tmp_path / "single", plots=False)
    refused([pa, tmp_path / "single", "--out", out], "different models")
    out.write_text("mine")
    refused([pa, pb, "--out", out], "add --force")
    assert out.read_text() == "mine"  # nothing half-written
    refused([pa, pb, "--out", tmp_path], "is a folder")
    assert main(["compare", str(pa), str(pb), "--out", str(out), "--force"]) == 0
    assert out.read_text().startswith("<!DOCTYPE html>")


def test_more_than_two_runs_are_lettered_and_compared_to_a(runs):
    (_, pa), (_, pb) = runs
    three = read_runs([pa, pb, pa])
    verdicts = [judge_saved(r) for r in three]
    text = _windows_section(three, letters_of(3), verdicts)
    assert "Δ B − A" in text and "Δ C − A" in text and "verdict: C" in text
    assert "±0.0 %" in text  # C is A again: no difference


def test_the_page_renders_at_1400_px_with_nothing_cut_off(page, tmp_path):
    if not available():
        pytest.skip("chromium is not installed (/usr/bin/chromium)")
    out = page[0]
    with Chromium(tmp_path / "profile") as browser:
        page = browser.open(out, width=1400)
    assert page.errors == [] and page.info["scripts"] == 0 and page.info["remote"] == []
    assert page.info["page_width"] <= 1400 and page.info["cut_off"] == []
    assert all(ok and w > 500 for ok, w, _ in page.info["images"]) and len(page.info["images"]) == 3
    artifacts = Path(os.environ.get("LINKEDFTC_TEST_ARTIFACTS", Path(__file__).parent / "artifacts"))
    artifacts.mkdir(parents=True, exist_ok=True)
    (artifacts / "compare-paper-memory.png").write_bytes(page.screenshot)


# ---------------------------------------------------------------------------- sweeps side by side
SWEEP = """
base = "paper"
description = "k1 with the {monitor} monitor"
[set]
duration = 2.0
"failures[1].time" = 1.0
"verdict.settle" = 0.3
"verdict.error_settle" = 0.3
"monitor.name" = "{monitor}"
[grid]
"{key}" = [1.0, 2.0]
[analysis]
curves = ["max_abs_error"]
"""


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    """Three 2-run sweeps of 2 s: gains.k1 with each monitor, and gains.k4 (no key shared with k1)."""
    root = tmp_path_factory.mktemp("sweeps")
    out = {}
    for name, monitor, key in (("inst", "instantaneous", "gains.k1"), ("mem", "memory", "gains.k1"),
                               ("k4", "memory", "gains.k4")):
        spec = root / f"{name}.toml"
        spec.write_text(SWEEP.format(monitor=monitor, key=key))
        assert main(["sweep", str(spec), "--out", str(root / name), "--workers", "1", "--no-plots", "--quiet"]) == 0
        out[name] = root / name
    spec = root / "k1k4.toml"  # 2 x 2 points: k1 shared with inst, but no point the same
    text = SWEEP.format(monitor="memory", key="gains.k1").replace(
        '"gains.k1" = [1.0, 2.0]', '"gains.k1" = [1.0, 2.0]\n"gains.k4" = [2.0, 3.0]')
    spec.write_text(text)
    assert main(["sweep", str(spec), "--out", str(root / "k1k4"), "--workers", "1", "--no-plots", "--quiet"]) == 0
    out["k1k4"] = root / "k1k4"
    return out


@pytest.fixture(scope="module")
def sweep_page(sweeps, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep-page") / "sweeps.html"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["compare", str(sweeps["inst"]), str(sweeps["mem"]), "--out", str(out)]) == 0
    assert printed.getvalue().strip() == f"wrote {out}"
    return out


def _aggregate(folder: Path) -> list[dict]:
    with (folder / "aggregate.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_sweeps_side_by_side_verdicts_differences_points_and_curves(sweeps, sweep_page):
    from linkedftc.batch.compare import matched_points, read_sweeps, spec_differences
    from linkedftc.batch.metrics import sweep_verdict

    text = sweep_page.read_text()
    assert "<script" not in text
    assert re.findall(r"<h2>([^<]+)</h2>", text) == [
        "Verdicts", "What differs", "Grid points", "Against gains.k1"]
    assert text.count('src="data:image/png;base64,') == 1
    pair = read_sweeps([sweeps["inst"], sweeps["mem"]])
    for s in pair:  # each sweep's verdict line, as `linkedftc sweep` printed it
        assert sweep_verdict(s.rows)["text"].partition(" — ")[2] in text
    diffs = dict(spec_differences(pair))
    assert diffs["set.monitor.name"] == ["instantaneous", "memory"] and "description" not in diffs
    assert "<code>set.monitor.name</code>" in text
    # every grid point in both, with each sweep's mean error and B's difference to A
    assert [p for p, _ in matched_points(pair)] == [(1.0,), (2.0,)]
    for a, b in zip(_aggregate(sweeps["inst"]), _aggregate(sweeps["mem"]), strict=True):
        ea, eb = float(a["max_abs_error_mean"]), float(b["max_abs_error_mean"])
        row = next(r for r in text.split("<tr>") if r.startswith(f"<td>{a['gains.k1']}</td>"))
        d = eb - ea
        assert f"{ea:.4g}" in row and f"{eb:.4g}" in row
        assert ("+" if d > 0 else "−" if d < 0 else "±") + f"{abs(d):.4g}" in row, row


def test_sweeps_refused_in_one_line_exit_2(sweeps, runs, tmp_path, capsys):
    (_, pa), _ = runs
    out = tmp_path / "c.html"

    def refused(args, words):
        assert main(["compare", *map(str, args), "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and err.startswith("linkedftc compare: error:") and words in err, err
        assert not out.exists()

    refused([sweeps["inst"], pa], "compare either run folders or sweep folders")
    refused([pa, sweeps["inst"]], "compare either run folders or sweep folders")
    refused([sweeps["inst"], sweeps["k4"]], "share no varied key")
    refused([sweeps["inst"]], "two or more sweep folders")
    refused([sweeps["inst"], tmp_path / "nope"], "does not exist")


def test_the_sweep_page_renders_at_1400_px_with_nothing_cut_off(sweep_page, tmp_path):
    if not available():
        pytest.skip("chromium is not installed (/usr/bin/chromium)")
    with Chromium(tmp_path / "profile") as browser:
        page = browser.open(sweep_page, width=1400)
    assert page.errors == [] and page.info["scripts"] == 0 and page.info["remote"] == []
    assert page.info["page_width"] <= 1400 and page.info["cut_off"] == []
    assert all(ok and w > 500 for ok, w, _ in page.info["images"]) and len(page.info["images"]) == 1
    artifacts = Path(os.environ.get("LINKEDFTC_TEST_ARTIFACTS", Path(__file__).parent / "artifacts"))
    artifacts.mkdir(parents=True, exist_ok=True)
    (artifacts / "compare-sweeps.png").write_bytes(page.screenshot)


def test_sweeps_with_other_varied_keys_share_the_axis_but_no_point(sweeps):
    from linkedftc.batch.compare import _points_section, compare_sweeps_html, matched_points, read_sweeps

    pair = read_sweeps([sweeps["inst"], sweeps["k1k4"]])
    assert matched_points(pair) == []
    assert "No grid point is in every sweep" in _points_section(pair, ["A", "B"], ["max_abs_error"], {})
    text = compare_sweeps_html(pair, ["A", "B"])
    assert re.findall(r"<h2>([^<]+)</h2>", text)[-1] == "Against gains.k1"
    assert text.count('src="data:image/png;base64,') == 1
