"""Compare each equation the paper prints (derivation.paper) with what the derivation gives.

A record is ``verified`` (the printed item equals the derived one), ``erratum`` (the printed
item is inconsistent with the rest of the paper; ``detail`` names the consistent form and
the evidence) or ``failed`` (the derivation disagrees and nothing in the paper explains it).
Every status comes from a comparison made here: symbolically (``is_zero`` of the
difference) where SymPy manages it, else at random points with NumPy; ``detail`` says which.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from . import model as mdl
from . import paper as P
from .constraints import link_point_speed
from .derive import Derived, derive
from .kinematic import total_derivative, tracking_errors
from .symbolic import is_zero, phi

N_POINTS = 64  # random points of a numerical comparison
RTOL = 1e-9  # |printed - derived| <= RTOL * max(1, |printed|, |derived|)
SEED = 20170627
STATUSES = ("verified", "erratum", "failed")


@dataclass(frozen=True)
class Record:
    id: str
    equation: str
    status: str  # "verified" | "erratum" | "failed"
    detail: str

    def as_dict(self) -> dict[str, str]:
        return asdict(self)


def _ok(good: bool) -> str:
    return "verified" if good else "failed"


# --- numerical evaluation ------------------------------------------------------------------
class _Points:
    """Random values for every symbol, drawn on first use, on the admissible set:
    |theta1 - theta2| < 1.2, |e_theta| < 1.2, v_d in (0.3, 2), parameters in (0.2, 2)."""

    def __init__(self, n: int, rng: np.random.Generator):
        self.n, self.rng = n, rng
        th2 = rng.uniform(-np.pi, np.pi, n)
        self.vals: dict[sp.Symbol, np.ndarray] = {
            mdl.theta2: th2,
            mdl.theta1: th2 + rng.uniform(-1.2, 1.2, n),
            mdl.theta_d: th2 - rng.uniform(-1.2, 1.2, n),
            mdl.v_d: rng.uniform(0.3, 2.0, n),
        }

    def __getitem__(self, s: sp.Symbol) -> np.ndarray:
        if s not in self.vals:
            lo = 0.2 if s.is_positive else -2.0
            self.vals[s] = self.rng.uniform(lo, 2.0, self.n)
        return self.vals[s]

    def value(self, expr) -> np.ndarray:
        """Values of a scalar or matrix expression, shape (entries, n)."""
        entries = list(expr) if isinstance(expr, sp.MatrixBase) else [expr]
        out = np.empty((len(entries), self.n))
        for i, e in enumerate(entries):
            e = sp.sympify(e)
            syms = sorted(e.free_symbols, key=str)
            f = sp.lambdify(syms, e, "numpy")
            out[i] = np.broadcast_to(np.asarray(f(*[self[s] for s in syms]), dtype=float), (self.n,))
        return out


_EPS = sp.Symbol("epsilon", real=True)  # e_theta = theta2 - theta_d
#: A change of variables (theta_d, theta2, theta1) -> (theta_d, e_theta, theta1 - theta2); being
#: invertible it keeps zero-ness, and simplification in the relative angles is much faster.
_RELATIVE = {mdl.theta1: mdl.theta_d + _EPS + phi, mdl.theta2: mdl.theta_d + _EPS}


def _symbolic_zero(expr) -> bool:
    """derivation.symbolic.is_zero, in the relative angles when the reference angle appears."""
    if mdl.theta_d in expr.free_symbols:
        expr = expr.xreplace(_RELATIVE)
    return is_zero(expr)


def _max_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.maximum(np.abs(a), np.abs(b)))))


class _Checker:
    """The derived quantities, the map from paper symbols to them, and the comparisons."""

    def __init__(self, dv: Derived):
        self.dv = dv
        S = self.S = dv["S"]
        err = tracking_errors()
        self.e = {"x": err["e_x"], "y": err["e_y"], "theta": err["e_theta"]}
        self.zdot = total_derivative(dv["z"], S)
        self.model_of = {  # paper symbol -> derived expression in q, eta and the reference
            P.v1: link_point_speed(),
            P.e_x: self.e["x"], P.e_y: self.e["y"], P.e_theta: self.e["theta"],
            P.e_x_dot: total_derivative(self.e["x"], S),
            P.e_y_dot: total_derivative(self.e["y"], S),
            P.e_theta_dot: total_derivative(self.e["theta"], S),
            mdl.theta2dot: (S * mdl.eta)[2], mdl.theta1dot: (S * mdl.eta)[3],
            P.alpha1: dv["alpha"][0], P.alpha2: dv["alpha"][1],
            **dict(zip((P.z1, P.z2, P.z3, P.z4), dv["z"], strict=True)),
        }
        self.pts = _Points(N_POINTS, np.random.default_rng(SEED))

    def to_model(self, expr):
        """Replace the paper symbols (e_x, z_i, alpha_i, ...) by the derived expressions."""
        return sp.sympify(expr).xreplace(self.model_of)

    def agree(self, printed, derived, symbolic: bool = True) -> tuple[bool, str]:
        """Numerically at random points first; then, if asked and they agree, symbolically."""
        p = sp.Matrix([printed]) if not isinstance(printed, sp.MatrixBase) else printed
        q = sp.Matrix([derived]) if not isinstance(derived, sp.MatrixBase) else derived
        if p.shape != q.shape:
            return False, f"shape {p.shape} printed, {q.shape} derived"
        err = _max_err(self.pts.value(p), self.pts.value(q))
        if err > RTOL:
            return False, f"differs numerically (max rel. error {err:.2e} at {N_POINTS} random points)"
        if symbolic and _symbolic_zero(p - q):
            return True, "symbolically (is_zero of the difference)"
        how = "" if not symbolic else "; symbolic simplification inconclusive"
        return True, f"numerically at {N_POINTS} random points (max rel. error {err:.1e}){how}"

    def match(self, rid: str, equation: str, printed, derived, symbolic: bool = True,
              note: str = "") -> Record:
        good, how = self.agree(printed, derived, symbolic)
        text = ("printed = derived, " if good else "printed != derived: ") + how
        return Record(rid, equation, _ok(good), text + (f". {note}" if note else ""))

    def erratum(self, rid: str, equation: str, printed, derived, corrected: str,
                evidence: list[tuple[str, bool]], symbolic: bool = True) -> Record:
        """``printed`` vs ``derived``; if they differ, an erratum when all evidence holds."""
        good, how = self.agree(printed, derived, symbolic)
        if good:
            return Record(rid, equation, "verified", f"printed = derived, {how}")
        ev = "; ".join(f"{text} [{'yes' if ok else 'NO'}]" for text, ok in evidence)
        status = "erratum" if all(ok for _, ok in evidence) else "failed"
        return Record(rid, equation, status, f"printed != derived ({how}). Consistent form: "
                      f"{corrected}. Evidence: {ev}")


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
                 f"ones but not transcribable); derived: {rest}")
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


# --- 2.6 and 3.1: reference, tracking errors, z coordinates, Appendices A-C --------------------
def _tracking(c: _Checker) -> Iterator[Record]:
    yield c.match("eq22-24", "(22)-(24) reference unicycle", sp.Matrix(list(P.EQ22_24.values())),
                  sp.Matrix([mdl.REF_RATES[s] for s in P.EQ22_24]))
    err = tracking_errors()
    yield c.match("eq25-27", "(25)-(27) e_tilde, T_e and e = T_e e_tilde",
                  sp.Matrix.vstack(P.EQ25_E_TILDE, P.EQ26_T_E.reshape(9, 1)),
                  sp.Matrix.vstack(err["e_tilde"], err["T_e"].reshape(9, 1)))
    yield c.match("eq26-det", "(26) det[T_e] = 1", sp.simplify(P.EQ26_T_E.det()), P.EQ26_DET)
    yield c.match("appA-A1-A3", "(A1)-(A3) e_x, e_y, e_theta", sp.Matrix([P.EQ_A1, P.EQ_A2, P.EQ_A3]),
                  sp.Matrix([c.e["x"], c.e["y"], c.e["theta"]]))
    S = c.S
    edot = {k: total_derivative(v, S) for k, v in c.e.items()}
    for rid, eq, printed, key in (("eq28", "(28) e_x_dot", P.EQ28, "x"),
                                  ("eq29", "(29) e_y_dot", P.EQ29, "y"),
                                  ("eq30", "(30) e_theta_dot", P.EQ30, "theta")):
        yield c.match(rid, eq, c.to_model(printed), edot[key])
    for i, line in enumerate(P.EQ_A4_EX, 1):
        yield c.match(f"appA-A4-ex-{i}", f"(A4) e_x_dot, line {i}", c.to_model(line), edot["x"])
    bad = mdl.v_d * (sp.sin(mdl.theta_d) * sp.cos(mdl.theta_d) - sp.sin(mdl.theta_d) * sp.sin(mdl.theta_d))
    fixed = mdl.v_d * (sp.sin(mdl.theta_d) * sp.cos(mdl.theta_d) - sp.cos(mdl.theta_d) * sp.sin(mdl.theta_d))
    lines_ok = [c.agree(c.to_model(P.EQ_A4_EY[i]), edot["y"])[0] for i in (0, 2)]
    corrected = P.EQ_A4_EY[1] - bad + fixed
    yield c.match("appA-A4-ey-1", "(A4) e_y_dot, line 1", c.to_model(P.EQ_A4_EY[0]), edot["y"])
    yield c.erratum(
        "appA-A4-ey-2", "(A4) e_y_dot, line 2", P.EQ_A4_EY[1], edot["y"],
        "the v_d term is v_d(sin theta_d cos theta_d - cos theta_d sin theta_d) = 0, not "
        "v_d(sin theta_d cos theta_d - sin theta_d sin theta_d) (printed, or an OCR slip)",
        [("line 1 (the v_d cos/sin theta_d terms of which give exactly this) = derived", lines_ok[0]),
         ("line 3 = (29), which has no v_d term, = derived", lines_ok[1]),
         ("the corrected line 2 = derived", c.agree(corrected, edot["y"])[0])])
    yield c.match("appA-A4-ey-3", "(A4) e_y_dot, line 3", c.to_model(P.EQ_A4_EY[2]), edot["y"])
    yield c.match("appA-A4-etheta", "(A4) e_theta_dot", P.EQ_A4_ETHETA, edot["theta"])


def _z_coordinates(c: _Checker) -> Iterator[Record]:
    dv, zd = c.dv, c.zdot
    yield c.match("eq31-34", "(31)-(34) z1..z4", c.to_model(P.EQ31_34), dv["z"])
    alpha1 = dv["alpha"][0]
    printed35 = c.to_model(P.EQ35_ALPHA1)
    row1 = (P.APPC_T_ALPHA[0, :] * mdl.eta)[0] + P.APPC_F_ALPHA[0]
    with_printed = c.to_model(P.EQ36_39[0].xreplace({P.alpha1: P.EQ35_ALPHA1}))
    yield c.erratum(
        "eq35-alpha1", "(35) alpha1 = v_d cos(e_theta) - v_d", printed35, alpha1,
        "alpha1 = v2 cos(e_theta) - v_d (typo v_d for v2)",
        [("Appendix C states alpha1 = v2 cos e_theta - v_d, = derived",
          c.agree(c.to_model(P.APPC_ALPHA1), alpha1)[0]),
         ("(C2) row 1, T_alpha11 v2 + T_alpha12 omega1 + f_alpha1 = cos(e_theta) v2 - v_d, = derived",
          c.agree(c.to_model(row1), alpha1)[0]),
         ("(36) holds with the corrected alpha1", c.agree(c.to_model(P.EQ36_39[0]), zd[0])[0]),
         ("(36) fails with the printed alpha1", not c.agree(with_printed, zd[0], symbolic=False)[0])])
    yield c.match("eq35-alpha2", "(35) alpha2 = z4_dot", dv["alpha"][1], zd[3])
    note = "alpha1 = v2 cos(e_theta) - v_d (see eq35-alpha1)"
    for i, rid in enumerate(("eq36", "eq37", "eq38", "eq39")):
        yield c.match(rid, f"({36 + i}) z{i + 1}_dot", c.to_model(P.EQ36_39[i]), zd[i], note=note)
    for i, line in enumerate(P.EQ_B1, 1):
        yield c.match(f"appB-B1-{i}", f"(B1) z3_dot, line {i}", c.to_model(line), zd[2],
                      note=note if i >= 4 else "")


def _appendix_c(c: _Checker) -> Iterator[Record]:
    dv, z4dot = c.dv, c.zdot[3]
    for i, form in enumerate(P.EQ_C1, 1):
        yield c.match(f"appC-C1-{i}", f"(C1) z4_dot, form {i}", c.to_model(form), z4dot)
    yield c.match("appC-alpha1", "App. C: alpha1 = v2 cos(e_theta) - v_d", c.to_model(P.APPC_ALPHA1),
                  dv["alpha"][0])
    for (i, j), name in np.ndenumerate(np.array([["Talpha11", "Talpha12"], ["Talpha21", "Talpha22"]])):
        yield c.match(f"appC-{name}", f"(C2) {name.replace('alpha', '_alpha')}",
                      c.to_model(P.APPC_T_ALPHA[i, j]), dv["T_alpha"][i, j])
    for i in range(2):
        yield c.match(f"appC-falpha{i + 1}", f"(C2) f_alpha{i + 1}", c.to_model(P.APPC_F_ALPHA[i]),
                      dv["f_alpha"][i])
    yield c.match("eq40", "(40) alpha = T_alpha eta + f_alpha", dv["T_alpha"] * mdl.eta + dv["f_alpha"],
                  dv["alpha"])
    e_th, link = c.e["theta"], mdl.theta1 - mdl.theta2
    yield c.match("eq40-det", "(40) T_alpha nonsingular when cos(e_theta), cos(theta1 - theta2) != 0",
                  dv["T_alpha"].det(), 1 / (mdl.d * sp.cos(e_th) ** 2 * sp.cos(link) ** 2),
                  note="det T_alpha = 1/(d cos^2(e_theta) cos^2(theta1 - theta2))")
    T, f = dv["T_alpha"], dv["f_alpha"]
    yield c.match("eq43", "(43) alpha - alpha_c = T_alpha eta_e", dv["alpha"] - dv["alpha_c"],
                  T * (mdl.eta - dv["eta_c"]), symbolic=False,
                  note="alpha_c from (44)-(45), eta_c from (46), all derived")
    yield c.match("eq44-45", "(44)-(45) alpha_c", c.to_model(P.EQ44_45), dv["alpha_c"])
    T_, ac, f_, ec = (c.pts.value(m) for m in (T, dv["alpha_c"], f, dv["eta_c"]))
    Tm = T_.T.reshape(-1, 2, 2)
    solved = np.linalg.solve(Tm, (ac - f_).T[..., None])[..., 0].T
    err = _max_err(solved, ec)
    yield Record("eq46", "(46) eta_c = T_alpha^-1 (alpha_c - f_alpha)", _ok(err <= RTOL),
                 f"derived eta_c vs numpy.linalg.solve(T_alpha, alpha_c - f_alpha) at {N_POINTS} random "
                 f"points: max rel. error {err:.1e}")


# --- 3.1.2 and 3.2: Lyapunov functions (47)-(49), (53)-(55) -------------------------------------
def _lyapunov(c: _Checker) -> Iterator[Record]:
    z = (P.z1, P.z2, P.z3, P.z4)
    v1dot = sum((sp.diff(P.EQ47_V1, zi) * P.EQ36_39[i] for i, zi in enumerate(z)), sp.S.Zero)
    split = {P.alpha1: P.alpha_c1 + P.alpha_e1, P.alpha2: P.alpha_c2 + P.alpha_e2}
    n1 = "in the symbols z_i, alpha_i; reference: grad V1 (47) . (36)-(39)"
    yield c.match("eq48-1", "(48) V1_dot, form 1", P.EQ48[0], v1dot, note=n1)
    yield c.match("eq48-2", "(48) V1_dot, form 2", P.EQ48[1], v1dot, note=n1)
    yield c.match("eq48-3", "(48) V1_dot, form 3 (alpha = alpha_c + alpha_e)", P.EQ48[2],
                  v1dot.xreplace(split), note=n1)
    V1 = c.to_model(P.EQ47_V1)
    yield c.match("eq48-model", "(48) V1_dot along the derived model", total_derivative(V1, c.S),
                  c.to_model(P.EQ48[1]), symbolic=False,
                  note="d/dt of V1(z(q)) along qdot = S eta vs form 2 with the derived z, alpha")
    ae = P.T_alpha_g * P.eta_e_g
    sub49 = {P.alpha_c1: P.EQ44_45[0], P.alpha_c2: P.EQ44_45[1], P.alpha_e1: ae[0], P.alpha_e2: ae[1]}
    yield c.match("eq49", "(49) V1_dot with (44), (45), (43)", P.EQ49, P.EQ48[2].xreplace(sub49),
                  note="T_alpha, eta_e generic 2x2 / 2x1 symbols")
    u = sp.Matrix(sp.symbols("u1:5", real=True))
    v2dot = P.EQ49 + (P.eta_e_g.T * P.eq51_eta_e_dot(u))[0]  # (53): V2_dot = V1_dot + eta_e^T eta_e_dot
    forms = P.eq54(u)
    for i, form in enumerate(forms, 1):
        yield c.match(f"eq54-{i}", f"(54) V2_dot, form {i}", form, v2dot,
                      note="generic symbols; reference (49) + eta_e^T (51)")
    G = P.G_g
    G_pinv = G.T * (G * G.T).inv()  # a right inverse: G G^+ = I_2
    v2dot_matched = forms[1].xreplace(dict(zip(u, P.eq52_u(G_pinv), strict=True)))
    yield c.match("eq55", "(55) V2_dot with (52), matched case", v2dot_matched, P.EQ55,
                  note="generic M1bar^-1 M2bar, M1bar^-1 Ebar, T_alpha, eta_c_dot and a generic 2x4 "
                  "M1bar^-1 Bbar sigma with (52)'s right inverse G^T (G G^T)^-1")
    yield _eq55_model(c)


def _eq55_model(c: _Checker) -> Record:
    """(55) end to end with the derived model: u from (52), eta_dot from (50)."""
    dv, pts, n = c.dv, c.pts, N_POINTS
    M1 = pts.value(dv["M1bar"]).T.reshape(n, 2, 2)
    Bb = pts.value(dv["Bbar"]).T.reshape(n, 2, 4)
    M2eta_E = pts.value(dv["M2bar"] * mdl.eta + dv["Ebar"]).T  # (n, 2)
    eta_e = pts.value(mdl.eta - dv["eta_c"]).T
    ecdot = pts.value(dv["eta_c_dot"]).T
    Ta = pts.value(dv["T_alpha"]).T.reshape(n, 2, 2)
    f_eta = pts.value(c.to_model(P.F_ETA)).T
    k4 = pts[P.k4]
    V1dot = pts.value(total_derivative(c.to_model(P.EQ47_V1), c.S))[0]
    eta_e_of = dict(zip(P.eta_e_g, mdl.eta - dv["eta_c"], strict=True))
    target = pts.value(c.to_model(P.EQ55.xreplace(eta_e_of)))[0]
    worst, used = 0.0, 0
    for row in dv.redundancy:
        if row.generic_rank < 2:
            continue
        sig = np.array(row.sigma, dtype=float)
        G = np.linalg.solve(M1, Bb * sig)  # M1bar^-1 Bbar sigma
        keep = np.linalg.cond(G) < 1e6
        w = (-k4[:, None] * eta_e - np.einsum("nji,nj->ni", Ta, f_eta)
             + np.linalg.solve(M1, M2eta_E[..., None])[..., 0] + ecdot)
        u = np.einsum("nij,nj->ni", np.linalg.pinv(G), w)  # (52)
        etadot = np.linalg.solve(M1, (np.einsum("nij,nj->ni", Bb, sig * u) - M2eta_E)[..., None])[..., 0]
        V2dot = V1dot + np.einsum("ni,ni->n", eta_e, etadot - ecdot)
        worst = max(worst, _max_err(V2dot[keep], target[keep]))
        used += 1
    return Record("eq55-model", "(55) V2_dot along the derived model, matched case", _ok(worst <= 1e-7),
                  f"for each of the {used} patterns of generic rank 2: u from (52) (numpy pinv), eta_dot "
                  f"from (50) with the derived M1bar, M2bar, Ebar, Bbar and eta_c_dot, V2_dot = dV1/dt + "
                  f"eta_e^T eta_e_dot vs (55) at {n} random points (cond < 1e6): max rel. error {worst:.1e}")


# --- 4.1 simulation conditions ------------------------------------------------------------------
_SIDE_CLAUSES: tuple[Callable[[frozenset], bool], ...] = (
    lambda f: len(f) == 0,
    lambda f: len(f) == 1,
    lambda f: len(f) == 2 and {w[0] for w in f} == {"1", "2"} and len({w[1] for w in f}) == 1,
    lambda f: len(f) == 2 and {w[0] for w in f} == {"1", "2"} and len({w[1] for w in f}) == 2,
    lambda f: f == {"2r", "2l"},
)


WHEELS = ("1r", "1l", "2r", "2l")


def _failed(sigma) -> frozenset:
    return frozenset(n for n, s in zip(WHEELS, sigma, strict=True) if s == 0)


def _simulation(c: _Checker) -> Iterator[Record]:
    got = {k: P.SEC41_PARAMETERS[k] for k in mdl.PAPER_PARAMETERS}
    yield Record("sec4.1-parameters", "Sec. 4.1 physical parameters", _ok(got == mdl.PAPER_PARAMETERS),
                 f"printed {P.SEC41_PARAMETERS} = model.PAPER_PARAMETERS: {got == mdl.PAPER_PARAMETERS}")
    yield _inertia_unit(c)
    t = P.t
    X = sp.sqrt(sp.Rational("1.8225")) / sp.Rational("0.15") * sp.sin(sp.Rational("0.15") * t)
    Y = sp.sqrt(sp.Rational("1.265625")) / sp.Rational("0.075") * sp.sin(sp.Rational("0.075") * t)
    Xd, Yd, Xdd, Ydd = X.diff(t), Y.diff(t), X.diff(t, 2), Y.diff(t, 2)
    eight = f"x' = {X}, y' = {Y}"
    yield c.match("sec4.1-vd", "Sec. 4.1 v_d", P.SEC41_V_D**2, Xd**2 + Yd**2,
                  note=f"v_d^2 = x'_dot^2 + y'_dot^2 for the figure eight {eight}")
    yield c.match("sec4.1-omegad", "Sec. 4.1 omega_d = (f_wd1 - f_wd2)/v_d^2", P.SEC41_OMEGA_D,
                  (Xd * Ydd - Yd * Xdd) / (Xd**2 + Yd**2),
                  note="omega_d = (x'_dot y'_ddot - y'_dot x'_ddot)/(x'_dot^2 + y'_dot^2): the heading "
                  "rate of the same figure eight")
    yield _vd_nonzero()
    yield _reference_path(X, Y)
    for case in P.SEC41_FAILURES:
        yield _wording(case)
    matrix_sets = [_failed(cs.sigma) for cs in P.SEC41_FAILURES]
    word_sets = [frozenset(cs.worded_failed) for cs in P.SEC41_FAILURES]
    hold = [pred(f) for pred, f in zip(_SIDE_CLAUSES, matrix_sets, strict=True)]
    worded = [pred(f) for pred, f in zip(_SIDE_CLAUSES, word_sets, strict=True)]
    clauses = zip(P.SEC41_SENTENCE, hold, strict=True)
    yield Record("sec4.1-sentence", "Sec. 4.1 sentence after the failure list", _ok(all(hold)),
                 "clauses vs the printed matrices: "
                 + "; ".join(f"sigma({i}) '{cl}': {h}" for i, (cl, h) in enumerate(clauses, 1))
                 + f". (Against the wording instead: {worded}.)")
    table = {r.sigma: r for r in c.dv.redundancy}
    kinds = [table[cs.sigma].compensable for cs in P.SEC41_FAILURES]
    listing = ", ".join(f"sigma({cs.index}) {k}" for cs, k in zip(P.SEC41_FAILURES, kinds, strict=True))
    status = ("verified" if all(k == "always" for k in kinds)
              else "erratum" if "never" not in kinds else "failed")
    where = sorted({table[cs.sigma].singular_set for cs in P.SEC41_FAILURES} - {""})
    yield Record("sec4.1-sigmas-compensable", "Sec. 4.1: the five patterns satisfy (21)", status,
                 f"derived: {listing}. Consistent form: the 'generic' ones satisfy (21) except where "
                 f"{' or '.join(where) or '-'} (same qualification as remark1-cross-pairs)")
    yield _initial_conditions()


def _inertia_unit(c: _Checker) -> Record:
    """Units of the printed parameters, checked on the entry M[2,2] = m2 a2^2 + m1 d^2 + Im2 of (16)."""
    units = [term.xreplace(P.SEC41_UNITS) for term in sp.Add.make_args(P.EQ16_M[2, 2])]
    consistent = len({sp.simplify(u) for u in units}) == 1
    if consistent:
        return Record("sec4.1-inertia-unit", "Sec. 4.1 unit of I_m1, I_m2", "verified", f"terms: {units}")
    fixed = {**P.SEC41_UNITS, mdl.Im1: P.kg * P.meter**2, mdl.Im2: P.kg * P.meter**2}
    ok = len({term.xreplace(fixed) for term in sp.Add.make_args(P.EQ16_M[2, 2])}) == 1
    return Record("sec4.1-inertia-unit", "Sec. 4.1 unit of I_m1, I_m2", "erratum" if ok else "failed",
                  f"printed 'kg/m^2'; the terms of M[2,2] = m2 a2^2 + m1 d^2 + Im2 in (16) then have units "
                  f"{units}. Consistent form: kg m^2 (a moment of inertia), which makes every term "
                  f"kg m^2: {ok}")


def _vd_nonzero() -> Record:
    """Assumption 1 (v_d != 0) for the Section 4.1 reference."""
    t, cc = P.t, sp.Symbol("c", nonnegative=True)  # cc = cos^2(0.075 t)
    v2_of_c = sp.Rational("1.8225") * (2 * cc - 1) ** 2 + sp.Rational("1.265625") * cc
    same = is_zero(sp.expand_trig((P.SEC41_V_D**2 - v2_of_c.subs(cc, sp.cos(sp.Rational("0.075") * t) ** 2))
                                  .subs(t, 2 * sp.Symbol("s") / sp.Rational("0.15"))))
    c_star = sp.solve(sp.diff(v2_of_c, cc), cc)[0]
    vmin = float(sp.sqrt(v2_of_c.subs(cc, c_star)))
    f = sp.lambdify(t, P.SEC41_V_D, "numpy")
    grid = np.linspace(0.0, P.SEC41_HORIZON, 200001)
    i = int(np.argmin(f(grid)))
    res = minimize_scalar(f, bounds=(grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]), method="bounded",
                          options={"xatol": 1e-10})
    good = same and 0 <= c_star <= 1 and vmin > 0 and abs(res.fun - vmin) < 1e-8
    return Record("sec4.1-vd-nonzero", "Sec. 4.1 / Assumption 1: v_d != 0", _ok(good),
                  "with c = cos^2(0.075 t), cos(0.15 t) = 2c - 1 and v_d^2 = 1.8225 (2c - 1)^2 + 1.265625 c "
                  f"(identity checked symbolically: {same}); v_d = 0 would need c = 0 and 2c - 1 = 0 at once "
                  f"(cos(0.075 t) = 0 forces cos(0.15 t) = -1). Minimum at c = {float(c_star):.6f}: v_d = "
                  f"{vmin:.6f} m/s; numerically over [0, {P.SEC41_HORIZON:g}] s: {res.fun:.6f} m/s at "
                  f"t = {res.x:.3f} s")


def _reference_path(X: sp.Expr, Y: sp.Expr) -> Record:
    """(22)-(24) integrated from x_d(0) = y_d(0) = theta_d(0) = 0 vs the rotated figure eight."""
    t = P.t
    vd = sp.lambdify(t, P.SEC41_V_D, "numpy")
    wd = sp.lambdify(t, P.SEC41_OMEGA_D, "numpy")
    sol = solve_ivp(lambda s, z: [vd(s) * np.cos(z[2]), vd(s) * np.sin(z[2]), wd(s)],
                    (0.0, P.SEC41_HORIZON), list(P.SEC41_REF_INITIAL), method="DOP853",
                    rtol=1e-12, atol=1e-12, t_eval=np.linspace(0.0, P.SEC41_HORIZON, 5001))
    Xd, Yd = sp.lambdify(t, X.diff(t), "numpy"), sp.lambdify(t, Y.diff(t), "numpy")
    beta = float(np.arctan2(Yd(0.0), Xd(0.0)))
    Xf, Yf = sp.lambdify(t, X, "numpy")(sol.t), sp.lambdify(t, Y, "numpy")(sol.t)
    cb, sb = np.cos(-beta), np.sin(-beta)
    pos = np.hypot(sol.y[0] - (cb * Xf - sb * Yf), sol.y[1] - (sb * Xf + cb * Yf)).max()
    head = np.abs(sol.y[2] - (np.unwrap(np.arctan2(Yd(sol.t), Xd(sol.t))) - beta)).max()
    good = sol.success and pos < 1e-6 and head < 1e-6
    return Record("sec4.1-reference-path", "Sec. 4.1 x_d, y_d, theta_d from (22)-(24)", _ok(good),
                  f"solve_ivp (DOP853, rtol = atol = 1e-12) on [0, {P.SEC41_HORIZON:g}] s vs the figure "
                  f"eight x' = 9 sin(0.15t), y' = 15 sin(0.075t) rotated by -atan2(1.125, 1.35) = "
                  f"{np.degrees(-beta):.2f} deg (theta_d(0) = 0): max position deviation {pos:.1e} m, "
                  f"max heading deviation {head:.1e} rad")


def _names(failed: frozenset) -> str:
    return ", ".join(f"tau_{w}" for w in WHEELS if w in failed) or "none"


def _wording(case: P.FailureCase) -> Record:
    rid, eq = f"sec4.1-sigma{case.index}-wording", f"Sec. 4.1 sigma({case.index}): '{case.wording}'"
    by_matrix, worded = _failed(case.sigma), frozenset(case.worded_failed)
    if by_matrix == worded:
        return Record(rid, eq, "verified", f"diag{list(case.sigma)}: failed {_names(by_matrix)} = wording")
    partner = [o for o in P.SEC41_FAILURES
               if frozenset(o.worded_failed) == by_matrix and _failed(o.sigma) == worded]
    clause_ok = _SIDE_CLAUSES[case.index - 1](by_matrix)
    status = "erratum" if partner and clause_ok else "failed"
    swap = f"the wording of sigma({partner[0].index})" if partner else "no other line's wording"
    return Record(rid, eq, status,
                  f"the matrix diag{list(case.sigma)} means {_names(by_matrix)} failed, the wording names "
                  f"{_names(worded)}. Consistent form: '{_names(by_matrix)} fail', which is {swap} (the "
                  f"wordings are swapped); the sentence after the list "
                  f"('{P.SEC41_SENTENCE[case.index - 1]}') agrees with the matrix: {clause_ok}")


def _initial_conditions() -> Record:
    ic, g = P.SEC41_INITIAL, P.SEC41_GAINS
    link = abs(float(ic["theta1"] - ic["theta2"]))
    head = abs(float(ic["theta2"]) - P.SEC41_REF_INITIAL[2])
    good = link < np.pi / 2 and head < np.pi / 2 and all(v > 0 for v in g.values())
    return Record("sec4.1-initial-conditions", "Sec. 4.1 initial conditions and gains (Lemma 1)", _ok(good),
                  f"|theta1(0) - theta2(0)| = {np.degrees(link):.0f} deg < 90, |theta2(0) - theta_d(0)| = "
                  f"{np.degrees(head):.0f} deg < 90, gains {g} all > 0")


# --- entry points ---------------------------------------------------------------------------------
SECTIONS = (_kinematics, _dynamics, _redundancy, _tracking, _z_coordinates, _appendix_c, _lyapunov,
            _simulation)


def run_verification(dv: Derived | None = None) -> list[Record]:
    """Every comparison, in the order of the paper."""
    checker = _Checker(derive("nominal") if dv is None else dv)
    return [rec for section in SECTIONS for rec in section(checker)]


def format_table(records: list[Record]) -> str:
    """An aligned table (id, status, equation; detail wrapped below) and a summary line."""
    wid = max((len(r.id) for r in records), default=2)
    lines = [f"{'id':<{wid}}  {'status':<8}  equation", "-" * (wid + 60)]
    for r in records:
        lines.append(f"{r.id:<{wid}}  {r.status:<8}  {r.equation}")
        if r.status != "verified":
            lines += textwrap.wrap(r.detail, 108, initial_indent=" " * (wid + 12),
                                   subsequent_indent=" " * (wid + 12))
    lines.append("-" * (wid + 60))
    lines.append(summary_line(records))
    return "\n".join(lines)


def summary_line(records: list[Record]) -> str:
    """'N items: a verified, b erratum, c failed'."""
    counts = {s: sum(r.status == s for r in records) for s in STATUSES}
    return f"{len(records)} items: " + ", ".join(f"{counts[s]} {s}" for s in STATUSES)
