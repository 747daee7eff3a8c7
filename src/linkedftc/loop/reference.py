"""Reference trajectories of a virtual unicycle (22)-(24), exact to any derivative order.

Each reference is written as a closed-form planar curve (x_d(t), y_d(t)) with a closed-form,
*continuous* heading theta_d(t).  The curve's derivatives come from CasADi's algorithmic
differentiation of those formulas, and v_d, omega_d and their derivatives from the unicycle's
flatness (v = |r'|, omega v^2 = r' x r'', differentiated K times): exact, never finite
differences, and cheap enough to evaluate at every step.  The signals form the controller's
``ref`` vector (order K = 2 is the paper's nine; a chain of N robots needs K = N + 1)

    ref(K) = [x_d, y_d, theta_d, v_d, omega_d, v_d_dot, omega_d_dot, ..., v_d^(K), omega_d^(K)],

named as :func:`ref_names` gives (v_d_dot, v_d_ddot, v_d_dddot, ...: one ``d`` per derivative).

References are chosen by name from :data:`REFERENCES`; their numeric parameters are inputs of
the compiled loop, so changing them needs no recompilation.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np


def ref_names(order: int = 2) -> tuple[str, ...]:
    """Names of the 5 + 2 order signals of ref(order), as ``derivation.laws.flat_reference.ref_symbol``."""
    _check_order(order)
    pairs = (f"{b}_{'d' * (k - 1)}dot" for k in range(1, order + 1) for b in ("v_d", "omega_d"))
    return ("x_d", "y_d", "theta_d", "v_d", "omega_d", *pairs)


def _check_order(order) -> None:
    if isinstance(order, bool) or not isinstance(order, int) or order < 0:
        raise ValueError(f"reference order must be an integer >= 0 (a chain of N robots needs N + 1), "
                         f"got {order!r}")


REF_NAMES = ref_names(2)


def _eight_rotation(p: tuple[float, ...]) -> tuple[float, float, float]:
    """(rot, cos rot, sin rot) with rot = atan2(Ay, 2 Ax), the eight's heading at t = 0."""
    rot = math.atan2(p[1], 2 * p[0])
    return rot, math.cos(rot), math.sin(rot)


def figure_eight(t: ca.SX, P: ca.SX):
    """Section 4.1: x' = Ax sin(2 w t), y' = Ay sin(w t), rotated so that theta_d(0) = 0.

    Paper: Ax = 9 m, Ay = 15 m, w = 0.075 rad/s gives v_d^2 = 1.8225 cos^2(0.15 t) +
    1.265625 cos^2(0.075 t) and the printed omega_d.  The velocity is never along +x' (where
    y'_dot = 0, x'_dot = -2 w Ax < 0), so theta = pi + atan2(-y'_dot, -x'_dot) is continuous.
    P[3:6] = (rot, cos rot, sin rot), rot = atan2(Ay, 2 Ax) the heading at t = 0, are derived
    once per run (:func:`reference_inputs`).
    """
    Ax, Ay, w = P[0], P[1], P[2]
    rot, c, s = P[3], P[4], -P[5]  # rotation by -rot
    xs, ys = Ax * ca.sin(2 * w * t), Ay * ca.sin(w * t)
    xsd, ysd = 2 * w * Ax * ca.cos(2 * w * t), w * Ay * ca.cos(w * t)
    heading = ca.pi + ca.atan2(-ysd, -xsd)
    return c * xs - s * ys, s * xs + c * ys, heading - rot


def circle(t: ca.SX, P: ca.SX):
    """Counter-clockwise circle of radius R at speed v, from the origin heading along +X."""
    R, v = P[0], P[1]
    th = v / R * t
    return R * ca.sin(th), R * (1 - ca.cos(th)), th


def line(t: ca.SX, P: ca.SX):
    """Straight line from the origin at speed v and heading psi."""
    v, psi = P[0], P[1]
    return v * t * ca.cos(psi), v * t * ca.sin(psi), psi + 0 * t


@dataclass(frozen=True)
class ReferenceKind:
    name: str
    curve: Callable
    parameters: tuple[str, ...]
    defaults: tuple[float, ...]
    doc: str
    #: Constants derived from the parameters once per run, appended to them in the P input.
    derived: Callable[[tuple[float, ...]], tuple[float, ...]] = lambda p: ()


#: Registry of reference trajectories (name -> kind); at most 3 parameters each.
REFERENCES: dict[str, ReferenceKind] = {
    k.name: k
    for k in (
        ReferenceKind("figure_eight", figure_eight, ("Ax", "Ay", "w"), (9.0, 15.0, 0.075),
                      "the paper's figure eight (Section 4.1)", _eight_rotation),
        ReferenceKind("circle", circle, ("radius", "speed"), (5.0, 1.0), "a circle at constant speed"),
        ReferenceKind("line", line, ("speed", "heading"), (1.0, 0.0), "a straight line at constant speed"),
    )
}
N_REF_PARAMS = 3  # user parameters of a reference (padded with zeros)
N_REF_INPUTS = 6  # what the compiled loop receives: the parameters, then derived constants


def reference_inputs(kind: str, params) -> np.ndarray:
    """The reference's slice of the loop's P input: parameters (3) then derived constants (3)."""
    out = np.zeros(N_REF_INPUTS)
    p = tuple(float(v) for v in params)
    out[: len(p)] = p
    extra = REFERENCES[kind].derived(p)
    out[N_REF_PARAMS: N_REF_PARAMS + len(extra)] = extra
    return out


def reference_signals(kind: str, t: ca.SX, P: ca.SX, order: int = 2) -> ca.SX:
    """ref(order), 5 + 2 order signals at time ``t`` (SX), for reference inputs ``P`` (SX, N_REF_INPUTS)."""
    _check_order(order)
    return _paper_signals(kind, t, P) if order == 2 else _flat_signals(kind, t, P, order)


def _paper_signals(kind: str, t: ca.SX, P: ca.SX) -> ca.SX:
    """ref(2), the paper's 9 signals.  Kept operation for operation as first written: the
    compiled loop of every 2-robot run, hence its trajectories, depend on it."""
    x, y, th = REFERENCES[kind].curve(t, P)
    dx, dy = [x], [y]
    for _ in range(4):
        dx.append(ca.jacobian(dx[-1], t))
        dy.append(ca.jacobian(dy[-1], t))
    _, x1, x2, x3, x4 = dx
    _, y1, y2, y3, y4 = dy
    v = ca.sqrt(x1 * x1 + y1 * y1)
    # s = v v', c = omega v^2 and their derivatives.
    s, s1 = x1 * x2 + y1 * y2, x2 * x2 + y2 * y2 + x1 * x3 + y1 * y3
    c, c1, c2 = x1 * y2 - y1 * x2, x1 * y3 - y1 * x3, x2 * y3 - y2 * x3 + x1 * y4 - y1 * x4
    v_dot = s / v
    v_ddot = (s1 - v_dot * v_dot) / v
    v2 = v * v
    omega = c / v2
    omega_dot = (c1 - 2 * omega * v * v_dot) / v2
    omega_ddot = (c2 - 4 * omega_dot * v * v_dot - 2 * omega * (v_dot * v_dot + v * v_ddot)) / v2
    return ca.vertcat(x, y, th, v, omega, v_dot, omega_dot, v_ddot, omega_ddot)


def _half_square(a: Sequence[ca.SX], m: int, inner: bool = False) -> ca.SX:
    """(a^2 / 2)^(m) = 1/2 sum_j C(m, j) a^(j) a^(m-j) from a = [a, a', ...], the terms j and
    m - j folded into one; ``inner`` keeps 0 < j < m only (m >= 2 then)."""
    terms = [(math.comb(m, j) if 2 * j < m else math.comb(m, j) / 2) * a[j] * a[m - j]
             for j in range(1 if inner else 0, m // 2 + 1)]
    return sum(terms[1:], terms[0])


def _cross(dx: Sequence[ca.SX], dy: Sequence[ca.SX], k: int) -> ca.SX:
    """c^(k) for c = x' y'' - y' x'': sum_j (C(k, j) - C(k, j-1)) (x^(j+1) y^(k+2-j) - y^(j+1) x^(k+2-j)),
    j < (k + 1) / 2 (the terms j and k + 1 - j are opposite, the middle one vanishes)."""
    terms = [(math.comb(k, j) - math.comb(k, j - 1) if j else 1)
             * (dx[j + 1] * dy[k + 2 - j] - dy[j + 1] * dx[k + 2 - j]) for j in range((k + 2) // 2)]
    return sum(terms[1:], terms[0])


def _flat_signals(kind: str, t: ca.SX, P: ca.SX, K: int) -> ca.SX:
    """ref(K) for any K by Leibniz's rule on the flatness identities (r = (x_d, y_d), ' = d/dt):

        v^2 = |r'|^2 = 2 s:          v v^(k) = s^(k) - 1/2 sum_{0<j<k} C(k,j) v^(j) v^(k-j),
        omega v^2 = c = r' x r'':    v^2 omega^(k) = c^(k) - sum_{j<k} C(k,j) omega^(j) (v^2)^(k-j),

    s^(k) and c^(k) from the curve's derivatives up to K + 2 (CasADi AD in t).  For K = 2 they
    are the identities :func:`_paper_signals` writes out.  Chosen over differentiating
    v = sqrt(x'^2 + y'^2) and omega = c / v^2 in t by CasADi K times, as smaller: for the figure
    eight, instructions of ca.Function(..., {"cse": True}).n_instructions() (order 2, by
    _paper_signals: 132)

        K          1    2    3    4    5
        here      92  130  177  244  313
        AD in t   99  153  250  432  785
    """
    x, y, th = REFERENCES[kind].curve(t, P)
    dx, dy = [x], [y]
    for _ in range(K + 2):
        dx.append(ca.jacobian(dx[-1], t))
        dy.append(ca.jacobian(dy[-1], t))
    v = ca.sqrt(dx[1] * dx[1] + dy[1] * dy[1])
    v2 = v * v
    vs, q, omegas = [v], [v2], [_cross(dx, dy, 0) / v2]  # v^(k), (v^2)^(k), omega^(k)
    for k in range(1, K + 1):
        s = _half_square(dx[1:], k) + _half_square(dy[1:], k)
        vs.append((s - _half_square(vs, k, inner=True)) / v if k > 1 else s / v)
        q.append(2 * _half_square(vs, k))
        c = _cross(dx, dy, k)
        for j in range(k):
            c = c - math.comb(k, j) * omegas[j] * q[k - j]
        omegas.append(c / v2)
    pairs = [e for k in range(1, K + 1) for e in (vs[k], omegas[k])]
    return ca.vertcat(x, y, th, v, omegas[0], *pairs)


def reference_function(kind: str, order: int = 2) -> ca.Function:
    """CasADi Function ref(t, P) -> the 5 + 2 order signals; P from :func:`reference_inputs`."""
    t, P = ca.SX.sym("t"), ca.SX.sym("P", N_REF_INPUTS)
    name = f"ref_{kind}" if order == 2 else f"ref{order}_{kind}"
    return ca.Function(name, [t, P], [reference_signals(kind, t, P, order)], ["t", "P"], ["ref"])


def evaluate(kind: str, params, times, order: int = 2) -> np.ndarray:
    """Reference signals at the given times, shape (len(times), 5 + 2 order)."""
    times = np.atleast_1d(np.asarray(times, dtype=float))
    P = reference_inputs(kind, params)
    f = reference_function(kind, order).map(len(times))
    return np.array(f(times[None, :], np.tile(P[:, None], (1, len(times))))).T
