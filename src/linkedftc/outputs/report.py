"""``report.html`` of a run folder: one self-contained page that opens offline.

Built only from the folder's files (:func:`~linkedftc.outputs.run_reader.read_run`), so
``linkedftc simulate`` writes it inside the run folder's atomic write and ``linkedftc animate``
rebuilds it once the animation is there: the scenario, the run, the table of failure windows,
the switching timeline (:mod:`linkedftc.outputs.timeline`), the figures, the animation and
links to the data files.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import UsageError
from .html_page import Bad, esc, figure, key_values, media, num, page, percent, size_text, table, write_report
from .interactive import interactive_section
from .law_errors import law_errors
from .metrics import hold_time
from .provenance import changed_values, notices_section, parameters_section
from .run_reader import RunRecord, read_run
from .timeline import legend, timeline_svg
from .verdict import judge_saved

#: What each data file holds, for the links.
DATA_NOTES = {
    "trajectory.csv": "the logged rows as text (the public contract: t, q, eta, the reference, torques, "
                      "true_pattern, active_law, then eta_c and the costs)",
    "trajectory.npz": "the same table in NumPy's format, with units, every switch and the scenario",
    "summary.json": "the resolved scenario, versions, status and the failure windows' metrics",
    "trajectory.mat": "the table for MATLAB",
}


def write_run_report(run_dir) -> Path:
    """Write ``run_dir/report.html`` from the folder's files (replacing the old one whole);
    returns its path.  Raises :class:`~linkedftc.errors.UsageError` when ``run_dir`` is not a
    run folder this version reads."""
    run = read_run(run_dir)
    return write_report(run.path, run_report_html(run))


def run_report_html(run: RunRecord) -> str:
    """The HTML text of a run folder's report.html from what ``run`` read of it."""
    sc, s = run.scenario, run.summary
    status = s["status"]
    ran = (f"ran to the end ({esc(status['text'])})" if not status.get("code")
           else f'<span class="bad">diverged: {esc(status["text"])} at t = {num(status.get("time"))} s</span>')
    changed = changed_values(s)  # the file's description is of the file: say what this run changed
    sub = (f"{esc(sc.get('description', ''))}"
           + (f"<br><small>(the scenario file's description; this run changes it: {esc('; '.join(changed))})"
              "</small>" if changed else "")
           + f"<br>model <b>{esc(sc.get('model', ''))}</b>, {num(sc['duration'])} s, {ran}")
    verdict = _verdict(run)
    body = [_verdict_section(verdict, computed="verdict" not in s), notices_section(s), _scenario_section(sc),
            parameters_section(s), _run_section(run), _windows_section(run, verdict),
            _timeline_section(run, verdict), interactive_section(run, verdict),  # the zoomable time series
            _animation_section(run), _figures_section(run), _data_section(run)]
    return page(f"linkedftc run: {sc.get('name', run.path.name)}", sub, "\n".join(b for b in body if b))


def _run_section(run: RunRecord) -> str:
    s = run.summary
    versions = ", ".join(f"{esc(k)} {esc(v)}" for k, v in (s.get("versions") or {}).items())
    st = s["status"]
    failed = f" (code {st['code']}, t = {num(st.get('time'))} s)" if st.get("code") else ""
    pairs = [("status", esc(st["text"]) + failed),
             ("simulated", f"{num(run.duration)} s in {num(s['steps'])} steps of {num(run.scenario['dt'])} s"),
             ("switches", num(s.get("n_switches"))),
             ("dominant switching sequence", f"<code>{esc(s.get('dominant_sequence', ''))}</code>"),
             ("loop", f"{num(s.get('loop_time_s'), 3)} s ({num((s.get('steps_per_s') or 0) / 1e6, 3)} M steps/s, "
                      f"{esc(s.get('backend', ''))}); whole run {num(s.get('wall_time_s'), 3)} s"),
             ("written by", f"{versions}; {esc(run.marker.get('written', ''))}")]
    if (slip := s.get("slip")) is not None:  # the [slip] check (loop/slip.py)
        robots = "; ".join(f"robot {i + 1}: peak {num(p, 3)}, above 1 for {num(a, 3)} s"
                           for i, (p, a) in enumerate(zip(slip["peak"], slip["time_above_1_s"], strict=True)))
        verdict = "valid" if slip["valid"] else "<b>not valid: the wheels would have slipped</b>"
        pairs.append(("no-slip check", f"|&lambda;<sub>i</sub>| / (&mu; N<sub>i</sub>), &mu; = {num(slip['mu'])}: "
                                       f"{robots}; the no-slip model was {verdict}"))
    return "<h2>Run</h2>" + key_values(pairs)


def _hold(v) -> str:
    return "never" if v is None else num(v, 4)


def _verdict(run: RunRecord) -> dict | None:
    """summary.json's verdict, else computed from the folder's files (a run written before the
    verdict existed); None when even that is impossible (the report says why)."""
    try:
        return judge_saved(run)
    except (UsageError, KeyError, ValueError, TypeError):
        return None


def _mark(text: str, failing: bool) -> str:
    return Bad(text) if failing else text


def _judged(value: bool | None, detail: str) -> str:
    """``yes (99.8 %)``, a failing ``no (22 %)``, or ``not judged``."""
    return "not judged" if value is None else _mark(f"{'yes' if value else 'no'}{detail}", not value)


def _flag(value: bool | None, detail: str, fails: bool, unchecked: str) -> str:
    """``no`` / ``yes (5.4 %)`` (failing where the criteria say so), ``unchecked`` when not checked."""
    return unchecked if value is None else _mark(f"{'yes' if value else 'no'}{detail}", bool(value) and fails)


def _verdict_section(v: dict | None, computed: bool = False) -> str:
    if v is None:
        return ('<div class="verdict none"><b>No verdict</b>: this run folder lacks what the verdict needs '
                "(re-run <code>linkedftc simulate</code> with this version to get one).</div>")
    word, _, why = v["text"].removeprefix("verdict: ").partition(" — ")
    cls = {"PASSED": "ok", "FAILED": "bad"}.get(v["word"], "none")
    c = v["criteria"]
    law = "the true law or an admissible one" if c["admissible"] else "the true law"
    rule = (f"Identified: {law} in force &ge; {percent(c['share'])} of each window from {num(c['settle'])} s after "
            f"its start. Compensated: the tracked point within {num(c['max_error'])} m of its reference from "
            f"{num(c['error_settle'])} s after its start. Wheel slip {'fails' if c['fail_on_slip'] else 'is flagged'}"
            f", a motor at its limit {'fails' if c['fail_on_saturation'] else 'is flagged'}. The criteria are the "
            "scenario's <code>[verdict]</code> table (<code>--set verdict.share=0.8</code>)."
            + (" This folder was written before the verdict existed: it is computed here from its files, by the "
               "default criteria." if computed else ""))
    rows = []
    for w in v["windows"]:
        share = f" ({percent(w['share_identified'])})" if w["share_identified"] is not None else ""
        error = f" ({num(w['max_error'], 3)} m)" if w["max_error"] is not None else ""
        at_limit = f" ({percent(w['saturated_share'])})" if w["saturated_share"] else ""
        slip = f" (peak {num(w['slip_peak'], 3)})" if w["slip_peak"] is not None else ""
        verdict = "not judged" if w["passed"] is None else _mark("passed" if w["passed"] else "FAILED", not w["passed"])
        rows.append([str(w["window"]), _judged(w["identified"], share), _judged(w["compensated"], error),
                     _flag(w["saturated"], at_limit, c["fail_on_saturation"], "- (no [limits])"),
                     _flag(w["slipped"], slip, c["fail_on_slip"], "- (no [slip] check)"), verdict])
    header = ["window", "identified (on the law after settling)", "compensated (max error after settling)",
              "motor at its limit (share of the window)", "wheels slip (peak slip)", "verdict"]
    return (f'<div class="verdict {cls}"><b>{esc(word)}</b>{" — " + esc(why) if why else ""}</div>'
            f"<p><small>{rule}</small></p>" + table(header, rows))


def _windows(run: RunRecord) -> tuple[list[dict], bool]:
    """summary.json's windows, and whether 'time to hold' was computed again here: a folder written
    before the verdict existed holds the older rule's value (a law back 10 ms before the window's
    end was 'held' at 99.99 s), so it is recomputed from the folder's switches by this version's."""
    windows = run.summary["windows"]
    if "verdict" in run.summary or not windows:
        return windows, False
    segs = run.law_segments()
    out = []
    for w in windows:
        a, b = w["start"], w["end"]
        inside = segs[(segs[:, 1] > a) & (segs[:, 0] < b)]
        out.append({**w, "time_to_hold_true_law": hold_time(inside, w["true_law"], a, b)})
    return out, True


def _windows_section(run: RunRecord, verdict: dict | None = None) -> str:
    windows, recomputed = _windows(run)
    if not windows:
        return "<h2>Failure windows</h2><p>No failure window was simulated (the run stopped at once).</p>"
    bank = run.scenario.get("bank", [])
    peaks = sorted({k for w in windows for k in w if k.startswith("peak_tau_")})

    def law(k):
        if k is None:
            return "-"
        return f"{k}&nbsp;({esc(bank[k - 1])})" if 1 <= k <= len(bank) else "0 (not in the bank)"

    header = ["window", "t [s]", "true pattern", "true law", "dominant law", "switches", "time to true law [s]",
              "time to hold it [s]", "on true law", "on it after 2 s", "on an admissible law", "max |e_x| [m]",
              "max |e_y| [m]", "max |e_θ| [rad]", "final |e| [m]", "peak |τ| [N m]"]
    judged = {v["window"]: v for v in (verdict or {}).get("windows", [])}
    heading = law_errors(run).heading  # a law may have none (the manifest's error.heading)
    rows = []
    for w in windows:
        v = judged.get(w["window"], {})
        pattern = esc(w["true_pattern"]) + (f"<br><small>{esc(w['partial_faults'])}</small>"
                                            if w.get("partial_faults") else "")
        final = math.hypot(w["final_e_x"], w["final_e_y"]) if None not in (w["final_e_x"], w["final_e_y"]) else None
        peak = max(((w[k] if w[k] is not None else -1.0), k) for k in peaks) if peaks else (None, "")
        wrong = w["dominant_law"] != w["true_law"]
        failed = v.get("identified") is False
        rows.append([str(w["window"]), f"{num(w['start'])}–{num(w['end'])}", pattern, law(w["true_law"]),
                     Bad(law(w["dominant_law"])) if wrong else law(w["dominant_law"]), num(w["n_switches"]),
                     _hold(w["time_to_true_law"]) if w["time_to_true_law"] is not None else Bad("never"),
                     _hold(w["time_to_hold_true_law"]) if w["time_to_hold_true_law"] is not None else Bad("never"),
                     Bad(percent(w["share_on_true_law"])) if failed else percent(w["share_on_true_law"]),
                     Bad(percent(w.get("share_on_true_law_after_settle"))) if failed
                     else percent(w.get("share_on_true_law_after_settle")), percent(w.get("share_on_admissible_law")),
                     num(w["max_abs_e_x"], 3), num(w["max_abs_e_y"], 3),
                     num(w["max_abs_e_theta"], 3) if heading else "-", num(final, 3),
                     f"{num(peak[0], 4)} ({esc(peak[1].removeprefix('peak_tau_'))})" if peaks else "-"])
    note = ("<p><small>Time to hold: from the window's start to the last switch onto the true law, after "
            "which it stays in force to the window's end (for at least 1 s; &ldquo;never&rdquo; otherwise). "
            "An admissible law drives only working motors. Marked: a dominant law that is not the true one, "
            "a law never held, the shares of a window the verdict finds not identified. "
            "Errors are those of the tracked point and heading against the reference (the look-ahead law has no "
            "heading error: its robot turns off the reference's heading by geometry)."
            + (" This folder was written before the verdict existed: its time to hold is computed again from its "
               "switches by this rule." if recomputed else "") + "</small></p>")
    return "<h2>Failure windows</h2>" + table(header, rows, numeric={1, *range(5, 16)}) + note


def _timeline_section(run: RunRecord, verdict: dict | None = None) -> str:
    if run.duration <= 0:
        return ""
    bank = list(run.scenario.get("bank", []))
    failed = frozenset(w["window"] for w in (verdict or {}).get("windows", []) if w["passed"] is False)
    svg, width = timeline_svg(run.law_segments(), run.duration, bank, run.summary["windows"], failed)
    source = ("every switch of the loop" if run.switch_time is not None
              else "the logged active_law (trajectory.npz is missing: switches between log rows are not seen)")
    return ("<h2>Switching timeline</h2>"
            f"<p>Share of each {num(width)}-s bin spent on each law of the bank (stacked, law 1 at the bottom; "
            f"{num(run.summary.get('n_switches'))} switches in all, from {source}). The band above: the true "
            "pattern's law in each failure window (outlined in red where the verdict failed); dashed lines: "
            "failure instants.</p>"
            f"{svg}{legend(bank, run.summary['windows'])}")


def _figures_section(run: RunRecord) -> str:
    if not run.figures:
        return "<h2>Figures</h2><p>No figures in this folder (the run was made with <code>--no-plots</code>).</p>"
    return "<h2>Figures</h2>" + "\n".join(figure(p, _caption(p)) for p in run.figures)


def _caption(path: Path) -> str:
    stem = path.stem
    head, _, rest = stem.partition("_")
    if head.startswith("fig") and head[3:].isdigit():
        return f"Fig. {head[3:]}: {rest.replace('_', ' ')}"
    return stem.replace("_", " ")


def _animation_section(run: RunRecord) -> str:
    anim = run.animation
    return "" if anim is None else "<h2>Animation</h2>" + media(anim, "The run, from linkedftc animate")


def _data_section(run: RunRecord) -> str:
    rows = [[f'<a href="{esc(p.name)}">{esc(p.name)}</a>', size_text(p.stat().st_size), esc(DATA_NOTES[p.name])]
            for p in run.data_files]
    return ("<h2>Data files</h2><p>Beside this report in the run folder (the links open them from there).</p>"
            + table(["file", "size", "what it holds"], rows, numeric={1}))


def _value(v) -> str:
    if isinstance(v, dict):
        return ", ".join(f"{esc(k)} = {_value(x)}" for k, x in v.items()) or "-"
    if isinstance(v, list):
        if v and all(isinstance(x, dict) for x in v):
            return "<br>".join(_value(x) for x in v)
        return ", ".join(_value(x) for x in v) or "-"
    return num(v, 6) if isinstance(v, int | float) and not isinstance(v, bool) else esc(v)


def _scenario_section(sc: dict) -> str:
    pairs = [(k, _value(v)) for k, v in sc.items() if k not in ("description",)]
    return ("<h2>Scenario</h2>" + key_values(pairs)
            + "<details><summary>The resolved scenario as recorded in summary.json</summary><pre>"
            + esc(json.dumps(sc, indent=2)) + "</pre></details>")
