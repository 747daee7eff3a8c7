"""Text shared by the exported C files: templates (package data), literals, the parameter struct,
its checks and the signal listings of a header."""

from __future__ import annotations

from importlib import resources
from string import Template

from .parameters import BOUNDS, Parameter, Signal


def template(name: str) -> Template:
    """A C template of the package data (``linkedftc/export/templates``)."""
    return Template(resources.files("linkedftc.export").joinpath("templates", name).read_text(encoding="utf-8"))


def c_number(x: float) -> str:
    """A C literal that reads back as exactly ``x`` (repr round-trips; C's strtod rounds correctly)."""
    text = repr(float(x))
    return text if any(c in text for c in ".en") else text + ".0"


def signal_lines(prefix: str, signals: list[Signal], what: str) -> str:
    """C ``#define`` lines naming each signal's index in the array ``what``, with its unit and description."""
    width = max(len(s.name) for s in signals)
    return "\n".join(f"#define {prefix}_{s.name:<{width}} {i:>2} /* {what}[{i}]: {s.name} [{s.unit or '-'}], "
                     f"{s.description} */" for i, s in enumerate(signals))


def param_struct(params: list[Parameter]) -> str:
    """The C struct of the parameters, one nested struct per group."""
    out, group = [], None
    for p in params:
        if p.group != group:
            if group is not None:
                out.append(f"  }} {group};\n")
            out.append("  struct {\n")
            group = p.group
        unit = f"{p.unit}, " if p.unit else ""
        out.append(f"    double {p.name}; /* {unit}{BOUNDS[p.bound][1]}: {p.description} "
                   f"(scenario: {p.value!r}) */\n")
    out.append(f"  }} {group};\n")
    return "".join(out)


def checks(params: list[Parameter]) -> str:
    """The body of a ``*_check_params``: the index of the first parameter out of its bound."""
    return "".join(f"  v = p->{p.path}; if (!(isfinite(v) && {BOUNDS[p.bound][0]})) return {i};\n"
                   for i, p in enumerate(params))
