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
from pathlib import Path

import casadi as ca
import sympy as sp

from ..derive import Derived, derive, point_names, route_info  # noqa: F401 - output.write_models derives through emit.derive
from ..description import model as mdl
from ..description.chain import ChainModel
from ..laws.tracking_laws import law_names, no_law_reason, skipped_laws
from . import output
from .functions import (  # noqa: F401 - the contract, re-exported: emit.SPECS, emit.specs_for, ...
    LAW_FUNCTIONS,
    LAW_ROLES,
    SPECS,
    FunctionSpec,
    function_names,
    input_symbols,
    law_specs,
    laws_info,
    spec_symbols,
    specs_for,
)
from .to_casadi import to_sx

HERE = Path(__file__).resolve().parents[1]  # the package root, derivation/
REGENERATE = "make generate"


def build_function(spec: FunctionSpec, dv: Derived, built: dict[str, ca.Function] | None = None) -> ca.Function:
    """``spec``'s CasADi Function for ``dv``; ``built``: the functions emitted before it (name -> Function),
    of which a closed form's ``spec.compose`` is made."""
    if dv.structured is not None and spec.output in dv.structured.sx:  # the structured route's SX graphs
        return dv.structured.function(spec.name, spec.output, spec.inputs, spec.solve_with)
    syms = spec_symbols(spec, dv)
    sx_in = {n: ca.SX.sym(n, syms[n].rows) for n in spec.inputs}
    bindings = {s: sx_in[n][i] for n in spec.inputs for i, s in enumerate(syms[n])}
    if spec.compose is not None:
        if built is None:
            raise ValueError(f"{spec.name} is composed of functions emitted before it: pass them as built")
        out = spec.compose(built, *(sx_in[n] for n in spec.inputs))
    elif spec.from_z:
        out = f_eta_on_z(to_sx([dv["z"]], bindings)[0], sx_in["ref"], sx_in["k"])
    else:
        exprs = [dv[spec.output]] + ([dv[spec.solve_with]] if spec.solve_with else [])
        structured = spec.law is not None and getattr(dv.laws.get(spec.law), "structured", False)
        sx = to_sx(exprs, bindings, sympy_cse=not structured)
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
    every module they import from the package (relative imports, at any depth, and the
    subpackages' ``__init__`` files on the way), followed through the import graph (read from the
    source, so the answer does not depend on what else a process imported).  The paper check
    and modules nothing here imports (work in progress) do not count."""
    todo, seen = [Path(__file__).resolve(), HERE / "__init__.py"], set()
    while todo:
        path = todo.pop()
        if path in seen or not path.exists():
            continue
        seen.add(path)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not (isinstance(node, ast.ImportFrom) and node.level):
                continue
            base = path.parent
            for _ in range(node.level - 1):
                base = base.parent
            parts = node.module.split(".") if node.module else []
            for k in range(1, len(parts) + 1):  # the packages on the way
                todo.append(base.joinpath(*parts[:k], "__init__.py"))
            target = base.joinpath(*parts)
            todo.append(target.with_suffix(".py"))
            todo += [target / f"{a.name}.py" for a in node.names]  # `from . import module`
    return sorted(seen)


def derivation_hash() -> str:
    """SHA-256 of the derivation sources that produce generated/ (:func:`emitting_sources`) and of
    the shipped model descriptions (``models/*.toml``)."""
    h = hashlib.sha256()
    for f in [*emitting_sources(), *sorted((HERE / "models").glob("*.toml"))]:
        h.update(f.relative_to(HERE).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def header(comment: str, variant: str) -> str:
    lines = [
        f"GENERATED by linkedftc's derivation (derivation/, model '{variant}') "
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
    functions, files, built = [], [], {}
    for spec in specs_for(dv.model):
        f = built[spec.name] = build_function(spec, dv, built)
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
        # Laws that would apply but are not derived for this chain, and why (tracking_laws.py).
        "skipped_laws": skipped_laws(dv.model),
        # The signals a scenario's [initial] and [noise] name: q, then eta.
        "measured_signals": [str(s) for s in (*dv.model.q, *dv.model.eta)],
        # Which route derived the model (derive.py: closed forms, or SX graphs from per-body pieces).
        "derivation_route": route_info(dv),
        # How the redundancy rows were obtained (every pattern, or a chain's structure).
        "redundancy_method": {k: v for k, v in dv.redundancy_method.items() if k != "rule"},
        # Actuation redundancy (21), sigma digits in the order of chain.wheels: all 2^(2N) patterns, or
        # (structured route) those of redundancy_method, with redundancy_rule for the others.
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
    if "rule" in dv.redundancy_method:
        manifest["redundancy_rule"] = dv.redundancy_method["rule"]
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
        "kinematic_law_reason": law_reason(model),
    }


def law_reason(model: ChainModel) -> str:
    """chain.kinematic_law_reason; where the model has no law at all, why a law that would apply is not
    derived (tracking_laws.skipped_laws), or why none applies (tracking_laws.no_law_reason)."""
    if law_names(model):
        return model.kinematic_law_reason
    skipped = skipped_laws(model)
    return skipped[0]["why"] if skipped else no_law_reason(model)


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
