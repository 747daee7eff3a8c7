"""Emission of ``generated/``: one CasADi Function per quantity, its C code and a manifest.

The function names, their inputs (in order) and their outputs are a public contract that
the runtime, the tests and users rely on (issue 2, section 4).  ``write_generated(out)``
writes the nominal model into ``out`` and every other model variant into ``out/<name>``.
"""

from __future__ import annotations

import ast
import hashlib
import json
import math
import os
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import sympy as sp

from . import model as mdl
from . import output
from .chain import ChainModel
from .derive import Derived, derive, point_names  # noqa: F401 - output.write_models derives through emit.derive
from .to_casadi import to_sx
from .tracking_laws import law_names

HERE = Path(__file__).resolve().parent
REGENERATE = "make generate"


@dataclass(frozen=True)
class FunctionSpec:
    name: str
    inputs: tuple[str, ...]
    output: str  # key of Derived
    doc: str
    solve_with: str | None = None  # emit solve(Derived[solve_with], output) instead
    from_z: bool = False  # build on the z coordinates' SX (see f_eta_on_z)
    law: str | None = None  # a tracking law's function: its xi, ref and k (tracking_laws.py)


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


#: What each tracking law other than the paper's emits (role -> inputs, what it is).
LAW_ROLES: dict[str, tuple[tuple[str, ...], str]] = {
    "eta_c": (("q", "xi", "ref", "k", "p"), "kinematic control law: eta_c"),
    "xi_dot": (("q", "xi", "ref", "k", "p"), "rates of the law's own states xi"),
    "eta_c_dot": (("q", "eta", "xi", "ref", "k", "p"), "exact time derivative of eta_c along the measured eta"),
    "output": (("q", "k", "p"), "the tracked point (x, y)"),
    "ideal": (("ref", "p"), "[q; xi] when the tracked point follows the reference exactly"),
}
#: The roles each law has (a law without states has no xi_dot; ideal only where it is algebraic).
LAW_FUNCTION_ROLES = {"flat": ("eta_c", "xi_dot", "eta_c_dot", "output", "ideal"),
                      "lookahead": ("eta_c", "eta_c_dot", "output")}


def law_specs(model: ChainModel) -> tuple[FunctionSpec, ...]:
    return tuple(FunctionSpec(f"{law}_{role}", LAW_ROLES[role][0], f"{law}_{role}", f"{law} law: {LAW_ROLES[role][1]}",
                              law=law)
                 for law in law_names(model) if law != "paper" for role in LAW_FUNCTION_ROLES[law])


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
    """The symbols of each input of ``spec``: a tracking law's xi, ref (its order) and k are its own."""
    syms = input_symbols(dv.model)
    if spec.law:
        law = dv.laws[spec.law]
        syms |= {"xi": law.xi, "ref": law.ref, "k": law.gains}
    return syms


def build_function(spec: FunctionSpec, dv: Derived) -> ca.Function:
    syms = spec_symbols(spec, dv)
    sx_in = {n: ca.SX.sym(n, syms[n].rows) for n in spec.inputs}
    bindings = {s: sx_in[n][i] for n in spec.inputs for i, s in enumerate(syms[n])}
    if spec.from_z:
        out = f_eta_on_z(to_sx([dv["z"]], bindings)[0], sx_in["ref"], sx_in["k"])
    else:
        exprs = [dv[spec.output]] + ([dv[spec.solve_with]] if spec.solve_with else [])
        sx = to_sx(exprs, bindings)
        out = ca.solve(sx[1], sx[0]) if spec.solve_with else sx[0]
    return ca.Function(
        spec.name, [sx_in[n] for n in spec.inputs], [out], list(spec.inputs), [spec.name], {"cse": True}
    )


def f_eta_on_z(z: ca.SX, ref: ca.SX, k: ca.SX) -> ca.SX:
    """f_eta = [z1 + z3 (z4 + omega_d / v_d (1 + z3^2)), z4 / k2] ((49), ``kinematic.f_eta``), on the
    emitted z and in the operation order the closed loop used before f_eta was emitted, so that
    the paper's runs stay bit-identical; tests check it against the SymPy f_eta to 1e-12."""
    v_d, omega_d = ref[3], ref[4]
    return ca.vertcat(z[0] + z[2] * (z[3] + omega_d / v_d * (1 + z[2] ** 2)), z[3] / k[1])


def emitting_sources() -> list[Path]:
    """The derivation's files that produce generated/: this module, the package's __init__ and
    every module they import from the package, followed through the import graph (read from the
    source, so the answer does not depend on what else a process imported).  The paper check
    and modules nothing here imports (work in progress) do not count."""
    todo, seen = [HERE / "emit.py", HERE / "__init__.py"], set()
    while todo:
        path = todo.pop()
        if path in seen or not path.exists():
            continue
        seen.add(path)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                names = [node.module] if node.module else [a.name for a in node.names]
                todo += [HERE / f"{n.split('.')[0]}.py" for n in names]
    return sorted(seen)


def derivation_hash() -> str:
    """SHA-256 of the derivation sources that produce generated/ (:func:`emitting_sources`)."""
    h = hashlib.sha256()
    for f in emitting_sources():
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def header(comment: str, variant: str) -> str:
    lines = [
        f"GENERATED by linkedftc's derivation (derivation/*.py, model '{variant}') "
        f"with SymPy {sp.__version__} and CasADi {ca.__version__}.",
        f"DO NOT EDIT. Regenerate with: {REGENERATE}",
    ]
    return "".join(f"{comment} {line}\n" for line in lines)


def _emit_c(f: ca.Function, folder: Path, variant: str) -> list[Path]:
    cg = ca.CodeGenerator(f"{f.name()}.c", {"with_header": True})
    cg.add(f)
    with tempfile.TemporaryDirectory() as tmp:
        cg.generate(tmp + os.sep)
        out = []
        for src in sorted(Path(tmp).iterdir()):
            dst = folder / src.name
            dst.write_text(header("//", variant) + src.read_text())
            out.append(dst)
    return out


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def emit_model(dv: Derived, folder: Path) -> dict:
    """Write one model variant's functions, C code, header and manifest into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "c").mkdir(exist_ok=True)
    name = dv.model.name
    functions, files = [], []
    for spec in specs_for(dv.model):
        f = build_function(spec, dv)
        path = folder / f"{spec.name}.casadi"
        f.save(str(path))
        files.append(path)
        files += _emit_c(f, folder / "c", name)
        functions.append(
            {
                "name": spec.name,
                "doc": spec.doc,
                "inputs": [[f.name_in(i), f.size1_in(i)] for i in range(f.n_in())],
                "outputs": [[f.name_out(0), [f.size1_out(0), f.size2_out(0)]]],
            }
        )
    readme = folder / "GENERATED.md"
    readme.write_text(
        header("<!--", name).replace("\n", " -->\n")
        + f"# generated/ — model '{name}'\n\n{dv.model.description}\n\n"
        "Everything here is written by `linkedftc derive` (`make generate`) from `derivation/`.\n"
        "Do not edit: change the derivation and regenerate; `make check-generated` fails when\n"
        "this folder is stale.  Each `<name>.casadi` is a `casadi.Function.load` file; `c/` holds\n"
        "its C code.  `manifest.json` lists inputs, outputs, versions and file hashes.\n\n"
        "Parameter vector p = [" + ", ".join(map(str, dv.model.parameters)) + "]\n"
    )
    files.append(readme)
    manifest = {
        "_generated": f"by linkedftc derivation; do not edit; regenerate with `{REGENERATE}`",
        "model": name,
        "description": dv.model.description,
        "sympy": sp.__version__,
        "casadi": ca.__version__,
        "derivation_sha256": derivation_hash(),
        "parameters": [str(s) for s in dv.model.parameters],
        # One entry per name of "parameters", in order: unit, default, bound, description.
        "parameter_info": [p.info() for p in dv.model.declarations],
        "functions": functions,
        "chain": chain_info(dv.model),
        # The tracking laws, the default first (tracking_laws.py): the runtime reads sizes,
        # names and functions from here.
        "kinematic_laws": laws_info(dv),
        # The signals a scenario's [initial] and [noise] name: q, then eta.
        "measured_signals": [str(s) for s in (*dv.model.q, *dv.model.eta)],
        # Actuation redundancy (21) for all 2^(2N) patterns; sigma digits in the order of chain.wheels.
        "redundancy": [
            {
                "sigma": "".join(map(str, r.sigma)),
                "rank": r.generic_rank,
                "compensable": r.compensable,
                "singular_set": r.singular_set,
                "method": r.method,
                # relative angles (rad) of sampled singular points, rounded; null = any value
                "singular_points": [[None if math.isnan(v) else round(v, 6) for v in p] for p in r.singular_points],
            }
            for r in dv.redundancy
        ],
        "files": {str(p.relative_to(folder)): _sha(p) for p in sorted(files)},
    }
    (folder / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return manifest


def chain_info(model: ChainModel) -> dict:
    """The manifest's ``chain``: sizes, names and which parameter is which, for the runtime."""
    name = lambda p: p.name if p is not None else None  # noqa: E731
    units = {"x": "m", "y": "m"}
    return {
        "robots": model.n_robots,
        "coordinates": [str(s) for s in model.q],
        "coordinate_units": [units.get(str(s), "rad") for s in model.q],
        "eta": [str(s) for s in model.eta],
        "eta_units": ["m/s", "rad/s"],
        "wheels": list(model.wheels),
        "torques": [str(s) for s in model.tau],
        "points": point_names(model),
        "tracked_point": f"P{model.n_robots}",
        "torque_unit": "N m",
        # Per robot: its heading in q, its wheels (right, left) in tau, its named points and
        # which parameter is which; per link: its hinge point and parameters.
        "robot_parameters": [{"robot": i, "heading": str(model.theta[i - 1]),
                              "wheels": list(model.wheels[2 * i - 2: 2 * i]),
                              "axle_point": f"P{i}", "centre_point": f"C{i}",
                              "wheel_points": [f"W{w}" for w in model.wheels[2 * i - 2: 2 * i]],
                              "a": rb.a.name, "b": rb.b.name, "r": rb.r.name, "m": rb.m.name,
                              "Im": rb.Im.name, "friction": [name(c) for c in rb.friction]}
                             for i, rb in enumerate(model.robots, 1)],
        "links": [{"link": i, "front": i, "rear": i + 1, "hinge_point": f"H{i}", "d": lk.d.name, "e": name(lk.e),
                   "mass": name(lk.mass), "inertia": name(lk.inertia)} for i, lk in enumerate(model.links, 1)],
        "kinematic_law": model.kinematic_law,
        "kinematic_law_reason": model.kinematic_law_reason,
    }


def laws_info(dv: Derived) -> list[dict]:
    """Per law: its functions by role, gains, states, reference order and tracked point."""
    model, out = dv.model, []
    for name in law_names(model):
        if name == "paper":
            out.append({"name": "paper", "doc": "the paper's backstepping law (25)-(46) with the cross term "
                        "-T_alpha^T f_eta of (52)", "functions": {"eta_c": "eta_c", "eta_c_dot": "eta_c_dot",
                                                                  "T_alpha": "T_alpha", "f_eta": "f_eta"},
                        "gains": [str(k) for k in mdl.gains], "states": [], "ref_order": 2,
                        "tracked_point": f"P{model.n_robots}", "tracked_heading": str(model.theta[-1]),
                        "cross_term": True,
                        "gain_doc": "k1, k2, k3 > 0 of (46)", "equations": "(25)-(46)"})
            continue
        law = dv.laws[name]
        out.append({"name": name, "doc": law.doc,
                    "functions": {role: f"{name}_{role}" for role in LAW_FUNCTION_ROLES[name]},
                    "gains": [str(k) for k in law.gains], "states": [str(x) for x in law.xi],
                    "ref_order": law.ref_order, "tracked_point": law.tracked_point,
                    "tracked_heading": str(law.tracked_heading), "cross_term": False,
                    "gain_doc": law.gain_doc, "equations": law.equations})
    return out


def model_folder(out: Path, model: str) -> Path:
    return out if model == "nominal" else out / model


def write_generated(
    out: Path, models: tuple[str, ...] = tuple(mdl.MODELS), log: Callable[[str], None] = lambda s: None,
    force: bool = False, timings: bool = False,
) -> list[Path]:
    """Derive, check and emit each model into ``out`` (nominal) or ``out/<model>``.

    Only files that linkedftc wrote are ever replaced or removed, and only inside ``out``; the
    new tree is built beside ``out`` and swapped in, so an interrupted run leaves the previous
    files intact; a folder that also holds other files is refused unless ``force`` (they are
    kept).  See :mod:`.output`; a refusal raises :class:`.output.OutputError`.
    """
    return output.write_models(sys.modules[__name__], Path(out), tuple(models), force=force, log=log,
                               timings=timings)


def _model_files(folder: Path) -> set[str]:
    """Files of one model folder (nested model folders excluded)."""
    nested = {p.parent for p in folder.glob("*/manifest.json")}
    return {
        str(p.relative_to(folder))
        for p in folder.rglob("*")
        if p.is_file() and not any(n in p.parents for n in nested) and ".derive-" not in str(p)
    }


def stale_files(out: Path, models: tuple[str, ...] = tuple(mdl.MODELS)) -> list[str]:
    """Regenerate into a temporary folder; list what differs from ``out`` (empty: fresh)."""
    problems = []
    with tempfile.TemporaryDirectory() as tmp:
        write_generated(Path(tmp), models)
        for name in models:
            fresh, have = model_folder(Path(tmp), name), model_folder(Path(out), name)
            want = _model_files(fresh)
            got = _model_files(have) if have.is_dir() else set()
            for rel in sorted(want | got):
                shown = have / rel
                if rel not in got:
                    problems.append(f"missing: {shown}")
                elif rel not in want:
                    problems.append(f"not generated any more: {shown}")
                elif (fresh / rel).read_bytes() != shown.read_bytes():
                    problems.append(f"differs: {shown}")
    return problems
