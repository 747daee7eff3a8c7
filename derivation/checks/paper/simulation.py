"""Section 4.1 against the derivation: parameters, reference, failure cases, initial state."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from ...description import model as mdl
from ...symbolic import is_zero
from ..records import Record, _Checker, _ok, error_text
from . import equations as P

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
                  f"{np.degrees(-beta):.2f} deg (theta_d(0) = 0): max position deviation {error_text(pos, 1e-8)} m, "
                  f"max heading deviation {error_text(head, 1e-8)} rad (the integrator's tolerance level)")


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
