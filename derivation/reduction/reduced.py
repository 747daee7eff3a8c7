"""Reduced dynamics (17)-(18) in eta = [v_N, omega_1], and the forward dynamics (50).

Substituting qddot = S eta_dot + Sdot eta into (15) and multiplying by S^T removes the
constraint forces (S^T A^T = 0, eq. 14):

    M1bar eta_dot + M2bar eta + Ebar = Bbar tau                               (17)
    M1bar = S^T M S,  M2bar = S^T M Sdot,  Ebar = S^T E,  Bbar = S^T B        (18)

Sdot is taken along qdot = S eta, so M2bar depends on eta.  M1bar is never inverted here:
(50) is emitted as the right-hand side ``Bbar tau - M2bar eta - Ebar`` and solved
numerically against M1bar.  Simplification is bounded (:data:`.symbolic.SIMPLIFY_OPS`).
"""

from __future__ import annotations

import sympy as sp

from ..description.chain import ChainModel
from ..description.model import NOMINAL, q
from ..symbolic import simplify_relative


def along_kinematics(expr, S: sp.Matrix, model: ChainModel = NOMINAL):
    """Substitute qdot = S(q) eta (7)."""
    return expr.subs(dict(zip(model.qdot, S * model.eta, strict=True)))


def reduced_dynamics(M: sp.Matrix, E: sp.Matrix, B: sp.Matrix, S: sp.Matrix,
                     model: ChainModel = NOMINAL) -> dict[str, sp.Matrix]:
    """M1bar, M2bar, Ebar, Bbar of (18) and the right-hand side of (17)."""
    Sdot = along_kinematics(model.time_derivative(S), S, model)
    M1bar = simplify_relative(S.T * M * S, model)
    M2bar = simplify_relative(S.T * M * Sdot, model)
    Ebar = simplify_relative(S.T * along_kinematics(E, S, model), model)
    Bbar = simplify_relative(S.T * B, model)
    rhs = Bbar * model.tau - M2bar * model.eta - Ebar
    return {"Sdot": Sdot, "M1bar": M1bar, "M2bar": M2bar, "Ebar": Ebar, "Bbar": Bbar, "rhs": rhs}


__all__ = ["reduced_dynamics", "along_kinematics", "q"]
