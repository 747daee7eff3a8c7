"""A kinematic tracking law for the look-ahead point of the front robot, for every chain
(issue 9 item 4 for two robots; issue 19 item 5 for any N, on- or off-axle).

Why.  Tracking P_N = (x, y) of a chain with a hinge offset exactly leaves the link angles as
zero dynamics, unstable in forward motion for e > 0 (zero_dynamics.py: eigenvalue v_d / e for two
robots); the flat law needs every hinge on an axle and its reference order grows with N.  This
law tracks a point of robot 1 instead,

    y = P_1 + ell h(theta_1),   h(theta) = [cos theta, sin theta],   ell > 0 (a gain input),

with P_1 from the model's own points (chain.py: P_i = H_i + e_i h(theta_i), H_i = P_{i+1} + d_i h(theta_{i+1})).

Robot 1 alone.  P_1 is robot 1's axle midpoint, so ydot = v_1 h(theta_1) + ell omega_1 h'(theta_1)
(h' = dh/dtheta) whatever trails behind: in robot 1's frame R(theta_1)^T ydot = [v_1, ell omega_1].
With the point's reference y_d = (x_d, y_d), ydot_d = v_d h(theta_d) (22)-(23), the static law

    u = (v_1c, omega_1c) = (w_1, w_2 / ell),   w = R(theta_1)^T (ydot_d + kappa0 (y_d - y)),

gives e = y - y_d the dynamics e_dot = -kappa0 e exactly.

The chain's eta.  eta = [v_N, omega_1] (chain.py).  Link i carries robot i's motion to robot i+1
(the velocity of the hinge H_i seen from both sides, on h(theta_{i+1}) and on its normal):

    v_{i+1} = cos(phi_i) v_i + e_i sin(phi_i) omega_i,
    omega_{i+1} = (sin(phi_i) v_i - e_i cos(phi_i) omega_i) / d_i,      phi_i = theta_i - theta_{i+1},

a product of per-link 2x2 factors T_i(phi_i), linear in (v_1, omega_1): v_N = a v_1 + b omega_1.
So eta_c = [v_N(u), omega_1c] (:func:`chain_velocities`), with no inverse: the decoupling
matrix of y in eta, in robot 1's frame, D = [[1/a, -b/a], [0, ell]], has det D = ell / a, regular
wherever S(q) is (a = 0 is where v_N no longer determines the chain, constraints.py).

eta_c_dot, exact, as (51)-(52) need it, along the measured eta: v_1 = (v_N - b omega_1) / a, the
measured (v_i, omega_i) by the same recursion, phi_i_dot = omega_i - omega_{i+1}; then
u_dot = du/d(y, theta_1) [ydot; omega_1] + du/dref ref_dot, and the tangent of the recursion

    v_{i+1}_dot = cos(phi_i) v_i_dot + e_i sin(phi_i) omega_i_dot - d_i omega_{i+1} phi_i_dot,
    omega_{i+1}_dot = (sin(phi_i) v_i_dot - e_i cos(phi_i) omega_i_dot + v_{i+1} phi_i_dot) / d_i

((v_i, omega_i) the commanded ones).  Everything is a chain of per-link pieces: the expressions
grow linearly with N (shared sub-expressions, never expanded), and nothing here needs S(q), M(q)
or any closed form of the whole chain: only robot 1's kinematics and the map from (v_1, omega_1)
to eta.  The zero dynamics of the trailers are in trailer_dynamics.py.
"""

from __future__ import annotations

import time

import sympy as sp

from ..description.chain import ChainModel, heading
from ..description.model import MODELS, theta_d, v_d, x_d, y_d
from .flat_reference import J, ref_derivative, reference_symbols, rotation
from .law_description import Condition, Gain, TrackingLaw

#: The law's gain inputs k = [kappa0, ell]: the error's rate (1/s) and the look-ahead distance (m).
kappa0 = sp.Symbol("kappa0", real=True)
ell = sp.Symbol("ell", positive=True)

Velocity = tuple[sp.Expr, sp.Expr]  # (v_i, omega_i): robot i's axle speed and heading rate


def lookahead_point(model: ChainModel, distance: sp.Expr = ell) -> sp.Matrix:
    """y = P_1 + ell h(theta_1) from the model's points (P_1 includes the hinge offsets)."""
    return model.points()["P1"] + distance * heading(model.theta[0])


def link_factor(model: ChainModel, link: int, phi: sp.Expr | None = None) -> tuple[sp.Expr, sp.Expr, sp.Expr, sp.Expr]:
    """(phi_i, cos phi_i, sin phi_i, e_i) of link ``link`` (1-based; e_i = 0 on the axle); ``phi``
    replaces theta_i - theta_{i+1} (a symbol of the relative angle, or a number)."""
    th, lk = model.theta, model.links[link - 1]
    phi = th[link - 1] - th[link] if phi is None else sp.sympify(phi)
    return phi, sp.cos(phi), sp.sin(phi), (lk.e.symbol if lk.e is not None else sp.S.Zero)


def next_velocity(model: ChainModel, link: int, vel: Velocity, phi: sp.Expr | None = None) -> Velocity:
    """(v_{i+1}, omega_{i+1}) of the robot behind link ``link`` = i from robot i's (v_i, omega_i)."""
    _, c, s, e = link_factor(model, link, phi)
    v, w = vel
    return c * v + e * s * w, (s * v - e * c * w) / model.links[link - 1].d.symbol


def chain_velocities(model: ChainModel, v1: sp.Expr, omega1: sp.Expr, phis=None) -> list[Velocity]:
    """[(v_1, omega_1), ..., (v_N, omega_N)] of every robot when robot 1 moves at (v1, omega1); the
    links' angles are theta_i - theta_{i+1}, or ``phis`` where given.  Built link by link: the
    expressions share each robot's velocity, never expanded (their size grows linearly with N)."""
    out = [(sp.sympify(v1), sp.sympify(omega1))]
    for link in range(1, model.n_robots):
        out.append(next_velocity(model, link, out[-1], None if phis is None else phis[link - 1]))
    return out


def eta_map(model: ChainModel) -> tuple[sp.Expr, sp.Expr]:
    """(a, b) with v_N = a v_1 + b omega_1 (the recursion is linear in robot 1's motion)."""
    return chain_velocities(model, sp.S.One, sp.S.Zero)[-1][0], chain_velocities(model, sp.S.Zero, sp.S.One)[-1][0]


def measured_velocities(model: ChainModel, eta: sp.Matrix | None = None) -> list[Velocity]:
    """Every robot's (v_i, omega_i) from the measured eta = [v_N, omega_1]: v_1 = (v_N - b omega_1) / a."""
    eta = model.eta if eta is None else eta
    a, b = eta_map(model)
    return chain_velocities(model, (eta[0] - b * eta[1]) / a, eta[1])


def chain_rates(model: ChainModel, vel: list[Velocity], v1_dot: sp.Expr, omega1_dot: sp.Expr,
                phi_dot: list[sp.Expr]) -> list[Velocity]:
    """d/dt of ``vel`` (a :func:`chain_velocities` list) by the tangent of the recursion, with robot 1's
    (v_1_dot, omega_1_dot) and the links' phi_i_dot (module docstring)."""
    out = [(v1_dot, omega1_dot)]
    for link in range(1, model.n_robots):
        _, c, s, e = link_factor(model, link)
        d = model.links[link - 1].d.symbol
        vd, wd = out[-1]
        v_next, w_next = vel[link]
        out.append((c * vd + e * s * wd - d * w_next * phi_dot[link - 1],
                    (s * vd - e * c * wd + v_next * phi_dot[link - 1]) / d))
    return out


def free_symbols(exprs) -> set[sp.Symbol]:
    """The free symbols of ``exprs`` (an expression or a matrix), visiting each shared
    sub-expression once (``.free_symbols`` walks the tree: exponential in N for the recursion)."""
    todo, seen, out = list(exprs) if isinstance(exprs, sp.MatrixBase) else [exprs], set(), set()
    while todo:
        e = todo.pop()
        if id(e) in seen:
            continue
        seen.add(id(e))
        if e.is_Symbol:
            out.add(e)
        todo.extend(e.args)
    return out


def front_command(model: ChainModel, point: sp.Matrix) -> sp.Matrix:
    """u = (v_1c, omega_1c) = (w_1, w_2 / ell), w = R(theta_1)^T (ydot_d + kappa0 (y_d - point))."""
    th1 = model.theta[0]
    w = v_d * heading(theta_d - th1) + kappa0 * rotation(-th1) * (sp.Matrix([x_d, y_d]) - point)
    return sp.Matrix([w[0], w[1] / ell])


def derive_lookahead_law(model: ChainModel | None = None) -> dict[str, object]:
    """eta_c and eta_c_dot of the look-ahead law for ``model`` (default offset-hitch); the keys of
    flat_law.derive_flat_law where they apply, plus ``output`` (y in q, ell, p), ``A`` (ydot = A eta),
    ``D`` = R(theta_1)^T A and ``det`` = det D, ``velocities`` (every robot's commanded (v_i, omega_i))."""
    model = MODELS["offset-hitch"] if model is None else model
    t0 = time.perf_counter()
    th1, eta = model.theta[0], model.eta
    Y = sp.Matrix(sp.symbols("Y_x Y_y", real=True))  # the point, in the small expressions of robot 1
    y = lookahead_point(model)
    u_Y = front_command(model, Y)
    at_y = dict(zip(Y, y, strict=True))
    u = u_Y.xreplace(at_y)
    vel_c = chain_velocities(model, u[0], u[1])
    a, b = eta_map(model)
    D = sp.Matrix([[1 / a, -b / a], [0, ell]])
    eta_c = sp.Matrix([vel_c[-1][0], u[1]])
    t_law = time.perf_counter() - t0
    ref = reference_symbols(2)
    vel_m = measured_velocities(model)
    phi_dot = [vel_m[i][1] - vel_m[i + 1][1] for i in range(model.n_robots - 1)]
    y_dot = vel_m[0][0] * heading(th1) + ell * eta[1] * J * heading(th1)
    u_dot = (u_Y.jacobian([*Y, th1]).xreplace(at_y) * sp.Matrix([*y_dot, eta[1]])
             + ref_derivative(u_Y, 2).xreplace(at_y))
    rates = chain_rates(model, vel_c, u_dot[0], u_dot[1], phi_dot)
    eta_c_dot = sp.Matrix([rates[-1][0], u_dot[1]])
    t_dot = time.perf_counter() - t0
    gains = sp.Matrix([kappa0, ell])
    allowed = set(model.q) | set(ref) | set(gains) | set(model.parameters)
    assert free_symbols(eta_c) <= allowed and free_symbols(y) <= set(model.q) | {ell} | set(model.parameters)
    assert free_symbols(eta_c_dot) <= allowed | set(model.eta)
    return {
        "N": model.n_robots, "xi": sp.zeros(0, 1), "gains": gains, "ref": ref, "eta_c": eta_c,
        "xi_dot": sp.zeros(0, 1), "eta_c_dot": eta_c_dot, "det": ell / a, "order": 1, "output": y,
        "A": rotation(th1) * D, "D": D, "u": u, "velocities": vel_c,
        "seconds": {"law": t_law, "eta_c_dot": t_dot - t_law, "total": time.perf_counter() - t0},
    }


# --- the law as the runtime sees it (law_description.py) ------------------------------------
NAME = "lookahead"

#: The roles of its expressions, emitted as ``{NAME}_<role>`` (functions.LAW_ROLES).
ROLES: tuple[str, ...] = ("eta_c", "eta_c_dot", "output")
#: It has no shorthand of its gains.
SHORTHANDS: tuple = ()


def holds(model: ChainModel) -> bool:
    """Every chain with a hinge offset, and on-axle chains of three robots or more (a second law beside the
    flat law; the on-axle two-robot models keep the paper's and the flat law), where the trailers are
    stable in forward motion (trailer_dynamics.py)."""
    from .trailer_dynamics import trailer_zero_dynamics  # it builds on this module's recursion

    return (not model.on_axle or model.n_robots >= 3) and trailer_zero_dynamics(model).valid


def skipped(model: ChainModel) -> str | None:
    """Why the law is not derived for ``model`` although it would apply: never (its per-link recursion derives
    it for any N)."""
    return None


def tracking_law(model: ChainModel) -> TrackingLaw:
    """The look-ahead law of ``model`` with what the manifest says of it."""
    from .trailer_dynamics import trailer_zero_dynamics

    law = derive_lookahead_law(model)
    zd = trailer_zero_dynamics(model)
    exprs = {"eta_c": law["eta_c"], "eta_c_dot": law["eta_c_dot"], "output": law["output"]}
    N = model.n_robots
    trail = f"robots 2..{N} trail" if N > 2 else "robot 2 trails" if N == 2 else ""
    return TrackingLaw(
        NAME, "static feedback linearisation of the look-ahead point P1 + ell h(theta_1) of the front "
        f"robot: e_dot = -kappa0 e; {trail} (trailer_dynamics.py)".rstrip("; "), law["xi"], law["gains"],
        law["ref"], 2, exprs, tracked_point="P1 + ell h(theta1)", tracked_heading=model.theta[0],
        gain_doc="kappa0 > 0: the error's rate; ell > 0 (m): the look-ahead distance ahead of P1",
        equations="lookahead_law.py",
        gain_info={"kappa0": Gain("1/s", "the error's rate: e_dot = -kappa0 e", 1.0),
                   "ell": Gain("m", "the look-ahead distance ahead of P1", 0.5)},
        defaults={"kappa0": 1.0, "ell": 0.5}, conditions=(Condition("positive", ("kappa0", "ell")),),
        error_cite=r"(the look-ahead law's own error $e = y - y_d$, $\dot e = -\kappa_0 e$; no heading error)",
        heading_error=False, applies="every chain whose trailers are stable in forward motion (a hinge offset on "
        "any link, or three robots or more)", zero_dynamics=tuple(lk.entry(model) for lk in zd.links),
        zero_dynamics_text=zd.conclusion, structured=model.n_robots > 2)


__all__ = ["derive_lookahead_law", "lookahead_point", "chain_velocities", "next_velocity", "eta_map",
           "measured_velocities", "chain_rates", "front_command", "free_symbols", "kappa0", "ell",
           "NAME", "ROLES", "SHORTHANDS", "holds", "skipped", "tracking_law"]
