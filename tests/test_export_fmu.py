"""The plant and the controller as FMI 2.0 co-simulation FMUs (issue 20): `linkedftc export fmu`.

Each FMU passes fmpy's validation; a co-simulation driven by fmpy (plant FMU + controller FMU,
the sensor noise of the scenario added between them) reproduces `linkedftc simulate` of the same
scenario; a parameter out of its bound is refused with fmi2Error and a logged message.
"""

from __future__ import annotations

import ctypes
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.validation import validate_fmu

from linkedftc.export.fmu import write_fmu
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.loop_inputs import input_stream, loop_structure
from linkedftc.scenarios.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SHORT = {"duration": 8.0, **{f"failures[{i}].time": 1.6 * i for i in range(1, 5)}}


class Slave:
    """An FMU instantiated with fmpy, its variables by name, the messages it logged kept."""

    def __init__(self, path, name):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[str] = []
        libc = ctypes.CDLL(None)
        libc.calloc.restype, libc.calloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t, ctypes.c_size_t]
        libc.free.argtypes = [ctypes.c_void_p]
        self.cb = fmi2CallbackFunctions()
        self.cb.logger = fmi2CallbackLoggerTYPE(self._log)
        self.cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(libc.calloc)
        self.cb.freeMemory = fmi2CallbackFreeMemoryTYPE(libc.free)
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(ctypes.byref(self.cb))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self.cb)

    def _log(self, env, name, status, category, message):
        self.messages.append(message.decode())

    def start(self):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def refs(self, names):
        return [self.vr[n] for n in names]


def cosimulate(sc, plant_path, controller_path):
    """The loop of a run, each part an FMU: the rows a run logs (t, q, eta, applied tau, law, outputs)."""
    st = loop_structure(sc)
    plant, ctl = Slave(plant_path, "plant"), Slave(controller_path, "controller")
    plant.start()
    ctl.start()
    z_vr, y_vr = plant.refs(st.measured_signals), ctl.refs(st.measured_signals)
    u_out, u_in = ctl.refs(st.chain.torques), plant.refs(st.chain.torques)
    applied = plant.refs(f"applied.{n}" for n in st.chain.torques)
    extra = [n for n in ctl.vr if n.endswith("_c") or n.startswith("J_") or n in ("alloc_residual", "n_saturated")]
    extra_vr, law_vr = ctl.refs(extra), ctl.refs(["active_law"])
    n, dt = int(round(sc.duration / sc.dt)), sc.dt
    log_every = int(round(sc.logging.interval / dt))
    noise = input_stream(sc).next(0, n)[:, :st.n_noise]
    rows = []
    for k in range(n):
        z = np.array(plant.fmu.getReal(z_vr))
        ctl.fmu.setReal(y_vr, list(z + noise[k]))  # the sensor: the state plus the step's noise
        u = ctl.fmu.getReal(u_out)
        plant.fmu.setReal(u_in, u)
        if k % log_every == 0:
            rows.append([k * dt, *z, *plant.fmu.getReal(applied), *ctl.fmu.getInteger(law_vr),
                         *ctl.fmu.getReal(extra_vr)])
        ctl.fmu.doStep(k * dt, dt)
        plant.fmu.doStep(k * dt, dt)
    names = ["t", *st.measured_signals, *st.chain.torques, "active_law", *extra]
    return {name: np.array(rows)[:, i] for i, name in enumerate(names)}


@pytest.fixture(scope="module")
def hardware_fmus(tmp_path_factory):
    sc = load_scenario("paper-hardware").with_overrides(SHORT)
    folder = tmp_path_factory.mktemp("fmus")
    return sc, write_fmu(sc, "plant", folder / "plant.fmu"), write_fmu(sc, "controller", folder / "controller.fmu")


def test_both_fmus_pass_fmpy_validation(hardware_fmus):
    _, plant, controller = hardware_fmus
    assert validate_fmu(str(plant)) == []
    assert validate_fmu(str(controller)) == []
    for path, identifier in ((plant, "linkedftc_plant"), (controller, "linkedftc_controller")):
        names = zipfile.ZipFile(path).namelist()
        assert f"binaries/linux64/{identifier}.so" in names and "sources/fmu.c" in names
        assert "sources/fmi2Functions.h" in names


def test_the_variables_carry_the_manifests_names_and_units(hardware_fmus):
    _, plant, controller = hardware_fmus
    p, c = read_model_description(str(plant)), read_model_description(str(controller))
    pv = {v.name: v for v in p.modelVariables}
    cv = {v.name: v for v in c.modelVariables}
    for name, unit in (("x", "m"), ("theta2", "rad"), ("v2", "m/s"), ("omega1", "rad/s")):
        assert pv[name].causality == "output" and pv[name].unit == unit
        assert cv[name].causality == "input" and cv[name].unit == unit
    assert cv["tau_2l"].causality == "output" and pv["tau_2l"].causality == "input" and pv["tau_2l"].unit == "N m"
    assert pv["model.m1"].variability == "tunable" and float(pv["model.m1"].start) == 33.0  # [plant]: +10 %
    assert float(cv["model.m1"].start) == 30.0  # the controller's model
    assert float(pv["fault[2].sigma_2l"].start) == 0.6 and float(pv["fault[2].sigma_1r"].start) == 0.0
    assert cv["active_law"].type == "Integer"


def test_names_and_units_are_the_same_in_the_header_the_fmus_and_the_run_files(hardware_fmus):
    from linkedftc.export.controller_c import controller_files
    from linkedftc.outputs.result import column_units

    sc, plant, controller = hardware_fmus
    run_units = column_units(loop_structure(sc))  # trajectory.csv's, as a run writes them
    signals = json.loads(controller_files(sc)["signals.json"])
    md = {v.name: v for p in (plant, controller) for v in read_model_description(str(p)).modelVariables}
    exported = signals["measurement"] + signals["torques"] + signals["outputs"]
    assert len(exported) == 6 + 4 + 2 + 5 + 2
    for s in exported:
        assert s["unit"] == run_units[s["name"]] == (md[s["name"]].unit or ""), s


def test_a_cosimulation_of_both_fmus_reproduces_simulate(hardware_fmus):
    sc, plant, controller = hardware_fmus
    rows = cosimulate(sc, plant, controller)
    res = simulate(sc, progress=False)
    worst = {k: float(np.max(np.abs(v - res.column(k)[:len(v)]))) for k, v in rows.items()}
    assert len(rows["t"]) == len(res.column("t")) == 800
    assert max(worst.values()) <= 1e-9, worst
    assert set(np.unique(rows["active_law"])) >= {1, 2}  # it switched


def test_out_of_bound_parameters_are_refused_with_a_logged_error(hardware_fmus):
    _, plant, controller = hardware_fmus
    ctl = Slave(controller, "controller")
    with pytest.raises(FMICallException):
        ctl.fmu.setReal(ctl.refs(["switching.gamma"]), [-1.0])
    assert any("switching.gamma = -1 refused: must be finite and > 0" in m for m in ctl.messages), ctl.messages
    pl = Slave(plant, "plant")
    with pytest.raises(FMICallException):
        pl.fmu.setReal(pl.refs(["fault[2].sigma_2l"]), [1.5])
    assert any("must be in [0, 1]" in m for m in pl.messages)
    pl.start()
    with pytest.raises(FMICallException):  # tunable, but still within its bound
        pl.fmu.setReal(pl.refs(["model.m1"]), [0.0])
    with pytest.raises(FMICallException):  # fixed: only before the start
        pl.fmu.setReal(pl.refs(["integrator.dt"]), [0.002])
    assert any("fixed parameter" in m for m in pl.messages)
    with pytest.raises(FMICallException):
        pl.fmu.doStep(0.0, 0.0015)  # not a whole number of steps dt
    assert any("not a whole multiple of dt" in m for m in pl.messages)
    pl.fmu.setReal(pl.refs(["model.m1"]), [35.0])  # a valid retune
    pl.fmu.doStep(0.0, 0.002)


def test_the_command_writes_an_fmu_and_refuses_a_bad_name(tmp_path):
    base = [sys.executable, "-m", "linkedftc", "export", "fmu", "paper", "--part", "plant"]
    bad = subprocess.run([*base, "--out", str(tmp_path / "plant.zip")], capture_output=True, text=True)
    assert bad.returncode == 2 and "ends in .fmu" in bad.stderr and "Traceback" not in bad.stderr
    ok = subprocess.run([*base, "--out", str(tmp_path / "plant.fmu")], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    again = subprocess.run([*base, "--out", str(tmp_path / "plant.fmu")], capture_output=True, text=True)
    assert again.returncode == 2 and "--force" in again.stderr


@pytest.mark.slow
def test_the_whole_paper_hardware_run_as_two_fmus(tmp_path):
    sc = load_scenario("paper-hardware")
    rows = cosimulate(sc, write_fmu(sc, "plant", tmp_path / "p.fmu"), write_fmu(sc, "controller", tmp_path / "c.fmu"))
    res = simulate(sc, progress=False)
    worst = {k: float(np.max(np.abs(v - res.column(k)[:len(v)]))) for k, v in rows.items()}
    assert len(rows["t"]) == 50_000 and max(worst.values()) <= 1e-9, worst


@pytest.mark.slow
@pytest.mark.parametrize("name", ["chain-3", "offset-hitch", "circle-limits", "stuck"])
def test_other_models_and_a_stuck_motor_as_two_fmus(tmp_path, name):
    """Three robots (flat law), the offset hitch (look-ahead law), friction with limits, and a
    stuck motor (the plant's fault[j].stuck_* parameters)."""
    if name == "stuck":
        text = (ROOT / "src/linkedftc/scenarios/paper.toml").read_text()
        text = text.replace('pattern = "0111"', 'pattern = "0111"\nstuck = { "1r" = 3.0 }', 1)
        (tmp_path / "stuck.toml").write_text(text.replace('name = "paper"', 'name = "paper-stuck"'))
        sc = load_scenario(tmp_path / "stuck.toml").with_overrides({"duration": 2.0, "failures[1].time": 1.0})
    else:
        sc = load_scenario(name).with_overrides({"duration": 2.0})
    plant, controller = write_fmu(sc, "plant", tmp_path / "p.fmu"), write_fmu(sc, "controller", tmp_path / "c.fmu")
    assert validate_fmu(str(plant)) == [] and validate_fmu(str(controller)) == []
    rows = cosimulate(sc, plant, controller)
    res = simulate(sc if sc.sampling else sc.with_overrides({"sampling.period": sc.dt}), progress=False)
    worst = {k: float(np.max(np.abs(v - res.column(k)[:len(v)]))) for k, v in rows.items()}
    assert max(worst.values()) <= 1e-9, worst
