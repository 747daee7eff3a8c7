"""Where each value of a run came from, and what the user asked for that the run will not do.

A scenario's values come from four places (issue 17, item 3): the model's manifest or the
toolkit's own defaults (``model default``, ``default``), the scenario file (``scenario paper.toml``),
an override (``--set``) and a sweep (``sweep gains.toml axis gains.k1``).  :class:`Sources` maps
the dotted keys of the TOML vocabulary (``parameters.m2``, ``gains.k1``, ``failures[1].time``) to
the label of the place that gave them; a key the map lacks took its default.
:func:`apply_tracked` applies overrides and keeps the map, and says (one line per table) what
a change of model dropped and what carried.  :func:`parameter_record` is the ``parameters``
table of ``summary.json``: every value of the resolved scenario with its unit and source.
:func:`scenario_notices` lists what the run will not do although the scenario asks for it:
failures that start at or after its end, options without effect for its monitor or noise.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

from ..loop.monitors import DEFAULT_MONITOR, MONITORS
from ..loop.turning import has_trailer_bound
from ..model.generated import DEFAULT_MODEL, available_models, model_chain, model_manifest
from .overrides import STRUCTURAL_KEYS, apply_override, current_law, knows, model_change

if TYPE_CHECKING:
    from ..scenarios.scenario import Scenario

#: The label of a value the scenario did not give: a model parameter's, and any other.
MODEL_DEFAULT, DEFAULT = "model default", "default"
#: Tables that an override of the key on the left resets to defaults (when it changes the value).
RESETS = {"model": ("parameters", "plant"), "controller.kinematic": ("gains",), "reference.kind": ("reference",),
          "monitor.name": ("monitor",)}
#: Units of the values that are not a model parameter or a measured signal.
UNITS = {"duration": "s", "dt": "s", "switching.gamma": "1/s", "switching.T_min": "s", "monitor.lambda": "1/s",
         "limits.tau_max": "N m", "sampling.period": "s", "sampling.delay": "samples", "logging.interval": "s",
         "failures.time": "s", "failures.stuck": "N m",
         "verdict.settle": "s", "verdict.error_settle": "s", "verdict.max_error": "m"}  # [verdict], if present
#: Keys of a scenario that are text about it, not values it uses.
NOT_VALUES = ("name", "description")
_INDEX = re.compile(r"\[\d+\]")

Sources = dict[str, str]


def leaves(data: object, prefix: str = "") -> dict[str, object]:
    """Every leaf of a TOML-shaped dict by its dotted key (``gains.k1``, ``failures[1].time``)."""
    if isinstance(data, dict):
        out: dict[str, object] = {}
        for k, v in data.items():
            out.update(leaves(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    if isinstance(data, list) and (prefix in ("bank", "failures") or any(isinstance(v, dict) for v in data)):
        out = {}
        for i, v in enumerate(data):
            out.update(leaves(v, f"{prefix}[{i}]"))
        return out
    return {prefix: data}


def file_sources(data: dict, label: str) -> Sources:
    """Every value a scenario file writes, labelled ``label`` (e.g. ``scenario paper.toml``)."""
    return {k: label for k in leaves(data) if k.split(".")[0] not in NOT_VALUES}


def _under(key: str, prefix: str) -> bool:
    return key == prefix or key.startswith((f"{prefix}.", f"{prefix}["))


def source_of(key: str, sources: Mapping[str, str]) -> str | None:
    """The label of ``key``: of the longest given key that holds it (``noise.std`` holds
    ``noise.std.x``), else of the keys it holds when they agree (``noise.std`` written per signal);
    None where the value is a default."""
    holders = [s for s in sources if _under(key, s)]
    if holders:
        return sources[max(holders, key=len)]
    inside = {sources[s] for s in sources if _under(s, key)}
    return inside.pop() if len(inside) == 1 else (" and ".join(sorted(inside)) or None)


def apply_tracked(data: dict, sources: Sources, overrides: Mapping[str, object],
                  label: str | Callable[[str], str], deferred: dict | None = None) -> list[str]:
    """Apply ``overrides`` to ``data`` (structural keys first, as :meth:`Scenario.with_overrides`),
    labelling each ``label`` (or ``label(key)``) in ``sources``, in place.  Returns one line per
    table that a change of model, law, reference kind or monitor dropped or carried
    (:func:`model_notices`, :func:`reset_notice`).  With ``deferred`` (a dict), a key that ``data``
    neither holds nor knows (a key of a table its file leaves out, whose keys only the validated
    scenario lists) is put there instead, to be applied to the validated scenario."""
    before_data, before_sources = _copy(data), dict(sources)
    reset: dict[str, tuple[object, dict[str, str]]] = {}  # structural key -> (old value, values it dropped)
    for key, value in sorted(overrides.items(), key=lambda kv: kv[0] not in STRUCTURAL_KEYS):
        if deferred is not None and key not in STRUCTURAL_KEYS and not knows(data, key):
            deferred[key] = value
            continue
        old_value = current_law(data) if key == "controller.kinematic" else _value_at(data, key)
        resets = RESETS.get(key, ()) if _changes(data, key, value) else ()
        gone = {k: sources[k] for k in sources
                if any(_under(k, t) for t in resets) and k != "gains.k4" and not _under(k, key)}
        # only these change other values than their own (apply_override): a model, law, kind or
        # monitor resets its table, one gain or signal's std writes out a shorthand or the one std
        elsewhere = (key in STRUCTURAL_KEYS or key.startswith("gains.")  # a shorthand and the gains replace each other
                     or key.startswith("noise.std.") and not isinstance(data.get("noise", {}).get("std"), dict))
        was = leaves(data) if elsewhere else {}
        apply_override(data, key, value)
        now = leaves(data) if elsewhere else {}
        # a value that the override changed elsewhere (a new law's gains) is a default now
        changed = [leaf for leaf, v in was.items() if now.get(leaf, was) != v]  # (was: a sentinel)
        gone.update({k: sources[k] for k in sources if not _under(k, key) and any(_under(c, k) for c in changed)})
        for k in [*gone, *(k for k in sources if _under(k, key))]:
            sources.pop(k, None)
        sources.update(_expanded(gone, was, now, key))
        sources[key] = label(key) if callable(label) else label
        if gone and key in STRUCTURAL_KEYS and key != "model":
            reset[key] = (old_value, {k: v for k, v in gone.items() if _value_at(before_data, k) is not None})
    lines = [reset_notice(key, old, gone, before_data, data, sources) for key, (old, gone) in reset.items() if gone]
    if "model" in overrides and model_change(before_data, overrides["model"]):
        return model_notices(before_data, before_sources, data, sources) + lines
    return lines


def _expanded(gone: dict[str, str], was: dict, now: dict, key: str) -> Sources:
    """The labels that values written as one keep when an override of one of them writes them out:
    ``noise.std = 0.025`` -> ``noise.std.x``, ... (``--set noise.std.x=0``), and a law's
    shorthand -> its gains (``gains.pole`` -> ``gains.kappa0``, ... on ``--set gains.kappa0=2``)."""
    out = {}
    for k, label in gone.items():
        if k.startswith("gains.") and key.startswith("gains."):
            finer = [leaf for leaf in now if leaf.startswith("gains.") and leaf not in was and leaf != key]
        else:
            finer = [leaf for leaf in now if _under(leaf, k) and leaf != k]
        out.update({leaf: label for leaf in finer if not _under(leaf, key)})
    return out


def reset_notice(key: str, old: object, gone: dict[str, str], before: dict, after: dict, sources: Sources) -> str:
    """``monitor.name 'instantaneous' -> 'memory': hysteresis_factor = 0.5 (scenario x.toml) no
    longer applies (now 1, default)``: the values a new law, reference kind or monitor reset."""
    parts = []
    for k, label in gone.items():
        value = _value_at(after, k)
        now = (f"now {_shown(value)}, {source_of(k, sources) or DEFAULT}" if value is not None
               else f"not a key for {key} = {_shown(_value_at(after, key))}")
        parts.append(f"{k} = {_shown(_value_at(before, k))} ({label}; {now})")
    return f"{key} {_shown(old)} -> {_shown(_value_at(after, key))}: no longer applies: {', '.join(parts)}"


def _changes(data: dict, key: str, value: object) -> bool:
    if key == "model":
        return model_change(data, value)
    table, _, leaf = key.partition(".")
    if key == "controller.kinematic":
        return current_law(data) != value
    if key not in RESETS:
        return False
    return data.get(table, {}).get(leaf, DEFAULT_MONITOR if key == "monitor.name" else None) != value


def _copy(data):
    if isinstance(data, dict):
        return {k: _copy(v) for k, v in data.items()}
    return [_copy(v) for v in data] if isinstance(data, list) else data


def _value_at(data: object, key: str) -> object:
    node = data
    for segment in key.split("."):
        name, *idx = re.split(r"[\[\]]+", segment.rstrip("]"))
        node = node.get(name) if isinstance(node, dict) else None
        for i in idx:
            node = node[int(i)] if isinstance(node, list) and int(i) < len(node) else None
    return node


def _shown(v: object) -> str:
    return f"{v:g}" if isinstance(v, float) else repr(v) if isinstance(v, str) else str(v)


def model_notices(old: dict, old_sources: Sources, new: dict, new_sources: Sources) -> list[str]:
    """What a change of model (``old`` -> ``new`` data) dropped and what carried, one line per table:
    the values ``old_sources`` gave the old model's [parameters] and [plant] (with the value and
    source each has now), then every other value the base gave that still applies."""
    was, now = old.get("model", DEFAULT_MODEL), new.get("model")
    head = f"model {was} -> {now}:"
    lines = []
    for table in ("parameters", "plant"):
        given = [k for k in leaves(old.get(table, {}), table) if source_of(k, old_sources)]
        if not given:
            continue
        parts = []
        for k in given:
            name = k.split(".", 1)[1]
            if table == "parameters" and name not in new.get("parameters", {}):
                parts.append(f"{name} = {_shown(_value_at(old, k))} (not a parameter of {now})")
            elif table == "parameters":
                source = source_of(k, new_sources) or MODEL_DEFAULT
                parts.append(f"{name} = {_shown(_value_at(old, k))} (now {_shown(_value_at(new, k))}, {source})")
            else:
                parts.append(f"{name} = {_shown(_value_at(old, k))}"
                             + (f" (now {_shown(_value_at(new, k))}, {source_of(k, new_sources)})"
                                if source_of(k, new_sources) else ""))
        labels = sorted({label for k in given if (label := source_of(k, old_sources)) is not None})
        lines.append(f"{head} [{table}] of {' and '.join(labels)} for {was} do not carry: " + ", ".join(parts))
    carried: dict[tuple[str, str], list[str]] = {}
    dropped: dict[tuple[str, str], list[str]] = {}
    for k, label in old_sources.items():
        table = _INDEX.sub("", k).split(".")[0]
        given_now = source_of(k, new_sources)
        if table in ("parameters", "plant") or given_now not in (label, None):
            continue  # dropped above, or given again by these overrides
        listed = old.get(table)
        group = (f"[[{table}]]" if isinstance(listed, list) and any(isinstance(v, dict) for v in listed)
                 else table if isinstance(listed, list)
                 else f"[{table}]" if isinstance(old.get(table), dict) else "")
        value = _value_at(new, k)
        if given_now == label and value is not None:
            carried.setdefault((group, label), []).append(f"{k} = {_shown(value)}")
        else:  # reset by the change (a law the new model lacks, a signal it does not have)
            now = f"now {_shown(value)}, {DEFAULT}" if value is not None else f"not a key for {now_model(new)}"
            dropped.setdefault((group, label), []).append(f"{k} = {_shown(_value_at(old, k))} ({now})")
    for (group, label), items in dropped.items():
        lines.append(f"{head} {group + ' ' if group else ''}from {label} no longer applies: {', '.join(items)}")
    for (group, label), items in carried.items():
        what = f"{group} from {label} still applies" if group else f"from {label} still apply"
        lines.append(f"{head} {what}: {', '.join(items)}")
    return lines


def now_model(data: dict) -> str:
    """``model chain-3`` and its law where it names one: who decides which keys exist."""
    law = data.get("controller", {}).get("kinematic")
    return f"model {data.get('model')}" + (f" (law {law})" if law else "")


def _unit(key: str, model: str, law: str | None = None) -> str:
    table, _, name = key.partition(".")
    if table == "gains" and law is not None and model in available_models():
        described = model_chain(model).law(law)  # its gains and shorthands, as it describes them
        units = {g.name: g.unit for g in described.gain_info} | {s.name: s.unit for s in described.shorthands}
        return units.get(name, "")
    if table in ("parameters", "plant"):
        info = {e["name"]: e["unit"] for e in model_manifest(model)["parameter_info"]}
        return info.get(name, "")
    if table in ("initial", "noise") and model in available_models():
        signal = name.removeprefix("std.")
        return model_chain(model).signal_units.get(signal, "") if signal != "seed" else ""
    parts = _INDEX.sub("", key).split(".")  # failures[1].stuck.1l -> failures.stuck
    return next((UNITS[k] for k in (".".join(parts[:n]) for n in range(len(parts), 0, -1)) if k in UNITS), "")


def parameter_record(sc: Scenario) -> dict[str, dict]:
    """``{"parameters.m2": {"value": 30.0, "unit": "kg", "source": "scenario paper.toml"}, ...}``:
    every value of the resolved scenario ``sc`` (its :meth:`to_dict`, the plant's parameters in
    full where it has a [plant] table), with its unit and source."""
    data, sources = sc.to_dict(), dict(sc.sources)
    out = {}
    for key, value in leaves(data).items():
        if key.split(".")[0] in NOT_VALUES:
            continue
        source = source_of(key, sources) or (MODEL_DEFAULT if key.startswith("parameters.") else DEFAULT)
        out[key] = {"value": value, "unit": _unit(key, sc.model, sc.law), "source": source}
    if sc.plant:
        for name, value in zip(model_manifest(sc.model)["parameters"], sc.plant_parameters, strict=True):
            if f"plant.{name}" not in out:
                out[f"plant.{name}"] = {"value": value, "unit": _unit(f"plant.{name}", sc.model),
                                        "source": f"parameters.{name} (not in [plant])"}
    return out


def _cost(monitor) -> str:
    """``J = |eta_tilde|^2``: the cost of ``monitor`` from its doc (after its source)."""
    return monitor.doc.rpartition(": ")[2]


def scenario_notices(sc: Scenario) -> list[str]:
    """What the resolved scenario asks for that its run will not do, one line each: failures
    that start at or after the end of the run, options without effect (see docs/choices.md,
    "Nothing dropped without a word")."""
    out = []
    n = round(sc.duration / sc.dt)
    late = [(i, f) for i, f in enumerate(sc.failures) if math.ceil(f.time / sc.dt - 1e-9) >= n]
    if late:
        shown = ", ".join(f"failures[{i}] ({f.pattern.label} at {f.time:g} s)" for i, f in late)
        need = late[-1][1].time + sc.dt
        out.append(f"{len(late)} of {len(sc.failures)} failures start at or after the end of the run "
                   f"(duration = {sc.duration:g} s) and never happen: {shown}; set duration > "
                   f"{late[-1][1].time:g} s (e.g. {need:g}) to include them")
    sources = dict(sc.sources)
    monitor = MONITORS[sc.monitor.name]
    unused = [k for k in ("c1", "c2", "lambda") if k not in monitor.uses and source_of(f"monitor.{k}", sources)]
    if unused:
        shown = ", ".join(f"{k} = {_shown(getattr(sc.monitor, 'lam' if k == 'lambda' else k))}"
                          f" ({source_of(f'monitor.{k}', sources)})" for k in unused)
        users = [m for m in MONITORS.values() if set(unused) & set(m.uses)]
        out.append(f"[monitor] {shown}: no effect on the {monitor.name} monitor ({_cost(monitor)}); "
                   + " or ".join(f"they weigh the {m.name} monitor's cost (monitor.name = \"{m.name}\")"
                                 for m in users))
    label = source_of("noise.seed", sources)
    if not any(s > 0 for s in sc.noise.std) and label and not label.startswith("scenario "):
        # (a seed written in a noise-free file, as the shipped twins keep it, is not asked for now)
        out.append(f"noise.seed = {sc.noise.seed} ({label}): no effect, every noise std is 0 "
                   "(set noise.std to draw noise)")
    if sc.allow_tight_turns and not has_trailer_bound(sc.model, sc.law):
        out.append(f"allow_tight_turns = true ({source_of('allow_tight_turns', sources)}): no effect, the "
                   f"{sc.law} law leaves no trailer free (no zero_dynamics in its manifest), so no turn is checked")
    return out


__all__ = ["Sources", "apply_tracked", "file_sources", "source_of", "model_notices", "parameter_record",
           "scenario_notices", "leaves", "MODEL_DEFAULT", "DEFAULT"]
