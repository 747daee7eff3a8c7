"""The exported controller's parameters and signals, named once from the model's manifest.

An exported controller (C library or FMU) receives its numbers the way the compiled loop does,
as the P input of :mod:`linkedftc.loop.digital`'s sample function; here each entry of P that
the controller uses gets a name, a unit, a bound and the scenario's value:

* ``model.<name>``: the model's parameters p (the manifest's names, units, bounds);
* ``gains.<name>``: the tracking law's gains, then k4 of (52);
* ``switching.gamma``, ``switching.T_min``; ``monitor.c1``, ``monitor.c2``, ``monitor.lambda``,
  ``monitor.hysteresis_factor``, ``monitor.hysteresis_margin`` (63)-(65);
* ``reference.<name>``: the reference's parameters (its derived constants are computed by the
  controller's init, :data:`REFERENCE_DERIVED_C`);
* ``limits.tau_max_<wheel>`` with torque limits;
* ``sampling.dt`` and ``sampling.n_s``: T_s = n_s dt, the product the loop itself forms, so
  that the exported controller's period is the simulation's to the last bit;
* ``initial.mu0`` for a monitor with memory: its states' start (the noise floor, scenarios/loop_inputs.py).

The measured signals (q then eta), the torques and the active law are the manifest's names and
units, in its order (:func:`signals`): the same in the C header, modelDescription.xml and a run's
trajectory files.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..loop.monitors import MONITORS
from ..loop.reference import N_REF_PARAMS, REFERENCES
from ..loop.structure import ALLOCATION_LOG, LoopStructure
from ..model.generated import model_chain, model_manifest

if TYPE_CHECKING:
    from ..scenarios.scenario import Scenario

#: C expressions of each reference kind's derived constants (loop/reference.py ``derived``),
#: of its parameters ``r[0..2]``; the controller's init computes them as Python's math does
#: (the same libm functions).  A kind missing here cannot be exported (:func:`reference_problem`).
REFERENCE_DERIVED_C: dict[str, tuple[str, ...]] = {
    "figure_eight": ("atan2(r[1], 2 * r[0])", "cos(atan2(r[1], 2 * r[0]))", "sin(atan2(r[1], 2 * r[0]))"),
    "circle": (),
    "line": (),
}

#: Bound name -> (C test of ``v`` that holds when the value is valid, the text of the bound).
BOUNDS: dict[str, tuple[str, str]] = {
    "positive": ("v > 0", "> 0"),
    "nonnegative": ("v >= 0", ">= 0"),
    "real": ("v == v", "finite"),
    "count": ("v >= 1 && v == (double)(long)v", "a whole number >= 1"),
}


@dataclass(frozen=True)
class Parameter:
    """One named entry of the controller's (or the plant's) parameter vector."""

    group: str        # model, gains, switching, monitor, reference, limits, sampling, initial
    name: str         # within its group
    unit: str
    bound: str        # a key of BOUNDS
    value: float      # the scenario's
    description: str
    index: int | None  # its place in the loop's P (None: not an entry of P, e.g. initial.mu0)

    @property
    def path(self) -> str:
        """``group.name``: the FMU variable's name, and the C field ``params.group.name``."""
        return f"{self.group}.{self.name}"


@dataclass(frozen=True)
class Signal:
    """One input or output signal of an export: its name, unit and description."""

    name: str
    unit: str
    description: str


def reference_problem(kind: str) -> str | None:
    """Why a reference kind cannot be exported (None: it can)."""
    if kind not in REFERENCE_DERIVED_C:
        return f"reference '{kind}' has no C form of its derived constants (export/parameters.py)"
    return None


def controller_parameters(sc: Scenario, st: LoopStructure) -> list[Parameter]:
    """Every parameter of the exported controller of scenario ``sc`` (structure ``st``, sampled),
    in the order of the C struct and the FMU's variables."""
    L, law = st.p_layout, st.tracking_law
    info = model_manifest(st.model)["parameter_info"]
    out = [Parameter("model", e["name"], e["unit"], e["bound"], float(v), e["description"], L["p"].start + i)
           for i, (e, v) in enumerate(zip(info, sc.parameters, strict=True))]
    gain_names = (*law.gains, "k4")
    out += [Parameter("gains", g, "", "positive", float(v), f"gain {g} of the '{law.name}' law" if g != "k4"
                      else "gain k4 of the dynamic laws (52)", L["k"].start + i)
            for i, (g, v) in enumerate(zip(gain_names, sc.gains.values, strict=True))]
    sw, m = sc.switching, sc.monitor
    out += [Parameter("switching", "gamma", "1/s", "positive", sw.gamma, "pole of the reconstruction filters (59)",
                      L["gamma"].start),
            Parameter("switching", "T_min", "s", "positive", sw.T_min, "waiting time between two switchings",
                      L["T_min"].start)]
    mon = L["monitor"].start
    out += [Parameter("monitor", "c1", "", "nonnegative", m.c1, "weight of the instantaneous cost", mon),
            Parameter("monitor", "c2", "", "nonnegative", m.c2, "weight of the memory (memory monitor)", mon + 1),
            Parameter("monitor", "lambda", "1/s", "positive", m.lam, "forgetting rate of the memory", mon + 2),
            Parameter("monitor", "hysteresis_factor", "", "nonnegative", m.hysteresis_factor,
                      "switch only when J_best (1 + factor) + margin < J_active", L["hysteresis"].start),
            Parameter("monitor", "hysteresis_margin", "", "nonnegative", m.hysteresis_margin,
                      "see hysteresis_factor", L["hysteresis"].start + 1)]
    kind = REFERENCES[sc.reference.kind]
    ref_values = sc.reference.params[:len(kind.parameters)]  # padded to N_REF_PARAMS
    out += [Parameter("reference", n, "", "real", float(v), f"parameter {n} of the '{kind.name}' reference",
                      L["ref"].start + i) for i, (n, v) in enumerate(zip(kind.parameters, ref_values, strict=True))]
    if st.allocation:
        assert sc.limits is not None  # the structure allocates because the scenario has limits
        chain = model_chain(st.model)
        out += [Parameter("limits", f"tau_max_{w}", chain.torque_unit, "positive", float(v),
                          f"torque limit of wheel {w}", L["tau_max"].start + i)
                for i, (w, v) in enumerate(zip(chain.wheels, sc.limits.tau_max, strict=True))]
    n_s = sc.sampling.steps(sc.dt) if sc.sampling else 1
    out += [Parameter("sampling", "dt", "s", "positive", sc.dt, "base step; the controller's period is n_s dt",
                      L["dt"].start),
            Parameter("sampling", "n_s", "", "count", float(n_s), "steps dt per sample period T_s",
                      L["n_s"].start)]
    if st.n_mu:
        eta_std = sc.noise.std[st.u_layout["n_eta"]]
        mu0 = MONITORS[sc.monitor.name].memory_start(sum(s**2 for s in eta_std), sc.monitor.lam)
        out.append(Parameter("initial", "mu0", "(" + ")^2 s + (".join(st.chain.eta_units) + ")^2 s",
                             "nonnegative", mu0, "start of the monitor's memory: the eta noises' variances / lambda",
                             None))
    return out


def derived_reference_slots(st: LoopStructure) -> range:
    """The P indices of the reference's derived constants (after its N_REF_PARAMS parameters)."""
    start = st.p_layout["ref"].start
    return range(start + N_REF_PARAMS, st.p_layout["ref"].stop)


def measurement_signals(st: LoopStructure) -> list[Signal]:
    """What the controller measures: q then eta, the manifest's names and units."""
    units = st.chain.signal_units
    return [Signal(n, units[n], "measured " + n) for n in st.measured_signals]


def torque_signals(st: LoopStructure) -> list[Signal]:
    """The commanded wheel torques u, robot 1 first (the manifest's torques)."""
    c = st.chain
    return [Signal(n, c.torque_unit, f"commanded torque of wheel {w}") for n, w in zip(c.torques, c.wheels,
                                                                                      strict=True)]


def output_signals(st: LoopStructure) -> list[Signal]:
    """What a sample decides besides u, as a run logs it: eta_c of the kinematic law, the cost J_k
    of every law and, with torque limits, the allocation's report."""
    units = st.log_units
    names = [f"{e}_c" for e in st.chain.eta] + [f"J_{k + 1}" for k in range(st.n_laws)]
    names += list(ALLOCATION_LOG) if st.allocation else []
    what = {"alloc_residual": "|G u - v| of the allocation (52)", "n_saturated": "wheels at their torque limit"}
    what.update((f"{e}_c", f"the kinematic law's {e}") for e in st.chain.eta)
    what.update((f"J_{k + 1}", f"cost (63) of law {k + 1}") for k in range(st.n_laws))
    return [Signal(n, units[n], what[n]) for n in names]
