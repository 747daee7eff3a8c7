"""``linkedftc compare`` of two or more sweep folders, in one page.

Read from the folders' files alone (``sweep.json``, ``runs.csv``, ``aggregate.csv``, through the
readers of batch/report.py): each sweep's verdict (the pass rates of its runs,
batch.metrics.sweep_verdict), what differs between the specs, the aggregate metrics side by side
at the grid points that match (same varied keys and values) with each sweep's difference to A,
and per shared varied key one figure with each sweep's mean of the metrics on the same axes.
Sweeps that share no varied key cannot be set side by side: one line, exit 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..outputs.html_page import esc, num, page, percent, table
from . import rerun as reruns
from . import sweep_tables as tables
from .catalogue import metric as catalogue_metric
from .metrics import VERDICT_METRICS, cell_number, is_number_text, sweep_verdict

#: Metric columns of the side-by-side table at most (each takes one column per sweep and a Δ).
MAX_TABLE_CELLS = 14
#: Panels of a figure at most, and lines per sweep in a panel (combinations of its other keys).
MAX_PANELS, MAX_LINES = 4, 6
LINE_STYLES = ("-", "--", ":", "-.")


@dataclass(frozen=True)
class SweepRecord:
    """One sweep folder as read back: sweep.json's ``meta``, runs.csv's rows, aggregate.csv's."""

    path: Path
    meta: dict
    rows: list[dict]
    agg_cols: list[str]
    agg: list[dict]
    varied: list[str]

    @property
    def spec(self) -> dict:
        """The sweep's spec as sweep.json records it."""
        return self.meta["spec"]

    @property
    def points(self) -> list[str]:
        """The aggregate's point keys (the varied fields but the noise seed)."""
        return [c for c in self.varied if c in self.agg_cols]


def is_sweep_folder(path: Path) -> bool:
    """True for a folder that `linkedftc sweep` wrote (it holds sweep.json)."""
    return (Path(path) / "sweep.json").is_file()


def read_sweep(path: Path) -> SweepRecord:
    """The sweep in folder ``path``, or a one-line UsageError (not a sweep, damaged, unfinished)."""
    path = Path(path)
    meta = tables.read_meta(path)
    cols, rows = tables.read_table(path / "runs.csv")
    agg_cols, agg = tables.read_table(path / "aggregate.csv")
    tables.check_complete(path, meta, rows, agg)
    if not agg:
        raise UsageError(f"{path} has no aggregate.csv yet (the sweep has not finished); finish it with "
                         f"`linkedftc sweep --resume {path}`")
    varied = cols[3:cols.index("status")] if "status" in cols else []
    return SweepRecord(path, meta, rows, agg_cols, agg, varied)


def read_sweeps(paths: list[Path]) -> list[SweepRecord]:
    """Two or more sweep folders sharing a varied key, or a one-line UsageError (also for a run
    folder among them)."""
    if len(paths) < 2:
        raise UsageError("compare needs two or more sweep folders (linkedftc compare SWEEP_A SWEEP_B ...); "
                         f"got {len(paths)}")
    missing = [p for p in paths if not Path(p).exists()]
    if missing:
        raise UsageError(f"{missing[0]} does not exist; give folders that `linkedftc sweep` wrote")
    runs = [p for p in paths if not is_sweep_folder(p)]
    if runs:
        sweep = next(p for p in paths if is_sweep_folder(p))
        raise UsageError(f"{runs[0]} is not a sweep folder but {sweep} is: compare either run folders or sweep "
                         "folders, not both")
    sweeps = [read_sweep(p) for p in paths]
    if not shared_keys(sweeps):
        which = "; ".join(f"{s.path.name}: {', '.join(s.points) or 'none'}" for s in sweeps)
        raise UsageError(f"the sweeps share no varied key ({which}): they have no axis in common; compare "
                         "sweeps that vary at least one same field")
    return sweeps


def shared_keys(sweeps: list[SweepRecord]) -> list[str]:
    """The varied keys of the first sweep that every sweep varies, in its order."""
    return [k for k in sweeps[0].points if all(k in s.points for s in sweeps[1:])]


def spec_differences(sweeps: list[SweepRecord]) -> list[tuple[str, list[object]]]:
    """(key, each sweep's value) of every spec key whose values differ (the description left out)."""
    from ..outputs.compare import differences

    return differences([{k: v for k, v in s.spec.items() if k != "description"} for s in sweeps])


def matched_points(sweeps: list[SweepRecord]) -> list[tuple[tuple, list[dict]]]:
    """(the point's values, each sweep's aggregate row) of every point all sweeps have, in A's
    order; none when the sweeps do not vary the same keys."""
    keys = sweeps[0].points
    if any(set(s.points) != set(keys) for s in sweeps[1:]):
        return []
    by_point = [{tuple(_norm(a[k]) for k in keys): a for a in s.agg} for s in sweeps]
    return [(p, [b[p] for b in by_point]) for p in by_point[0] if all(p in b for b in by_point[1:])]


def _norm(v: str) -> object:
    return float(v) if is_number_text(v) else v


def write_sweep_compare(paths: list[Path], out: Path, *, force: bool = False) -> Path:
    """Write the comparison of the sweeps in ``paths`` to ``out`` (whole or not at all)."""
    from ..outputs.compare import check_out, letters_of
    from ..outputs.html_page import write_report

    out = check_out(out, force=force)
    sweeps = read_sweeps(paths)
    return write_report(out.parent, compare_sweeps_html(sweeps, letters_of(len(sweeps))), out.name)


def compare_sweeps_html(sweeps: list[SweepRecord], letters: list[str]) -> str:
    """The page comparing ``sweeps`` (read by :func:`read_sweeps`)."""
    units = tables.metric_units(reruns.saved_sweep(sweeps[0].meta))
    metrics = _table_metrics(sweeps)
    body = [_verdicts_section(sweeps, letters), _differences_section(sweeps, letters),
            _points_section(sweeps, letters, metrics, units)]
    for key in shared_keys(sweeps):
        data = _curve_png(sweeps, letters, key, units)
        if data:
            from ..outputs.compare import figure_section

            body.append(figure_section(f"Against {key}", data,
                                f"Each sweep's mean over the runs of each point against {key}, on the same axes "
                                "(a sweep that varies other keys: one line style per combination of them, "
                                f"at most {MAX_LINES})."))
    names = " vs ".join(s.path.name for s in sweeps)
    sub = f"{len(sweeps)} sweeps; A is the baseline of every difference"
    return page(f"linkedftc compare: {names}", sub, "\n".join(body))


def _verdicts_section(sweeps, letters) -> str:
    from ..outputs.compare_plots import colour

    rows = []
    for i, (letter, s) in enumerate(zip(letters, sweeps, strict=True)):
        v = sweep_verdict(s.rows)
        cls = {"PASSED": "ok", "FAILED": "bad"}.get(v["word"], "none")
        why = v["text"].partition(" — ")[2]
        rates = [percent(v["rates"][m]) if v["rates"].get(m) is not None else "-"
                 for m in ("passed", "identified", "compensated")]
        rows.append([f'<b style="color:{colour(i)}">{letter}</b>',
                     f"<code>{esc(s.path.name)}</code><br><small>{esc(s.spec.get('description', ''))}</small>",
                     esc(s.spec.get("base", "")), num(v["n_runs"]), *rates,
                     f'<span class="{cls}">{esc(v["word"])}</span><br><small>{esc(why)}</small>'])
    return ("<h2>Verdicts</h2><p>Each sweep's verdict over its runs (batch.metrics.sweep_verdict): the share of "
            "the runs that passed, were identified and compensated in every failure window.</p>"
            + table(["sweep", "folder", "base", "runs", "passed", "identified", "compensated", "verdict"], rows,
                    numeric={3, 4, 5, 6}))


def _differences_section(sweeps, letters) -> str:
    from ..outputs.compare import short_value

    diffs = spec_differences(sweeps)
    if not diffs:
        return "<h2>What differs</h2><p>The sweeps' specs are the same (apart from their descriptions).</p>"
    rows = [[f"<code>{esc(k)}</code>", *(short_value(v) for v in vals)] for k, vals in diffs]
    return ("<h2>What differs</h2><p>Every spec key whose value differs between the sweeps.</p>"
            + table(["key", *letters], rows))


def _table_metrics(sweeps) -> list[str]:
    wanted = tables.shown_metrics(sweeps[0].spec, sweeps[0].agg_cols)
    shown = [m for m in wanted if all(f"{m}_mean" in s.agg_cols for s in sweeps) and _judged(sweeps, m)]
    per = 2 * len(sweeps) - 1
    return shown[:max(1, MAX_TABLE_CELLS // per)]


def _judged(sweeps, m: str) -> bool:
    """True when metric ``m`` has a finite mean at some point of some sweep (a verdict rate no run
    judged is left out of the table and figures; the verdicts section says not judged)."""
    return any(math.isfinite(cell_number(a[f"{m}_mean"])) for s in sweeps for a in s.agg)


def _cell(m: str, a: dict) -> str:
    if m in VERDICT_METRICS:
        return tables.verdict_rate(a[f"{m}_mean"])
    return tables.metric_value(m, a[f"{m}_mean"])


def _delta(m: str, a: dict, b: dict) -> str:
    x, y = cell_number(a[f"{m}_mean"]), cell_number(b[f"{m}_mean"])
    if not (math.isfinite(x) and math.isfinite(y)):
        return "-"
    d = y - x
    sign = "+" if d > 0 else "−" if d < 0 else "±"
    return sign + (f"{100 * abs(d):.1f} %" if m in VERDICT_METRICS else f"{abs(d):.4g}")


def _points_section(sweeps, letters, metrics, units) -> str:
    matched = matched_points(sweeps)
    keys = sweeps[0].points
    if not matched:
        return ("<h2>Grid points</h2><p>No grid point is in every sweep (the same varied keys with the same "
                "values): the figures below set them side by side where they share an axis.</p>")
    header = [esc(k) for k in keys]
    for m in metrics:
        header += [f"{tables.metric_head(m, units)}<br>{x}" for x in letters]
        header += [f"Δ {x} − A" for x in letters[1:]]
    rows = []
    for _point, aggs in matched:
        row = [esc(aggs[0][k]) for k in keys]
        for m in metrics:
            row += [_cell(m, a) for a in aggs] + [_delta(m, aggs[0], a) for a in aggs[1:]]
        rows.append(row)
    n_all = max(len(s.agg) for s in sweeps)
    more = (f" {len(matched)} of the {n_all} points are in every sweep; the others are left out."
            if len(matched) < n_all else "")
    return ("<h2>Grid points</h2><p>Each sweep's mean over the runs of each point (rates: the share of its runs), "
            f"and its difference to A (Δ).{more}</p>"
            + table(header, rows, numeric=set(range(len(keys), len(header)))))


def _figure_metrics(sweeps) -> list[str]:
    wanted = ["passed"]
    for s in sweeps:
        wanted += list((s.spec.get("analysis") or {}).get("curves") or ())
    wanted.append("max_abs_error")
    out = []
    for m in wanted:
        if m in out or not all(f"{m}_mean" in s.agg_cols for s in sweeps):
            continue
        if _judged(sweeps, m):
            out.append(m)
    return out[:MAX_PANELS]


def _curve_png(sweeps, letters, key: str, units: dict) -> bytes | None:
    """Each sweep's mean of the figure's metrics against ``key``: None when there is nothing to draw."""
    from ..outputs.compare_plots import colour, png
    from ..outputs.plots import new_figure
    from .plots import y_scale

    metrics = _figure_metrics(sweeps)
    values = sorted({_norm(a[key]) for s in sweeps for a in s.agg}, key=lambda v: (isinstance(v, str), v))
    if not metrics or len(values) < 2:
        return None
    numeric = all(isinstance(v, float) for v in values)
    fig = new_figure(figsize=(9, 2.6 * len(metrics) + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(metrics), 1, sharex=True))
    for ax, m in zip(axes, metrics, strict=True):
        drawn = []
        for i, (letter, s) in enumerate(zip(letters, sweeps, strict=True)):
            others = [k for k in s.points if k != key]
            combos = list(dict.fromkeys(tuple(a[k] for k in others) for a in s.agg))[:MAX_LINES]
            for j, combo in enumerate(combos):
                pts = sorted((_norm(a[key]), cell_number(a[f"{m}_mean"])) for a in s.agg
                             if tuple(a[k] for k in others) == combo)
                shift = 0.0 if numeric else 0.08 * (i - (len(sweeps) - 1) / 2)  # categories: side by side
                xs = [p[0] if numeric else values.index(p[0]) + shift for p in pts]
                ys = np.array([p[1] for p in pts], float)
                label = letter + (f" ({', '.join(f'{k}={v}' for k, v in zip(others, combo, strict=True))})"
                                  if others else "")
                style = LINE_STYLES[j % len(LINE_STYLES)] if numeric else "none"  # no line between categories
                ax.plot(xs, ys, ls=style, marker="o", ms=5, color=colour(i), label=label)
                drawn.append(ys)
        y_scale(ax, m, np.concatenate(drawn))
        c = catalogue_metric(m)
        unit = units.get(m) or c.unit
        ax.set_ylabel(f"{c.label}" + (f" [{unit}]" if unit and c.kind not in ("share", "rate", "count") else ""))
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    if not numeric:
        axes[-1].set_xticks(range(len(values)), [str(v) for v in values])
    axes[-1].set_xlabel(key)
    fig.suptitle(f"mean per point against {key}: " + " vs ".join(f"{x} {s.path.name}" for x, s in
                                                                   zip(letters, sweeps, strict=True)), fontsize=10)
    return png(fig)
