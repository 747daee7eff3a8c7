"""The unicycle reference (22)-(24) of P_N with as many exact derivatives as a law needs, and
the chain's ideal configuration along it (issue 9, items 1-2, derivation only).

Signals.  ``reference_symbols(K)`` is the paper's ref vector extended by pairs of derivatives::

    ref = [x_d, y_d, theta_d, v_d, omega_d, v_d_dot, omega_d_dot, ..., v_d^(K), omega_d^(K)]

named with one ``d`` per derivative before ``dot`` (v_d_dot, v_d_ddot, v_d_dddot, v_d_ddddot, ...);
for K = 2 it is the paper's nine signals, the same SymPy symbols as ``model.ref``.  Each signal's
rate is the next one (22)-(24); the highest pair has no rate, so whatever is differentiated
must not contain it (:func:`ref_derivative` refuses).

Flat output.  P_N's desired path y_d(t) = (x_d, y_d) has y_d^(j) = R(theta_d) r_j with
r_1 = [v_d, 0] and r_{j+1} = omega_d J r_j + dr_j/dt (J the rotation by +pi/2): r_j holds the
speed and turn-rate derivatives only, so the law meets theta_d through theta_N - theta_d alone.

Ideal configuration.  When P_N follows y_d exactly, theta_N = theta_d and v_N = v_d, and each
hinge (on the axle) gives the heading of the robot ahead: link i is fixed to robot i+1 and
P_i's no-slip constraint reads theta_{i+1}_dot = v_{i+1} tan(phi_i) / d_i with
phi_i = theta_i - theta_{i+1} and v_i = v_{i+1} / cos(phi_i) (S(q) of constraints.py), so

    phi_i = atan(d_i omega_{i+1} / v_{i+1}),   omega_i = omega_{i+1} + phi_i_dot,

from i = N - 1 down to 1.  The atan keeps |phi_i| < pi/2 wherever v_d != 0; how close it comes
(a tight turn, a slow reference) is what a runtime checks along the path.
"""

from __future__ import annotations

import sympy as sp

from ..description.chain import ChainModel, DescriptionError
from ..description.model import omega_d, theta_d, v_d, x_d, y_d

J = sp.Matrix([[0, -1], [1, 0]])


def rotation(angle: sp.Expr) -> sp.Matrix:
    return sp.Matrix([[sp.cos(angle), -sp.sin(angle)], [sp.sin(angle), sp.cos(angle)]])


def ref_symbol(base: str, k: int) -> sp.Symbol:
    """The k-th derivative of ``v_d`` or ``omega_d``: v_d, v_d_dot, v_d_ddot, v_d_dddot, ..."""
    return sp.Symbol(base if k == 0 else f"{base}_{'d' * (k - 1)}dot", real=True)


def reference_symbols(K: int) -> sp.Matrix:
    """[x_d, y_d, theta_d, v_d, omega_d] and the pairs (v_d^(k), omega_d^(k)), k = 1..K."""
    pairs = [ref_symbol(b, k) for k in range(1, K + 1) for b in ("v_d", "omega_d")]
    return sp.Matrix([x_d, y_d, theta_d, v_d, omega_d, *pairs])


def reference_rates(K: int) -> dict[sp.Symbol, sp.Expr]:
    """(22)-(24) and d/dt v_d^(k) = v_d^(k+1), d/dt omega_d^(k) = omega_d^(k+1), k < K."""
    rates = {x_d: v_d * sp.cos(theta_d), y_d: v_d * sp.sin(theta_d), theta_d: omega_d}
    for b in ("v_d", "omega_d"):
        rates.update({ref_symbol(b, k): ref_symbol(b, k + 1) for k in range(K)})
    return rates


def ref_derivative(expr, K: int):
    """d/dt of an expression in the reference signals along :func:`reference_rates`."""
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(lambda e: ref_derivative(e, K))
    top = {ref_symbol("v_d", K), ref_symbol("omega_d", K)} & sp.sympify(expr).free_symbols
    if top:
        raise ValueError(f"{sorted(map(str, top))} has no rate in reference_symbols({K}); use K + 1")
    return sum((sp.diff(expr, s) * r for s, r in reference_rates(K).items()), sp.S.Zero)


def flat_output_reference(n: int, K: int) -> list[sp.Matrix]:
    """[r_1, ..., r_n] with y_d^(j) = R(theta_d) r_j: the desired path's derivatives in the
    reference's own frame (functions of v_d, omega_d and their derivatives only)."""
    r = [sp.Matrix([v_d, 0])]
    while len(r) < n:
        r.append((omega_d * J * r[-1] + ref_derivative(r[-1], K)).applyfunc(sp.expand))
    return r


def ideal_configuration(model: ChainModel, K: int | None = None) -> dict[str, object]:
    """The chain's configuration when P_N follows the reference exactly (on-axle hinges only).

    Returns ``theta`` (theta_1..theta_N), ``phi`` (phi_1..phi_{N-1}), ``v`` and ``omega``
    (each robot's axle speed and heading rate), ``q`` (the model's order) and ``xi``
    ([v_d, v_d_dot, ..., v_d^(N-1)], the flat law's extension states on the reference), all in
    the reference signals and the link lengths.  ``omega[0]`` is the ideal omega_1 and needs
    the derivatives up to omega_d^(N-1), v_d^(N-1): K defaults to N.
    """
    if not model.on_axle:
        raise DescriptionError(f"model {model.name!r}: the ideal configuration assumes every hinge on an axle "
                               "(e = 0)")
    N = model.n_robots
    K = N if K is None else K
    theta, v, omega, phi = [sp.S.Zero] * N, [sp.S.Zero] * N, [sp.S.Zero] * N, [sp.S.Zero] * max(N - 1, 0)
    theta[N - 1], v[N - 1], omega[N - 1] = theta_d, v_d, omega_d
    for i in range(N - 1, 0, -1):  # link i: robot i+1 -> robot i (0-based lists: robot i at i-1)
        d = model.links[i - 1].d.symbol
        phi[i - 1] = sp.atan(d * omega[i] / v[i])
        theta[i - 1] = theta[i] + phi[i - 1]
        v[i - 1] = v[i] / sp.cos(phi[i - 1])
        omega[i - 1] = omega[i] + ref_derivative(phi[i - 1], K)
    xi = [ref_symbol("v_d", k) for k in range(N)]
    q = sp.Matrix([x_d, y_d, *theta[::-1]])
    return {"theta": theta, "phi": phi, "v": v, "omega": omega, "q": q, "xi": xi}


def unicycle_signals(xc: sp.Expr, yc: sp.Expr, t: sp.Symbol, K: int) -> sp.Matrix:
    """The ref vector of :func:`reference_symbols` for a closed-form path (xc(t), yc(t)):
    v = |r'|, omega = (r' x r'') / v^2 and their derivatives in t, exact (flatness of the
    unicycle); theta_d = atan2(yc', xc') (only its sine and cosine enter the laws)."""
    x1, y1 = sp.diff(xc, t), sp.diff(yc, t)
    v = sp.sqrt(x1**2 + y1**2)
    om = (x1 * sp.diff(yc, t, 2) - y1 * sp.diff(xc, t, 2)) / (x1**2 + y1**2)
    pairs = [sp.diff(f, t, k) for k in range(1, K + 1) for f in (v, om)]
    return sp.Matrix([xc, yc, sp.atan2(y1, x1), v, om, *pairs])


__all__ = ["reference_symbols", "reference_rates", "ref_derivative", "flat_output_reference",
           "ideal_configuration", "unicycle_signals", "ref_symbol", "rotation", "J"]
