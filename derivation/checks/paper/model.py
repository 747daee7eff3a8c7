"""Section 2 of the paper against the derivation: kinematics, constraints, dynamics, Remark 1."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import sympy as sp

from ...description import model as mdl
from ..records import N_POINTS, Record, _Checker, _ok
from . import equations as P


# --- 2.1-2.2 kinematics and constraints --------------------------------------------------
def _kinematics(c: _Checker) -> Iterator[Record]:
    S, eta = c.S, mdl.eta
    yield c.match("eq1", "(1) v2 = v1 cos(theta1 - theta2)", c.to_model(P.EQ1_V2), mdl.v2,
                  note="v1 = speed of P1 along Robot 1, from the derived kinematics")
    th2dot = (S * eta)[2]
    yield c.match("eq2-v1", "(2) theta2_dot = v1 sin(theta1 - theta2)/d",
                  c.to_model(P.EQ2_THETA2DOT_V1), th2dot)
    yield c.match("eq2-v2", "(2) theta2_dot = (v2/d) tan(theta1 - theta2)", P.EQ2_THETA2DOT_V2, th2dot)
    yield c.match("eq3-6", "(3)-(6) kinematic equations", P.EQ3_6_QDOT, S * eta)
    yield c.match("eq8-S", "(7)-(8) S(q)", P.EQ8_S, S)
    pts = mdl.points()
    yield c.match("sec2.2-P1-position", "Sec. 2.2 x1 = x + d cos(theta2), y1 = y + d sin(theta2)",
                  P.P1_POSITION, pts["P1"])
    vP1 = mdl.time_derivative(pts["P1"]).xreplace(dict(zip(mdl.qdot, S * eta, strict=True)))
    yield c.match("sec2.2-P1-velocity", "Sec. 2.2 x1_dot = v1 cos(theta1), y1_dot = v1 sin(theta1)",
                  c.to_model(P.P1_VELOCITY), vP1)
    x1dot, y1dot = mdl.time_derivative(P.P1_POSITION)
    yield c.match("eq9-11", "(9) with x1 = x + d cos(theta2) becomes (11)",
                  P.EQ9.xreplace({P.x1dot: x1dot, P.y1dot: y1dot}), P.EQ11)
    Aq = c.dv["A"] * mdl.qdot
    yield c.match("eq10", "(10) constraint of P2", P.EQ10, Aq[1], note="compared with row 2 of A(q) qdot")
    yield c.match("eq11", "(11) constraint of P1", P.EQ11, Aq[0], note="compared with row 1 of A(q) qdot")
    yield c.match("eq13-A", "(12)-(13) A(q)", P.EQ13_A, c.dv["A"])
    yield c.match("eq14", "(14) S^T A^T = 0 (printed S and A)", P.EQ8_S.T * P.EQ13_A.T, sp.zeros(2, 2))


_ILLEGIBLE = sp.Symbol("?")  # an entry of B (16) the OCR garbles, for typesetting


# --- 2.3 dynamics -----------------------------------------------------------------------------
def _spd(c: _Checker, M: sp.Matrix) -> tuple[bool, float]:
    vals = c.pts.value(M)  # (n*n, points)
    k = M.shape[0]
    mats = vals.T.reshape(-1, k, k)
    sym = np.max(np.abs(mats - mats.transpose(0, 2, 1)))
    lo = float(np.min(np.linalg.eigvalsh(mats)))
    return sym < 1e-12 and lo > 0, lo


def _dynamics(c: _Checker) -> Iterator[Record]:
    dv = c.dv
    yield c.match("eq16-E", "(16) E(q, qdot)", P.EQ16_E, dv["E"])
    yield c.match("eq16-M", "(16) M(q)", P.EQ16_M, dv["M"],
                  note="OCR prints M as two column blocks (columns 1-2, then 3-4); reassembled")
    idx = sorted(P.EQ16_B_LEGIBLE)
    printed = sp.Matrix([P.EQ16_B_LEGIBLE[i] for i in idx])
    good, how = c.agree(printed, sp.Matrix([dv["B"][i] for i in idx]))
    rest = ", ".join(f"B[{i},{j}] = {dv['B'][i, j]}" for i in range(4) for j in range(4)
                     if (i, j) not in P.EQ16_B_LEGIBLE)
    yield Record("eq16-B", "(16) B(q) (legible entries)", _ok(good),
                 f"legible entries B[0,0..3], B[3,2..3] = derived, {how}. The other entries are "
                 f"illegible in the OCR (fragments {P.EQ16_B_FRAGMENTS}, consistent with the derived "
                 f"ones but not transcribable); derived: {rest}",
                 sp.Matrix(4, 4, lambda i, j: P.EQ16_B_LEGIBLE.get((i, j), _ILLEGIBLE)), dv["B"])
    good, lo = _spd(c, P.EQ16_M)
    yield Record("eq15-M-spd", "(15) M(q) symmetric positive definite", _ok(good),
                 f"printed M symmetric, smallest eigenvalue {lo:.3g} > 0 at {N_POINTS} random points "
                 "(random positive parameters)")
    # (17)-(18): S^T (M qddot + E) with qddot = S eta_dot + Sdot eta, from the printed M, E, S.
    S = P.EQ8_S
    along = dict(zip(mdl.qdot, S * mdl.eta, strict=True))
    Sdot = mdl.time_derivative(S).xreplace(along)
    E_along = P.EQ16_E.xreplace(along)
    note = "printed M, E, S; Sdot = d/dt S along qdot = S eta"
    yield c.match("eq18-M1bar", "(18) M1bar = S^T M S", S.T * P.EQ16_M * S, dv["M1bar"], note=note)
    yield c.match("eq18-M2bar", "(18) M2bar = S^T M Sdot", S.T * P.EQ16_M * Sdot, dv["M2bar"], note=note)
    yield c.match("eq18-Ebar", "(18) Ebar = S^T E", S.T * E_along, dv["Ebar"], note=note)
    lhs = S.T * (P.EQ16_M * (S * mdl.eta_dot + Sdot * mdl.eta) + E_along)
    rhs = dv["M1bar"] * mdl.eta_dot + dv["M2bar"] * mdl.eta + dv["Ebar"]
    yield c.match("eq17", "(17) S^T(M qddot + E) = M1bar eta_dot + M2bar eta + Ebar", lhs, rhs,
                  symbolic=False, note="qddot = S eta_dot + Sdot eta; symbolically term by term in "
                  "eq18-M1bar, eq18-M2bar, eq18-Ebar")
    yield c.match("eq17-lambda", "(17) S^T A^T lambda = 0 eliminates lambda",
                  S.T * P.EQ13_A.T * P.LAMBDA, sp.zeros(2, 1))
    yield c.match("eq18-Bbar", "(18) Bbar = S^T B", S.T * dv["B"], dv["Bbar"],
                  note="printed S with the derived B (B is partly illegible)")
    good, lo = _spd(c, S.T * P.EQ16_M * S)
    yield Record("eq18-M1bar-spd", "(18) M1bar = S^T M S symmetric positive definite", _ok(good),
                 f"smallest eigenvalue {lo:.3g} > 0 at {N_POINTS} random points")


# --- 2.5 actuation redundancy: Remark 1 and (21) --------------------------------------------
def _paper_value(expr) -> float:
    return float(sp.sympify(expr).subs({getattr(mdl, k): v for k, v in mdl.PAPER_PARAMETERS.items()}))


def _sigma_min(Bbar: sp.Matrix, sigma, phi_value: float) -> float:
    """Smallest singular value of Bbar sigma at theta1 - theta2 = phi_value, paper parameters."""
    Bs = Bbar * sp.diag(*sigma)
    vals = {getattr(mdl, k): v for k, v in mdl.PAPER_PARAMETERS.items()}
    vals.update({mdl.theta2: 0.3, mdl.theta1: 0.3 + phi_value})
    M = np.array(Bs.subs(vals).evalf(), dtype=float)
    return float(np.linalg.svd(M, compute_uv=False)[-1])


def _singular_angles(row) -> list[float]:
    """theta1 - theta2 (rad) where a 'generic' pattern loses rank, paper parameters."""
    out = []
    for part in row.singular_set.split(" or "):
        rhs = sp.sympify(part.split("=")[1], locals={"d": mdl.d, "b2": mdl.b2, "b1": mdl.b1})
        out.append(float(np.arctan(_paper_value(rhs))))
    return out


def _redundancy(c: _Checker) -> Iterator[Record]:
    table = {r.sigma: r for r in c.dv.redundancy}
    Bbar = c.dv["Bbar"]
    labels = {"fault-free": "(i) fault free", "single": "(ii) one actuator fails",
              "robot2-pair": "(iii) both actuators of Robot 2 fail",
              "cross-pairs": "(iii) one actuator of each robot fails"}
    for group, sigmas in P.REMARK1_COMPENSABLE.items():
        kinds = {s: table[s].compensable for s in sigmas}
        listing = ", ".join(f"diag{list(s)}: {k}" for s, k in kinds.items())
        eq = f"Remark 1 {labels[group]}: compensable"
        if all(k == "always" for k in kinds.values()):
            yield Record(f"remark1-{group}", eq, "verified",
                         f"derived rank(Bbar sigma) = 2 on all of |theta1 - theta2| < pi/2 ({listing})")
            continue
        evidence, where, sets = [], [], sorted({table[s].singular_set for s in sigmas})
        for s, k in kinds.items():
            if k != "generic":
                evidence.append((f"diag{list(s)} {k}", False))
                continue
            for ang in _singular_angles(table[s]):
                smin, near = _sigma_min(Bbar, s, ang), _sigma_min(Bbar, s, ang + 0.05)
                good = abs(ang) < np.pi / 2 and smin < 1e-12 and near > 1e-3
                evidence.append((f"diag{list(s)}: {table[s].singular_set} ({np.degrees(ang):+.1f} deg), "
                                 f"sigma_min(Bbar sigma) = {smin:.0e} there, {near:.2f} at +0.05 rad", good))
                where.append(f"{np.degrees(ang):+.1f} deg")
        status = "erratum" if all(ok for _, ok in evidence) else "failed"
        yield Record(f"remark1-{group}", eq, status,
                     "printed: compensable, i.e. rank(Bbar sigma) = 2 as (21) demands 'for all sigma'; "
                     "derived: only generically. Consistent form: compensable except where "
                     f"{' or '.join(sets)} "
                     f"(theta1 - theta2 = {', '.join(sorted(set(where)))} with the Sec. 4.1 parameters), "
                     "inside the admissible |theta1 - theta2| < pi/2, so (21) must exclude that set. "
                     "Evidence (Sec. 4.1 parameters): "
                     + "; ".join(f"{t} [{'yes' if ok else 'NO'}]" for t, ok in evidence))
    s = P.REMARK1_NONCOMPENSABLE
    row = table[s]
    no_omega = all(Bbar[1, j] == 0 for j in range(4) if s[j])
    good = row.compensable == "never" and row.generic_rank == P.REMARK1_NONCOMPENSABLE_RANK and no_omega
    yield Record("remark1-robot1-pair", "Remark 1: both actuators of Robot 1 fail, rank(Bbar sigma) = 1",
                 _ok(good), f"derived diag{list(s)}: generic rank {row.generic_rank}, {row.compensable}; "
                 f"row omega1 of Bbar sigma is zero (no torque to control omega1): {no_omega}")
    few = [r for r in c.dv.redundancy if sum(r.sigma) < P.MIN_HEALTHY_WHEELS]
    listed = {s for g in P.REMARK1_COMPENSABLE.values() for s in g} | {s}
    covers = listed | {r.sigma for r in few} == set(table) and len(table) == 16
    good = all(r.compensable == "never" for r in few) and covers
    yield Record("remark1-fewer-than-two", "Sec. 2.5: at least two actuated wheels are needed",
                 _ok(good), f"the {len(few)} patterns with < 2 healthy wheels are derived 'never' "
                 f"(ranks {[r.generic_rank for r in few]}); with Remark 1's 11 listed patterns they "
                 f"cover all 16: {covers}")
