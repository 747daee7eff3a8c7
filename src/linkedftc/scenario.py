"""Scenarios: TOML files read strictly (``tomllib``) into typed, frozen dataclasses.

A scenario fixes everything one closed-loop run needs: the model and its parameters p, the
reference (22)-(24), the gains k1..k4 of (46) and (52), the reconstruction filter pole gamma
(59), the waiting time T_min between switchings (Remark 5), the cost monitor (63), the
initial state, the bank of failure patterns sigma_(k) the controller covers (one control law
(52) each), the true failure schedule sigma(t) (19)-(20), sensor noise and logging.

Shipped scenarios live in ``linkedftc/scenarios/*.toml``; ``load_scenario("paper")`` loads
one, ``load_scenario("my.toml")`` a file.  :meth:`Scenario.with_overrides` changes single
values with dotted keys in the TOML vocabulary (``"gains.k1"``, ``"failures[1].time"``).
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from . import reference as ref
from .closed_loop import MEASURED_SIGNALS
from .errors import UsageError
from .generated import PARAMETER_BOUNDS, available_models, model_manifest
from .monitors import MONITORS
from .patterns import Pattern, compensability, noncompensable_reason, parse_pattern
from .scenario_checks import Table, suggest
from .scenario_overrides import apply_override

SCENARIO_DIR = Path(__file__).with_name("scenarios")

#: Cost monitors of the switching logic (64): name -> what it computes.
MONITOR_NAMES: dict[str, str] = {
    "instantaneous": "eq. (63): J = |eta_tilde|^2",
    "memory": "Narendra–Balakrishnan: J = c1|eta_tilde|^2 + c2 ∫ e^{-lambda(t-s)} |eta_tilde|^2 ds",
}
#: The six measured signals that receive sensor noise, in this order.
TOP_KEYS = ("name", "description", "model", "duration", "dt", "allow_noncompensable", "bank",
            "parameters", "reference", "gains", "switching", "monitor", "initial", "noise", "logging",
            "failures")
V_D_MIN = 1e-6  # the kinematic law (46) divides by v_d
#: A scenario name: it names the run folder, so only characters safe in any file name.
NAME_PUNCTUATION = ". _ - +"
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,99}")
_MAX_REF_GRID = 10001


@dataclass(frozen=True)
class Reference:
    """A reference of :data:`linkedftc.reference.REFERENCES`; ``params`` padded with 0.0 to 3."""

    kind: str
    params: tuple[float, float, float]

    def named(self) -> dict[str, float]:
        """``{"Ax": 9.0, "Ay": 15.0, "w": 0.075}``: the kind's parameter names and values."""
        names = ref.REFERENCES[self.kind].parameters
        return dict(zip(names, self.params[: len(names)], strict=True))


@dataclass(frozen=True)
class Gains:
    """k1, k2, k3 of the kinematic law (46) and k4 of the dynamic laws (52)."""

    k1: float
    k2: float
    k3: float
    k4: float


@dataclass(frozen=True)
class Switching:
    """gamma: pole of the reconstruction filters (59); T_min: waiting time between switchings."""

    gamma: float
    T_min: float


@dataclass(frozen=True)
class Monitor:
    """The cost compared by (64); see :data:`MONITOR_NAMES`. Hysteresis: switch only when
    J_new < J_current / (1 + hysteresis_factor) - hysteresis_margin (both 0: plain argmin)."""

    name: str = "instantaneous"
    c1: float = 1.0
    c2: float = 1.0
    lam: float = 1.0
    hysteresis_factor: float = 0.0
    hysteresis_margin: float = 0.0


@dataclass(frozen=True)
class Initial:
    """Initial state (x, y, theta2, theta1, v2, omega1); angles in radians."""

    x: float = 0.0
    y: float = 0.0
    theta2: float = 0.0
    theta1: float = 0.0
    v2: float = 0.0
    omega1: float = 0.0


@dataclass(frozen=True)
class Failure:
    """From ``time`` on (until the next entry) the true sigma(t) (19) is ``pattern``."""

    time: float
    pattern: Pattern


@dataclass(frozen=True)
class Noise:
    """Standard deviations of the noise on :data:`MEASURED_SIGNALS`, and the generator's seed."""

    std: tuple[float, float, float, float, float, float] = (0.0,) * 6
    seed: int = 0


@dataclass(frozen=True)
class Logging:
    interval: float = 0.01


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One closed-loop run, as validated by :func:`load_scenario_dict` (the constructor does not
    validate).  ``parameters`` is p in the order of the model's manifest; ``bank`` holds the
    sigma_(k), k = 1..N, of the control laws (52); ``failures`` is the true sigma(t) (19)-(20),
    piecewise constant from each entry's time to the next."""

    name: str
    description: str
    model: str = "nominal"
    duration: float
    dt: float
    parameters: tuple[float, ...]
    reference: Reference
    gains: Gains
    switching: Switching
    monitor: Monitor = field(default_factory=Monitor)
    initial: Initial = field(default_factory=Initial)
    bank: tuple[Pattern, ...]
    failures: tuple[Failure, ...]
    allow_noncompensable: bool = False
    noise: Noise = field(default_factory=Noise)
    logging: Logging = field(default_factory=Logging)

    def parameter_dict(self) -> dict[str, float]:
        """``{"a1": 0.3, ...}`` in the model's p order."""
        return dict(zip(model_manifest(self.model)["parameters"], self.parameters, strict=True))

    def to_dict(self) -> dict:
        """A TOML-shaped plain dict (every key written) that :func:`load_scenario_dict` reads back."""
        m, n = self.monitor, self.noise
        std: object = n.std[0] if len(set(n.std)) == 1 else dict(zip(MEASURED_SIGNALS, n.std, strict=True))
        return {
            "name": self.name, "description": self.description, "model": self.model,
            "duration": self.duration, "dt": self.dt, "allow_noncompensable": self.allow_noncompensable,
            "bank": [p.label for p in self.bank],
            "parameters": self.parameter_dict(),
            "reference": {"kind": self.reference.kind, **self.reference.named()},
            "gains": vars(self.gains).copy(),
            "switching": vars(self.switching).copy(),
            "monitor": {"name": m.name, "c1": m.c1, "c2": m.c2, "lambda": m.lam,
                        "hysteresis_factor": m.hysteresis_factor, "hysteresis_margin": m.hysteresis_margin},
            "initial": vars(self.initial).copy(),
            "noise": {"std": std, "seed": n.seed},
            "logging": {"interval": self.logging.interval},
            "failures": [{"time": f.time, "pattern": f.pattern.label} for f in self.failures],
        }

    def with_overrides(self, overrides: Mapping[str, object]) -> Scenario:
        """A validated copy with dotted-key overrides, e.g. ``{"gains.k1": 2, "failures[1].time": 50}``.

        ``model``, ``reference.kind`` and ``monitor.name`` are applied first: a new model drops
        the parameters it does not have (missing ones take their defaults), a new reference
        kind starts from that kind's default parameters, a new monitor from its defaults.
        """

        data = self.to_dict()
        order = sorted(overrides.items(), key=lambda kv: kv[0] not in ("model", "reference.kind", "monitor.name"))
        for key, value in order:
            apply_override(data, key, value)
        return load_scenario_dict(data, f"{self.name} (with overrides)")


# ---------------------------------------------------------------------------- loading


def shipped_scenarios() -> dict[str, str]:
    """Shipped scenario name -> its description."""
    out = {}
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        out[path.stem] = tomllib.loads(path.read_text(encoding="utf-8")).get("description", "")
    return out


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name (``"paper"``) or a scenario file (``"runs/my.toml"``)."""
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or text.endswith(".toml") or "/" in text or "\\" in text:
        path, source = Path(name_or_path), text
    else:
        path, source = SCENARIO_DIR / f"{text}.toml", f"{text}.toml"
        if not path.is_file():
            raise UsageError(f"unknown scenario '{text}'{suggest(text, shipped_scenarios())}; shipped: "
                             f"{', '.join(shipped_scenarios())} (or give a path to a .toml file)")
    try:
        raw = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UsageError(f"scenario file {source}: not found (shipped scenarios: "
                         f"{', '.join(shipped_scenarios())})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"scenario file {source}: cannot read it ({exc})") from None
    try:
        data = tomllib.loads(raw)
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"scenario {source}: not valid TOML ({exc})") from None
    data.setdefault("name", path.stem)
    return load_scenario_dict(data, source)


def load_scenario_dict(data: dict, source: str) -> Scenario:
    """Validate a TOML-shaped dict (as :func:`tomllib.loads` returns) into a :class:`Scenario`."""
    top = Table(data, "", source, TOP_KEYS)
    name = top.string("name", example='"my-run"')
    _check_name(top, name)
    description = top.string("description", "")
    model = top.string("model", "nominal", example='"nominal"')
    if model not in (models := available_models()):
        raise top.fail("model", f"unknown model; available: {', '.join(models)}", model)
    manifest = model_manifest(model)
    duration = top.number("duration", gt=0, example=500.0, unit="s")
    dt = top.number("dt", gt=0, example=0.001, unit="s")
    _check_whole_steps(top, duration, dt)
    allow = top.boolean("allow_noncompensable", False)

    parameters = _read_parameters(top.table("parameters", manifest["parameters"]), manifest["parameter_info"])
    reference = _read_reference(top.table("reference", required=True, example=' with kind = "figure_eight"'))
    g = top.table("gains", ("k1", "k2", "k3", "k4"), required=True)
    gains = Gains(*(g.number(k, gt=0, example=e) for k, e in zip(("k1", "k2", "k3", "k4"), (1, 2, 0.5, 3),
                                                                   strict=True)))
    s = top.table("switching", ("gamma", "T_min"), required=True)
    switching = Switching(s.number("gamma", gt=0, example=10.0, unit="1/s"),
                          s.number("T_min", gt=0, example=0.01, unit="s"))
    if dt > switching.T_min:
        raise top.fail("dt", f"larger than [switching] T_min = {switching.T_min!r}; set dt <= T_min "
                             f"(e.g. dt = {switching.T_min / 10:g})", dt)
    monitor = _read_monitor(top.table("monitor", ("name", "c1", "c2", "lambda", "hysteresis_factor",
                                                  "hysteresis_margin")))
    i = top.table("initial", MEASURED_SIGNALS)
    initial = Initial(*(i.number(k, 0.0, example=0.0) for k in MEASURED_SIGNALS))
    noise = _read_noise(top.table("noise", ("std", "seed")))
    lg = top.table("logging", ("interval",))
    logging = Logging(lg.number("interval", 0.01, gt=0, example=0.01, unit="s"))
    steps = max(1, round(logging.interval / dt))
    if abs(logging.interval - steps * dt) > 1e-9 * logging.interval:
        raise lg.fail("interval", f"not a multiple of dt = {dt!r}; e.g. interval = {steps * dt:g}",
                      logging.interval)

    theta_d0 = _check_reference(top, reference, duration, dt)
    _check_initial(i, initial, theta_d0)
    bank = _read_bank(top, manifest)
    failures = _read_failures(top, manifest, allow)
    return Scenario(name=name, description=description, model=model, duration=duration, dt=dt,
                    parameters=parameters, reference=reference, gains=gains, switching=switching,
                    monitor=monitor, initial=initial, bank=bank, failures=failures,
                    allow_noncompensable=allow, noise=noise, logging=logging)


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


def _read_parameters(t: Table, info: list[dict]) -> tuple[float, ...]:
    """p in the manifest's order; each parameter left out takes the manifest's default, and each
    value must keep the manifest's bound (``positive``: > 0, ``nonnegative``: >= 0, ``real``)."""
    return tuple(t.number(e["name"], e["default"], example=e["default"], unit=e["unit"],
                          **PARAMETER_BOUNDS[e["bound"]]) for e in info)


def parameter_defaults(model: str = "nominal") -> dict[str, float]:
    """``{"a1": 0.3, ...}``: the default of each parameter of ``model``, from its manifest."""
    return {e["name"]: e["default"] for e in model_manifest(model)["parameter_info"]}


def _read_reference(t: Table) -> Reference:
    kinds = ref.REFERENCES
    kind = t.string("kind", example='"figure_eight"')
    if kind not in kinds:
        raise t.fail("kind", f"unknown reference{suggest(kind, kinds)}; available: {', '.join(kinds)}", kind)
    k = kinds[kind]
    t.expect(("kind", *k.parameters))
    params = [t.number(n, d, example=d) for n, d in zip(k.parameters, k.defaults, strict=True)]
    params += [0.0] * (ref.N_REF_PARAMS - len(params))
    return Reference(kind, tuple(params))  # type: ignore[arg-type]


def _read_monitor(t: Table) -> Monitor:
    name = t.string("name", "instantaneous", example='"instantaneous"')
    if name not in MONITOR_NAMES:
        raise t.fail("name", f"unknown monitor{suggest(name, MONITOR_NAMES)}; available: "
                             f"{', '.join(MONITOR_NAMES)}", name)
    dflt = MONITORS[name].defaults  # each monitor has its own defaults
    c1, c2 = t.number("c1", dflt["c1"], ge=0, example=1.0), t.number("c2", dflt["c2"], ge=0, example=1.0)
    if c1 == 0 and c2 == 0:
        raise UsageError(f"scenario {t.source}: [monitor] c1 = {c1!r}, c2 = {c2!r}: both 0, the cost would "
                         "vanish; e.g. c1 = 1.0")
    return Monitor(name, c1, c2, t.number("lambda", dflt["lambda"], gt=0, example=1.0, unit="1/s"),
                   t.number("hysteresis_factor", dflt["hysteresis_factor"], ge=0, example=0.0),
                   t.number("hysteresis_margin", dflt["hysteresis_margin"], ge=0, example=0.0))


def _read_noise(t: Table) -> Noise:
    seed = t.integer("seed", 0, ge=0, example=1)
    if not t.data:
        return Noise((0.0,) * 6, seed)
    value = t.get("std", example=0.025)
    if isinstance(value, dict):
        s = Table(value, "[noise.std]", t.source, MEASURED_SIGNALS)
        return Noise(tuple(s.number(k, 0.0, ge=0, example=0.025) for k in MEASURED_SIGNALS), seed)  # type: ignore
    return Noise((t.number("std", ge=0, example=0.025),) * 6, seed)


@lru_cache(maxsize=16)
def _reference_map(kind: str, n: int):
    return ref.reference_function(kind).map(n)


def _check_reference(top: Table, r: Reference, duration: float, dt: float) -> float:
    """Refuse a reference that is not finite or whose v_d comes near 0 on [0, duration]; theta_d(0)."""
    problem, theta_d0 = _reference_problem(r.kind, r.params, duration, dt)
    if problem is not None:
        shown = ", ".join(f"{k} = {v!r}" for k, v in r.named().items())
        raise UsageError(f"scenario {top.source}: [reference] kind = {r.kind!r} ({shown}): {problem}")
    return theta_d0


@lru_cache(maxsize=256)
def _reference_problem(kind: str, params: tuple, duration: float, dt: float) -> tuple[str | None, float]:
    """(what is wrong with the reference on [0, duration] or None, theta_d(0)); cached, because the
    points of a sweep share their reference (a check costs ~15 ms on the paper's 500 s).

    The grid step is 10 dt, or duration / 10000 on long horizons (0.05 s for the paper's 500 s).
    """
    n = max(min(math.ceil(duration / (10 * dt)) + 1, _MAX_REF_GRID), 2)
    times = np.linspace(0.0, duration, n)
    P = np.tile(ref.reference_inputs(kind, params)[:, None], (1, n))
    sig = np.array(_reference_map(kind, n)(times[None, :], P)).T
    speed = np.abs(sig[:, 3])
    if np.isfinite(speed).any() and np.nanmin(speed) < V_D_MIN:
        j = int(np.nanargmin(speed))
        return (f"v_d = {speed[j]:.3g} m/s at t = {times[j]:g} s; the kinematic law (46) divides by v_d, so "
                f"|v_d| must stay >= {V_D_MIN:g} on [0, duration]: choose parameters that keep the reference "
                "moving"), 0.0
    bad = ~np.isfinite(sig).all(axis=1)
    if bad.any():
        return f"not finite at t = {times[bad.argmax()]:g} s; choose other parameters", 0.0
    return None, float(sig[0, 2])


def _check_initial(t: Table, x0: Initial, theta_d0: float) -> None:
    """Lemma 1 / Theorem 1: |theta1(0) - theta2(0)| < pi/2 and |theta2(0) - theta_d(0)| < pi/2."""
    where = f"scenario {t.source}: [initial]"
    radians = "angles are in radians: 10 deg = 0.174533"
    if (gap := abs(x0.theta1 - x0.theta2)) >= math.pi / 2:
        raise UsageError(f"{where} theta1 = {x0.theta1!r}, theta2 = {x0.theta2!r}: |theta1(0) - theta2(0)| = "
                         f"{gap:.4g} >= pi/2, but Theorem 1 needs < pi/2 ({radians}); e.g. theta1 = theta2")
    if (gap := abs(x0.theta2 - theta_d0)) >= math.pi / 2:
        raise UsageError(f"{where} theta2 = {x0.theta2!r}: |theta2(0) - theta_d(0)| = {gap:.4g} >= pi/2 with "
                         f"theta_d(0) = {round(theta_d0, 9) + 0.0:.6g} from [reference]; Theorem 1 needs < pi/2 "
                         f"({radians})")


def _not_compensable(p: Pattern, manifest: dict) -> str | None:
    rank, kind, _ = compensability(p, manifest)
    if kind in ("always", "generic"):
        return None
    return f"not compensable: rank(B_bar sigma) = {rank} < 2 in (21) ({noncompensable_reason(p, rank)})"


def _read_bank(top: Table, manifest: dict) -> tuple[Pattern, ...]:
    bank: list[Pattern] = []
    for k, item in enumerate(top.array("bank", example='["1111", "0111"]')):
        where = f"bank[{k}]"
        p = parse_pattern(item, f"scenario {top.source}: {where}")
        if p in bank:
            raise top.fail(where, f"duplicate of bank[{bank.index(p)}]; list each pattern once", item)
        if why := _not_compensable(p, manifest):
            raise top.fail(where, f"{why}; remove it from the bank: no control law (52) exists for it", item)
        bank.append(p)
    return tuple(bank)


def _read_failures(top: Table, manifest: dict, allow: bool) -> tuple[Failure, ...]:
    out: list[Failure] = []
    for k, item in enumerate(top.array("failures", example='[{time = 0.0, pattern = "1111"}]')):
        t = Table(item, f"[[failures]][{k}]", top.source, ("time", "pattern"))
        time = t.number("time", ge=0, example=0.0, unit="s")
        if k == 0 and time != 0:
            raise t.fail("time", 'the first entry must be at 0 (sigma in force from the start); '
                                 'add {time = 0.0, pattern = "1111"} first', time)
        if out and time <= out[-1].time:
            raise t.fail("time", f"not after [[failures]][{k - 1}] time = {out[-1].time!r}; "
                                 "failure times must increase strictly", time)
        value = t.get("pattern", example='"1111"')
        p = parse_pattern(value, f"scenario {top.source}: {t.name('pattern')}")
        if not allow and (why := _not_compensable(p, manifest)):
            raise t.fail("pattern", f"{why}; set allow_noncompensable = true to simulate it anyway", value)
        out.append(Failure(time, p))
    return tuple(out)


# ---------------------------------------------------------------------------- queries


def true_pattern_at(scenario: Scenario, times: np.ndarray) -> np.ndarray:
    """For each time, the 0-based index into ``scenario.failures`` of the pattern in force.

    A failure at T holds for t >= T (Section 4.1: "100 s <= t < 200 s"); T is matched with a
    tolerance of 1e-9 max(1, T) so that the round-off of k*dt never delays it by one step.
    """
    starts = np.array([f.time for f in scenario.failures])
    starts = starts - 1e-9 * np.maximum(1.0, np.abs(starts))
    idx = np.searchsorted(starts, np.asarray(times, dtype=float), side="right") - 1
    return np.clip(idx, 0, None).astype(int)


def bank_index_of_failures(scenario: Scenario) -> tuple[int, ...]:
    """For each failure, the 1-based index k of its pattern sigma_(k) in the bank; 0 if absent."""
    return tuple(scenario.bank.index(f.pattern) + 1 if f.pattern in scenario.bank else 0
                 for f in scenario.failures)
