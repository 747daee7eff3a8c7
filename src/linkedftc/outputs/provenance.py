"""The run report's section on where each value came from (issue 17, item 3), from summary.json.

``summary.json`` carries ``parameters`` (every value of the resolved scenario by its dotted key,
with unit and source: :func:`linkedftc.scenarios.provenance.parameter_record`) and ``notices``
(what the run did not do as asked: :func:`linkedftc.scenarios.provenance.scenario_notices` and
the values a change of model dropped or carried).  :func:`parameters_section` renders both.
"""

from __future__ import annotations

from .html_page import esc, num, table

#: The sources that are not a default: their rows are shown in bold.
_DEFAULTS = ("default", "model default")


def _value(v) -> str:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return esc(v)
    return num(v, 6)


def notices_section(summary: dict) -> str:
    """The notices of the run, one item each (empty when there are none)."""
    notices = summary.get("notices") or []
    if not notices:
        return ""
    items = "".join(f"<li>{esc(n)}</li>" for n in notices)
    return f'<h2>Notices</h2><p>What this run did not do as its scenario and options asked:</p><ul>{items}</ul>'


def parameters_section(summary: dict) -> str:
    """A table of every value the run used: key, value, unit and source (empty for a run written
    before summary.json carried them)."""
    record = summary.get("parameters")
    if not record:
        return ""
    rows = []
    for key, e in record.items():
        given = e["source"] not in _DEFAULTS
        source = f"<b>{esc(e['source'])}</b>" if given else esc(e["source"])
        rows.append([f"<code>{esc(key)}</code>", _value(e["value"]), esc(e.get("unit", "")), source])
    n_given = sum(e["source"] not in _DEFAULTS for e in record.values())
    return (f"<h2>Parameters and their sources</h2><p>Every value of the run ({len(record)}; {n_given} given by "
            "the scenario file, an option or a sweep, in bold; the others are defaults of the model or of "
            "linkedftc). Keys are those of <code>--set</code>.</p>"
            + table(["key", "value", "unit", "source"], rows, numeric={1}))


__all__ = ["parameters_section", "notices_section"]


def changed_values(summary: dict) -> list[str]:
    """``monitor.name = memory (--monitor)``: each value of the run that neither its scenario file
    nor a default gave (an option, ``--set``, a sweep's axis), by its key; [] for a run of the file as
    it is, or one written before the values had sources."""
    record = summary.get("parameters") or {}
    return [f"{key} = {_plain(e['value'])} ({e['source']})" for key, e in record.items()
            if isinstance(e, dict) and e.get("source") not in _DEFAULTS
            and not str(e.get("source", "scenario ")).startswith("scenario ")]


def _plain(v) -> str:
    return str(v) if isinstance(v, bool) or not isinstance(v, int | float) else f"{v:g}"
