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
from dataclasses import dataclass

import numpy as np

from ..errors import UsageError
from ..model.generated import load_model, model_chain
from . import reference as ref


@dataclass(frozen=True)
class PatternNeed:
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


def ideal_torques(sc, n_points: int = 2001) -> tuple[np.ndarray, dict[str, np.ndarray]]:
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
    return times, out


def pattern_needs(sc, n_points: int = 2001) -> list[PatternNeed]:
    times, torques = ideal_torques(sc, n_points)
    out = []
    for label, (tau, unmet) in torques.items():
        peak_i = np.argmax(np.abs(tau), axis=0)
        peaks = np.abs(tau)[peak_i, range(tau.shape[1])]
        out.append(PatternNeed(label, tuple(float(v) for v in peaks), tuple(float(times[i]) for i in peak_i), unmet))
    return out


__all__ = ["PatternNeed", "ideal_motion", "ideal_torques", "pattern_needs"]
