"""Lagrangian dynamics (15)-(16): M(q), E(q, qdot) and B(q) from first principles.

* T is the kinetic energy of both bodies (mass at C_i, inertia I_mi about C_i; the link
  is massless).  M = d^2 T / d qdot^2 and E = Mdot qdot - dT/dq (+ dR/dqdot, the
  dissipative force of a model variant).
* B comes from virtual work: the torque tau_j on wheel j does work tau_j * dphi_j, and
  rolling without slip makes phi_j a function of q's velocities, so B[:, j] = d phi_dot_j / d qdot.
"""

from __future__ import annotations

import sympy as sp

from .model import (
    MODELS,
    Im1,
    Im2,
    ModelVariant,
    m1,
    m2,
    points,
    q,
    qdot,
    theta1dot,
    theta2dot,
    time_derivative,
    wheel_rates,
)


def kinetic_energy() -> sp.Expr:
    """T(q, qdot) of the two robots."""
    pts = points()
    vC1 = time_derivative(pts["C1"])
    vC2 = time_derivative(pts["C2"])
    T = (
        sp.Rational(1, 2) * m1 * (vC1.T * vC1)[0]
        + sp.Rational(1, 2) * Im1 * theta1dot**2
        + sp.Rational(1, 2) * m2 * (vC2.T * vC2)[0]
        + sp.Rational(1, 2) * Im2 * theta2dot**2
    )
    return sp.expand(sp.trigsimp(sp.expand(T)))


def mass_matrix(T: sp.Expr | None = None) -> sp.Matrix:
    """M(q) = Hessian of T with respect to qdot (16)."""
    T = kinetic_energy() if T is None else T
    return sp.hessian(T, qdot).applyfunc(lambda e: sp.simplify(sp.expand_trig(e)))


def coriolis_vector(M: sp.Matrix | None = None, T: sp.Expr | None = None) -> sp.Matrix:
    """E(q, qdot) = Mdot qdot - dT/dq: centrifugal and Coriolis forces (16)."""
    T = kinetic_energy() if T is None else T
    M = mass_matrix(T) if M is None else M
    E = time_derivative(M) * qdot - sp.Matrix([sp.diff(T, c) for c in q])
    return E.applyfunc(lambda e: sp.simplify(sp.expand(e)))


def input_matrix() -> sp.Matrix:
    """B(q): column j is d phi_dot_j / d qdot, by virtual work of tau_j (16)."""
    w = wheel_rates()
    return sp.Matrix([[sp.simplify(sp.diff(w[j], c)) for j in range(4)] for c in qdot])


def dissipative_force(variant: ModelVariant) -> sp.Matrix:
    """dR/dqdot of the variant's Rayleigh function; it adds to E in (15)."""
    R = variant.dissipation(wheel_rates())
    return sp.Matrix([sp.expand(sp.diff(R, c)) for c in qdot])


def dynamics(variant: ModelVariant = MODELS["nominal"]) -> dict[str, sp.Matrix]:
    """M, E (with the variant's dissipation) and B of (15)."""
    T = kinetic_energy()
    M = mass_matrix(T)
    E = coriolis_vector(M, T) + dissipative_force(variant)
    return {"T": T, "M": M, "E": E, "B": input_matrix()}
