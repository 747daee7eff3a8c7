"""Scenarios: TOML files read strictly (``tomllib``) into typed, frozen dataclasses.

A scenario fixes everything one closed-loop run needs: the model and its parameters p, the
reference (22)-(24), the gains k1..k4 of (46) and (52), the reconstruction filter pole gamma
(59), the waiting time T_min between switchings (Remark 5), the cost monitor (63), the
initial state, the bank of failure patterns sigma_(k) the controller covers (one control law
(52) each), the true failure schedule sigma(t) (19)-(20), sensor noise and logging.

Shipped scenarios live in ``linkedftc/scenarios/*.toml``; ``load_scenario("paper")`` loads
one, ``load_scenario("my.toml")`` a file.  :meth:`Scenario.with_overrides` changes single
values with dotted keys in the TOML vocabulary (``"gains.k1"``, ``"failures[1].time"``).
The tables ([gains], [reference], ...) and their readers are in :mod:`.sections`, the strict
reading of one table in :mod:`.tables`.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UsageError
from ..loop.input_stream import window_at
from ..model.generated import DEFAULT_MODEL, available_models, model_chain, model_manifest
from ..model.patterns import Pattern
from ..user_files import read_user_text
from .controller import Gains, gain_keys, read_controller, read_gains
from .criteria import KEYS as VERDICT_KEYS
from .criteria import Criteria, read_criteria
from .hardware import Sampling, Slip, read_sampling, read_slip
from .limits import Limits, read_limits
from .physics import check_physics
from .provenance import apply_tracked, file_sources, scenario_notices
from .sections import (
    Failure,
    Initial,
    Logging,
    Monitor,
    Noise,
    Reference,
    Switching,
    check_initial,
    check_reference,
    read_bank,
    read_failures,
    read_initial,
    read_logging,
    read_monitor,
    read_noise,
    read_parameters,
    read_plant,
    read_reference,
    read_switching,
)
from .tables import Table, suggest

#: The shipped scenarios: the *.toml files of this package's folder.
SCENARIO_DIR = Path(__file__).parent
#: The keys of a scenario file's top level (its tables included).
TOP_KEYS = ("name", "description", "model", "duration", "dt", "allow_noncompensable", "allow_tight_turns", "bank",
            "parameters", "plant", "limits", "sampling", "slip", "reference", "controller", "gains", "switching",
            "monitor", "initial", "noise", "logging", "failures", "verdict")
#: A scenario name: it names the run folder, so only characters safe in any file name.
NAME_PUNCTUATION = ". _ - +"
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,99}")


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One closed-loop run, as validated by :func:`load_scenario_dict` (the constructor does not
    validate).  ``parameters`` is p in the order of the model's manifest; ``bank`` holds the
    sigma_(k), k = 1..N, of the control laws (52); ``failures`` is the true sigma(t) (19)-(20),
    piecewise constant from each entry's time to the next."""

    #: The scenario's name (it names the run folder: letters, digits and . _ - + only).
    name: str
    #: What the scenario shows, in a sentence or two (shown by `linkedftc scenarios` and the report).
    description: str
    #: The generated model it runs (`linkedftc models` lists them).
    model: str = DEFAULT_MODEL
    #: The simulated time [s], a whole number of steps ``dt``.
    duration: float
    #: The integration step [s] (at most [switching] T_min).
    dt: float
    #: The model parameters p, in the order of the model's manifest (``parameter_dict`` names them).
    parameters: tuple[float, ...]
    #: [plant]: parameters of the simulated plant that differ from ``parameters`` (plant-model
    #: mismatch; the controller, filters and monitor keep ``parameters``), as (name, value) pairs.
    plant: tuple[tuple[str, float], ...] = ()
    #: [limits]: torque limits and their allocation (scenarios/limits.py); None: unlimited.
    limits: Limits | None = None
    #: [sampling]: a digital controller (scenarios/hardware.py); None: continuous.
    sampling: Sampling | None = None
    #: [slip]: the no-slip check (scenarios/hardware.py); None: not checked.
    slip: Slip | None = None
    #: [reference]: the reference path (22)-(24): its kind and that kind's parameters.
    reference: Reference
    #: The kinematic tracking law ([controller] kinematic): one of the model's laws.
    law: str
    #: [gains]: the gains of the law (k1..k3 of (46), or the law's own) and k4 of (52).
    gains: Gains
    #: [switching]: the filter pole gamma of (59) and the waiting time T_min between switchings (Remark 5).
    switching: Switching
    #: [monitor]: the cost monitor (63) and its weights c1, c2, lambda and hysteresis.
    monitor: Monitor = field(default_factory=Monitor)
    #: [initial]: the initial value of each measured signal (q and eta).
    initial: Initial
    #: The failure patterns sigma_(k), k = 1..N, of the control laws (52) the controller covers.
    bank: tuple[Pattern, ...]
    #: [[failures]]: the true schedule sigma(t) (19)-(20), from t = 0, in time order.
    failures: tuple[Failure, ...]
    #: Whether a true pattern no law of the bank can compensate is allowed (else refused).
    allow_noncompensable: bool = False
    #: Whether a reference that turns tighter than the trailers can follow is allowed (else refused: physics.py).
    allow_tight_turns: bool = False
    #: [noise]: the standard deviation of each measured signal's noise and the seed.
    noise: Noise
    #: [logging]: the interval between logged rows and whether the commanded torques are logged.
    logging: Logging = field(default_factory=Logging)
    #: [verdict]: the criteria of the run's fault-tolerance verdict (scenarios/criteria.py).
    verdict: Criteria = field(default_factory=Criteria)
    #: Where each value came from (scenarios/provenance.py): (dotted key, label) pairs, e.g.
    #: ("parameters.m2", "scenario paper.toml"); a key left out took its default.
    sources: tuple[tuple[str, str], ...] = field(default=(), compare=False, repr=False)
    #: What changes of model by an override dropped and carried, one line per table.
    change_notices: tuple[str, ...] = field(default=(), compare=False, repr=False)

    @property
    def notices(self) -> tuple[str, ...]:
        """One line per thing the user asked for that this run does not do as written: values a
        change of model dropped or carried, failures after the end, options without effect."""
        return (*self.change_notices, *scenario_notices(self))

    def parameter_dict(self) -> dict[str, float]:
        """``{"a1": 0.3, ...}`` in the model's p order."""
        return dict(zip(model_manifest(self.model)["parameters"], self.parameters, strict=True))

    @property
    def plant_parameters(self) -> tuple[float, ...]:
        """The simulated plant's p: ``parameters`` with the [plant] overrides."""
        given = dict(self.plant)
        return tuple(given.get(k, v) for k, v in self.parameter_dict().items())

    def to_dict(self) -> dict[str, Any]:
        """A TOML-shaped plain dict (every key written) that :func:`load_scenario_dict` reads back."""
        m, n = self.monitor, self.noise
        return {
            "name": self.name, "description": self.description, "model": self.model,
            "duration": self.duration, "dt": self.dt, "allow_noncompensable": self.allow_noncompensable,
            "bank": [p.label for p in self.bank],
            "parameters": self.parameter_dict(),
            "plant": dict(self.plant),
            **({"allow_tight_turns": True} if self.allow_tight_turns else {}),
            **({"limits": self.limits.to_dict(model_chain(self.model).wheels)} if self.limits else {}),
            **({"sampling": self.sampling.to_dict()} if self.sampling else {}),
            **({"slip": self.slip.to_dict()} if self.slip else {}),
            "reference": {"kind": self.reference.kind, **self.reference.named()},
            "controller": {"kinematic": self.law},
            "gains": self.gains.as_dict(),
            "switching": vars(self.switching).copy(),
            "monitor": {"name": m.name, "c1": m.c1, "c2": m.c2, "lambda": m.lam,
                        "hysteresis_factor": m.hysteresis_factor, "hysteresis_margin": m.hysteresis_margin},
            "initial": self.initial.named(),
            "noise": {"std": n.named(), "seed": n.seed},
            "logging": {"interval": self.logging.interval, **({"commanded": True} if self.logging.commanded else {})},
            "failures": [f.to_dict() for f in self.failures],
            "verdict": self.verdict.to_dict(),
        }

    def with_overrides(self, overrides: Mapping[str, object],
                       source: str | Callable[[str], str] = "override") -> Scenario:
        """A validated copy with dotted-key overrides, e.g. ``{"gains.k1": 2, "failures[1].time": 50}``;
        ``source`` labels them in :attr:`sources` (a function of the key, or one label).

        ``model``, ``controller.kinematic``, ``reference.kind`` and ``monitor.name`` are applied
        first: a new model starts from its own parameters' defaults (the values given for the old
        model's [parameters] and [plant] do not carry; :attr:`notices` names them, and every value
        that carries), a new law from its default gains, a new reference kind from that kind's
        default parameters, a new monitor from its defaults.
        """
        data, sources = self.to_dict(), dict(self.sources)
        notices = apply_tracked(data, sources, overrides, source)
        return load_scenario_dict(data, f"{self.name} (with overrides)", sources=sources,
                                  change_notices=(*self.change_notices, *notices))


# ---------------------------------------------------------------------------- loading


def shipped_scenarios() -> dict[str, str]:
    """Shipped scenario name -> its description."""
    out = {}
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        out[path.stem] = tomllib.loads(path.read_text(encoding="utf-8")).get("description", "")
    return out


def load_scenario(name_or_path: str | Path, overrides: Mapping[str, object] | None = None,
                  source: str | Callable[[str], str] = "override") -> Scenario:
    """``name_or_path``: a shipped scenario by name (``"paper"``) or a scenario file (``"runs/my.toml"``), with
    ``overrides`` (dotted keys, labelled ``source``) applied to the file's values before anything
    is checked: the scenario that is validated is the one that runs, so a model named by an
    override is the only one read (the file's own model need not exist)."""
    data, label = _read_scenario(name_or_path)
    sources = file_sources(data, f"scenario {label}")
    if not overrides:
        return load_scenario_dict(data, label, sources=sources)
    later: dict[str, object] = {}  # keys of tables the file leaves out: applied to the validated scenario
    notices = apply_tracked(data, sources, overrides, source, deferred=later)
    sc = load_scenario_dict(data, f"{label} (with overrides)", sources=sources, change_notices=tuple(notices))
    return sc.with_overrides(later, source) if later else sc


def _read_scenario(name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    """The TOML dict of a scenario file (``name`` defaulting to the file's stem) and how to name it."""
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or text.endswith(".toml") or "/" in text or "\\" in text:
        path, source = Path(name_or_path), text
    else:
        path, source = SCENARIO_DIR / f"{text}.toml", f"{text}.toml"
        if not path.is_file() and (Path(text).exists() or Path(text).is_symlink()):
            path, source = Path(text), text  # a file of that name here, as `sweep` reads a spec
        elif not path.is_file():
            raise UsageError(f"unknown scenario '{text}'{suggest(text, shipped_scenarios())}; shipped: "
                             f"{', '.join(shipped_scenarios())} (or give a path to a .toml file)")
    if not path.exists() and not path.is_symlink():
        raise UsageError(f"scenario file {source}: not found (shipped scenarios: "
                         f"{', '.join(shipped_scenarios())})")
    raw = read_user_text(path, "scenario file")  # a regular file below a size bound, or one line
    try:
        data = tomllib.loads(raw)
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"scenario {source}: not valid TOML ({exc})") from None
    data.setdefault("name", path.stem)
    return data, source


def load_scenario_dict(data: dict[str, Any], source: str, *, sources: Mapping[str, str] | None = None,
                       change_notices: tuple[str, ...] = ()) -> Scenario:
    """Validate a TOML-shaped dict (as :func:`tomllib.loads` returns) into a :class:`Scenario`;
    ``sources`` labels its values (default: every value it holds is from ``scenario <source>``)."""
    sources = file_sources(data, f"scenario {source}") if sources is None else sources
    top = Table(data, "", source, TOP_KEYS)
    name = top.string("name", example='"my-run"')
    _check_name(top, name)
    description = top.string("description", "")
    model = top.string("model", DEFAULT_MODEL, example=f'"{DEFAULT_MODEL}"')
    if model not in (models := available_models()):
        raise top.fail("model", f"unknown model{suggest(model, models)}; available: {', '.join(models)}", model)
    manifest, chain = model_manifest(model), model_chain(model)
    if (why := chain.law_problem()) is not None:
        runnable = [m for m in models if model_chain(m).laws]
        raise top.fail("model", f"{why}; models with a law: {', '.join(runnable)}", model)
    duration = top.number("duration", gt=0, example=500.0, unit="s")
    dt = top.number("dt", gt=0, example=0.001, unit="s")
    _check_whole_steps(top, duration, dt)
    allow = top.boolean("allow_noncompensable", False)
    tight = top.boolean("allow_tight_turns", False)

    parameters = read_parameters(top.table("parameters", manifest["parameters"]), manifest["parameter_info"])
    plant = read_plant(top.table("plant", manifest["parameters"]), manifest["parameter_info"], parameters)
    limits = read_limits(top.table("limits", ("tau_max", "allocation")), chain)
    sampling = read_sampling(top.table("sampling", ("period", "delay")), dt)
    slip = read_slip(top.table("slip", ("mu", "load_share")), chain)
    reference = read_reference(top.table("reference", required=True, example=' with kind = "figure_eight"'))
    law = read_controller(top.table("controller", ("kinematic",)), chain)
    gains = read_gains(top.table("gains", gain_keys(law), required=True), law, model)
    switching = read_switching(top.table("switching", ("gamma", "T_min"), required=True))
    if dt > switching.T_min:
        raise top.fail("dt", f"larger than [switching] T_min = {switching.T_min!r}; set dt <= T_min "
                             f"(e.g. dt = {switching.T_min / 10:g})", dt)
    monitor = read_monitor(top.table("monitor", ("name", "c1", "c2", "lambda", "hysteresis_factor",
                                                  "hysteresis_margin")))
    i = top.table("initial", chain.measured_signals)
    initial = read_initial(i, chain)
    noise = read_noise(top.table("noise", ("std", "seed")), chain)
    logging = read_logging(top.table("logging", ("interval", "commanded")), dt)
    verdict = read_criteria(top.table("verdict", VERDICT_KEYS))

    theta_d0 = check_reference(top, reference, duration, dt)
    check_initial(i, initial, theta_d0, chain, law.tracked_heading)
    bank = read_bank(top, manifest, chain)
    failures = read_failures(top, manifest, chain, allow)
    sc = Scenario(name=name, description=description, model=model, duration=duration, dt=dt,
                  parameters=parameters, plant=tuple(plant.items()), limits=limits, sampling=sampling,
                  slip=slip, reference=reference,
                  law=law.name, gains=gains, switching=switching,
                  monitor=monitor, initial=initial, bank=bank, failures=failures,
                  allow_noncompensable=allow, allow_tight_turns=tight, noise=noise, logging=logging, verdict=verdict,
                  sources=tuple(sources.items()), change_notices=tuple(change_notices))
    check_physics(sc, top.origin)  # read: now the physics (loop/feasibility.py, loop/holding.py)
    return sc


def _check_name(top: Table, name: str) -> None:
    """The name becomes a folder name (runs/<name>-<time>): refuse what could leave runs/ or
    trouble a shell or another file system (``/``, ``..``, spaces, control characters)."""
    if not NAME_PATTERN.fullmatch(name) or ".." in name:
        raise top.fail("name", f"may hold only letters, digits and {NAME_PUNCTUATION} (it names the run folder), "
                               "start with a letter or digit, hold no '..' and be at most 100 characters; "
                               'e.g. name = "my-run"', name)


def _check_whole_steps(top: Table, duration: float, dt: float) -> None:
    """A run is a whole number of steps: refuse a duration that would be rounded (or be no step)."""
    steps = duration / dt
    if steps < 1 - 1e-9:
        raise top.fail("duration", f"shorter than one step dt = {dt!r} s; e.g. duration = {dt:g} or more", duration)
    if abs(steps - round(steps)) > 1e-9 * steps:
        lo, hi = math.floor(steps), math.ceil(steps)
        raise top.fail("duration", f"not a whole number of steps dt = {dt!r} s ({steps:.6g} steps); nearest valid "
                                   f"durations: {lo * dt:.12g} s or {hi * dt:.12g} s", duration)


def parameter_defaults(model: str = DEFAULT_MODEL) -> dict[str, float]:
    """``{"a1": 0.3, ...}``: the default of each parameter of ``model``, from its manifest."""
    return {e["name"]: e["default"] for e in model_manifest(model)["parameter_info"]}


# ---------------------------------------------------------------------------- queries


def true_pattern_at(scenario: Scenario, times: np.ndarray) -> np.ndarray:
    """For each time, the 0-based index into ``scenario.failures`` of the pattern in force
    (:func:`linkedftc.loop.input_stream.window_at`: a failure at T holds for t >= T, Section 4.1)."""
    return window_at([f.time for f in scenario.failures], times)


def bank_index_of_failures(scenario: Scenario) -> tuple[int, ...]:
    """For each failure, the 1-based index k of its pattern sigma_(k) in the bank; 0 if absent."""
    return tuple(scenario.bank.index(f.pattern) + 1 if f.pattern in scenario.bank else 0
                 for f in scenario.failures)
