"""Zero dynamics of tracking P_N = (x, y) exactly with a two-robot chain (issue 9, item 4;
derivation only, not emitted).

The paper tracks P_2 (25)-(27).  Holding P_2 on the reference (22)-(24) exactly means

    theta_2 = theta_d,   v_2 = v_d,   theta_2_dot = omega_d,

and the third row of qdot = S(q) eta (7), S from the model's no-slip constraints
(constraints.py; for an offset hitch theta_2_dot = v_2 tan(phi)/d - e omega_1/(d cos phi))
then fixes omega_1.  What is left is the link angle phi = theta_1 - theta_2:

    phi_dot = omega_1 - omega_d = f(phi, v_d, omega_d, d, e)
            = (v_d sin(phi) - d omega_d cos(phi)) / e - omega_d          (e != 0),

:func:`tracking_zero_dynamics` solves the row with SymPy; nothing above is typed in.

Straight line (omega_d = 0): phi = 0 is an equilibrium and df/dphi there is v_d / e.

Circle (constant v_d, omega_d): f = 0 has the two roots SymPy's solve returns,
phi = -2 atan((v_d -+ r) / (omega_d (d - e))), r = sqrt(v_d^2 + (d^2 - e^2) omega_d^2); they exist
while r is real (always when |e| <= d).  df/dphi at each root is reduced exactly (half-angle
substitution, then modulo r^2 = v_d^2 + (d^2 - e^2) omega_d^2) to +-r / e.  The root that continues
the straight line (it tends to 0 as omega_d -> 0) has eigenvalue sign(v_d) r / e; the other has
|phi| > pi/2 (robot 1 turned round) and the opposite sign.

With e = 0 (the paper's hinge) omega_1 drops out of the row: tan(phi) = d omega_d / v_d is fixed
by the path, phi is algebraic, there are no zero dynamics (the chain is flat, flat_law.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..constraints.nonholonomic import kinematic_matrix
from ..description.chain import ChainModel, DescriptionError
from ..description.model import MODELS, omega_d, theta_d, v_d


@dataclass(frozen=True)
class CircleEquilibrium:
    phi: sp.Expr          # the root of f for constant v_d, omega_d
    eigenvalue: sp.Expr   # df/dphi there
    limit: dict[int, sp.Expr]  # sign(v_d) -> phi as omega_d -> 0 (mod 2 pi): 0 on the straight line, pi turned round


@dataclass(frozen=True)
class ZeroDynamics:
    model: str
    phi: sp.Symbol
    omega1: sp.Expr | None         # the omega_1 that keeps theta_2 = theta_d (None: e = 0)
    phi_dot: sp.Expr | None        # f(phi, v_d, omega_d, d, e) (None: e = 0, no zero dynamics)
    phi_algebraic: sp.Expr | None  # e = 0: phi as a function of the path
    eigenvalue: sp.Expr | None     # df/dphi at phi = 0, omega_d = 0
    circle: tuple[CircleEquilibrium, ...]
    conclusion: str


def _hold_p_n(model: ChainModel):
    """S(q) eta with theta_2 = theta_d, theta_1 = theta_d + phi, v_2 = v_d; checks P_2's rows."""
    if model.n_robots != 2:
        raise DescriptionError(f"model {model.name!r}: the zero dynamics are derived for two robots; this chain has "
                               f"{model.n_robots}")
    th2, th1, phi = model.q[2], model.q[3], model.phi[0]
    qd = (kinematic_matrix(model=model) * model.eta).subs(th1, theta_d + phi).subs(
        {th2: theta_d, model.eta[0]: v_d})
    assert sp.simplify(qd[0] - v_d * sp.cos(theta_d)) == 0 and sp.simplify(qd[1] - v_d * sp.sin(theta_d)) == 0
    return qd, phi


def _reduced_slope(fp: sp.Expr, phi: sp.Symbol, root: sp.Expr, r: sp.Symbol, r2: sp.Expr) -> sp.Expr:
    """fp at phi = root, reduced exactly: the half-angle forms in T = tan(root / 2), then modulo r^2 = r2."""
    T = sp.Dummy("T", real=True)
    half = {sp.cos(phi): (1 - T**2) / (1 + T**2), sp.sin(phi): 2 * T / (1 + T**2)}
    num, den = sp.fraction(sp.together(fp.subs(half).subs(T, sp.tan(root / 2))))
    conj = den.subs(r, -r)  # rationalise: multiply by the conjugate in r
    num, den = (sp.rem(sp.expand(a), r**2 - r2, r) for a in (num * conj, den * conj))
    return sp.factor(sp.cancel(num / den))


def _circle(f: sp.Expr, phi: sp.Symbol, e: sp.Symbol, d: sp.Symbol) -> tuple[CircleEquilibrium, ...]:
    r = sp.Symbol("r", positive=True)
    r2 = v_d**2 + (d**2 - e**2) * omega_d**2
    out = []
    for root in sp.solve(f, phi):
        root_r = root.subs(sp.sqrt(sp.expand(r2)), r).subs(sp.sqrt(r2), r)
        assert r in root_r.free_symbols, f"unexpected root {root}"
        slope = _reduced_slope(sp.diff(f, phi), phi, root_r, r, r2)
        limits = {}
        for sgn in (1, -1):  # phi as omega_d -> 0 with v_d of this sign, from the limit of tan(-phi / 2)
            V = sp.Symbol("V", positive=True)
            arg = sp.limit(sp.tan(-root / 2).subs(v_d, sgn * V), omega_d, 0, "+")
            assert arg == 0 or arg.has(sp.oo, -sp.oo), f"unexpected limit {arg}"
            limits[sgn] = sp.S.Zero if arg == 0 else sp.pi
        out.append(CircleEquilibrium(root_r.subs(r, sp.sqrt(r2)), slope.subs(r, sp.sqrt(r2)), limits))
    return tuple(out)


def _word(value: sp.Expr) -> str:
    return "unstable" if value > 0 else "stable" if value < 0 else "marginal"


def tracking_zero_dynamics(model: ChainModel | None = None) -> ZeroDynamics:
    """The zero dynamics of tracking P_2 exactly (see the module docstring), default offset-hitch."""
    model = MODELS["offset-hitch"] if model is None else model
    qd, phi = _hold_p_n(model)
    om1, d = model.eta[1], model.links[0].d.symbol
    row = qd[2] - omega_d  # theta_2_dot - omega_d = 0
    if sp.diff(row, om1) == 0:
        sols = [s for s in sp.solve(row, phi) if sp.simplify(s.subs({omega_d: 0})) == 0]
        text = (f"With the hinge on robot 1's axle (model {model.name!r}, e = 0) omega_1 does not enter "
                f"theta_2_dot = {sp.sstr(qd[2])}: holding P_2 on the path fixes phi = {sp.sstr(sols[0])}, "
                "an algebraic function of the path, so tracking P_2 leaves no zero dynamics (the chain is flat).")
        return ZeroDynamics(model.name, phi, None, None, sols[0], None, (), text)
    e = model.links[0].e.symbol
    omega1 = sp.simplify(sp.solve(row, om1)[0])
    f = sp.simplify(omega1 - omega_d)
    lam = sp.simplify(sp.diff(f, phi).subs({phi: 0, omega_d: 0}))
    circle = _circle(f, phi, e, d)
    fwd_pos = _word(lam.subs({v_d: 1, e: 1}))
    fwd_neg, bwd_pos = _word(lam.subs({v_d: 1, e: -1})), _word(lam.subs({v_d: -1, e: 1}))
    caster, advice = "", ""
    if fwd_pos == "unstable":
        caster = ": robot 1 ahead of the hinge is a caster with its wheel ahead of its pivot"
        advice = ("  An exact tracker of P_2 for the shipped forward runs with e > 0 would hold phi on an unstable "
                  "manifold; track a point of robot 1 instead (lookahead_law.py).")
    circ = "; ".join(f"for {'forward' if s > 0 else 'backward'} motion the one that tends to phi = 0 as omega_d -> 0 "
                     f"has eigenvalue {sp.sstr(c.eigenvalue)}" for s in (1, -1) for c in circle if c.limit[s] == 0)
    text = (f"Tracking P_2 exactly with a hinge offset e (model {model.name!r}) leaves the link angle phi as zero "
            f"dynamics, phi_dot = {sp.sstr(f)}, obtained from the no-slip row of S(q) with theta_2 = theta_d, "
            f"v_2 = v_d, theta_2_dot = omega_d (omega_1 = {sp.sstr(omega1)}).  On a straight line it linearises "
            f"at phi = 0 to phi_dot = ({sp.sstr(lam)}) phi: with e > 0 (hinge behind robot 1's axle) it is "
            f"{fwd_pos} for forward motion (v_d > 0{caster}) and {bwd_pos} backward; with e < 0 it is {fwd_neg} "
            "forward.  On a circle (constant v_d, omega_d) f has two equilibria with eigenvalues "
            f"{', '.join(sp.sstr(c.eigenvalue) for c in circle)}; {circ}; the other tends to phi = pi (robot 1 "
            f"turned round).{advice}")
    return ZeroDynamics(model.name, phi, omega1, f, None, lam, circle, text)


__all__ = ["tracking_zero_dynamics", "ZeroDynamics", "CircleEquilibrium"]
