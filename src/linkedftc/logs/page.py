"""What ``linkedftc diagnose`` writes: diagnosis.json, identified.csv (the identified pattern
over time) and report.html (the verdict, the windows with their delays, the timeline), in a
folder written whole or not at all (the run folder's staging, with its own marker kind)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..outputs.html_page import esc, key_values, num, page, percent, table
from ..outputs.run_folder import RunFolder
from ..outputs.timeline import legend, timeline_svg


def verdict(s: dict) -> tuple[str, bool | None]:
    """One line: every failure identified (with the worst delay), which not, or no truth."""
    if not s["windows"]:
        return f"true pattern unknown: the monitor identified {len(s['identified'])} segment(s)", None
    missed = [w for w in s["windows"] if w["time_to_hold_true_law"] is None]
    if missed:
        return ("not identified: " + ", ".join(f"window {w['window']} ({w['true_pattern']} at {w['start']:g} s)"
                                               for w in missed)), False
    worst = max(w["time_to_hold_true_law"] for w in s["windows"])
    return f"every failure identified; the longest delay to hold the true law is {worst:.3f} s", True


def _windows(s: dict) -> str:
    head = ["window", "start [s]", "true", "identified", "first on true [s]", "holds true from [s]", "on true",
            "switches", "the run's own monitor: holds from [s]"]
    rows = []
    for w in s["windows"]:
        ident = s["bank"][w["identified_law"] - 1] if w["identified_law"] else "-"
        rows.append([str(w["window"]), num(w["start"]), esc(w["true_pattern"]), esc(ident), num(w["time_to_true_law"]),
                     num(w["time_to_hold_true_law"]), percent(w["share_on_true_law"]), str(w["switches"]),
                     num(w.get("recorded_time_to_hold_true_law"))])
    return table(head, rows, numeric={1, 4, 5, 6, 7, 8})


def report_html(s: dict) -> str:
    """The HTML text of a diagnosis's report.html from its summary ``s``: verdict, timeline of the identified law,
    windows."""
    line, ok = verdict(s)
    cls = {True: "ok", False: "bad", None: ""}[ok]
    segs = np.array([[x["t_start"], x["t_end"], x["law"]] for x in s["identified"]], dtype=float)
    t0, dur = s["t_start"], s["t_end"] - s["t_start"]
    segs[:, :2] -= t0
    windows = [{**w, "start": w["start"] - t0, "end": w["end"] - t0} for w in s["windows"]]
    svg, width = timeline_svg(segs, dur, s["bank"], windows) if dur > 0 else ("", 0.0)
    m, sp = s["monitor"], s["sampling"]
    facts = key_values([("log", f"<code>{esc(s['log'])}</code>"), ("model", esc(s["model"])),
                        ("samples", f"{s['samples']} over {num(dur)} s"),
                        ("sampling period", f"{num(sp['median_period'])} s (min {num(sp['min_period'])}, "
                                            f"max {num(sp['max_period'])})"),
                        ("monitor", f"{esc(m['name'])} (scenario {esc(m['scenario'])}: gamma {num(m['gamma'])}, "
                                    f"T_min {num(m['T_min'])}, c1 {num(m['c1'])}, c2 {num(m['c2'])}, lambda "
                                    f"{num(m['lambda'])}, hysteresis {num(m['hysteresis_factor'])})"),
                        ("switches", str(s["switches"])),
                        ("speed", f"{num(s['speed']['monitor_time_s'])} s, {esc(s['speed']['backend'])}")])
    notes = "".join(f"<li>{esc(n)}</li>" for n in s["notes"])
    body = (f'<p class="{cls}">{esc(line)}</p>{facts}'
            + (f"<ul>{notes}</ul>" if notes else "")
            + ("<h2>Failure windows</h2><p>Delays from the failure instant (t = start of the window).</p>"
               + _windows(s) if s["windows"] else "")
            + (f"<h2>Identified pattern over time</h2><p>Share of each {num(width)}-s bin on each law of the bank "
               "(the band above: the true pattern's law where the log has it; t from the log's first sample).</p>"
               f"{svg}{legend(s['bank'], windows)}" if svg else ""))
    return page("Offline diagnosis", esc(Path(s["log"]).name), body)


def write_diagnosis(d, out: Path, *, force: bool = False) -> Path:
    """Write the folder ``out`` of diagnosis ``d`` (replacing only one that a diagnosis wrote)."""
    s = d.summary()
    with RunFolder(out, force=force, kind="diagnose") as folder:
        (folder.path / "diagnosis.json").write_text(json.dumps(s, indent=1) + "\n", encoding="utf-8")
        with (folder.path / "identified.csv").open("w", encoding="utf-8") as fh:
            fh.write("t_start,t_end,law,pattern\n")
            for x in s["identified"]:
                fh.write(f"{x['t_start']:.9g},{x['t_end']:.9g},{x['law']},{x['pattern']}\n")
        (folder.path / "report.html").write_text(report_html(s), encoding="utf-8")
    return Path(out)
