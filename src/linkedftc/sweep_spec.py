"""Sweep specifications: a base scenario and the fields to vary (Remark 4's gain study, Monte Carlo).

A spec is a TOML file, read strictly::

    base = "paper"                       # a shipped scenario or a .toml path (relative to the spec)
    description = "..."
    [set]                                # overrides applied to every run
    "monitor.name" = "memory"
    [grid]                               # the Cartesian product of these values
    "gains.k1" = [0.5, 1.0, 2.0]
    "gains.k4" = { start = 1.0, stop = 5.0, num = 5 }      # or { start, stop, step }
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
before any run starts, with the key and the fix.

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

import numpy as np

from .errors import UsageError
from .scenario import Scenario, load_scenario
from .scenario_checks import is_integer, is_number, suggest
from .scenario_overrides import apply_override, valid_keys

#: Largest number of runs a spec may ask for without ``--max-runs`` (about 3 h of 500-s runs on
#: 2 cores at 10 runs/s; a larger study is usually a mistake in a range's step or num).
MAX_RUNS = 100_000
TOP_KEYS = ("base", "description", "set", "grid", "random", "monte_carlo", "analysis")
#: Run-level metrics of runs.csv that the aggregation and the plots know (see sweep.run_metrics).
RUN_METRICS = ("max_abs_error", "max_abs_e_theta", "max_final_error", "rms_error", "n_switches",
               "min_share_after_settle", "worst_time_to_hold", "identification_rate", "peak_torque")


@dataclass(frozen=True)
class RunSpec:
    run_id: int
    point_id: int
    overrides: dict = field(hash=False)

    @property
    def key(self) -> str:
        """A fingerprint of what the run does (checked on --resume)."""
        return hashlib.sha256(json.dumps(self.overrides, sort_keys=True).encode()).hexdigest()[:12]


@dataclass(frozen=True)
class SweepSpec:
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
    #: One line per duplicate point dropped while loading (see the module docstring).
    notices: list = field(default_factory=list, repr=False, compare=False)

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
        out = []
        for pid, point in enumerate(self.points()):
            for seed in self.seeds or (None,):
                ov = {**self.fixed, **point, **({"noise.seed": seed} if seed is not None else {})}
                out.append(RunSpec(len(out), pid, ov))
        return out

    def fingerprint(self) -> str:
        """The spec and its base scenario (a base .toml edited between a run and its resume counts)."""
        payload = {"spec": self.raw, "base": self.base.to_dict()}
        return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _fail(source: str, where: str, msg: str) -> UsageError:
    return UsageError(f"sweep {source}: {where}: {msg}")


def _same(v) -> tuple:
    """What makes two grid values the same point: 1 and 1.0 are, True and 1 are not."""
    return ("n", float(v)) if is_number(v) else (type(v).__name__, json.dumps(v, sort_keys=True, default=str))


def _unique(source: str, key: str, values: list, notices: list) -> list:
    out, seen = [], set()
    for v in values:
        if _same(v) in seen:
            notices.append(f"sweep {source}: [grid] \"{key}\" lists {v!r} more than once; it runs once")
            continue
        seen.add(_same(v))
        out.append(v)
    return out


def _count(source: str, key: str, spec) -> int:
    """How many values a [grid] entry gives, without building them (a range may ask for 10^12)."""
    where = f'[grid] "{key}"'
    if isinstance(spec, list):
        return len(spec)
    if not isinstance(spec, dict):
        return 1
    for k in ("start", "stop"):
        if not is_number(spec.get(k)) or not math.isfinite(spec[k]):
            raise _fail(source, where, f"range needs a finite number '{k}', e.g. "
                                       "{ start = 1.0, stop = 5.0, num = 5 }")
    if is_integer(spec.get("num")) and "step" not in spec:
        return max(int(spec["num"]), 0)
    step, a, b = spec.get("step"), float(spec["start"]), float(spec["stop"])
    if "num" not in spec and is_number(step) and step != 0 and (b - a) / step >= 0:
        n = (b - a) / step
        return int(math.floor(n + 1e-9)) + 1 if math.isfinite(n) else 1 << 62
    return 1  # a malformed range: _values says what is wrong with it


def _check_size(source: str, sizes: dict, n_random: int, n_seeds: int, max_runs: int) -> None:
    parts = [f"{n} {k}" for k, n in sizes.items()] + [f"{n_random} random draws"] * bool(n_random)
    parts += [f"{n_seeds} seeds"] * bool(n_seeds)
    total = math.prod(sizes.values()) * max(n_random, 1) * max(n_seeds, 1)
    if total > max_runs:
        raise _fail(source, "size", f"{' x '.join(parts)} = {total:,} runs, more than the limit of {max_runs:,}; "
                                    f"make the grid coarser or split the study, or allow it with --max-runs {total}")


def _values(source: str, key: str, spec) -> list:
    where = f'[grid] "{key}"'
    if isinstance(spec, list):
        if not spec:
            raise _fail(source, where, "empty list; give at least one value, e.g. [0.5, 1.0]")
        return spec
    if isinstance(spec, dict):
        unknown = set(spec) - {"start", "stop", "num", "step"}
        if unknown:
            raise _fail(source, where, f"unknown key '{sorted(unknown)[0]}'; a range is {{start, stop, num}} "
                                       "or {start, stop, step}")
        for k in ("start", "stop"):
            if not is_number(spec.get(k)):
                raise _fail(source, where, f"range needs a number '{k}', e.g. {{ start = 1.0, stop = 5.0, num = 5 }}")
        a, b = float(spec["start"]), float(spec["stop"])
        if ("num" in spec) == ("step" in spec):
            raise _fail(source, where, "give exactly one of num or step, e.g. { start = 1.0, stop = 5.0, num = 5 }")
        if "num" in spec:
            if not is_integer(spec["num"]) or spec["num"] < 1:
                raise _fail(source, where, f"num = {spec['num']!r} must be a whole number >= 1")
            return [float(v) for v in np.linspace(a, b, int(spec["num"]))]
        step = spec["step"]
        if not is_number(step) or not math.isfinite(step) or step == 0 or (b - a) / step < 0:
            raise _fail(source, where, f"step = {step!r} does not lead from start = {a} to stop = {b}")
        n = int(math.floor((b - a) / step + 1e-9)) + 1
        return [a + i * step for i in range(n)]
    return [spec]


def _check_field(source: str, where: str, key: str, value, base_dict: dict) -> None:
    """Apply one override to a copy of the base: unknown keys and bad shapes surface here."""
    if key not in valid_keys(base_dict) and key not in ("model", "reference.kind", "monitor.name"):
        raise _fail(source, where, f"unknown field '{key}'{suggest(key, valid_keys(base_dict))}")
    try:
        apply_override(json.loads(json.dumps(base_dict)), key, value)
    except UsageError as exc:
        raise _fail(source, where, str(exc)) from None


SWEEP_DIR = Path(__file__).resolve().parent / "sweeps"


def shipped_sweeps() -> dict[str, str]:
    """Name -> description of the sweep specs shipped in ``linkedftc/sweeps/``."""
    out = {}
    for p in sorted(SWEEP_DIR.glob("*.toml")):
        out[p.stem] = str(tomllib.loads(p.read_text()).get("description", ""))
    return out


def load_sweep(path: str | Path, max_runs: int = MAX_RUNS, log=None) -> SweepSpec:
    """A sweep spec from a .toml path, or a shipped one by name (``paper-gains``)."""
    path = Path(path)
    if not path.is_file() and (SWEEP_DIR / f"{path}.toml").is_file() and path.suffix != ".toml":
        path = SWEEP_DIR / f"{path}.toml"
    if not path.is_file():
        raise UsageError(f"sweep spec {path}: no such file; shipped specs: {', '.join(shipped_sweeps())}")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"sweep spec {path}: not valid TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"sweep spec {path}: cannot read it ({exc})") from None
    return sweep_from_dict(raw, path.name, base_dir=path.parent, max_runs=max_runs, log=log)


def sweep_from_dict(raw: dict, source: str, base_dir: Path = Path("."), max_runs: int = MAX_RUNS,
                    log=None) -> SweepSpec:
    """Validate a TOML-shaped spec; ``log(line)``, if given, hears how long checking many points takes."""
    for k in raw:
        if k not in TOP_KEYS:
            raise _fail(source, "top level", f"unknown key '{k}'{suggest(k, TOP_KEYS)}")
    base_name = raw.get("base")
    if not isinstance(base_name, str):
        raise _fail(source, "base", 'missing or not a string; e.g. base = "paper"')
    candidate = base_dir / base_name
    base = load_scenario(candidate if base_name.endswith(".toml") and candidate.is_file() else base_name)
    base_dict = base.to_dict()
    tables = {k: raw.get(k, {}) for k in ("set", "grid", "random", "monte_carlo", "analysis")}
    for name, t in tables.items():
        if not isinstance(t, dict):
            raise _fail(source, f"[{name}]", "must be a table")
    fixed = dict(tables["set"])
    for k, v in fixed.items():
        _check_field(source, f'[set] "{k}"', k, v, base_dict)
    rnd = dict(tables["random"])
    n_random = rnd.pop("n", 0 if not rnd else None)
    random_seed = rnd.pop("seed", 0)
    if rnd and (not is_integer(n_random) or n_random < 1):
        raise _fail(source, "[random] n", f"{n_random!r}: give the number of random draws, e.g. n = 20")
    if not is_integer(random_seed):
        raise _fail(source, "[random] seed", f"{random_seed!r} must be a whole number")
    both = [k for k in rnd if k in tables["grid"]]
    if both:
        raise _fail(source, f'[random] "{both[0]}"', "is also a [grid] field; vary it in one place")
    mc = dict(tables["monte_carlo"])
    n_seeds = mc.get("seeds", 0)
    _check_size(source, {k: _count(source, k, v) for k, v in tables["grid"].items()}, int(n_random or 0) if rnd else 0,
                n_seeds if is_integer(n_seeds) and n_seeds > 0 else 0, max_runs)
    notices: list[str] = []
    grid = {k: _unique(source, k, _values(source, k, v), notices) for k, v in tables["grid"].items()}
    for k, vals in grid.items():
        for v in vals:
            _check_field(source, f'[grid] "{k}"', k, v, base_dict)
    ranges = {}
    for k, r in rnd.items():
        where = f'[random] "{k}"'
        shaped = isinstance(r, dict) and not set(r) - {"low", "high", "log"}
        if not shaped or not all(is_number(r.get(x)) for x in ("low", "high")):
            raise _fail(source, where, "give a range { low = 1.0, high = 2.0 } (optionally log = true)")
        lo, hi, log = float(r["low"]), float(r["high"]), bool(r.get("log", False))
        if not lo < hi or (log and lo <= 0):
            why = " (log needs low > 0)" if log else ""
            raise _fail(source, where, f"invalid range low = {lo}, high = {hi}{why}")
        for v in (lo, hi):
            _check_field(source, where, k, v, base_dict)
        ranges[k] = (lo, hi, log)
    unknown = set(mc) - {"seeds", "seed_start"}
    if unknown:
        raise _fail(source, "[monte_carlo]", f"unknown key '{sorted(unknown)[0]}'; keys: seeds, seed_start")
    n_seeds, start = mc.get("seeds", 0), mc.get("seed_start", 1)
    if not is_integer(n_seeds) or n_seeds < 0 or not is_integer(start) or start < 0:
        raise _fail(source, "[monte_carlo]", "seeds and seed_start must be whole numbers >= 0, e.g. seeds = 100")
    if n_seeds and ("noise.seed" in grid or "noise.seed" in ranges):
        raise _fail(source, "[monte_carlo]", "noise.seed is also varied in [grid]/[random]; vary it in one place")
    an = dict(tables["analysis"])
    unknown = set(an) - {"success_time", "heatmap", "curves"}
    if unknown:
        raise _fail(source, "[analysis]", f"unknown key '{sorted(unknown)[0]}'; keys: success_time, heatmap, curves")
    success_time = an.get("success_time", 5.0)
    if not is_number(success_time) or success_time <= 0:
        raise _fail(source, "[analysis] success_time", f"{success_time!r} must be > 0 (s), e.g. 5.0")
    varied = list(grid) + list(ranges)
    heatmap = an.get("heatmap")
    if heatmap is None and len(grid) >= 2:
        heatmap = {"x": list(grid)[0], "y": list(grid)[1], "metric": "max_abs_error"}
    if heatmap is not None:
        if not isinstance(heatmap, dict) or set(heatmap) != {"x", "y", "metric"}:
            raise _fail(source, "[analysis] heatmap",
                        'give { x = "gains.k1", y = "gains.k4", metric = "max_abs_error" }')
        for axis in ("x", "y"):
            if heatmap[axis] not in grid:
                raise _fail(source, f"[analysis] heatmap.{axis}", f"'{heatmap[axis]}' is not a [grid] field"
                                                                   f"{suggest(heatmap[axis], grid)}")
        if heatmap["metric"] not in RUN_METRICS:
            raise _fail(source, "[analysis] heatmap.metric",
                        f"unknown metric '{heatmap['metric']}'{suggest(heatmap['metric'], RUN_METRICS)}")
    curves = an.get("curves", ["max_abs_error", "identification_rate"])
    if not isinstance(curves, list) or any(c not in RUN_METRICS for c in curves):
        bad = next((c for c in curves if c not in RUN_METRICS), curves) if isinstance(curves, list) else curves
        raise _fail(source, "[analysis] curves", f"unknown metric {bad!r}; known: {', '.join(RUN_METRICS)}")
    spec = SweepSpec(source, base_name, base, str(raw.get("description", "")), fixed, grid, ranges,
                     int(n_random or 0), int(random_seed), tuple(range(start, start + n_seeds)),
                     float(success_time), heatmap, tuple(curves), raw, Path(base_dir).resolve())
    if not varied and not spec.seeds:
        raise _fail(source, "[grid]", "nothing varies: give a [grid], [random] or [monte_carlo] table")
    spec.notices.extend(notices)
    if spec.random and (dropped := spec.n_random - len(spec.draws())):
        spec.notices.append(f"sweep {source}: [random] drew {dropped} point(s) twice; each runs once")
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
    from .simulation import check_run_size

    points = spec.points()
    t0 = time.perf_counter()
    for i, point in enumerate(points):
        if i == ESTIMATE_AFTER and log is not None:
            eta = (time.perf_counter() - t0) / i * (len(points) - i)
            if eta > 5:
                log(f"sweep {spec.source}: checking {len(points):,} parameter points before the first run "
                    f"(about {eta:.0f} s more)")
        try:
            sc = spec.base.with_overrides({**spec.fixed, **point})
            check_run_size(sc)
            spec.point_scenarios.append(sc)
        except UsageError as exc:
            shown = ", ".join(f"{k} = {v!r}" for k, v in point.items())
            where = f"point {i} ({shown})" if point else "[set]"  # no grid/random: only [set] can be at fault
            raise UsageError(f"sweep {spec.source}: {where}: {exc}") from None
