"""A kinematic tracking law for any on-axle chain: dynamic feedback linearization of the flat
output y = P_N (issue 9, item 1; derivation only, not emitted yet).

With every hinge on an axle the chain is flat with flat output P_N = (x, y): theta_N is the
heading of P_N's path and each phi_i = theta_i - theta_{i+1} follows from the path of the
robot behind (flat_reference.py).  Differentiating y along qdot = S(q) eta (7), eta = [v_N, omega_1]:

    y^(j) = R(theta_N) w_j,   w_1 = [v_N, 0],   w_{j+1} = theta_N_dot J w_j + dw_j/dt,

where w_j depends on the relative angles phi_i and on v_N and its derivatives only.  omega_1 first
appears in w_{N+1} (theta_1 enters through phi_1 and each differentiation moves one link
forward), and v_N^(N) with it, so v_N is extended by N integrators, the law's own states

    xi = [xi_1, ..., xi_N] = [v_N, v_N_dot, ..., v_N^(N-1)],   xi_dot = [xi_2, ..., xi_N, u],

and  w_{N+1} = D(phi, xi) [u, omega_1]^T + c(phi, xi)  with the decoupling matrix
D = [[1, D12], [0, D22]]: u = v_N^(N) enters along robot N's heading only.  D12 comes out 0
for N = 1..4 (the code keeps it), and D22, a polynomial in tan(phi_i), sec(phi_i) and xi
(:func:`derive_flat_law` returns it factored), comes out as

    det D = D22 = xi_1^N / (d_1 ... d_{N-1} cos^2 phi_1 cos^3 phi_2 ... cos^N phi_{N-1}),

so D is regular while v_N != 0 and no link reaches +-pi/2.  Imposing

    y^(N+1) = y_d^(N+1) + sum_{j=0}^{N} kappa_j (y_d^(j) - y^(j))             (*)

gives the error e = y - y_d the dynamics e^(N+1) + kappa_N e^(N) + ... + kappa_0 e = 0;
:func:`pole_gains` places all N + 1 poles at -lambda (kappa_j = C(N+1, j) lambda^(N+1-j)).
Written in robot N's frame (R(theta_N)^T applied to (*)), the law is back substitution:

    omega_1,c = (w*_y - c_y) / D22,   u = w*_x - c_x - D12 omega_1,c,   eta_c = [xi_1, omega_1,c].

Where the measured eta enters.  eta_c and xi_dot are functions of (q, xi, ref, kappa, p) only:
the output derivatives y^(j), j <= N, are those of the kinematic model driven by eta_c (w_j in
q and xi), like the paper's eta_c(q, ref).  eta_c_dot is the exact derivative of that signal
along the true motion: d/dt eta_c = d eta_c/dq S(q) eta + d eta_c/dxi xi_dot + d eta_c/dref
ref_dot, with the measured eta in S(q) eta, as the paper's eta_c_dot (kinematic.py); S(q) is
the hinge kinematics in closed form (:class:`_Relative`, equal to constraints.py's S by
:func:`check_rates`).  With eta = eta_c the closed loop is (*) exactly.  The extension states
start where D is regular (xi_1 != 0): on the reference they are [v_d, v_d_dot, ...]
(flat_reference.ideal_configuration), not the measured v_N(0), which is 0 in Section 4.1.

Expression growth stays bounded: the w_j are kept as polynomials in t_i = tan(phi_i),
s_i = sec(phi_i) (reduced by s_i^2 = 1 + t_i^2), xi and 1/d_i, so no sp.simplify runs on them;
only the small determinant is factored.
"""

from __future__ import annotations

import random
import time
from math import comb

import sympy as sp

from ..constraints.nonholonomic import kinematic_matrix
from ..description.chain import ChainModel, DescriptionError
from ..description.model import x_d, y_d
from ..symbolic import bounded_simplify
from .flat_reference import J, flat_output_reference, reference_rates, reference_symbols, rotation


def extension_symbols(N: int) -> sp.Matrix:
    """xi_k = v_N^(k-1), k = 1..N."""
    return sp.Matrix(sp.symbols(f"xi1:{N + 1}", real=True))


def gain_symbols(N: int) -> sp.Matrix:
    """kappa_0..kappa_N, the coefficients of s^(N+1) + kappa_N s^N + ... + kappa_0."""
    return sp.Matrix(sp.symbols(f"kappa0:{N + 1}", real=True))


def pole_gains(N: int, lam: float) -> list[float]:
    """kappa_j with every pole of the error dynamics at -lam: (s + lam)^(N+1)."""
    return [comb(N + 1, j) * lam ** (N + 1 - j) for j in range(N + 1)]


class _Relative:
    """The kinematics (7) in t_i = tan(phi_i), s_i = sec(phi_i): P_N moves at v_N along theta_N,
    theta_1_dot = omega_1 and, for the hinge of link i on P_i (9)-(13),

        theta_{i+1}_dot = v_{i+1} t_i / d_i,   v_{i+1} = v_N s_{i+1} ... s_{N-1},

    checked against S(q) of constraints.py at random admissible points (:func:`check_rates`)."""

    def __init__(self, model: ChainModel, eta: sp.Matrix, xi_dot: sp.Matrix, xi: sp.Matrix):
        N = model.n_robots
        self.t = [sp.Dummy(f"t{i}", real=True) for i in range(1, N)]
        self.s = [sp.Dummy(f"s{i}", positive=True) for i in range(1, N)]
        th = model.theta
        self.to_q = {}
        for i, (t, s) in enumerate(zip(self.t, self.s, strict=True)):
            self.to_q.update({t: sp.tan(th[i] - th[i + 1]), s: 1 / sp.cos(th[i] - th[i + 1])})
        vN, om1 = eta
        # theta_i_dot, i = 1..N (0-based list; link i has length d_i = links[i-1].d)
        self.theta_dot = [om1] + [vN * sp.Mul(*self.s[i - 1:]) * self.t[i - 2] / model.links[i - 2].d.symbol
                                  for i in range(2, N + 1)]
        self.phi_dot = [self.theta_dot[i] - self.theta_dot[i + 1] for i in range(N - 1)]
        self.xi, self.xi_dot = list(xi), list(xi_dot)

    def qdot(self, model: ChainModel, eta: sp.Matrix) -> sp.Matrix:
        """S(q) eta in the model's coordinates q = [x, y, theta_N, ..., theta_1]."""
        thN = model.theta[-1]
        rates = [r.subs({self.xi[0]: eta[0]}) for r in self.theta_dot[1:]]
        return sp.Matrix([eta[0] * sp.cos(thN), eta[0] * sp.sin(thN), *[r.subs(self.to_q) for r in rates[::-1]],
                          eta[1]])

    def reduce(self, e: sp.Expr) -> sp.Expr:
        """Expand, then s_i^2 -> 1 + t_i^2: a canonical polynomial, at most linear in each s_i."""
        e = sp.expand(e)
        if not self.s:
            return e
        out = sp.S.Zero
        for powers, coeff in sp.Poly(e, *self.s).terms():
            term = coeff
            for s, t, k in zip(self.s, self.t, powers, strict=True):
                term *= s ** (k % 2) * (1 + t**2) ** (k // 2)
            out += term
        return sp.expand(out)

    def dt(self, f: sp.Expr) -> sp.Expr:
        """d/dt along the relative kinematics and xi_dot (d tan = sec^2, d sec = sec tan)."""
        out = sum((sp.diff(f, xk) * r for xk, r in zip(self.xi, self.xi_dot, strict=True)), sp.S.Zero)
        for t, s, r in zip(self.t, self.s, self.phi_dot, strict=True):
            out += (sp.diff(f, t) * s**2 + sp.diff(f, s) * s * t) * r
        return self.reduce(out)


def check_rates(model: ChainModel, rel: _Relative | None = None, n: int = 6, seed: int = 9) -> float:
    """Largest |S(q) eta - rel.qdot(eta)| at ``n`` random admissible points (|phi_i| < 1.3),
    with S(q) from constraints.py (the no-slip constraints solved for the heading rates)."""
    N = model.n_robots
    if rel is None:
        xi = extension_symbols(N)
        rel = _Relative(model, sp.Matrix([xi[0], model.eta[1]]), xi[1:, 0].col_join(sp.zeros(1, 1)), xi)
    diff = kinematic_matrix(model=model) * model.eta - rel.qdot(model, model.eta)
    rng, worst = random.Random(seed), 0.0
    for _ in range(n):
        th = [rng.uniform(-3, 3)]
        for _ in range(N - 1):
            th.append(th[-1] + rng.uniform(-1.3, 1.3))  # theta_N, theta_{N-1}, ..., theta_1
        subs = dict(zip(model.q, [rng.uniform(-5, 5), rng.uniform(-5, 5), *th], strict=True))
        subs |= {e: rng.uniform(-2, 2) for e in model.eta}
        subs |= {p.symbol: p.default * rng.uniform(0.5, 1.5) for p in model.declarations}
        worst = max(worst, *(abs(float(e.subs(subs))) for e in diff))
    return worst


def output_derivatives(model: ChainModel, rel: _Relative) -> list[sp.Matrix]:
    """[w_1, ..., w_{N+1}] with y^(j) = R(theta_N) w_j."""
    w = [sp.Matrix([rel.xi[0], 0])]
    for _ in range(model.n_robots):
        w.append((rel.theta_dot[-1] * J * w[-1]).applyfunc(rel.reduce) + w[-1].applyfunc(rel.dt))
    return w


def derive_flat_law(model: ChainModel) -> dict[str, object]:
    """eta_c, xi_dot and eta_c_dot of the flat law for ``model`` (on-axle chains only)."""
    if not model.on_axle:
        raise DescriptionError(f"model {model.name!r}: the flat law needs every hinge on an axle (e = 0); "
                               "P_N is not a flat output of an offset hitch")
    t0 = time.perf_counter()
    N, K = model.n_robots, model.n_robots + 1
    xi, kappa, ref = extension_symbols(N), gain_symbols(N), reference_symbols(K)
    u, om = sp.Dummy("u", real=True), sp.Dummy("omega1", real=True)
    xi_dot_u = sp.Matrix([*xi[1:], u])
    rel = _Relative(model, sp.Matrix([xi[0], om]), xi_dot_u, xi)
    w = output_derivatives(model, rel)
    for j, wj in enumerate(w[:-1], 1):
        assert not wj.free_symbols & {u, om}, f"y^({j}) already depends on the inputs"
    D = w[N].jacobian([u, om])
    c = w[N].subs({u: 0, om: 0})
    assert D[0, 0] == 1 and D[1, 0] == 0 and D[1, 1] != 0, f"unexpected decoupling matrix {D}"
    t_w = time.perf_counter() - t0

    # the desired w_{N+1} in robot N's frame: R(theta_N)^T applied to (*)
    thN = model.theta[-1]
    r = flat_output_reference(N + 1, K)
    R_rel = rotation(ref[2] - thN)  # R(theta_N)^T R(theta_d)
    pos = rotation(-thN) * (sp.Matrix([x_d, y_d]) - model.q[:2, 0])
    w_star = R_rel * r[N] + kappa[0] * pos
    for j in range(1, N + 1):
        w_star += kappa[j] * (R_rel * r[j - 1] - w[j - 1])
    to_q = rel.to_q
    w_star = w_star.subs(to_q)
    D12, D22 = D[0, 1].subs(to_q), D[1, 1].subs(to_q)
    om_c = (w_star[1] - c[1].subs(to_q)) / D22
    u_c = w_star[0] - c[0].subs(to_q) - D12 * om_c
    eta_c = sp.Matrix([xi[0], om_c])
    xi_dot = sp.Matrix([*xi[1:], u_c])
    t_law = time.perf_counter() - t0

    # eta_c_dot along the true kinematics with the measured eta, xi_dot and the reference rates
    qd = rel.qdot(model, model.eta)
    rates = reference_rates(K)

    def total(e):
        out = sum((sp.diff(e, a) * b for a, b in zip(model.q, qd, strict=True)), sp.S.Zero)
        out += sum((sp.diff(e, a) * b for a, b in zip(xi, xi_dot, strict=True)), sp.S.Zero)
        return out + sum((sp.diff(e, a) * b for a, b in rates.items() if a in e.free_symbols), sp.S.Zero)

    eta_c_dot = sp.Matrix([xi_dot[0], total(om_c)])
    t_dot = time.perf_counter() - t0
    allowed = set(model.q) | set(xi) | set(ref) | set(kappa) | set(model.parameters)
    assert (eta_c.free_symbols | xi_dot.free_symbols) <= allowed
    assert eta_c_dot.free_symbols <= allowed | set(model.eta)
    assert ref[-1] not in eta_c_dot.free_symbols  # omega_d^(N+1): never needed
    D22_factored = sp.factor(D[1, 1]).subs({t**2 + 1: s**2 for t, s in zip(rel.t, rel.s, strict=True)})
    return {
        "N": N, "xi": xi, "gains": kappa, "ref": ref, "eta_c": eta_c, "xi_dot": xi_dot, "eta_c_dot": eta_c_dot,
        "D": D.subs(to_q), "det": bounded_simplify(D22_factored.subs(to_q)), "det_ts": D22_factored,
        "relative": rel, "w": w, "inputs": (u, om), "order": N + 1,
        "seconds": {"output derivatives": t_w, "law": t_law - t_w, "eta_c_dot": t_dot - t_law,
                    "total": time.perf_counter() - t0},
    }


__all__ = ["derive_flat_law", "pole_gains", "extension_symbols", "gain_symbols", "output_derivatives"]
