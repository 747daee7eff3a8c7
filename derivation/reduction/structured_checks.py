"""The structured route's checks (structured.py), numeric: the closed-form route's symbolic
identities (derive.check_identities) cannot be read off an SX graph, so they are evaluated at the
straight configuration and at random admissible points (constraints._random_points), with the
default parameters scaled by 0.5..1.5:

* two degrees of freedom: rank A = N and rank S = 2 (else a DescriptionError: the links' lengths
  and hinge offsets do not determine the chain's motion);
* S^T A^T = 0 (14): the kinematic matrix annihilates the constraints;
* M symmetric, M1bar = S^T M S symmetric positive definite (the kinetic energy's matrices);
* the emitted M1bar, Bbar and hbar = M2bar eta + Ebar (the robots' frames, body_frames.py) equal the
  world frame's virtual power over the points (structured.py's ``*_points``), and hbar equals M2bar eta
  + Ebar as emitted, at random eta: two constructions of what the step computes.
"""

from __future__ import annotations

import numpy as np

from ..constraints.nonholonomic import _random_points
from ..description.chain import DescriptionError
from .structured import StructuredModel

#: Relative tolerance of the numeric identities (the values are O(1)..O(1e3) at the defaults).
TOLERANCE = 1e-9


def sample_points(st: StructuredModel, n: int = 8) -> list[tuple[np.ndarray, np.ndarray]]:
    """(q, p) at the straight configuration with the defaults, then at ``n`` random admissible points."""
    model = st.model
    straight = (np.zeros(model.q.rows), np.array([float(p.default) for p in model.declarations]))
    out = [straight]
    for subs in _random_points(model, n):
        out.append((np.array([float(subs[s]) for s in model.q]),
                    np.array([float(subs[p.symbol]) for p in model.declarations])))
    return out


#: Emitted quantity -> the world frame's construction of it (body_frames.py against structured.py).
FRAME_PAIRS = ("M1bar", "M1bar_points", "Bbar", "Bbar_points", "hbar", "hbar_points")


def frames_disagree(frames: dict, q: np.ndarray, eta: np.ndarray, p: np.ndarray) -> str | None:
    """Where the robots' frames and the points' virtual power differ at (q, eta, p), which quantity; else None."""
    val = {k: np.array(fn(q, eta, p)) for k, fn in frames.items()}
    pairs = [(FRAME_PAIRS[i], FRAME_PAIRS[i + 1]) for i in range(0, len(FRAME_PAIRS), 2)]
    pairs.append(("hbar", "M2bar eta + Ebar"))
    val["M2bar eta + Ebar"] = val["M2bar"] @ eta[:, None] + val["Ebar"]
    for emitted, other in pairs:
        a, b = val[emitted], val[other]
        if np.max(np.abs(a - b)) > TOLERANCE * (1 + max(np.max(np.abs(a)), np.max(np.abs(b)))):
            return f"{emitted} in the robots' frames differs from {other} by virtual power over the points"
    return None


def check_structured(st: StructuredModel) -> list[str]:
    """Raise DescriptionError where the chain has not two degrees of freedom; return the identities that
    fail (derive raises DerivationError with the first)."""
    model = st.model
    f = {k: st.numeric(k, ("q", "p")) for k in ("A", "S", "M", "M1bar")}
    frames = {k: st.numeric(k, ("q", "eta", "p")) for k in FRAME_PAIRS + ("M2bar", "Ebar")}
    rng = np.random.default_rng(3)
    for i, (q, p) in enumerate(sample_points(st)):
        A, S, M, M1 = (np.array(f[k](q, p)) for k in ("A", "S", "M", "M1bar"))
        if np.linalg.matrix_rank(A, tol=1e-10) != model.n_robots or np.linalg.matrix_rank(S, tol=1e-10) != 2:
            at = "the straight configuration with the default parameters" if i == 0 else f"q = {np.round(q, 4)}"
            raise DescriptionError(f"model {model.name!r}: the chain does not have two degrees of freedom at {at}; "
                                   "check the links' lengths d and hinge offsets e")
        scale = 1 + np.max(np.abs(A)) * np.max(np.abs(S))
        if np.max(np.abs(S.T @ A.T)) > TOLERANCE * scale:
            return [f"model {model.name!r}: S^T A^T = 0 (14) does not hold (structured route)"]
        if np.max(np.abs(M - M.T)) > TOLERANCE * (1 + np.max(np.abs(M))):
            return [f"model {model.name!r}: M(q) is not symmetric (structured route)"]
        if np.max(np.abs(M1 - M1.T)) > TOLERANCE * (1 + np.max(np.abs(M1))) or np.min(np.linalg.eigvalsh(M1)) <= 0:
            return [f"model {model.name!r}: M1bar is not symmetric positive definite (structured route)"]
        if (why := frames_disagree(frames, q, rng.normal(size=2), p)) is not None:
            return [f"model {model.name!r}: {why} (structured route)"]

    return []


__all__ = ["check_structured", "sample_points", "TOLERANCE"]
