"""``report.html`` of a sweep folder: one self-contained page that opens offline.

Built only from the folder's files (``sweep.json``, ``runs.csv``, ``aggregate.csv`` and the
figures of :mod:`linkedftc.batch.plots`): the spec, the aggregate table (the verdict rates
and the spec's metrics with their units; percentiles only where a point has replicates) and
what each metric means (batch/catalogue.py), the heat map and curves, the best and worst runs
by the spec's ranking metric (the heat map's, else its first curve's, else ``max_abs_error``),
each with the ``linkedftc simulate`` command that reruns it alone (batch/rerun.py), the failed
runs and links to the data files.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..outputs.html_page import (
    esc,
    figure,
    key_values,
    num,
    page,
    size_text,
    table,
    table_row,
    write_report,
)
from . import rerun as reruns
from .catalogue import metric as catalogue_metric
from .metrics import RUN_METRICS, VERDICT_METRICS, cell_number, sweep_verdict
from .sweep_tables import (
    check_complete,
    metric_head,
    metric_units,
    metric_value,
    read_meta,
    read_table,
    shown_metrics,
    verdict_rate,
    yes_no,
)

#: Run metrics where more is better (for the rest, less is better).
HIGHER_IS_BETTER = tuple(m for m in RUN_METRICS if catalogue_metric(m).higher_is_better)
#: Runs shown at each end of the ranking, and aggregate rows shown at most.
N_RANKED, MAX_AGGREGATE_ROWS = 5, 200
#: Characters of a dominant switching sequence shown in the ranked tables.
MAX_SEQUENCE = 32
DATA_NOTES = {"runs.csv": "one row per run: the varied fields, status, run metrics and per-window metrics",
              "aggregate.csv": "per parameter point: n, mean, std and 5/50/95 % percentiles of each run metric",
              "sweep.json": "the spec, where the sweep stands, versions and timings"}


def write_sweep_report(sweep_dir) -> Path:
    """Write ``sweep_dir/report.html`` from the sweep folder's files (replacing the old one whole)."""
    folder = Path(sweep_dir)
    return write_report(folder, sweep_report_html(folder))


def ranking_metric(spec: dict) -> str:
    """The metric the report ranks points by: the heatmap's, else the first curve's, else max_abs_error."""
    analysis = spec.get("analysis") or {}
    heat = analysis.get("heatmap") or {}
    return heat.get("metric") or next(iter(analysis.get("curves") or []), None) or "max_abs_error"


def sweep_report_html(folder: Path) -> str:
    """The HTML text of report.html of the finished sweep in ``folder``."""
    meta = read_meta(folder)
    spec = meta["spec"]
    cols, rows = read_table(folder / "runs.csv")
    agg_cols, agg = read_table(folder / "aggregate.csv")
    check_complete(folder, meta, rows, agg)
    varied = cols[3:cols.index("status")] if "status" in cols else []
    counts = meta.get("counts") or {}
    sub = (f"{esc(spec.get('description', ''))}<br>base scenario <b>{esc(spec.get('base', ''))}</b>; "
           f"{num(counts.get('done', len(rows)))} of {num(meta.get('total_runs'))} runs "
           f"({num(counts.get('ok', 0))} ok, {num(counts.get('diverged', 0))} diverged, "
           f"{num(counts.get('failed', 0))} failed); status <b>{esc(meta.get('status', ''))}</b>")
    saved = reruns.saved_sweep(meta)
    units = metric_units(saved)
    shown = shown_metrics(spec, agg_cols)
    body = [_verdict_section(rows), _spec_section(meta), _aggregate_section(agg_cols, agg, varied, shown, units),
            _metrics_section(shown, units), _figures_section(folder),
            _ranked_section(rows, varied, ranking_metric(spec), saved, units), _failed_section(rows, varied),
            _data_section(folder)]
    return page(f"linkedftc sweep: {meta.get('source', folder.name)}", sub, "\n".join(b for b in body if b))


def _verdict_section(rows: list[dict]) -> str:
    """The sweep's verdict first: how many runs passed theirs (batch.metrics.sweep_verdict)."""
    if "passed" not in (rows[0] if rows else {}):
        return ('<div class="verdict none"><b>No verdict</b>: this sweep\'s runs.csv has no verdict columns '
                "(written before the verdict existed; run the spec again to get them).</div>")
    v = sweep_verdict(rows)
    word, _, why = v["text"].removeprefix("verdict: ").partition(" — ")
    cls = {"PASSED": "ok", "FAILED": "bad"}.get(v["word"], "none")
    return (f'<div class="verdict {cls}"><b>{esc(word)}</b> — {esc(why)}</div>'
            "<p><small>Each run's verdict: identified and compensated in every failure window, by the criteria of "
            "the base scenario's <code>[verdict]</code> table (columns <code>identified</code>, "
            "<code>compensated</code>, <code>passed</code> of runs.csv; the rates per point below).</small></p>")


def _spec_section(meta: dict) -> str:
    spec = meta["spec"]
    pairs = [(k, esc(json.dumps(v)) if isinstance(v, dict | list) else esc(v)) for k, v in spec.items()]
    pairs += [("backend", esc(meta.get("backend", ""))),
              ("time", f"{num(meta.get('wall_time_s'), 3)} s ({num(meta.get('runs_per_s'), 3)} runs/s)"),
              ("versions", esc(", ".join(f"{k} {v}" for k, v in (meta.get("versions") or {}).items())))]
    return ("<h2>Spec</h2>" + key_values(pairs) + "<details><summary>The spec as recorded in sweep.json</summary><pre>"
            + esc(json.dumps(spec, indent=2)) + "</pre></details>")


def _aggregate_section(cols: list[str], agg: list[dict], varied: list[str], metrics: list[str],
                       units: dict) -> str:
    if not agg:
        return "<h2>Aggregate</h2><p>No aggregate.csv yet (the sweep has not finished).</p>"
    point = [c for c in varied if c in cols]
    shown = agg[:MAX_AGGREGATE_ROWS]
    replicates = max(int(cell_number(a.get("n_runs")) or 0) for a in agg) > 1
    lost = any(cell_number(a.get("n_failed")) or cell_number(a.get("n_diverged")) for a in agg)
    counts = ["runs"] + (["failed", "diverged"] if lost else [])
    header = ([esc(c) for c in point] + counts
              + [metric_head(m, units, (" rate" if m in VERDICT_METRICS else " mean (p5–p95)") if replicates else "")
                 for m in metrics])

    def cell(a, m):
        if m in VERDICT_METRICS:  # one run: its verdict; several: the rate over them
            return verdict_rate(a[f"{m}_mean"]) if cell_number(a.get("n_runs")) > 1 else yes_no(a[f"{m}_mean"])
        if cell_number(a.get("n_runs")) > 1:  # replicates: the spread over them
            return (f"{metric_value(m, a[f'{m}_mean'])}<br><small>{metric_value(m, a[f'{m}_p5'], 3)}–"
                    f"{metric_value(m, a[f'{m}_p95'], 3)}</small>")
        return metric_value(m, a[f"{m}_mean"])

    body = [[esc(a[c]) for c in point] + [num(a.get(k)) for k in ("n_runs", "n_failed", "n_diverged")[:len(counts)]]
            + [cell(a, m) for m in metrics] for a in shown]
    more = (f"<p>The first {len(shown)} of {len(agg)} parameter points; all are in aggregate.csv.</p>"
            if len(agg) > len(shown) else "")
    spread = ("the mean over its runs, below it the 5–95 % percentiles; rates: the share of the point's runs"
              if replicates else "one run per point, so its value (no spread to show) and its verdict")
    return (f"<h2>Aggregate</h2><p>One row per parameter point: {spread}. "
            "Every metric's mean, std and percentiles are in aggregate.csv.</p>"
            + table(header, body, numeric=set(range(len(point), len(header)))) + more)


def _metrics_section(metrics: list[str], units: dict) -> str:
    """What each metric of the table is, with its unit."""
    rows = [[f"{esc(catalogue_metric(m).label)}<br><small><code>{esc(m)}</code></small>",
             esc(units.get(m) or catalogue_metric(m).unit or "-"), esc(catalogue_metric(m).definition)]
            for m in metrics]
    return ("<details open><summary>What the metrics are</summary>"
            + table(["metric", "unit", "definition"], rows) + "</details>")


def _figures_section(folder: Path) -> str:
    figs = sorted(folder.glob("heatmap_*.png")) + sorted(folder.glob("curves_*.png"))
    if not figs:
        return "<h2>Figures</h2><p>No figures in this folder (the sweep ran with <code>--no-plots</code>).</p>"
    return "<h2>Figures</h2>" + "\n".join(figure(p, p.stem.replace("_", " ", 1)) for p in figs)


def _ranked_section(rows: list[dict], varied: list[str], metric: str, saved=None, units: dict | None = None) -> str:
    ranked = [r for r in rows if cell_number(r.get("status")) >= 0 and not math.isnan(cell_number(r.get(metric)))]
    if not ranked:
        return ""
    better = metric in HIGHER_IS_BETTER
    ranked.sort(key=lambda r: (-1 if better else 1) * cell_number(r[metric]))
    shown = [m for m in ("passed", "max_abs_error", "rms_error", "n_switches", "peak_torque") if m != metric][:4]
    units = units or {}
    header = ["run", *map(esc, varied), "status", f"<b>{metric_head(metric, units)}</b>", "dominant sequence",
              *(metric_head(m, units) for m in shown)]
    n = min(N_RANKED, (len(ranked) + 1) // 2)
    picked = ranked[:n] + ranked[::-1][:n]
    commands = reruns.rerun_commands(saved, [int(r["run_id"]) for r in picked]) if saved is not None else {}

    def seq(r):
        s = r.get("dominant_sequence", "")
        return esc(s if len(s) <= MAX_SEQUENCE else s[:MAX_SEQUENCE] + "…")

    def lines(r):
        row = ([esc(r["run_id"])] + [esc(r.get(v, "")) for v in varied] + [esc(r.get("status_text", "")),
               f"<b>{metric_value(metric, r[metric])}</b>", f"<code>{seq(r)}</code>"]
               + [yes_no(r.get(m)) if m in VERDICT_METRICS else metric_value(m, r.get(m)) for m in shown])
        cmd = commands.get(int(r["run_id"]))
        rerun = ([f'<div class="cmd">rerun: <code>{esc(cmd)}</code></div>'] if cmd else [])
        return row, rerun

    def ranked_table(rs):
        body = "".join(table_row(row, numeric)
                       + (f'<tr class="rerun"><td colspan="{len(header)}">{rerun[0]}</td></tr>\n' if rerun else "")
                       for row, rerun in map(lines, rs))
        head = "".join(f"<th>{h}</th>" for h in header)
        return f'<div class="wide"><table><thead><tr>{head}</tr></thead><tbody>\n{body}</tbody></table></div>'

    numeric = {len(varied) + 2, *range(len(varied) + 4, len(header))}
    order = "highest" if better else "lowest"
    how = ("Under each run, the command that reruns it alone: the base scenario with the sweep's "
           "<code>[set]</code> and the run's own values (its noise seed included), which gives the same metrics."
           if commands else "(No rerun command: the spec in sweep.json could not be read again here, or the sweep has "
           f"more than {reruns.MAX_POINTS:,} parameter points, too many to check again for a page.)")
    return (f"<h2>Best and worst runs</h2><p>Ranked by <code>{esc(metric)}</code> ({order} is best) over "
            f"{len(ranked)} runs that finished. {how}</p><h3>Best</h3>" + ranked_table(ranked[:n])
            + "<h3>Worst</h3>" + ranked_table(ranked[::-1][:n]))


def _failed_section(rows: list[dict], varied: list[str]) -> str:
    failed = [r for r in rows if cell_number(r.get("status")) < 0]
    if not failed:
        return ""
    body = [[esc(r["run_id"])] + [esc(r.get(v, "")) for v in varied] + [esc(r.get("error", ""))] for r in failed[:20]]
    return (f"<h2>Failed runs</h2><p>{len(failed)} runs failed (no result); the first {len(body)}:</p>"
            + table(["run", *map(esc, varied), "error"], body))


def _data_section(folder: Path) -> str:
    rows = [[f'<a href="{esc(n)}">{esc(n)}</a>', size_text((folder / n).stat().st_size), esc(note)]
            for n, note in DATA_NOTES.items() if (folder / n).is_file()]
    return "<h2>Data files</h2>" + table(["file", "size", "what it holds"], rows, numeric={1})
