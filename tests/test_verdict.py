"""The fault-tolerance verdict (issue 17, items 1-2): exact values on synthetic windows, the
[verdict] table read strictly, and on short real runs: the paper's instantaneous monitor fails
identification and says so, the memory monitor passes, --expect-verdict exits 4, summary.json
carries the verdict, a report of a folder written before the verdict existed computes it."""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest

from linkedftc.batch.metrics import sweep_verdict
from linkedftc.cli import main
from linkedftc.errors import UsageError
from linkedftc.outputs.metrics import window_metrics
from linkedftc.outputs.report import write_run_report
from linkedftc.outputs.run_reader import read_run
from linkedftc.outputs.verdict import admissible_laws, judge, judge_saved, window_list
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.criteria import DEFAULTS
from linkedftc.scenarios.scenario import load_scenario, shipped_scenarios

BANK = ["1111", "0111", "0101"]


def _scenario(**verdict) -> dict:
    return {"name": "synthetic", "bank": BANK, "verdict": {**DEFAULTS.to_dict(), **verdict}}


def _windows() -> list[dict]:
    return [{"window": 1, "start": 0.0, "end": 20.0, "true_pattern": "1111", "true_law": 1},
            {"window": 2, "start": 20.0, "end": 40.0, "true_pattern": "0111", "true_law": 2}]


OK = {"code": 0, "text": "ok", "time": None}


# ---------------------------------------------------------------------------- synthetic
def test_identification_is_the_exact_share_after_settling():
    # law 1 on [0, 20); in window 2: law 3 (admissible, not true) on [20, 27), law 2 on [27, 40)
    segs = np.array([[0.0, 20.0, 1], [20.0, 27.0, 3], [27.0, 40.0, 2]])
    t = np.arange(0.0, 40.0, 0.01)
    dist = np.where(t < 5, 1.0, 0.01)
    v = judge(_scenario(), _windows(), segs, t, dist, OK)
    w1, w2 = v["windows"]
    assert w1["share_identified"] == 1.0 and w1["identified"] and w1["passed"]
    assert w2["share_identified"] == pytest.approx(13 / 18) and w2["identified"] is False
    assert w1["max_error"] == pytest.approx(0.01) and w1["compensated"]  # the 1 m of t < 5 is before 10 s
    assert v["passed"] is False and v["word"] == "FAILED" and v["identified"] is False and v["compensated"]
    assert v["text"] == ("verdict: FAILED — not identified in window 2 (true law 72 % of the window after 2 s; "
                         "needs >= 90 %)")
    # admissible: law 3 = 0101 drives only working motors of 0111, so it counts
    assert admissible_laws(BANK, "0111") == [2, 3] and admissible_laws(BANK, "1111") == [1, 2, 3]
    w2 = judge(_scenario(admissible=True), _windows(), segs, t, dist, OK)["windows"][1]
    assert w2["laws"] == [2, 3] and w2["share_identified"] == 1.0 and w2["passed"]


def test_compensation_saturation_and_slip():
    segs = np.array([[0.0, 40.0, 1]])
    t = np.arange(0.0, 40.0, 0.01)
    dist = np.where((t > 30) & (t < 31), 0.5, 0.01)  # window 2 leaves its bound after 10 s
    sat = (t > 35).astype(float)
    slip = np.column_stack([np.where(t < 1, 1.5, 0.2), np.full_like(t, 0.3)])
    windows = [_windows()[0], {**_windows()[1], "true_pattern": "1111", "true_law": 1}]
    v = judge(_scenario(), windows, segs, t, dist, OK, saturated=sat, slip=slip)
    w1, w2 = v["windows"]
    assert w1["slipped"] and w1["slip_peak"] == 1.5 and not w1["saturated"] and w1["passed"] is False
    assert w2["compensated"] is False and w2["max_error"] == 0.5 and w2["saturated"]
    assert w2["saturated_share"] == pytest.approx(np.mean(t[t >= 20] > 35))
    assert v["text"] == ("verdict: FAILED — not compensated in window 2 (error up to 0.5 m after 10 s; bound "
                         "0.2 m); the wheels would have slipped in window 1 (the no-slip model is not valid "
                         "there) (flags: a motor at its limit in window 2)")
    lenient = judge(_scenario(fail_on_slip=False, max_error=1.0, fail_on_saturation=True), windows, segs, t, dist,
                    OK, saturated=sat, slip=slip)
    assert [w["passed"] for w in lenient["windows"]] == [True, False]
    assert "a motor at its limit in window 2" in lenient["text"].split("(flags")[0]


def test_no_limits_no_slip_check_and_unjudged_windows():
    segs = np.array([[0.0, 40.0, 1]])
    t = np.arange(0.0, 40.0, 0.01)
    one = [{"window": 1, "start": 0.0, "end": 1.0, "true_pattern": "1111", "true_law": 1}]
    v = judge(_scenario(), one, segs, t, np.zeros_like(t), OK)
    assert v["passed"] is None and v["word"] == "NOT JUDGED" and v["saturated"] is None and v["slipped"] is None
    assert v["text"].startswith("verdict: NOT JUDGED — no window lasted longer than its settling time (2 s)")
    diverged = judge(_scenario(), _windows(), segs, t, np.zeros_like(t), {"code": 3, "text": "x", "time": 35.0})
    assert diverged["passed"] is False and diverged["text"].startswith("verdict: FAILED — the run diverged at t = 35")
    short = [{"window": 1, "start": 0.0, "end": 5.0, "true_pattern": "1111", "true_law": 1}]
    v = judge(_scenario(), short, segs, t, np.zeros_like(t), OK)
    assert v["passed"] and v["windows"][0]["compensated"] is None
    assert v["text"] == ("verdict: PASSED — identified in window 1 (true law >= 100 % of each window after 2 s, "
                         "needs >= 90 %) (flags: error not judged in window 1 (shorter than 10 s))")


def test_a_true_pattern_outside_the_bank_is_named():
    segs = np.array([[0.0, 40.0, 1]])
    t = np.arange(0.0, 40.0, 0.01)
    windows = [_windows()[0], {**_windows()[1], "true_pattern": "0011", "true_law": 0}]
    v = judge(_scenario(), windows, segs, t, np.zeros_like(t), OK)
    assert v["windows"][1]["laws"] == [] and v["windows"][1]["share_identified"] == 0.0
    assert v["text"] == ("verdict: FAILED — no law of the bank can be identified in window 2 (the true pattern is "
                         "not in the bank; [verdict] admissible = true would accept a law that drives only working "
                         "motors)")
    # 0011 leaves no law of this bank admissible either
    assert judge(_scenario(admissible=True), windows, segs, t, np.zeros_like(t), OK)["windows"][1]["laws"] == []


def test_window_lists_and_shares_are_never_rounded_up():
    assert window_list([1, 2, 3, 5]) == "windows 1-3, 5" and window_list([4]) == "window 4"
    assert window_list([1, 2]) == "windows 1, 2"
    segs = np.array([[0.0, 20.0, 1], [20.0, 25.0, 2], [25.0, 25.0 + 18 * 0.0004, 3], [25.0 + 18 * 0.0004, 40.0, 2]])
    t = np.arange(0.0, 40.0, 0.01)
    v = judge(_scenario(), _windows(), segs, t, np.zeros_like(t), OK)
    assert v["windows"][1]["share_identified"] == pytest.approx(0.9996)
    assert "true law >= 99.9 % of each window" in v["text"]  # not "100 %"


def test_a_sweeps_verdict_counts_its_runs():
    def row(status, passed, identified="1", compensated="1", slipped=""):
        return {"status": status, "passed": passed, "identified": identified, "compensated": compensated,
                "saturated": "", "slipped": slipped}

    v = sweep_verdict([row("0", "1"), row("3", "0", compensated="0", slipped="1"), row("0", "")])
    assert v["word"] == "FAILED" and (v["n_runs"], v["n_passed"], v["n_unjudged"]) == (3, 1, 1)
    assert v["rates"] == {"identified": 1.0, "compensated": 2 / 3, "passed": 0.5, "saturated": None, "slipped": 1.0}
    assert v["text"] == ("verdict: FAILED — 1 of 3 runs passed (identified 100 %, compensated 67 %); 1 not judged "
                         "(no window lasted its settling time); flags: slipped 100 % of the runs checked")
    assert sweep_verdict([row("0", "1"), row("0", "1")])["text"] == (
        "verdict: PASSED — 2 of 2 runs passed (identified 100 %, compensated 100 %)")
    assert sweep_verdict([row("0", ""), row("0", "")])["word"] == "NOT JUDGED"
    assert sweep_verdict([row("0", "1"), {"status": "-1"}])["text"].endswith("; 1 runs failed to run")


# ---------------------------------------------------------------------------- [verdict]
def test_the_verdict_table_is_read_strictly(tmp_path):
    sc = load_scenario("paper")
    assert sc.verdict == DEFAULTS and sc.to_dict()["verdict"] == DEFAULTS.to_dict()
    assert sc.with_overrides({"verdict.share": 0.5, "verdict.admissible": True}).verdict.share == 0.5
    with pytest.raises(UsageError, match=r"\[verdict\] unknown key 'shares' \(did you mean 'share'\?\); valid keys"):
        sc.with_overrides({"verdict": {"shares": 0.5}})
    with pytest.raises(UsageError, match=r"\[verdict\] share = 1.5: a share of the window: must be in \(0, 1\]"):
        sc.with_overrides({"verdict.share": 1.5})
    with pytest.raises(UsageError, match=r"\[verdict\] max_error = 0: must be > 0 \(m\)"):
        sc.with_overrides({"verdict.max_error": 0})
    with pytest.raises(UsageError, match=r"\[verdict\] admissible = 'yes': must be true or false"):
        sc.with_overrides({"verdict.admissible": "yes"})
    text = (load_scenario.__globals__["SCENARIO_DIR"] / "paper.toml").read_text()
    path = tmp_path / "mine.toml"
    path.write_text(text + "\n[verdict]\nsettle = 5.0\nmax_error = 0.1\n")
    mine = load_scenario(path).verdict
    assert (mine.settle, mine.max_error, mine.share) == (5.0, 0.1, DEFAULTS.share)


# ---------------------------------------------------------------------------- real runs
def test_time_to_hold_is_never_for_a_law_back_only_at_the_end():
    res = simulate(load_scenario("paper-noise-free").with_overrides({"duration": 20.0, "failures[1].time": 10.0}),
                   progress=False)
    dt = res.scenario.dt
    # law 1 (wrong) from 10 s, the true law 2 only from 19.99 s: never held
    late = dataclasses.replace(res, events=np.array([[round(10.0 / dt), 0], [round(19.99 / dt), 1]]))
    assert window_metrics(late)[1]["time_to_hold_true_law"] is None
    held = dataclasses.replace(res, events=np.array([[round(10.0 / dt), 0], [round(12.0 / dt), 1]]))
    assert window_metrics(held)[1]["time_to_hold_true_law"] == pytest.approx(2.0)


@pytest.fixture(scope="module")
def paper_runs(tmp_path_factory):
    """`simulate paper --duration 150` with the paper's monitor (--expect-verdict pass) and with
    the memory monitor: (exit code, stdout, folder) each."""
    out = {}
    for name, extra in (("instantaneous", ["--expect-verdict", "pass"]), ("memory", ["--monitor", "memory"])):
        folder = tmp_path_factory.mktemp("verdict") / name
        out[name] = folder
        code = main(["simulate", "paper", "--duration", "150", "--no-plots", "--out", str(folder), *extra])
        out[name] = (code, folder)
    return out


def test_the_papers_monitor_fails_identification_and_says_so(paper_runs, capsys):
    code, folder = paper_runs["instantaneous"]
    assert code == 4  # --expect-verdict pass
    v = json.loads((folder / "summary.json").read_text())["verdict"]
    assert v["passed"] is False and v["identified"] is False and v["compensated"] is True
    assert v["criteria"] == DEFAULTS.to_dict() and [w["window"] for w in v["windows"]] == [1, 2]
    assert all(w["share_identified"] < 0.5 for w in v["windows"])
    assert v["text"].startswith("verdict: FAILED — not identified in windows 1, 2 (true law ")
    report = (folder / "report.html").read_text()
    first = report.split("<h2>")[0]  # the verdict comes before the first section
    assert '<div class="verdict bad"><b>FAILED</b> — not identified in windows 1, 2' in first
    assert report.count('<td class="bad">no (') == 2 and '<td class="n bad">' in report
    assert report.count('stroke="#b3261e"') == 2  # the timeline's band of each failed window


def test_the_memory_monitor_passes(paper_runs):
    code, folder = paper_runs["memory"]
    assert code == 0
    v = json.loads((folder / "summary.json").read_text())["verdict"]
    assert v["passed"] is True and all(w["share_identified"] > 0.95 for w in v["windows"])
    assert '<div class="verdict ok"><b>PASSED</b>' in (folder / "report.html").read_text().split("<h2>")[0]


def test_simulate_prints_the_verdict_last_and_exit_4_only_when_asked(paper_runs, tmp_path, capsys):
    args = ["simulate", "paper", "--duration", "30", "--no-plots", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0  # ran: exit 0 whatever the verdict
    assert main([*args, "--out", str(tmp_path / "b"), "--expect-verdict", "fail"]) == 0
    assert main([*args, "--out", str(tmp_path / "c"), "--expect-verdict", "pass"]) == 4
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3 and all(x.startswith("verdict: FAILED — not identified in window 1 (") for x in lines)


def test_a_report_of_a_folder_without_a_verdict_computes_it(paper_runs, tmp_path):
    _, folder = paper_runs["instantaneous"]
    old = tmp_path / "old"
    shutil.copytree(folder, old)
    summary = json.loads((old / "summary.json").read_text())
    expected = summary.pop("verdict")
    del summary["scenario"]["verdict"]  # as written before the verdict existed
    (old / "summary.json").write_text(json.dumps(summary))
    computed = judge_saved(read_run(old))
    assert computed["text"] == expected["text"]
    assert [w["share_identified"] for w in computed["windows"]] == pytest.approx(
        [w["share_identified"] for w in expected["windows"]], rel=1e-12)
    text = write_run_report(old).read_text()
    assert '<div class="verdict bad"><b>FAILED</b> — not identified in windows 1, 2' in text.split("<h2>")[0]
    assert "written before the verdict existed: it is computed here from its files" in text


def test_sweep_ends_with_its_verdict_and_exit_4_when_asked(tmp_path, capsys):
    spec = tmp_path / "two.toml"
    spec.write_text('base = "paper"\ndescription = "two short runs"\n[set]\nduration = 30.0\n'
                    '[grid]\n"gains.k1" = [0.5, 1.0]\n')
    out = tmp_path / "out"
    code = main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--no-plots", "--quiet",
                 "--expect-verdict", "pass"])
    lines = capsys.readouterr().out.splitlines()
    assert code == 4 and len(lines) == 1  # the paper's monitor: no run identifies window 1
    assert lines[0] == "verdict: FAILED — 0 of 2 runs passed (identified 0 %, compensated 100 %)"
    rows = (out / "runs.csv").read_text().splitlines()
    head = rows[0].split(",")
    assert [r.split(",")[head.index("passed")] for r in rows[1:]] == ["0", "0"]
    assert "w1_identified" in head and "w1_passed" in head


# ---------------------------------------------------------------------------- fault injection
@pytest.mark.parametrize(("args", "table", "words"), [
    (["--set", "verdict.shares=0.5"], "", ("override 'verdict.shares': unknown key (did you mean 'verdict.share'?)",)),
    (["--set", "verdict.settle=-1"], "", ("[verdict] settle = -1: must be >= 0 (s); e.g. settle = 2.0",)),
    ([], "\n[verdict]\nshare = 2.0\n", ("[verdict] share = 2.0: a share of the window: must be in (0, 1]",)),
    ([], "\n[verdict]\nmax_eror = 0.1\n", ("[verdict] unknown key 'max_eror' (did you mean 'max_error'?)",)),
])
def test_a_bad_verdict_criterion_is_one_line_and_writes_nothing(tmp_path, capsys, args, table, words):
    path = tmp_path / "mine.toml"
    path.write_text((load_scenario.__globals__["SCENARIO_DIR"] / "paper.toml").read_text() + table)
    out = tmp_path / "out"
    code = main(["simulate", str(path), "--duration", "5", "--out", str(out), "--no-plots", *args])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2 and captured.out == "" and len(lines) == 1, captured
    assert lines[0].startswith("linkedftc simulate: error: ") and all(w in lines[0] for w in words), lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.toml"]  # no folder, no staging sibling


# ---------------------------------------------------------------------------- every shipped scenario
@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(shipped_scenarios()))
def test_every_shipped_scenario_passes_or_says_why_not(name):
    """Item 2: a shipped scenario passes its verdict, or its description says that it fails and why."""
    sc = load_scenario(name)
    res = simulate(sc, progress=False)
    says = "its verdict FAILS" in sc.description
    assert res.verdict["passed"] is not says, (name, res.verdict["text"], sc.description)
    if name == "paper":
        assert res.verdict["identified"] is False and "does not identify" in sc.description


def test_a_report_of_a_folder_without_a_verdict_recomputes_time_to_hold(paper_runs, tmp_path):
    """An older linkedftc wrote 'time to hold' 99.99 s for a law back 10 ms before the window's end;
    its report must not show that stale number beside a verdict that says 'not identified'."""
    _, folder = paper_runs["instantaneous"]
    old = tmp_path / "old"
    shutil.copytree(folder, old)
    summary = json.loads((old / "summary.json").read_text())
    summary.pop("verdict")
    del summary["scenario"]["verdict"]
    assert summary["windows"][0]["time_to_hold_true_law"] is None  # this version: never held
    summary["windows"][0]["time_to_hold_true_law"] = 99.99  # what the older version wrote
    (old / "summary.json").write_text(json.dumps(summary))
    windows = write_run_report(old).read_text().split("<h2>Failure windows</h2>")[1].split("<h2>")[0]
    row = windows.split("<tr>")[2]  # the header, then window 1
    assert "99.99" not in row and "never" in row
    assert "computed again from its switches" in windows
