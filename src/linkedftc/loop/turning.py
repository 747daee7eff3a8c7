"""The reference against the smallest turn the trailers can follow (issue 19, item 5).

A law whose manifest entry carries ``zero_dynamics`` (the look-ahead law of every chain,
derivation/laws/trailer_dynamics.py) leaves the trailers free: on a steady circle of radius R of
the tracked point (the point ell ahead of P1), robot i's axle point P_i runs on a circle of radius
R_i with

    R_1^2 = R^2 - ell^2,    R_{i+1}^2 = R_i^2 + e_i^2 - d_i^2,

and link i settles at phi_i = atan2(d_i, R_{i+1}) + atan2(e_i, R_i).  The run stops ("jackknife")
where |phi_i| reaches pi/2.  So a steady turn is held only while, for every link,

    R_{i+1}^2 > 0         (the trailer has a steady circle and moves forward: stable), and
    R_i > d_i if e_i > 0  (phi_i < pi/2: with the hinge behind P_i, phi_i passes pi/2 at R_i = d_i,
                           before R_{i+1} reaches 0),

i.e. R_i^2 > d_i^2 - min(e_i, 0)^2 (:func:`steady_turn_bound`).  A reference that turns tighter
than that only briefly (the figure eight's tightest part) is followed anyway: the trailers lag
and never reach their steady angle.  :func:`trailer_problem` decides those cases by integrating
the kinematic closed loop q_dot = S(q) eta_c(q, ref(t)) (the dynamic laws (52) holding
eta = eta_c) from the scenario's start, with the model's emitted functions only: whether a link
reaches pi/2 or a trailer moves backward (below the bound its link angle is then unstable, and it
drifts towards the jackknife) within the run.
docs/choices.md, "The reference against the trailers' smallest turn", has the measurements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ..model.generated import load_model, model_chain, model_manifest
from . import reference as ref
from .feasibility import check_times

#: The link angle at which a run stops (the loop's jackknife stop, LoopStructure.status_texts).
JACKKNIFE_ANGLE = math.pi / 2
#: The step of the kinematic integration (RK4), s: time constants are ell / v_d, d_i / v_i, 1 / kappa0.
KINEMATIC_STEP = 0.02
#: The most points of the kinematic integration (500 s at KINEMATIC_STEP).
MAX_POINTS = 25001


@dataclass(frozen=True)
class TurnBound:
    """The tightest steady turn of the tracked point the trailers can follow."""

    radius: float  # m, of the tracked point's path
    link: int  # the link that sets it
    ell: float  # m, the tracked point's distance ahead of P1


def has_trailer_bound(model: str, law: str) -> bool:
    """Whether ``law`` of ``model`` describes trailers left free (its manifest entry has ``zero_dynamics``)."""
    entry = next(e for e in model_manifest(model)["kinematic_laws"] if e["name"] == law)
    return bool(entry.get("zero_dynamics", {}).get("links"))


def lookahead_distance(model: str, law: str, gains: tuple[float, ...], parameters: tuple[float, ...]) -> float:
    """The tracked point's distance ahead of P1, from the law's ``output`` function at the straight
    configuration (every heading 0): y - P1 = (ell, 0)."""
    chain, f = model_chain(model), load_model(model)
    n_q = len(chain.coordinates)
    q, p = np.zeros(n_q), np.asarray(parameters, dtype=float)
    y = np.array(f[chain.law(law).functions["output"]](q, gains, p)).ravel()
    points = np.array(f["points"](q, p))
    p1 = points[:, chain.points.index("P1")]
    ahead, side = y - p1
    if abs(side) > 1e-9 * max(1.0, abs(ahead)):
        raise ValueError(f"law {law!r}: its tracked point is not on robot 1's heading ({ahead:g}, {side:g})")
    return float(ahead)


def steady_turn_bound(model: str, law: str, gains: tuple[float, ...], parameters: tuple[float, ...]) -> TurnBound:
    """The smallest radius of a steady turn of the tracked point for which every trailer has a
    steady circle with |phi_i| < pi/2 (module docstring), at the plant's ``parameters``."""
    chain = model_chain(model)
    values = dict(zip(model_manifest(model)["parameters"], parameters, strict=True))
    ell = lookahead_distance(model, law, gains, parameters)
    shrink, worst, link = 0.0, 0.0, 0  # shrink = R_1^2 - R_i^2 = sum_{j<i} (d_j^2 - e_j^2)
    for lk in chain.links:
        d, e = values[lk["d"]], (values[lk["e"]] if lk["e"] else 0.0)
        need = shrink + d * d - min(e, 0.0) ** 2  # on R_1^2
        if need > worst:
            worst, link = need, int(lk["link"])
        shrink += d * d - e * e
    return TurnBound(math.sqrt(ell * ell + worst), link, ell)


@lru_cache(maxsize=16)
def _signals(kind: str, n: int) -> ca.Function:
    """ref(2) of ``kind`` mapped over n times: (t [1 x n], P) -> [9 x n] (built once per kind and size)."""
    return ref.reference_function(kind, 2).map(n)


@lru_cache(maxsize=64)
def tightest_turn(kind: str, params: tuple[float, ...], duration: float, dt: float) -> tuple[float, float]:
    """(time, radius) of the reference's tightest turn |v_d / omega_d| on the checks' grid of the run
    (feasibility.check_times): the first time within 1e-9 of the smallest radius (t = 0 on a circle);
    radius inf for a straight line."""
    times = check_times(duration, dt)
    n = len(times)
    r = np.array(_signals(kind, n)(times[None, :], ref.reference_inputs(kind, params)))
    with np.errstate(divide="ignore"):
        radius = np.abs(r[3]) / np.abs(r[4])
    smallest = float(np.min(radius))
    k = int(np.argmax(radius <= smallest * (1 + 1e-9)))
    return float(times[k]), smallest


@lru_cache(maxsize=16)
def _kinematic_functions(model: str, law: str, kind: str, n: int) -> tuple[ca.Function, ca.Function]:
    """n RK4 steps of q_dot = S(q, p_plant) eta_c(q, ref(t), k, p), (q0, t [1 x n], h, P, k, p, p_plant) -> q
    [n_q x n], and, mapped over n, the speeds v_2 .. v_N of the trailers' axle points P_i along their
    headings (the ``points`` function's Jacobian times q_dot), (q, t, P, k, p, p_plant) -> [N-1 x n]."""
    chain, f = model_chain(model), load_model(model)
    lw = chain.law(law)
    n_p = len(model_manifest(model)["parameters"])
    q, t, h = ca.SX.sym("q", len(chain.coordinates)), ca.SX.sym("t"), ca.SX.sym("h")
    P, k = ca.SX.sym("P", ref.N_REF_INPUTS), ca.SX.sym("k", len(lw.gains))
    p, pp = ca.SX.sym("p", n_p), ca.SX.sym("pp", n_p)
    signals = ref.reference_function(kind, lw.ref_order)
    eta_c, S = f[lw.functions["eta_c"]], f["S"]

    def rate(tt, qq):
        return ca.mtimes(S(qq, pp), eta_c(qq, ca.SX(0, 1), signals(tt, P), k, p))

    k1 = rate(t, q)
    k2 = rate(t + h / 2, q + h / 2 * k1)
    k3 = rate(t + h / 2, q + h / 2 * k2)
    k4 = rate(t + h, q + h * k3)
    step = ca.Function("kinematic_step", [q, t, h, P, k, p, pp], [q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    points, q_dot, speeds = f["points"](q, pp), rate(t, q), []
    for i in range(2, chain.n_robots + 1):
        velocity = ca.mtimes(ca.jacobian(points[:, chain.points.index(f"P{i}")], q), q_dot)
        heading = q[chain.coordinates.index(chain.heading(i))]
        speeds.append(ca.cos(heading) * velocity[0] + ca.sin(heading) * velocity[1])
    speed = ca.Function("trailer_speeds", [q, t, P, k, p, pp], [ca.vertcat(*speeds)])
    return step.mapaccum("kinematic_steps", n), speed.map(n)


@dataclass(frozen=True)
class TrailerProblem:
    """What the kinematic closed loop does first to a trailer: link ``link`` reaches the jackknife
    angle, or robot ``link + 1`` moves backward (its link angle then unstable: it drifts towards one)."""

    time: float  # s
    link: int
    reverses: bool  # True: robot link + 1 moves backward; False: |phi_link| reached pi/2


@lru_cache(maxsize=64)
def trailer_problem(model: str, law: str, kind: str, params: tuple, gains: tuple, parameters: tuple,
                    plant: tuple, q0: tuple, duration: float) -> TrailerProblem | None:
    """The first :class:`TrailerProblem` of the kinematic closed loop (module docstring) within
    ``duration`` from the configuration ``q0`` (a non-finite state counts as a jackknife); None
    when every trailer moves forward with |theta_i - theta_{i+1}| < :data:`JACKKNIFE_ANGLE`.
    ``gains`` are the law's (k4 aside), ``parameters`` the controller's p, ``plant`` the plant's."""
    if model_chain(model).n_robots < 2:
        return None
    n = max(min(math.ceil(duration / KINEMATIC_STEP), MAX_POINTS - 1), 1)
    h = duration / n
    times = np.arange(1, n + 1) * h  # the time of each row: the end of its step
    steps, speeds = _kinematic_functions(model, law, kind, n)
    P = ref.reference_inputs(kind, params)
    k, p, pp = (np.asarray(v, dtype=float) for v in (gains, parameters, plant))
    q = np.array(steps(np.asarray(q0, dtype=float), (times - h)[None, :], h, P, k, p, pp))  # (n_q, n)
    v = np.array(speeds(q, times[None, :], np.tile(P[:, None], (1, n)), k, p, pp))  # (N - 1, n)
    theta = q[2:][::-1]  # theta_1 .. theta_N
    folded = ~(np.abs(theta[:-1] - theta[1:]) < JACKKNIFE_ANGLE)  # (N - 1, n); NaN counts
    backward = v < 0
    found = []
    for bad, reverses in ((folded, False), (backward, True)):
        if bad.any():
            j = int(bad.any(axis=0).argmax())
            found.append(TrailerProblem(float(times[j]), int(bad[:, j].argmax()) + 1, reverses))
    return min(found, key=lambda f: f.time) if found else None


__all__ = ["TurnBound", "TrailerProblem", "JACKKNIFE_ANGLE", "has_trailer_bound", "lookahead_distance",
           "steady_turn_bound", "tightest_turn", "trailer_problem"]
