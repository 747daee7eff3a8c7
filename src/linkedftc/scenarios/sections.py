"""The tables of a scenario: one frozen dataclass per TOML table, each with its reader.

Each reader takes the :class:`~linkedftc.scenarios.tables.Table` of its section and returns
the validated value: the model's parameters p with the manifest's defaults and bounds, the
reference (22)-(24) checked on [0, duration], the cost monitor (63), sensor noise, the
initial state (Lemma 1 / Theorem 1), the bank of compensable patterns (21) and the true
failure schedule sigma(t) (19)-(20).  :func:`linkedftc.scenarios.scenario.load_scenario_dict`
assembles them into a :class:`~linkedftc.scenarios.scenario.Scenario`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from ..errors import UsageError
from ..loop import reference as ref
from ..loop.monitors import DEFAULT_MONITOR, MONITORS
from ..model.chain import Chain
from ..model.generated import PARAMETER_BOUNDS
from ..model.patterns import Pattern, compensability, noncompensable_reason, parse_pattern
from .faults import read_partial
from .tables import Table, suggest

#: Cost monitors of the switching logic (64): name -> what it computes (the loop's registry).
MONITOR_NAMES: dict[str, str] = {name: m.doc for name, m in MONITORS.items()}
V_D_MIN = 1e-6  # the kinematic law (46) divides by v_d
_MAX_REF_GRID = 10001


@dataclass(frozen=True)
class Reference:
    """A reference of :data:`linkedftc.loop.reference.REFERENCES`; ``params`` padded with 0.0 to 3."""

    kind: str
    params: tuple[float, float, float]

    def named(self) -> dict[str, float]:
        """``{"Ax": 9.0, "Ay": 15.0, "w": 0.075}``: the kind's parameter names and values."""
        names = ref.REFERENCES[self.kind].parameters
        return dict(zip(names, self.params[: len(names)], strict=True))


@dataclass(frozen=True)
class Switching:
    """gamma: pole of the reconstruction filters (59); T_min: waiting time between switchings."""

    gamma: float
    T_min: float


@dataclass(frozen=True)
class Monitor:
    """The cost compared by (64); see :data:`MONITOR_NAMES`. Hysteresis: switch only when
    J_new < J_current / (1 + hysteresis_factor) - hysteresis_margin (both 0: plain argmin)."""

    name: str = DEFAULT_MONITOR
    c1: float = 1.0
    c2: float = 1.0
    lam: float = 1.0
    hysteresis_factor: float = 0.0
    hysteresis_margin: float = 0.0


@dataclass(frozen=True)
class Initial:
    """The initial value of each measured signal of the model (q then eta, the manifest's
    ``measured_signals``); angles in radians.  ``initial.theta2`` reads one by name."""

    signals: tuple[str, ...]
    values: tuple[float, ...]

    def __getattr__(self, name: str) -> float:
        if name.startswith("__") or name in ("signals", "values"):
            raise AttributeError(name)
        try:
            return self.values[self.signals.index(name)]
        except ValueError:
            raise AttributeError(f"Initial has no signal '{name}' (signals: {', '.join(self.signals)})") from None

    def named(self) -> dict[str, float]:
        """The initial values by signal name."""
        return dict(zip(self.signals, self.values, strict=True))


@dataclass(frozen=True)
class Failure:
    """From ``time`` on (until the next entry) the true sigma(t) (19) is ``pattern``, with the
    partial faults of :mod:`.faults` (a working wheel's effectiveness, a stuck motor's torque)."""

    time: float
    pattern: Pattern
    effectiveness: tuple[tuple[str, float], ...] = ()
    stuck: tuple[tuple[str, float], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The [[failures]] entry as written (effectiveness and stuck only when given)."""
        out = {"time": self.time, "pattern": self.pattern.label}
        if self.effectiveness:
            out["effectiveness"] = dict(self.effectiveness)
        if self.stuck:
            out["stuck"] = dict(self.stuck)
        return out


@dataclass(frozen=True)
class Noise:
    """Standard deviations of the noise on each measured signal (the order of ``signals``, the
    model's measured signals), and the generator's seed."""

    signals: tuple[str, ...]
    std: tuple[float, ...]
    seed: int = 0

    def named(self) -> float | dict[str, float]:
        """As [noise] writes it: one number when every std is the same, else a table."""
        return self.std[0] if len(set(self.std)) == 1 else dict(zip(self.signals, self.std, strict=True))


@dataclass(frozen=True)
class Logging:
    """[logging]: the interval between logged rows and whether the commanded torques are logged too."""

    interval: float = 0.01
    #: Whether the log also has the torques the controller commanded (u of (19), before a failed
    #: motor drops them): what an offline diagnosis needs (`linkedftc diagnose`, `simulate --bag`).
    commanded: bool = False



def read_parameters(t: Table, info: list[dict[str, Any]]) -> tuple[float, ...]:
    """p in the manifest's order; each parameter left out takes the manifest's default, and each
    value must keep the manifest's bound (``positive``: > 0, ``nonnegative``: >= 0, ``real``)."""
    return tuple(t.number(e["name"], e["default"], example=e["default"], unit=e["unit"],
                          **PARAMETER_BOUNDS[e["bound"]]) for e in info)


def read_plant(t: Table, info: list[dict[str, Any]], parameters: tuple[float, ...]) -> dict[str, float]:
    """[plant] (issue 10, plant-model mismatch): parameters of the simulated plant only, each a
    parameter of the model within its bound; the controller, filters and monitor keep p.  Returns
    the overrides by name (those left out are the plant's p as well)."""
    given = {e["name"]: e for e in info if e["name"] in t.data}
    return {name: t.number(name, example=parameters[[e["name"] for e in info].index(name)], unit=e["unit"],
                           **PARAMETER_BOUNDS[e["bound"]]) for name, e in given.items()}


def read_switching(t: Table) -> Switching:
    """The [switching] table ``t``: gamma of (59) and T_min of Remark 5."""
    return Switching(t.number("gamma", gt=0, example=10.0, unit="1/s"), t.number("T_min", gt=0, example=0.01, unit="s"))


def read_initial(t: Table, chain: Chain) -> Initial:
    """[initial]: a value per measured signal of the model (0 for those left out)."""
    signals = chain.measured_signals
    return Initial(signals, tuple(t.number(k, 0.0, example=0.0) for k in signals))


def read_logging(t: Table, dt: float) -> Logging:
    """The logging interval, a whole number of steps dt."""
    interval = t.number("interval", 0.01, gt=0, example=0.01, unit="s")
    steps = max(1, round(interval / dt))
    if abs(interval - steps * dt) > 1e-9 * interval:
        raise t.fail("interval", f"not a multiple of dt = {dt!r}; e.g. interval = {steps * dt:g}", interval)
    return Logging(interval, t.boolean("commanded", False))


def read_reference(t: Table) -> Reference:
    """The [reference] table ``t``: its kind and that kind's parameters (defaults for those left out)."""
    kinds = ref.REFERENCES
    kind = t.string("kind", example='"figure_eight"')
    if kind not in kinds:
        raise t.fail("kind", f"unknown reference{suggest(kind, kinds)}; available: {', '.join(kinds)}", kind)
    k = kinds[kind]
    t.expect(("kind", *k.parameters))
    params = [t.number(n, d, example=d) for n, d in zip(k.parameters, k.defaults, strict=True)]
    params += [0.0] * (ref.N_REF_PARAMS - len(params))
    return Reference(kind, tuple(params))  # type: ignore[arg-type]


def read_monitor(t: Table) -> Monitor:
    """The [monitor] table ``t``: the monitor and its c1, c2, lambda and hysteresis (its own defaults)."""
    name = t.string("name", DEFAULT_MONITOR, example=f'"{DEFAULT_MONITOR}"')
    if name not in MONITOR_NAMES:
        raise t.fail("name", f"unknown monitor{suggest(name, MONITOR_NAMES)}; available: "
                             f"{', '.join(MONITOR_NAMES)}", name)
    dflt = MONITORS[name].defaults  # each monitor has its own defaults
    c1, c2 = t.number("c1", dflt["c1"], ge=0, example=1.0), t.number("c2", dflt["c2"], ge=0, example=1.0)
    if c1 == 0 and c2 == 0:
        raise UsageError(f"{t.origin}: [monitor] c1 = {c1!r}, c2 = {c2!r}: both 0, the cost would "
                         "vanish; e.g. c1 = 1.0")
    return Monitor(name, c1, c2, t.number("lambda", dflt["lambda"], gt=0, example=1.0, unit="1/s"),
                   t.number("hysteresis_factor", dflt["hysteresis_factor"], ge=0, example=0.0),
                   t.number("hysteresis_margin", dflt["hysteresis_margin"], ge=0, example=0.0))


def read_noise(t: Table, chain: Chain) -> Noise:
    """[noise]: std, one number for every measured signal or a table by signal, and the seed."""
    seed, signals = t.integer("seed", 0, ge=0, example=1), chain.measured_signals
    if not t.data:
        return Noise(signals, (0.0,) * len(signals), seed)
    value = t.get("std", example=0.025)
    if isinstance(value, dict):
        s = t.child(value, "[noise.std]", signals)
        return Noise(signals, tuple(s.number(k, 0.0, ge=0, example=0.025) for k in signals), seed)
    return Noise(signals, (t.number("std", ge=0, example=0.025),) * len(signals), seed)


@lru_cache(maxsize=16)
def _reference_map(kind: str, n: int) -> Any:
    return ref.reference_function(kind).map(n)


def check_reference(top: Table, r: Reference, duration: float, dt: float) -> float:
    """Refuse a reference that is not finite or whose v_d comes near 0 on [0, duration]; theta_d(0)."""
    problem, theta_d0 = _reference_problem(r.kind, r.params, duration, dt)
    if problem is not None:
        shown = ", ".join(f"{k} = {v!r}" for k, v in r.named().items())
        raise UsageError(f"{top.origin}: [reference] kind = {r.kind!r} ({shown}): {problem}")
    return theta_d0


@lru_cache(maxsize=256)
def _reference_problem(kind: str, params: tuple[float, ...], duration: float, dt: float) -> tuple[str | None, float]:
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


def check_initial(t: Table, x0: Initial, theta_d0: float, chain: Chain, tracked_heading: str | None = None) -> None:
    """Lemma 1 / Theorem 1: |theta_i(0) - theta_{i+1}(0)| < pi/2 for every link, and
    |theta(0) - theta_d(0)| < pi/2 for the robot whose point the law tracks (``tracked_heading``;
    default theta_N)."""
    where = f"{t.origin}: [initial]"
    radians = "angles are in radians: 10 deg = 0.174533"
    start = x0.named()
    for _, front, rear in chain.link_headings:
        a, b = start[front], start[rear]
        if (gap := abs(a - b)) >= math.pi / 2:
            raise UsageError(f"{where} {front} = {a!r}, {rear} = {b!r}: |{front}(0) - {rear}(0)| = {gap:.4g} >= "
                             f"pi/2, but Theorem 1 needs < pi/2 ({radians}); e.g. {front} = {rear}")
    th = tracked_heading or chain.tracked_heading
    if (gap := abs(start[th] - theta_d0)) >= math.pi / 2:
        raise UsageError(f"{where} {th} = {start[th]!r}: |{th}(0) - theta_d(0)| = {gap:.4g} >= pi/2 with "
                         f"theta_d(0) = {round(theta_d0, 9) + 0.0:.6g} from [reference]; Theorem 1 needs < pi/2 "
                         f"({radians})")


def _not_compensable(p: Pattern, manifest: dict[str, Any], chain: Chain) -> str | None:
    row = compensability(p, manifest)
    if row[1] in ("always", "generic"):
        return None
    return f"not compensable: {noncompensable_reason(p, row, chain)}"


def read_bank(top: Table, manifest: dict[str, Any], chain: Chain) -> tuple[Pattern, ...]:
    """The ``bank`` of the scenario: the failure patterns sigma_(k), one law (52) each, checked against the model."""
    bank: list[Pattern] = []
    healthy, one = "1" * len(chain.wheels), "0" + "1" * (len(chain.wheels) - 1)
    for k, item in enumerate(top.array("bank", example=f'["{healthy}", "{one}"]')):
        where = f"bank[{k}]"
        p = parse_pattern(item, f"{top.origin}: {where}", chain.wheels)
        if p in bank:
            raise top.fail(where, f"duplicate of bank[{bank.index(p)}]; list each pattern once", item)
        if why := _not_compensable(p, manifest, chain):
            raise top.fail(where, f"{why}; remove it from the bank: no control law (52) exists for it", item)
        bank.append(p)
    return tuple(bank)


def read_failures(top: Table, manifest: dict[str, Any], chain: Chain, allow: bool) -> tuple[Failure, ...]:
    """The [[failures]] of the scenario: the true schedule sigma(t), from time 0, in time order, checked against the
    model."""
    out: list[Failure] = []
    healthy = "1" * len(chain.wheels)
    for k, item in enumerate(top.array("failures", example=f'[{{time = 0.0, pattern = "{healthy}"}}]')):
        t = top.child(item, f"[[failures]][{k}]", ("time", "pattern", "effectiveness", "stuck"))
        time = t.number("time", ge=0, example=0.0, unit="s")
        if k == 0 and time != 0:
            raise t.fail("time", 'the first entry must be at 0 (sigma in force from the start); '
                                 f'add {{time = 0.0, pattern = "{healthy}"}} first', time)
        if out and time <= out[-1].time:
            raise t.fail("time", f"not after [[failures]][{k - 1}] time = {out[-1].time!r}; "
                                 "failure times must increase strictly", time)
        value = t.get("pattern", example=f'"{healthy}"')
        p = parse_pattern(value, f"{top.origin}: {t.name('pattern')}", chain.wheels)
        if not allow and (why := _not_compensable(p, manifest, chain)):
            raise t.fail("pattern", f"{why}; set allow_noncompensable = true to simulate it anyway", value)
        out.append(Failure(time, p, *read_partial(t, chain, p)))
    return tuple(out)
