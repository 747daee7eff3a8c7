"""Symbolic identities of the derivation (Section 2 of Ma et al., AMCS 2017).

The quantities under test come from ``derive("nominal")`` / ``derive("friction")``.  Where a
check needs a reference (T, E, B, the wheel speeds, Sdot, the Rayleigh force), it is
recomputed here from the geometry of Fig. 1 with plain SymPy, without calling the
derivation's helpers, so that a mistake shared by a helper and its caller cannot hide.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import sympy as sp
from conftest import random_parameters

from linkedftc.derivation.description.model import (
    PARAMETERS,
    Im1,
    Im2,
    a1,
    a2,
    b1,
    b2,
    d,
    eta,
    m1,
    m2,
    omega1,
    q,
    qdot,
    r1,
    r2,
    tau,
    theta1,
    theta2,
    v2,
    x,
    y,
)

PHI = sp.Symbol("phi_test", real=True)  # theta1 - theta2 while simplifying


# --- helpers ------------------------------------------------------------------------------
def _zero(expr) -> bool:
    """True when the scalar ``expr`` is identically zero (simplified in phi = theta1 - theta2)."""
    e = sp.sympify(expr)
    if e == 0:
        return True
    e = sp.expand_trig(e.subs(theta1, PHI + theta2))
    if sp.simplify(e) == 0:
        return True
    return sp.simplify(sp.together(sp.expand(sp.expand_trig(sp.expand(e))))) == 0


def assert_zero_matrix(mat: sp.Matrix, what: str) -> None:
    bad = [(i, j, mat[i, j]) for i in range(mat.rows) for j in range(mat.cols) if not _zero(mat[i, j])]
    assert not bad, f"{what} is not identically zero; nonzero entries (row, col, expr): {bad[:3]}"


def random_q(rng: np.random.Generator, max_phi: float = 1.4) -> np.ndarray:
    th2 = rng.uniform(-np.pi, np.pi)
    return np.array([rng.normal(), rng.normal(), th2, th2 + rng.uniform(-max_phi, max_phi)])


def heading(th):
    return sp.Matrix([sp.cos(th), sp.sin(th)])


def right_normal(th):
    return sp.Matrix([sp.sin(th), -sp.cos(th)])


def ddt(vec: sp.Matrix) -> sp.Matrix:
    """Time derivative of a position vector along qdot (plain chain rule)."""
    return vec.jacobian(q) * qdot


# Independent geometry (Fig. 1): P2 = (x, y), P1 = P2 + d h(theta2), C_i = P_i + a_i h(theta_i),
# right wheel of robot i at P_i + b_i (sin theta_i, -cos theta_i), left wheel at P_i - ...
_P2 = sp.Matrix([x, y])
_P1 = _P2 + d * heading(theta2)
_C1 = _P1 + a1 * heading(theta1)
_C2 = _P2 + a2 * heading(theta2)
_WHEELS = (
    (_P1 + b1 * right_normal(theta1), theta1, r1),  # 1r
    (_P1 - b1 * right_normal(theta1), theta1, r1),  # 1l
    (_P2 + b2 * right_normal(theta2), theta2, r2),  # 2r
    (_P2 - b2 * right_normal(theta2), theta2, r2),  # 2l
)


def independent_T() -> sp.Expr:
    vC1, vC2 = ddt(_C1), ddt(_C2)
    return (
        sp.Rational(1, 2) * m1 * (vC1.T * vC1)[0]
        + sp.Rational(1, 2) * m2 * (vC2.T * vC2)[0]
        + sp.Rational(1, 2) * Im1 * qdot[3] ** 2
        + sp.Rational(1, 2) * Im2 * qdot[2] ** 2
    )


def independent_wheel_rates() -> sp.Matrix:
    """phi_dot_j = (velocity of wheel j's contact point) . (heading of its robot) / r_i."""
    return sp.Matrix([(ddt(W).T * heading(th))[0] / r for W, th, r in _WHEELS])


@pytest.fixture(scope="module")
def T_ind():
    return independent_T()


@pytest.fixture(scope="module")
def lam(nominal):
    """Numeric versions of M and M1bar, Bbar: f(q, p)."""
    args = [list(q), list(PARAMETERS)]
    return {k: sp.lambdify(args, nominal[k], "numpy") for k in ("M", "M1bar", "Bbar")}


# --- constraints and kinematics (12)-(14) ----------------------------------------------------
def test_S_annihilates_A(nominal):
    A, S = nominal["A"], nominal["S"]
    assert A.shape == (2, 4) and S.shape == (4, 2), f"shapes: A {A.shape}, S {S.shape}"
    assert_zero_matrix(S.T * A.T, "S^T A^T (14)")
    assert_zero_matrix(A * S, "A S")


def test_constraints_are_no_lateral_slip(nominal):
    """A qdot = 0 are the lateral velocities of P1 (across theta1) and P2 (across theta2)."""
    lat = sp.Matrix(
        [
            (ddt(_P1).T * sp.Matrix([sp.sin(theta1), -sp.cos(theta1)]))[0],
            (ddt(_P2).T * sp.Matrix([sp.sin(theta2), -sp.cos(theta2)]))[0],
        ]
    )
    assert_zero_matrix(nominal["A"] * qdot - lat, "A qdot - (lateral velocities of P1, P2)")
    # S eta: P2 moves along theta2 at v2, theta1 turns at omega1.
    qd = nominal["S"] * eta
    assert_zero_matrix(qd[:2, 0] - v2 * heading(theta2), "S eta (x, y rows) - v2 h(theta2)")
    assert_zero_matrix(sp.Matrix([qd[3] - omega1]), "S eta (theta1 row) - omega1")


# --- inertia matrix ---------------------------------------------------------------------------
def test_kinetic_energy_matches_geometry(nominal, T_ind):
    assert_zero_matrix(sp.Matrix([sp.expand(nominal["T"] - T_ind)]), "T - T(independent geometry)")


def test_M_is_symmetric_and_hessian_of_T(nominal, T_ind):
    M = nominal["M"]
    assert (M - M.T).is_zero_matrix, "M(q) is not symmetric"
    assert_zero_matrix(M - sp.hessian(T_ind, qdot), "M - d^2 T / d qdot^2")
    assert not (M.free_symbols & set(qdot)), "M depends on qdot"


def test_M_positive_definite(lam, rng):
    worst = np.inf
    for _ in range(120):
        p, qv = random_parameters(rng), random_q(rng, max_phi=np.pi)
        Mv = np.asarray(lam["M"](qv, p), float)
        ev = np.linalg.eigvalsh(Mv)
        worst = min(worst, ev.min() / ev.max())
        assert ev.min() > 0, f"M not positive definite at q={qv}, p={p}: eigenvalues {ev}"
    assert worst > 1e-12, f"M nearly singular somewhere: min eig/max eig = {worst:.3g}"


def test_M1bar_symmetric_positive_definite(nominal, lam, rng):
    M1 = nominal["M1bar"]
    assert_zero_matrix(M1 - M1.T, "M1bar - M1bar^T")
    for _ in range(120):
        p, qv = random_parameters(rng), random_q(rng, max_phi=1.5)
        Mv = np.asarray(lam["M1bar"](qv, p), float)
        assert np.allclose(Mv, Mv.T, rtol=1e-14, atol=0), f"M1bar not symmetric numerically: {Mv}"
        ev = np.linalg.eigvalsh(Mv)
        assert ev.min() > 0, f"M1bar not positive definite at q={qv}, p={p}: eigenvalues {ev}"


# --- input matrix and wheel speeds ------------------------------------------------------------
def test_B_is_jacobian_of_wheel_speeds(nominal):
    w = independent_wheel_rates()
    B = nominal["B"]
    assert B.shape == (4, 4)
    for j, name in enumerate(("1r", "1l", "2r", "2l")):
        col = sp.Matrix([sp.diff(w[j], c) for c in qdot])
        assert_zero_matrix(B[:, j] - col, f"B[:, {j}] ({name}) - d phi_dot_{name} / d qdot")


def test_wheel_speed_is_BT_S_eta(nominal):
    ws = nominal["wheel_speed"]
    assert_zero_matrix(ws - nominal["B"].T * nominal["S"] * eta, "wheel_speed - B^T S eta")
    w_along = independent_wheel_rates().subs(dict(zip(qdot, nominal["S"] * eta, strict=True)))
    assert_zero_matrix(ws - w_along, "wheel_speed - (contact-point speeds along S eta)")
    # Rolling robot 1 turning in place: right wheel forward, left wheel backward (CCW turn).
    assert_zero_matrix(
        ws.subs(v2, 0) - sp.Matrix([b1 * omega1 / r1, -b1 * omega1 / r1, 0, 0]),
        "wheel_speed at v2 = 0",
    )


# --- Coriolis / centrifugal vector ------------------------------------------------------------
def _E_independent(T):
    M = sp.hessian(T, qdot)
    Mdot = sum((sp.diff(M, c) * r for c, r in zip(q, qdot, strict=True)), sp.zeros(4, 4))
    return Mdot * qdot - sp.Matrix([sp.diff(T, c) for c in q])


def test_E_is_Mdot_qdot_minus_dT_dq(nominal, T_ind):
    assert_zero_matrix(nominal["E"] - _E_independent(T_ind), "E - (Mdot qdot - dT/dq)")
    # and with the derivation's own T (consistency of the pipeline)
    assert_zero_matrix(nominal["E"] - _E_independent(nominal["T"]), "E - (Mdot qdot - dT/dq) with dv['T']")


def test_friction_E_adds_rayleigh_force(nominal, friction, T_ind):
    # the friction model's own symbols (declared in derivation/models/friction.toml), after the paper's p
    extra = tuple(friction.variant.parameters)[len(PARAMETERS):]
    assert tuple(friction.variant.parameters) == PARAMETERS + extra and [str(c) for c in extra] == ["c1", "c2"]
    c1, c2 = extra
    w = independent_wheel_rates()
    R = sp.Rational(1, 2) * (c1 * (w[0] ** 2 + w[1] ** 2) + c2 * (w[2] ** 2 + w[3] ** 2))
    dR = sp.Matrix([sp.diff(R, c) for c in qdot])
    assert_zero_matrix(
        friction["E"] - _E_independent(T_ind) - dR, "E_friction - (Mdot qdot - dT/dq + dR/dqdot)"
    )
    for k in ("M", "B", "A", "S", "M1bar", "M2bar", "Bbar"):
        assert_zero_matrix(friction[k] - nominal[k], f"friction {k} - nominal {k}")
    assert_zero_matrix(friction["E"].subs({c1: 0, c2: 0}) - nominal["E"], "E_friction(c=0) - E_nominal")


# --- reduced dynamics (17)-(18) ---------------------------------------------------------------
def test_Sdot_and_M2bar(nominal):
    S, M = nominal["S"], nominal["M"]
    qd = S * eta
    Sdot = sum((sp.diff(S, c) * r for c, r in zip(q, qd, strict=True)), sp.zeros(4, 2))
    assert_zero_matrix(nominal["Sdot"] - Sdot, "Sdot - dS/dt along qdot = S eta")
    assert_zero_matrix(nominal["M2bar"] - S.T * M * Sdot, "M2bar - S^T M Sdot (18)")


def test_reduced_matrices(nominal):
    S, M, B, E = nominal["S"], nominal["M"], nominal["B"], nominal["E"]
    assert_zero_matrix(nominal["M1bar"] - S.T * M * S, "M1bar - S^T M S (18)")
    assert_zero_matrix(nominal["Bbar"] - S.T * B, "Bbar - S^T B (18)")
    E_along = E.subs(dict(zip(qdot, S * eta, strict=True)))
    assert_zero_matrix(nominal["Ebar"] - S.T * E_along, "Ebar - S^T E(q, S eta) (18)")
    rhs = nominal["Bbar"] * tau - nominal["M2bar"] * eta - nominal["Ebar"]
    assert_zero_matrix(nominal["rhs"] - rhs, "rhs - (Bbar tau - M2bar eta - Ebar) (50)")
    KE = sp.Rational(1, 2) * (eta.T * nominal["M1bar"] * eta)[0]
    assert_zero_matrix(nominal["kinetic_energy"] - sp.Matrix([KE]), "kinetic_energy - eta^T M1bar eta / 2")


# --- actuation redundancy (21), Remark 1 ------------------------------------------------------
SINGLE_WHEEL = {(1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1)}
EXPECTED = {
    "always": {(1, 1, 1, 1), (0, 1, 1, 1), (1, 0, 1, 1), (1, 1, 0, 1), (1, 1, 1, 0), (1, 1, 0, 0)},
    "generic": {(1, 0, 1, 0), (1, 0, 0, 1), (0, 1, 1, 0), (0, 1, 0, 1)},  # one wheel on each robot
    "never": {(0, 0, 1, 1), (0, 0, 0, 0)} | SINGLE_WHEEL,
}


def _rank(Bs: np.ndarray, rtol: float = 1e-9) -> int:
    s = np.linalg.svd(Bs, compute_uv=False)
    return int(np.sum(s > rtol * max(s.max(), 1e-300))) if s.max() > 0 else 0


def _singular_tan(pattern) -> sp.Expr:
    """Where a (1 wheel of Robot 1, 1 wheel of Robot 2) pattern loses rank, from Bbar by hand:
    det = -(+/-) b1/r1 * (d +/- b2 tan(phi)) / (d r2): right wheel of Robot 2 -> tan = -d/b2."""
    return -d / b2 if pattern[2] == 1 else d / b2


def test_redundancy_table_classes(nominal):
    table = nominal.redundancy
    assert len(table) == 16 and len({r.sigma for r in table}) == 16, "expected the 16 distinct patterns"
    got = {cls: {r.sigma for r in table if r.compensable == cls} for cls in ("always", "generic", "never")}
    counts = {k: len(v) for k, v in got.items()}
    assert counts == {"always": 6, "generic": 4, "never": 6}, f"class sizes {counts}, table {got}"
    assert got == EXPECTED, f"classification differs from Remark 1: {got}"
    for r in table:
        expected_rank = min(2, sum(r.sigma)) if r.sigma != (0, 0, 1, 1) else 1
        assert r.generic_rank == expected_rank, f"{r.sigma}: generic rank {r.generic_rank} != {expected_rank}"
        if r.compensable == "always":
            assert r.singular_set == "", f"{r.sigma}: 'always' with a singular set {r.singular_set!r}"


def test_redundancy_singular_sets(nominal):
    for r in nominal.redundancy:
        if r.compensable != "generic":
            continue
        lhs, _, rhs = r.singular_set.partition(" = ")
        assert lhs == "tan(theta1 - theta2)" and " or " not in rhs, (
            f"{r.sigma}: singular set {r.singular_set!r}"
        )
        value = sp.sympify(rhs, locals={"d": d, "b2": b2, "b1": b1})
        assert sp.simplify(value - _singular_tan(r.sigma)) == 0, (
            f"{r.sigma}: singular set {r.singular_set!r}, "
            f"expected tan(theta1 - theta2) = {_singular_tan(r.sigma)}"
        )


def test_redundancy_ranks_numerically(nominal, lam, rng):
    """rank(Bbar sigma) at random configurations and at tan(theta1 - theta2) = +/- d/b2."""
    table = {r.sigma: r for r in nominal.redundancy}
    for _ in range(25):
        p = random_parameters(rng)
        p_d, p_b2 = p[PARAMETERS.index(d)], p[PARAMETERS.index(b2)]
        phi_star = np.arctan(p_d / p_b2)  # atan(d / b2), inside (0, pi/2)
        qv = random_q(rng, max_phi=1.5)
        phi = qv[3] - qv[2]
        if min(abs(phi - phi_star), abs(phi + phi_star)) < 0.05:
            continue
        Bb = np.asarray(lam["Bbar"](qv, p), float)
        for sigma, r in table.items():
            rk = _rank(Bb @ np.diag(sigma))
            want = r.generic_rank
            assert rk == want, f"{sigma} ({r.compensable}): rank {rk} != {want} at q={qv}, p={p}"
        # At the two singular angles: generic patterns drop to rank 1, 'always' stay at 2.
        for sign in (1.0, -1.0):
            qs = qv.copy()
            qs[3] = qs[2] + sign * phi_star
            Bb = np.asarray(lam["Bbar"](qs, p), float)
            for sigma, r in table.items():
                rk = _rank(Bb @ np.diag(sigma))
                if r.compensable == "generic":
                    where = float(_singular_tan(sigma).subs({d: p_d, b2: p_b2}))
                    drops = np.isclose(sign * p_d / p_b2, where)
                    want = 1 if drops else 2
                elif r.compensable == "never":
                    # a lone Robot-2 wheel has a zero column there: rank may drop below generic
                    assert rk <= r.generic_rank < 2, f"{sigma} (never): rank {rk} at q={qs}, p={p}"
                    continue
                else:
                    want = 2
                assert rk == want, (
                    f"{sigma} ({r.compensable}): rank {rk} != {want} at tan(theta1 - theta2) = "
                    f"{sign:+.0f} d/b2 (q={qs}, p={p})"
                )


def test_all_patterns_enumerated(nominal):
    assert {r.sigma for r in nominal.redundancy} == set(itertools.product((0, 1), repeat=4))
    assert nominal.redundancy[0].sigma == (1, 1, 1, 1), "the fault-free pattern should come first"
