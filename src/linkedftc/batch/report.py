"""``report.html`` of a sweep folder: one self-contained page that opens offline.

Built only from the folder's files (``sweep.json``, ``runs.csv``, ``aggregate.csv`` and the
figures of :mod:`linkedftc.batch.plots`): the spec, the aggregate table, the heat map and
curves, the best and worst runs by the spec's ranking metric (the heat map's, else its first
curve's, else ``max_abs_error``), the failed runs and links to the data files.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from ..errors import UsageError
from ..outputs.html_page import esc, figure, key_values, num, page, percent, size_text, table, write_report
from .metrics import RUN_METRICS, VERDICT_METRICS, cell_number, sweep_verdict

#: Run metrics where more is better (for the rest, less is better).
HIGHER_IS_BETTER = ("min_share_after_settle", "identification_rate", "identified", "compensated", "passed")
#: Runs shown at each end of the ranking, and aggregate rows shown at most.
N_RANKED, MAX_AGGREGATE_ROWS = 5, 200
DATA_NOTES = {"runs.csv": "one row per run: the varied fields, status, run metrics and per-window metrics",
              "aggregate.csv": "per parameter point: n, mean, std and 5/50/95 % percentiles of each run metric",
              "sweep.json": "the spec, where the sweep stands, versions and timings"}


def write_sweep_report(sweep_dir) -> Path:
    """Write ``sweep_dir/report.html`` from the sweep folder's files (replacing the old one whole)."""
    folder = Path(sweep_dir)
    return write_report(folder, sweep_report_html(folder))


def _read_csv(path: Path) -> tuple[list[str], list[dict]]:
    if not path.is_file():
        return [], []
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            rows = list(reader)
            return list(reader.fieldnames or []), rows
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise UsageError(f"{path}: cannot read it ({exc}); continue the sweep with `linkedftc sweep --resume "
                         f"{path.parent}` to write it again") from None


def read_meta(folder: Path) -> dict:
    if not folder.is_dir():
        raise UsageError(f"{folder} is not a folder; give a folder that `linkedftc sweep` wrote")
    try:
        meta = json.loads((folder / "sweep.json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UsageError(f"{folder} has no sweep.json: it is not a sweep folder; give a folder that "
                         "`linkedftc sweep` wrote") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise UsageError(f"{folder / 'sweep.json'}: cannot read it ({exc}); it was edited or belongs to another "
                         "tool") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("spec"), dict):
        raise UsageError(f"{folder / 'sweep.json'} holds no spec: it was not written by `linkedftc sweep`")
    return meta


def _check_complete(folder: Path, meta: dict, rows: list[dict], agg: list[dict]) -> None:
    """A runs.csv with fewer whole rows than sweep.json counts, or a finished sweep without its
    aggregate, was cut short (a partial copy): one line, not a report that silently shows less."""
    done = (meta.get("counts") or {}).get("done")
    whole = sum(1 for r in rows if None not in r.values() and None not in r)
    if isinstance(done, int) and whole < done:
        raise UsageError(f"{folder / 'runs.csv'} is damaged or incomplete ({whole} whole rows where sweep.json "
                         f"counts {done}); copy the sweep folder again, or run `linkedftc sweep --resume {folder}` "
                         "to run what is missing")
    if meta.get("status") == "complete" and rows and not agg:
        raise UsageError(f"{folder / 'aggregate.csv'} is damaged or missing in a finished sweep; copy the sweep "
                         f"folder again, or run `linkedftc sweep --resume {folder}` to write it again")


def ranking_metric(spec: dict) -> str:
    analysis = spec.get("analysis") or {}
    heat = analysis.get("heatmap") or {}
    return heat.get("metric") or next(iter(analysis.get("curves") or []), None) or "max_abs_error"


def sweep_report_html(folder: Path) -> str:
    meta = read_meta(folder)
    spec = meta["spec"]
    cols, rows = _read_csv(folder / "runs.csv")
    agg_cols, agg = _read_csv(folder / "aggregate.csv")
    _check_complete(folder, meta, rows, agg)
    varied = cols[3:cols.index("status")] if "status" in cols else []
    counts = meta.get("counts") or {}
    sub = (f"{esc(spec.get('description', ''))}<br>base scenario <b>{esc(spec.get('base', ''))}</b>; "
           f"{num(counts.get('done', len(rows)))} of {num(meta.get('total_runs'))} runs "
           f"({num(counts.get('ok', 0))} ok, {num(counts.get('diverged', 0))} diverged, "
           f"{num(counts.get('failed', 0))} failed); status <b>{esc(meta.get('status', ''))}</b>")
    body = [_verdict_section(rows), _spec_section(meta), _aggregate_section(agg_cols, agg, varied),
            _figures_section(folder),
            _ranked_section(rows, varied, ranking_metric(spec)), _failed_section(rows, varied), _data_section(folder)]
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


def _aggregate_section(cols: list[str], agg: list[dict], varied: list[str]) -> str:
    if not agg:
        return "<h2>Aggregate</h2><p>No aggregate.csv yet (the sweep has not finished).</p>"
    point = [c for c in varied if c in cols]
    metrics = [m for m in RUN_METRICS if f"{m}_mean" in cols]
    header = [esc(c) for c in point] + ["runs", "failed", "diverged"] + [f"{esc(m)}<br><small>mean (p5–p95)</small>"
                                                                         for m in metrics]
    shown = agg[:MAX_AGGREGATE_ROWS]
    header = [f"{esc(m)}<br><small>rate</small>" if m in VERDICT_METRICS else h for m, h in
              zip([None] * (len(point) + 3) + metrics, header, strict=True)]
    body = [[esc(a[c]) for c in point] + [num(a.get("n_runs")), num(a.get("n_failed")), num(a.get("n_diverged"))]
            + [_rate(a[f"{m}_mean"]) if m in VERDICT_METRICS else
               f"{num(a[f'{m}_mean'], 4)}<br><small>{num(a[f'{m}_p5'], 3)}–{num(a[f'{m}_p95'], 3)}</small>"
               for m in metrics] for a in shown]
    more = (f"<p>The first {len(shown)} of {len(agg)} parameter points; all are in aggregate.csv.</p>"
            if len(agg) > len(shown) else "")
    return ("<h2>Aggregate</h2><p>One row per parameter point (over its Monte Carlo seeds, if any).</p>"
            + table(header, body, numeric=set(range(len(point), len(header)))) + more)


def _rate(mean) -> str:
    """A verdict column's mean over a point's runs, as a rate (``-``: not judged in any run)."""
    value = cell_number(mean)
    return "-" if math.isnan(value) else percent(value)


def _figures_section(folder: Path) -> str:
    figs = sorted(folder.glob("heatmap_*.png")) + sorted(folder.glob("curves_*.png"))
    if not figs:
        return "<h2>Figures</h2><p>No figures in this folder (the sweep ran with <code>--no-plots</code>).</p>"
    return "<h2>Figures</h2>" + "\n".join(figure(p, p.stem.replace("_", " ", 1)) for p in figs)


def _ranked_section(rows: list[dict], varied: list[str], metric: str) -> str:
    ranked = [r for r in rows if cell_number(r.get("status")) >= 0 and not math.isnan(cell_number(r.get(metric)))]
    if not ranked:
        return ""
    better = metric in HIGHER_IS_BETTER
    ranked.sort(key=lambda r: (-1 if better else 1) * cell_number(r[metric]))
    shown = [m for m in RUN_METRICS if m != metric][:5]
    header = ["run", *map(esc, varied), "status", f"<b>{esc(metric)}</b>", "dominant sequence", *map(esc, shown)]

    def line(r):
        return ([esc(r["run_id"])] + [esc(r.get(v, "")) for v in varied] + [esc(r.get("status_text", "")),
                f"<b>{num(r[metric], 4)}</b>", f"<code>{esc(r.get('dominant_sequence', ''))}</code>"]
                + [num(r.get(m), 4) for m in shown])

    numeric = {len(varied) + 2, *range(len(varied) + 4, len(header))}
    n = min(N_RANKED, (len(ranked) + 1) // 2)
    order = "highest" if better else "lowest"
    return (f"<h2>Best and worst runs</h2><p>Ranked by <code>{esc(metric)}</code> ({order} is best) over "
            f"{len(ranked)} runs that finished.</p><h3>Best</h3>"
            + table(header, [line(r) for r in ranked[:n]], numeric)
            + "<h3>Worst</h3>" + table(header, [line(r) for r in ranked[::-1][:n]], numeric))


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
