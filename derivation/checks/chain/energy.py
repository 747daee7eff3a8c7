"""Energy balance of the unforced reduced dynamics (17), integrated numerically.

With tau = 0 the constraint forces do no work (S^T A^T = 0), so along any motion

    T(t) + D(t) = T(0),   T = 1/2 eta^T M1bar eta,   D(t) = int_0^t sum_j c_j phi_dot_j^2 dt

(D = 0 without friction: T is conserved).  The state (q, eta, D) is integrated with RK4
(qdot = S eta (7), eta_dot = M1bar^-1 rhs (50), Ddot = sum_j c_j phi_dot_j^2) from random
admissible states, vectorised over the trajectories.  A trajectory that comes within
STOP_ANGLE of a singular configuration is stopped there: where psi_i = pi/2 for a link, with
psi_i = phi_i - atan(e_i f_i), f_1 = 0, f_{i+1} = tan(psi_i) / d_i (structured.py: c_i + e_i f_i s_i
= cos(psi_i) / cos(atan(e_i f_i)) = 0 is the chain's kinematic singularity); on an axle psi_i = phi_i =
theta_i - theta_{i+1}, and with hinge offsets the singularity lies inside |phi_i| < pi/2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ...description.chain import ChainModel
from .points import Numeric, random_configurations, random_parameters, relative_angles

N_TRAJECTORIES = 16
DT = 2e-3  # s, RK4 step
DURATION = 1.0  # s
STOP_ANGLE = 1.3  # rad: stop a trajectory whose |theta_i - theta_{i+1}| exceeds this
START_ANGLE = 0.8  # rad: largest relative angle of an initial state
TOL = 1e-8  # largest relative drift of T + D


@dataclass(frozen=True)
class Balance:
    drift: float  # max over t and trajectories of |T + D - T(0)| / T(0)
    dissipated: tuple[float, float]  # smallest and largest D(t_end) / T(0) (0 without friction)
    stopped: int  # trajectories stopped near a singular configuration
    steps: int


def unforced_flow(dv, model: ChainModel):
    """f(q, eta, p) -> (qdot, eta_dot, dissipated power), vectorised over trajectories."""
    zero_tau = dict.fromkeys(model.tau, sp.S.Zero)
    qg, eg, pg = model.q, model.eta, model.parameters
    fS = Numeric(dv["S"], [qg, pg])
    fM1 = Numeric(dv["M1bar"], [qg, pg])
    frhs = Numeric(dv["rhs"].xreplace(zero_tau), [qg, eg, pg])
    fw = Numeric(dv["wheel_speed"], [qg, eg, pg])
    fc = Numeric(sp.Matrix(model.friction_coefficients()), [pg])

    def flow(q, eta, p):
        qdot = np.einsum("nij,jn->in", fS(q, p), eta)
        eta_dot = np.linalg.solve(fM1(q, p), frhs(q, eta, p))[..., 0].T
        power = np.sum(fc(p)[..., 0] * fw(q, eta, p)[..., 0] ** 2, axis=1)
        return qdot, eta_dot, power

    return flow, fM1


def kinematic_angles(model: ChainModel, q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """psi_i (module docstring), shape (N - 1, n): the kinematics are singular where some |psi_i| = pi/2."""
    phis = relative_angles(model, q)
    names = [d.name for d in model.declarations]
    f = np.zeros(phis.shape[1:])
    out = []
    for phi, lk in zip(phis, model.links, strict=True):
        e = p[names.index(lk.e.name)] if lk.e is not None else 0.0
        psi = phi - np.arctan(e * f)
        out.append(psi)
        f = np.tan(psi) / p[names.index(lk.d.name)]
    return np.array(out).reshape(phis.shape)


def energy_balance(dv, rng: np.random.Generator, n: int = N_TRAJECTORIES, dt: float = DT,
                   duration: float = DURATION, flow=None, model: ChainModel | None = None) -> Balance:
    """Integrate the unforced chain from ``n`` random states; the worst drift of T + D.  ``flow``: (f, M1bar) as
    :func:`unforced_flow` returns them, for a model without SymPy expressions (structured_verify.py; then
    ``model`` too)."""
    model = dv.model if model is None else model
    flow, fM1 = unforced_flow(dv, model) if flow is None else flow
    q = random_configurations(model, rng, n, START_ANGLE)
    eta = np.vstack([rng.uniform(-1.0, 1.0, n), rng.uniform(-0.5, 0.5, n)])
    p = random_parameters(model, rng, n)

    def kinetic(q, eta):
        return 0.5 * np.einsum("in,nij,jn->n", eta, fM1(q, p), eta)

    T0 = kinetic(q, eta)
    D = np.zeros(n)
    live = np.ones(n, dtype=bool)
    drift = np.zeros(n)
    steps = int(round(duration / dt))
    for _ in range(steps):
        k1 = flow(q, eta, p)
        k2 = flow(q + dt / 2 * k1[0], eta + dt / 2 * k1[1], p)
        k3 = flow(q + dt / 2 * k2[0], eta + dt / 2 * k2[1], p)
        k4 = flow(q + dt * k3[0], eta + dt * k3[1], p)
        step = [dt / 6 * (a + 2 * b + 2 * c + d) for a, b, c, d in zip(k1, k2, k3, k4, strict=True)]
        q = np.where(live, q + step[0], q)
        eta = np.where(live, eta + step[1], eta)
        D = np.where(live, D + step[2], D)
        live &= np.all(np.abs(kinematic_angles(model, q, p)) < STOP_ANGLE, axis=0)
        drift = np.where(live, np.maximum(drift, np.abs(kinetic(q, eta) + D - T0) / T0), drift)
    return Balance(float(np.max(drift)), (float(np.min(D / T0)), float(np.max(D / T0))), int(np.sum(~live)), steps)


__all__ = ["energy_balance", "kinematic_angles", "Balance", "TOL"]
