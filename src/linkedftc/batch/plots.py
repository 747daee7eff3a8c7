"""Sweep figures: a heat map of a metric over two grid fields, and each metric against each
varied field, drawn with axes that fit the data (batch/catalogue.py):

- a categorical field (``monitor.name``) as boxes over its seeds (replicates), else as bars;
- a numeric field spaced geometrically (gains that double) on a log axis, and a count
  (``n_switches``: 48,000 against 5) or any metric spanning decades on a log axis;
- one line (or group of boxes/bars) per value of a second varied field, never a band drawn
  from another field's values;
- a band (5-95 %, or min-max for fewer than 10 seeds) only where a point has replicates:
  Monte Carlo seeds and no other field folded in.  A point that folds in further fields
  shows their median, and the title says over what.

Each figure's title says what it shows and over how many runs; the axes carry the units of
the metrics (those of the base scenario's logged columns, ``LoopStructure.log_units``) and of
the fields that have one (a model parameter's, from the manifest; times in s).  Each figure is
written to a temporary file and renamed, so an interrupted sweep never leaves half a PNG."""

from __future__ import annotations

import os
import textwrap
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..outputs.plots import new_figure
from .catalogue import CATALOGUE, geometric, spans_decades
from .metrics import cell_number, is_number_text

if TYPE_CHECKING:
    from .spec import SweepSpec

#: The unit of each run metric (batch.metrics.RUN_METRICS), from the catalogue.
METRIC_UNITS = {name: m.unit for name, m in CATALOGUE.items()}


def metric_unit(base, metric: str) -> str:
    """A run metric's unit, a logged column's read from the ``base`` scenario's model."""
    from ..scenarios.loop_inputs import loop_structure

    unit = METRIC_UNITS.get(metric, "")
    if unit in ("x", "heading", "torque"):
        st = loop_structure(base)
        chain = st.chain
        column = {"x": chain.coordinates[0], "heading": chain.tracked_heading, "torque": chain.torques[0]}[unit]
        unit = st.log_units[column]
    return unit


def metric_label(spec: SweepSpec, metric: str) -> str:
    """``metric [unit]``, the unit read from the base scenario's model."""
    unit = metric_unit(spec.base, metric)
    return f"{metric} [{unit}]" if unit else metric


def field_label(spec: SweepSpec, field: str) -> str:
    """A varied field with its unit where it has one: a parameter's, or s for a time."""
    from ..model.generated import model_manifest

    if field in getattr(spec, "linked", {}):  # a linked axis (batch/linked.py): a factor on its fields' base values
        return f"{field} [× the base value]"
    name = field.rpartition(".")[2]
    if field.startswith(("parameters.", "plant.")):
        info = {e["name"]: e["unit"] for e in model_manifest(spec.base.model)["parameter_info"]}
        if info.get(name):
            return f"{field} [{info[name]}]"
    if name in ("time", "duration", "dt", "T_min", "period"):
        return f"{field} [s]"
    return field


def _title(fig, spec: SweepSpec, what: str) -> None:
    """What the figure shows, wrapped to its width, then the sweep and its base scenario."""
    width = int(11 * fig.get_figwidth())  # characters of 10-pt text across the figure
    fig.suptitle(f"{textwrap.fill(what, width)}\nsweep {spec.source} (base scenario '{spec.base_name}')",
                 fontsize=10)


def _runs_per_point(rows: list[dict], fields: list[str]) -> str:
    counts = Counter(tuple(r.get(f) for f in fields) for r in rows)
    lo, hi = (min(counts.values()), max(counts.values())) if counts else (0, 0)
    return f"{lo} run{'s' * (hi != 1)}" if lo == hi else f"{lo}-{hi} runs"


def _numeric(values) -> bool:
    return all(is_number_text(v) for v in values)


#: The field of the sensor-noise seed: Monte-Carlo repetitions, averaged over in the aggregated table.
SEED_FIELD = "noise.seed"


def heatmap(spec: SweepSpec, agg: list[dict], folder: Path, rows: list[dict] | None = None) -> Path | None:
    """The [analysis] heatmap (the mean of a metric over two grid axes) as heatmap.png; None when the spec asks for
    none."""
    hm = spec.heatmap
    if not hm:
        return None
    xs, ys = spec.grid[hm["x"]], spec.grid[hm["y"]]
    # The aggregated points average over noise.seed (batch/metrics.aggregate): an axis of seeds reads the runs.
    by_seed = SEED_FIELD in (hm["x"], hm["y"]) and rows is not None
    points, metric = (rows, hm["metric"]) if by_seed else (agg, f"{hm['metric']}_mean")
    Z = np.full((len(ys), len(xs)), np.nan)
    for a in points or ():
        try:
            i, j = ys.index(_cast(a[hm["y"]], ys)), xs.index(_cast(a[hm["x"]], xs))
        except ValueError:
            continue
        # several points share (x, y) when other fields vary too: show the mean over them
        Z[i, j] = np.nanmean([Z[i, j], cell_number(a[metric])]) if np.isfinite(Z[i, j]) else cell_number(a[metric])
    fig = new_figure(figsize=(6.5, 5), layout="constrained")
    ax = fig.subplots()
    finite = Z[np.isfinite(Z)]
    log = hm["metric"] in CATALOGUE and CATALOGUE[hm["metric"]].kind == "count" and spans_decades(finite, 30.0)
    from matplotlib.colors import LogNorm

    im = ax.imshow(Z, origin="lower", aspect="auto", cmap="viridis", norm=LogNorm() if log else None)
    ax.set_xticks(range(len(xs)), [f"{v:g}" if isinstance(v, float) else str(v) for v in xs])
    ax.set_yticks(range(len(ys)), [f"{v:g}" if isinstance(v, float) else str(v) for v in ys])
    for i in range(len(ys)):
        for j in range(len(xs)):
            if np.isfinite(Z[i, j]):
                ax.text(j, i, f"{Z[i, j]:.3g}", ha="center", va="center", fontsize=7,
                        color="w" if (np.log(Z[i, j]) < np.nanmean(np.log(Z)) if log else Z[i, j] < np.nanmean(Z))
                        else "k")
    ax.set_xlabel(field_label(spec, hm["x"]))
    ax.set_ylabel(field_label(spec, hm["y"]))
    fig.colorbar(im, ax=ax, label=f"mean {metric_label(spec, hm['metric'])}" + (" (log scale)" if log else ""))
    each = f" ({_runs_per_point(rows, [hm['x'], hm['y']])} each)" if rows else ""
    _title(fig, spec, f"Mean of {hm['metric']} over the runs of each ({hm['x']}, {hm['y']}) cell{each}")
    path = folder / f"heatmap_{hm['metric']}.png"
    _save(fig, path)
    return path


def _cast(v, values):
    if isinstance(values[0], str):
        return str(v)
    return type(values[0])(float(v))


#: Lines (values of the second field) in one panel at most; a field with more is folded in.
MAX_LINES = 8


def _values(rows: list[dict], f: str) -> list:
    """The distinct values of a field in runs.csv, in numeric order where they are numbers."""
    return sorted({r[f] for r in rows}, key=lambda v: (0, float(v), "") if is_number_text(v) else (1, 0.0, str(v)))


def _text(v) -> str:
    return f"{float(v):g}" if is_number_text(v) else str(v)


def _samples(rows: list[dict], m: str, match: dict) -> np.ndarray:
    """Metric ``m`` of the runs that finished and match every field of ``match`` (NaN dropped)."""
    vals = np.array([cell_number(r.get(m)) for r in rows if all(r.get(k) == v for k, v in match.items())],
                    dtype=float)
    return vals[~np.isnan(vals)]


def y_scale(ax, m: str, values: np.ndarray) -> str:
    """Log (or symlog, with zeros) for a count or any non-share metric spanning decades."""
    kind = CATALOGUE[m].kind if m in CATALOGUE else ""
    finite = values[np.isfinite(values)]
    if kind in ("share", "rate"):
        ax.set_ylim(-0.04, 1.04)
        return "linear"
    if kind == "count" and finite.size and finite.min() == 0 and finite.max() >= 50:
        ax.set_yscale("symlog", linthresh=1.0)
        return "symlog"
    if spans_decades(finite, 30.0 if kind == "count" else 100.0):
        ax.set_yscale("log")
        return "log"
    return "linear"


def _band_text(n: int) -> str:
    return "5-95 %" if n >= 10 else "min-max"


def sweep_layout(spec: SweepSpec, rows: list[dict], f: str) -> dict:
    """How the figure of field ``f`` is drawn: its x values and kind, the second field (one line
    per value), the fields folded into each point, and whether a point's runs are replicates."""
    fields = [g for g in spec.varied if g != "noise.seed" and len(_values(rows, g)) >= 2]
    others = [g for g in fields if g != f]
    values = _values(rows, f)
    numeric = all(is_number_text(v) for v in values)
    few = [g for g in others if len(_values(rows, g)) <= MAX_LINES and g not in spec.random]
    second = few[0] if few else None  # one line per value: only for a field of a few values
    rest = [g for g in others if g != second]
    n_seeds = len(spec.seeds)
    return {"values": values, "numeric": numeric, "log_x": numeric and geometric(values), "second": second,
            "scatter": f in spec.random,
            "lines": _values(rows, second) if second else [None], "rest": rest,
            "replicates": n_seeds if n_seeds >= 2 and not rest else 0}


def _what(spec: SweepSpec, rows: list[dict], f: str, lay: dict) -> str:
    """The figure's title: what each mark is."""
    metrics = ", ".join(spec.curves)
    head = f"{metrics} against {f}" + (f", one {'colour' if lay['numeric'] else 'group'} per value of "
                                       f"{lay['second']}" if lay["second"] else "")
    if lay["rest"]:
        n = len({tuple(r.get(g) for g in lay["rest"]) for r in rows})
        seeds = f" and {len(spec.seeds)} seeds" if spec.seeds else ""
        return f"{head}: each point the median over {', '.join(lay['rest'])} ({n} combinations{seeds})"
    if lay["replicates"]:
        k = lay["replicates"]
        if lay["numeric"]:
            return f"{head}: median and {_band_text(k)} band over the {k} noise seeds of each point"
        return (f"{head}: box of the {k} noise seeds of each point (median, quartiles, whiskers to 1.5 IQR; "
                f"dots: the seeds)")
    return f"{head}: one run per point ({_runs_per_point(rows, [f] + ([lay['second']] if lay['second'] else []))})"


def _draw(ax, rows: list[dict], m: str, f: str, lay: dict) -> np.ndarray:
    """One metric's panel; returns every value drawn (for the y scale)."""
    values, second, lines = lay["values"], lay["second"], lay["lines"]
    n_lines, drawn = len(lines), []
    x = np.array([float(v) for v in values]) if lay["numeric"] else np.arange(len(values), dtype=float)
    width = 0.8 / n_lines
    for j, s in enumerate(lines):
        colour = f"C{j % 10}"
        label = f"{second} = {_text(s)}" if second else None
        groups = [_samples(rows, m, {f: v, **({second: s} if second else {})}) for v in values]
        drawn.extend(groups)
        med = np.array([np.median(g) if g.size else np.nan for g in groups])
        if lay["numeric"]:
            if lay["replicates"]:
                q = (5, 95) if lay["replicates"] >= 10 else (0, 100)
                lo, hi = (np.array([np.percentile(g[np.isfinite(g)], p) if np.isfinite(g).any() else np.nan
                                    for g in groups]) for p in q)
                ax.fill_between(x, lo, hi, alpha=0.18, color=colour, lw=0)
            ax.plot(x, med, "o" if lay["scatter"] else "o-", color=colour, ms=3.5, label=label)
            continue
        pos = x - 0.4 + width * (j + 0.5)
        if lay["replicates"]:
            finite = [g[np.isfinite(g)] for g in groups]
            keep = [i for i, g in enumerate(finite) if g.size]
            if keep:
                box = ax.boxplot([finite[i] for i in keep], positions=pos[keep], widths=0.85 * width,
                                 patch_artist=True, manage_ticks=False, flierprops={"ms": 2.5})
                for b in box["boxes"]:
                    b.set(facecolor=colour, alpha=0.45)
                for med_line in box["medians"]:
                    med_line.set(color="k")
                rng = np.random.default_rng(0)  # the seeds themselves, spread across the box (fixed jitter)
                for i in keep:
                    ax.plot(pos[i] + rng.uniform(-0.25, 0.25, finite[i].size) * width, finite[i], ".",
                            color="k", ms=2.5, alpha=0.55, zorder=3)
            ax.plot([], [], "s", color=colour, alpha=0.45, label=label)
        else:
            ax.bar(pos, med, width=0.85 * width, color=colour, label=label)
    return np.concatenate(drawn) if drawn else np.zeros(0)


def curve_figure(spec: SweepSpec, rows: list[dict], f: str):
    """The figure of every analysed metric against field ``f`` (None when ``f`` takes one value)."""
    lay = sweep_layout(spec, rows, f)
    if len(lay["values"]) < 2:
        return None
    from matplotlib.ticker import MaxNLocator

    ok = [r for r in rows if cell_number(r.get("status")) >= 0]
    fig = new_figure(figsize=(7.5, 2.7 * len(spec.curves) + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(spec.curves), 1, sharex=True))
    for ax, m in zip(axes, spec.curves, strict=True):
        if y_scale(ax, m, _draw(ax, ok, m, f, lay)) == "linear":
            ax.ticklabel_format(axis="y", useOffset=False)  # 1.04515 as itself, not "1e-5 + 1.0451"
            if m in CATALOGUE and CATALOGUE[m].kind == "count":
                ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylabel(textwrap.fill(metric_label(spec, m), 28))  # long labels would run into the next panel's
        ax.grid(alpha=0.3, which="major")
    if lay["second"] and len(lay["lines"]) <= 12:
        axes[0].legend(loc="best", fontsize=8, ncols=min(3, len(lay["lines"])))
    if lay["log_x"]:
        axes[-1].set_xscale("log")
        axes[-1].minorticks_off()
    n = len(lay["values"])
    if lay["numeric"]:
        axes[-1].set_xticks([float(v) for v in lay["values"]], [_text(v) for v in lay["values"]])
    else:
        axes[-1].set_xticks(range(n), [str(v) for v in lay["values"]])
        axes[-1].set_xlim(-0.6, n - 0.4)
    axes[-1].set_xlabel(field_label(spec, f) + (" (log axis)" if lay["log_x"] else ""))
    _title(fig, spec, _what(spec, rows, f, lay))
    return fig


def curves(spec: SweepSpec, rows: list[dict], folder: Path) -> list[Path]:
    """For each varied field: each metric against that field (see the module docstring)."""
    out = []
    for f in [g for g in spec.varied if g != "noise.seed"]:
        fig = curve_figure(spec, rows, f)
        if fig is None:
            continue
        path = folder / f"curves_{f.replace('.', '_').replace('[', '').replace(']', '')}.png"
        _save(fig, path)
        out.append(path)
    return out


def _save(fig, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fig.savefig(tmp, dpi=110, format="png")
    os.replace(tmp, path)


def plot_sweep(spec: SweepSpec, rows: list[dict], agg: list[dict], folder: Path) -> list[Path]:
    """Every figure of a sweep (its curves and heatmap) into ``folder``; the paths written."""
    paths = curves(spec, rows, folder)
    hm = heatmap(spec, agg, folder, rows)
    return paths + ([hm] if hm else [])
