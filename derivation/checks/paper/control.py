"""Section 3 and Appendices A-C against the derivation: errors, z, alpha, T_alpha, Lyapunov."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import sympy as sp

from ...description import model as mdl
from ...laws.kinematic import total_derivative, tracking_errors
from ..records import N_POINTS, RTOL, Record, _Checker, _max_err, _ok, error_text
from . import equations as P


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
         ("the corrected line 2 = derived", c.agree(corrected, edot["y"])[0])], consistent=corrected)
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
                 f"points: max rel. error {error_text(err)}")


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
    yield c.match("eq55", "(55) V2_dot with (52), matched case", P.EQ55, v2dot_matched,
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
                  f"eta_e^T eta_e_dot vs (55) at {n} random points (cond < 1e6): max rel. error {error_text(worst)}")
