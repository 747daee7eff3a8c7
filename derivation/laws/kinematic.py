"""Kinematic controller (25)-(46) and the exact time derivative of eta_c.

Every quantity is a function of q, the measured eta, the reference signals ``ref`` and
the gains, and every time derivative is taken by the chain rule along the true kinematics
qdot = S(q) eta (7) and the reference rates (22)-(24): no finite differences anywhere.
"""

from __future__ import annotations

import sympy as sp

from ..description.model import (
    REF_RATES,
    d,
    eta,
    k1,
    k2,
    k3,
    omega_d,
    q,
    qdot,
    theta1,
    theta2,
    theta_d,
    v2,
    v_d,
    x,
    x_d,
    y,
    y_d,
)


def total_derivative(expr, S: sp.Matrix):
    """d/dt along qdot = S(q) eta and the reference rates (22)-(24)."""
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(lambda e: total_derivative(e, S))
    qd = S * eta
    out = sum((sp.diff(expr, c) * r for c, r in zip(q, qd, strict=True)), sp.S.Zero)
    out += sum((sp.diff(expr, s) * r for s, r in REF_RATES.items()), sp.S.Zero)
    return out


def tracking_errors() -> dict[str, sp.Expr]:
    """(25)-(27): e_tilde, T_e(theta_d) and e = T_e e_tilde."""
    e_tilde = sp.Matrix([x - x_d, y - y_d, theta2 - theta_d])
    T_e = sp.Matrix(
        [[sp.cos(theta_d), sp.sin(theta_d), 0], [-sp.sin(theta_d), sp.cos(theta_d), 0], [0, 0, 1]]
    )
    e = T_e * e_tilde
    return {"e_tilde": e_tilde, "T_e": T_e, "e_x": e[0], "e_y": e[1], "e_theta": theta2 - theta_d}


def z_coordinates() -> sp.Matrix:
    """(31)-(34): z1 = e_x, z2 = e_y, z3 = tan(e_theta), z4 with the link angle."""
    err = tracking_errors()
    e_th = err["e_theta"]
    z4 = (
        sp.tan(theta1 - theta2) / (d * sp.cos(e_th) ** 3)
        - omega_d / (v_d * sp.cos(e_th) ** 2)
        + err["e_y"]
    )
    return sp.Matrix([err["e_x"], err["e_y"], sp.tan(e_th), z4])


def alpha(S: sp.Matrix, z: sp.Matrix | None = None) -> sp.Matrix:
    """(35) as (36) and Appendix C use it: alpha = [v2 cos(e_theta) - v_d, z4_dot]."""
    z = z_coordinates() if z is None else z
    e_th = tracking_errors()["e_theta"]
    return sp.Matrix([v2 * sp.cos(e_th) - v_d, total_derivative(z[3], S)])


def T_alpha_f_alpha(S: sp.Matrix) -> tuple[sp.Matrix, sp.Matrix]:
    """(40): alpha = T_alpha eta + f_alpha; alpha is affine in eta."""
    a = sp.expand(alpha(S))
    T = a.jacobian(eta)
    f = sp.expand(a - T * eta)
    return T.applyfunc(sp.factor_terms), f.applyfunc(sp.factor_terms)


def alpha_c(z: sp.Matrix | None = None) -> sp.Matrix:
    """(44)-(45): the virtual kinematic control law."""
    z = z_coordinates() if z is None else z
    z1, z2, z3, z4 = z
    return sp.Matrix(
        [-k1 * (z1 + z3 * (z4 + omega_d / v_d * (1 + z3**2))), -k2 * v_d * z3 - k3 * z4]
    )


def f_eta(z: sp.Matrix | None = None) -> sp.Matrix:
    """f_eta of (49)-(52): dV/dalpha of the kinematic Lyapunov function, so that the term
    -T_alpha^T f_eta of (52) cancels the kinematic error's cross term."""
    z = z_coordinates() if z is None else z
    z1, z2, z3, z4 = z
    return sp.Matrix([z1 + z3 * (z4 + omega_d / v_d * (1 + z3**2)), z4 / k2])


def eta_c(T_alpha: sp.Matrix, f_alpha: sp.Matrix, z: sp.Matrix | None = None) -> sp.Matrix:
    """(46): eta_c = T_alpha^-1 (alpha_c - f_alpha).

    T_alpha is lower triangular (T_alpha12 = 0, Appendix C), so this is forward
    substitution, not a general inverse.
    """
    assert T_alpha[0, 1] == 0, "T_alpha must be lower triangular (Appendix C)"
    rhs = alpha_c(z) - f_alpha
    v2c = rhs[0] / T_alpha[0, 0]
    omega1c = (rhs[1] - T_alpha[1, 0] * v2c) / T_alpha[1, 1]
    return sp.Matrix([v2c, omega1c])


def kinematic_controller(S: sp.Matrix) -> dict[str, sp.Matrix]:
    """All of Section 3.1 plus eta_c_dot, the exact time derivative of eta_c."""
    z = z_coordinates()
    T_alpha, f_alpha = T_alpha_f_alpha(S)
    ec = eta_c(T_alpha, f_alpha, z)
    return {
        "z": z,
        "alpha": alpha(S, z),
        "T_alpha": T_alpha,
        "f_alpha": f_alpha,
        "alpha_c": alpha_c(z),
        "f_eta": f_eta(z),
        "eta_c": ec,
        "eta_c_dot": total_derivative(ec, S),
    }


__all__ = ["kinematic_controller", "total_derivative", "tracking_errors", "z_coordinates", "qdot"]
