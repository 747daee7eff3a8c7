"""Actuation redundancy (21): rank(Bbar sigma) for all 2^(2N) failure patterns (Remark 1).

A pattern sigma = diag(s_1r, s_1l, ..., s_Nr, s_Nl) (eqs. 19-20) is

* ``always`` compensable when rank(Bbar sigma) = 2 on the whole admissible set
  |theta_i - theta_{i+1}| < pi/2;
* ``generic`` when rank 2 holds except on a singular set;
* ``never`` when rank(Bbar sigma) < 2 identically.

For the paper's chain (two robots, on-axle hinge) the singular set is solved in closed form,
as values of tan(theta1 - theta2) in the parameters.  For every other chain it is
characterised numerically at the default parameters: the rank measure
rho = sigma_2 / sigma_1 of Bbar sigma is sampled on a grid of the admissible relative angles
and each local minimum refined; rho < RANK_TOL is a singular configuration.  The manifest
records which method gave each entry; it never holds a complex or infinite value.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import sympy as sp
from scipy.ndimage import maximum_filter
from scipy.optimize import minimize

from .chain import ChainModel
from .model import NOMINAL, theta1, theta2
from .symbolic import phi

RANK_TOL = 1e-8  # rho below this: rank < 2
EDGE = 0.1  # searches start at least this far (rad) inside the admissible box: at its edge rho -> 0
#         because the chain jackknifes there (S grows like 1 / cos(theta_i - theta_{i+1}))
ADMISSIBLE = math.pi / 2 - 1e-3  # sampled |theta_i - theta_{i+1}| <= ADMISSIBLE
GRID = {1: 4001, 2: 161, 3: 41}  # grid points per relative angle, by their number
MAX_POINTS = 12  # singular points listed per pattern
MAX_STARTS = 48  # local searches per pattern
PULL = 1e-6  # weight of |x - x0|^2 in a local search


@dataclass(frozen=True)
class PatternRank:
    sigma: tuple[int, ...]
    generic_rank: int
    compensable: str  # "always" | "generic" | "never"
    singular_set: str  # where the rank drops ("" if nowhere)
    wheels: tuple[str, ...] = ("1r", "1l", "2r", "2l")
    method: str = "closed form"  # or "numeric (default parameters)"
    singular_points: tuple[tuple[float, ...], ...] = ()
    total_points: int = 0  # singular points found (singular_points lists at most MAX_POINTS)

    @property
    def failed(self) -> tuple[str, ...]:
        return tuple(n for n, s in zip(self.wheels, self.sigma, strict=True) if s == 0)


def all_patterns(n_wheels: int = 4) -> list[tuple[int, ...]]:
    """The 2^n_wheels failure patterns, fault-free first."""
    return sorted(itertools.product((1, 0), repeat=n_wheels), key=lambda s: (-sum(s), [-v for v in s]))


def pattern_rank(Bbar: sp.Matrix, sigma) -> PatternRank:
    """Closed form for the paper's chain (theta1, theta2)."""
    n = len(sigma)
    Bs = (Bbar * sp.diag(*sigma)).subs(theta1, phi + theta2)
    cols = [j for j in range(n) if sigma[j]]
    minors = [sp.simplify(sp.Matrix.hstack(Bs[:, i], Bs[:, j]).det()) for i, j in itertools.combinations(cols, 2)]
    minors = [m for m in minors if m != 0]
    if not minors:
        rank = Bs.rank(simplify=True)
        return PatternRank(tuple(sigma), rank, "never", "everywhere")
    # Rank drops where every nonzero minor vanishes; sp.solve gives the roots in phi as
    # atan(...) of positive parameters, all inside the admissible |phi| < pi/2.
    common = None
    for m in minors:
        roots = sp.solve(sp.numer(sp.together(m)), phi)
        common = roots if common is None else [r for r in common if any(sp.simplify(r - o) == 0 for o in roots)]
    if not common:
        return PatternRank(tuple(sigma), 2, "always", "")
    where = " or ".join(f"tan(theta1 - theta2) = {sp.simplify(sp.tan(r))}" for r in common)
    return PatternRank(tuple(sigma), 2, "generic", where)


def redundancy_table(Bbar: sp.Matrix, model: ChainModel = NOMINAL) -> list[PatternRank]:
    patterns = all_patterns(len(model.wheels))
    if model.n_robots == 2 and model.on_axle:
        return [pattern_rank(Bbar, s) for s in patterns]
    return _numeric_table(Bbar, model, patterns)


# --- numeric characterisation -------------------------------------------------------------------
def _numeric_table(Bbar: sp.Matrix, model: ChainModel, patterns) -> list[PatternRank]:
    n_rel = model.n_robots - 1
    defaults = {p.symbol: p.default for p in model.declarations}
    rel = model.relative(Bbar).subs(defaults)
    args = [*model.phi, model.theta[-1]]
    entries = [sp.lambdify(args, e, "numpy") for e in rel]

    def matrices(angles: np.ndarray) -> np.ndarray:
        """Bbar at the default parameters for each row of relative angles: (points, 2, 2N)."""
        angles = np.atleast_2d(angles)
        cols = [angles[:, j] for j in range(n_rel)] + [np.full(len(angles), 0.3)]
        vals = [np.broadcast_to(np.asarray(f(*cols), dtype=float), (len(angles),)) for f in entries]
        return np.stack(vals, axis=1).reshape(len(angles), *rel.shape)

    size = GRID.get(n_rel, 21)
    axis = np.linspace(-ADMISSIBLE, ADMISSIBLE, size)
    grid = np.array(list(itertools.product(axis, repeat=n_rel))) if n_rel else np.zeros((1, 0))
    mats = matrices(grid)
    mirror = _mirror_symmetric(matrices, model)
    out: dict[tuple[int, ...], PatternRank] = {}
    for sigma in patterns:
        image = _mirror(sigma)
        if mirror and image in out:  # the mirror image of a pattern done: its singular set, reflected
            out[sigma] = _reflected(out[image], sigma, model)
        else:
            out[sigma] = _numeric_rank(model, sigma, grid, size, mats, matrices)
    return [out[s] for s in patterns]


def _mirror(sigma: tuple[int, ...]) -> tuple[int, ...]:
    """The pattern seen in a mirror: each robot's right and left wheels exchanged."""
    return tuple(v for i in range(0, len(sigma), 2) for v in (sigma[i + 1], sigma[i]))


def _mirror_symmetric(matrices, model: ChainModel) -> bool:
    """Whether reflecting the plane maps Bbar(phi) to diag(1, -1) Bbar(-phi) with each robot's wheels
    exchanged (it does for every chain built from ``Robot`` and ``Link``; checked, not assumed):
    then a pattern's mirror image has the reflected singular set, phi -> -phi."""
    n_rel = model.n_robots - 1
    angles = np.random.default_rng(1).uniform(-1.2, 1.2, (16, n_rel))
    perm = list(_mirror(tuple(range(len(model.wheels)))))
    a, b = matrices(angles), matrices(-angles)[:, :, perm] * np.array([1.0, -1.0])[None, :, None]
    return bool(np.allclose(a, b, rtol=1e-12, atol=1e-12))


def _reflected(rank: PatternRank, sigma: tuple[int, ...], model: ChainModel) -> PatternRank:
    points = tuple(tuple(-v for v in p) for p in rank.singular_points)  # NaN stays NaN
    if rank.compensable != "generic":
        return PatternRank(sigma, rank.generic_rank, rank.compensable, rank.singular_set, model.wheels, rank.method)
    return _generic(sigma, sorted(points, key=_order), model, rank.method, total=rank.total_points)


def _rho(m: np.ndarray) -> np.ndarray:
    s = np.linalg.svd(m, compute_uv=False)
    return s[..., -1] / np.maximum(s[..., 0], 1e-300)


def _starts(minors: np.ndarray, rho: np.ndarray, grid: np.ndarray, size: int) -> list[int]:
    """Where the local searches start: grid points inside the EDGE margin that lie within one
    grid step of a sign change of every 2x2 minor (rank < 2 needs all of them to vanish), the
    lowest rho first."""
    shape = (size,) * grid.shape[1]
    near_all = np.ones(shape, dtype=bool)
    for k in range(minors.shape[1]):
        sign = np.sign(minors[:, k]).reshape(shape)
        change = sign == 0
        for ax in range(len(shape)):
            flip = np.diff(sign, axis=ax) != 0  # between grid points i and i + 1: mark both
            change |= np.pad(flip, [(0, 1) if a == ax else (0, 0) for a in range(len(shape))])
            change |= np.pad(flip, [(1, 0) if a == ax else (0, 0) for a in range(len(shape))])
        near_all &= maximum_filter(change, size=3, mode="nearest")
    inner = np.all(np.abs(grid) <= ADMISSIBLE - EDGE, axis=1)
    return [i for i in np.argsort(rho) if near_all.ravel()[i] and inner[i]]


def _minors(m: np.ndarray) -> np.ndarray:
    """Every 2x2 minor of each (2, k) matrix, each over its columns' norms: (points, k(k-1)/2)."""
    out = []
    for i, j in itertools.combinations(range(m.shape[2]), 2):
        det = m[:, 0, i] * m[:, 1, j] - m[:, 0, j] * m[:, 1, i]
        out.append(det / np.maximum(np.linalg.norm(m[:, :, i], axis=1) * np.linalg.norm(m[:, :, j], axis=1), 1e-300))
    return np.stack(out, axis=1)


def _numeric_rank(model, sigma, grid, size, mats, matrices) -> PatternRank:
    kw = {"wheels": model.wheels, "method": "numeric (default parameters)"}
    cols = [j for j, s in enumerate(sigma) if s]
    if len(cols) < 2:
        return PatternRank(tuple(sigma), len(cols) and 1, "never", "everywhere", **kw)
    rho = _rho(mats[:, :, cols])
    if np.max(rho) < RANK_TOL:
        return PatternRank(tuple(sigma), 1, "never", "everywhere", **kw)
    if grid.shape[1] == 0:
        return PatternRank(tuple(sigma), 2, "always", "", **kw)
    rank_of = lambda a: _rho(matrices(a)[:, :, cols])[0]  # noqa: E731
    step = 2 * ADMISSIBLE / (size - 1)
    points: list[tuple[float, ...]] = []
    for i in _starts(_minors(mats[:, :, cols]), rho, grid, size)[:MAX_STARTS]:
        if any(_near(grid[i], p, 2 * step) for p in points):  # already on a found point or line
            continue
        # The nearest singular point: rho plus a small pull to the start, so that the search
        # does not slide along a singular line towards the edge (where rho -> 0 anyway).
        x0 = grid[i]
        res = minimize(lambda a, x0=x0: rank_of(a) + PULL * float(np.sum((a - x0) ** 2)), x0, method="Nelder-Mead",
                       bounds=[(-ADMISSIBLE, ADMISSIBLE)] * grid.shape[1],
                       options={"xatol": 1e-12, "fatol": 1e-16, "maxiter": 4000})
        if rank_of(res.x) >= RANK_TOL or np.max(np.abs(res.x)) > ADMISSIBLE - 1e-4:  # not singular, or at the edge
            continue
        point = _free_angles(res.x, rank_of)
        if all(not _same(point, p) for p in points):
            points.append(point)
    if not points:
        return PatternRank(tuple(sigma), 2, "always", "", **kw)
    return _generic(tuple(sigma), sorted(points, key=_order), model, kw["method"], total=len(points))


def _order(p: tuple[float, ...]) -> list[float]:
    return [0.0 if math.isnan(v) else v for v in p]


def _generic(sigma, points, model: ChainModel, method: str, total: int) -> PatternRank:
    """A 'generic' row listing (at most MAX_POINTS of) its ``total`` singular points."""
    points = list(points)[:MAX_POINTS]
    names = [f"{a} - {b}" for a, b in zip(model.theta[:-1], model.theta[1:], strict=True)]
    shown = [", ".join(f"tan({n}) = {math.tan(v):.6g}" if not math.isnan(v) else f"any {n}"
                       for n, v in zip(names, p, strict=True)) for p in points]
    more = f" (and {total - MAX_POINTS} more sampled points)" if total > MAX_POINTS else ""
    where = " or ".join(f"[{s}]" if len(names) > 1 else s for s in shown) + more
    return PatternRank(tuple(sigma), 2, "generic", where, model.wheels, method, tuple(points), total)


def _free_angles(x: np.ndarray, rank_of) -> tuple[float, ...]:
    """The singular point ``x``, with NaN for each relative angle along which it stays singular
    (a line of the singular set parallel to that axis: "any theta_i - theta_{i+1}")."""
    out = [float(v) for v in x]
    for j in range(len(x)):
        trial = np.array(x, dtype=float)
        free = True
        for v in np.linspace(-ADMISSIBLE + EDGE, ADMISSIBLE - EDGE, 9):
            trial[j] = v
            if rank_of(trial) >= 100 * RANK_TOL:
                free = False
                break
        if free:
            out[j] = math.nan
    return tuple(out)


def _same(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return all((math.isnan(u) and math.isnan(v)) or (not math.isnan(u) and not math.isnan(v) and abs(u - v) < 1e-5)
               for u, v in zip(a, b, strict=True))


def _near(x: np.ndarray, p: tuple[float, ...], tol: float) -> bool:
    """``x`` within ``tol`` of ``p`` in every angle ``p`` fixes (NaN: any value)."""
    return all(math.isnan(v) or abs(u - v) < tol for u, v in zip(x, p, strict=True))
