"""Model-independent checks of any chain's derivation (``linkedftc verify --model NAME``).

Each check is one :class:`~linkedftc.derivation.checks.records.Record` whose detail gives the measured number:

* M(q) and M1bar(q) symmetric positive definite at random admissible points (15)-(18);
* S^T A^T = 0 (14), rank A = N, rank S = 2 (two degrees of freedom);
* the energy balance of the unforced reduced dynamics (:mod:`linkedftc.derivation.checks.chain.energy`);
* a second route through Kane's method (:mod:`linkedftc.derivation.checks.chain.kane`);
* the generated CasADi functions against the SymPy expressions (:mod:`linkedftc.derivation.checks.chain.emitted`);
* the redundancy table (21) against numerical ranks of Bbar sigma.

Random points: N_POINTS admissible configurations (every |theta_i - theta_{i+1}| < 1.4 rad)
with parameters drawn around their defaults inside their bounds (:mod:`linkedftc.derivation.checks.chain.points`).
"""

from __future__ import annotations

import textwrap
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import numpy as np
import sympy as sp

from ...constraints.nonholonomic import heading_rate_determinant
from ...derive import Derived
from ...reduction.redundancy import RANK_TOL
from ...symbolic import is_zero
from ..paper.verify import summary_line
from ..records import STATUSES, Record  # noqa: F401 - STATUSES for callers
from .emitted import casadi_records
from .energy import DT, N_TRAJECTORIES, STOP_ANGLE, energy_balance
from .energy import TOL as ENERGY_TOL
from .kane import kane_accelerations
from .points import ANGLE, SEED, Numeric, Regularity, Sample, configurations_at, default_parameters, rel_err, sample

N_POINTS = 64
KANE_RTOL = 1e-9  # ||Kane - M1bar^-1 rhs|| <= KANE_RTOL * max(norms, 1)
ZERO_TOL = 1e-12  # |S^T A^T| / (|S| |A|), asymmetry of M / |M|
SYMBOLIC_MAX_ROBOTS = 2  # S^T A^T = 0 also symbolically up to this many robots


def _ok(good: bool) -> str:
    return "verified" if good else "failed"


def _spd(rid: str, what: str, dv: Derived, key: str, pts: Sample) -> Record:
    model = dv.model
    mats = Numeric(dv[key], [model.q, model.parameters])(pts["q"], pts["p"])
    scale = np.max(np.abs(mats), axis=(1, 2))
    asym = float(np.max(np.max(np.abs(mats - mats.transpose(0, 2, 1)), axis=(1, 2)) / scale))
    eig = np.linalg.eigvalsh(0.5 * (mats + mats.transpose(0, 2, 1)))
    ratio = float(np.min(eig[:, 0] / eig[:, -1]))
    symbolic = " (symmetric symbolically)" if (dv[key] - dv[key].T).is_zero_matrix else ""
    return Record(rid, what, _ok(asym <= ZERO_TOL and ratio > ZERO_TOL),
                  f"asymmetry max |{key} - {key}^T| / max |{key}| = {asym:.1e}{symbolic}; smallest "
                  f"eigenvalue / largest = {ratio:.2e} > 0 at {pts.n} random admissible points")


def _constraints(dv: Derived, pts: Sample) -> Iterator[Record]:
    model = dv.model
    g = [model.q, model.parameters]
    A = Numeric(dv["A"], g)(pts["q"], pts["p"])
    S = Numeric(dv["S"], g)(pts["q"], pts["p"])
    prod = np.einsum("nji,nkj->nik", S, A)  # S^T A^T
    err = float(np.max(np.linalg.norm(prod, axis=(1, 2))
                       / (np.linalg.norm(S, axis=(1, 2)) * np.linalg.norm(A, axis=(1, 2)))))
    how = "not attempted symbolically (N > 2; numeric only)"
    if model.n_robots <= SYMBOLIC_MAX_ROBOTS:
        how = ("symbolically zero (is_zero)" if is_zero(dv["S"].T * dv["A"].T, model)
               else "symbolic simplification inconclusive")
    yield Record("StAt", "(14) S(q)^T A(q)^T = 0", _ok(err <= ZERO_TOL),
                 f"max |S^T A^T| / (|S| |A|) = {err:.1e} at {pts.n} random points; {how}")
    for rid, name, mats, rank, why in (("rank-A", "A(q)", A, model.n_robots, "N independent no-slip constraints"),
                                       ("rank-S", "S(q)", S, 2, "two degrees of freedom")):
        sv = np.linalg.svd(mats, compute_uv=False)
        full = sv.shape[1] == rank
        ratio = float(np.min(sv[:, rank - 1] / sv[:, 0]))
        yield Record(rid, f"rank {name} = {rank} ({why})",
                     _ok(full and ratio > RANK_TOL),
                     f"{name} is {mats.shape[1]}x{mats.shape[2]}; smallest sigma_{rank} / sigma_1 = {ratio:.2e} "
                     f"at {pts.n} random admissible points")


def _energy(dv: Derived, rng: np.random.Generator) -> Record:
    b = energy_balance(dv, rng)
    friction = any(c != 0 for c in dv.model.friction_coefficients())
    what = ("unforced motion: T(t) + dissipated energy = T(0)" if friction
            else "unforced motion conserves the kinetic energy T = 1/2 eta^T M1bar eta")
    lo, hi = b.dissipated
    good = b.drift <= ENERGY_TOL and (lo > 1e-3 if friction else hi == 0)
    extra = f"; the wheels' friction dissipated {lo:.0%} to {hi:.0%} of T(0)" if friction else ""
    stopped = (f"; {b.stopped} stopped early, where some |theta_i - theta_i+1| > {STOP_ANGLE} rad"
               if b.stopped else "")
    return Record("energy", what, _ok(good),
                  f"max relative drift of T + D {b.drift:.1e} (tolerance {ENERGY_TOL:g}) over {b.steps} RK4 "
                  f"steps of {DT} s of the reduced dynamics, tau = 0, from {N_TRAJECTORIES} random states"
                  f"{extra}{stopped}")


def _kane(dv: Derived, pts: Sample) -> Record:
    model = dv.model
    g = [model.q, model.eta, model.tau, model.parameters]
    args = [pts[k] for k in ("q", "eta", "tau", "p")]
    lagrange = np.linalg.solve(Numeric(dv["M1bar"], g)(*args), Numeric(dv["rhs"], g)(*args))[..., 0]
    kane = kane_accelerations(model)(*args)
    err = rel_err(kane, lagrange, floor=1.0)
    return Record("kane", "Kane's method (second route): eta_dot = M1bar^-1 rhs (17), (50)",
                  _ok(err <= KANE_RTOL),
                  f"max rel. error {err:.1e} (tolerance {KANE_RTOL:g}) at {pts.n} random states, torques "
                  "and parameters; Kane's equations rebuilt from the description, evaluated numerically")


def _rho(mats: np.ndarray) -> np.ndarray:
    """sigma_2 / sigma_1 of each 2 x k matrix (0 when it is zero)."""
    sv = np.linalg.svd(mats, compute_uv=False)
    return sv[:, 1] / np.maximum(sv[:, 0], 1e-300) if sv.shape[1] > 1 else np.zeros(len(mats))


def _listed_points(row, model, p: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
    """Relative angles (N - 1, k) on a 'generic' row's singular set, at parameters p (one
    column): its listed points, each angle it leaves free (NaN: any value) drawn 4 times."""
    if row.singular_points:
        listed = np.array(row.singular_points, float)
        listed = np.repeat(listed, np.where(np.isnan(listed).any(axis=1), 4, 1), axis=0)
        free = np.isnan(listed)
        listed[free] = rng.uniform(-ANGLE, ANGLE, int(free.sum()))
        return listed.T
    if model.n_robots != 2 or not row.singular_set:
        return None
    names = {s.name: s for s in model.parameters}
    values = dict(zip(model.parameters, p[:, 0], strict=True))
    tans = [float(sp.sympify(part.split("=", 1)[1], locals=names).subs(values))
            for part in row.singular_set.split(" or ")]
    return np.arctan(np.array([tans]))


def _redundancy(dv: Derived, pts: Sample) -> Record:
    """Each row's class against sigma_2 / sigma_1 of Bbar sigma: at the default parameters for
    the numeric rows, at random parameters for the closed-form ones; the listed singular points
    of 'generic' rows must be singular."""
    model = dv.model
    fB = Numeric(dv["Bbar"], [model.q, model.parameters])
    at = {"random": fB(pts["q"], pts["p"]), "default": fB(pts["q"], default_parameters(model, pts.n))}
    rng = np.random.default_rng(SEED)
    bad, counts, worst = [], dict.fromkeys(("always", "generic", "never"), 0), {"always": 1.0, "never": 0.0}
    for row in dv.redundancy:
        cols = [j for j, s in enumerate(row.sigma) if s]
        closed = row.method == "closed form"
        p = pts["p"][:, :1] if closed else default_parameters(model, 1)
        rho = _rho(at["random" if closed else "default"][:, :, cols])
        counts[row.compensable] = counts.get(row.compensable, 0) + 1
        label = "".join(map(str, row.sigma))
        if row.compensable == "never":
            worst["never"] = max(worst["never"], float(np.max(rho)))
            good = bool(np.all(rho < RANK_TOL)) and row.generic_rank < 2
        else:
            worst["always"] = min(worst["always"], float(np.min(rho)))
            good = bool(np.all(rho > RANK_TOL)) and row.generic_rank == 2
            if row.compensable == "generic":
                phis = _listed_points(row, model, p, rng)
                if phis is None:
                    good = False
                else:
                    rho_s = _rho(fB(configurations_at(model, phis), np.repeat(p, phis.shape[1], axis=1))[:, :, cols])
                    good &= bool(np.all(rho_s < 10 * RANK_TOL))
            elif row.compensable != "always":
                good = False
        if not good:
            bad.append(f"{label} ({row.compensable})")
    text = (f"{counts['always']} always, {counts['generic']} generic, {counts['never']} never of "
            f"{len(dv.redundancy)} patterns; at {pts.n} random admissible points sigma_2/sigma_1 of Bbar sigma "
            f">= {worst['always']:.1e} for always/generic rows, <= {worst['never']:.1e} for never rows "
            f"(threshold {RANK_TOL:g}); every listed singular point of a generic row is singular "
            f"(sigma_2/sigma_1 < {10 * RANK_TOL:g}; an angle it leaves free drawn at random)")
    return Record("redundancy", f"(21) redundancy table of all {len(dv.redundancy)} failure patterns",
                  _ok(not bad), text if not bad else f"inconsistent rows: {', '.join(bad)}. {text}")


@dataclass(frozen=True)
class Context:
    """What every check shares: the random points, a generator, the generated folder."""

    pts: Sample
    rng: np.random.Generator
    root: object = None  # the generated root (None: where the runtime reads it)


def _records(got) -> list[Record]:
    return [got] if isinstance(got, Record) else list(got)


#: The checks, in order: name -> f(derived, context) -> a Record or an iterable of them.
CHECKS: dict[str, Callable[[Derived, Context], Record | Iterable[Record]]] = {
    "M symmetric positive definite": lambda dv, c: _spd(
        "M-spd", "(15)-(16) M(q) symmetric positive definite", dv, "M", c.pts),
    "M1bar symmetric positive definite": lambda dv, c: _spd(
        "M1bar-spd", "(18) M1bar(q) = S^T M S symmetric positive definite", dv, "M1bar", c.pts),
    "constraints": lambda dv, c: _constraints(dv, c.pts),
    "energy balance": lambda dv, c: _energy(dv, c.rng),
    "Kane's method": lambda dv, c: _kane(dv, c.pts),
    "CasADi = SymPy": lambda dv, c: casadi_records(dv, c.pts, c.root),
    "redundancy": lambda dv, c: _redundancy(dv, c.pts),
}


def run_model_checks(dv: Derived, root=None, log: Callable[[str], None] | None = None,
                     checks: Iterable[str] | None = None) -> list[Record]:
    """The model-independent checks of ``dv`` (all of :data:`CHECKS`, or those named), in
    order; ``root``: the folder of the generated functions; ``log`` gets each one's time."""
    names = list(CHECKS) if checks is None else [n for n in CHECKS if n in set(checks)]
    regular = Regularity(heading_rate_determinant(dv["A"], dv.model), dv.model) if not dv.model.on_axle else None
    ctx = Context(sample(dv.model, N_POINTS, np.random.default_rng(SEED), regular), np.random.default_rng(SEED + 1),
                  root)
    out: list[Record] = []
    for name in names:
        t0 = time.perf_counter()
        out += _records(CHECKS[name](dv, ctx))
        if log:
            log(f"  {dv.model.name}: {name:<34} {time.perf_counter() - t0:6.2f} s")
    return out


def format_table(records: list[Record], title: str = "") -> str:
    """An aligned table (id, status, what is checked; the measured detail wrapped below) and
    the summary line of the paper check."""
    wid = max((len(r.id) for r in records), default=2)
    lines = [title] if title else []
    lines += [f"{'id':<{wid}}  {'status':<8}  check", "-" * (wid + 60)]
    for r in records:
        lines.append(f"{r.id:<{wid}}  {r.status:<8}  {r.equation}")
        lines += textwrap.wrap(r.detail, 108, initial_indent=" " * (wid + 12), subsequent_indent=" " * (wid + 12))
    lines.append("-" * (wid + 60))
    lines.append(summary_line(records))
    return "\n".join(lines)
