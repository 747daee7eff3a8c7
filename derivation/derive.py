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
from .symbolic import simplify_relative


class DerivationError(RuntimeError):
    """A symbolic identity that must hold did not: the model description is inconsistent."""


@dataclass(frozen=True)
class Derived:
    """Every symbolic quantity of one model (names follow the paper)."""

    model: ChainModel
    exprs: dict[str, sp.Matrix] = field(repr=False)
    redundancy: list = field(repr=False)
    timings: dict[str, float] = field(default_factory=dict, repr=False, compare=False)
    #: The tracking laws other than the paper's (tracking_laws.py), by name.
    laws: dict = field(default_factory=dict, repr=False, compare=False)

    def __getitem__(self, name: str) -> sp.Matrix:
        return self.exprs[name]

    @property
    def variant(self) -> ChainModel:  # the name before chains existed
        return self.model


def derive(model: ChainModel | str = "nominal", check: bool = True,
           log: Callable[[str], None] | None = None) -> Derived:
    """Derive M, E, B, A, S, the reduced dynamics, the constraint forces, the redundancy table and (where its
    derivation holds) Section 3.1's kinematic law; ``log`` receives one line per step."""
    if isinstance(model, str):
        model = MODELS[model]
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
    ex.update(step("constraint forces", lambda: constraint_forces(
        ex["M"], ex["E"], ex["B"], ex["A"], ex["S"], ex["Sdot"], ex["M1bar"], ex["rhs"], model)))
    if model.kinematic_law == "paper":
        ex.update(step("kinematic law (46)", lambda: kinematic_controller(ex["S"])))
    laws = step("tracking laws (issue 9)", lambda: tracking_laws(model))
    for law in laws.values():
        ex.update({f"{law.name}_{role}": e for role, e in law.exprs.items()})
    eta = model.eta
    ex["kinetic_energy"] = sp.Matrix([sp.Rational(1, 2) * (eta.T * ex["M1bar"] * eta)[0]])
    ex["wheel_speed"] = along_kinematics(ex["B"].T * model.qdot, ex["S"], model)
    ex["points"] = step("points", lambda: point_matrix(model))
    table = step("redundancy (21)", lambda: redundancy_table(ex["Bbar"], model, ex["A"]))
    derived = Derived(model, ex, table, timings, laws)
    if check:
        step("identities", lambda: check_identities(derived))
    return derived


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


__all__ = ["derive", "Derived", "DerivationError", "DescriptionError", "point_names"]
