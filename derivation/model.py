"""The linked-2WD model: the one place that describes it (Ma et al., AMCS 2017, Fig. 1).

Geometry, seen from above::

                    Robot 1 (front)                 Y
                 ||=====||                          ^
          b1 {   || C1  ||  wheel 1l                |
                 ||  *--||--> theta1                +---> X   (inertial frame OXY)
                 ||  ^  ||
          b1 {   || P1  ||  wheel 1r        P1 = P2 + d (cos theta2, sin theta2)
                 ||=|===||                  C1 = P1 + a1 (cos theta1, sin theta1)
                    |  hinge (passive joint at P1)
                    |  link of length d, fixed to Robot 2 (its axis is theta2)
                 ||=|===||
          b2 {   || C2  ||  wheel 2l        C2 = P2 + a2 (cos theta2, sin theta2)
                 ||  *  ||
          b2 {   || P2  ||  wheel 2r        (x, y) = P2, the point the controller tracks
                 ||=====||
                    Robot 2 (rear)

P_i is the midpoint of robot i's driven axle, C_i its centre of mass, a_i = |P_i C_i|
(ahead of P_i), b_i half the wheel track, r_i the wheel radius.  The right wheel of robot
i touches the ground at P_i + b_i (sin theta_i, -cos theta_i); a positive torque on it
pushes the robot forward and turns it counter-clockwise.

Units: lengths in m, masses in kg, inertias I_mi in kg m^2 about C_i, angles in rad,
torques in N m, viscous wheel friction c_i in N m s/rad.  Every physical parameter is
declared once, as a :class:`Parameter` (name, unit, default, bound, description); its SymPy
symbol carries the bound as an assumption, and ``manifest.json`` carries the declaration to
the runtime, which checks scenarios against it and keeps no copy.

Generalized coordinates q = [x, y, theta2, theta1]; quasi-velocities eta = [v2, omega1]
(eq. 7); wheel torques tau = [tau_1r, tau_1l, tau_2r, tau_2l] (eq. 15).

A *model variant* adds physics without touching the derivation: it names its extra
parameters and gives a Rayleigh dissipation function of the wheel speeds.  To add one,
append a ``ModelVariant`` to ``MODELS`` below; ``linkedftc derive --model NAME`` then
emits it into ``generated/NAME/``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import sympy as sp

# --- symbols ---------------------------------------------------------------------------
x, y, theta2, theta1 = sp.symbols("x y theta2 theta1", real=True)
xdot, ydot, theta2dot, theta1dot = sp.symbols("xdot ydot theta2dot theta1dot", real=True)
v2, omega1 = sp.symbols("v2 omega1", real=True)
v2dot, omega1dot = sp.symbols("v2dot omega1dot", real=True)
tau_1r, tau_1l, tau_2r, tau_2l = sp.symbols("tau_1r tau_1l tau_2r tau_2l", real=True)


# Reference signals of the virtual unicycle (22)-(24) and their derivatives.
x_d, y_d, theta_d = sp.symbols("x_d y_d theta_d", real=True)
v_d, omega_d = sp.symbols("v_d omega_d", real=True)
v_d_dot, omega_d_dot, v_d_ddot, omega_d_ddot = sp.symbols(
    "v_d_dot omega_d_dot v_d_ddot omega_d_ddot", real=True
)
k1, k2, k3 = sp.symbols("k1 k2 k3", positive=True)

q = sp.Matrix([x, y, theta2, theta1])
qdot = sp.Matrix([xdot, ydot, theta2dot, theta1dot])
eta = sp.Matrix([v2, omega1])
eta_dot = sp.Matrix([v2dot, omega1dot])
tau = sp.Matrix([tau_1r, tau_1l, tau_2r, tau_2l])
ref = sp.Matrix([x_d, y_d, theta_d, v_d, omega_d, v_d_dot, omega_d_dot, v_d_ddot, omega_d_ddot])
gains = sp.Matrix([k1, k2, k3])

# --- parameters -------------------------------------------------------------------------
Bound = Literal["positive", "nonnegative", "real"]
#: A bound -> (the SymPy assumption its symbol carries, the test a value must pass).
BOUNDS: dict[str, tuple[str, Callable[[float], bool]]] = {
    "positive": ("positive", lambda v: v > 0),
    "nonnegative": ("nonnegative", lambda v: v >= 0),
    "real": ("real", lambda v: True),
}


@dataclass(frozen=True)
class Parameter:
    """One physical parameter: the single declaration the derivation, the manifest and the
    runtime's scenario checks all read.  ``symbol`` is made from ``name`` with the bound as
    its SymPy assumption (``positive=True`` ...), so the derivation assumes exactly what a
    scenario is allowed to set."""

    name: str
    unit: str
    default: float
    bound: Bound
    description: str
    symbol: sp.Symbol = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"parameter name {self.name!r} is not an identifier")
        if self.bound not in BOUNDS:
            raise ValueError(f"parameter {self.name}: bound {self.bound!r} is not one of {', '.join(BOUNDS)}")
        assumption, holds = BOUNDS[self.bound]
        if not (math.isfinite(self.default) and holds(self.default)):
            raise ValueError(f"parameter {self.name}: default {self.default!r} is not {self.bound}")
        object.__setattr__(self, "symbol", sp.Symbol(self.name, **{assumption: True}))

    def info(self) -> dict[str, object]:
        """The manifest's ``parameter_info`` entry."""
        return {"name": self.name, "unit": self.unit, "default": float(self.default), "bound": self.bound,
                "description": self.description}


#: The paper's parameters, in the order of the emitted ``p`` input (public contract); the
#: defaults are Section 4.1's robots (Fukao et al. 2000) and link.
NOMINAL_PARAMETERS: tuple[Parameter, ...] = (
    Parameter("a1", "m", 0.3, "nonnegative", "Robot 1: distance from the axle midpoint P1 to the centre of mass C1"),
    Parameter("a2", "m", 0.3, "nonnegative", "Robot 2: distance from the axle midpoint P2 to the centre of mass C2"),
    Parameter("b1", "m", 0.75, "positive", "Robot 1: half the wheel track"),
    Parameter("b2", "m", 0.75, "positive", "Robot 2: half the wheel track"),
    Parameter("r1", "m", 0.15, "positive", "Robot 1: wheel radius"),
    Parameter("r2", "m", 0.15, "positive", "Robot 2: wheel radius"),
    Parameter("m1", "kg", 30.0, "positive", "Robot 1: mass"),
    Parameter("m2", "kg", 30.0, "positive", "Robot 2: mass"),
    Parameter("Im1", "kg m^2", 15.625, "positive", "Robot 1: moment of inertia about C1"),
    Parameter("Im2", "kg m^2", 15.625, "positive", "Robot 2: moment of inertia about C2"),
    Parameter("d", "m", 1.7, "positive", "length of the link from the hinge P1 to P2"),
)
a1, a2, b1, b2, r1, r2, m1, m2, Im1, Im2, d = (p.symbol for p in NOMINAL_PARAMETERS)

#: Physical parameters in the order of the emitted ``p`` input (public contract).
PARAMETERS: tuple[sp.Symbol, ...] = tuple(p.symbol for p in NOMINAL_PARAMETERS)

#: Time derivative of each reference signal, written in the reference signals themselves
#: (22)-(24); v_d_ddot and omega_d_ddot are the highest derivatives eta_c_dot needs.
REF_RATES: dict[sp.Symbol, sp.Expr] = {
    x_d: v_d * sp.cos(theta_d),
    y_d: v_d * sp.sin(theta_d),
    theta_d: omega_d,
    v_d: v_d_dot,
    omega_d: omega_d_dot,
    v_d_dot: v_d_ddot,
    omega_d_dot: omega_d_ddot,
}

#: Section 4.1 of the paper (Fukao et al. 2000 robots, d = 1.7 m): the nominal defaults.
PAPER_PARAMETERS: dict[str, float] = {p.name: p.default for p in NOMINAL_PARAMETERS}


# --- geometry ---------------------------------------------------------------------------
def heading(theta: sp.Expr) -> sp.Matrix:
    return sp.Matrix([sp.cos(theta), sp.sin(theta)])


def right_normal(theta: sp.Expr) -> sp.Matrix:
    """Unit vector from P_i towards the right wheel of a robot heading ``theta``."""
    return sp.Matrix([sp.sin(theta), -sp.cos(theta)])


def points() -> dict[str, sp.Matrix]:
    """Planar positions of the named points of Fig. 1 as functions of q."""
    P2 = sp.Matrix([x, y])
    P1 = P2 + d * heading(theta2)
    return {
        "P2": P2,
        "C2": P2 + a2 * heading(theta2),
        "P1": P1,
        "C1": P1 + a1 * heading(theta1),
        "W1r": P1 + b1 * right_normal(theta1),
        "W1l": P1 - b1 * right_normal(theta1),
        "W2r": P2 + b2 * right_normal(theta2),
        "W2l": P2 - b2 * right_normal(theta2),
    }


#: For each torque of tau: (wheel contact point, heading angle of its robot, wheel radius).
WHEELS: tuple[tuple[str, sp.Symbol, sp.Symbol], ...] = (
    ("W1r", theta1, r1),
    ("W1l", theta1, r1),
    ("W2r", theta2, r2),
    ("W2l", theta2, r2),
)


def time_derivative(expr, coords=q, rates=qdot):
    """d/dt of a scalar or matrix expression in ``coords`` moving at ``rates`` (chain rule)."""
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(lambda e: time_derivative(e, coords, rates))
    return sum((sp.diff(expr, c) * r for c, r in zip(coords, rates, strict=True)), sp.S.Zero)


def wheel_rates() -> sp.Matrix:
    """Angular speed of each driven wheel, rolling without slip: phi_dot_j = (v_Wj . h_i)/r_i."""
    pts = points()
    return sp.Matrix(
        [
            sp.expand_trig((time_derivative(pts[name]).T * heading(th))[0]) / r
            for name, th, r in WHEELS
        ]
    ).applyfunc(sp.simplify)


# --- model variants ---------------------------------------------------------------------
FRICTION_PARAMETERS: tuple[Parameter, ...] = (
    Parameter("c1", "N m s/rad", 0.0, "nonnegative", "viscous friction coefficient of each wheel of Robot 1"),
    Parameter("c2", "N m s/rad", 0.0, "nonnegative", "viscous friction coefficient of each wheel of Robot 2"),
)
c1, c2 = (p.symbol for p in FRICTION_PARAMETERS)


@dataclass(frozen=True)
class ModelVariant:
    """A variant of the nominal model: extra parameters and a Rayleigh dissipation function.

    ``extra_parameters`` follow the nominal ones in p.  ``dissipation(phi_dot)`` receives the
    four wheel speeds (``wheel_rates()``) and returns R(q, qdot) >= 0; its generalized force
    -dR/dqdot joins E(q, qdot) in (15).
    """

    name: str
    description: str
    extra_parameters: tuple[Parameter, ...] = ()
    dissipation: Callable[[sp.Matrix], sp.Expr] = lambda phi_dot: sp.S.Zero

    def __post_init__(self) -> None:
        names = [p.name for p in self.declarations]
        if len(set(names)) != len(names):
            twice = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"model {self.name}: parameter names declared twice: {', '.join(twice)}")

    @property
    def declarations(self) -> tuple[Parameter, ...]:
        """Every parameter of p, in order: the nominal ones, then this variant's."""
        return NOMINAL_PARAMETERS + self.extra_parameters

    @property
    def parameters(self) -> tuple[sp.Symbol, ...]:
        return tuple(p.symbol for p in self.declarations)


MODELS: dict[str, ModelVariant] = {
    m.name: m
    for m in (
        ModelVariant("nominal", "The paper's model: no dissipative forces (Section 2.3)."),
        ModelVariant(
            "friction",
            "Viscous friction at each driven wheel, torque -c_i * phi_dot (c1 on Robot 1, "
            "c2 on Robot 2); not in the paper.",
            extra_parameters=FRICTION_PARAMETERS,
            dissipation=lambda w: sp.Rational(1, 2)
            * (c1 * (w[0] ** 2 + w[1] ** 2) + c2 * (w[2] ** 2 + w[3] ** 2)),
        ),
    )
}
