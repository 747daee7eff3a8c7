"""The command that reruns one run of a sweep alone: ``linkedftc simulate BASE --set KEY=VALUE
...``, with the sweep's ``[set]`` and the run's own values (a linked axis expanded into its
fields, the Monte Carlo seed as ``noise.seed``), in the order the sweep applies them
(:meth:`SweepSpec.runs`), so the run it starts is the sweep's run and gives its metrics.

The sweep report builds it from the spec saved in ``sweep.json`` (:func:`saved_sweep`).
"""

from __future__ import annotations

import json
import math
import re
import shlex
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import UsageError

if TYPE_CHECKING:
    from .spec import SweepSpec

#: A string that ``--set`` reads back as itself without quotes.
WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*")


#: Parameter points of a sweep at most for which the report rebuilds its spec (loading a spec
#: checks every point: about 5-15 ms each, so 1,000 points take up to 15 s).
MAX_POINTS = 1000


def saved_sweep(meta: dict):
    """The :class:`~linkedftc.batch.spec.SweepSpec` saved in a sweep.json (``meta``), or None when it
    cannot be read again (edited, or its base scenario is gone) or has more than MAX_POINTS points:
    the report then shows no commands and says why."""
    from .spec import MAX_RUNS, sweep_from_dict

    seeds = int(((meta.get("spec") or {}).get("monte_carlo") or {}).get("seeds") or 1)
    if int(meta.get("total_runs") or 0) > MAX_POINTS * max(1, seeds):
        return None
    try:
        return sweep_from_dict(meta["spec"], str(meta.get("source", "sweep.json")), Path(meta.get("base_dir", ".")),
                               max_runs=max(MAX_RUNS, int(meta.get("max_runs") or 0)))
    except (UsageError, KeyError, TypeError, ValueError, OSError):
        return None


def toml_value(v) -> str:
    """A value as ``--set`` reads it back (scenarios.overrides.parse_override: a TOML value, else a
    bare string): ``2``, ``0.5``, ``true``, ``memory``, ``"0111"``, ``[0, 1]``."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return "nan" if math.isnan(v) else repr(v)
    if isinstance(v, str):  # a word stays bare (memory); anything else is quoted ("0111", "true")
        return v if WORD.fullmatch(v) and v not in ("true", "false", "inf", "nan") else json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(x)}" for k, x in v.items()) + "}"
    return json.dumps(str(v))


def rerun_command(base: str, overrides: dict) -> str:
    """``linkedftc simulate BASE --set K=V ...``, each argument quoted for a POSIX shell."""
    parts = ["linkedftc", "simulate", shlex.quote(base)]
    for k, v in overrides.items():
        parts += ["--set", shlex.quote(f"{k}={toml_value(v)}")]
    return " ".join(parts)


def rerun_commands(spec: SweepSpec, run_ids: list[int]) -> dict[int, str]:
    """The command of each run id of ``spec`` (ids it does not have are left out)."""
    runs = spec.runs()
    return {i: rerun_command(spec.base_name, runs[i].overrides) for i in run_ids if 0 <= i < len(runs)}
