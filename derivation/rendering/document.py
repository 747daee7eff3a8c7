"""A small report document (sections of items, tables, typeset forms) written as one
self-contained HTML file (inline CSS, presentation MathML, no script, no network) or as a
Markdown page (LaTeX in ``$$`` blocks, which GitHub renders).  derivation.rendering.verification
builds the documents; this module only writes them."""

from __future__ import annotations

import html
import re
from collections.abc import Callable
from dataclasses import dataclass, field

import sympy as sp

from . import formulas as rm
from . import prose as rt


class Code(str):
    """A table cell shown as code (a name of the project: a parameter, a record id)."""


class Unit(str):
    """A table cell that is a unit (kg m^2), typeset upright with superscripts."""


class Status(str):
    """A table cell that is a check's status, shown as its badge."""


@dataclass
class Item:
    """One checked item: a heading, its status, typeset forms (label, expression) and text."""

    anchor: str
    heading: str
    status: str = ""
    forms: list[tuple[str, object]] = field(default_factory=list)
    paras: list[tuple[str, str]] = field(default_factory=list)  # (label or "", text)
    bullets: list[str] = field(default_factory=list)


@dataclass
class Table:
    header: list[str]
    rows: list[list[object]]  # cells: text (its math typeset), Code, Unit, Status, or an expression
    caption: str = ""
    ids: list[str] = field(default_factory=list)  # an anchor per row (the record ids of a grouped check)


@dataclass
class Section:
    title: str
    anchor: str
    blocks: list = field(default_factory=list)  # Item | Table | str (a paragraph)

    def items(self) -> list[Item]:
        return [b for b in self.blocks if isinstance(b, Item)]

    def statuses(self) -> list[str]:
        """The status of each checked item, in cards and in grouped tables."""
        return [i.status for i in self.items()] + [c for b in self.blocks if isinstance(b, Table)
                                                   for row in b.rows for c in row if isinstance(c, Status)]


@dataclass
class Doc:
    title: str
    intro: list[str]
    sections: list[Section]
    statuses: tuple[str, ...] = ("verified", "erratum", "failed")


def anchor(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "x"


# --- HTML ---------------------------------------------------------------------------------------
CSS = """
body { font-family: system-ui, sans-serif; max-width: 70em; margin: 2em auto; padding: 0 1em;
       color: #1b1b1b; line-height: 1.45; }
h1 { font-size: 1.6em; } h2 { margin-top: 2em; border-bottom: 2px solid #ccc; }
h3 { font-size: 1.05em; margin: 0 0 .4em 0; } code { font-size: .95em; }
nav li { margin: .15em 0; } .counts { color: #555; }
.item { border: 1px solid #ddd; border-left: 6px solid #999; border-radius: 4px; margin: 1em 0;
        padding: .6em .9em; }
.item.verified { border-left-color: #2e7d32; } .item.erratum { border-left-color: #e69500; }
.item.failed { border-left-color: #c62828; }
.status { font-size: .8em; padding: .1em .5em; border-radius: 3px; color: #fff; margin-left: .4em; }
.status.verified { background: #2e7d32; } .status.erratum { background: #b26a00; }
.status.failed { background: #c62828; }
table.forms { border-collapse: collapse; width: 100%; }
table.forms th { text-align: left; vertical-align: top; width: 11em; font-weight: 600; color: #444;
                 padding: .3em .6em .3em 0; }
table.forms td { overflow-x: auto; max-width: 55em; padding: .2em 0; }
table.grid { border-collapse: collapse; margin: .5em 0; }
table.grid th, table.grid td { border: 1px solid #ccc; padding: .25em .6em; text-align: left; }
table.grid th { background: #f3f3f3; } table.grid caption { text-align: left; font-weight: 600; }
table.grid td .status { margin-left: 0; }
.note { color: #555; font-size: .9em; } .detail { font-size: .9em; color: #333; }
.erratum-box { background: #fff7e6; border-radius: 4px; padding: .4em .8em; margin-top: .5em; }
div.eq { overflow-x: auto; padding: .15em 0; }
math { font-family: "STIX Two Math", "Cambria Math", "Latin Modern Math", "DejaVu Math TeX Gyre", math;
       font-size: 1.1em; }
"""


def _h(text: str) -> str:
    return html.escape(str(text), quote=True)


def _form_html(expr) -> str:
    if isinstance(expr, str):
        return f'<span class="note">{_h(expr)}</span>'
    if rm.is_listed(expr):
        listed, note = rm.entries(expr)
        rows = "".join(f"<tr><th>{_h(k)}</th><td>{_form_html(v)}</td></tr>" for k, v in listed)
        return f'<div class="note">{_h(note)}</div><table class="forms">{rows}</table>'
    big = rm.too_big(expr)
    return f'<span class="note">{_h(big)}</span>' if big else f'<div class="eq">{rm.mathml(expr)}</div>'


@dataclass(frozen=True)
class CellFormat:
    """How one output (HTML, Markdown) writes a table cell of each kind."""

    math: Callable[[sp.Basic], str]  # an expression small enough to typeset
    code: Callable[[Code], str]
    unit: Callable[[Unit], str]
    status: Callable[[Status], str]
    text: Callable[[str], str]  # anything else, as prose


def _cell(cell, fmt: CellFormat) -> str:
    """A table cell in the output ``fmt``, by its kind."""
    if isinstance(cell, sp.Basic | sp.MatrixBase) and not rm.too_big(cell):
        return fmt.math(cell)
    if isinstance(cell, Code):
        return fmt.code(cell)
    if isinstance(cell, Unit):
        return fmt.unit(cell)
    if isinstance(cell, Status):
        return fmt.status(cell)
    return fmt.text(cell)


_HTML_CELL = CellFormat(math=lambda c: rm.mathml(c, display=False), code=lambda c: f"<code>{_h(c)}</code>",
                        unit=rt.unit_html, status=lambda c: f'<span class="status {_h(c)}">{_h(c)}</span>',
                        text=lambda c: rt.to_html(str(c)))


def _cell_html(cell) -> str:
    return _cell(cell, _HTML_CELL)


def _item_html(it: Item) -> str:
    status = f'<span class="status {it.status}">{_h(it.status)}</span>' if it.status else ""
    out = [f'<article class="item {it.status}" id="{_h(it.anchor)}">',
           f"<h3><code>{_h(it.anchor)}</code> {rt.to_html(it.heading)}{status}</h3>"]
    if it.forms:
        out.append('<table class="forms">' + "".join(
            f"<tr><th>{rt.to_html(label)}</th><td>{_form_html(e)}</td></tr>" for label, e in it.forms) + "</table>")
    box = it.status == "erratum" or it.status == "failed"
    if box and (it.paras or it.bullets):
        out.append('<div class="erratum-box">')
    for label, text in it.paras:
        lab = f"<strong>{_h(label)}</strong> " if label else ""
        out.append(f'<p class="detail">{lab}{rt.to_html(text)}</p>')
    if it.bullets:
        out.append("<ul>" + "".join(f"<li>{rt.to_html(b)}</li>" for b in it.bullets) + "</ul>")
    if box and (it.paras or it.bullets):
        out.append("</div>")
    out.append("</article>")
    return "\n".join(out)


def _table_html(t: Table) -> str:
    cap = f"<caption>{rt.to_html(t.caption)}</caption>" if t.caption else ""
    head = "".join(f"<th>{rt.to_html(h)}</th>" for h in t.header)
    ids = t.ids or [""] * len(t.rows)
    body = "".join((f'<tr id="{_h(i)}">' if i else "<tr>") + "".join(f"<td>{_cell_html(c)}</td>" for c in row)
                   + "</tr>" for i, row in zip(ids, t.rows, strict=True))
    return f'<table class="grid">{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def _counts(section: Section, statuses) -> str:
    n = {s: section.statuses().count(s) for s in statuses}
    return ", ".join(f"{n[s]} {s}" for s in statuses if n[s])


def to_html(doc: Doc) -> str:
    """The document as one self-contained HTML page (well-formed XML as well)."""
    toc = "".join(f'<li><a href="#{_h(s.anchor)}">{rt.to_html(s.title)}</a> <span class="counts">'
                  f"{_h(_counts(s, doc.statuses))}</span></li>" for s in doc.sections)
    parts = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8"/>',
             f"<title>{_h(doc.title)}</title>", f"<style>{CSS}</style>", "</head>", "<body>",
             f"<h1>{_h(doc.title)}</h1>"]
    parts += [f"<p>{rt.to_html(p)}</p>" for p in doc.intro]
    parts.append(f"<nav><ul>{toc}</ul></nav>")
    for s in doc.sections:
        parts.append(f'<section id="{_h(s.anchor)}"><h2>{rt.to_html(s.title)}</h2>')
        for b in s.blocks:
            parts.append(_item_html(b) if isinstance(b, Item) else _table_html(b) if isinstance(b, Table)
                         else f"<p>{rt.to_html(b)}</p>")
        parts.append("</section>")
    parts += ["</body>", "</html>", ""]
    return "\n".join(parts)


# --- Markdown -----------------------------------------------------------------------------------
def _m(text: str) -> str:
    """Plain text safe in Markdown (no emphasis, math, HTML or table breaks; `code` stays code)."""
    return re.sub(r"([\\*_$|<>\[\]])", r"\\\1", str(text))


def _t(text: str) -> str:
    """Prose for Markdown, its math as $...$ (derivation.rendering.prose)."""
    return rt.to_markdown(str(text), _m)


def _form_md(expr) -> list[str]:
    if isinstance(expr, str):
        return [f"*{_m(expr)}*", ""]
    if rm.is_listed(expr):
        listed, note = rm.entries(expr)
        out = [f"*{_m(note)}*", ""]
        for k, v in listed:
            big = rm.too_big(v)
            if big or len(rm.latex_lines(v)) == 1:
                out += [f"- `{k}`: *{_m(big)}*" if big else f"- `{k}`: ${rm.latex(v)}$"]
            else:
                out += [f"- `{k}`:", "", "$$", rm.latex_display(v), "$$", ""]
        return out + [""]
    big = rm.too_big(expr)
    return [f"*{_m(big)}*", ""] if big else ["$$", rm.latex_display(expr), "$$", ""]


_MD_CELL = CellFormat(math=lambda c: f"${rm.latex(c)}$".replace("|", "\\vert "), code=lambda c: f"`{c}`",
                      unit=rt.unit_latex, status=lambda c: f"**{c}**", text=lambda c: _t(c).replace("|", "\\vert "))


def _cell_md(cell) -> str:
    return _cell(cell, _MD_CELL)


def to_markdown(doc: Doc) -> str:
    """The document as a Markdown page for a repository (GitHub renders the ``$$`` blocks)."""
    out = [f"# {_m(doc.title)}", ""]
    for p in doc.intro:
        out += [_t(p), ""]
    out += [f"- [{_t(s.title)}](#{s.anchor}): {_counts(s, doc.statuses)}" for s in doc.sections] + [""]
    for s in doc.sections:
        out += [f'<a id="{s.anchor}"></a>', "", f"## {_t(s.title)}", ""]
        for b in s.blocks:
            if isinstance(b, Item):
                status = f" — **{b.status}**" if b.status else ""
                out += [f'<a id="{b.anchor}"></a>', "", f"### `{b.anchor}` {_t(b.heading)}{status}", ""]
                for label, e in b.forms:
                    out += [f"**{_t(label)}**", ""] + _form_md(e)
                for label, text in b.paras:
                    out += [(f"**{_m(label)}** " if label else "") + _t(text), ""]
                out += [f"- {_t(x)}" for x in b.bullets] + ([""] if b.bullets else [])
            elif isinstance(b, Table):
                out += ([f"*{_t(b.caption)}*", ""] if b.caption else [])
                out += ["| " + " | ".join(_cell_md(h) for h in b.header) + " |",
                        "|" + "---|" * len(b.header)]
                out += ["| " + " | ".join(_cell_md(c) for c in row) + " |" for row in b.rows] + [""]
            else:
                out += [_t(b), ""]
    return "\n".join(out)
