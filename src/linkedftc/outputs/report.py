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

from .html_page import esc, figure, key_values, media, num, page, percent, size_text, table, write_report
from .provenance import notices_section, parameters_section
from .run_reader import RunRecord, read_run
from .timeline import legend, timeline_svg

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
    sc, s = run.scenario, run.summary
    status = s["status"]
    verdict = (f'<span class="ok">{esc(status["text"])}</span>' if not status.get("code")
               else f'<span class="bad">{esc(status["text"])} at t = {num(status.get("time"))} s</span>')
    sub = (f"{esc(sc.get('description', ''))}<br>model <b>{esc(sc.get('model', ''))}</b>, "
           f"{num(sc['duration'])} s, {verdict}")
    body = [notices_section(s), _scenario_section(sc), parameters_section(s), _run_section(run),
            _windows_section(run), _timeline_section(run), _animation_section(run), _figures_section(run),
            _data_section(run)]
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


def _windows_section(run: RunRecord) -> str:
    windows = run.summary["windows"]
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
    rows = []
    for w in windows:
        pattern = esc(w["true_pattern"]) + (f"<br><small>{esc(w['partial_faults'])}</small>"
                                            if w.get("partial_faults") else "")
        final = math.hypot(w["final_e_x"], w["final_e_y"]) if None not in (w["final_e_x"], w["final_e_y"]) else None
        peak = max(((w[k] if w[k] is not None else -1.0), k) for k in peaks) if peaks else (None, "")
        rows.append([str(w["window"]), f"{num(w['start'])}–{num(w['end'])}", pattern, law(w["true_law"]),
                     law(w["dominant_law"]), num(w["n_switches"]), _hold(w["time_to_true_law"]),
                     _hold(w["time_to_hold_true_law"]), percent(w["share_on_true_law"]),
                     percent(w.get("share_on_true_law_after_settle")), percent(w.get("share_on_admissible_law")),
                     num(w["max_abs_e_x"], 3), num(w["max_abs_e_y"], 3), num(w["max_abs_e_theta"], 3), num(final, 3),
                     f"{num(peak[0], 4)} ({esc(peak[1].removeprefix('peak_tau_'))})" if peaks else "-"])
    note = ("<p><small>Time to hold: from the window's start to the last switch onto the true law, after "
            "which it stays in force to the window's end. An admissible law drives only working motors. "
            "Errors are those of the tracked point and heading against the reference.</small></p>")
    return "<h2>Failure windows</h2>" + table(header, rows, numeric={1, *range(5, 16)}) + note


def _timeline_section(run: RunRecord) -> str:
    if run.duration <= 0:
        return ""
    bank = list(run.scenario.get("bank", []))
    svg, width = timeline_svg(run.law_segments(), run.duration, bank, run.summary["windows"])
    source = ("every switch of the loop" if run.switch_time is not None
              else "the logged active_law (trajectory.npz is missing: switches between log rows are not seen)")
    return ("<h2>Switching timeline</h2>"
            f"<p>Share of each {num(width)}-s bin spent on each law of the bank (stacked, law 1 at the bottom; "
            f"{num(run.summary.get('n_switches'))} switches in all, from {source}). The band above: the true "
            "pattern's law in each failure window; dashed lines: failure instants.</p>"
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
