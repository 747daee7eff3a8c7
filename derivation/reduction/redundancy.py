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
and each local minimum refined; rho < RANK_TOL is a singular configuration.  The admissible set is
also cut by the chain's kinematic singularity, where the heading rates stop being determined by
eta (``constraints.heading_rate_determinant`` D = 0): with every hinge on an axle D vanishes only
on the edge of the box, but a hinge offset moves part of it inside (N = 3, e2 != 0), where S, and
so Bbar, grows without bound and rho -> 0 as at the box's edge.  The grid and the searches keep to
the region around the straight chain where D keeps its sign, EDGE away from where it changes.  Bbar is evaluated
on the grid once, as the 2x2 minors of its column pairs, from which each pattern's rho and the
sign changes of its minors follow; the local searches evaluate one point with plain floats.  The
manifest records which method gave each entry; it never holds a complex or infinite value.
"""

from __future__ import annotations

import itertools
import math
import random
from dataclasses import dataclass

import numpy as np
import sympy as sp
from scipy.ndimage import label, maximum_filter
from scipy.optimize import minimize

from ..constraints.nonholonomic import constraint_matrix, heading_rate_determinant
from ..description.chain import ChainModel
from ..description.model import NOMINAL, theta1, theta2
from ..symbolic import phi
from .offset_redundancy import singular_configurations

RANK_TOL = 1e-8  # rho below this: rank < 2
EDGE = 0.1  # searches start at least this far (rad) inside the admissible box: at its edge rho -> 0
#         because the chain jackknifes there (S grows like 1 / cos(theta_i - theta_{i+1}))
ADMISSIBLE = math.pi / 2 - 1e-3  # sampled |theta_i - theta_{i+1}| <= ADMISSIBLE
GRID = {1: 4001, 2: 161, 3: 41}  # grid points per relative angle, by their number
MAX_POINTS = 12  # singular points listed per pattern
MAX_STARTS = 48  # local searches per pattern
STRUCTURAL_TRIES = 8  # draws of the offset rule's singular sets (their free angles) per pattern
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


def redundancy_table(Bbar: sp.Matrix, model: ChainModel = NOMINAL, A: sp.Matrix | None = None) -> list[PatternRank]:
    """The class of every failure pattern (``A``: the constraint matrix, for the chain's kinematic
    singular set; derived again when not given)."""
    patterns = all_patterns(len(model.wheels))
    if model.n_robots == 2 and model.on_axle:
        return [pattern_rank(Bbar, s) for s in patterns]
    return _numeric_table(Bbar, model, patterns, A)


# --- numeric characterisation -------------------------------------------------------------------
class _Sampled:
    """Bbar at the default parameters, evaluated once on the grid of relative angles (theta_N =
    0.3; Bbar does not depend on it) and kept as the 2x2 minor of every pair of its columns, so that
    a pattern's rho and the sign changes of its minors are a selection of columns, not a new
    evaluation; at one point of a local search, a plain-float function shares its common
    subexpressions (about 100x faster than NumPy on one point)."""

    def __init__(self, Bbar: sp.Matrix, model: ChainModel, A: sp.Matrix | None = None):
        defaults = {p.symbol: sp.sympify(p.default) for p in model.declarations}
        rel = model.relative(Bbar.xreplace(defaults))  # the same as .subs(defaults), 20x faster
        args = [*model.phi, model.theta[-1]]
        self.n = rel.shape[1]
        self._entries = [sp.lambdify(args, e, "numpy") for e in rel]
        self._point = sp.lambdify(args, list(rel), "math", cse=True)
        n_rel = model.n_robots - 1
        self.size = GRID.get(n_rel, 21)
        axis = np.linspace(-ADMISSIBLE, ADMISSIBLE, self.size)
        self.grid = np.array(list(itertools.product(axis, repeat=n_rel))) if n_rel else np.zeros((1, 0))
        self.pairs = list(itertools.combinations(range(self.n), 2))
        A = constraint_matrix(model) if A is None else A
        det = heading_rate_determinant(A, model).xreplace(defaults)
        self._det = sp.lambdify(model.phi, det, "numpy")
        self._det_point = sp.lambdify(model.phi, det, "math")  # one point of a search, plain floats
        self._det0 = float(det.xreplace(dict.fromkeys(model.phi, 0)))
        self.regular = self.regular_at(self.grid)
        if n_rel:  # the region around the straight chain (grid index of angle 0: the middle)
            parts, _ = label(self.regular.reshape((self.size,) * n_rel))
            middle = parts[(self.size // 2,) * n_rel]
            self.regular = (parts.ravel() == middle) & (middle > 0)
        step = 2 * ADMISSIBLE / (self.size - 1)
        reach = 2 * math.ceil(EDGE / step) + 1  # grid points within EDGE of the kinematic singular set
        self.cut = not bool(np.all(self.regular))
        self.far = ~maximum_filter(~self.regular.reshape((self.size,) * n_rel), size=reach, mode="nearest").ravel() \
            if n_rel and self.cut else self.regular
        with np.errstate(all="ignore"):  # beyond the kinematic singular set (not regular: never read)
            m = self.matrices(self.grid)
        x, y = m[:, 0, :], m[:, 1, :]
        self._xx, self._yy, self._xy = x * x, y * y, x * y
        self._minors = np.stack([x[:, i] * y[:, j] - x[:, j] * y[:, i] for i, j in self.pairs], axis=1)
        self._near = _near_sign_changes(self._minors, (self.size,) * n_rel) if n_rel else None

    def regular_at(self, angles: np.ndarray) -> np.ndarray:
        """Whether the chain's kinematics are regular at each row of relative angles: D keeps the
        sign it has on the straight chain (D is a few products of sines and cosines: no division)."""
        angles = np.atleast_2d(angles)
        if angles.shape[1] == 0:
            return np.ones(len(angles), dtype=bool)
        d = np.broadcast_to(np.asarray(self._det(*angles.T), dtype=float), (len(angles),))
        return d / self._det0 > 0

    def far_from_singular(self, x: np.ndarray) -> bool:
        """``x`` is regular, and so is every point EDGE away from it along each angle (inside the box)."""
        trials = [np.asarray(x, dtype=float)]
        for j in range(len(x)):
            for sign in (-1.0, 1.0):
                t = np.array(x, dtype=float)
                t[j] = min(max(t[j] + sign * EDGE, -ADMISSIBLE), ADMISSIBLE)
                trials.append(t)
        return bool(np.all(self.regular_at(np.array(trials))))

    def matrices(self, angles: np.ndarray) -> np.ndarray:
        """Bbar for each row of relative angles: (points, 2, 2N)."""
        angles = np.atleast_2d(angles)
        cols = [angles[:, j] for j in range(angles.shape[1])] + [np.full(len(angles), 0.3)]
        vals = [np.broadcast_to(np.asarray(f(*cols), dtype=float), (len(angles),)) for f in self._entries]
        return np.stack(vals, axis=1).reshape(len(angles), 2, self.n)

    def _pairs_of(self, cols: list[int]) -> list[int]:
        return [k for k, (i, j) in enumerate(self.pairs) if i in cols and j in cols]

    def grid_rho(self, cols: list[int]) -> np.ndarray:
        """rho of Bbar sigma (``cols``: the healthy wheels) at every grid point (NaN where not regular)."""
        det = np.sum(self._minors[:, self._pairs_of(cols)] ** 2, axis=1)
        a, c, b = (np.sum(v[:, cols], axis=1) for v in (self._xx, self._yy, self._xy))
        if not self.cut:
            return _rho_of(a, b, c, det)
        with np.errstate(all="ignore"):
            return np.where(self.regular, _rho_of(a, b, c, det), np.nan)

    def near_all(self, cols: list[int]) -> np.ndarray:
        """The grid points within one grid step of a sign change of every minor of Bbar sigma."""
        return np.all(self._near[self._pairs_of(cols)], axis=0)

    def rank_of(self, cols: list[int]):
        """rho of Bbar sigma at one point of relative angles, as a function of it."""
        n, pairs = self.n, [self.pairs[k] for k in self._pairs_of(cols)]

        def rho(angles) -> float:
            if self.cut and not self._det_point(*angles) / self._det0 > 0:
                return 1.0  # beyond the kinematic singular set: not admissible (rho <= 1 inside)
            v = self._point(*angles, 0.3)
            x, y = v[:n], v[n:]
            det = sum((x[i] * y[j] - x[j] * y[i]) ** 2 for i, j in pairs)
            a, c, b = sum(x[j] * x[j] for j in cols), sum(y[j] * y[j] for j in cols), sum(x[j] * y[j] for j in cols)
            return _rho_of(a, b, c, det)
        return rho


def _rho_of(a, b, c, det):
    """rho = sigma_2 / sigma_1 of a 2 x k matrix (floats or arrays) from its Gram matrix
    [[a, b], [b, c]] and det = a c - b^2 given as the sum of its squared 2x2 minors (Cauchy-Binet;
    a c - b^2 itself cancels near rank 1): sigma_1^2 = (a + c + sqrt((a - c)^2 + 4 b^2)) / 2,
    sigma_2^2 = det / sigma_1^2 (rho = 0 for a zero matrix)."""
    s1sq = (a + c + ((a - c) ** 2 + 4 * b * b) ** 0.5) / 2
    return det**0.5 / (s1sq + 1e-300)


def _near_sign_changes(minors: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """For each minor (a column of ``minors``), the grid points within one grid step of a sign change."""
    near = np.empty(minors.shape[::-1], dtype=bool)
    for k in range(minors.shape[1]):
        sign = np.sign(minors[:, k]).reshape(shape)
        change = sign == 0
        for ax in range(len(shape)):
            flip = np.diff(sign, axis=ax) != 0  # between grid points i and i + 1: mark both
            change |= np.pad(flip, [(0, 1) if a == ax else (0, 0) for a in range(len(shape))])
            change |= np.pad(flip, [(1, 0) if a == ax else (0, 0) for a in range(len(shape))])
        near[k] = maximum_filter(change, size=3, mode="nearest").ravel()
    return near


def _numeric_table(Bbar: sp.Matrix, model: ChainModel, patterns, A: sp.Matrix | None = None) -> list[PatternRank]:
    bbar = _Sampled(Bbar, model, A)
    mirror = _mirror_symmetric(bbar.matrices, model)
    out: dict[tuple[int, ...], PatternRank] = {}
    for sigma in patterns:
        image = _mirror(sigma)
        if mirror and image in out:  # the mirror image of a pattern done: its singular set, reflected
            out[sigma] = _reflected(out[image], sigma, model)
        else:
            out[sigma] = _numeric_rank(model, sigma, bbar)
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


def _starts(near_all: np.ndarray, rho: np.ndarray, grid: np.ndarray, far: np.ndarray) -> np.ndarray:
    """Where the local searches start: grid points inside the EDGE margin (of the box and of the
    kinematic singular set, ``far``) that lie within one grid step of a sign change of every 2x2
    minor (rank < 2 needs all of them to vanish), the lowest rho first."""
    inner = np.all(np.abs(grid) <= ADMISSIBLE - EDGE, axis=1) & far
    order = np.argsort(np.where(far, rho, np.inf), kind="stable")
    return order[(near_all & inner)[order]]


def _numeric_rank(model, sigma, bbar: _Sampled) -> PatternRank:
    kw = {"wheels": model.wheels, "method": "numeric (default parameters)"}
    grid = bbar.grid
    cols = [j for j, s in enumerate(sigma) if s]
    if len(cols) < 2:
        return PatternRank(tuple(sigma), len(cols) and 1, "never", "everywhere", **kw)
    rho = bbar.grid_rho(cols)
    if np.max(rho[bbar.regular]) < RANK_TOL:
        return PatternRank(tuple(sigma), 1, "never", "everywhere", **kw)
    if grid.shape[1] == 0:
        return PatternRank(tuple(sigma), 2, "always", "", **kw)
    rank_of = bbar.rank_of(cols)
    step = 2 * ADMISSIBLE / (bbar.size - 1)
    points: list[tuple[float, ...]] = []
    for i in _starts(bbar.near_all(cols), rho, grid, bbar.far)[:MAX_STARTS]:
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
        if bbar.cut and not bbar.far_from_singular(res.x):  # rho -> 0 where the kinematics break, too
            continue
        point = _free_angles(res.x, rank_of, bbar)
        if all(not _same(point, p) for p in points):
            points.append(point)
    if not points and not model.on_axle:
        points = _structural_points(model, tuple(sigma), rank_of, bbar)
    if not points:
        return PatternRank(tuple(sigma), 2, "always", "", **kw)
    return _generic(tuple(sigma), sorted(points, key=_order), model, kw["method"], total=len(points))


def _structural_points(model: ChainModel, sigma: tuple[int, ...], rank_of, bbar: _Sampled) -> list[tuple[float, ...]]:
    """Points of the offset rule's singular sets (offset_redundancy.py), at the default parameters, inside the
    admissible box where Bbar sigma loses rank.  The grid's local searches miss a set that is an isolated point
    (three wheels' conditions meeting in one) within EDGE of the kinematic singular set, where they do not look:
    offset-chain-3's 101001 at phi = (-1.3527, 0.9579), D/D(0) = 0.054; the rule builds it exactly."""
    par = {d.name: float(d.default) for d in model.declarations}
    rng = random.Random(7)
    out: list[tuple[float, ...]] = []
    for _ in range(STRUCTURAL_TRIES):
        for _, angles in singular_configurations(model, sigma, par, rng):
            if np.max(np.abs(angles)) > ADMISSIBLE - EDGE or rank_of(angles) >= RANK_TOL:
                continue
            # Built, not searched: rho is 0 to rounding there, so the kinematics need only be regular at the point
            # (the local searches keep EDGE from the kinematic singular set, where rho -> 0 anyway).
            if not bbar.regular_at(angles)[0]:
                continue
            point = _free_angles(angles, rank_of, bbar)
            if all(not _same(point, p) for p in out):
                out.append(point)
    return out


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


def _free_angles(x: np.ndarray, rank_of, bbar: _Sampled) -> tuple[float, ...]:
    """The singular point ``x``, with NaN for each relative angle along which it stays singular
    (a line of the singular set parallel to that axis, as far as the chain's kinematics are
    regular: "any theta_i - theta_{i+1}")."""
    out = [float(v) for v in x]
    for j in range(len(x)):
        trial = np.array(x, dtype=float)
        free = True
        for v in np.linspace(-ADMISSIBLE + EDGE, ADMISSIBLE - EDGE, 9):
            trial[j] = v
            if bbar.cut and not bbar.far_from_singular(trial):
                continue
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
