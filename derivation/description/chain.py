"""One description of a chain of N linked differential-drive robots, and its geometry.

A chain is robots 1..N, robot 1 in front.  Link i (i = 1..N-1) is fixed to robot i+1 at the
midpoint P_{i+1} of its driven axle, points along robot i+1's heading, and ends in a passive
hinge H_i on robot i; the hinge lies e_i behind robot i's axle midpoint::

    H_i = P_{i+1} + d_i (cos theta_{i+1}, sin theta_{i+1})
    P_i = H_i + e_i (cos theta_i, sin theta_i)        (e_i = 0: the paper's on-axle hinge)
    C_i = P_i + a_i (cos theta_i, sin theta_i)        centre of mass of robot i
    W_ir, W_il = P_i +- b_i (sin theta_i, -cos theta_i)   its right and left wheel

Generalized coordinates q = [x, y, theta_N, ..., theta_1] with (x, y) = P_N, quasi-velocities
eta = [v_N, omega_1] (the chain has two degrees of freedom for every N: N no-slip constraints
on N + 2 coordinates), torques [tau_1r, tau_1l, ..., tau_Nr, tau_Nl], robot 1 first.  For
N = 2 and e = 0 this is the paper's model (Fig. 1, eqs. 7, 15) with its own symbols.

Every parameter is a :class:`~linkedftc.derivation.description.parameters.Parameter` (name, unit, default, bound); a
description holds them, and nothing else declares one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from .parameters import DescriptionError, Parameter


@dataclass(frozen=True)
class Robot:
    """One differential-drive robot: a_i = |P_i C_i|, b_i half the track, r_i the wheel
    radius, m_i its mass, Im_i its inertia about C_i; optional viscous friction per wheel
    (torque -c phi_dot; the same Parameter may serve both wheels)."""

    a: Parameter
    b: Parameter
    r: Parameter
    m: Parameter
    Im: Parameter
    friction: tuple[Parameter | None, Parameter | None] = (None, None)  # (right, left)


@dataclass(frozen=True)
class Link:
    """Link i: length d_i from P_{i+1} to the hinge H_i; optional hinge offset e_i (None: on
    the axle), optional mass (a uniform rod: centre at the middle of P_{i+1} H_i) and inertia
    about that centre."""

    d: Parameter
    e: Parameter | None = None
    mass: Parameter | None = None
    inertia: Parameter | None = None


#: Which bound each field must carry: a length, a mass, an inertia.
_FIELD_BOUNDS = {
    "a": ("nonnegative", "positive"), "b": ("positive",), "r": ("positive",), "m": ("positive",),
    "Im": ("positive",), "d": ("positive",), "e": ("real", "nonnegative", "positive"),
    "mass": ("nonnegative", "positive"), "inertia": ("nonnegative", "positive"),
    "friction": ("nonnegative", "positive"),
}


@dataclass(frozen=True)
class ChainModel:
    """A model: a name, a description and the chain of robots and links."""

    name: str
    description: str
    robots: tuple[Robot, ...]
    links: tuple[Link, ...] = ()
    symbols: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._check()
        N = self.n_robots
        th = [sp.Symbol(f"theta{i}", real=True) for i in range(1, N + 1)]
        q = sp.Matrix([sp.Symbol("x", real=True), sp.Symbol("y", real=True), *th[::-1]])
        qdot = sp.Matrix([sp.Symbol(f"{s}dot", real=True) for s in q])
        eta = sp.Matrix(sp.symbols(f"v{N} omega1", real=True))
        syms = {
            "theta": tuple(th), "q": q, "qdot": qdot, "eta": eta,
            "eta_dot": sp.Matrix([sp.Symbol(f"{s}dot", real=True) for s in eta]),
            "tau": sp.Matrix([sp.Symbol(f"tau_{w}", real=True) for w in self.wheels]),
            "phi": tuple(sp.Symbol("phi" if N == 2 else f"phi{i}", real=True) for i in range(1, N)),
        }
        object.__setattr__(self, "symbols", syms)

    # --- validation ----------------------------------------------------------------------
    def _check(self) -> None:
        where = f"model {self.name!r}"
        if not (isinstance(self.name, str) and self.name and all(c.isalnum() or c in "-_" for c in self.name)):
            raise DescriptionError(f"{where}: the name must be letters, digits, '-' or '_' (it names a folder)")
        if len(self.robots) < 1:
            raise DescriptionError(f"{where}: 'robots' is empty; a chain needs at least one robot")
        if len(self.links) != len(self.robots) - 1:
            raise DescriptionError(f"{where}: {len(self.robots)} robots need {len(self.robots) - 1} links "
                                   f"(link i joins robot i+1 to robot i), got {len(self.links)}")
        for kind, items in (("robots", self.robots), ("links", self.links)):
            for i, item in enumerate(items, 1):
                for fname, value in vars(item).items():
                    for p in (value if fname == "friction" else (value,)):
                        if p is None:
                            continue
                        if not isinstance(p, Parameter):
                            raise DescriptionError(f"{where}: {kind}[{i}].{fname} must be a Parameter, got {p!r}")
                        if p.bound not in _FIELD_BOUNDS[fname]:
                            raise DescriptionError(
                                f"{where}: {kind}[{i}].{fname} = Parameter {p.name!r} has bound {p.bound!r}; "
                                f"a {fname} must be declared {' or '.join(_FIELD_BOUNDS[fname])}")
        seen: dict[str, tuple[Parameter, str]] = {}
        for p, role in self._roles():
            if p.name in seen:
                other, first = seen[p.name]
                shared_friction = other == p and role.endswith("friction") and first.endswith("friction")
                if not shared_friction:
                    raise DescriptionError(f"{where}: the name {p.name!r} is used by {first} and by {role}; give "
                                           "each its own Parameter name (only wheel friction may be shared)")
            seen.setdefault(p.name, (p, role))
        for p, _ in seen.values():
            if p.name in {"x", "y", "t"} or p.name.startswith(("theta", "tau_", "phi", "omega", "v")):
                raise DescriptionError(f"{where}: parameter name {p.name!r} collides with a coordinate, "
                                       "velocity or torque name; choose another")

    def _roles(self) -> list[tuple[Parameter, str]]:
        out = []
        for kind, items in (("robots", self.robots), ("links", self.links)):
            for i, item in enumerate(items, 1):
                for fname, value in vars(item).items():
                    out += [(p, f"{kind}[{i}].{fname}") for p in (value if fname == "friction" else (value,))
                            if p is not None]
        return out

    def _all_parameters(self) -> list[Parameter]:
        out: list[Parameter] = []
        for kind in ("a", "b", "r", "m", "Im"):
            out += [getattr(rb, kind) for rb in self.robots]
        for kind in ("d", "e", "mass", "inertia"):
            out += [getattr(lk, kind) for lk in self.links if getattr(lk, kind) is not None]
        out += [c for rb in self.robots for c in rb.friction if c is not None]
        return out

    # --- what the emitted functions take -------------------------------------------------
    @property
    def declarations(self) -> tuple[Parameter, ...]:
        """Every parameter of p, in order: a, b, r, m, Im of each robot, then d, e, link mass
        and inertia of each link, then the wheels' friction (each parameter once)."""
        out: dict[str, Parameter] = {}
        for p in self._all_parameters():
            out.setdefault(p.name, p)
        return tuple(out.values())

    @property
    def parameters(self) -> tuple[sp.Symbol, ...]:
        return tuple(p.symbol for p in self.declarations)

    @property
    def n_robots(self) -> int:
        return len(self.robots)

    @property
    def wheels(self) -> tuple[str, ...]:
        """Wheel names in the order of tau: 1r, 1l, 2r, 2l, ..."""
        return tuple(f"{i}{s}" for i in range(1, self.n_robots + 1) for s in "rl")

    @property
    def on_axle(self) -> bool:
        return all(lk.e is None for lk in self.links)

    @property
    def kinematic_law(self) -> str | None:
        """'paper' where the derivation of (25)-(46) holds (two robots, on-axle hinge)."""
        return "paper" if self.n_robots == 2 and self.on_axle else None

    @property
    def kinematic_law_reason(self) -> str:
        if self.kinematic_law:
            return "the paper's kinematic law (25)-(46): two robots, hinge on robot 1's axle"
        if self.n_robots != 2:
            return (f"the paper's kinematic law (25)-(46) is derived for two robots; this chain has "
                    f"{self.n_robots}")
        return "the paper's kinematic law (25)-(46) assumes the hinge on robot 1's axle (e = 0); this model has e != 0"

    def __getattr__(self, name: str):
        syms = self.__dict__.get("symbols")
        if syms is not None and name in syms:
            return syms[name]
        raise AttributeError(name)

    # --- geometry ------------------------------------------------------------------------
    def points(self) -> dict[str, sp.Matrix]:
        """Planar positions of the named points (P_i, H_i, C_i, L_i, W_ir, W_il) in q."""
        N, th = self.n_robots, self.theta
        P = {N: sp.Matrix([self.q[0], self.q[1]])}
        pts: dict[str, sp.Matrix] = {f"P{N}": P[N]}
        for i in range(N - 1, 0, -1):
            lk = self.links[i - 1]
            H = P[i + 1] + lk.d.symbol * heading(th[i])
            P[i] = H if lk.e is None else H + lk.e.symbol * heading(th[i - 1])
            pts[f"H{i}"], pts[f"P{i}"] = H, P[i]
            pts[f"L{i}"] = P[i + 1] + lk.d.symbol / 2 * heading(th[i])
        for i, rb in enumerate(self.robots, 1):
            pts[f"C{i}"] = P[i] + rb.a.symbol * heading(th[i - 1])
            pts[f"W{i}r"] = P[i] + rb.b.symbol * right_normal(th[i - 1])
            pts[f"W{i}l"] = P[i] - rb.b.symbol * right_normal(th[i - 1])
        return pts

    def bodies(self) -> list[tuple[sp.Expr, sp.Expr, str, sp.Symbol]]:
        """Rigid bodies (mass, central inertia, name of its centre point, heading angle)."""
        th = self.theta
        out = [(rb.m.symbol, rb.Im.symbol, f"C{i}", th[i - 1]) for i, rb in enumerate(self.robots, 1)]
        for i, lk in enumerate(self.links, 1):
            if lk.mass is not None or lk.inertia is not None:
                m = lk.mass.symbol if lk.mass is not None else sp.S.Zero
                inertia = lk.inertia.symbol if lk.inertia is not None else sp.S.Zero
                out.append((m, inertia, f"L{i}", th[i]))
        return out

    def wheel_contacts(self) -> tuple[tuple[str, sp.Symbol, sp.Symbol], ...]:
        """For each torque of tau: (wheel point, heading of its robot, wheel radius)."""
        return tuple((f"W{w}", self.theta[int(w[:-1]) - 1], self.robots[int(w[:-1]) - 1].r.symbol)
                     for w in self.wheels)

    def friction_coefficients(self) -> tuple[sp.Expr, ...]:
        """Viscous coefficient of each wheel, in the order of tau (0 where none)."""
        return tuple(c.symbol if c is not None else sp.S.Zero for rb in self.robots for c in rb.friction)

    def time_derivative(self, expr):
        """d/dt of an expression in q moving at qdot (chain rule)."""
        return time_derivative(expr, self.q, self.qdot)

    def relative(self, expr):
        """Write the headings as theta_N plus relative angles phi_i = theta_i - theta_{i+1}."""
        th, ph = self.theta, self.phi
        subs = {th[i]: th[-1] + sum(ph[i:], sp.S.Zero) for i in range(self.n_robots - 1)}
        return sp.sympify(expr).subs(subs)

    def absolute(self, expr):
        """Inverse of :meth:`relative`."""
        th = self.theta
        return expr.subs({p: th[i] - th[i + 1] for i, p in enumerate(self.phi)})


def heading(theta: sp.Expr) -> sp.Matrix:
    return sp.Matrix([sp.cos(theta), sp.sin(theta)])


def right_normal(theta: sp.Expr) -> sp.Matrix:
    """Unit vector from P_i towards the right wheel of a robot heading ``theta``."""
    return sp.Matrix([sp.sin(theta), -sp.cos(theta)])


def time_derivative(expr, coords, rates):
    """d/dt of a scalar or matrix expression in ``coords`` moving at ``rates``."""
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(lambda e: time_derivative(e, coords, rates))
    return sum((sp.diff(expr, c) * r for c, r in zip(coords, rates, strict=True)), sp.S.Zero)
