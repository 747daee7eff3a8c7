"""A sweep folder's tables read back, and the cells its metrics are shown in: what the sweep's
``report.html`` (:mod:`linkedftc.batch.report`) and ``linkedftc compare`` of sweeps
(:mod:`linkedftc.batch.compare`) share.

Read from the folder's files alone: ``sweep.json`` (:func:`read_meta`), ``runs.csv`` and
``aggregate.csv`` (:func:`read_table`), checked whole against each other (:func:`check_complete`);
a metric's column head, value, verdict and rate as the pages show them.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from ..errors import UsageError
from ..outputs.html_page import Bad, esc, num, percent
from .catalogue import metric as catalogue_metric
from .metrics import RUN_METRICS, cell_number

#: Metric columns of the aggregate table at most (more would not fit a 1400-px page).
MAX_TABLE_METRICS = 8


def read_meta(folder: Path) -> dict:
    """sweep.json of the sweep ``folder``, or one usage error line when it is not a sweep folder."""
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


def read_table(path: Path) -> tuple[list[str], list[dict]]:
    """(the columns, the rows as dicts) of the CSV table at ``path`` (runs.csv, aggregate.csv); none
    when it is not there; one usage error line when it cannot be read."""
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


def check_complete(folder: Path, meta: dict, rows: list[dict], agg: list[dict]) -> None:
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


def metric_units(saved) -> dict:
    """Each run metric's unit, read from the base scenario's model (none when the spec is unreadable)."""
    if saved is None:
        return {}
    from .plots import metric_unit

    return {m: metric_unit(saved.base, m) for m in RUN_METRICS}


def shown_metrics(spec: dict, cols: list[str]) -> list[str]:
    """The aggregate table's metrics: the verdict's rates, then those the spec analyses, then the
    error: at most MAX_TABLE_METRICS, so that the table fits the page (all are in aggregate.csv)."""
    analysis = spec.get("analysis") or {}
    wanted = ["passed", "identified", "compensated", *((analysis.get("heatmap") or {}).get("metric", ()),),
              *(analysis.get("curves") or ()), "max_abs_error", "n_switches"]
    out = []
    for m in wanted:
        if m and m in RUN_METRICS and f"{m}_mean" in cols and m not in out:
            out.append(m)
    return out[:MAX_TABLE_METRICS]


def metric_head(m: str, units: dict, note: str = "") -> str:
    """A metric's column head: its short label, unit and name (for aggregate.csv)."""
    c = catalogue_metric(m)
    unit = units.get(m) or c.unit
    unit = ("" if c.kind in ("share", "rate", "count") or unit in ("x", "heading", "torque", "")
            else f" [{esc(unit)}]")
    return (f'<span title="{esc(c.definition)}">{esc(c.label)}{unit}</span>'
            f"<br><small><code>{esc(m)}</code>{note}</small>")


def metric_value(m: str, v, digits: int = 4) -> str:
    """A metric's cell: a count as a whole number (48,213), the rest to ``digits`` digits."""
    x = cell_number(v)
    if catalogue_metric(m).kind == "count" and math.isfinite(x) and x == round(x):
        return num(int(x))
    return num(v, digits)


def yes_no(v) -> str:
    """One run's verdict column: yes, a failing no, or - (not judged)."""
    x = cell_number(v)
    return "-" if math.isnan(x) else "yes" if x == 1 else Bad("no")


def verdict_rate(mean) -> str:
    """A verdict column's mean over a point's runs, as a rate (``-``: not judged in any run)."""
    value = cell_number(mean)
    return "-" if math.isnan(value) else percent(value)
