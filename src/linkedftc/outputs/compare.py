"""``linkedftc compare``: two or more run folders of one model side by side, in one page.

The page (self-contained, as a run's report: outputs/html_page.py) opens with each run's
verdict, then what differs between the runs' scenarios (the reason one works and another does
not is usually there: ``monitor.name``), a table of the failure windows with each run's value and
its difference to run A, and the figures on the same axes (outputs/compare_plots.py).  The runs
are read from their folders alone (:func:`~linkedftc.outputs.run_reader.read_run`); their
verdicts are summary.json's, or computed from the files for an older folder.
"""

from __future__ import annotations

import base64
import math
from pathlib import Path

from ..errors import UsageError
from . import compare_plots as cp
from .html_page import Bad, esc, num, page, percent, table, write_report
from .law_errors import law_of
from .run_reader import RunRecord, read_run
from .verdict import judge_saved

#: Keys of the scenarios left out of their differences (names and text, not parameters).
NOT_COMPARED = ("name", "description")


def read_runs(paths: list[Path]) -> list[RunRecord]:
    """The runs in ``paths`` (two or more folders of one model), or a one-line UsageError."""
    if len(paths) < 2:
        raise UsageError("compare needs two or more run folders (linkedftc compare RUN_A RUN_B ...); "
                         f"got {len(paths)}")
    runs = [read_run(p) for p in paths]
    models = {r.scenario.get("model") for r in runs}
    if len(models) > 1:
        which = ", ".join(f"{r.path.name}: {r.scenario.get('model')}" for r in runs)
        raise UsageError(f"the runs are of different models ({which}): their errors and torques cannot be "
                         "overlaid; compare runs of one model")
    for r in runs:
        if not len(r.t):
            raise UsageError(f"{r.path} logged no row (the run stopped at t = 0): nothing to compare; "
                             "give runs that ran")
    return runs


def letters_of(n: int) -> list[str]:
    """The labels of ``n`` compared runs: A, B, ... Z, then R27, R28, ..."""
    return [chr(ord("A") + i) if i < 26 else f"R{i + 1}" for i in range(n)]


def flatten(value, prefix: str = "") -> dict[str, object]:
    """A scenario as dotted keys: ``monitor.name``, ``failures[1].time``, ``bank``."""
    if isinstance(value, dict):
        out: dict[str, object] = {}
        for k, v in value.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        out = {}
        for i, v in enumerate(value):
            out.update(flatten(v, f"{prefix}[{i}]"))
        return out
    return {prefix: value}


def scenario_differences(runs: list[RunRecord]) -> list[tuple[str, list[object]]]:
    """(key, the value of each run) of every scenario key whose values differ (absent: None)."""
    return differences([{k: v for k, v in r.scenario.items() if k not in NOT_COMPARED} for r in runs])


def differences(dicts: list[dict]) -> list[tuple[str, list[object]]]:
    """(dotted key, the value in each dict) of every key whose values differ (absent: None)."""
    flat = [flatten(d) for d in dicts]
    keys = sorted(set().union(*flat), key=lambda k: (k.split(".")[0], k))
    return [(k, [f.get(k) for f in flat]) for k in keys if len({repr(f.get(k)) for f in flat}) > 1]


def compare_html(runs: list[RunRecord]) -> str:
    """The page comparing ``runs`` (read by :func:`read_runs`)."""
    letters = letters_of(len(runs))
    verdicts = [judge_saved(r) for r in runs]
    body = [_runs_section(runs, letters, verdicts), _differences_section(runs, letters),
            _windows_section(runs, letters, verdicts),
            figure_section("Identification", cp.identification_figure(runs, letters, verdicts),
                    "Per failure window: the share on the true law after settling (the verdict's criterion, its "
                    "threshold dashed) and the switches (log scale); below, each bin of time on the true law."),
            figure_section("Tracking errors", cp.error_figure(runs, letters, verdicts),
                    "The distance of each run's tracked point to its reference, on the same axes."),
            figure_section("Torques", cp.torque_figure(runs, letters), "Each wheel's torque, one line per run.")]
    names = " vs ".join(r.path.name for r in runs)
    sub = (f"{len(runs)} runs of model <b>{esc(runs[0].scenario.get('model', ''))}</b>; A is the baseline of "
           "every difference")
    return page(f"linkedftc compare: {names}", sub, "\n".join(body))


def check_out(out: Path, *, force: bool = False) -> Path:
    """``out`` as a file that may be written, or a one-line UsageError."""
    out = Path(out)
    if out.is_dir():
        raise UsageError(f"{out} is a folder; give a file name for --out (e.g. {out / 'compare.html'})")
    if out.exists() and not force:
        raise UsageError(f"{out} exists; add --force to replace it or give another --out")
    if not out.parent.is_dir():
        raise UsageError(f"{out.parent} does not exist; create it or give another --out")
    return out


def write_compare(paths: list[Path], out: Path, *, force: bool = False) -> Path:
    """Write the comparison of the runs in ``paths`` to ``out`` (whole or not at all)."""
    out = check_out(out, force=force)
    text = compare_html(read_runs(paths))
    return write_report(out.parent, text, out.name)


def figure_section(title: str, data: bytes, caption: str) -> str:
    """A titled section holding the PNG ``data`` inline (the page opens offline), with ``caption``."""
    uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    return (f"<h2>{esc(title)}</h2><figure><img src=\"{uri}\" alt=\"{esc(title)}\">"
            f"<figcaption>{esc(caption)}</figcaption></figure>")


def _word(v: dict) -> str:
    cls = "ok" if v["passed"] else ("bad" if v["passed"] is False else "none")
    return f'<span class="{cls}">{esc(v["word"])}</span>'


def _runs_section(runs, letters, verdicts) -> str:
    rows = []
    for letter, r, v in zip(letters, runs, verdicts, strict=True):
        sc = r.scenario
        why = v["text"].split(" — ", 1)[1] if " — " in v["text"] else v["text"]
        law = law_of(r) or "-"  # the scenario's law, or its model's default
        monitor = (sc.get("monitor") or {}).get("name", "-")
        rows.append([f'<b style="color:{cp.colour(letters.index(letter))}">{letter}</b>',
                     f"<code>{esc(r.path.name)}</code><br><small>scenario {esc(sc.get('name', ''))}</small>",
                     f"{esc(law)} / {esc(monitor)}", num(r.summary.get("n_switches")),
                     esc(r.summary["status"]["text"]), _word(v) + f"<br><small>{esc(why)}</small>"])
    return ("<h2>Verdicts</h2>"
            + table(["run", "folder", "law / monitor", "switches", "status", "verdict"], rows, numeric={3}))


def short_value(v) -> str:
    """A scenario value as an escaped table cell: a float to 6 digits, a list comma-separated, None as <i>absent</i>."""
    if isinstance(v, float):
        return num(v, 6)
    if isinstance(v, list):
        return esc(", ".join(map(str, v)))
    return "<i>absent</i>" if v is None else esc(v)


def _differences_section(runs, letters) -> str:
    diffs = scenario_differences(runs)
    if not diffs:
        return ("<h2>What differs</h2><p>The runs' scenarios are the same (apart from their names): any "
                "difference below comes from the runs themselves.</p>")
    rows = [[f"<code>{esc(k)}</code>", *(short_value(v) for v in vals)] for k, vals in diffs]
    return ("<h2>What differs</h2><p>Every scenario key whose value differs between the runs.</p>"
            + table(["key", *letters], rows))


def _delta(a, b, fmt) -> str:
    if a is None or b is None or not all(math.isfinite(x) for x in (a, b)):
        return "-"
    d = b - a
    return ("+" if d > 0 else "−" if d < 0 else "±") + fmt(abs(d))


def _windows_section(runs, letters, verdicts) -> str:
    n_win = max(len(r.summary["windows"]) for r in runs)
    others = letters[1:]
    header = ["window", "true pattern"]
    header += [f"on true law after settle: {x}" for x in letters] + [f"Δ {x} − A" for x in others]
    header += [f"switches: {x}" for x in letters]
    header += [f"max |e| after settle [m]: {x}" for x in letters] + [f"Δ {x} − A" for x in others]
    header += [f"verdict: {x}" for x in letters]
    rows = []
    for k in range(n_win):
        ws = [r.summary["windows"][k] if k < len(r.summary["windows"]) else None for r in runs]
        vs = [v["windows"][k] if k < len(v["windows"]) else None for v in verdicts]
        patterns = sorted({w["true_pattern"] for w in ws if w})
        start = next(w["start"] for w in ws if w)
        share = [v["share_identified"] if v else None for v in vs]
        error = [v["max_error"] if v else None for v in vs]
        row = [f"{k + 1} ({num(start)} s)", esc(" / ".join(patterns))]
        row += [Bad(percent(s)) if v and v["identified"] is False else percent(s) for s, v in zip(share, vs,
                                                                                                 strict=True)]
        row += [_delta(share[0], s, lambda d: f"{100 * d:.1f} %") for s in share[1:]]
        row += [num(w["n_switches"]) if w else "-" for w in ws]
        row += [Bad(num(e, 3)) if v and v["compensated"] is False else num(e, 3) for e, v in zip(error, vs,
                                                                                                strict=True)]
        row += [_delta(error[0], e, lambda d: f"{d:.3g}") for e in error[1:]]
        row += ["not judged" if not v or v["passed"] is None else
                (Bad("FAILED") if not v["passed"] else "passed") for v in vs]
        rows.append(row)
    n = len(runs)
    numeric = set(range(2, 2 + n + (n - 1) + n + n + (n - 1)))
    return ("<h2>Failure windows</h2><p>Each run's value, and its difference to run A (Δ). Marked: what the "
            "verdict finds not identified or not compensated.</p>" + table(header, rows, numeric=numeric))
