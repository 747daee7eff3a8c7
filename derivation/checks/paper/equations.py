"""The equations Ma, Cocquempot, El Najjar and Jiang (AMCS 2017) print, transcribed as SymPy.

Every item is written *as printed* (OCR text in /work/shared/paper/), in the symbols of
:mod:`derivation.description.model`, so that :mod:`derivation.checks.paper.verify` can compare it with what the
derivation produces.  Printed typos are kept; each one is corrected only in
:mod:`derivation.checks.paper.verify`, which says where the correction comes from.

Where the paper writes a quantity that the derivation does not hold as a symbol of its
own (v1, e_x, z_i, alpha_i, eta_e, ...), the transcription uses one of the *paper
symbols* below; :mod:`derivation.checks.paper.verify` substitutes the derived expression for it.

The module is organized by section of the paper; names carry the equation number.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ...description.model import (
    Im1,
    Im2,
    a1,
    a2,
    b1,
    b2,
    d,
    k1,
    k2,
    k3,
    m1,
    m2,
    omega1,
    omega_d,
    omega_d_dot,
    r1,
    r2,
    theta1,
    theta1dot,
    theta2,
    theta2dot,
    theta_d,
    v2,
    v_d,
    v_d_dot,
    x,
    x_d,
    xdot,
    y,
    y_d,
    ydot,
)

cos, sin, tan = sp.cos, sp.sin, sp.tan
R = sp.Rational
PHI = theta1 - theta2  # the link angle theta1 - theta2, as the paper writes it

# --- paper symbols (quantities the paper names that the derivation computes) --------------
v1 = sp.Symbol("v1", real=True)  # speed of P1 (Robot 1), Section 2.1
x1dot, y1dot = sp.symbols("x1dot y1dot", real=True)  # velocity of P1, Section 2.2
lam1, lam2 = sp.symbols("lambda1 lambda2", real=True)  # constraint forces lambda (15)
e_x, e_y, e_theta = sp.symbols("e_x e_y e_theta", real=True)  # (27)
e_x_dot, e_y_dot, e_theta_dot = sp.symbols("e_x_dot e_y_dot e_theta_dot", real=True)
z1, z2, z3, z4 = sp.symbols("z1 z2 z3 z4", real=True)  # (31)-(34)
alpha1, alpha2 = sp.symbols("alpha1 alpha2", real=True)  # (35)
alpha_c1, alpha_c2 = sp.symbols("alpha_c1 alpha_c2", real=True)  # (41), (44)-(45)
alpha_e1, alpha_e2 = sp.symbols("alpha_e1 alpha_e2", real=True)  # (43)
k4 = sp.Symbol("k4", positive=True)  # gain of (52)
t = sp.Symbol("t", nonnegative=True)  # time, Section 4.1

#: Generic stand-ins for the matrices of (50)-(55): T_alpha, eta_e, eta, eta_c_dot,
#: M1bar^-1 M2bar, M1bar^-1 Ebar and M1bar^-1 Bbar sigma_(a) (2x4, full row rank).
T_alpha_g = sp.Matrix(2, 2, sp.symbols("Ta11 Ta12 Ta21 Ta22", real=True))
eta_e_g = sp.Matrix(sp.symbols("eta_e1 eta_e2", real=True))
eta_g = sp.Matrix(sp.symbols("eta_1 eta_2", real=True))
eta_c_dot_g = sp.Matrix(sp.symbols("eta_c_dot1 eta_c_dot2", real=True))
M1inv_M2_g = sp.Matrix(2, 2, sp.symbols("N11 N12 N21 N22", real=True))
M1inv_E_g = sp.Matrix(sp.symbols("n_1 n_2", real=True))
G_g = sp.Matrix(2, 4, sp.symbols("G11:15 G21:25", real=True))

# =========================================================================================
# 2.1 Kinematic model
# =========================================================================================
EQ1_V2 = v1 * cos(PHI)  # (1)  v2 = v1 cos(theta1 - theta2)
EQ2_THETA2DOT_V1 = v1 * sin(PHI) / d  # (2)  theta2_dot = v1 sin(theta1 - theta2) / d ...
EQ2_THETA2DOT_V2 = v2 / d * tan(PHI)  # (2)  ... = (v2 / d) tan(theta1 - theta2)

#: (3)-(6): xdot, ydot, theta2dot, theta1dot.
EQ3_6_QDOT = sp.Matrix([v2 * cos(theta2), v2 * sin(theta2), v2 / d * tan(PHI), omega1])

#: (8): S(q), printed transposed (a 2x4 matrix with a T).
EQ8_S = sp.Matrix([[cos(theta2), sin(theta2), tan(PHI) / d, 0], [0, 0, 0, 1]]).T

# =========================================================================================
# 2.2 System constraints
# =========================================================================================
EQ9 = x1dot * sin(theta1) - y1dot * cos(theta1)  # (9)   = 0: P1 has no lateral velocity
EQ10 = xdot * sin(theta2) - ydot * cos(theta2)  # (10)  = 0: P2 has no lateral velocity
#: Printed between (8) and (9): xdot_1 = v1 cos(theta1), ydot_1 = v1 sin(theta1).
P1_VELOCITY = sp.Matrix([v1 * cos(theta1), v1 * sin(theta1)])
#: Printed between (10) and (11): x1 = x + d cos(theta2), y1 = y + d sin(theta2).
P1_POSITION = sp.Matrix([x + d * cos(theta2), y + d * sin(theta2)])
EQ11 = xdot * sin(theta1) - ydot * cos(theta1) - theta2dot * d * cos(PHI)  # (11) = 0

#: (13): A(q), with A(q) qdot = 0 (12).
EQ13_A = sp.Matrix(
    [[sin(theta1), -cos(theta1), -d * cos(PHI), 0], [sin(theta2), -cos(theta2), 0, 0]]
)
# (14): S^T(q) A^T(q) = 0 -- checked on EQ8_S and EQ13_A.

# =========================================================================================
# 2.3 Dynamic model (15)-(18)
# =========================================================================================
#: (16): E(q, qdot), the centrifugal and Coriolis forces.
EQ16_E = sp.Matrix(
    [
        -a1 * m1 * theta1dot**2 * cos(theta1) - (a2 * m2 + d * m1) * theta2dot**2 * cos(theta2),
        -a1 * m1 * theta1dot**2 * sin(theta1) - (a2 * m2 + d * m1) * theta2dot**2 * sin(theta2),
        -a1 * d * m1 * theta1dot**2 * sin(PHI),
        a1 * d * m1 * theta2dot**2 * sin(PHI),
    ]
)

#: (16): M(q).  The OCR prints M as two column blocks of four rows each: the first four
#: printed rows are columns 1-2 of rows 1-4, the next four are columns 3-4 of rows 1-4.
#: Reassembled, every entry is legible.
_c2 = a2 * m2 + d * m1
EQ16_M = sp.Matrix(
    [
        [m1 + m2, 0, -_c2 * sin(theta2), -a1 * m1 * sin(theta1)],
        [0, m1 + m2, _c2 * cos(theta2), a1 * m1 * cos(theta1)],
        [-_c2 * sin(theta2), _c2 * cos(theta2), m2 * a2**2 + m1 * d**2 + Im2, a1 * d * m1 * cos(PHI)],
        [-a1 * m1 * sin(theta1), a1 * m1 * cos(theta1), a1 * d * m1 * cos(PHI), m1 * a1**2 + Im1],
    ]
)

#: (16): B(q) is garbled by the OCR (numerators and denominators split over lines).  Only
#: these entries are legible: {(row, column): printed entry}, 0-based indices.
EQ16_B_LEGIBLE: dict[tuple[int, int], sp.Expr] = {
    (0, 0): cos(theta1) / r1,
    (0, 1): cos(theta1) / r1,
    (0, 2): cos(theta2) / r2,
    (0, 3): cos(theta2) / r2,
    (3, 2): sp.S.Zero,
    (3, 3): sp.S.Zero,
}
#: What the garbled rest of B shows, for the record (not a transcription).
EQ16_B_FRAGMENTS = (
    "columns 1-2: 'r1 / sin theta1', 'd r1 / sin(theta1 - theta2)', 'r1 / b1', 'r1/r1, -r1/r1'; "
    "columns 3-4: 'r2 / sin theta2', 'r2 / b2', 'r2/r2, -r2/r2'"
)

# (17)-(18): M1bar = S^T M S, M2bar = S^T M Sdot, Ebar = S^T E, Bbar = S^T B; (17) is
# S^T times (15) with qddot = S eta_dot + Sdot eta; S^T A^T lambda vanishes by (14).
LAMBDA = sp.Matrix([lam1, lam2])

# =========================================================================================
# 2.5 Actuation redundancy: Remark 1 (sigma = diag{s_1r, s_1l, s_2r, s_2l})
# =========================================================================================
REMARK1_COMPENSABLE: dict[str, tuple[tuple[int, int, int, int], ...]] = {
    "fault-free": ((1, 1, 1, 1),),  # (i)
    "single": ((0, 1, 1, 1), (1, 0, 1, 1), (1, 1, 0, 1), (1, 1, 1, 0)),  # (ii)
    "robot2-pair": ((1, 1, 0, 0),),  # (iii) both failed actuators on Robot 2
    "cross-pairs": ((0, 1, 0, 1), (0, 1, 1, 0), (1, 0, 0, 1), (1, 0, 1, 0)),  # (iii) different robots
}
#: "if the two failed actuators are on Robot 1, the system is noncompensable, because
#: rank(Bbar sigma) = 1 with sigma = diag{0, 0, 1, 1}, and there is no torque to control omega1".
REMARK1_NONCOMPENSABLE = (0, 0, 1, 1)
REMARK1_NONCOMPENSABLE_RANK = 1
#: Section 2.5: "there are at least two actuated wheels" needed, so every pattern with
#: fewer than two healthy wheels is noncompensable.
MIN_HEALTHY_WHEELS = 2

# =========================================================================================
# 2.6 Reference (22)-(24) and 3.1 kinematic controller (25)-(46)
# =========================================================================================
EQ22_24 = {x_d: v_d * cos(theta_d), y_d: v_d * sin(theta_d), theta_d: omega_d}  # rates

EQ25_E_TILDE = sp.Matrix([x - x_d, y - y_d, theta2 - theta_d])  # (25)
EQ26_T_E = sp.Matrix(  # (26), with det[T_e] = 1
    [[cos(theta_d), sin(theta_d), 0], [-sin(theta_d), cos(theta_d), 0], [0, 0, 1]]
)
EQ26_DET = 1

# Appendix A (A1)-(A3): e = T_e e_tilde (27), written out.
EQ_A1 = (x - x_d) * cos(theta_d) + (y - y_d) * sin(theta_d)
EQ_A2 = -(x - x_d) * sin(theta_d) + (y - y_d) * cos(theta_d)
EQ_A3 = theta2 - theta_d

# (28)-(30), in the paper symbols e_x, e_y, e_theta.
EQ28 = omega_d * e_y + v2 * cos(e_theta) - v_d
EQ29 = -omega_d * e_x + v2 * sin(e_theta)
EQ30 = v2 / d * tan(PHI) - omega_d

#: (A4): the printed chain for e_x_dot (three lines), e_y_dot (three lines), e_theta_dot.
EQ_A4_EX = (
    (v2 * cos(theta2) - v_d * cos(theta_d)) * cos(theta_d) - (x - x_d) * omega_d * sin(theta_d)
    + (v2 * sin(theta2) - v_d * sin(theta_d)) * sin(theta_d) + (y - y_d) * omega_d * cos(theta_d),
    omega_d * (-(x - x_d) * sin(theta_d) + (y - y_d) * cos(theta_d))
    + v2 * (cos(theta2) * cos(theta_d) + sin(theta2) * sin(theta_d))
    - v_d * (cos(theta_d) * cos(theta_d) + sin(theta_d) * sin(theta_d)),
    omega_d * e_y + v2 * cos(e_theta) - v_d,
)
EQ_A4_EY = (
    -(v2 * cos(theta2) - v_d * cos(theta_d)) * sin(theta_d) - (x - x_d) * omega_d * cos(theta_d)
    + (v2 * sin(theta2) - v_d * sin(theta_d)) * cos(theta_d) - (y - y_d) * omega_d * sin(theta_d),
    omega_d * (-(x - x_d) * cos(theta_d) - (y - y_d) * sin(theta_d))
    + v2 * (-cos(theta2) * sin(theta_d) + sin(theta2) * cos(theta_d))
    + v_d * (sin(theta_d) * cos(theta_d) - sin(theta_d) * sin(theta_d)),  # printed as is
    -omega_d * e_x + v2 * sin(e_theta),
)
EQ_A4_ETHETA = v2 / d * tan(PHI) - omega_d

# (31)-(34): the diffeomorphism and the additional signal z4.
EQ31_34 = sp.Matrix(
    [
        e_x,
        e_y,
        tan(e_theta),
        tan(PHI) / (d * cos(e_theta) ** 3) - omega_d / (v_d * cos(e_theta) ** 2) + e_y,
    ]
)

#: (35) as printed: alpha1 = v_d cos(e_theta) - v_d (sic), alpha2 = z4_dot.
EQ35_ALPHA1 = v_d * cos(e_theta) - v_d
#: Appendix C, before (C2): "Together with alpha1 = v2 cos e_theta - v_d and alpha2 = z4_dot".
APPC_ALPHA1 = v2 * cos(e_theta) - v_d

# (36)-(39), in the paper symbols z_i, alpha_i.
EQ36_39 = sp.Matrix(
    [
        omega_d * z2 + alpha1,
        -omega_d * z1 + (v_d + alpha1) * z3,
        v_d * (z4 - z2) + alpha1 * (z4 - z2 + omega_d / v_d * (1 + z3**2)),
        alpha2,
    ]
)

#: (B1): the printed chain for z3_dot, line by line.
_sec2 = 1 / cos(e_theta) ** 2
EQ_B1 = (
    _sec2 * e_theta_dot,
    v2 * tan(PHI) / (d * cos(e_theta) ** 2) - omega_d / cos(e_theta) ** 2,
    tan(PHI) / (d * cos(e_theta) ** 3) * v2 * cos(e_theta)
    - omega_d / (v_d * cos(e_theta) ** 2) * v2 * cos(e_theta)
    + omega_d / (v_d * cos(e_theta) ** 2) * (v2 * cos(e_theta) - v_d),
    (z4 - z2) * v2 * cos(e_theta) + omega_d / (v_d * cos(e_theta) ** 2) * alpha1,
    v_d * (z4 - z2) + alpha1 * (z4 - z2 + omega_d / v_d * (1 + z3**2)),
)

# Appendix C: (C1), the printed chain for z4_dot (three forms), and (C2).
_ce = cos(e_theta)
_se = sin(e_theta)
EQ_C1 = (
    # quotient-rule form, in theta1_dot, theta2_dot, e_theta_dot, e_y_dot
    ((theta1dot - theta2dot) / cos(PHI) ** 2 * _ce**3 + 3 * tan(PHI) * _ce**2 * _se * e_theta_dot)
    / (d * _ce**6)
    - (omega_d_dot * v_d * _ce**2 - omega_d * (v_d_dot * _ce**2 - 2 * v_d * _ce * _se * e_theta_dot))
    / (v_d**2 * _ce**4)
    + e_y_dot,
    # with (5), (6), (29), (30) substituted
    (omega1 - v2 / d * tan(PHI)) / (d * _ce**3 * cos(PHI) ** 2)
    - omega_d_dot / (v_d * _ce**2)
    + omega_d * v_d_dot / (v_d**2 * _ce**2)
    + 3 * tan(PHI) * _se * (v2 / d * tan(PHI) - omega_d) / (d * _ce**4)
    - 2 * omega_d * _se * (v2 / d * tan(PHI) - omega_d) / (v_d * _ce**3)
    - omega_d * e_x
    + v2 * _se,
    # collected in v2 and omega1
    (
        3 * tan(PHI) ** 2 * _se / (d**2 * _ce**4)
        - tan(PHI) / (d**2 * _ce**3 * cos(PHI) ** 2)
        - 2 * omega_d * tan(PHI) * _se / (d * v_d * _ce**3)
        + _se
    )
    * v2
    + omega1 / (d * _ce**3 * cos(PHI) ** 2)
    - omega_d_dot / (v_d * _ce**2)
    - 3 * omega_d * tan(PHI) * _se / (d * _ce**4)
    + omega_d * v_d_dot / (v_d**2 * _ce**2)
    + 2 * omega_d**2 * _se / (v_d * _ce**3)
    - omega_d * e_x,
)

#: (40)/(C2): alpha = T_alpha eta + f_alpha, the entries printed after (C2).
APPC_T_ALPHA = sp.Matrix(
    [
        [_ce, 0],
        [
            3 * tan(PHI) ** 2 * _se / (d**2 * _ce**4)
            - tan(PHI) / (d**2 * _ce**3 * cos(PHI) ** 2)
            - 2 * omega_d * tan(PHI) * _se / (d * v_d * _ce**3)
            + _se,
            1 / (d * _ce**3 * cos(PHI) ** 2),
        ],
    ]
)
APPC_F_ALPHA = sp.Matrix(
    [
        -v_d,
        -3 * omega_d * tan(PHI) * _se / (d * _ce**4)
        - omega_d_dot / (v_d * _ce**2)
        + omega_d * v_d_dot / (v_d**2 * _ce**2)
        + 2 * omega_d**2 * _se / (v_d * _ce**3)
        - omega_d * e_x,
    ]
)

# (41)-(46)
#: (43): alpha_e = alpha - alpha_c = T_alpha eta_e (checked with the derived matrices).
#: (44)-(45): the virtual kinematic control law.
F_ETA1 = z1 + z3 * (z4 + omega_d / v_d * (1 + z3**2))  # first entry of f_eta (before (49))
EQ44_45 = sp.Matrix([-k1 * F_ETA1, -k2 * v_d * z3 - k3 * z4])
#: (46): eta_c = T_alpha^-1 (alpha_c - f_alpha) (checked with the derived matrices).

# =========================================================================================
# 3.1.2 Preliminary analysis (47)-(49)
# =========================================================================================
EQ47_V1 = R(1, 2) * (z1**2 + z2**2 + z3**2 + z4**2 / k2)

#: (48): the three printed forms of V1_dot.
EQ48 = (
    z1 * omega_d * z2 + z1 * alpha1 - z2 * omega_d * z1 + z2 * v_d * z3 + z2 * alpha1 * z3
    + z3 * v_d * z4 - z3 * v_d * z2 + z3 * alpha1 * z4 - z3 * alpha1 * z2
    + z3 * alpha1 * omega_d * (1 + z3**2) / v_d + z4 / k2 * alpha2,
    F_ETA1 * alpha1 + v_d * z3 * z4 + z4 / k2 * alpha2,
    F_ETA1 * alpha_c1 + v_d * z3 * z4 + z4 / k2 * alpha_c2 + F_ETA1 * alpha_e1 + z4 / k2 * alpha_e2,
)
F_ETA = sp.Matrix([F_ETA1, z4 / k2])  # f_eta, defined before (49)
#: (49), with (44), (45) and (43) substituted into (48).
EQ49 = -k1 * F_ETA1**2 - k3 / k2 * z4**2 + (F_ETA.T * T_alpha_g * eta_e_g)[0]

# =========================================================================================
# 3.2 Multiple dynamic controllers (50)-(55), in the generic stand-ins above
# =========================================================================================
#: (51): eta_e_dot = -M1bar^-1 M2bar eta - M1bar^-1 Ebar + M1bar^-1 Bbar sigma u - eta_c_dot,
#: as a function of u.
def eq51_eta_e_dot(u: sp.Matrix, G: sp.Matrix = G_g) -> sp.Matrix:
    return -M1inv_M2_g * eta_g - M1inv_E_g + G * u - eta_c_dot_g


#: (52): u_(k) = (M1bar^-1 Bbar sigma_(k))^+ (-k4 eta_e - T_alpha^T f_eta + M1bar^-1 M2bar eta
#: + M1bar^-1 Ebar + eta_c_dot), with G G^+ = I_2.
def eq52_u(G_pinv: sp.Matrix) -> sp.Matrix:
    return G_pinv * (-k4 * eta_e_g - T_alpha_g.T * F_ETA + M1inv_M2_g * eta_g + M1inv_E_g + eta_c_dot_g)


EQ53_V2 = EQ47_V1 + R(1, 2) * (eta_e_g.T * eta_e_g)[0]


#: (54): the two printed forms of V2_dot, for a given control u.
def eq54(u: sp.Matrix, G: sp.Matrix = G_g) -> tuple[sp.Expr, sp.Expr]:
    bracket = -M1inv_M2_g * eta_g - M1inv_E_g + G * u - eta_c_dot_g
    base = -k1 * F_ETA1**2 - k3 / k2 * z4**2
    first = base + (F_ETA.T * T_alpha_g * eta_e_g)[0] + (eta_e_g.T * bracket)[0]
    second = base + (eta_e_g.T * (T_alpha_g.T * F_ETA + bracket))[0]
    return first, second


#: (55)
EQ55 = -k1 * F_ETA1**2 - k3 / k2 * z4**2 - k4 * (eta_e_g.T * eta_e_g)[0]

# =========================================================================================
# 4.1 Simulation conditions
# =========================================================================================
SEC41_PARAMETERS: dict[str, float] = {
    "a1": 0.3, "a2": 0.3, "b1": 0.75, "b2": 0.75, "r1": 0.15, "r2": 0.15,
    "m1": 30.0, "m2": 30.0, "Im1": 15.625, "Im2": 15.625, "d": 1.7,
}
#: Units as printed: lengths in m, masses in kg, and "I_m1 = I_m2 = 15.625 kg/m^2" (sic).
kg, meter = sp.symbols("kg m", positive=True)
SEC41_UNITS: dict[sp.Symbol, sp.Expr] = {
    a1: meter, a2: meter, b1: meter, b2: meter, r1: meter, r2: meter, d: meter,
    m1: kg, m2: kg, Im1: kg / meter**2, Im2: kg / meter**2,
}

SEC41_V_D = sp.sqrt(R("1.8225") * cos(R("0.15") * t) ** 2 + R("1.265625") * cos(R("0.075") * t) ** 2)
_f_wd1 = R("0.2278125") * sin(R("0.15") * t) * cos(R("0.075") * t)
_f_wd2 = R("0.11390625") * sin(R("0.075") * t) * cos(R("0.15") * t)
SEC41_OMEGA_D = (_f_wd1 - _f_wd2) / SEC41_V_D**2
SEC41_REF_INITIAL = (0.0, 0.0, 0.0)  # x_d(0) = y_d(0) = theta_d(0) = 0
SEC41_HORIZON = 500.0  # the last failure case starts at 400 s; the figures run to 500 s


@dataclass(frozen=True)
class FailureCase:
    """One line of the failure schedule of Section 4.1."""

    index: int
    wording: str  # as printed
    worded_failed: tuple[str, ...]  # the actuators the wording names
    sigma: tuple[int, int, int, int]  # diag{s_1r, s_1l, s_2r, s_2l}, as printed
    start: float  # s
    end: float | None  # s (None: until the end)


SEC41_FAILURES: tuple[FailureCase, ...] = (
    FailureCase(1, "no failure", (), (1, 1, 1, 1), 0.0, 100.0),
    FailureCase(2, "tau_1r fails", ("1r",), (0, 1, 1, 1), 100.0, 200.0),
    FailureCase(3, "tau_1r, tau_2r fail", ("1r", "2r"), (0, 1, 0, 1), 200.0, 300.0),
    FailureCase(4, "tau_2r, tau_2l fail", ("2r", "2l"), (0, 1, 1, 0), 300.0, 400.0),
    FailureCase(5, "tau_1r, tau_2l fail", ("1r", "2l"), (1, 1, 0, 0), 400.0, None),
)

#: The sentence after the schedule, clause by clause, in the order of the cases: "a failure
#: free case, the one when one actuator fails, one actuator on the same side and different
#: sides of each robot fails, and when the two actuators of Robot 2 fail".
SEC41_SENTENCE: tuple[str, ...] = (
    "failure free",
    "one actuator fails",
    "one actuator of each robot fails, on the same side",
    "one actuator of each robot fails, on different sides",
    "the two actuators of Robot 2 fail",
)

SEC41_INITIAL = {"x": 0.0, "y": 1.0, "theta2": sp.pi / 18, "theta1": 0, "v2": 0.0, "omega1": 0.0}
SEC41_GAINS = {"k1": 1.0, "k2": 2.0, "k3": 0.5, "k4": 3.0}
