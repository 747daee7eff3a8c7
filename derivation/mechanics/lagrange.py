"""Lagrangian dynamics (15)-(16) of any chain: M(q), E(q, qdot) and B(q) from first principles.

* T is the kinetic energy of every rigid body (robot i: mass m_i at C_i, inertia I_mi about
  C_i; a massive link: its mass at its middle, its inertia about it, turning with the robot
  it is fixed to).  M = d^2 T / d qdot^2 and E = Mdot qdot - dT/dq (+ dR/dqdot, the Rayleigh
  force of the wheels' viscous friction R = 1/2 sum_j c_j phi_dot_j^2).
* B comes from virtual work: the torque tau_j on wheel j does work tau_j * dphi_j, and
  rolling without slip makes phi_j a function of q's velocities, so B[:, j] = d phi_dot_j / d qdot.
"""

from __future__ import annotations

import sympy as sp

from ..description.chain import ChainModel, heading
from ..description.model import NOMINAL
from ..symbolic import bounded_simplify


def kinetic_energy(model: ChainModel = NOMINAL) -> sp.Expr:
    """T(q, qdot) of every body of the chain."""
    pts = model.points()
    T = sp.S.Zero
    for mass, inertia, centre, theta in model.bodies():
        v = model.time_derivative(pts[centre])
        T += sp.Rational(1, 2) * mass * (v.T * v)[0] + sp.Rational(1, 2) * inertia * model.time_derivative(theta) ** 2
    return sp.expand(sp.trigsimp(sp.expand(T)))


def mass_matrix(T: sp.Expr, model: ChainModel = NOMINAL) -> sp.Matrix:
    """M(q) = Hessian of T with respect to qdot (16)."""
    return sp.hessian(T, model.qdot).applyfunc(lambda e: bounded_simplify(sp.expand_trig(e)))


def coriolis_vector(M: sp.Matrix, T: sp.Expr, model: ChainModel = NOMINAL) -> sp.Matrix:
    """E(q, qdot) = Mdot qdot - dT/dq: centrifugal and Coriolis forces (16)."""
    E = model.time_derivative(M) * model.qdot - sp.Matrix([sp.diff(T, c) for c in model.q])
    return E.applyfunc(lambda e: bounded_simplify(sp.expand(e)))


def wheel_rates(model: ChainModel = NOMINAL) -> sp.Matrix:
    """Angular speed of each driven wheel, rolling without slip: phi_dot_j = (v_Wj . h_i)/r_i."""
    pts = model.points()
    return sp.Matrix(
        [sp.expand_trig((model.time_derivative(pts[name]).T * heading(th))[0]) / r
         for name, th, r in model.wheel_contacts()]
    ).applyfunc(bounded_simplify)


def input_matrix(w: sp.Matrix, model: ChainModel = NOMINAL) -> sp.Matrix:
    """B(q): column j is d phi_dot_j / d qdot, by virtual work of tau_j (16)."""
    return sp.Matrix([[bounded_simplify(sp.diff(w[j], c)) for j in range(w.rows)] for c in model.qdot])


def dissipative_force(w: sp.Matrix, model: ChainModel = NOMINAL) -> sp.Matrix:
    """dR/dqdot of R = 1/2 sum_j c_j phi_dot_j^2; it adds to E in (15)."""
    R = sp.Rational(1, 2) * sum((c * wj**2 for c, wj in zip(model.friction_coefficients(), w, strict=True)),
                                sp.S.Zero)
    return sp.Matrix([sp.expand(sp.diff(R, c)) for c in model.qdot])


def dynamics(model: ChainModel = NOMINAL) -> dict[str, sp.Matrix]:
    """T, M, E (with the wheels' dissipation) and B of (15)."""
    T = kinetic_energy(model)
    M = mass_matrix(T, model)
    w = wheel_rates(model)
    E = coriolis_vector(M, T, model) + dissipative_force(w, model)
    return {"T": T, "M": M, "E": E, "B": input_matrix(w, model), "wheel_rates": w}
