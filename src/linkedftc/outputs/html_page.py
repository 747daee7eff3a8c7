"""The pieces of linkedftc's HTML reports: one self-contained page (CSS inline, images as
base64 data URIs, no font, no request at view time; scripts only inline, as the run report's
zoomable time series, outputs/interactive.py) written whole or not at all."""

from __future__ import annotations

import base64
import html
import math
import os
from collections.abc import Set as AbstractSet
from pathlib import Path

from .. import __version__

#: Largest file embedded in a report (an animation above it is linked instead).
MAX_EMBED_BYTES = 20 * 2**20
MIME = {".png": "image/png", ".gif": "image/gif", ".mp4": "video/mp4", ".svg": "image/svg+xml"}

CSS = """
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;color:#1d232a;margin:0;background:#f6f7f9}
main{max-width:1180px;margin:0 auto;padding:18px 28px 40px;background:#fff}
h1{font-size:22px;margin:8px 0 2px}
h2{font-size:17px;margin:26px 0 8px;border-bottom:1px solid #dde1e6;padding-bottom:3px}
.sub{color:#5a6470;margin:0 0 10px}
table{border-collapse:collapse;margin:6px 0 10px;font-size:13px}
th,td{border:1px solid #dde1e6;padding:3px 7px;text-align:left;vertical-align:top}
th{background:#f0f2f5;font-weight:600}td.n{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
.wide{overflow-x:auto}.bad{color:#b3261e;font-weight:600}.ok{color:#1b7f3b;font-weight:600}
figure{margin:12px 0 18px}figure img,figure video{max-width:100%;border:1px solid #dde1e6}
figcaption{color:#5a6470;font-size:12.5px;margin-top:3px}
pre{background:#f6f7f9;border:1px solid #dde1e6;padding:8px;overflow:auto;max-height:420px;font-size:12px;
white-space:pre-wrap;overflow-wrap:anywhere}
code{font-size:12.5px}.swatch{display:inline-block;width:11px;height:11px;margin:0 4px 0 10px;vertical-align:-1px}
footer{color:#8a939c;font-size:12px;margin-top:30px}
.verdict{font-size:16px;padding:9px 14px;margin:10px 0 4px;border-left:6px solid}
.verdict.ok{background:#e7f4eb;border-color:#1b7f3b}.verdict.bad{background:#fbe9e7;border-color:#b3261e}
.verdict.none{background:#f0f2f5;border-color:#8a939c}td.bad{background:#fbe9e7}
tr.rerun td{border-top:none;background:#fafbfc}.cmd{font-size:12px;color:#5a6470;overflow-wrap:anywhere}
.cmd code{user-select:all}
.ts{margin:6px 0 14px}.ts canvas{display:block;cursor:crosshair}.ts-bar button{margin:0 6px 4px 0;font-size:12px}
.ts-read{font:12px/1.4 ui-monospace,monospace;color:#1d232a;min-height:34px;background:#f6f7f9;padding:2px 6px}
details>summary{cursor:pointer;color:#5a6470;margin:4px 0}
"""


def esc(value) -> str:
    """``value`` as text escaped for HTML (quotes included)."""
    return html.escape(str(value), quote=True)


def num(v, digits: int = 4, unit: str = "") -> str:
    """A number for a table cell: '-' when missing, 'never'-like text passes through."""
    if v is None or v == "":
        return "-"
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            return esc(v)
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int):
        return f"{v:,}" + unit
    if not math.isfinite(v):
        return "inf" if v > 0 else ("-inf" if v < 0 else "-")
    return f"{v:.{digits}g}" + unit


def percent(v) -> str:
    """A share ``v`` as a percentage with one decimal; ``-`` for None or a non-finite value."""
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{100 * v:.1f}&nbsp;%"


def size_text(n: float) -> str:
    """A byte count ``n`` as text (B, kB, MB, GB; powers of 1000)."""
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n} B"


class Bad(str):
    """A table cell (already escaped) that fails a criterion: drawn with the ``bad`` class."""


def _td(cell: str, right: bool) -> str:
    classes = " ".join(c for c, on in (("n", right), ("bad", isinstance(cell, Bad))) if on)
    return f'<td class="{classes}">{cell}</td>' if classes else f"<td>{cell}</td>"


def table_row(cells: list[str], numeric: AbstractSet[int] = frozenset()) -> str:
    """One ``<tr>`` of already escaped cells, as :func:`table` draws them."""
    return "<tr>" + "".join(_td(c, i in numeric) for i, c in enumerate(cells)) + "</tr>\n"


def table(header: list[str], rows: list[list[str]], numeric: AbstractSet[int] = frozenset()) -> str:
    """An HTML table of already escaped cells; columns in ``numeric`` are right-aligned, a
    :class:`Bad` cell is marked as failing."""
    head = "".join(f"<th>{h}</th>" for h in header)
    body = "".join(table_row(r, numeric) for r in rows)
    return f'<div class="wide"><table><thead><tr>{head}</tr></thead><tbody>\n{body}</tbody></table></div>'


def key_values(pairs: list[tuple[str, str]]) -> str:
    """A two-column table: a name (escaped here), then an already escaped value."""
    return ('<div class="wide"><table><tbody>'
            + "".join(f"<tr><th>{esc(k)}</th><td>{v}</td></tr>" for k, v in pairs) + "</tbody></table></div>")


def data_uri(path: Path) -> str:
    """The file at ``path`` as a base64 data: URI (its MIME type from the suffix)."""
    mime = MIME.get(path.suffix.lower(), "application/octet-stream")
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def figure(path: Path, caption: str) -> str:
    """An HTML figure embedding the image at ``path`` (a data: URI) with ``caption``."""
    return (f'<figure><img src="{data_uri(path)}" alt="{esc(path.name)}">'
            f"<figcaption>{esc(caption)} (<code>{esc(path.name)}</code>)</figcaption></figure>")


def media(path: Path, caption: str) -> str:
    """An animation: embedded when at most MAX_EMBED_BYTES, else a link to the file beside the report."""
    size = path.stat().st_size
    if size > MAX_EMBED_BYTES:
        return (f'<p>{esc(caption)}: <a href="{esc(path.name)}">{esc(path.name)}</a> ({size_text(size)}, '
                "too large to embed; it opens from the folder)</p>")
    if path.suffix.lower() == ".gif":
        return figure(path, caption)
    return (f'<figure><video controls muted loop preload="metadata" src="{data_uri(path)}"></video>'
            f"<figcaption>{esc(caption)} (<code>{esc(path.name)}</code>, {size_text(size)})</figcaption></figure>")


def page(title: str, subtitle: str, body: str) -> str:
    """A whole, self-contained HTML page with ``title``, ``subtitle`` (HTML) and ``body`` (HTML); it opens offline."""
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            '<meta name="viewport" content="width=device-width,initial-scale=1">'
            '<link rel="icon" href="data:,">'  # no favicon request
            f"<title>{esc(title)}</title><style>{CSS}</style></head>\n<body><main>\n"
            f"<h1>{esc(title)}</h1><p class=\"sub\">{subtitle}</p>\n{body}\n"
            f"<footer>Written by linkedftc {esc(__version__)} from the files of this folder; "
            "it opens offline.</footer>\n</main></body></html>\n")


def write_report(folder: Path, text: str, name: str = "report.html") -> Path:
    """``folder/name`` through a temporary file renamed over it: a reader sees the old report or
    the new one, never half of one (an OSError leaves the old one and no temporary file)."""
    path = folder / name
    tmp = folder / f".{name}.{os.getpid()}.tmp"
    try:
        with tmp.open("w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise  # an OSError: the caller says what it means for its folder
    return path
