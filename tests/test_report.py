"""The run and sweep reports (report.html): self-contained, built from the folder's files, written
whole, exact where they compute, and rendered by a real headless browser (Debian's chromium,
tests/browser.py) with no console error; the screenshots are kept in tests/artifacts/ (or
$LINKEDFTC_TEST_ARTIFACTS)."""

from __future__ import annotations

import base64
import os
import re
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from browser import Chromium, available

from linkedftc.batch.engine import run_sweep
from linkedftc.batch.metrics import sweep_verdict
from linkedftc.batch.report import write_sweep_report
from linkedftc.cli import main as cli_main
from linkedftc.errors import UsageError
from linkedftc.outputs import html_page
from linkedftc.outputs.report import write_run_report
from linkedftc.outputs.run_reader import read_run
from linkedftc.outputs.timeline import MAX_BINS, bin_edges, shares
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.scenario import load_scenario

ARTIFACTS = Path(os.environ.get("LINKEDFTC_TEST_ARTIFACTS", Path(__file__).parent / "artifacts"))
SPEC = """base = "paper-noise-free"
description = "four short runs for the report test"
[set]
duration = 20.0
"failures[1].time" = 10.0
[grid]
"gains.k1" = [0.5, 1.0]
"gains.k4" = [1.5, 3.0]
[analysis]
success_time = 5.0
heatmap = { x = "gains.k1", y = "gains.k4", metric = "max_abs_error" }
curves = ["max_abs_error", "identification_rate"]
"""


def _short(**more):
    return load_scenario("paper-noise-free").with_overrides({"duration": 20.0, "failures[1].time": 10.0, **more})


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """20 s of paper-noise-free (a failure at 10 s) saved with its figures: (result, folder)."""
    res = simulate(_short(), progress=False)
    folder = tmp_path_factory.mktemp("report") / "run"
    files = res.save(folder)
    assert folder / "report.html" in files
    return res, folder


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    """The whole `paper` run (500 s, about 48,000 switches) and the time its report took."""
    res = simulate(load_scenario("paper"), progress=False)
    folder = tmp_path_factory.mktemp("paper") / "run"
    res.save(folder)
    t0 = time.perf_counter()
    write_run_report(folder)
    return res, folder, time.perf_counter() - t0


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    spec = tmp_path_factory.mktemp("spec") / "four.toml"
    spec.write_text(SPEC)
    return run_sweep(spec, out=tmp_path_factory.mktemp("sweep") / "out", workers=2, progress=False)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    if not available():
        pytest.skip("chromium is not installed (/usr/bin/chromium): `apt-get install chromium`, as .ci/run does")
    with Chromium(tmp_path_factory.mktemp("chromium-profile")) as b:
        yield b


def _keep(page, name: str) -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / name
    path.write_bytes(page.screenshot)
    print(f"screenshot: {path}")
    return path


def _self_contained(text: str, scripts: int = 0) -> None:
    """No request at view time; ``scripts`` inline scripts (the run report's time series), none loaded."""
    assert text.lower().count("<script") == scripts and not re.search(r"<script[^>]*\bsrc=", text, re.I)
    assert not re.search(r"""(src|href)=["']?(https?:)?//""", text), "a remote resource"
    assert not re.search(r"@import|url\(", text), "CSS that loads something"


# ---------------------------------------------------------------------------- the run report
def test_simulate_writes_a_self_contained_report(run):
    res, folder = run
    text = (folder / "report.html").read_text(encoding="utf-8")
    _self_contained(text, scripts=1)
    assert text.count('src="data:image/png;base64,') == 5  # the five figures, inlined
    for name in ("trajectory.csv", "trajectory.npz", "summary.json"):
        assert f'<a href="{name}">' in text
    assert "trajectory.mat" not in text  # not written, not linked
    assert res.scenario.description in text and "nominal" in text
    windows = text.split("<h2>Failure windows</h2>")[1].split("</table>")[0]
    assert windows.count("<tr>") == 1 + len(res.windows) == 3
    assert f"{100 * res.windows[1]['share_on_true_law']:.1f}&nbsp;%" in windows
    assert "<svg" in text and "Switching timeline" in text
    assert not list(folder.glob(".*.tmp"))


def test_the_report_is_rebuilt_from_the_files_alone(run, tmp_path):
    _, folder = run
    copy = Path(shutil.copytree(folder, tmp_path / "run"))
    before = (copy / "report.html").read_bytes()
    assert write_run_report(copy) == copy / "report.html"
    assert (copy / "report.html").read_bytes() == before  # the same files give the same page
    for png in copy.glob("*.png"):
        png.unlink()
    text = write_run_report(copy).read_text()
    assert "data:image/png" not in text and "--no-plots" in text


def test_an_animation_is_embedded_or_linked(run, tmp_path):
    _, folder = run
    copy = Path(shutil.copytree(folder, tmp_path / "run"))
    gif = copy / "animation.gif"
    gif.write_bytes(bytes.fromhex("474946383961010001000000002c00000000010001000002024401003b"))  # 1x1 GIF
    assert 'src="data:image/gif;base64,' in write_run_report(copy).read_text()
    mp4 = copy / "animation.mp4"  # preferred to the GIF; too large to embed: linked
    with mp4.open("wb") as fh:
        fh.truncate(html_page.MAX_EMBED_BYTES + 1)
    text = write_run_report(copy).read_text()
    assert '<a href="animation.mp4">' in text and "data:video" not in text and len(text) < 2_000_000


def test_a_failed_rebuild_keeps_the_old_report(run, tmp_path, monkeypatch):
    _, folder = run
    copy = Path(shutil.copytree(folder, tmp_path / "run"))
    before = (copy / "report.html").read_bytes()

    def full(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(OSError):
        write_run_report(copy)
    assert (copy / "report.html").read_bytes() == before and not list(copy.glob(".*tmp"))


def test_a_folder_that_is_not_a_run_gets_no_report(tmp_path):
    (tmp_path / "notes").mkdir()
    with pytest.raises(UsageError, match="not a run folder of linkedftc"):
        write_run_report(tmp_path / "notes")
    assert list((tmp_path / "notes").iterdir()) == []
    with pytest.raises(UsageError, match="no sweep.json: it is not a sweep folder"):
        write_sweep_report(tmp_path / "notes")
    assert list((tmp_path / "notes").iterdir()) == []


def test_the_report_command(run, sweep, tmp_path, capsys):
    copy = Path(shutil.copytree(run[1], tmp_path / "run"))
    (copy / "report.html").unlink()
    assert cli_main(["report", str(copy)]) == 0 and (copy / "report.html").is_file()
    before = (sweep.folder / "report.html").read_bytes()
    assert cli_main(["report", str(sweep.folder)]) == 0
    assert (sweep.folder / "report.html").read_bytes() == before
    assert capsys.readouterr().out.splitlines() == [f"wrote {copy / 'report.html'}",
                                                    f"wrote {sweep.folder / 'report.html'}"]
    (tmp_path / "notes").mkdir()
    for bad, phrase in ((tmp_path / "notes", "is not a run folder of linkedftc"),
                        (tmp_path / "absent", "does not exist")):
        assert cli_main(["report", str(bad)]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and phrase in err and "`linkedftc simulate`" in err, err
    assert list((tmp_path / "notes").iterdir()) == [] and not (tmp_path / "absent").exists()


def test_a_run_without_rows_still_gets_a_report(tmp_path):
    """A run that diverges at once (no logged row, no window): the report says so."""
    res = simulate(_short(**{"parameters.m1": 1e200}), progress=False)
    assert res.status and len(res.t) == 0
    text = Path(next(p for p in res.save(tmp_path / "run") if p.name == "report.html")).read_text()
    assert res.status_text in text and "No failure window was simulated" in text


# ---------------------------------------------------------------------------- the timeline
def test_bin_shares_are_exact():
    segs = np.array([[0.0, 0.5, 1], [0.5, 2.5, 2], [2.5, 3.0, 1]])
    np.testing.assert_allclose(shares(segs, np.array([0.0, 1.0, 2.0, 3.0]), 3),
                               [[0.5, 0.0, 0.5], [0.5, 1.0, 0.5], [0.0, 0.0, 0.0]])
    assert len(bin_edges(500.0)) - 1 == MAX_BINS and np.diff(bin_edges(500.0))[0] == 1.0
    assert np.diff(bin_edges(20.0))[0] == 0.05 and bin_edges(20.0)[-1] == 20.0


def test_bin_shares_agree_with_the_window_metrics(run):
    """Over a window whose ends are bin edges, the bins' time on the true law is the window's."""
    res, folder = run
    rec = read_run(folder)
    edges = bin_edges(rec.duration)
    sh = shares(rec.law_segments(), edges, len(res.scenario.bank))
    np.testing.assert_allclose(sh.sum(axis=0), 1.0, rtol=1e-12)
    for w in res.windows:
        inside = (edges[:-1] >= w["start"] - 1e-12) & (edges[1:] <= w["end"] + 1e-12)
        on = float(np.dot(sh[w["true_law"] - 1, inside], np.diff(edges)[inside]))
        assert on == pytest.approx(w["share_on_true_law"] * (w["end"] - w["start"]), rel=1e-9)


def test_the_paper_report_stays_small_and_readable(paper):
    """48,000 switches: at most MAX_BINS bins, one path per law, a page under 1.5 MB (1.05 MB with the
    per-failure zooms of Figs. 5 and 7 and the zoomable time series), written fast."""
    res, folder, seconds = paper
    assert len(res.events) > 40_000
    text = (folder / "report.html").read_text()
    svg = text.split("<svg")[1].split("</svg>")[0]
    assert svg.count("<path") == len(res.scenario.bank)
    assert svg.count("H") <= 2 * len(res.scenario.bank) * (MAX_BINS + 1)
    size = (folder / "report.html").stat().st_size
    print(f"paper report: {size / 1e6:.2f} MB in {seconds:.3f} s")
    assert size < 1_500_000 and seconds < 2.0


# ---------------------------------------------------------------------------- the sweep report
def test_sweep_writes_its_report(sweep):
    text = (sweep.folder / "report.html").read_text()
    _self_contained(text)
    assert text.count('src="data:image/png;base64,') == 3  # the heat map and two curves
    assert "four short runs for the report test" in text and "paper-noise-free" in text
    aggregate = text.split("<h2>Aggregate</h2>")[1].split("</table>")[0]
    assert aggregate.count("<tr>") == 1 + len(sweep.aggregate) == 5
    ranked = text.split("<h2>Best and worst runs</h2>")[1]
    best, worst = (re.search(r"<td class=\"n\"><b>([^<]+)</b>", part).group(1)
                   for part in ranked.split("<h3>Worst</h3>"))
    values = sorted(float(r["max_abs_error"]) for r in sweep.rows)
    assert (float(best), float(worst)) == pytest.approx((values[0], values[-1]), rel=1e-3)
    for name in ("runs.csv", "aggregate.csv", "sweep.json"):
        assert f'<a href="{name}">' in text
    # the verdict: per run in runs.csv, rates per point in aggregate.csv, first in the report
    verdict = sweep_verdict(sweep.rows)
    assert all(r["passed"] in ("0", "1") and r["identified"] in ("0", "1") and r["w2_passed"] in ("0", "1")
               for r in sweep.rows)
    for a in sweep.aggregate:
        runs = [r for r in sweep.rows if (r["gains.k1"], r["gains.k4"]) == (a["gains.k1"], a["gains.k4"])]
        assert a["passed_mean"] == pytest.approx(np.mean([float(r["passed"]) for r in runs]))
    assert verdict["n_runs"] == 4 and verdict["text"].startswith(f"verdict: {verdict['word']} — "
                                                                 f"{verdict['n_passed']} of 4 runs passed")
    first = text.split("<h2>")[0]
    assert f"<b>{verdict['word']}</b> — {verdict['n_passed']} of 4 runs passed" in first
    assert "<code>passed</code></small>" in aggregate  # one run a point: its verdict, yes or no
    assert aggregate.count(">yes</td>") + aggregate.count(">no</td>") >= 4


def test_one_run_per_point_shows_no_quantiles(sweep):
    """No "p5–p95 0.0713–0.0713" for one run per point: its value and its verdict (yes/no)."""
    text = (sweep.folder / "report.html").read_text()
    agg = text.split("<h2>Aggregate</h2>")[1].split("</table>")[0]
    assert "p5" not in agg and "one run per point" in agg and "%" not in agg.split("<table>")[1]
    assert not re.search(r"<small>([^<–]+)–\1</small>", agg)


def test_a_sweep_without_verdict_columns_says_so(sweep, tmp_path):
    """A sweep folder written before the verdict existed: its report says there is none, and why."""
    old = tmp_path / "old"
    shutil.copytree(sweep.folder, old, ignore=shutil.ignore_patterns(".sweep.lock"))
    lines = (old / "runs.csv").read_text().splitlines()
    head = lines[0].split(",")
    keep = [i for i, c in enumerate(head) if c not in ("identified", "compensated", "passed", "saturated", "slipped")
            and not c.endswith(("_identified", "_compensated", "_passed"))]
    (old / "runs.csv").write_text("\n".join(",".join(r.split(",")[i] for i in keep) for r in lines) + "\n")
    first = write_sweep_report(old).read_text().split("<h2>")[0]
    assert '<div class="verdict none"><b>No verdict</b>' in first and "run the spec again" in first


# ---------------------------------------------------------------------------- in a real browser
def test_the_browser_check_catches_errors(browser, tmp_path):
    """The guard trips: a console error, an exception and a missing image are all reported."""
    bad = tmp_path / "bad.html"
    bad.write_text('<!DOCTYPE html><img src="missing.png"><script>console.error("boom"); nope();</script>')
    errors = browser.open(bad).errors
    assert any("boom" in e for e in errors) and any("nope" in e for e in errors)
    assert any("missing.png" in e for e in errors), errors


def _rendered(page, n_images: int, sections: list[str], scripts: int = 0) -> None:
    info = page.info
    assert page.errors == [], page.errors
    assert len(info["images"]) == n_images and all(ok and w > 0 and h > 0 for ok, w, h in info["images"])
    assert info["remote"] == [] and info["scripts"] == scripts
    assert all(s in info["h2"] for s in sections), info["h2"]
    assert page.screenshot[:8] == b"\x89PNG\r\n\x1a\n" and info["height"] > 1000


def _opens_with_the_verdict(page, res) -> None:
    """The first thing under the title is the verdict, coloured by it; failing cells are red."""
    cls, text, background = page.info["first"]
    colour = {"PASSED": "ok", "FAILED": "bad"}[res.verdict["word"]]
    assert cls == f"verdict {colour}" and text.startswith(res.verdict["word"] + " — "), page.info["first"]
    assert background == {"ok": "rgb(231, 244, 235)", "bad": "rgb(251, 233, 231)"}[colour]
    assert res.verdict["passed"] or page.info["bad_cells"]
    assert set(page.info["bad_cells"]) <= {"rgb(179, 38, 30)"}


def test_the_run_report_renders(browser, run):
    res, folder = run
    page = browser.open(folder / "report.html")
    _rendered(page, 5, ["Scenario", "Run", "Failure windows", "Switching timeline", "Time series", "Figures",
                        "Data files"], scripts=1)
    assert page.info["svg_paths"] >= 1 and 1 + len(res.windows) in page.info["table_rows"]
    _opens_with_the_verdict(page, res)
    _keep(page, "report-run.png")


def test_the_paper_report_renders(browser, paper):
    page = browser.open(paper[1] / "report.html", width=1400)
    _rendered(page, 5, ["Switching timeline", "Time series"], scripts=1)
    assert page.info["cut"] == [] and page.info["page_width"] <= 1400, page.info["cut"]
    assert page.info["svg_paths"] == len(paper[0].scenario.bank)
    _opens_with_the_verdict(page, paper[0])
    assert page.info["first"][1].startswith("FAILED — not identified in windows 1-5 (true law 22-38 % of the window")
    _keep(page, "report-paper.png")


def test_the_sweep_report_renders(browser, sweep):
    page = browser.open(sweep.folder / "report.html", width=1400)
    _rendered(page, 3, ["Spec", "Aggregate", "Figures", "Best and worst runs", "Data files"])
    assert page.info["cut"] == [] and page.info["page_width"] <= 1400, page.info["cut"]
    assert 1 + len(sweep.aggregate) in page.info["table_rows"]
    _keep(page, "report-sweep.png")


# ---------------------------------------------------------------------------- the time series
def _bucket_values(text: str) -> dict[str, str]:
    """A read-out line (``t = 15 s: |e| 0.0123 m · e_x ...``) as name -> value text."""
    return dict(part.rsplit(" ", 1)[0].split(" ", 1) if part.endswith(" m") else part.split(" ", 1)
                for part in text.split(": ", 1)[1].split(" · "))


def test_the_time_series_data_is_the_runs(run):
    """Decoded as the script decodes it, each series is the logged column to 16 bits of its range."""
    from linkedftc.outputs.interactive import figure_data

    res, folder = run
    rec = read_run(folder)
    data = figure_data(rec, 0.2)
    assert data["rows"] == data["buckets"] == len(rec.t)  # 20 s: one logged row per bucket
    err = data["panels"][0]
    assert [s["name"] for s in err["series"]] == ["|e|", "e_x", "e_y"] and err["hlines"][0]["y"] == 0.2
    s = err["series"][1]
    q = np.frombuffer(base64.b64decode(s["hi"]), "<i2").astype(float)
    decoded = s["a"] + (q + 32767) / 65534 * s["span"]
    np.testing.assert_allclose(decoded, rec.column("x") - rec.column("x_d"), atol=s["span"] / 65534)
    np.testing.assert_allclose(np.frombuffer(base64.b64decode(data["t0"]), "<f4"), rec.t, rtol=1e-7)
    assert [p["title"] for p in data["panels"]][1:] == ["wheel torques",
                                                         "law in force and true law (index in the bank)"]
    assert [m["t"] for m in data["marks"]] == [10.0]
    import dataclasses

    limited = dataclasses.replace(rec, scenario={**rec.scenario, "limits": {"tau_max": 5.0}})
    assert [h["y"] for h in figure_data(limited)["panels"][1]["hlines"]] == [5.0, -5.0]  # ±τ_max drawn


def test_the_paper_time_series_is_small(paper):
    """50,000 logged rows: 2,500 buckets a series, a page still under 1 MB (0.62 MB without it)."""
    from linkedftc.outputs.interactive import BUCKETS

    text = (paper[1] / "report.html").read_text()
    section = text.split("<h2>Time series</h2>")[1].split("<h2>")[0]
    assert "50,000 logged rows in 2,500 buckets" in section and BUCKETS == 2500
    print(f"time series: {len(section) / 1e6:.3f} MB of the page")
    assert len(section) < 250_000


def test_the_time_series_zooms_and_reads_off(browser, run):
    """A wheel event over a panel narrows the view around the cursor and redraws; a move reads off
    the logged values there; a failure's button shows its seconds; double click: the whole run."""
    res, folder = run
    rec = read_run(folder)

    def drive(evaluate, send):
        canvas = "document.querySelector('#ts canvas')"
        x, y = evaluate(f"(c => {{ c.scrollIntoView({{block: 'center'}}); const r = c.getBoundingClientRect(); "
                        f"return [r.left + 0.75 * r.width, r.top + r.height / 2]; }})({canvas})")
        before, pixels = evaluate("linkedftcSeries.view()"), evaluate(f"{canvas}.toDataURL()")
        send("Input.dispatchMouseEvent", {"type": "mouseWheel", "x": x, "y": y, "deltaX": 0, "deltaY": -600})
        zoomed = evaluate("linkedftcSeries.view()")
        redrawn = evaluate(f"{canvas}.toDataURL()") != pixels
        send("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": x, "y": y})
        read = evaluate("document.querySelector('#ts .ts-read').textContent")
        at15 = evaluate("linkedftcSeries.readAt(15)")
        evaluate("document.querySelectorAll('#ts .ts-bar button')[1].click()")
        failure = evaluate("linkedftcSeries.view()")
        send("Input.dispatchMouseEvent", {"type": "mousePressed", "x": x, "y": y, "button": "left", "clickCount": 2})
        send("Input.dispatchMouseEvent", {"type": "mouseReleased", "x": x, "y": y, "button": "left", "clickCount": 2})
        return before, zoomed, redrawn, read, at15, failure, evaluate("linkedftcSeries.view()")

    page = browser.open(folder / "report.html", width=1400, then=drive)
    assert page.errors == [], page.errors
    before, zoomed, redrawn, read, at15, failure, reset = page.then
    assert before == [0, 20.0] and redrawn
    assert zoomed[1] - zoomed[0] < 0.5 * 20.0 and zoomed[0] > 0 and zoomed[1] < 20.0, zoomed
    assert read.startswith("t = ") and "|e|" in read and "τ1r" in read
    assert failure == pytest.approx([8.0, 20.0])  # 2 s before the failure at 10 s, 12 s after (the run ends at 20)
    assert reset == [0, 20.0]
    i = int(np.argmin(abs(rec.t - 15.0)))
    values = _bucket_values(at15)
    e = np.hypot(rec.column("x") - rec.column("x_d"), rec.column("y") - rec.column("y_d"))
    assert float(values["|e|"]) == pytest.approx(e[i], rel=2e-3, abs=e.max() / 65534)
    assert float(values["τ1r"].split()[0]) == pytest.approx(rec.column("tau_1r")[i], rel=2e-3,
                                                           abs=np.ptp(rec.column("tau_1r")) / 65534)
    _keep(page, "report-run-zoomed.png")
