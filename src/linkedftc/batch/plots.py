"""Sweep figures: a heat map of a metric over two grid fields, and metric-vs-field curves
with the 5-95 % percentile band over the Monte Carlo seeds.  Each figure's title says what it
shows and over how many runs; the axes carry the units of the metrics (those of the base
scenario's logged columns, ``LoopStructure.log_units``) and of the fields that have one (a
model parameter's, from the manifest; times in s).  Each figure is written to a temporary
file and renamed, so an interrupted sweep never leaves half a PNG."""

from __future__ import annotations

import os
import textwrap
from collections import Counter
from pathlib import Path

import numpy as np

from ..outputs.plots import new_figure
from .metrics import cell_number, is_number_text

#: The unit of each run metric (batch.metrics.RUN_METRICS): a logged column whose unit it has
#: ("x": the tracked point's; "heading": theta_N's; "torque": tau's), or the unit itself.
METRIC_UNITS = {"max_abs_error": "x", "max_abs_e_theta": "heading", "max_final_error": "x", "rms_error": "x",
                "n_switches": "switches", "min_share_after_settle": "share of the window, 0-1",
                "worst_time_to_hold": "s", "identification_rate": "share of the failure windows, 0-1",
                "peak_torque": "torque",
                **dict.fromkeys(("identified", "compensated", "passed", "saturated", "slipped"),
                                "share of the runs, 0-1")}


def metric_label(spec, metric: str) -> str:
    """``metric [unit]``, the unit read from the base scenario's model."""
    from ..loop.inputs import loop_structure

    st = loop_structure(spec.base)
    chain, units = st.chain, st.log_units
    columns = {"x": chain.coordinates[0], "heading": chain.tracked_heading, "torque": chain.torques[0]}
    unit = METRIC_UNITS.get(metric)
    unit = units[columns[unit]] if unit in columns else unit
    return f"{metric} [{unit}]" if unit else metric


def field_label(spec, field: str) -> str:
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


def _title(fig, spec, what: str) -> None:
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


def heatmap(spec, agg: list[dict], folder: Path, rows: list[dict] | None = None) -> Path | None:
    hm = spec.heatmap
    if not hm:
        return None
    xs, ys = spec.grid[hm["x"]], spec.grid[hm["y"]]
    metric = f"{hm['metric']}_mean"
    Z = np.full((len(ys), len(xs)), np.nan)
    for a in agg:
        try:
            i, j = ys.index(_cast(a[hm["y"]], ys)), xs.index(_cast(a[hm["x"]], xs))
        except ValueError:
            continue
        # several points share (x, y) when other fields vary too: show the mean over them
        Z[i, j] = np.nanmean([Z[i, j], cell_number(a[metric])]) if np.isfinite(Z[i, j]) else cell_number(a[metric])
    fig = new_figure(figsize=(6.5, 5), layout="constrained")
    ax = fig.subplots()
    im = ax.imshow(Z, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [f"{v:g}" if isinstance(v, float) else str(v) for v in xs])
    ax.set_yticks(range(len(ys)), [f"{v:g}" if isinstance(v, float) else str(v) for v in ys])
    for i in range(len(ys)):
        for j in range(len(xs)):
            if np.isfinite(Z[i, j]):
                ax.text(j, i, f"{Z[i, j]:.3g}", ha="center", va="center", fontsize=7,
                        color="w" if Z[i, j] < np.nanmean(Z) else "k")
    ax.set_xlabel(field_label(spec, hm["x"]))
    ax.set_ylabel(field_label(spec, hm["y"]))
    fig.colorbar(im, ax=ax, label=f"mean {metric_label(spec, hm['metric'])}")
    each = f" ({_runs_per_point(rows, [hm['x'], hm['y']])} each)" if rows else ""
    _title(fig, spec, f"Mean of {hm['metric']} over the runs of each ({hm['x']}, {hm['y']}) cell{each}")
    path = folder / f"heatmap_{hm['metric']}.png"
    _save(fig, path)
    return path


def _cast(v, values):
    if isinstance(values[0], str):
        return str(v)
    return type(values[0])(float(v))


def curves(spec, rows: list[dict], folder: Path) -> list[Path]:
    """For each varied field: each metric's median and 5-95 % band against that field."""
    out = []
    fields = [f for f in spec.varied if f != "noise.seed"]
    for f in fields:
        values = sorted({r[f] for r in rows}, key=lambda v: float(v) if is_number_text(v) else str(v))
        if len(values) < 2:
            continue
        numeric = _numeric(values)
        fig = new_figure(figsize=(7, 2.6 * len(spec.curves)), layout="constrained")
        axes = np.atleast_1d(fig.subplots(len(spec.curves), 1, sharex=True))
        x = np.array([float(v) for v in values]) if numeric else np.arange(len(values))
        for ax, m in zip(axes, spec.curves, strict=True):
            stats = []
            for v in values:
                ok = [r for r in rows if r[f] == v and cell_number(r.get("status")) >= 0]
                vals = np.array([cell_number(r.get(m)) for r in ok])
                vals = vals[np.isfinite(vals)]
                stats.append(np.percentile(vals, (5, 50, 95)) if vals.size else (np.nan,) * 3)
            lo, med, hi = np.array(stats).T
            ax.fill_between(x, lo, hi, alpha=0.25, color="C0", label="5-95 % of runs")
            ax.plot(x, med, "o-", color="C0", ms=3, label="median")
            ax.set_ylabel(textwrap.fill(metric_label(spec, m), 28))  # long labels would run into the next panel's
            ax.grid(alpha=0.3)
        axes[0].legend(loc="best", fontsize=8)
        if not numeric:
            axes[-1].set_xticks(x, [str(v) for v in values])
        axes[-1].set_xlabel(field_label(spec, f))
        _title(fig, spec, f"{', '.join(spec.curves)} against {f}: median and 5-95 % band of the runs at each "
                          f"value ({_runs_per_point(rows, [f])} each)")
        path = folder / f"curves_{f.replace('.', '_').replace('[', '').replace(']', '')}.png"
        _save(fig, path)
        out.append(path)
    return out


def _save(fig, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fig.savefig(tmp, dpi=110, format="png")
    os.replace(tmp, path)


def plot_sweep(spec, rows: list[dict], agg: list[dict], folder: Path) -> list[Path]:
    paths = curves(spec, rows, folder)
    hm = heatmap(spec, agg, folder, rows)
    return paths + ([hm] if hm else [])
