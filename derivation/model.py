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

Every model the toolkit ships is one :class:`~.chain.ChainModel` in ``MODELS`` at the end of
this file: its robots and links, each field a :class:`~.parameters.Parameter`.  To add a model,
append a description there; ``make generate`` (``linkedftc derive``) emits it into
``generated/<name>/``.  The symbols below are the paper's (N = 2), shared with the paper check.
"""

from __future__ import annotations

import sympy as sp

from .chain import ChainModel, Link, Robot
from .chain import heading as heading
from .chain import right_normal as right_normal
from .chain import time_derivative as _time_derivative
from .parameters import BOUNDS as BOUNDS
from .parameters import Parameter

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

# --- descriptions ---------------------------------------------------------------------
def robot(i: int, a: float = 0.3, b: float = 0.75, r: float = 0.15, m: float = 30.0, Im: float = 15.625,
          friction: tuple[Parameter | None, Parameter | None] = (None, None)) -> Robot:
    """Robot ``i`` with parameters named a<i>, b<i>, r<i>, m<i>, Im<i> (defaults: Section 4.1)."""
    who = f"Robot {i}"
    return Robot(
        a=Parameter(f"a{i}", "m", a, "nonnegative",
                    f"{who}: distance from the axle midpoint P{i} to the centre of mass C{i}"),
        b=Parameter(f"b{i}", "m", b, "positive", f"{who}: half the wheel track"),
        r=Parameter(f"r{i}", "m", r, "positive", f"{who}: wheel radius"),
        m=Parameter(f"m{i}", "kg", m, "positive", f"{who}: mass"),
        Im=Parameter(f"Im{i}", "kg m^2", Im, "positive", f"{who}: moment of inertia about C{i}"),
        friction=friction,
    )


def friction(name: str, default: float = 0.0, what: str = "") -> Parameter:
    return Parameter(name, "N m s/rad", default, "nonnegative", f"viscous friction coefficient of {what}")


#: The paper's link (Section 4.1): d = 1.7 m, hinged on Robot 1's axle, massless.
PAPER_LINK = Link(d=Parameter("d", "m", 1.7, "positive", "length of the link from the hinge P1 to P2"))

_c1 = friction("c1", what="each wheel of Robot 1")
_c2 = friction("c2", what="each wheel of Robot 2")
_per_wheel = {w: friction(f"c_{w}", what=f"wheel {w}") for w in ("1r", "1l", "2r", "2l")}

def _chain(n: int, description: str) -> ChainModel:
    """n of the paper's robots, links of 1.7 m hinged on the axles (d1 .. d_{n-1})."""
    return ChainModel(f"chain-{n}", description, robots=tuple(robot(i) for i in range(1, n + 1)),
                      links=tuple(Link(d=Parameter(f"d{i}", "m", 1.7, "positive",
                                                   f"length of link {i}, from P{i + 1} to the hinge on Robot {i}"))
                                  for i in range(1, n)))


#: Every shipped model.  ``nominal`` is the paper's; its p order is a public contract.
MODELS: dict[str, ChainModel] = {
    m.name: m
    for m in (
        ChainModel("nominal", "The paper's model: no dissipative forces (Section 2.3).",
                   robots=(robot(1), robot(2)), links=(PAPER_LINK,)),
        ChainModel("friction", "Viscous friction at each driven wheel, torque -c_i * phi_dot (c1 on Robot 1, "
                   "c2 on Robot 2); not in the paper.",
                   robots=(robot(1, friction=(_c1, _c1)), robot(2, friction=(_c2, _c2))), links=(PAPER_LINK,)),
        ChainModel("friction-per-wheel", "Viscous friction with its own coefficient at each of the four wheels "
                   "(torque -c_j * phi_dot_j); not in the paper.",
                   robots=(robot(1, friction=(_per_wheel["1r"], _per_wheel["1l"])),
                           robot(2, friction=(_per_wheel["2r"], _per_wheel["2l"]))), links=(PAPER_LINK,)),
        ChainModel("massive-link", "The paper's chain with a massive link: a uniform rod of mass m_L from P2 to "
                   "the hinge P1, inertia I_L about its middle (defaults: 5 kg, 5 * 1.7^2 / 12 kg m^2).",
                   robots=(robot(1), robot(2)),
                   links=(Link(d=PAPER_LINK.d,
                               mass=Parameter("m_L", "kg", 5.0, "nonnegative", "mass of the link"),
                               inertia=Parameter("I_L", "kg m^2", 5.0 * 1.7**2 / 12, "nonnegative",
                                                 "moment of inertia of the link about its middle")),)),
        ChainModel("offset-hitch", "The paper's chain with the hinge e = 0.2 m behind Robot 1's axle midpoint "
                   "(an off-axle hitch); the paper's kinematic law does not apply, and tracking P2 is unstable in "
                   "forward motion (zero_dynamics.py): the look-ahead law tracks a point ahead of Robot 1.",
                   robots=(robot(1), robot(2)),
                   links=(Link(d=PAPER_LINK.d, e=Parameter("e", "m", 0.2, "real",
                                                           "hinge offset: the hinge lies e behind P1")),)),
        ChainModel("single", "One of the paper's robots alone (N = 1): a 2WD robot, no link.",
                   robots=(robot(1),), links=()),
        _chain(3, "Three of the paper's robots in a chain, both links d = 1.7 m, hinges on the axles."),
        _chain(4, "Four of the paper's robots in a chain, the three links d = 1.7 m, hinges on the axles."),
    )
}

#: The paper's model; module-level helpers of the paper check read its geometry.
NOMINAL = MODELS["nominal"]
#: The paper's parameters, in the order of the emitted ``p`` input (public contract); the
#: defaults are Section 4.1's robots (Fukao et al. 2000) and link.
NOMINAL_PARAMETERS: tuple[Parameter, ...] = NOMINAL.declarations
assert [p.name for p in NOMINAL_PARAMETERS] == "a1 a2 b1 b2 r1 r2 m1 m2 Im1 Im2 d".split(), "p order is a contract"
a1, a2, b1, b2, r1, r2, m1, m2, Im1, Im2, d = (p.symbol for p in NOMINAL_PARAMETERS)
#: Physical parameters in the order of the emitted ``p`` input (public contract).
PARAMETERS: tuple[sp.Symbol, ...] = tuple(p.symbol for p in NOMINAL_PARAMETERS)
#: Section 4.1 of the paper (Fukao et al. 2000 robots, d = 1.7 m): the nominal defaults.
PAPER_PARAMETERS: dict[str, float] = {p.name: p.default for p in NOMINAL_PARAMETERS}
#: The friction model's extra parameters (c1, c2).
FRICTION_PARAMETERS: tuple[Parameter, ...] = (_c1, _c2)
c1, c2 = _c1.symbol, _c2.symbol


def points() -> dict[str, sp.Matrix]:
    """Planar positions of the named points of Fig. 1 as functions of q."""
    return NOMINAL.points()


def time_derivative(expr, coords=q, rates=qdot):
    """d/dt of a scalar or matrix expression in ``coords`` moving at ``rates`` (chain rule)."""
    return _time_derivative(expr, coords, rates)
