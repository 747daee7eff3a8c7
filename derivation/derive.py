"""The whole derivation of one model, step by step, with its symbolic checks and timings."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import sympy as sp

from .constraints.nonholonomic import (
    check_annihilation,
    check_degrees_of_freedom,
    constraint_matrix,
    kinematic_matrix,
    numerically_zero,
)
from .description.chain import ChainModel, DescriptionError
from .description.model import MODELS
from .laws.kinematic import kinematic_controller
from .laws.tracking_laws import tracking_laws
from .mechanics.lagrange import dynamics
from .reduction.constraint_forces import constraint_forces
from .reduction.reduced import along_kinematics, reduced_dynamics
from .reduction.redundancy import redundancy_table
from .reduction.redundancy_structure import structural_table
from .reduction.structured import StructuredModel, structured_dynamics
from .reduction.structured_checks import check_structured
from .symbolic import simplify_relative

#: Chains of at least this many robots are derived by the structured route (structured.py: SX graphs
#: composed from per-body pieces); shorter ones in closed form (SymPy), as the paper check needs.
#: Measured in docs/choices.md ("The structured route"): the closed forms cost 9.5 s (N = 2), 27 s
#: (N = 3), about 60 s (N = 4) and 18.5 min (N = 5); the structured route a few seconds for each.
STRUCTURED_FROM = 5
#: The derivation routes (``derive(route=...)``; None: by STRUCTURED_FROM).
ROUTES = ("closed form", "structured")


def route_of(model: ChainModel) -> str:
    """The route that derives ``model`` by default: closed forms below STRUCTURED_FROM robots."""
    return "structured" if model.n_robots >= STRUCTURED_FROM else "closed form"


def route_info(dv: Derived) -> dict:
    """The manifest's ``derivation_route``: which route derived the model, and why."""
    why = (f"chains of {STRUCTURED_FROM} or more robots: M, S, the reduced dynamics and the constraint forces "
           "are CasADi SX graphs composed from per-body SymPy pieces (derivation/structured.py)"
           if dv.route == "structured" else
           f"chains of fewer than {STRUCTURED_FROM} robots: every quantity in closed form (SymPy)")
    if dv.route != route_of(dv.model):
        why = f"asked for (the default for {dv.model.n_robots} robots is the {route_of(dv.model)} route)"
    return {"route": dv.route, "structured_from_robots": STRUCTURED_FROM, "why": why}


class DerivationError(RuntimeError):
    """A symbolic identity that must hold did not: the model description is inconsistent."""


@dataclass(frozen=True)
class Derived:
    """Every symbolic quantity of one model (names follow the paper)."""

    model: ChainModel
    exprs: dict[str, sp.Matrix] = field(repr=False)
    redundancy: list = field(repr=False)
    timings: dict[str, float] = field(default_factory=dict, repr=False, compare=False)
    #: The tracking laws (tracking_laws.py), by name, the default first.
    laws: dict = field(default_factory=dict, repr=False, compare=False)
    #: "closed form" (every quantity a SymPy expression) or "structured" (``structured`` holds them).
    route: str = "closed form"
    structured: StructuredModel | None = field(default=None, repr=False, compare=False)
    #: How the redundancy table was obtained (manifest ``redundancy_method``).
    redundancy_method: dict = field(default_factory=dict, repr=False, compare=False)

    def __getitem__(self, name: str) -> sp.Matrix:
        return self.exprs[name]

    @property
    def variant(self) -> ChainModel:  # the name before chains existed
        return self.model


#: Called with each derivation derive() finishes, and whether its identities were checked:
#: name -> f(derived, checked) (``linkedftc derive`` registers the derivation cache here).
AFTER_DERIVE: dict[str, Callable[[Derived, bool], None]] = {}


def derive(model: ChainModel | str = "nominal", check: bool = True,
           log: Callable[[str], None] | None = None, route: str | None = None) -> Derived:
    """Derive M, E, B, A, S, the reduced dynamics, the constraint forces, the redundancy table and (where its
    derivation holds) Section 3.1's kinematic law; ``log`` receives one line per step.  ``route``: "closed
    form" or "structured" (None: :func:`route_of`)."""
    if isinstance(model, str):
        model = MODELS[model]
    route = route_of(model) if route is None else route
    if route not in ROUTES:
        raise ValueError(f"route {route!r}: one of {', '.join(ROUTES)}")
    if route == "structured":
        return _derive_structured(model, check, log)
    timings: dict[str, float] = {}
    ex: dict[str, sp.Matrix] = {}

    def step(name: str, fn):
        t0 = time.perf_counter()
        out = fn()
        timings[name] = time.perf_counter() - t0
        if log:
            log(f"  {model.name}: {name:<22} {timings[name]:6.2f} s")
        return out

    ex.update(step("M, E, B (Lagrange)", lambda: dynamics(model)))
    ex["A"] = step("A (constraints)", lambda: constraint_matrix(model))
    ex["S"] = step("S (kinematics)", lambda: kinematic_matrix(ex["A"], model))
    if check:
        step("degrees of freedom", lambda: check_degrees_of_freedom(ex["A"], ex["S"], model))
    ex.update(step("reduced dynamics (18)", lambda: reduced_dynamics(ex["M"], ex["E"], ex["B"], ex["S"], model)))
    ex["hbar"] = ex["M2bar"] * model.eta + ex["Ebar"]  # (17)'s velocity terms, as functions.velocity_terms emits them
    ex.update(step("constraint forces", lambda: constraint_forces(
        ex["M"], ex["E"], ex["B"], ex["A"], ex["S"], ex["Sdot"], ex["M1bar"], ex["rhs"], model)))
    if model.kinematic_law == "paper":
        ex.update(step("kinematic law (46)", lambda: kinematic_controller(ex["S"])))
    laws = step("tracking laws (issue 9)", lambda: tracking_laws(model))
    for law in laws.values():
        ex.update({f"{law.name}_{role}": e for role, e in law.roles.items()})
    eta = model.eta
    ex["kinetic_energy"] = sp.Matrix([sp.Rational(1, 2) * (eta.T * ex["M1bar"] * eta)[0]])
    ex["wheel_speed"] = along_kinematics(ex["B"].T * model.qdot, ex["S"], model)
    ex["points"] = step("points", lambda: point_matrix(model))
    table = step("redundancy (21)", lambda: redundancy_table(ex["Bbar"], model, ex["A"]))
    method = {"method": "every pattern" if model.n_robots > 2 or not model.on_axle else "every pattern, closed form",
              "patterns": len(table), "doc": "all 2^(2N) patterns, each classified (redundancy.py)"}
    derived = Derived(model, ex, table, timings, laws, redundancy_method=method)
    if check:
        step("identities", lambda: check_identities(derived))
    for hook in AFTER_DERIVE.values():
        hook(derived, check)
    return derived


def _derive_structured(model: ChainModel, check: bool, log) -> Derived:
    """The structured route (structured.py): SX graphs, numeric checks, the structural redundancy table."""
    timings: dict[str, float] = {}

    def step(name: str, fn):
        t0 = time.perf_counter()
        out = fn()
        timings[name] = time.perf_counter() - t0
        if log:
            log(f"  {model.name}: {name:<22} {timings[name]:6.2f} s")
        return out

    st = step("M..lambda (structured)", lambda: structured_dynamics(model, point_names(model)))
    if check and (failed := step("checks (numeric)", lambda: check_structured(st))):
        raise DerivationError(failed[0])
    ex: dict[str, sp.Matrix] = {}
    laws = step("tracking laws (issue 9)", lambda: tracking_laws(model))
    for law in laws.values():
        ex.update({f"{law.name}_{role}": e for role, e in law.exprs.items()})
    table, method = step("redundancy (21)", lambda: structural_table(st))
    return Derived(model, ex, table, timings, laws, "structured", st, method)


def point_matrix(model: ChainModel) -> sp.Matrix:
    """The named points of the chain, one column each (``POINT_NAMES`` order), for drawing."""
    pts = model.points()
    return sp.Matrix.hstack(*[pts[n] for n in point_names(model)])


def point_names(model: ChainModel) -> list[str]:
    """P_i, C_i, W_ir, W_il of each robot, then each link's hinge H_i."""
    names = [f"{k}{i}" for i in range(1, model.n_robots + 1) for k in ("P", "C")]
    names += [f"W{w}" for w in model.wheels] + [f"H{i}" for i in range(1, model.n_robots)]
    return names


def check_identities(dv: Derived) -> None:
    """Identities the derivation must satisfy; raise DerivationError if one fails."""
    model, M = dv.model, dv["M"]
    if not (M - M.T).is_zero_matrix:
        raise DerivationError(f"model {model.name!r}: M(q) is not symmetric")
    if not check_annihilation(dv["A"], dv["S"], model):
        raise DerivationError(f"model {model.name!r}: S^T A^T = 0 (14) does not hold")
    if model.kinematic_law == "paper" and dv["T_alpha"][0, 1] != 0:
        raise DerivationError("T_alpha12 is not 0 (Appendix C)")
    M1 = dv["M1bar"]
    asym = simplify_relative(M1 - M1.T, model)
    if not asym.is_zero_matrix and not numerically_zero(asym, model):
        raise DerivationError(f"model {model.name!r}: M1bar is not symmetric")


__all__ = ["derive", "route_of", "route_info", "STRUCTURED_FROM", "Derived", "DerivationError", "DescriptionError",
           "point_names"]
