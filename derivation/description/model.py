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

Every model the toolkit ships is a description file, ``derivation/models/<name>.toml`` (the
format: :mod:`.reader`), read into a :class:`~.chain.ChainModel` in ``MODELS``: its robots
and links, each field a :class:`~.parameters.Parameter`.  To add a model, add a file there (or
derive your own file: ``linkedftc derive --description FILE --out DIR``); ``make generate``
(``linkedftc derive``) emits it into ``generated/<name>/``.  The symbols below are the paper's
(N = 2), shared with the paper check.
"""

from __future__ import annotations

from pathlib import Path

import sympy as sp

from linkedftc.errors import UsageError

from .chain import ChainModel, Link, Robot
from .chain import heading as heading
from .chain import right_normal as right_normal
from .chain import time_derivative as _time_derivative
from .parameters import BOUNDS as BOUNDS
from .parameters import Parameter
from .reader import LINK_FIELDS, ROBOT_FIELDS, field_parameter, load_description, read_description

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
    """Robot ``i`` with parameters named a<i>, b<i>, r<i>, m<i>, Im<i> (defaults: Section 4.1), declared
    as a description file declares them (:data:`linkedftc.derivation.description.reader.ROBOT_FIELDS`)."""
    values = {"a": a, "b": b, "r": r, "m": m, "Im": Im}
    return Robot(**{k: field_parameter(ROBOT_FIELDS[k], i, v) for k, v in values.items()}, friction=friction)


def friction(name: str, default: float = 0.0, what: str = "") -> Parameter:
    return Parameter(name, "N m s/rad", default, "nonnegative", f"viscous friction coefficient of {what}")


#: The paper's link (Section 4.1): d = 1.7 m, hinged on Robot 1's axle, massless.
PAPER_LINK = Link(d=field_parameter(LINK_FIELDS["d"], 1, 1.7, paper=True))

#: The shipped model descriptions, one TOML file each (format: description.py); the file's stem
#: is the model's name.  They are package data of linkedftc.derivation.
MODELS_FOLDER = Path(__file__).resolve().parents[1] / "models"


def shipped_files() -> dict[str, Path]:
    """The shipped description files by model name, ``nominal`` first."""
    return {p.stem: p for p in sorted(MODELS_FOLDER.glob("*.toml"), key=lambda p: (p.stem != "nominal", p.stem))}


def _load_shipped() -> tuple[dict[str, ChainModel], dict[str, str]]:
    """(the models read, {name: the one-line reason} of those whose file is refused): a broken
    file breaks only its own model's commands."""
    models, broken = {}, {}
    for name, path in shipped_files().items():
        try:
            model = load_description(path, source=f"derivation/models/{path.name}")
        except UsageError as exc:
            broken[name] = str(exc)
            continue
        if model.name != name:
            broken[name] = (f"model derivation/models/{path.name}: name = {model.name!r} differs from the file's "
                            f"name; a shipped model is named by its file: remove the name line or rename the file")
            continue
        models[name] = model
    return models, broken


#: Every shipped model (``linkedftc derive`` derives them; ``register`` adds a user's).
#: ``nominal`` is the paper's; its p order is a public contract.
MODELS, BROKEN = _load_shipped()
#: Model name -> where it is described (the shipped file, a user's file, ``--chain N``).
SOURCES: dict[str, str] = {name: f"derivation/models/{name}.toml" for name in MODELS}
if "nominal" not in MODELS:
    _why = BROKEN.get("nominal", f"{MODELS_FOLDER / 'nominal.toml'} is missing")
    raise UsageError(f"{_why}; the paper's model is needed by every derivation command (restore the file from "
                     "the repository)")


def register(model: ChainModel, source: str) -> ChainModel:
    """Make a model read from a user's description ``source`` (or ``--chain N``) known by name to
    this process's derivation and emission; a known model's name is refused unless it is that model."""
    if model.name in MODELS and MODELS[model.name] != model:
        raise UsageError(f"model {source}: name {model.name!r} is taken by {source_of(model.name)}, which "
                         f'describes another chain; give yours its own name (name = "my-{model.name}" in the file)')
    if model.name in BROKEN:
        raise UsageError(f"model {source}: name {model.name!r} is a shipped model's (whose file is refused: "
                         f'{BROKEN[model.name]}); give yours its own name (name = "my-{model.name}")')
    MODELS[model.name] = model
    SOURCES.setdefault(model.name, source)
    return model


def source_of(name: str) -> str:
    """Where model ``name`` was described: its file (or ``--chain N``)."""
    return SOURCES.get(name, f"model {name!r}")


def uniform_chain(n: int) -> ChainModel:
    """A chain of ``n`` of the paper's robots, links d_i = 1.7 m on the axles (``derive --chain N``):
    the shipped ``chain-N`` (``single`` for one, ``nominal`` for two, where the names differ) if
    there is one, else one built the same way as a description file would."""
    shipped = {1: "single", 2: "nominal"}.get(n, f"chain-{n}")
    if shipped in MODELS:
        return MODELS[shipped]
    return read_description({"robots": n, "description": f"A uniform chain of {n} of the paper's robots, links "
                             "d = 1.7 m, hinges on the axles (linkedftc derive --chain N)."},
                            f"--chain {n}", default_name=f"chain-{n}")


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


def points() -> dict[str, sp.Matrix]:
    """Planar positions of the named points of Fig. 1 as functions of q."""
    return NOMINAL.points()


def time_derivative(expr, coords=q, rates=qdot):
    """d/dt of a scalar or matrix expression in ``coords`` moving at ``rates`` (chain rule)."""
    return _time_derivative(expr, coords, rates)
