"""Dotted-key overrides of a scenario, in the TOML vocabulary of its file.

``gains.k1``, ``switching.gamma``, ``noise.std`` (or ``noise.std.theta2``), ``monitor.name``,
``duration``, ``failures[1].time`` (0-based), ``bank[0]``, ``reference.Ax``,
``parameters.m1``, ``initial.y`` ...: every key that the scenario's :meth:`to_dict` holds,
tables and arrays included (``gains``, ``failures``).  The values are validated afterwards
exactly as if they had been written in the file.
"""

from __future__ import annotations

import re
import tomllib

from ..errors import UsageError
from ..loop.monitors import DEFAULT_MONITOR, MONITORS
from ..loop.reference import REFERENCES
from ..model.generated import DEFAULT_MODEL, available_models, model_chain, model_manifest
from ..model.law_gains import shorthand_gains
from ..model.laws import Law
from .controller import gain_keys
from .tables import suggest

_INDEX = re.compile(r"\[(\d+)\]")
#: Keys applied before the others: each resets what depends on it (the model its parameters
#: and measured signals, a reference kind its parameters, a monitor its constants).
STRUCTURAL_KEYS = ("model", "controller.kinematic", "reference.kind", "monitor.name")


def valid_keys(data: dict) -> list[str]:
    """Every dotted key of a scenario dict: tables, arrays, their items and leaves."""
    out: list[str] = []

    def walk(prefix: str, value: object) -> None:
        if prefix:
            out.append(prefix)
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        elif isinstance(value, list):
            for i, v in enumerate(value):
                walk(f"{prefix}[{i}]", v)

    walk("", data)
    out += [k for k in (f"noise.std.{s}" for s in _signals(data)) if k not in out]
    out += [k for k in (f"gains.{g}" for g in _law_gains(data)) if k not in out]
    out += [k for k in (f"plant.{g}" for g in data.get("parameters", {})) if k not in out]
    out += [k for k in schema_keys(data) if k not in out]
    optional = ("limits.tau_max", "limits.allocation", "sampling.period", "sampling.delay", "slip.mu",
                "slip.load_share", "logging.commanded")  # the keys of tables that are absent until set
    out += [k for k in optional if k not in out]
    return out


#: The keys of the tables whose keys do not depend on the model (those left out of a file too).
FIXED_KEYS = ("name", "description", "model", "duration", "dt", "allow_noncompensable", "allow_tight_turns", "bank",
              "failures",
              "controller.kinematic", "switching.gamma", "switching.T_min", "noise.std", "noise.seed",
              "logging.interval", "reference.kind",
              *(f"monitor.{k}" for k in ("name", "c1", "c2", "lambda", "hysteresis_factor", "hysteresis_margin")))


def schema_keys(data: dict) -> list[str]:
    """The keys a scenario may set whether or not its file wrote them: the fixed ones, the
    model's parameters (and [plant]), its measured signals in [initial], the reference kind's."""
    out = list(FIXED_KEYS)
    model = data.get("model", DEFAULT_MODEL)
    if isinstance(model, str) and model in available_models():
        names = model_manifest(model)["parameters"]
        out += [f"parameters.{n}" for n in names] + [f"plant.{n}" for n in names]
        out += [f"initial.{s}" for s in model_chain(model).measured_signals]
    kind = REFERENCES.get(data.get("reference", {}).get("kind"))
    out += [f"reference.{n}" for n in kind.parameters] if kind else []
    return out


def _law(data: dict, law: object = None) -> Law | None:
    """The scenario's kinematic law (``law``: this one of its model instead), None where unknown."""
    model = data.get("model", DEFAULT_MODEL)
    if not (isinstance(model, str) and model in available_models()):
        return None
    chain = model_chain(model)
    law = data.get("controller", {}).get("kinematic") if law is None else law
    name = law if law in chain.law_names else (chain.law_names[0] if chain.laws else None)
    return chain.law(name) if name else None


def _law_gains(data: dict) -> tuple[str, ...]:
    """The [gains] keys of the scenario's law (its gains also where a shorthand stands for them)."""
    law = _law(data)
    return gain_keys(law) if law else ()


def _signals(data: dict) -> tuple[str, ...]:
    """The measured signals of the scenario's model (none for a model that does not exist)."""
    model = data.get("model", DEFAULT_MODEL)
    return model_chain(model).measured_signals if isinstance(model, str) and model in available_models() else ()


def _parts(key: str) -> list[str | int]:
    parts: list[str | int] = []
    for segment in key.split("."):
        parts.append(segment.split("[", 1)[0])
        parts += [int(i) for i in _INDEX.findall(segment)]
    return parts


def current_law(data: dict) -> object:
    """The scenario's kinematic law: [controller] kinematic, else its model's default (None: unknown)."""
    law = data.get("controller", {}).get("kinematic")
    model = data.get("model", DEFAULT_MODEL)
    if law is None and isinstance(model, str) and model in available_models() and model_chain(model).laws:
        return model_chain(model).law_names[0]
    return law


def _set_law(data: dict, law: object) -> None:
    """A new kinematic law starts from its own default gains (k4 of (52) is kept)."""
    k4 = data.get("gains", {}).get("k4")
    data["controller"] = {"kinematic": law}
    described = _law(data, law)
    defaults = dict(described.defaults) if described is not None and described.name == law else {}
    data["gains"] = {**defaults, **({"k4": k4} if k4 is not None else {})}


def model_change(data: dict, value: object) -> bool:
    """True when the override ``model = value`` names another model than ``data``'s (default nominal)."""
    return data.get("model", DEFAULT_MODEL) != value


def apply_override(data: dict, key: str, value: object) -> None:
    """Set ``key`` (dotted) to ``value`` in the TOML-shaped ``data``, in place.  ``data`` is a
    scenario's :meth:`~linkedftc.scenarios.scenario.Scenario.to_dict` or the dict of its file as read
    (tables left out take their defaults when it is validated)."""
    if key == "model":
        changed = model_change(data, value)
        data["model"] = value
        if changed and isinstance(value, str) and value in available_models():
            # Another model: the values the scenario gave the old model's parameters (and its
            # [plant]) do not carry; the new model's defaults apply, and later overrides may set
            # them (docs/choices.md, "One source of truth for parameters").  The measured signals of
            # [initial] and [noise.std] that the new model shares keep their values (others 0).
            data["parameters"] = {e["name"]: e["default"] for e in model_manifest(value)["parameter_info"]}
            data["plant"] = {}
            signals = model_chain(value).measured_signals
            data["initial"] = {k: data.get("initial", {}).get(k, 0.0) for k in signals}
            std = data.get("noise", {}).get("std")
            if isinstance(std, dict):
                data["noise"]["std"] = {k: std.get(k, 0.0) for k in signals}
            law = data.get("controller", {}).get("kinematic")
            laws = model_chain(value).law_names
            # a law the new model lacks (or, where the file names none, gains its default law
            # does not take) gives way to the new model's default law and its default gains
            unfit = law not in laws if law is not None else not set(data.get("gains", {})) <= set(_law_gains(data))
            if unfit:
                _set_law(data, laws[0] if laws else law)
        return
    if key == "controller.kinematic":
        if value != current_law(data):
            _set_law(data, value)
        return
    if key == "reference.kind":
        if value != data.get("reference", {}).get("kind"):
            kind = REFERENCES.get(value) if isinstance(value, str) else None
            defaults = dict(zip(kind.parameters, kind.defaults, strict=True)) if kind else {}
            data["reference"] = {"kind": value, **defaults}
        return
    if key == "monitor.name":
        # A new monitor starts from its own defaults (as a new reference kind does).
        if value != data.get("monitor", {}).get("name", DEFAULT_MONITOR):
            monitor = MONITORS.get(value) if isinstance(value, str) else None
            data["monitor"] = {"name": value, **(monitor.defaults if monitor else {})}
        return
    _write_out_shorthand(data, key)
    valid = () if _present(data, key) else valid_keys(data)  # a key the data holds is valid (and quick)
    if valid and key not in valid:
        shape = {_INDEX.sub("[0]", k): k.split("[", 1)[0] for k in valid if "[" in k}
        array = shape.get(_INDEX.sub("[0]", key))
        if array is not None:
            n = len(data[array])
            raise UsageError(f"override '{key}': index out of range; {array} has {n} entries "
                             f"({array}[0] .. {array}[{n - 1}])")
        raise UsageError(f"override '{key}': unknown key{suggest(key, valid)}")
    parts = _parts(key)
    noise = data.setdefault("noise", {}) if parts[0] == "noise" else {}
    if parts[:2] == ["noise", "std"] and len(parts) == 3 and not isinstance(noise.get("std", 0.0), dict):
        noise["std"] = dict.fromkeys(_signals(data), noise.get("std", 0.0))
    node = data
    for p in parts[:-1]:
        node = node.setdefault(p, {}) if isinstance(p, str) else node[p]  # e.g. [limits], absent until set
    node[parts[-1]] = value


def _write_out_shorthand(data: dict, key: str) -> None:
    """Gains and shorthands replace each other.  Before one gain of a law given by a shorthand is
    set, the shorthand gives way to the gains it stands for (the others keep its values):
    ``gains.pole = 2`` then ``gains.kappa0 = 10``.  A shorthand set replaces the gains and any
    other shorthand: ``gains.poles = [1, 2, 3]`` where the file gives kappa0 .. kappa2 or a pole."""
    gains, law, leaf = data.get("gains"), _law(data), key.removeprefix("gains.")
    if not (isinstance(gains, dict) and law is not None and key.startswith("gains.")):
        return
    if leaf in law.shorthand_names:
        data["gains"] = {k: v for k, v in gains.items() if k == leaf or k not in (*law.gains, *law.shorthand_names)}
        return
    given = [s for s in law.shorthands if s.name in gains]
    if leaf not in law.gains or not given:
        return
    value = gains[given[0].name]
    try:
        values = shorthand_gains(data.get("model", DEFAULT_MODEL), law, given[0].name, value)
    except (TypeError, ValueError, RuntimeError):  # not a valid value: reading the scenario names it
        return
    data["gains"] = {**dict(zip(law.gains, values, strict=True)),
                     **{k: v for k, v in gains.items() if k != given[0].name}}


def knows(data: dict, key: str) -> bool:
    """Whether ``key`` may be set in ``data`` as it is (:func:`apply_override` would not refuse it)."""
    if _present(data, key) or key in valid_keys(data):
        return True
    return _INDEX.sub("[0]", key) in {_INDEX.sub("[0]", k) for k in valid_keys(data)}  # an index out of range


def _present(data: dict, key: str) -> bool:
    """Whether ``data`` holds ``key`` (dotted, with indices) already."""
    node: object = data
    for p in _parts(key):
        if isinstance(p, str) and isinstance(node, dict) and p in node:
            node = node[p]
        elif isinstance(p, int) and isinstance(node, list) and p < len(node):
            node = node[p]
        else:
            return False
    return True


def parse_override(text: str) -> tuple[str, object]:
    """``"gains.k1=2"`` -> ``("gains.k1", 2)``: the value is read as a TOML value
    (``2``, ``0.5``, ``true``, ``"0111"``, ``[0, 1, 1, 1]``), else taken as a bare string
    (``monitor.name=memory``).  Quote patterns: ``bank[0]="0111"``."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key:
        raise UsageError(f"override {text!r}: expected KEY=VALUE, e.g. gains.k1=2 or failures[1].time=50")
    try:
        return key, tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return key, raw
