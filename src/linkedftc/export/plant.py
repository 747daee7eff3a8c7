"""The project's plant alone, as C: the robots (7), (50) under the applied torques tau = sigma u
(19) (plus stuck motors' torques), one fixed-step RK4 step per call, as in the simulation.

:func:`plant_step_function` composes the very pieces the loop's step is made of
(:func:`linkedftc.loop.plant.applied_torques`, ``plant_rate``, ``rk4``), so the exported plant
advances exactly as the plant inside ``linkedftc simulate`` does; it is the plant FMU's model
and the plant of the controller's software-in-the-loop test.  Its parameters are the
simulated plant's (the scenario's [plant] table where there is one).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca

from .. import __version__
from ..loop.plant import applied_torques, plant_rate, rk4
from ..loop.structure import LoopStructure
from ..model.generated import load_model, model_manifest
from ..scenarios.loop_inputs import loop_structure
from .codegen import c_source, work_sizes
from .ctext import c_number, checks, param_struct, signal_lines, template
from .parameters import BOUNDS, Parameter, Signal

if TYPE_CHECKING:
    from ..scenarios.scenario import Scenario

#: The plant's C files (besides the generated lfp_casadi.c).
PLANT_FILES = ("linkedftc_plant.h", "linkedftc_plant.c", "lfp_casadi.c")


def plant_step_function(st: LoopStructure) -> ca.Function:
    """lfp_step_casadi(z, u, sigma, stuck, p, dt) -> (z one step dt on, the applied torques)."""
    f = load_model(st.model)
    n_q, n_w = st.n_q, st.n_wheels
    z, u, sigma = ca.SX.sym("z", n_q + st.n_eta), ca.SX.sym("u", n_w), ca.SX.sym("sigma", n_w)
    stuck, p, dt = ca.SX.sym("stuck", n_w), ca.SX.sym("p", st.n_p), ca.SX.sym("dt")
    U = ca.vertcat(ca.SX.zeros(st.n_noise), sigma, *([stuck] if st.stuck else []))
    tau = applied_torques(st, U, u)
    z_next = rk4(lambda Z: plant_rate(f, Z[:n_q], Z[n_q:], tau, p), z, dt)
    return ca.Function("lfp_step_casadi", [z, u, sigma, stuck, p, dt], [z_next, tau],
                       ["z", "u", "sigma", "stuck", "p", "dt"], ["z_next", "tau"], {"cse": True})


def wheel_speed_function(st: LoopStructure) -> ca.Function:
    """lfp_wheels_casadi(z, p) -> the wheels' angular speeds B^T S eta at z."""
    f = load_model(st.model)
    z, p = ca.SX.sym("z", st.n_q + st.n_eta), ca.SX.sym("p", st.n_p)
    return ca.Function("lfp_wheels_casadi", [z, p], [f["wheel_speed"](z[:st.n_q], z[st.n_q:], p)], ["z", "p"],
                       ["wheel_speed"])


def plant_parameters(sc: Scenario) -> list[Parameter]:
    """The plant's parameters: the model's (at the simulated plant's values), then the step dt."""
    info = model_manifest(sc.model)["parameter_info"]
    out = [Parameter("model", e["name"], e["unit"], e["bound"], float(v), e["description"], i)
           for i, (e, v) in enumerate(zip(info, sc.plant_parameters, strict=True))]
    out.append(Parameter("integrator", "dt", "s", "positive", sc.dt, "the fixed RK4 step", len(info)))
    return out


def state_signals(st: LoopStructure) -> list[Signal]:
    """The plant's state z = (q, eta): the manifest's names and units."""
    units = st.chain.signal_units
    return [Signal(n, units[n], n + " of the plant") for n in st.measured_signals]


def wheel_signals(st: LoopStructure) -> list[Signal]:
    """The wheels' angular speeds B^T S eta, named omega_<wheel>."""
    return [Signal(f"omega_{w}", "rad/s", f"angular speed of wheel {w}") for w in st.chain.wheels]


def plant_files(sc: Scenario) -> dict[str, str]:
    """The plant of scenario ``sc`` as C: file name -> text."""
    st = loop_structure(sc)
    step, wheels = plant_step_function(st), wheel_speed_function(st)
    params = plant_parameters(sc)
    sizes = {k: max(a, b) for (k, a), b in zip(work_sizes(step).items(), work_sizes(wheels).values(), strict=True)}
    c = st.chain
    subs = {
        "version": __version__, "scenario": sc.name, "model": sc.model,
        "z_lines": signal_lines("LFP_Z", state_signals(st), "z"),
        "u_lines": signal_lines("LFP_U", [Signal(n, c.torque_unit, f"torque of wheel {w}")
                                          for n, w in zip(c.torques, c.wheels, strict=True)], "u"),
        "wheel_lines": signal_lines("LFP_W", wheel_signals(st), "wheel_speed"),
        "n_z": str(st.n_q + st.n_eta), "n_u": str(st.n_wheels), "n_p": str(st.n_p), "n_params": str(len(params)),
        "sz_w": str(sizes["w"]), "sz_iw": str(sizes["iw"]), "sz_arg": str(sizes["arg"]), "sz_res": str(sizes["res"]),
        "param_struct": param_struct(params),
        "name_list": "".join(f'  "{p.path}",\n' for p in params),
        "bound_list": "".join(f'  "{BOUNDS[p.bound][1]}",\n' for p in params),
        "defaults": "".join(f"  p->{p.path} = {c_number(p.value)};\n" for p in params),
        "checks": checks(params),
        "packing": "".join(f"  s->p[{p.index}] = p->{p.path};\n" for p in params if p.group == "model"),
    }
    return {
        "linkedftc_plant.h": template("plant.h").substitute(subs),
        "linkedftc_plant.c": template("plant.c").substitute(subs),
        "lfp_casadi.c": c_source([step, wheels], "lfp_casadi.c"),
    }
