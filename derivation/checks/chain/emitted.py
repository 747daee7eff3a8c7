"""The generated CasADi functions of a model against its SymPy derivation, at random points.

Every function the model's manifest lists is evaluated (mapped over the points) and compared
with the lambdified derived expression it was emitted from (for a chain of the structured route, with
its SX graph as derived now: the files are current) (emit.SPECS: its inputs in the
order of emit.input_symbols; ``eta_dot`` is solve(M1bar, rhs), as emitted).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ...emission import emit
from ..records import Record, error_text
from .points import Numeric, Sample, law_inputs, rel_err

RTOL = 1e-9  # ||casadi - sympy|| <= RTOL * max(||casadi||, ||sympy||, 1) at every point


def _casadi_values(f, inputs: list[np.ndarray], n: int) -> np.ndarray:
    """f mapped over the n points, shape (n, rows, cols)."""
    out = np.asarray(f.map(n)(*inputs), dtype=float)
    rows, cols = f.size1_out(0), f.size2_out(0)
    return out.reshape(rows, n, cols).transpose(1, 0, 2)


def _sympy_values(spec: emit.FunctionSpec, dv, inputs: list[np.ndarray]) -> np.ndarray:
    if dv.structured is not None and spec.output in dv.structured.sx:  # the structured route's graph, built now
        f = dv.structured.function(spec.name, spec.output, spec.inputs, spec.solve_with)
        return _casadi_values(f, inputs, np.asarray(inputs[0]).shape[-1])
    syms = emit.spec_symbols(spec, dv)
    groups = [syms[name] for name in spec.inputs]
    value = Numeric(dv[spec.output], groups)(*inputs)
    if spec.solve_with:
        value = np.linalg.solve(Numeric(dv[spec.solve_with], groups)(*inputs), value)
    return value


def casadi_records(dv, pts: Sample, root=None) -> Iterator[Record]:
    """One record per generated function, and one that the manifest lists what emit emits."""
    from linkedftc.errors import GeneratedFilesError
    from linkedftc.model.generated import load_model

    name = dv.model.name
    try:
        gen = load_model(name, root)
    except GeneratedFilesError as exc:
        yield Record("casadi", "generated CasADi functions = SymPy derivation", "failed",
                     f"cannot load the generated functions of {name!r}: {exc}")
        return
    want = [s.name for s in emit.specs_for(dv.model)]
    have = [f["name"] for f in gen.manifest["functions"]]
    stale = gen.manifest.get("derivation_sha256") != emit.derivation_hash()
    note = (" (the derivation changed since these files were generated; `make generate` refreshes them)"
            if stale else "")
    yield Record("casadi-functions", "the manifest lists every function emit writes for this model",
                 "verified" if sorted(want) == sorted(have) else "failed",
                 f"{len(have)} functions in {gen.folder}; emit writes {len(want)}"
                 + ("" if sorted(want) == sorted(have) else
                    f"; missing {sorted(set(want) - set(have))}, extra {sorted(set(have) - set(want))}") + note)
    specs = {s.name: s for s in emit.specs_for(dv.model)}
    rng = np.random.default_rng(9)  # the tracking laws' own inputs (xi, ref of their order, k)
    for fname in have:
        spec = specs.get(fname)
        if spec is None:
            yield Record(f"casadi-{fname}", f"{fname}: generated = derived", "failed",
                         f"{fname} is not a function emit knows; regenerate with `make generate`")
            continue
        f = gen[fname]
        values = pts.values | (law_inputs(emit.spec_symbols(spec, dv), pts.values, rng) if spec.law else {})
        inputs = [values[i] for i in spec.inputs]
        if [f.name_in(i) for i in range(f.n_in())] != list(spec.inputs) or any(
                f.size1_in(i) != values[n].shape[0] for i, n in enumerate(spec.inputs)):
            yield Record(f"casadi-{fname}", f"{fname}: generated = derived", "failed",
                         f"inputs {[(f.name_in(i), f.size1_in(i)) for i in range(f.n_in())]} differ from "
                         f"emit's {[(n, values[n].shape[0]) for n in spec.inputs]}; regenerate with `make generate`")
            continue
        ca_val = _casadi_values(f, inputs, pts.n)
        sp_val = _sympy_values(spec, dv, inputs)
        if ca_val.shape != sp_val.shape:
            yield Record(f"casadi-{fname}", f"{fname}: generated = derived", "failed",
                         f"shape {ca_val.shape[1:]} generated, {sp_val.shape[1:]} derived")
            continue
        err = rel_err(ca_val, sp_val, floor=1.0)
        structured = dv.structured is not None and spec.output in dv.structured.sx
        route = "the structured route's SX derived now" if structured else "derived SymPy"
        yield Record(f"casadi-{fname}", f"{fname}({', '.join(spec.inputs)}): generated CasADi = {route}",
                     "verified" if err <= RTOL else "failed",
                     f"max rel. error {error_text(err)} at {pts.n} random points (tolerance {RTOL:g})")
