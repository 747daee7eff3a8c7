"""Random admissible points and fast numerical evaluation for the model-independent checks.

A point is a configuration q with every relative angle |theta_i - theta_{i+1}| < ANGLE
(inside the admissible set |theta_i - theta_{i+1}| < pi/2), velocities eta, qdot, torques
tau, reference signals and gains, and parameters drawn around their defaults and inside
their bounds (:func:`random_parameters`).  Expressions are evaluated with ``lambdify``
(common subexpressions shared, no simplification), vectorised over all points at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ...description.chain import ChainModel
from ...description.parameters import Parameter

SEED = 20170627
ANGLE = 1.4  # largest sampled |theta_i - theta_{i+1}| (rad); pi/2 is singular
SPREAD = (0.5, 1.5)  # a parameter is drawn as default * U(SPREAD)
ZERO_DEFAULT = (0.02, 0.2)  # ... or from U(ZERO_DEFAULT) when its default is 0 (+-, if 'real')


def random_parameter(p: Parameter, rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` values of ``p`` around its default, inside its bound."""
    if p.default:
        return p.default * rng.uniform(*SPREAD, n)
    v = rng.uniform(*ZERO_DEFAULT, n)
    return v * rng.choice((-1.0, 1.0), n) if p.bound == "real" else v


def random_parameters(model: ChainModel, rng: np.random.Generator, n: int) -> np.ndarray:
    """Parameter values, shape (len(p), n), in the order of the model's p."""
    return np.array([random_parameter(p, rng, n) for p in model.declarations]).reshape(-1, n)


def default_parameters(model: ChainModel, n: int) -> np.ndarray:
    return np.repeat(np.array([[p.default] for p in model.declarations], dtype=float), n, axis=1)


def random_configurations(model: ChainModel, rng: np.random.Generator, n: int,
                          angle: float = ANGLE) -> np.ndarray:
    """q = [x, y, theta_N, ..., theta_1], shape (N + 2, n), each |theta_i - theta_{i+1}| < angle."""
    N = model.n_robots
    q = np.empty((N + 2, n))
    q[:2] = rng.normal(0.0, 2.0, (2, n))
    q[2] = rng.uniform(-np.pi, np.pi, n)  # theta_N
    for k in range(3, N + 2):  # theta_{N-1}, ..., theta_1
        q[k] = q[k - 1] + rng.uniform(-angle, angle, n)
    return q


def relative_angles(model: ChainModel, q: np.ndarray) -> np.ndarray:
    """phi_i = theta_i - theta_{i+1}, i = 1..N-1, shape (N - 1, n) (q holds theta_N first)."""
    return (q[3:] - q[2:-1])[::-1]


def configurations_at(model: ChainModel, phis: np.ndarray, theta_N: float = 0.3) -> np.ndarray:
    """q (x = y = 0) with the relative angles ``phis`` (shape (N - 1, n), phi_1 first)."""
    phis = np.asarray(phis, float).reshape(model.n_robots - 1, -1)
    q = np.zeros((model.n_robots + 2, phis.shape[1]))
    q[2] = theta_N
    for k, phi in zip(range(3, model.n_robots + 2), phis[::-1], strict=True):  # theta_{N-1} .. theta_1
        q[k] = q[k - 1] + phi
    return q


@dataclass
class Sample:
    """Values of every input group of the emitted functions at ``n`` random points."""

    n: int
    values: dict[str, np.ndarray]  # group name (q, qdot, eta, tau, ref, k, p) -> (size, n)

    def __getitem__(self, group: str) -> np.ndarray:
        return self.values[group]


def sample(model: ChainModel, n: int, rng: np.random.Generator, regular: Regularity | None = None) -> Sample:
    """Random points for every input group (see emit.input_symbols); with ``regular``, the
    configurations where the chain's kinematics are singular for the drawn parameters (a hinge
    offset puts some inside |theta_i - theta_{i+1}| < ANGLE) are drawn again."""
    q = random_configurations(model, rng, n)
    thN = q[2]
    ref = np.vstack([q[0] + rng.normal(0, 0.5, n), q[1] + rng.normal(0, 0.5, n),
                     thN + rng.uniform(-1.2, 1.2, n), rng.uniform(0.3, 2.0, n), rng.normal(0, 0.5, (5, n))])
    values = {
        "q": q, "qdot": rng.normal(0.0, 1.0, (len(model.q), n)), "eta": rng.normal(0.0, 1.0, (2, n)),
        "tau": rng.normal(0.0, 5.0, (len(model.wheels), n)), "ref": ref, "k": rng.uniform(0.2, 2.0, (3, n)),
        "p": random_parameters(model, rng, n),
    }
    if regular is not None:  # new relative angles (from another generator) where the kinematics break
        again = np.random.default_rng(SEED + 7)
        for _ in range(200):
            bad = ~regular(relative_angles(model, q), values["p"])
            if not bad.any():
                break
            fresh = random_configurations(model, again, int(bad.sum()))
            q[3:, bad] = q[2, bad] + (fresh[3:] - fresh[2])
    return Sample(n, values)


def law_inputs(groups: dict, base: dict, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Values for a tracking law's own inputs (``groups``: xi, ref, k symbols of the law) at the
    points of ``base`` (arrays of shape (size,) or (size, n)): ref keeps base's first five signals
    (x_d, y_d, theta_d, v_d, omega_d) and adds random derivatives; xi_1 (= v_N) stays in [0.3, 2]
    away from 0, where the flat law is regular; the gains are positive."""
    tail = np.asarray(base["q"]).shape[1:]
    out = {}
    n_ref = len(groups["ref"])
    extra = rng.normal(0.0, 0.5, (max(n_ref - 5, 0), *tail))
    out["ref"] = np.concatenate([np.asarray(base["ref"])[:min(5, n_ref)], extra])
    n_xi = len(groups["xi"])
    xi = rng.normal(0.0, 0.5, (n_xi, *tail))
    if n_xi:
        xi[0] = rng.uniform(0.3, 2.0, tail) * rng.choice([-1.0, 1.0], tail)
    out["xi"] = xi
    out["k"] = rng.uniform(0.2, 2.0, (len(groups["k"]), *tail))
    return out


class Regularity:
    """Where the chain's kinematics are regular: the heading-rate determinant D(phi, p)
    (``constraints.heading_rate_determinant``) keeps the sign it has on the straight chain at the
    point and EDGE rad away from it along each relative angle."""

    EDGE = 0.1

    def __init__(self, det: sp.Expr, model: ChainModel):
        self.f = sp.lambdify([list(model.phi), list(model.parameters)], det, "numpy")
        self.n_rel = model.n_robots - 1

    def __call__(self, phis: np.ndarray, p: np.ndarray) -> np.ndarray:
        phis = np.asarray(phis, float).reshape(self.n_rel, -1)
        n = phis.shape[1]
        if self.n_rel == 0:
            return np.ones(n, dtype=bool)
        d0 = np.broadcast_to(np.asarray(self.f(np.zeros_like(phis), p), float), (n,))
        ok = np.ones(n, dtype=bool)
        for j in range(-1, self.n_rel):
            for step in ((0.0,) if j < 0 else (-self.EDGE, self.EDGE)):
                moved = phis.copy()
                if j >= 0:
                    moved[j] += step
                with np.errstate(all="ignore"):
                    ok &= np.broadcast_to(np.asarray(self.f(moved, p), float), (n,)) / d0 > 0
        return ok


class Numeric:
    """A SymPy matrix as a vectorised NumPy function of groups of symbols.

    ``Numeric(expr, [q_symbols, p_symbols])(q, p)`` with q of shape (len, n) gives an array of
    shape (n, rows, cols).  The expression is not simplified; lambdify shares its common
    subexpressions.
    """

    def __init__(self, expr, groups: list):
        m = expr if isinstance(expr, sp.MatrixBase) else sp.Matrix([expr])
        self.shape = m.shape
        self.groups = [list(g) for g in groups]
        self.f = sp.lambdify(self.groups, list(m), "numpy", cse=True)

    def __call__(self, *values: np.ndarray) -> np.ndarray:
        n = np.asarray(values[0]).shape[-1]
        flat = np.empty((self.shape[0] * self.shape[1], n))
        for i, v in enumerate(self.f(*values)):
            flat[i] = v  # a constant entry broadcasts
        return flat.T.reshape(n, *self.shape)


def rel_err(a: np.ndarray, b: np.ndarray, floor: float = 1e-12) -> float:
    """max over points (first axis) of ||a - b|| / max(||a||, ||b||, floor)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    axes = tuple(range(1, a.ndim))
    norm = lambda v: np.sqrt(np.sum(v**2, axis=axes))  # noqa: E731
    return float(np.max(norm(a - b) / np.maximum(np.maximum(norm(a), norm(b)), floor)))
