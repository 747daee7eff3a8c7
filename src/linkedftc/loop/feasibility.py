"""What the reference asks of each failure pattern: the torques along the ideal motion (issue 10, item 2).

Where the chain's configuration along the reference is algebraic (a law with an ``ideal``
function, the flat law of every on-axle chain), the ideal motion is known exactly before any
simulation: q*(t) and the law's states xi*(t) from ``ideal(ref(t), p)``, its quasi-velocities
eta*(t) = eta_c(q*, xi*, ref) (the law commands exactly the ideal motion there) and their
derivative eta*_dot = eta_c_dot(q*, eta*, xi*, ref).  The reduced dynamics (17) then give
the torques each pattern sigma needs (inverse dynamics),

    Bbar sigma tau = M1bar eta*_dot + M2bar eta* + Ebar,    tau = (Bbar sigma)^+ (...),

the minimum-norm solution, exactly zero on the failed wheels, as the dynamic laws (52) would ask
on the reference.  Its peak |tau_j| per wheel against the scenario's limits says which failures
the robots can absorb on this path with these motors.  The start (robots at rest, off the
reference) is not the ideal motion: the table is about the path, not the transient.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol

import numpy as np

from ..errors import UsageError
from ..model.generated import load_model, model_chain
from . import reference as ref


class _Reference(Protocol):
    @property
    def kind(self) -> str: ...
    @property
    def params(self) -> tuple[float, ...]: ...


class _Pattern(Protocol):
    @property
    def label(self) -> str: ...
    @property
    def sigma(self) -> tuple[int, ...]: ...


class _Scenario(Protocol):
    """What the feasibility check reads of a run's description (a ``scenarios.Scenario`` has it):
    the loop knows no scenario file, only these fields."""

    @property
    def model(self) -> str: ...
    @property
    def duration(self) -> float: ...
    @property
    def dt(self) -> float: ...
    @property
    def reference(self) -> _Reference: ...
    @property
    def plant_parameters(self) -> tuple[float, ...]: ...
    @property
    def bank(self) -> Sequence[_Pattern]: ...


@dataclass(frozen=True)
class PatternNeed:
    """The torque one pattern of the bank needs to follow the reference: its peak per wheel, when, and the unmet
    share."""

    pattern: str
    peak: tuple[float, ...]  # per wheel, N m (0 for failed wheels)
    at: tuple[float, ...]  # the time of each peak, s
    unmet: float  # the largest |Bbar sigma tau - need| / |need| on the path (> 0: a singular point)


def ideal_motion(model: str, law, kind: str, params, parameters, times: np.ndarray):
    """(ref, q*, xi*) at ``times``, one column each: the reference signals of ``law``'s order and
    the chain's ideal configuration and law states along it (``law``'s ``ideal`` function)."""
    n = len(times)
    P = np.tile(ref.reference_inputs(kind, params)[:, None], (1, n))
    r = np.array(ref.reference_function(kind, law.ref_order).map(n)(np.asarray(times)[None, :], P))
    p = np.tile(np.asarray(parameters, dtype=float)[:, None], (1, n))
    rows = np.array(load_model(model)[law.functions["ideal"]].map(n)(r, p))
    n_q = rows.shape[0] - law.n_states
    return r, rows[:n_q], rows[n_q:]


def ideal_torques(sc: _Scenario, n_points: int = 2001) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(times, pattern label -> (torques (n, n_wheels), the largest relative shortfall)) along the
    ideal motion of ``sc``'s reference (with the plant's parameters: the robots as they are)."""
    chain = model_chain(sc.model)
    law = next((law for law in chain.laws if "ideal" in law.functions), None)
    if law is None:
        raise UsageError(f"model '{sc.model}': its configuration along a reference is not algebraic (none of its "
                         "laws has an 'ideal' function: a hinge offset), so the torques the reference asks cannot be "
                         "computed before a run; simulate it instead")
    f = load_model(sc.model)
    n = max(2, min(n_points, math.ceil(sc.duration / sc.dt) + 1))
    times = np.linspace(0.0, sc.duration, n)
    r, q, xi = ideal_motion(sc.model, law, sc.reference.kind, sc.reference.params, sc.plant_parameters, times)
    p = np.tile(np.asarray(sc.plant_parameters, dtype=float)[:, None], (1, n))
    k = np.ones((len(law.gains), n))  # on the reference the feedback terms vanish: any gains
    eta = np.array(f[law.functions["eta_c"]].map(n)(q, xi, r, k, p))
    eta_dot = np.array(f[law.functions["eta_c_dot"]].map(n)(q, eta, xi, r, k, p))
    M1 = np.array(f["M1bar"].map(n)(q, p)).reshape(2, n, 2).transpose(1, 0, 2)
    M2 = np.array(f["M2bar"].map(n)(q, eta, p)).reshape(2, n, 2).transpose(1, 0, 2)
    E = np.array(f["Ebar"].map(n)(q, eta, p)).T
    w = len(chain.wheels)
    B = np.array(f["Bbar"].map(n)(q, p)).reshape(2, n, w).transpose(1, 0, 2)
    need = np.einsum("nij,jn->ni", M1, eta_dot) + np.einsum("nij,jn->ni", M2, eta) + E  # (n, 2)
    out = {}
    for pattern in sc.bank:
        Bs = B * np.asarray(pattern.sigma, dtype=float)
        tau = np.einsum("nij,nj->ni", np.linalg.pinv(Bs), need)
        tau[:, np.asarray(pattern.sigma) == 0] = 0.0  # a failed wheel: exactly nothing (pinv's round-off)
        miss = np.linalg.norm(np.einsum("nij,nj->ni", Bs, tau) - need, axis=1)
        out[pattern.label] = (tau, float(np.max(miss / np.maximum(np.linalg.norm(need, axis=1), 1e-9))))
    return times, out  # type: ignore[return-value]


def pattern_needs(sc: _Scenario, n_points: int = 2001) -> list[PatternNeed]:
    """For each pattern of the bank of scenario ``sc``, the torques the ideal tracking needs at ``n_points`` times
    of the reference."""
    times, torques = ideal_torques(sc, n_points)
    out = []
    for label, (tau, unmet) in torques.items():
        peak_i = np.argmax(np.abs(tau), axis=0)
        peaks = np.abs(tau)[peak_i, range(tau.shape[1])]
        out.append(PatternNeed(label, tuple(float(v) for v in peaks), tuple(float(times[i]) for i in peak_i), unmet))
    return out


#: The largest link angle |theta_i - theta_{i+1}| (rad) the ideal configuration along a reference
#: may need.  It always stays below pi/2 (phi_i = atan(d_i omega_{i+1} / v_{i+1}), flat_reference.py),
#: but as it nears pi/2 the robot ahead must move 1 / cos(phi_i) times faster and the flat law's
#: decoupling term D22 ~ cos^k(phi) vanishes: 80 deg (robot ahead at most 5.8 times faster per
#: link) is the limit (docs/choices.md).
LINK_ANGLE_LIMIT = math.radians(80.0)


#: The reference checks' time grid: 10 dt apart, at most this many points.
GRID_POINTS = 10001


def check_times(duration: float, dt: float) -> np.ndarray:
    """The times at which the reference checks look at a run (:data:`GRID_POINTS`)."""
    return np.linspace(0.0, duration, max(min(math.ceil(duration / (10 * dt)) + 1, GRID_POINTS), 2))


@lru_cache(maxsize=64)
def link_angle_problem(law: str, model: str, kind: str, params: tuple, parameters: tuple,
                         duration: float, dt: float) -> tuple[float, int, float] | None:
    """Can the chain follow the reference with bounded link angles?  (time, link, |angle|) of the
    first grid time (10 dt apart, at most 10001 points) where a link angle of ``law``'s ideal
    configuration along the reference reaches :data:`LINK_ANGLE_LIMIT` or is not finite; None
    when the whole reference is feasible.  For a law with an ``ideal`` function (the flat law's:
    its configuration along the reference is algebraic)."""
    times = check_times(duration, dt)
    _, q, _ = ideal_motion(model, model_chain(model).law(law), kind, params, parameters, times)
    rows = q.T  # [x, y, theta_N .. theta_1]
    N = rows.shape[1] - 2
    theta = rows[:, 2:2 + N][:, ::-1]  # theta_1 .. theta_N
    angles = np.abs(theta[:, :-1] - theta[:, 1:])  # link i: theta_i - theta_{i+1}
    bad = ~(angles < LINK_ANGLE_LIMIT)
    if bad.any():
        k = int(bad.any(axis=1).argmax())
        link = int(bad[k].argmax())
        return float(times[k]), link + 1, float(angles[k, link])
    return None


__all__ = ["PatternNeed", "ideal_motion", "ideal_torques", "pattern_needs", "LINK_ANGLE_LIMIT",
           "link_angle_problem", "check_times", "GRID_POINTS"]
