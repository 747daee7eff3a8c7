"""Can the working wheels hold the robots at rest against stuck motors (issue 10, item 1)?

At rest the reduced dynamics (17) ask nothing but Bbar tau = 0, with tau = diag(sigma_true) u +
tau_stuck on the plant (loop/plant.py): the working wheels must cancel what the stuck motors
push.  The smallest torque limit that lets them is a linear programme (:func:`holding_torque`);
:func:`unholdable_window` asks it of every failure window of a schedule.
"""

from __future__ import annotations

import numpy as np

from ..model.generated import load_model
from .input_stream import FailureSchedule


def holding_torque(Bbar: np.ndarray, sigma_true: np.ndarray, tau_stuck: np.ndarray) -> float:
    """The smallest limit max_j |tau_j| with which the working wheels cancel the stuck torques at
    rest: Bbar (sigma_true tau + tau_stuck) = 0 (at rest the reduced dynamics (17) ask nothing
    else); inf when no torque of the working wheels can (a linear programme)."""
    from scipy.optimize import linprog

    working = np.flatnonzero(sigma_true > 0)
    A = Bbar[:, working] * sigma_true[working]
    b = -Bbar @ tau_stuck
    n = len(working)
    if n == 0:
        return 0.0 if np.allclose(b, 0) else float("inf")
    # minimise t subject to A tau = b, -t <= tau_j <= t; the variables are (tau, t)
    c = np.r_[np.zeros(n), 1.0]
    A_ub = np.block([[np.eye(n), -np.ones((n, 1))], [-np.eye(n), -np.ones((n, 1))]])
    res = linprog(c, A_ub=A_ub, b_ub=np.zeros(2 * n), A_eq=np.c_[A, np.zeros(len(b))], b_eq=b,
                  bounds=[(None, None)] * n + [(0, None)], method="highs")
    return float(res.x[-1]) if res.status == 0 else float("inf")


def unholdable_window(model: str, parameters, q0, schedule: FailureSchedule,
                      tau_max: float) -> tuple[int, float] | None:
    """The first window of ``schedule`` with a stuck motor (its inputs carry the stuck torques
    after sigma_true, :class:`~.input_stream.FailureSchedule`) whose working wheels need more than
    ``tau_max`` to hold the robots at rest at the configuration ``q0``: (its index, the torque
    they need, inf when none can); None when every window can be held."""
    n = len(load_model(model).chain.wheels)
    if not schedule.inputs or len(schedule.inputs[0]) == n:  # no stuck motor in the schedule
        return None
    Bbar = np.array(load_model(model)["Bbar"](q0, parameters))
    for i, row in enumerate(schedule.inputs):
        sigma, stuck = np.array(row[:n]), np.array(row[n:])
        if not stuck.any():
            continue
        need = holding_torque(Bbar, sigma, stuck)
        if need > tau_max * (1 + 1e-9):
            return i, need
    return None


__all__ = ["holding_torque", "unholdable_window"]
