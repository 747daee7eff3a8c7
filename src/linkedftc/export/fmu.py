"""``linkedftc export fmu``: the plant or the controller of a scenario as an FMI 2.0 co-simulation FMU.

An FMU is a zip: ``modelDescription.xml`` (every variable with the manifest's name, unit and
bound), ``sources/`` (the part's C: the exported library, the FMI 2.0 interface of
``templates/fmu2_common.h``, the standard FMI headers, so that it builds on any platform) and
``binaries/linux64/<id>.so`` compiled here with the strict flags.

* plant (``linkedftc_plant``): parameters ``model.*`` (tunable: the simulated plant's values),
  ``integrator.dt``, ``initial.*`` (q, eta at t = 0) and the fault schedule ``fault[j].time``,
  ``fault[j].sigma_<wheel>`` (the true gain: the pattern's digit times the effectiveness) and,
  with a stuck motor, ``fault[j].stuck_<wheel>``; inputs the commanded torques ``tau_<wheel>``;
  outputs q and eta by their names, the wheel speeds ``omega_<wheel>`` and the applied torques
  ``applied.tau_<wheel>``.
* controller (``linkedftc_controller``): the parameters of the C export (``model.*``, ``gains.*``,
  ..., :mod:`.parameters`); inputs the measured signals by their names; outputs the torques
  ``tau_<wheel>``, ``eta_c``, the costs ``J_k`` (and the allocation's report) and the Integer
  ``active_law``.

A parameter set out of its bound is refused by ``fmi2SetReal`` with fmi2Error and a logged message.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

from .. import __version__
from ..errors import UsageError
from ..interrupts import run_child
from ..model.generated import model_chain
from ..scenarios.faults import stuck_torques, true_gains
from ..scenarios.loop_inputs import loop_structure
from .controller import exported_structure
from .controller_c import controller_files
from .ctext import c_number, template
from .parameters import Parameter, measurement_signals, output_signals, torque_signals
from .plant import plant_files, plant_parameters, state_signals, wheel_signals
from .sil import STRICT, BuildError

if TYPE_CHECKING:
    from ..scenarios.scenario import Scenario

#: The FMI headers shipped with the sources (the standard's, 2-clause BSD).
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: Parameter bound -> the C code of fmu2_common.h's bound_problem (and the min/max of the XML).
BOUND_CODES = {"positive": 1, "nonnegative": 2, "real": 3, "count": 4, "unit": 5}
KIND_CODES = {"fixed": 0, "tunable": 1, "input": 2, "output": 3}


@dataclass(frozen=True)
class Variable:
    """One ScalarVariable of an FMU (its value reference is its place in the list)."""

    name: str
    kind: str            # fixed, tunable (parameters), input, output
    start: float | None  # None for outputs (initial="calculated")
    unit: str = ""
    description: str = ""
    bound: str = "real"
    type: str = "Real"   # or Integer

    @property
    def causality(self) -> str:
        """The FMI causality of the variable (fixed and tunable variables are parameters)."""
        return {"fixed": "parameter", "tunable": "parameter"}.get(self.kind, self.kind)


def _from_parameter(p: Parameter, kind: str) -> Variable:
    return Variable(p.path, kind, p.value, p.unit, p.description, p.bound)


def controller_variables(sc: Scenario) -> tuple[list[Variable], dict[str, int]]:
    """The controller FMU's variables and the value references its C needs."""
    from .parameters import controller_parameters

    st = exported_structure(sc)
    params = controller_parameters(sc, st)
    out = [_from_parameter(p, "fixed") for p in params]
    refs = {"DT_VR": next(i for i, p in enumerate(params) if p.path == "sampling.dt"),
            "N_S_VR": next(i for i, p in enumerate(params) if p.path == "sampling.n_s"), "Y_VR": len(out)}
    start = dict(zip(st.measured_signals, sc.initial.values, strict=True))
    out += [Variable(s.name, "input", start[s.name], s.unit, s.description) for s in measurement_signals(st)]
    refs["U_VR"] = len(out)
    out += [Variable(s.name, "output", None, s.unit, s.description) for s in torque_signals(st)]
    refs["OUT_VR"] = len(out)
    out += [Variable(s.name, "output", None, s.unit, s.description) for s in output_signals(st)]
    refs["LAW_VR"] = len(out)
    out.append(Variable("active_law", "output", None, "", "the active law, 1-based index into the bank "
                        + " ".join(b.label for b in sc.bank), type="Integer"))
    return out, refs


def plant_variables(sc: Scenario) -> tuple[list[Variable], dict[str, int]]:
    """The plant FMU's variables and the value references its C needs."""
    st = loop_structure(sc)
    chain = model_chain(sc.model)
    params = plant_parameters(sc)
    out = [_from_parameter(p, "tunable" if p.group == "model" else "fixed") for p in params]
    refs = {"DT_VR": len(params) - 1, "INITIAL_VR": len(out)}
    units = chain.signal_units
    out += [Variable(f"initial.{n}", "fixed", v, units[n], f"{n} at t = 0") for n, v in zip(st.measured_signals,
                                                                                          sc.initial.values,
                                                                                          strict=True)]
    refs["FAULT_VR"] = len(out)
    for j, f in enumerate(sc.failures, start=1):
        out.append(Variable(f"fault[{j}].time", "fixed", f.time, "s", f"start of fault window {j} (pattern "
                                                                        f"{f.pattern.label})"))
        out += [Variable(f"fault[{j}].sigma_{w}", "fixed", g, "", f"true gain of wheel {w} in window {j}", "unit")
                for w, g in zip(chain.wheels, true_gains(f.pattern, f.effectiveness, chain.wheels), strict=True)]
        if st.stuck:
            out += [Variable(f"fault[{j}].stuck_{w}", "fixed", v, chain.torque_unit,
                             f"torque of wheel {w}'s stuck motor in window {j}") for w, v in
                    zip(chain.wheels, stuck_torques(f.stuck, chain.wheels), strict=True)]
    refs["FAULT_STRIDE"] = 1 + len(chain.wheels) * (2 if st.stuck else 1)
    refs["N_WINDOWS"], refs["STUCK"] = len(sc.failures), int(st.stuck)
    refs["TAU_VR"] = len(out)
    out += [Variable(n, "input", 0.0, chain.torque_unit, f"commanded torque of wheel {w}")
            for n, w in zip(chain.torques, chain.wheels, strict=True)]
    refs["Z_VR"] = len(out)
    out += [Variable(s.name, "output", None, s.unit, s.description) for s in state_signals(st)]
    refs["WHEEL_VR"] = len(out)
    out += [Variable(s.name, "output", None, s.unit, s.description) for s in wheel_signals(st)]
    refs["APPLIED_VR"] = len(out)
    out += [Variable(f"applied.{n}", "output", None, chain.torque_unit, f"applied torque sigma u of wheel {w}")
            for n, w in zip(chain.torques, chain.wheels, strict=True)]
    return out, refs


def _tables(variables: list[Variable], refs: dict[str, int], guid: str) -> str:
    def strings(items):
        return "".join(f'  "{s}",\n' for s in items)

    lines = [f'#define MODEL_GUID "{guid}"', f"#define N_VARS {len(variables)}"]
    lines += [f"#define {k} {v}" for k, v in refs.items()]
    for table, codes in (("var_type", ["1" if v.type == "Integer" else "0" for v in variables]),
                         ("var_kind", [str(KIND_CODES[v.kind]) for v in variables]),
                         ("var_bound", [str(BOUND_CODES[v.bound]) for v in variables])):
        lines.append(f"static const int {table}[N_VARS] = {{{', '.join(codes)}}};")
    lines.append("static const double var_start[N_VARS] = {\n" + "".join(
        f"  {c_number(v.start if v.start is not None else 0.0)},\n" for v in variables) + "};")
    lines.append("static const char *const var_name[N_VARS] = {\n" + strings(v.name for v in variables) + "};")
    lines.append("static const char *const var_description[N_VARS] = {\n"
                 + strings(v.description.replace('"', "'") for v in variables) + "};")
    return "\n".join(lines) + "\n"


def model_description(part: str, sc: Scenario, variables: list[Variable], guid: str) -> str:
    """modelDescription.xml of an FMU of ``part``."""
    identifier = f"linkedftc_{part}"
    units = sorted({v.unit for v in variables if v.unit})
    xml = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(f"linkedftc {sc.name} {part}")} '
           f'guid="{guid}" description={quoteattr(_part_description(part, sc))} '
           f'generationTool="linkedftc {__version__}" variableNamingConvention="structured" '
           'numberOfEventIndicators="0">',
           f'  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="true" '
           'canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false" '
           'canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>',
           "  <UnitDefinitions>", *(f"    <Unit name={quoteattr(u)}/>" for u in units), "  </UnitDefinitions>",
           f'  <DefaultExperiment startTime="0" stopTime="{sc.duration!r}" stepSize="{sc.dt!r}"/>',
           "  <ModelVariables>"]
    for vr, v in enumerate(variables):
        variability = {"fixed": "fixed", "tunable": "tunable"}.get(v.kind, "continuous")
        if v.kind == "output" and (part == "controller" or v.type == "Integer"):
            variability = "discrete"
        attrs = [f'name={quoteattr(v.name)}', f'valueReference="{vr}"', f'causality="{v.causality}"',
                 f'variability="{variability}"']
        if v.kind == "output":
            attrs.append('initial="calculated"')
        if v.description:
            attrs.append(f"description={quoteattr(v.description)}")
        inner = []
        if v.start is not None:
            inner.append(f'start="{v.start!r}"' if v.type == "Real" else f'start="{int(v.start)}"')
        if v.unit:
            inner.append(f"unit={quoteattr(v.unit)}")
        if v.bound in ("positive", "nonnegative", "count", "unit"):
            inner.append('min="1"' if v.bound == "count" else 'min="0"')
        if v.bound == "unit":
            inner.append('max="1"')
        xml.append(f"    <ScalarVariable {' '.join(attrs)}>")
        xml.append(f"      <{v.type} {' '.join(inner)}/>")
        xml.append("    </ScalarVariable>")
    xml.append("  </ModelVariables>")
    outputs = [i + 1 for i, v in enumerate(variables) if v.kind == "output"]
    inputs = " ".join(str(i + 1) for i, v in enumerate(variables) if v.kind == "input")
    xml.append("  <ModelStructure>")
    xml.append("    <Outputs>")
    for i in outputs:
        # The plant's state outputs do not depend on its inputs at the same instant (its applied
        # torques do); the controller's outputs depend on the measurement at a sample.
        direct = part == "controller" or variables[i - 1].name.startswith("applied.")
        xml.append(f'      <Unknown index="{i}" dependencies="{inputs if direct else ""}"/>')
    xml.append("    </Outputs>")
    xml.append("    <InitialUnknowns>")
    xml += [f'      <Unknown index="{i}"/>' for i in outputs]
    xml += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(xml)


def _part_description(part: str, sc: Scenario) -> str:
    if part == "plant":
        return (f"the plant of scenario '{sc.name}' (model {sc.model}): the linked robots under the applied torques "
                "tau = sigma u of the fault schedule, one RK4 step of dt per step")
    return (f"the multiple-model fault-tolerant controller of scenario '{sc.name}' (model {sc.model}), sampled "
            "every n_s dt; its outputs at a sample depend on the measurement set there")


def fmu_sources(sc: Scenario, part: str) -> tuple[dict[str, str], str]:
    """The FMU's sources (name -> text) and modelDescription.xml."""
    if part == "controller":
        files = {k: v for k, v in controller_files(sc).items() if k.endswith((".c", ".h")) and k != "example.c"}
        variables, refs = controller_variables(sc)
        pack = "".join(f"  p->{v.name} = r[{i}];\n" for i, v in enumerate(variables) if v.kind == "fixed")
    else:
        files = plant_files(sc)
        variables, refs = plant_variables(sc)
        pack = "".join(f"  p->{v.name} = r[{i}];\n" for i, v in enumerate(variables)
                       if v.kind in ("fixed", "tunable") and v.name.split(".")[0] in ("model", "integrator"))
    body = "".join(files[k] for k in sorted(files))
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "linkedftc:" + hashlib.sha256(
        (part + body + repr(variables)).encode()).hexdigest())) + "}"
    subs = {"version": __version__, "scenario": sc.name, "tables": _tables(variables, refs, guid), "pack": pack}
    files["fmu.c"] = template(f"fmu_{part}.c").substitute(subs)
    files["fmu2_common.h"] = template("fmu2_common.h").template
    for h in FMI_HEADERS:
        files[h] = resources.files("linkedftc.export").joinpath("fmi2", h).read_text(encoding="utf-8")
    return files, model_description(part, sc, variables, guid)


def binary_platform() -> str | None:
    """The FMI 2.0 platform folder of a binary built on this machine (None: none is built here)."""
    return "linux64" if sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64") else None


def build_binary(files: dict[str, str], identifier: str, cc: str = "cc") -> bytes:
    """The shared library of the FMU's sources, built with the strict flags."""
    if shutil.which(cc) is None:
        raise BuildError(f"export fmu builds the FMU's binary with a C compiler and found no '{cc}' on PATH; "
                         "install gcc or clang (or set CC)")
    with tempfile.TemporaryDirectory(prefix="linkedftc-fmu-") as tmp:
        for name, text in files.items():
            Path(tmp, name).write_text(text, encoding="utf-8")
        sources = sorted(n for n in files if n.endswith(".c"))
        cmd = [cc, *STRICT, "-O2", "-fPIC", "-shared", "-fvisibility=hidden", *sources, "-lm",
               "-o", f"{identifier}.so"]
        proc = run_child(cmd, cwd=tmp, capture_output=True, text=True)  # a stop lets cc clean up
        if proc.returncode != 0:
            raise BuildError(f"building the FMU's binary failed ({' '.join(cmd)}):\n{proc.stderr[-3000:]}")
        return Path(tmp, f"{identifier}.so").read_bytes()


def _is_our_fmu(path: Path) -> bool:
    try:
        with zipfile.ZipFile(path) as z:
            return b'generationTool="linkedftc' in z.read("modelDescription.xml")
    except (OSError, KeyError, zipfile.BadZipFile):
        return False


def write_fmu(sc: Scenario, part: str, out: Path, force: bool = False, cc: str | None = None) -> Path:
    """Write the FMU of ``part`` ("plant" or "controller") of scenario ``sc`` to ``out``, whole or not at all.
    Its binary is built with ``cc`` (default $CC, else cc) where this is Linux x86-64; elsewhere the
    FMU carries its sources only (an FMI tool, or fmpy's ``compile_platform_binary``, builds them)."""
    out = Path(out)
    if out.suffix != ".fmu":
        raise UsageError(f"--out {out}: an FMU's file name ends in .fmu, e.g. --out {out.with_suffix('.fmu').name}")
    if out.is_dir():
        raise UsageError(f"--out {out} is a folder; name the .fmu file to write")
    if out.exists() and not (force and _is_our_fmu(out)):
        raise UsageError(f"{out} exists; choose another --out" + (" or pass --force to replace it"
                                                                  if _is_our_fmu(out) else
                                                                  " (it is not an FMU that linkedftc wrote)"))
    if not out.parent.is_dir():
        raise UsageError(f"--out {out}: the folder {out.parent} does not exist")
    files, xml = fmu_sources(sc, part)
    identifier = f"linkedftc_{part}"
    where = binary_platform()
    binary = build_binary(files, identifier, cc or os.environ.get("CC") or "cc") if where else None
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent)
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", xml)
            for name in sorted(files):
                z.writestr(f"sources/{name}", files[name])
            if binary is not None:
                z.writestr(f"binaries/{where}/{identifier}.so", binary)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
