"""The structured route of the derivation (issue 19.2): a long chain's dynamics as CasADi SX graphs
composed from per-body pieces, so that time and emitted size grow polynomially with N.

SymPy derives only what is small for every N: the planar position of each named point (P_i, C_i,
L_i, W_ir, W_il; a sum of at most N link vectors, chain.py).  Everything else is composed in SX,
with its shared subexpressions kept (never expanded into closed forms):

* M(q) = sum_i m_i J_i^T J_i + I_i e_i e_i^T over the rigid bodies (J_i = d C_i / dq, e_i the
  row of the body's heading), E = Mdot qdot - dT/dq (+ B diag(c) B^T qdot, the wheels' viscous
  friction), B[:, j] = J_Wj^T h_i / r_i (virtual work of tau_j), A's row i = n_i^T d P_i / dq;
* S(q) by the chain's recursion over its links.  Robot i moves at (v_i, omega_i); link i joins
  robot i+1 to robot i, and P_i's no-slip constraint reads, in robot i's frame
  (phi_i = theta_i - theta_{i+1}, c_i, s_i its cosine and sine, e_i the hinge offset),

      d_i c_i omega_{i+1} + e_i omega_i = s_i v_{i+1},    v_i = c_i v_{i+1} + d_i s_i omega_{i+1}.

  The boundary values are at both ends (eta = [v_N, omega_1]), so a sweep from the front writes
  omega_i = f_i v_i + g_i omega_1 (f_1 = 0, g_1 = 1) with the per-link factor

      f_{i+1} = (s_i - e_i f_i c_i) / (d_i (c_i + e_i f_i s_i)),   g_{i+1} = -e_i g_i / (d_i (c_i + e_i f_i s_i)),

  and a sweep from the rear gives every (v_i, omega_i) from v_N and omega_1: qdot = S(q) eta is
  linear in eta, S is its Jacobian.  c_i + e_i f_i s_i = 0 is the chain's kinematic singularity
  (constraints.heading_rate_determinant); on-axle (e = 0) f_{i+1} = tan(phi_i) / d_i, g = 0;
* by virtual power over the bodies' points in the world frame: Sdot along qdot = S eta, M1bar = S^T M S,
  M2bar = S^T M Sdot, Ebar = S^T E, Bbar = S^T B and the velocity terms hbar = M2bar eta + Ebar, the
  right-hand side of (17), the constraint forces' system, the kinetic energy and wheel speeds,
  exactly as reduced.py and constraint_forces.py define them;
* M1bar, Bbar and hbar once more in the robots' own frames (body_frames.py), at about 2/3 of the
  operations: those are emitted (the step evaluates them at every RK4 stage), the world frame's are kept
  as ``*_points`` for structured_checks to compare.

:func:`structured_dynamics` returns them as SX in the symbols q, qdot, eta, tau, p of
:class:`StructuredModel`; :mod:`.emit` turns each into a CasADi Function with those inputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import sympy as sp

from ..description.chain import ChainModel
from .body_frames import body_frame_dynamics

#: The quantities the structured route gives, by the names of ``Derived`` (emit.SPECS' outputs).
QUANTITIES = ("M", "E", "B", "A", "S", "Sdot", "M1bar", "M2bar", "Ebar", "hbar", "Bbar", "rhs", "lambda_rhs",
              "AAt", "kinetic_energy", "wheel_speed", "points", "wheel_rates",
              "M1bar_points", "Bbar_points", "hbar_points")  # the last three: the world frame's, for the checks


@dataclass(frozen=True)
class StructuredModel:
    """One chain's quantities as SX graphs in the inputs ``symbols`` (q, qdot, eta, tau, p)."""

    model: ChainModel
    symbols: dict[str, ca.SX] = field(repr=False)
    sx: dict[str, ca.SX] = field(repr=False)

    def function(self, name: str, output: str, inputs: tuple[str, ...], solve_with: str | None = None) -> ca.Function:
        """``output`` (or solve(``solve_with``, ``output``)) as a CasADi Function of ``inputs``."""
        out = self.sx[output]
        if solve_with:
            out = ca.solve(self.sx[solve_with], out)
        return ca.Function(name, [self.symbols[n] for n in inputs], [out], list(inputs), [name], {"cse": True})

    def numeric(self, output: str, inputs: tuple[str, ...]) -> ca.Function:
        """``output`` as a Function of ``inputs`` for numeric checks (redundancy, tests)."""
        return self.function(output, output, inputs)


def _symbols(model: ChainModel) -> dict[str, ca.SX]:
    N = model.n_robots
    return {"q": ca.SX.sym("q", N + 2), "qdot": ca.SX.sym("qdot", N + 2), "eta": ca.SX.sym("eta", 2),
            "tau": ca.SX.sym("tau", 2 * N), "p": ca.SX.sym("p", len(model.parameters))}


def _bindings(model: ChainModel, sym: dict[str, ca.SX]) -> dict[sp.Symbol, ca.SX]:
    out = {s: sym["q"][i] for i, s in enumerate(model.q)}
    out |= {s: sym["p"][i] for i, s in enumerate(model.parameters)}
    return out


def _value(e: sp.Expr, bindings: dict[sp.Symbol, ca.SX]) -> ca.SX:
    """A per-body piece: a coordinate, a parameter or 0 (the bodies' masses, inertias, radii, friction)."""
    if e == 0:
        return ca.SX(0)
    if e in bindings:
        return bindings[e]
    raise NotImplementedError(f"the structured route takes parameters and coordinates as they are, got {e}")


def chain_points(model: ChainModel, q: ca.SX, p: dict[str, ca.SX]) -> dict[str, ca.SX]:
    """The named points of chain.ChainModel.points, by the same recursion from P_N, each link one step
    (O(N) nodes; the SymPy forms flatten every P_i into a sum of N terms)."""
    N = model.n_robots
    theta = {i: q[2 + N - i] for i in range(1, N + 1)}
    h = {i: ca.vertcat(ca.cos(theta[i]), ca.sin(theta[i])) for i in theta}
    n = {i: ca.vertcat(ca.sin(theta[i]), -ca.cos(theta[i])) for i in theta}
    P = {N: q[:2]}
    pts = {f"P{N}": P[N]}
    for i in range(N - 1, 0, -1):
        lk = model.links[i - 1]
        H = P[i + 1] + p[lk.d.name] * h[i + 1]
        P[i] = H if lk.e is None else H + p[lk.e.name] * h[i]
        pts[f"H{i}"], pts[f"P{i}"] = H, P[i]
        pts[f"L{i}"] = P[i + 1] + p[lk.d.name] / 2 * h[i + 1]
    for i, rb in enumerate(model.robots, 1):
        pts[f"C{i}"] = P[i] + p[rb.a.name] * h[i]
        pts[f"W{i}r"] = P[i] + p[rb.b.name] * n[i]
        pts[f"W{i}l"] = P[i] - p[rb.b.name] * n[i]
    return pts


def structured_dynamics(model: ChainModel, point_names: list[str]) -> StructuredModel:
    """Every quantity of :data:`QUANTITIES` for ``model`` as SX graphs (module docstring); ``points``
    holds the named points ``point_names`` (derive.point_names), one column each."""
    sym = _symbols(model)
    q, qdot, eta, tau = sym["q"], sym["qdot"], sym["eta"], sym["tau"]
    par = {p.name: sym["p"][i] for i, p in enumerate(model.declarations)}
    sx_pts = chain_points(model, q, par)
    theta_row = {th: ca.SX(1, model.q.rows) for th in model.theta}
    for th in model.theta:
        theta_row[th][list(model.q).index(th)] = 1

    bindings = _bindings(model, sym)

    def value(e: sp.Expr) -> ca.SX:
        return _value(e, bindings)

    # M: sum over bodies of the translational and rotational parts
    M = ca.SX(model.q.rows, model.q.rows)
    for mass, inertia, centre, th in model.bodies():
        J = ca.jacobian(sx_pts[centre], q)
        if mass != 0:
            M += value(mass) * (J.T @ J)
        if inertia != 0:
            M += value(inertia) * (theta_row[th].T @ theta_row[th])
    T = 0.5 * ca.dot(qdot, M @ qdot)
    # B: virtual work of each wheel's torque; the wheels' rates phi_dot = B^T qdot
    cols = []
    for point, th, r in model.wheel_contacts():
        h = ca.vertcat(ca.cos(value(th)), ca.sin(value(th)))
        cols.append(ca.jacobian(sx_pts[point], q).T @ h / value(r))
    B = ca.horzcat(*cols)
    w = B.T @ qdot
    c = ca.vertcat(*[value(cf) for cf in model.friction_coefficients()])
    E = ca.jacobian(M @ qdot, q) @ qdot - ca.gradient(T, q) + B @ (c * w)
    # A: the no-slip rows n_i^T dP_i/dq
    A = ca.vertcat(*[ca.horzcat(ca.sin(value(th)), -ca.cos(value(th))) @ ca.jacobian(sx_pts[f"P{i}"], q)
                     for i, th in enumerate(model.theta, 1)])
    # What the step computes, M1bar, Bbar and hbar, in the robots' own frames (body_frames.py), with
    # qdot = S eta (7) by the sweeps over the links (linear in eta).
    frames = body_frame_dynamics(model, q, eta, par)
    along = frames["along"]
    S = ca.jacobian(along, eta)
    # The reduced quantities by virtual power over the bodies, each O(N): the velocity of every point for a
    # rate y of q is one forward derivative of the positions (jtimes), so S^T M x = sum_b m_b V_b^T (J_b x).
    bodies = [(value(mass), value(inertia), centre, list(model.q).index(th)) for mass, inertia, centre, th in
              model.bodies()]
    wheels = [(point, list(model.q).index(th), value(r)) for point, th, r in model.wheel_contacts()]
    pos = ca.vertcat(*[sx_pts[c] for _, _, c, _ in bodies], *[sx_pts[w] for w, _, _ in wheels])
    nb = len(bodies)

    def vel(y: ca.SX) -> ca.SX:
        return ca.jtimes(pos, q, y)

    def power(vs: list[ca.SX], ys: list[ca.SX], acc: ca.SX, ydot: ca.SX) -> ca.SX:
        """sum_b m_b V_b . a_b + I_b omega_b alpha_b for the columns (vs, ys) of S against (acc, ydot)."""
        rows = []
        for v, y in zip(vs, ys, strict=True):
            terms = [m * ca.dot(v[2 * k:2 * k + 2], acc[2 * k:2 * k + 2]) + inertia * y[th] * ydot[th]
                     for k, (m, inertia, _, th) in enumerate(bodies)]
            rows.append(ca.sum1(ca.vertcat(*terms)))
        return ca.vertcat(*rows)

    cols = [S[:, k] for k in range(2)]
    V = [vel(c) for c in cols]
    M1bar_points = ca.vertcat(*[power(V, cols, V[j], cols[j]).T for j in range(2)])
    Sdot = ca.horzcat(*[ca.jtimes(c, q, along) for c in cols])
    M2bar = ca.horzcat(*[power(V, cols, vel(Sdot[:, j]), Sdot[:, j]) for j in range(2)])
    v_along = vel(along)
    acc0 = ca.jtimes(v_along, q, along)  # the bodies' accelerations at eta_dot = 0
    qddot0 = ca.jtimes(along, q, along)
    wheel_rate = [ca.horzcat(*[(Vk[2 * (nb + j):2 * (nb + j) + 2].T @ ca.vertcat(ca.cos(q[th]), ca.sin(q[th]))) / r
                               for j, (_, th, r) in enumerate(wheels)]) for Vk in V]
    Bbar_points = ca.vertcat(*wheel_rate)  # row k: the wheels' rates for eta = e_k
    c = ca.vertcat(*[value(cf) for cf in model.friction_coefficients()])
    friction = Bbar_points @ (c * (Bbar_points.T @ eta))
    # (17)'s velocity terms by virtual power along eta_dot = 0, where qddot = Sdot eta and the bodies'
    # accelerations are acc0: M2bar eta + Ebar in one sum over the bodies.
    hbar_points = power(V, cols, acc0, qddot0) + friction
    # Ebar = S^T E alone: E's Coriolis part acts on the bodies' accelerations at qddot = 0 (acc0 less the
    # part qddot0 gives), and a body's rotation has none (T = I theta_dot^2 / 2).
    Ebar = power(V, cols, acc0 - vel(qddot0), ca.SX(qddot0.shape[0], 1)) + friction
    # The body frames give the same M1bar, Bbar and hbar at about 2/3 of the operations (structured_checks
    # compares the two): they are what is emitted.
    M1bar, Bbar, hbar = frames["M1bar"], frames["Bbar"], frames["hbar"]
    rhs = Bbar @ tau - hbar
    E_along = ca.substitute(E, qdot, along)
    det = M1bar[0, 0] * M1bar[1, 1] - M1bar[0, 1] * M1bar[1, 0]
    eta_dot = ca.vertcat(M1bar[1, 1] * rhs[0] - M1bar[0, 1] * rhs[1], M1bar[0, 0] * rhs[1] - M1bar[1, 0] * rhs[0]) / det
    AM = A @ M
    lambda_rhs = (AM @ S) @ eta_dot + (AM @ Sdot) @ eta + A @ E_along - (A @ B) @ tau
    sx = {"M": M, "E": E, "B": B, "A": A, "S": S, "Sdot": Sdot, "M1bar": M1bar, "M2bar": M2bar, "Ebar": Ebar,
          "hbar": hbar, "Bbar": Bbar, "M1bar_points": M1bar_points, "Bbar_points": Bbar_points,
          "hbar_points": hbar_points, "rhs": rhs, "lambda_rhs": lambda_rhs, "AAt": A @ A.T,
          "kinetic_energy": 0.5 * eta.T @ M1bar @ eta, "wheel_speed": Bbar.T @ eta, "wheel_rates": w,
          "points": ca.horzcat(*[sx_pts[n] for n in point_names])}
    return StructuredModel(model, sym, sx)


__all__ = ["StructuredModel", "structured_dynamics", "QUANTITIES"]
