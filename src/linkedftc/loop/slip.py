"""The no-slip check of a run (issue 10, item 6), inside the compiled step.

The model's wheels cannot slip sideways: the constraints (12) hold whatever the torques, and the
ground supplies whatever lateral force lambda_i they demand (M q'' + E = B tau + A^T lambda,
(15); the derivation emits ``constraint_forces(q, eta, tau, p)``: derivation/reduction/constraint_forces.py).
A real tyre gives at most mu N_i, mu the tyre-ground friction coefficient and N_i the normal load
on robot i's driven axle.  The check logs, for each robot,

    slip_i = |lambda_i| / (mu_i s_i m_i g),

where s_i is the share of robot i's weight m_i g on its driven axle (the rest on its castors) and
m_i its mass in the simulated plant (the [plant] value under mismatch).  slip_i > 1 means the
no-slip model, and so the run, was not valid there.  The step keeps the running peak of slip_i
and the time spent above 1, at every integration step (not only at the logged rows), for
``summary.json``.  The torques are the applied ones (sigma_true u, limits and stuck motors
included): with two or more robots lambda depends on how the torques are shared.

The link's own weight (models with a massive link) is not counted in N_i: the load it adds to the
axles depends on where its ends bear, which the planar model does not know; leaving it out
errs on the side of a warning.
"""

from __future__ import annotations

import casadi as ca

from ..model.generated import model_manifest
from .structure import LoopStructure

#: m/s^2, standard gravity.
GRAVITY = 9.80665


def friction_inputs(mu: float, shares: tuple[float, ...]) -> list[float]:
    """The P entries of the check: mu_i s_i g of each robot (times m_i inside the step)."""
    return [mu * s * GRAVITY for s in shares]


def slip_terms(st: LoopStructure, f, P, X, q, eta, tau, p_plant, dt):
    """(the state's next running peak and time above 1, the logged slip_i) — both empty when the
    run does not check slip."""
    if not st.slip:
        return [], []
    XL, L = st.x_layout, st.p_layout
    names = model_manifest(st.model)["parameters"]
    lam = f["constraint_forces"](q, eta, tau, p_plant)
    masses = ca.vertcat(*[p_plant[names.index(r["m"])] for r in st.chain.robot_parameters])
    ratio = ca.fabs(lam) / (P[L["friction"]] * masses)
    peak = ca.fmax(X[XL["slip_peak"]], ratio)
    above = X[XL["slip_time"]] + dt * (ratio > 1)
    return [peak, above], list(ca.vertsplit(ratio))
