"""The run report's interactive time series: the tracked point's error (with the verdict's
``max_error``), the wheel torques (with ±τ_max where the scenario has [limits]) and the laws
(active and true) over the run, in one canvas per panel that a reader zooms with the
mouse wheel, pans by dragging, resets with a double click or jumps to a failure with a button,
and reads off under the cursor (time and every series' value).

Offline and small: one inline script (no library, no request) and the data inlined with it.
Each series is reduced to the min and max of at most :data:`BUCKETS` buckets of logged rows
(every spike stays visible; a bucket holds one row when the log is short) and quantised to
16 bits over its own range (a step of range / 65,534: 1.7e-5 m on paper's 1.14-m e_y), sent as base64;
the read-out says when a bucket spans several rows (``min … max``).  For the 500-s ``paper``
run (50,000 logged rows, 9 series) this adds 0.16 MB to the page (0.62 -> 0.78 MB).
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np

from .html_page import esc
from .run_reader import RunRecord

#: Buckets per series at most (the page's width is about 1,100 px: two buckets a pixel).
BUCKETS = 2500
#: Colours of the series of a panel, in order (matplotlib's tab10).
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")
#: The script, kept beside this module (plain JavaScript, no build step).
SCRIPT = Path(__file__).with_name("interactive.js")
#: Code of a missing value in the 16-bit series.
MISSING = -32768


def bucket_edges(n: int, buckets: int = BUCKETS) -> np.ndarray:
    """Row indices where each bucket starts, and ``n``: one row per bucket when ``n <= buckets``."""
    return np.unique(np.linspace(0, n, min(n, buckets) + 1).astype(np.int64))


def envelope(y: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The min and max of ``y`` over each bucket (NaN where a bucket holds a NaN)."""
    y = np.asarray(y, dtype=float)
    return np.minimum.reduceat(y, edges[:-1]), np.maximum.reduceat(y, edges[:-1])


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).astype("<" + a.dtype.str[1:]).tobytes()).decode("ascii")


def quantise(lo_hi: tuple[np.ndarray, np.ndarray]) -> dict:
    """A series' bucket minima and maxima as 16-bit codes over its finite range (MISSING: NaN)."""
    lo, hi = lo_hi
    both = np.concatenate([lo, hi])
    finite = both[np.isfinite(both)]
    a, b = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    span = (b - a) or 1.0

    def code(v):
        q = np.rint((np.clip(v, a, b) - a) / span * 65534.0) - 32767.0
        return np.where(np.isfinite(v), q, MISSING).astype(np.int16)

    return {"a": a, "span": span, "lo": _b64(code(lo)), "hi": _b64(code(hi))}


def _series(name: str, label: str, y: np.ndarray, edges: np.ndarray, i: int) -> dict:
    return {"name": name, "label": label, "colour": COLOURS[i % len(COLOURS)], **quantise(envelope(y, edges))}


def panels(run: RunRecord, max_error: float | None = None) -> list[dict]:
    """What the interactive figure draws: the error, torque and law panels of the run's columns."""
    cols, units = run.columns, run.units
    edges = bucket_edges(len(run.t))
    x, y = ("x_tracked", "y_tracked") if "x_tracked" in cols else ("x", "y")
    out = []
    if {x, y, "x_d", "y_d"} <= set(cols):
        ex, ey = cols[x] - cols["x_d"], cols[y] - cols["y_d"]
        unit = units.get(x, "m")
        out.append({"title": "tracking error of the tracked point", "unit": unit,
                    "series": [_series("|e|", "|e| (the verdict's distance)", np.hypot(ex, ey), edges, 0),
                               _series("e_x", "e_x = x − x_d", ex, edges, 1),
                               _series("e_y", "e_y = y − y_d", ey, edges, 2)],
                    "hlines": [] if max_error is None else [{"y": max_error, "label": "verdict's max_error"}]})
    torques = [k for k in cols if k.startswith("tau_")]
    tau_max = (run.scenario.get("limits") or {}).get("tau_max")
    if torques:
        limits = [] if tau_max is None else [{"y": float(tau_max), "label": "τ_max"},
                                             {"y": -float(tau_max), "label": "−τ_max"}]
        out.append({"title": "wheel torques", "unit": units.get(torques[0], ""), "hlines": limits,
                    "series": [_series(k.replace("tau_", "τ"), k, cols[k], edges, i) for i, k in enumerate(torques)]})
    laws = [k for k in ("active_law", "true_pattern") if k in cols]
    if laws:
        out.append({"title": "law in force and true law (index in the bank)", "unit": "", "hlines": [],
                    "series": [_series(k.replace("_pattern", " law").replace("_", " "), k, cols[k].astype(float),
                                       edges, i) for i, k in enumerate(laws)]})
    return out


def figure_data(run: RunRecord, max_error: float | None = None) -> dict:
    """Everything the script draws, as JSON-ready values."""
    t = np.asarray(run.t, dtype=float)
    edges = bucket_edges(len(t))
    marks = [{"t": float(w["start"]), "label": f"window {w['window']}: {w['true_pattern']}"}
             for w in run.summary["windows"] if w["window"] > 1 or "0" in w["true_pattern"]]
    return {"t0": _b64(t[edges[:-1]].astype(np.float32)), "t1": _b64(t[edges[1:] - 1].astype(np.float32)),
            "rows": int(len(t)), "buckets": int(len(edges) - 1), "duration": float(max(run.duration, t[-1])),
            "panels": panels(run, max_error), "marks": marks}


def interactive_section(run: RunRecord, verdict: dict | None = None) -> str:
    """The report's section: the canvases, the read-out, the data and the script (empty for a run
    without logged rows)."""
    if len(run.t) < 2:
        return ""
    max_error = (verdict or {}).get("criteria", {}).get("max_error")
    data = figure_data(run, max_error)
    if not data["panels"]:
        return ""
    buttons = "".join(f'<button type="button" data-t="{m["t"]:.17g}">{esc(m["label"])}</button>'
                      for m in data["marks"])
    text = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    rows = (f"{data['rows']:,} logged rows" + (f" in {data['buckets']:,} buckets (each drawn as its min and max)"
                                                if data["buckets"] < data["rows"] else ""))
    return ("<h2>Time series</h2><p>Wheel: zoom in time around the cursor; drag: pan; double click or "
            "<b>whole run</b>: reset; a failure's button: the seconds around it. Under the cursor: each series' "
            f"value (<i>min … max</i> where a bucket holds several rows). {rows}.</p>"
            f'<div id="ts" class="ts"><div class="ts-bar"><button type="button" data-t="">whole run</button>'
            f'{buttons}</div><div class="ts-read">&nbsp;</div></div>'
            f"<script>const LINKEDFTC_SERIES = {text};\n{SCRIPT.read_text(encoding='utf-8')}</script>")
