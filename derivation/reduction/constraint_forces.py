"""Constraint forces lambda(q, eta, tau, p) of the constrained Lagrange equations (12)-(16).

    M(q) qddot + E(q, qdot) = B(q) tau + A(q)^T lambda,     A(q) qdot = 0        (15), (12)

What lambda_i is.  Row i of A (13) is d(n_i . v_Pi)/d qdot: the velocity of robot i's axle
midpoint P_i along its right normal n_i = (sin theta_i, -cos theta_i) (constraints.py).  n_i is
a unit vector, so the rows need no normalising: a force F n_i at P_i does the virtual work
F n_i . dP_i = F A_i dq, its generalized force is F A_i^T, and lambda_i is that F, in N.  The
ground's lateral forces on robot i's two driven wheels both act along the axle line (through
P_i, along n_i), so their sum is one force on that line: lambda_i n_i is the total lateral force
the ground must exert on robot i's driven axle for it not to slip sideways (how it splits between
the two wheels is statically indeterminate; mu times the axle's normal load bounds the sum).
lambda_i > 0 pushes robot i towards its right, lambda_i < 0 towards its left; robot 1 first.
A single robot on a steady circle needs lambda = -m v omega: m v^2 / R towards the centre.  With
two or more robots lambda also depends on how the torques are shared (torques in the null space
of Bbar, one robot pushing while another brakes, load the link and so the axles sideways): a
slip check must use the torques actually applied.  tests/test_constraint_forces.py checks (15),
Newton-Euler for the whole chain and the single robot by hand.

How it is computed.  Along qdot = S eta (7), qddot = S eta_dot + Sdot eta with eta_dot of the
reduced dynamics (17), and f = M qddot + E - B tau = A^T lambda.  As A S = 0 and rank A = N,
A f = (A A^T) lambda: lambda is emitted as the solution of this N x N system, solved
numerically (A A^T is symmetric positive definite).  The only symbolic inverse is M1bar's, a
2 x 2 adjugate over its determinant (positive: M1bar is the kinetic energy's matrix), for
eta_dot.  Nothing is simplified, so the step stays cheap on long chains; CasADi's
common-subexpression elimination shares the repeated parts.  lambda does not depend on the
kinematic law.
"""

from __future__ import annotations

import sympy as sp

from ..description.chain import ChainModel
from ..description.model import NOMINAL
from .reduced import along_kinematics


def reduced_acceleration(M1bar: sp.Matrix, rhs: sp.Matrix) -> sp.Matrix:
    """eta_dot = M1bar^-1 (Bbar tau - M2bar eta - Ebar) of (50), by the 2 x 2 adjugate."""
    (m11, m12), (m21, m22) = M1bar.tolist()
    det = m11 * m22 - m12 * m21  # > 0: M1bar is positive definite
    return sp.Matrix([m22 * rhs[0] - m12 * rhs[1], m11 * rhs[1] - m21 * rhs[0]]) / det


def constraint_forces(M: sp.Matrix, E: sp.Matrix, B: sp.Matrix, A: sp.Matrix, S: sp.Matrix, Sdot: sp.Matrix,
                      M1bar: sp.Matrix, rhs: sp.Matrix, model: ChainModel = NOMINAL) -> dict[str, sp.Matrix]:
    """The two sides of (A A^T) lambda = A (M qddot + E - B tau) along qdot = S eta (15):
    ``lambda_rhs`` (N x 1) and ``AAt`` (N x N)."""
    # A f with qddot = S eta_dot + Sdot eta, multiplied out from the left: the small N-row
    # products first, so that eta_dot's large entries enter N * 2 products, not (N + 2)^2.
    AM = A * M
    AM_qddot = (AM * S) * reduced_acceleration(M1bar, rhs) + (AM * Sdot) * model.eta
    return {"lambda_rhs": AM_qddot + A * along_kinematics(E, S, model) - (A * B) * model.tau, "AAt": A * A.T}


__all__ = ["constraint_forces", "reduced_acceleration"]
