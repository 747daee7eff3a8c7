"""What ``generated/`` holds for a model: the emitted functions, their inputs and outputs, and
the manifest's account of its tracking laws.

The function names, their inputs (in order) and their outputs are a public contract that the
runtime, the tests and users rely on (issue 2, section 4); :mod:`linkedftc.derivation.emission.emit` writes them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import casadi as ca
import sympy as sp

from ..derive import Derived
from ..description import model as mdl
from ..description.chain import ChainModel
from ..laws.tracking_laws import LAW_MODULES, law_names


@dataclass(frozen=True)
class FunctionSpec:
    name: str
    inputs: tuple[str, ...]
    output: str  # key of Derived
    doc: str
    solve_with: str | None = None  # emit solve(Derived[solve_with], output) instead
    from_z: bool = False  # build on the z coordinates' SX (see f_eta_on_z)
    law: str | None = None  # a tracking law's function: its xi, ref and k (tracking_laws.py)
    #: closed forms: composed of the functions already emitted (name -> Function) instead of its own
    #: expression, so that a loop built on it computes exactly what it computed on them.
    compose: Callable[..., ca.SX] | None = None


def velocity_terms(functions: Mapping[str, ca.Function], q: ca.SX, eta: ca.SX, p: ca.SX) -> ca.SX:
    """hbar = M2bar eta + Ebar from the emitted M2bar and Ebar (17)."""
    return functions["M2bar"](q, eta, p) @ eta + functions["Ebar"](q, eta, p)


SPECS: tuple[FunctionSpec, ...] = (
    FunctionSpec("M", ("q", "p"), "M", "inertia matrix M(q) (16)"),
    FunctionSpec("E", ("q", "qdot", "p"), "E", "centrifugal/Coriolis (and dissipative) forces E(q, qdot) (16)"),
    FunctionSpec("B", ("q", "p"), "B", "input matrix B(q) by virtual work (16)"),
    FunctionSpec("A", ("q", "p"), "A", "constraint matrix A(q) (13)"),
    FunctionSpec("S", ("q", "p"), "S", "kinematic matrix S(q) (8)"),
    FunctionSpec("M1bar", ("q", "p"), "M1bar", "S^T M S (18)"),
    FunctionSpec("M2bar", ("q", "eta", "p"), "M2bar", "S^T M Sdot along qdot = S eta (18)"),
    FunctionSpec("Ebar", ("q", "eta", "p"), "Ebar", "S^T E (18)"),
    FunctionSpec("Bbar", ("q", "p"), "Bbar", "S^T B (18)"),
    FunctionSpec("hbar", ("q", "eta", "p"), "hbar", "M2bar eta + Ebar: the velocity terms of (17), (50)",
                 compose=velocity_terms),
    FunctionSpec("eta_dot", ("q", "eta", "tau", "p"), "rhs", "forward dynamics (50), solved numerically", "M1bar"),
    FunctionSpec("constraint_forces", ("q", "eta", "tau", "p"), "lambda_rhs",
                 "constraint forces lambda of (15) along qdot = S eta: lambda_i (N) is the ground's lateral force on "
                 "robot i's driven axle, along its right normal (sin theta_i, -cos theta_i); (A A^T) lambda = "
                 "A (M qddot + E - B tau), solved numerically", "AAt"),
    FunctionSpec("T_alpha", ("q", "ref", "p"), "T_alpha", "T_alpha of (40), Appendix C"),
    FunctionSpec("f_alpha", ("q", "ref", "p"), "f_alpha", "f_alpha of (40), Appendix C"),
    FunctionSpec("eta_c", ("q", "ref", "k", "p"), "eta_c", "kinematic control law (46)"),
    FunctionSpec("eta_c_dot", ("q", "eta", "ref", "k", "p"), "eta_c_dot", "exact time derivative of eta_c"),
    FunctionSpec("z", ("q", "ref", "p"), "z", "z coordinates (31)-(34)"),
    FunctionSpec("kinetic_energy", ("q", "eta", "p"), "kinetic_energy", "1/2 eta^T M1bar eta"),
    FunctionSpec("wheel_speed", ("q", "eta", "p"), "wheel_speed", "wheel angular speeds B^T S eta"),
    FunctionSpec("f_eta", ("q", "ref", "k", "p"), "f_eta", "f_eta of (49)-(52), dV/dalpha of the kinematic law",
                 from_z=True),
    FunctionSpec("points", ("q", "p"), "points", "the chain's named points (manifest 'chain.points'), one column each"),
)

#: Functions of the paper's kinematic law (25)-(46): emitted only where its derivation holds.
LAW_FUNCTIONS = frozenset({"T_alpha", "f_alpha", "eta_c", "eta_c_dot", "z", "f_eta"})


#: What a tracking law emits for each of its ``ROLES`` (role -> inputs, what it is); each of its
#: shorthands adds ``gains_from_<name>(<name>)`` (law_description.py).
LAW_ROLES: dict[str, tuple[tuple[str, ...], str]] = {
    "eta_c": (("q", "xi", "ref", "k", "p"), "kinematic control law: eta_c"),
    "xi_dot": (("q", "xi", "ref", "k", "p"), "rates of the law's own states xi"),
    "eta_c_dot": (("q", "eta", "xi", "ref", "k", "p"), "exact time derivative of eta_c along the measured eta"),
    "output": (("q", "k", "p"), "the tracked point (x, y)"),
    "ideal": (("ref", "p"), "[q; xi] when the tracked point follows the reference exactly"),
}


def law_specs(model: ChainModel) -> tuple[FunctionSpec, ...]:
    """The functions of ``model``'s tracking laws (the paper's aside: SPECS), as each law module
    lists them (its ``ROLES``, then one per shorthand), without deriving the laws."""
    out = []
    for m in (m for m in LAW_MODULES if m.holds(model)):
        out += [FunctionSpec(f"{m.NAME}_{role}", LAW_ROLES[role][0], f"{m.NAME}_{role}",
                             f"{m.NAME} law: {LAW_ROLES[role][1]}", law=m.NAME) for role in m.ROLES]
        for s in (make(model.n_robots) for make in m.SHORTHANDS):
            out.append(FunctionSpec(f"{m.NAME}_{s.role}", (s.name,), f"{m.NAME}_{s.role}",
                                    f"{m.NAME} law: its gains k from the shorthand {s.name}: {s.doc}", law=m.NAME))
    return tuple(out)


def specs_for(model: ChainModel) -> tuple[FunctionSpec, ...]:
    """The functions emitted for ``model``: the paper law's only where ``model.kinematic_law``,
    then those of its other tracking laws."""
    return tuple(s for s in SPECS if model.kinematic_law or s.name not in LAW_FUNCTIONS) + law_specs(model)


def function_names(model: str) -> list[str]:
    """Names of the functions emitted for the shipped model ``model``."""
    return [s.name for s in specs_for(mdl.MODELS[model])]


def input_symbols(model: ChainModel) -> dict[str, sp.Matrix]:
    return {
        "q": model.q, "qdot": model.qdot, "eta": model.eta, "tau": model.tau,
        "ref": mdl.ref, "k": mdl.gains, "p": sp.Matrix(model.parameters),
    }


def spec_symbols(spec: FunctionSpec, dv: Derived) -> dict[str, sp.Matrix]:
    """The symbols of each input of ``spec``: a tracking law's xi, ref (its order), k and shorthands are its own."""
    syms = input_symbols(dv.model)
    if spec.law:
        law = dv.laws[spec.law]
        syms |= {"xi": law.xi, "ref": law.ref, "k": law.gains}
        syms |= {s.name: s.symbols for s in law.shorthands if s.name in spec.inputs}  # a shorthand's function
    return syms


def laws_info(dv: Derived) -> list[dict]:
    """The manifest's ``kinematic_laws``: each law's own description (law_description.py), the default first."""
    return [dv.laws[name].describe() for name in law_names(dv.model)]
