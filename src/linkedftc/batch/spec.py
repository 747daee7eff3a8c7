"""Sweep specifications: a base scenario and the fields to vary (Remark 4's gain study, Monte Carlo).

A spec is a TOML file, read strictly::

    base = "paper"                       # a shipped scenario or a .toml path (relative to the spec)
    description = "..."
    [set]                                # overrides applied to every run
    "monitor.name" = "memory"
    [grid]                               # the Cartesian product of these values
    "gains.k1" = [0.5, 1.0, 2.0]
    "gains.k4" = { start = 1.0, stop = 5.0, num = 5 }      # or { start, stop, step }
    [grid.plant_scale]                   # a linked axis: several fields scaled together (linked.py)
    fields = ["plant.m1", "plant.m2"]
    scale = [0.9, 1.0, 1.1]
    [random]                             # random points, drawn with their own seed
    n = 20
    seed = 0
    "switching.gamma" = { low = 1.0, high = 10.0, log = true }
    [monte_carlo]                        # every point, once per noise seed
    seeds = 100                          # noise.seed = seed_start .. seed_start + seeds - 1
    seed_start = 1
    [analysis]
    success_time = 5.0                   # s: a window is identified if its true law is held by then
    heatmap = { x = "gains.k1", y = "gains.k4", metric = "max_abs_error" }
    curves = ["max_abs_error", "identification_rate"]

Field names are the scenario's own dotted keys (``gains.k1``, ``noise.seed``,
``failures[1].time``): one vocabulary for scenarios and sweeps.  Every mistake is refused
before any run starts, with the key and the fix: the spec is read by the scenarios' own
:class:`~linkedftc.scenarios.tables.Table` (unknown keys with the one probably meant, typed
values), and each field's values are checked as overrides of the base scenario.

Size: the number of runs (grid sizes x random draws x Monte Carlo seeds) is computed from
the spec's sizes before any point is built, and a spec of more than :data:`MAX_RUNS` runs is
refused with the number it asks for (``--max-runs N`` raises the limit).

Duplicate points run once: a value listed twice in one grid field (``[1.0, 2.0, 1.0]``, or
``1`` and ``1.0``) is kept at its first place, and a random draw equal to an earlier one is
dropped; each drop is reported in :attr:`SweepSpec.notices` (the sweep prints them).  So two
runs of a sweep never do the same thing, and every run id has one row.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UsageError
from ..runs.limits import bytes_text, env_number
from ..runs.simulation import check_run_size
from ..scenarios.overrides import STRUCTURAL_KEYS, apply_override, valid_keys
from ..scenarios.provenance import parameter_record
from ..scenarios.scenario import Scenario, load_scenario
from ..scenarios.tables import Table, is_number, suggest
from ..user_files import read_user_text
from .linked import LinkedAxis, is_linked, read_linked
from .metrics import RUN_METRICS

#: Largest number of runs a spec may ask for without ``--max-runs`` (about 3 h of 500-s runs on
#: 2 cores at 10 runs/s; a larger study is usually a mistake in a range's step or num).
MAX_RUNS = 100_000
#: The memory a sweep may keep in its process without LINKEDFTC_MAX_SWEEP_GB (GiB), and what each
#: parameter point (its checked scenario, ~4 KB measured) and each run (its spec, ~0.4 KB, and its
#: row of runs.csv kept for the aggregate, ~8 KB) are counted for, rounded up.
MAX_SWEEP_GB = 2.0
BYTES_PER_POINT = 8 << 10
BYTES_PER_RUN = 12 << 10
TOP_KEYS = ("base", "description", "set", "grid", "random", "monte_carlo", "analysis")


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its id, its parameter point, and the overrides applied to the base scenario."""

    run_id: int
    point_id: int
    overrides: dict = field(hash=False)
    #: The varied fields' values (a linked axis by its name); None: those of ``overrides``.
    values: dict | None = field(default=None, hash=False)

    def value(self, key: str):
        """The value this run gives the varied field ``key`` (a linked axis by its name); None if not varied."""
        return (self.overrides if self.values is None else self.values).get(key)

    @property
    def key(self) -> str:
        """A fingerprint of what the run does (checked on --resume)."""
        return hashlib.sha256(json.dumps(self.overrides, sort_keys=True).encode()).hexdigest()[:12]


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep spec: the base scenario, its fixed overrides, the grid, random and Monte Carlo axes, and
    the analysis."""

    source: str
    base_name: str
    base: Scenario = field(repr=False)
    description: str
    fixed: dict
    grid: dict  # field -> list of values
    random: dict  # field -> (low, high, log)
    n_random: int
    random_seed: int
    seeds: tuple[int, ...]  # Monte Carlo noise seeds (empty: none)
    success_time: float
    heatmap: dict | None
    curves: tuple[str, ...]
    raw: dict = field(repr=False)
    base_dir: Path = Path(".")  # where a relative base path is looked up (the spec's folder)
    #: The validated scenario of each parameter point (filled while loading; seeds excluded).
    point_scenarios: list = field(default_factory=list, repr=False, compare=False)
    #: One line per duplicate point dropped, or group of points that give the same run, while
    #: loading (see the module docstring): said before the runs.
    notices: list = field(default_factory=list, repr=False, compare=False)
    #: What the runs do not do as asked (scenarios/provenance.py: a changed model's dropped and
    #: carried values, failures after the end, ...), with the points they concern: said with the results.
    run_notices: list = field(default_factory=list, repr=False, compare=False)
    #: The linked axes of [grid] (linked.py), by name; their values are in ``grid``.
    linked: dict = field(default_factory=dict, repr=False, compare=False)

    def label(self, key: str) -> str:
        """Where a run's value of ``key`` comes from (scenarios/provenance.py): the spec's [set],
        the grid axis (a linked axis by its name), [random] or [monte_carlo]."""
        where = f"sweep {self.source}"
        if key in self.fixed:
            return f"{where} [set]"
        axis = next((k for k, a in self.linked.items() if key in a.base_values), key)
        if axis in self.grid:
            return f"{where} axis {axis}"
        return f"{where} [random]" if key in self.random else f"{where} [monte_carlo]"

    def parameter_record(self) -> dict[str, dict]:
        """Every value of the sweep's runs with its unit and source (scenarios/provenance.py), as
        ``summary.json`` records a run's: the first point's, where the values the sweep varies read
        ``varied`` (each run's are in runs.csv)."""
        if not self.point_scenarios:
            return {}
        record = parameter_record(self.point_scenarios[0])
        for entry in record.values():
            if entry["source"].startswith((f"sweep {self.source} axis", f"sweep {self.source} [random]")):
                entry["value"] = "varied (runs.csv)"
        if self.seeds:
            record["noise.seed"] = {"value": f"{self.seeds[0]} .. {self.seeds[-1]} (runs.csv)", "unit": "",
                                    "source": f"sweep {self.source} [monte_carlo]"}
        return record

    def expand(self, point: dict) -> dict:
        """A point's overrides: a linked axis's value becomes the values of its fields."""
        out: dict[Any, Any] = {}
        for k, v in point.items():
            out.update(self.linked[k].overrides(v) if k in self.linked else {k: v})
        return out

    @property
    def varied(self) -> list[str]:
        """The fields that change from run to run, in column order."""
        out = list(self.grid) + [k for k in self.random if k not in self.grid]
        if self.seeds:
            out.append("noise.seed")
        return out

    def points(self) -> list[dict]:
        """Parameter points (without the Monte Carlo seed), in a fixed order."""
        grid_points = [dict(zip(self.grid, combo, strict=True)) for combo in itertools.product(*self.grid.values())]
        if not self.random:
            return grid_points
        return [{**g, **r} for g in grid_points for r in self.draws()]

    def draws(self) -> list[dict]:
        """The random points, each once (a draw equal to an earlier one is dropped)."""
        rng = np.random.default_rng(self.random_seed)
        draws, seen = [], set()
        for _ in range(self.n_random):
            d = {}
            for k, (lo, hi, log) in self.random.items():
                d[k] = float(math.exp(rng.uniform(math.log(lo), math.log(hi)))) if log else float(rng.uniform(lo, hi))
            if tuple(d.values()) not in seen:
                seen.add(tuple(d.values()))
                draws.append(d)
        return draws

    def runs(self) -> list[RunSpec]:
        """Every run of the sweep, in order: each point of the axes, times each noise seed."""
        out: list[Any] = []
        for pid, point in enumerate(self.points()):
            for seed in self.seeds or (None,):
                seeded = {**point, **({"noise.seed": seed} if seed is not None else {})}
                ov = {**self.fixed, **self.expand(seeded)}
                out.append(RunSpec(len(out), pid, ov, seeded if self.linked else None))
        return out

    def fingerprint(self) -> str:
        """The spec and its base scenario (a base .toml edited between a run and its resume counts)."""
        payload = {"spec": self.raw, "base": self.base.to_dict()}
        return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _same(v) -> tuple:
    """What makes two grid values the same point: 1 and 1.0 are, True and 1 are not."""
    return ("n", float(v)) if is_number(v) else (type(v).__name__, json.dumps(v, sort_keys=True, default=str))


def _unique(grid: Table, key: str, values: list, notices: list) -> list:
    out, seen = [], set()
    for v in values:
        if _same(v) in seen:
            notices.append(f"{grid.origin}: [grid] \"{key}\" lists {v!r} more than once; it runs once")
            continue
        seen.add(_same(v))
        out.append(v)
    return out


@dataclass(frozen=True)
class Range:
    """A [grid] range ``{ start, stop, num }`` (``num`` values, both ends included) or
    ``{ start, stop, step }`` (from start while not past stop); counted without building it."""

    start: float
    stop: float
    num: int | None = None
    step: float | None = None

    @property
    def count(self) -> int:
        """The number of values of the range (without building them)."""
        if self.num is not None:
            return self.num
        assert self.step is not None  # a Range has num or step (spec reader)
        n = (self.stop - self.start) / self.step
        return int(math.floor(n + 1e-9)) + 1 if math.isfinite(n) else 1 << 62

    def values(self) -> list[float]:
        """The values of the range, both ends included for ``num``, from ``start`` by ``step`` otherwise."""
        if self.num is not None:
            return [float(v) for v in np.linspace(self.start, self.stop, self.num)]
        step = self.step
        assert step is not None
        return [self.start + i * step for i in range(self.count)]


def _grid_entry(grid: Table, key: str) -> list | Range:
    """One [grid] field: a list of values, a :class:`Range`, or a single value."""
    value = grid.data[key]
    if isinstance(value, list):
        if not value:
            raise grid.fail(f'"{key}"', "empty list; give at least one value, e.g. [0.5, 1.0]")
        return value
    if not isinstance(value, dict):
        return [value]
    r = grid.child(value, f'[grid] "{key}"', ("start", "stop", "num", "step"))
    a, b = r.number("start", example=1.0), r.number("stop", example=5.0)
    if ("num" in r.data) == ("step" in r.data):
        raise r.fail_whole("give exactly one of num or step, e.g. { start = 1.0, stop = 5.0, num = 5 }")
    if "num" in r.data:
        return Range(a, b, num=r.integer("num", ge=1, example=5))
    step = r.number("step", example=1.0)
    if step == 0 or (b - a) / step < 0:
        raise r.fail("step", f"does not lead from start = {a} to stop = {b}; e.g. step = {(b - a) / 4 or 1.0:g}", step)
    return Range(a, b, step=step)


def _random_range(rnd: Table, key: str) -> tuple[float, float, bool]:
    """One [random] field: ``{ low, high }`` drawn uniformly, or in log with ``log = true``."""
    r = rnd.child(rnd.data[key], f'[random] "{key}"', ("low", "high", "log"))
    lo, hi, log = r.number("low", example=1.0), r.number("high", example=2.0), r.boolean("log", False)
    if not lo < hi or (log and lo <= 0):
        why = " (log needs low > 0)" if log else ""
        raise r.fail_whole(f"invalid range low = {lo}, high = {hi}{why}; e.g. {{ low = 1.0, high = 2.0 }}")
    return lo, hi, log


def max_sweep_bytes() -> int:
    """The memory a sweep's bookkeeping may take: ``LINKEDFTC_MAX_SWEEP_GB`` (GiB) or :data:`MAX_SWEEP_GB`."""
    gb = env_number("LINKEDFTC_MAX_SWEEP_GB", MAX_SWEEP_GB, "must be a positive number of GiB, e.g. 8")
    return int(gb * 2**30)


def sweep_bytes(n_points: int, n_runs: int) -> int:
    """An upper estimate of the memory a sweep keeps in its process (docs/choices.md, "Limits of a sweep")."""
    return n_points * BYTES_PER_POINT + n_runs * BYTES_PER_RUN


def _check_size(top: Table, sizes: dict, n_random: int, n_seeds: int, max_runs: int) -> None:
    parts = [f"{n} {k}" for k, n in sizes.items()] + [f"{n_random} random draws"] * bool(n_random)
    parts += [f"{n_seeds} seeds"] * bool(n_seeds)
    points = math.prod(sizes.values()) * max(n_random, 1)
    total = points * max(n_seeds, 1)
    if total > max_runs:
        raise top.fail_whole(f"{' x '.join(parts)} = {total:,} runs, more than the limit of {max_runs:,}; make the "
                             f"grid coarser or split the study, or allow it with --max-runs {total}")
    need, limit = sweep_bytes(points, total), max_sweep_bytes()
    if need > limit:  # estimated before any point is built: a huge --max-runs must not spend hours first
        fits = limit // (BYTES_PER_RUN + BYTES_PER_POINT * points / total)
        raise top.fail_whole(f"{' x '.join(parts)} = {total:,} runs would need about {bytes_text(need)} of memory "
                             f"for their points and rows, above the limit of {bytes_text(limit)} "
                             f"(LINKEDFTC_MAX_SWEEP_GB); split the study into sweeps of at most {int(fits):,} runs")


def _check_field(t: Table, key: str, value, base_dict: dict) -> None:
    """Apply one override to a copy of the base: unknown keys and bad shapes surface here."""
    valid = valid_keys(base_dict)
    if key not in valid and key not in STRUCTURAL_KEYS:
        raise t.unknown(key, valid, "a field is a dotted key of the base scenario, e.g. gains.k1, noise.seed "
                                    "or failures[1].time")
    try:
        apply_override(json.loads(json.dumps(base_dict)), key, value)
    except UsageError as exc:
        raise t.fail(f'"{key}"', str(exc)) from None


def _read_heatmap(an: Table, grid: dict) -> dict | None:
    """[analysis] heatmap = { x, y, metric }: two [grid] fields and a run metric; by default the
    first two grid fields and max_abs_error."""
    if "heatmap" not in an.data:
        return {"x": list(grid)[0], "y": list(grid)[1], "metric": "max_abs_error"} if len(grid) >= 2 else None
    h = an.child(an.data["heatmap"], "[analysis.heatmap]", ("x", "y", "metric"))
    out = {k: h.string(k, example=e) for k, e in (("x", '"gains.k1"'), ("y", '"gains.k4"'),
                                                   ("metric", '"max_abs_error"'))}
    for axis in ("x", "y"):
        if out[axis] not in grid:
            raise h.fail(axis, f"not a [grid] field{suggest(out[axis], grid)}; [grid] fields: "
                               f"{', '.join(grid) or 'none'}", out[axis])
    if out["metric"] not in RUN_METRICS:
        raise h.fail("metric", f"unknown metric{suggest(out['metric'], RUN_METRICS)}; known: "
                               f"{', '.join(RUN_METRICS)}", out["metric"])
    return out


def _read_curves(an: Table) -> tuple[str, ...]:
    curves = an.get("curves", ["max_abs_error", "identification_rate"])
    if not isinstance(curves, list) or not all(isinstance(c, str) for c in curves):
        raise an.fail("curves", 'must be an array of metric names, e.g. curves = ["max_abs_error"]', curves)
    for c in curves:
        if c not in RUN_METRICS:
            raise an.fail("curves", f"unknown metric '{c}'{suggest(c, RUN_METRICS)}; known: {', '.join(RUN_METRICS)}",
                          curves)
    return tuple(curves)


SWEEP_DIR = Path(__file__).resolve().parent / "sweeps"


def shipped_sweeps() -> dict[str, str]:
    """Name -> description of the sweep specs shipped in ``linkedftc/batch/sweeps/``."""
    out = {}
    for p in sorted(SWEEP_DIR.glob("*.toml")):
        out[p.stem] = str(tomllib.loads(p.read_text()).get("description", ""))
    return out


def load_sweep(path: str | Path, max_runs: int = MAX_RUNS, log=None) -> SweepSpec:
    """A sweep spec from a .toml ``path``, or a shipped one by name (``paper-gains``), refused when it
    holds more than ``max_runs`` runs; ``log(line)``, if given, hears how long checking many points takes."""
    path = Path(path)
    if not path.is_file() and (SWEEP_DIR / f"{path}.toml").is_file() and path.suffix != ".toml":
        path = SWEEP_DIR / f"{path}.toml"
    if not path.exists() and not path.is_symlink():
        raise UsageError(f"sweep spec {path}: no such file; shipped specs: {', '.join(shipped_sweeps())}")
    text = read_user_text(path, "sweep spec")  # a regular file below a size bound, or one line
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"sweep spec {path}: not valid TOML ({exc})") from None
    return sweep_from_dict(raw, path.name, base_dir=path.parent, max_runs=max_runs, log=log)


def sweep_from_dict(raw: dict, source: str, base_dir: Path = Path("."), max_runs: int = MAX_RUNS,
                    log=None) -> SweepSpec:
    """Validate a TOML-shaped spec; ``log(line)``, if given, hears how long checking many points takes."""
    top = Table(raw, "", source, TOP_KEYS, kind="sweep")
    base_name = top.string("base", example='"paper"')
    description = top.string("description", "", example='"what this study shows"')
    candidate = base_dir / base_name
    fixed, grid_t, rnd = top.table("set"), top.table("grid"), top.table("random")
    # a model of [set] is applied as the base is read: the base's own model need not exist
    # (LINKEDFTC_GENERATED with only a user model), and its values for that model do not carry
    first = {"model": fixed.data["model"]} if "model" in fixed.data else None
    base = load_scenario(candidate if base_name.endswith(".toml") and candidate.is_file() else base_name, first,
                         source=f"sweep {source} [set]")
    base_dict = base.to_dict()
    mc = top.table("monte_carlo", ("seeds", "seed_start"))
    an = top.table("analysis", ("success_time", "heatmap", "curves"))
    # [set] in the order of Scenario.with_overrides (a model first: then its parameters are keys),
    # each field checked on the base with the fields before it set; [grid] and [random] on the result.
    for k, v in sorted(fixed.data.items(), key=lambda kv: kv[0] not in STRUCTURAL_KEYS):
        _check_field(fixed, k, v, base_dict)
        apply_override(base_dict, k, v)

    fields = [k for k in rnd.data if k not in ("n", "seed")]
    n_random = rnd.integer("n", ge=1, example=20) if fields else 0
    rnd.integer("n", 0, ge=0, example=20)  # typed even where there is nothing to draw
    random_seed = rnd.integer("seed", 0, ge=0, example=0)
    if both := [k for k in fields if k in grid_t.data]:
        raise rnd.fail(f'"{both[0]}"', "is also a [grid] field; vary it in one place")
    n_seeds = mc.integer("seeds", 0, ge=0, example=100)
    start = mc.integer("seed_start", 1, ge=0, example=1)
    linked: dict[str, LinkedAxis] = {k: read_linked(grid_t, k, base_dict) for k, v in grid_t.data.items()
                                     if is_linked(v)}
    entries = {k: list(linked[k].scales) if k in linked else _grid_entry(grid_t, k) for k in grid_t.data}
    _check_size(top, {k: e.count if isinstance(e, Range) else len(e) for k, e in entries.items()}, n_random,
                n_seeds, max_runs)

    notices: list[str] = []
    grid = {k: _unique(grid_t, k, e.values() if isinstance(e, Range) else e, notices) for k, e in entries.items()}
    for k, vals in grid.items():
        for v in vals:
            for key, value in (linked[k].overrides(v) if k in linked else {k: v}).items():
                _check_field(grid_t, key, value, base_dict)
    ranges = {}
    for k in fields:
        ranges[k] = _random_range(rnd, k)
        for v in ranges[k][:2]:
            _check_field(rnd, k, v, base_dict)
    if n_seeds and ("noise.seed" in grid or "noise.seed" in ranges):
        raise mc.fail("seeds", "noise.seed is also varied in [grid] or [random]; vary it in one place", n_seeds)
    success_time = an.number("success_time", 5.0, gt=0, example=5.0, unit="s")
    spec = SweepSpec(source, base_name, base, description, dict(fixed.data), grid, ranges, n_random, random_seed,
                     tuple(range(start, start + n_seeds)), success_time, _read_heatmap(an, grid), _read_curves(an),
                     raw, Path(base_dir).resolve(), linked=linked)
    if not grid and not ranges and not spec.seeds:
        raise top.fail_whole("nothing varies: give a [grid], [random] or [monte_carlo] table")
    spec.notices.extend(notices)
    if spec.random and (dropped := spec.n_random - len(spec.draws())):
        spec.notices.append(f"{top.origin}: [random] drew {dropped} point(s) twice; each runs once")
    _validate_points(spec, log)
    return spec


#: Points checked before the time of checking them all is estimated and told (see _validate_points).
ESTIMATE_AFTER = 50


def _validate_points(spec: SweepSpec, log=None) -> None:
    """Build each distinct parameter point's scenario once (seeds never make one invalid), and
    refuse a point whose single run would not fit a run's memory limit (a worker holds its log).

    Checking takes milliseconds per point (the reference is sampled over the duration); when
    all points would take more than a few seconds, ``log`` hears the estimate once.
    """

    points = spec.points()
    t0 = time.perf_counter()
    runs: dict[str, list[int]] = {}  # the scenario as a text -> the points that give it
    said: dict[str, list[int]] = {}  # a notice of the points' scenarios -> the points it is about
    for i, point in enumerate(points):
        if i == ESTIMATE_AFTER and log is not None:
            eta = (time.perf_counter() - t0) / i * (len(points) - i)
            if eta > 5:
                log(f"sweep {spec.source}: checking {len(points):,} parameter points before the first run "
                    f"(about {eta:.0f} s more)")
        try:
            sc = spec.base.with_overrides({**spec.fixed, **spec.expand(point)}, source=spec.label)
            check_run_size(sc)
            spec.point_scenarios.append(sc)
            runs.setdefault(json.dumps(sc.to_dict(), sort_keys=True, default=str), []).append(i)
            for notice in sc.notices:
                said.setdefault(notice, []).append(i)
        except UsageError as exc:
            shown = ", ".join(f"{k} = {v!r}" for k, v in point.items())
            where = f"point {i} ({shown})" if point else "[set]"  # no grid/random: only [set] can be at fault
            raise UsageError(f"sweep {spec.source}: {where}: {exc}") from None
    merged, about_runs = point_notices(spec, points, runs, said)
    spec.notices.extend(merged)
    spec.run_notices.extend(about_runs)


#: The most notices of the points' scenarios a sweep prints (the rest are counted in one line).
MAX_POINT_NOTICES = 20


def point_notices(spec: SweepSpec, points: list[dict], runs: dict, said: dict) -> tuple[list[str], list[str]]:
    """(one line per group of points that give the same run: values that differ only where they
    have no effect, e.g. a linked axis over a parameter that is 0; one line per notice of the
    points' scenarios, scenarios/provenance.py, with the points it concerns), each at most
    :data:`MAX_POINT_NOTICES` lines."""

    def shown(i: int) -> str:
        return f"point {i} ({', '.join(f'{k} = {v!r}' for k, v in points[i].items())})" if points[i] else "[set]"

    def bounded(lines: list[str]) -> list[str]:
        if len(lines) <= MAX_POINT_NOTICES:
            return lines
        return lines[:MAX_POINT_NOTICES] + [f"sweep {spec.source}: and {len(lines) - MAX_POINT_NOTICES} more "
                                            "notices of the same kinds"]

    merged = [f"sweep {spec.source}: {', '.join(shown(i) for i in same)} give the same run (their values differ only "
              "where they have no effect); each still runs, and their rows agree"
              for same in (ids for ids in runs.values() if len(ids) > 1)]
    about = []
    for notice, ids in said.items():
        which = "" if len(ids) == len(points) else (f"{shown(ids[0])}" if len(ids) == 1
                                                    else f"{len(ids)} of {len(points)} points, e.g. {shown(ids[0])}")
        about.append(f"sweep {spec.source}: {which + ': ' if which else ''}{notice}")
    return bounded(merged), bounded(about)
