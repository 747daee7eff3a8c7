"""``linkedftc export controller``: the controller of a scenario as a standalone C99 library.

:func:`write_controller` writes into a folder:

* ``linkedftc_controller.h``: the API (``lfc_default_params``, ``lfc_init``, ``lfc_step``,
  ``lfc_outputs``), the parameter struct and the state struct the caller owns, every signal
  with its name, unit and place from the model's manifest;
* ``linkedftc_controller.c``: the API around the generated code;
* ``lfc_casadi.c``: the controller at a sample and its start, from CasADi's code generator
  (:mod:`.codegen`: no allocation, no mutable global, only <math.h>);
* ``Makefile`` (a static library and ``example``, ``-std=c99 -Wall -Wextra -Werror -pedantic``),
  the same as ``CMakeLists.txt``, and ``example.c``, a filter program: measurements in, torques out;
* ``signals.json``: the same names, units and orders, for tools.

The templates are package data (``export/templates``); the text substituted into them is made
here from the scenario, so an installed wheel exports with no checkout.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from .. import __version__
from ..loop.structure import LoopStructure
from .codegen import c_source, work_sizes
from .controller import block_layout, exported_structure, sample_function, start_function
from .ctext import c_number, checks, param_struct, signal_lines, template
from .parameters import (
    BOUNDS,
    REFERENCE_DERIVED_C,
    controller_parameters,
    derived_reference_slots,
    measurement_signals,
    output_signals,
    torque_signals,
)

if TYPE_CHECKING:
    from ..scenarios.scenario import Scenario

#: The files of an exported controller, in the order they are written.
FILES = ("linkedftc_controller.h", "linkedftc_controller.c", "lfc_casadi.c", "example.c", "Makefile",
         "CMakeLists.txt", "signals.json")


def substitutions(sc: Scenario, st: LoopStructure, sample, start) -> dict[str, str]:
    """What the templates need, from the scenario ``sc`` and its exported structure ``st``."""
    params = controller_parameters(sc, st)
    ys, us, outs = measurement_signals(st), torque_signals(st), output_signals(st)
    blk = block_layout(st)
    sizes = [work_sizes(fn) for fn in (sample, start)]
    bank = "\n".join(f" *   law {k + 1}: sigma({k + 1}) = {b.label}" for k, b in enumerate(sc.bank))
    n_s = sc.sampling.steps(sc.dt) if sc.sampling else 1
    if sc.sampling:
        delay = st.sampling_delay
        sampling = (f"Digital: T_s = n_s dt = {n_s} x {sc.dt:g} s, {delay} sample{'s' * (delay != 1)} of measurement "
                    f"delay\n * (the delay is built in: export again to change it).")
    else:
        sampling = (f"The scenario's controller is continuous; exported as digital with T_s = dt = {sc.dt:g} s and\n"
                    " * no delay: apart from the plant, a controller sees one measurement per call.")
    packing = "".join(f"  s->P[{p.index}] = p->{p.path};\n" for p in params if p.index is not None)
    ref = st.p_layout["ref"].start
    derived = REFERENCE_DERIVED_C[sc.reference.kind]
    if derived:
        packing += f"  {{\n    const double *r = s->P + {ref};\n"
        packing += "".join(f"    s->P[{i}] = {expr};\n" for i, expr in zip(derived_reference_slots(st), derived,
                                                                         strict=False))
        packing += "  }\n"
    mu0 = next((p for p in params if p.path == "initial.mu0"), None)
    packing += f"  s->mu0 = {'p->initial.mu0' if mu0 else '0'};\n"
    return {
        "version": __version__, "scenario": sc.name, "model": sc.model, "law": st.tracking_law.name,
        "monitor": st.monitor, "allocation": st.allocation or "none (no torque limits)",
        "n_laws": str(st.n_laws), "wheel_list": " ".join(st.chain.wheels), "bank_lines": bank,
        "sampling_text": sampling,
        "y_lines": signal_lines("LFC_Y", ys, "y"), "u_lines": signal_lines("LFC_U", us, "u"),
        "out_lines": signal_lines("LFC_OUT", outs, "out"),
        "n_y": str(len(ys)), "n_u": str(len(us)), "n_out": str(len(outs)), "n_params": str(len(params)),
        "n_P": str(st.n_P), "n_block": str(blk.n_block),
        "sz_w": str(max(s["w"] for s in sizes)), "sz_iw": str(max(s["iw"] for s in sizes)),
        "sz_arg": str(max(s["arg"] for s in sizes)), "sz_res": str(max(s["res"] for s in sizes)),
        "param_struct": param_struct(params),
        "name_list": "".join(f'  "{p.path}",\n' for p in params),
        "bound_list": "".join(f'  "{BOUNDS[p.bound][1]}",\n' for p in params),
        "defaults": "".join(f"  p->{p.path} = {c_number(p.value)};\n" for p in params),
        "checks": checks(params), "packing": packing,
        "u_start": str(blk.u.start), "out_start": str(blk.eta_c.start),
    }


def signals_manifest(sc: Scenario, st: LoopStructure) -> dict:
    """The exported names, units and orders (also in the header), for tools."""
    def listing(signals):
        return [{"index": i, "name": s.name, "unit": s.unit, "description": s.description}
                for i, s in enumerate(signals)]
    return {
        "scenario": sc.name, "model": sc.model, "linkedftc": __version__,
        "measurement": listing(measurement_signals(st)), "torques": listing(torque_signals(st)),
        "outputs": listing(output_signals(st)),
        "active_law": {"unit": st.log_units["active_law"], "bank": [b.label for b in sc.bank]},
        "parameters": [{"index": i, "name": p.path, "unit": p.unit, "bound": BOUNDS[p.bound][1], "value": p.value,
                        "description": p.description} for i, p in enumerate(controller_parameters(sc, st))],
    }


def controller_files(sc: Scenario) -> dict[str, str]:
    """The exported controller of scenario ``sc``: file name -> text."""
    st = exported_structure(sc)
    sample, start = sample_function(st), start_function(st)
    subs = substitutions(sc, st, sample, start)
    return {
        "linkedftc_controller.h": template("controller.h").substitute(subs),
        "linkedftc_controller.c": template("controller.c").substitute(subs),
        "lfc_casadi.c": c_source([sample, start], "lfc_casadi.c"),
        "example.c": template("example.c").template,
        "Makefile": template("Makefile").substitute(subs),
        "CMakeLists.txt": template("CMakeLists.txt").substitute(subs),
        "signals.json": json.dumps(signals_manifest(sc, st), indent=2) + "\n",
    }


def write_controller(sc: Scenario, out: Path) -> list[Path]:
    """Write the exported controller of ``sc`` into the folder ``out`` (created); its files."""
    files = controller_files(sc)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in FILES:
        path = out / name
        path.write_text(files[name], encoding="utf-8")
        written.append(path)
    return written
