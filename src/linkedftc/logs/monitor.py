"""The scheme's monitor run offline on a recorded run: the reconstruction filters (59), the costs
(63) (instantaneous or with memory) and the switching rule (64)-(65) with its waiting time and
hysteresis, on recorded measurements (q_m, eta_m) and commanded torques u.

The step is composed from the closed loop's own pieces (loop/control.py: the filters' terms,
the costs, the switching; loop/digital.py: the filters and the memory solved exactly over a
period with the inputs held) and compiled with the closed loop's machinery (loop.c around it,
cached like a closed loop: loop/compiled.py, loop/cache.py); one call runs a whole recording.

Sampling.  The recording is a sequence of samples at times t_0 < t_1 < ... (any spacing: a
sampling period unlike the model's dt, jitter, dropped samples).  At sample k the costs compare
eta_m(t_k) with the filters' eta_hat_k(t_k), the switching rule decides (its waiting time counts
the recorded time), and the filters and the memory advance exactly to t_(k+1) with the sample's
eta_m, F0, G and command u held over [t_k, t_(k+1)): the digital controller's discretisation
(loop/digital.py), exact for the command, which a controller holds, and for a measurement noise
held over the sample, as the closed loop's is.  Interpolating the measurement linearly instead
changes the noise the memory integrates, and identified the paper's windows worse on noisy logs
(docs/choices.md, "Offline diagnosis").
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..errors import UsageError
from ..loop.compiled import get_step_loop
from ..loop.control import bank_sigmas, filter_terms, monitor_costs, split, switching
from ..loop.digital import held_filters_step
from ..loop.monitors import MONITORS
from ..loop.structure import ChainSizes, layout
from ..model.generated import load_model, model_chain, model_manifest

if TYPE_CHECKING:
    from ..scenarios.scenario import Scenario

#: The runtime files that compose the offline step (its cache key covers them).
SOURCES = ("logs/monitor.py", "loop/control.py", "loop/digital.py", "loop/monitors.py", "loop/allocation.py",
           "loop/reference.py", "loop/structure.py", "model/chain.py", "model/laws.py")
MANIFEST_KEYS = ("files", "chain", "measured_signals", "parameters")


@dataclass(frozen=True)
class MonitorStructure(ChainSizes):
    """What shapes the offline step: the model, the bank's patterns and the monitor (the chain and
    its sizes: :class:`~linkedftc.loop.structure.ChainSizes`)."""

    model: str
    bank: tuple[tuple[int, ...], ...]
    monitor: str

    @property
    def n_mu(self) -> int:
        """The number of states of the monitor (its memory of each cost)."""
        return MONITORS[self.monitor].n_states

    @property
    def p_layout(self) -> dict[str, slice]:
        """P: the model's p, gamma, T_min, the monitor's (c1, c2, lambda), the hysteresis."""
        return layout([("p", len(model_manifest(self.model)["parameters"])), ("gamma", 1), ("T_min", 1),
                        ("monitor", 3), ("hysteresis", 2)])

    @property
    def u_layout(self) -> dict[str, slice]:
        """U per sample: q_m, eta_m, the commanded u, the time to the next sample."""
        return layout([("q", self.n_q), ("eta", self.n_eta), ("u", self.n_wheels), ("T", 1)])

    @property
    def x_layout(self) -> dict[str, slice]:
        """X: the filters and memories of every law, then the active law and the time since the
        last switch (last, where loop.c reads the law)."""
        N = self.n_laws
        return layout([("eta_hat", self.n_eta * N), ("mu", self.n_mu * N), ("active", 1), ("since", 1)])

    def size(self, layout: dict[str, slice]) -> int:
        """The length of a vector laid out by ``layout`` (the end of its last slice)."""
        return list(layout.values())[-1].stop

    def key(self) -> str:
        """Everything the offline monitor's compiled code is made from, as JSON text (its cache key)."""
        manifest = load_model(self.model).manifest
        return json.dumps({"offline_monitor": [self.model, self.bank, self.monitor],
                           "manifest": {k: manifest[k] for k in MANIFEST_KEYS}}, sort_keys=True)


def build_monitor_step(ms: MonitorStructure) -> ca.Function:
    """(X, P, t, U) -> (X_next, [active law (1-based), J_1..J_N], [0, switched]) at one sample."""
    f = load_model(ms.model)
    L, XL, UL, N, n_eta = ms.p_layout, ms.x_layout, ms.u_layout, ms.n_laws, ms.n_eta
    mon = MONITORS[ms.monitor]
    X, P = ca.SX.sym("X", ms.size(XL)), ca.SX.sym("P", ms.size(L))
    t, U = ca.SX.sym("t"), ca.SX.sym("U", ms.size(UL))
    q_m, eta_m, u, T = U[UL["q"]], U[UL["eta"]], U[UL["u"]], U[UL["T"]]
    eta_hat, mu = split(X[XL["eta_hat"]], n_eta, N), split(X[XL["mu"]], mon.n_states, N)
    active, since = X[XL["active"]], X[XL["since"]]
    J = monitor_costs(ms.monitor, L, P, eta_m, eta_hat, mu)
    new_active, switch = switching(L, P, J, active, since, T)
    _, F0, G = filter_terms(f, P[L["p"]], q_m, eta_m)
    hats, mus = held_filters_step(mon, P[L["monitor"]], P[L["gamma"]], T, eta_m, F0, G, bank_sigmas(ms), u,  # type: ignore[arg-type]
                                  eta_hat, mu)
    X_next = ca.vertcat(*hats, *mus, new_active, ca.if_else(switch, T, since + T))
    return ca.Function("lf_step", [X, P, t, U], [X_next, ca.vertcat(new_active + 1, *J), ca.vertcat(0, switch)],
                       ["X", "P", "t", "U"], ["X_next", "log", "flags"], {"cse": True})


@dataclass(frozen=True)
class MonitorSettings:
    """The numbers of the monitor (a scenario's [switching] and [monitor], its [parameters])."""

    parameters: tuple[float, ...]
    gamma: float
    T_min: float
    c1: float
    c2: float
    lam: float
    hysteresis_factor: float
    hysteresis_margin: float
    #: Noise std of the measured eta (the memory's start at its noise floor, as the closed loop).
    eta_noise_std: tuple[float, ...]

    @classmethod
    def from_scenario(cls, sc: Scenario) -> MonitorSettings:
        """The monitor's numbers (p, gamma, T_min, c1, c2, lambda, hysteresis, the velocity noise) from scenario
        ``sc``."""
        m, n_eta = sc.monitor, len(model_chain(sc.model).eta)
        return cls(tuple(sc.parameters), sc.switching.gamma, sc.switching.T_min, m.c1, m.c2, m.lam,
                   m.hysteresis_factor, m.hysteresis_margin, tuple(sc.noise.std[-n_eta:]))


@dataclass(frozen=True)
class MonitorRun:
    """What the offline monitor found: per sample the active law (1-based) and the costs, and
    every switch as (sample index, new law 1-based)."""

    law: np.ndarray
    J: np.ndarray
    switches: np.ndarray
    backend: str


def run_monitor(ms: MonitorStructure, s: MonitorSettings, q: np.ndarray, eta: np.ndarray, u: np.ndarray,
                t: np.ndarray, log=None) -> MonitorRun:
    """The monitor over samples at times ``t`` (increasing) of q_m, eta_m and the commands u (rows)."""
    kw = {"log": log} if log is not None else {}
    loop = get_step_loop(ms.key(), lambda: build_monitor_step(ms), SOURCES, **kw)
    L, XL, UL = ms.p_layout, ms.x_layout, ms.u_layout
    P = np.zeros(ms.size(L))
    P[L["p"]], P[L["gamma"]], P[L["T_min"]] = s.parameters, s.gamma, s.T_min
    P[L["monitor"]], P[L["hysteresis"]] = (s.c1, s.c2, s.lam), (s.hysteresis_factor, s.hysteresis_margin)
    n = len(t)
    U = np.empty((n, ms.size(UL)))
    U[:, UL["q"]], U[:, UL["eta"]], U[:, UL["u"]] = q, eta, u
    T = np.diff(t)
    U[:, UL["T"].start] = np.append(T, T[-1] if len(T) else 0.0)
    X = np.zeros(ms.size(XL))
    X[XL["eta_hat"]] = np.tile(eta[0], ms.n_laws)
    if ms.n_mu:
        X[XL["mu"]] = sum(v**2 for v in s.eta_noise_std) / s.lam
    X[XL["since"]] = s.T_min
    _, done, status, logs, events = loop.run(X, P, U, 0, 1.0, 1, 1 + ms.n_laws)
    if status or done != n:
        bad = int(done)
        raise UsageError(f"the monitor's filters became non-finite at sample {bad} (t = {t[min(bad, n - 1)]:.6g} s): "
                         "the measurement there is not one the model can take; check the units and the model")
    switches = np.column_stack([events[:, 0], events[:, 1] + 1]) if len(events) else np.zeros((0, 2), np.int64)
    return MonitorRun(logs[:, 0].astype(np.int64), logs[:, 1:], switches.astype(np.int64), loop.backend)
