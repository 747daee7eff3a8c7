"""The whole derivation of one model variant, step by step, with its symbolic checks."""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from .constraints import check_annihilation, constraint_matrix, kinematic_matrix
from .kinematic import kinematic_controller
from .lagrange import dynamics
from .model import MODELS, ModelVariant, eta, qdot
from .reduced import along_kinematics, reduced_dynamics
from .redundancy import redundancy_table


class DerivationError(RuntimeError):
    """A symbolic identity that must hold did not: the model description is inconsistent."""


@dataclass(frozen=True)
class Derived:
    """Every symbolic quantity of one model variant (names follow the paper)."""

    variant: ModelVariant
    exprs: dict[str, sp.Matrix] = field(repr=False)
    redundancy: list = field(repr=False)

    def __getitem__(self, name: str) -> sp.Matrix:
        return self.exprs[name]


def derive(variant: ModelVariant | str = "nominal", check: bool = True) -> Derived:
    """Derive M, E, B, A, S, the reduced dynamics, the redundancy table and Section 3.1."""
    if isinstance(variant, str):
        variant = MODELS[variant]
    ex: dict[str, sp.Matrix] = dict(dynamics(variant))
    ex["A"] = constraint_matrix()
    ex["S"] = kinematic_matrix(ex["A"])
    ex.update(reduced_dynamics(ex["M"], ex["E"], ex["B"], ex["S"]))
    ex.update(kinematic_controller(ex["S"]))
    ex["kinetic_energy"] = sp.Matrix([sp.Rational(1, 2) * (eta.T * ex["M1bar"] * eta)[0]])
    ex["wheel_speed"] = along_kinematics(ex["B"].T * qdot, ex["S"])
    derived = Derived(variant, ex, redundancy_table(ex["Bbar"]))
    if check:
        check_identities(derived)
    return derived


def check_identities(dv: Derived) -> None:
    """Identities the derivation must satisfy; raise DerivationError if one fails."""
    M = dv["M"]
    if not (M - M.T).is_zero_matrix:
        raise DerivationError("M(q) is not symmetric")
    if not check_annihilation(dv["A"], dv["S"]):
        raise DerivationError("S^T A^T = 0 (14) does not hold")
    if dv["T_alpha"][0, 1] != 0:
        raise DerivationError("T_alpha12 is not 0 (Appendix C)")
    M1 = dv["M1bar"]
    if not (M1 - M1.T).applyfunc(sp.simplify).is_zero_matrix:
        raise DerivationError("M1bar is not symmetric")
