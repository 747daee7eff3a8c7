"""The machinery of the paper check: records, random points, symbolic-then-numeric comparison."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from ..constraints.nonholonomic import link_point_speed
from ..derive import Derived
from ..description import model as mdl
from ..laws.kinematic import total_derivative, tracking_errors
from ..symbolic import is_zero, phi
from .paper import equations as P

N_POINTS = 64  # random points of a numerical comparison
RTOL = 1e-9  # |printed - derived| <= RTOL * max(1, |printed|, |derived|)
SEED = 20170627
STATUSES = ("verified", "erratum", "failed")


@dataclass(frozen=True)
class Record:
    id: str
    equation: str
    status: str  # "verified" | "erratum" | "failed"
    detail: str
    #: For typesetting only (derivation.rendering.verification), never in as_dict / --json: the printed
    #: item as transcribed (derivation.checks.paper.equations, in the paper's symbols), the derived one, and for
    #: an erratum the consistent form where it is an expression; None where there is none.
    printed: object = field(default=None, compare=False, repr=False)
    derived: object = field(default=None, compare=False, repr=False)
    consistent: object = field(default=None, compare=False, repr=False)

    def as_dict(self) -> dict[str, str]:
        return {"id": self.id, "equation": self.equation, "status": self.status, "detail": self.detail}


def _ok(good: bool) -> str:
    return "verified" if good else "failed"


# --- numerical evaluation ------------------------------------------------------------------
class _Points:
    """Random values for every symbol, drawn on first use, on the admissible set:
    |theta1 - theta2| < 1.2, |e_theta| < 1.2, v_d in (0.3, 2), parameters in (0.2, 2)."""

    def __init__(self, n: int, rng: np.random.Generator):
        self.n, self.rng = n, rng
        th2 = rng.uniform(-np.pi, np.pi, n)
        self.vals: dict[sp.Symbol, np.ndarray] = {
            mdl.theta2: th2,
            mdl.theta1: th2 + rng.uniform(-1.2, 1.2, n),
            mdl.theta_d: th2 - rng.uniform(-1.2, 1.2, n),
            mdl.v_d: rng.uniform(0.3, 2.0, n),
        }

    def __getitem__(self, s: sp.Symbol) -> np.ndarray:
        if s not in self.vals:
            lo = 0.2 if s.is_positive else -2.0
            self.vals[s] = self.rng.uniform(lo, 2.0, self.n)
        return self.vals[s]

    def value(self, expr) -> np.ndarray:
        """Values of a scalar or matrix expression, shape (entries, n)."""
        entries = list(expr) if isinstance(expr, sp.MatrixBase) else [expr]
        out = np.empty((len(entries), self.n))
        for i, e in enumerate(entries):
            e = sp.sympify(e)
            syms = sorted(e.free_symbols, key=str)
            f = sp.lambdify(syms, e, "numpy")
            out[i] = np.broadcast_to(np.asarray(f(*[self[s] for s in syms]), dtype=float), (self.n,))
        return out


_EPS = sp.Symbol("epsilon", real=True)  # e_theta = theta2 - theta_d
#: A change of variables (theta_d, theta2, theta1) -> (theta_d, e_theta, theta1 - theta2); being
#: invertible it keeps zero-ness, and simplification in the relative angles is much faster.
_RELATIVE = {mdl.theta1: mdl.theta_d + _EPS + phi, mdl.theta2: mdl.theta_d + _EPS}


def _symbolic_zero(expr) -> bool:
    """derivation.symbolic.is_zero, in the relative angles when the reference angle appears."""
    if mdl.theta_d in expr.free_symbols:
        expr = expr.xreplace(_RELATIVE)
    return is_zero(expr)


def _key(expr):
    """A hashable form of a scalar or matrix expression."""
    return sp.ImmutableMatrix(expr) if isinstance(expr, sp.MatrixBase) else sp.sympify(expr)


#: Below this a relative error is round-off: its digits depend on the NumPy/LAPACK build and
#: the CPU's kernels, so reports (docs/verification.md is committed) state only the bound.
ROUNDOFF = 1e-12


def error_text(err: float, floor: float = ROUNDOFF) -> str:
    """An error as reports print it: the value, or ``< floor`` below ``floor`` (round-off by
    default; an integrator's tolerance level for a deviation of a numerical solution)."""
    return f"< {floor:g}" if err < floor else f"{err:.1e}"


def _max_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.maximum(np.abs(a), np.abs(b)))))


class _Checker:
    """The derived quantities, the map from paper symbols to them, and the comparisons."""

    def __init__(self, dv: Derived):
        self.dv = dv
        S = self.S = dv["S"]
        err = tracking_errors()
        self.e = {"x": err["e_x"], "y": err["e_y"], "theta": err["e_theta"]}
        self.zdot = total_derivative(dv["z"], S)
        self.model_of = {  # paper symbol -> derived expression in q, eta and the reference
            P.v1: link_point_speed(),
            P.e_x: self.e["x"], P.e_y: self.e["y"], P.e_theta: self.e["theta"],
            P.e_x_dot: total_derivative(self.e["x"], S),
            P.e_y_dot: total_derivative(self.e["y"], S),
            P.e_theta_dot: total_derivative(self.e["theta"], S),
            mdl.theta2dot: (S * mdl.eta)[2], mdl.theta1dot: (S * mdl.eta)[3],
            P.alpha1: dv["alpha"][0], P.alpha2: dv["alpha"][1],
            **dict(zip((P.z1, P.z2, P.z3, P.z4), dv["z"], strict=True)),
        }
        self.pts = _Points(N_POINTS, np.random.default_rng(SEED))
        self.transcribed: dict = {}  # to_model's result -> its argument, to show what was printed

    def to_model(self, expr):
        """Replace the paper symbols (e_x, z_i, alpha_i, ...) by the derived expressions."""
        out = sp.sympify(expr).xreplace(self.model_of)
        self.transcribed[_key(out)] = expr
        return out

    def shown(self, printed):
        """``printed`` as transcribed: the argument of the to_model call that gave it, if any."""
        return self.transcribed.get(_key(printed), printed)

    def agree(self, printed, derived, symbolic: bool = True) -> tuple[bool, str]:
        """Numerically at random points first; then, if asked and they agree, symbolically."""
        p = sp.Matrix([printed]) if not isinstance(printed, sp.MatrixBase) else printed
        q = sp.Matrix([derived]) if not isinstance(derived, sp.MatrixBase) else derived
        if p.shape != q.shape:
            return False, f"shape {p.shape} printed, {q.shape} derived"
        err = _max_err(self.pts.value(p), self.pts.value(q))
        if err > RTOL:
            return False, f"differs numerically (max rel. error {err:.2e} at {N_POINTS} random points)"
        if symbolic and _symbolic_zero(p - q):
            return True, "symbolically (is_zero of the difference)"
        how = "" if not symbolic else "; symbolic simplification inconclusive"
        return True, f"numerically at {N_POINTS} random points (max rel. error {error_text(err)}){how}"

    def match(self, rid: str, equation: str, printed, derived, symbolic: bool = True,
              note: str = "") -> Record:
        good, how = self.agree(printed, derived, symbolic)
        text = ("printed = derived, " if good else "printed != derived: ") + how
        return Record(rid, equation, _ok(good), text + (f". {note}" if note else ""),
                      self.shown(printed), derived)

    def erratum(self, rid: str, equation: str, printed, derived, corrected: str,
                evidence: list[tuple[str, bool]], symbolic: bool = True, consistent=None) -> Record:
        """``printed`` vs ``derived``; if they differ, an erratum when all evidence holds.
        ``consistent``: the corrected form as an expression, for typesetting (default: derived)."""
        good, how = self.agree(printed, derived, symbolic)
        shown = self.shown(printed)
        if good:
            return Record(rid, equation, "verified", f"printed = derived, {how}", shown, derived)
        ev = "; ".join(f"{text} [{'yes' if ok else 'NO'}]" for text, ok in evidence)
        status = "erratum" if all(ok for _, ok in evidence) else "failed"
        return Record(rid, equation, status, f"printed != derived ({how}). Consistent form: "
                      f"{corrected}. Evidence: {ev}", shown, derived,
                      derived if consistent is None else consistent)


