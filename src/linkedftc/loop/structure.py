"""The layouts of the compiled closed loop, named once: the numeric input P, the per-step
input U, the state X, the log row and the status codes — each sized and named from the
model's manifest (:class:`~linkedftc.model.chain.Chain`), for any chain.

:func:`linkedftc.loop.closed_loop.build_step` composes the step on these layouts;
:mod:`linkedftc.scenarios.loop_inputs` packs P, U and X(0) along them; :mod:`linkedftc.outputs.result` names the
columns of a run's table with them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from ..model.chain import Chain
from ..model.generated import model_chain, model_manifest
from ..model.laws import Law
from .monitors import MONITORS
from .reference import N_REF_INPUTS

#: The reference signals logged with the state: the position and heading to track (22).
LOGGED_REFERENCE = ("x_d", "y_d", "theta_d")
#: The columns of the tracked point where a law tracks another point than P_N = (x, y).
TRACKED_OUTPUT = ("x_tracked", "y_tracked")
#: The columns of an allocation within torque limits: |G u - v| and the wheels at their limit.
ALLOCATION_LOG = ("alloc_residual", "n_saturated")
#: Why a run stopped (``LoopStructure.status_texts``): 1 a non-finite state, 2 the jackknife of
#: link 1, 3 the heading of the tracked robot, 4, 5, ... the jackknife of links 2, 3, ...
STATUS_NON_FINITE, STATUS_JACKKNIFE, STATUS_HEADING = 1, 2, 3


class ChainSizes:
    """The model's chain and the sizes that shape a compiled step on it: the coordinates q, the
    reduced velocities eta, the wheels and the laws of the bank.  Shared by the closed loop's
    :class:`LoopStructure` and the offline monitor's (:class:`linkedftc.logs.monitor.MonitorStructure`),
    frozen dataclasses with the fields ``model`` and ``bank``."""

    model: str
    bank: tuple[tuple[int, ...], ...]

    @cached_property
    def chain(self) -> Chain:
        """The chain of the model (its coordinates, velocities and wheels)."""
        return model_chain(self.model)

    @property
    def n_laws(self) -> int:
        """The number of control laws (52) of the bank."""
        return len(self.bank)

    @property
    def n_q(self) -> int:
        """The number of coordinates q."""
        return len(self.chain.coordinates)

    @property
    def n_eta(self) -> int:
        """The number of reduced velocities eta."""
        return len(self.chain.eta)

    @property
    def n_wheels(self) -> int:
        """The number of wheels (motors)."""
        return len(self.chain.wheels)


@dataclass(frozen=True)
class LoopStructure(ChainSizes):
    """What shapes the compiled code (everything else is a numeric input).  Every size and name
    of the state, inputs and log comes from the model's manifest (:attr:`chain`)."""

    model: str
    bank: tuple[tuple[int, ...], ...]  # the laws' patterns: constants, so zeros simplify
    monitor: str
    reference: str
    noisy: bool = True
    #: What the filters (59) see inside a step: "continuous" — the measured signals follow the
    #: RK4 stages (true stage state + the step's noise sample); "sampled" — the measurement of
    #: the step's start is held over the step, as a digital controller would hold it.
    filter_inputs: str = "continuous"
    #: The kinematic tracking law (the manifest's kinematic_laws); None: the model's default.
    law: str | None = None
    #: Whether a failure window has a stuck motor (a per-step input of constant torques then).
    stuck: bool = False
    #: Torque limits: None (unlimited, the paper), "clip", "rpi" or "exact" (loop/allocation.py).
    allocation: str | None = None
    #: Whether the plant has parameters of its own ([plant]); else it shares the controller's p,
    #: and the step shares their computations.
    plant_mismatch: bool = False
    #: Digital control ([sampling], loop/digital.py): None — the controller acts at every step
    #: dt (continuous); else the whole samples of measurement delay (0, 1, ...) of a controller
    #: that acts every T_s (a numeric input: T_s / dt steps).
    sampling_delay: int | None = None
    #: Whether the run checks the no-slip assumption ([slip], loop/slip.py).
    slip: bool = False
    #: Whether the log ends with the commanded torques u (``logging.commanded``: diagnosis).
    log_commanded: bool = False

    @cached_property
    def tracking_law(self) -> Law:
        """The kinematic tracking law of the run (one of the chain's laws)."""
        return self.chain.law(self.law)

    @property
    def n_xi(self) -> int:
        """The tracking law's own states (the flat law's integrators; 0 for the paper's)."""
        return self.tracking_law.n_states

    @property
    def sampled(self) -> bool:
        """Whether the controller is digital (acts every T_s) rather than continuous."""
        return self.sampling_delay is not None

    @property
    def n_robots(self) -> int:
        """The number of robots of the chain."""
        return len(self.chain.robot_parameters)

    @property
    def n_report(self) -> int:
        """The allocation's logged values (ALLOCATION_LOG) where there are limits."""
        return len(ALLOCATION_LOG) if self.allocation else 0

    @property
    def n_p(self) -> int:
        """The number of model parameters p."""
        return len(model_manifest(self.model)["parameters"])

    # --- the P input ------------------------------------------------------------------
    @property
    def p_layout(self) -> dict[str, slice]:
        """Where each input sits in the parameter vector P of the step (p, gains, gamma, T_min, dt, monitor, ...)."""
        return layout([("p", self.n_p), ("k", len(self.tracking_law.gains) + 1), ("gamma", 1), ("T_min", 1), ("dt", 1),
                        ("monitor", 3), ("hysteresis", 2), ("ref", N_REF_INPUTS),
                        ("p_plant", self.n_p if self.plant_mismatch else 0),
                        ("tau_max", self.n_wheels if self.allocation else 0),
                        ("n_s", 1 if self.sampled else 0), ("friction", self.n_robots if self.slip else 0)])

    @property
    def n_P(self) -> int:
        """The length of the parameter vector P."""
        return int(list(self.p_layout.values())[-1].stop)

    # --- the per-step input U -----------------------------------------------------------
    @property
    def measured_signals(self) -> tuple[str, ...]:
        """The measured signals (q then eta), in the order of the noise inputs and of a
        scenario's [initial] and [noise]."""
        return self.chain.measured_signals

    @property
    def u_layout(self) -> dict[str, slice]:
        """U: the noise on each measured signal (q, then eta), then the true sigma (the pattern's
        digits times each wheel's effectiveness), then, with a stuck motor, the stuck torques."""
        return layout([("n_q", self.n_q), ("n_eta", self.n_eta), ("sigma", self.n_wheels),
                        ("tau_stuck", self.n_wheels if self.stuck else 0)])

    @property
    def n_noise(self) -> int:
        """The number of measured signals (one noise input each)."""
        return len(self.measured_signals)

    @property
    def n_u(self) -> int:
        """The number of per-step inputs: the noise, the wheels' gains and, with stuck wheels, their torques."""
        return self.n_noise + self.n_wheels * (2 if self.stuck else 1)

    # --- the state X --------------------------------------------------------------------
    @property
    def n_mu(self) -> int:
        """The number of states of the monitor."""
        return MONITORS[self.monitor].n_states

    @property
    def x_layout(self) -> dict[str, slice]:
        """X: the plant (q, eta), the filters (59) and monitor states of each law — the part that
        one RK4 step of the continuous controller integrates — then the tracking law's own states
        xi (none for the paper's law); a digital controller's held outputs (u, eta_c, J, the
        allocation's report), its buffers of delayed measurements and torques and the step within
        the sample period (loop/digital.py); the slip check's running peak and time above 1 of
        each robot (loop/slip.py); the active law and the time since the last switch (the last
        two: loop.c reads them there)."""
        N, n_eta, d = self.n_laws, self.n_eta, self.sampling_delay or 0
        s, n_slip = self.sampled, self.n_robots if self.slip else 0
        return layout([("q", self.n_q), ("eta", n_eta), ("eta_hat", n_eta * N), ("mu", self.n_mu * N),
                        ("xi", self.n_xi),
                        ("held", (self.n_wheels + n_eta + N + self.n_report) if s else 0),
                        ("y_delayed", d * (self.n_q + n_eta)), ("u_delayed", d * self.n_wheels), ("phase", int(s)),
                        ("slip_peak", n_slip), ("slip_time", n_slip),
                        ("active", 1), ("since", 1)])

    @property
    def n_X(self) -> int:
        """The length of the loop's state X."""
        return int(list(self.x_layout.values())[-1].stop)

    # --- the log row --------------------------------------------------------------------
    @cached_property
    def log_groups(self) -> list[tuple[str, tuple[str, ...]]]:
        """The log row (the order of ``build_step``'s ``log``): each group and its columns."""
        c = self.chain
        own = [] if c.tracks_q(self.tracking_law) else [("output", TRACKED_OUTPUT)]
        return [("t", ("t",)), ("q", c.coordinates), ("eta", c.eta), ("ref", LOGGED_REFERENCE), *own,
                ("tau", c.torques), ("active_law", ("active_law",)), ("eta_c", tuple(f"{e}_c" for e in c.eta)),
                ("J", tuple(f"J_{k + 1}" for k in range(self.n_laws))),
                *([("allocation", ALLOCATION_LOG)] if self.allocation else []),
                *([("slip", tuple(f"slip_{i + 1}" for i in range(self.n_robots)))] if self.slip else []),
                *([("commanded", self.commanded_columns)] if self.log_commanded else [])]

    @property
    def commanded_columns(self) -> tuple[str, ...]:
        """The columns of the commanded torques u (tau = sigma_true u, (19)): u_1r, u_1l, ..."""
        return tuple(f"u_{w}" for w in self.chain.wheels)

    @property
    def tracked_columns(self) -> list[tuple[str, str]]:
        """(logged column, its reference) of the tracked point and heading (25)."""
        c, law = self.chain, self.tracking_law
        x, y = c.coordinates[:2] if c.tracks_q(law) else TRACKED_OUTPUT
        return [(x, "x_d"), (y, "y_d"), (law.tracked_heading, "theta_d")]

    @cached_property
    def log_layout(self) -> dict[str, slice]:
        """Where each group of logged columns sits in a logged row."""
        return layout([(name, len(cols)) for name, cols in self.log_groups])

    @cached_property
    def log_names(self) -> list[str]:
        """The names of the logged columns, in order."""
        return [c for _, cols in self.log_groups for c in cols]

    @cached_property
    def log_units(self) -> dict[str, str]:
        """The unit of each logged column (J_k: the monitor's cost (63), in the units of |eta_tilde|^2)."""
        c = self.chain
        units = {"t": "s", **c.signal_units, "active_law": "index in the bank (1-based)"}
        units.update(zip(LOGGED_REFERENCE, (units[c.coordinates[0]], units[c.coordinates[1]],
                                            units[c.tracked_heading]), strict=True))
        units.update(dict.fromkeys(TRACKED_OUTPUT, units[c.coordinates[0]]))
        units.update(dict.fromkeys((*c.torques, *self.commanded_columns), c.torque_unit))
        units.update((f"{e}_c", u) for e, u in zip(c.eta, c.eta_units, strict=True))
        cost = "cost (63): " + " + ".join(f"({u})^2" for u in c.eta_units)
        units.update((f"J_{k + 1}", cost) for k in range(self.n_laws))
        units.update(alloc_residual="|G u - v| of (52), in the units of eta_dot", n_saturated="wheels at their limit")
        units.update((f"slip_{i + 1}", f"|lambda_{i + 1}| / (mu N_{i + 1}): lateral force over friction (1)")
                     for i in range(self.n_robots))
        return units

    # --- the stops ----------------------------------------------------------------------
    @property
    def status_texts(self) -> dict[int, str]:
        """Status code of a run -> what stopped it (0: nothing)."""
        c = self.chain
        out = {0: "ok", STATUS_NON_FINITE: "non-finite state", STATUS_HEADING: "cos(e_theta) reached 0"}
        for link, front, rear in c.link_headings:
            where = f" (link {link})" if len(c.links) > 1 else ""
            out[jackknife_status(link)] = f"|{front} - {rear}| reached pi/2{where}"
        return dict(sorted(out.items()))


def jackknife_status(link: int) -> int:
    """The status code of the jackknife stop of ``link``: 2 for link 1, then 4, 5, ..."""
    return STATUS_JACKKNIFE if link == 1 else STATUS_HEADING + link - 1


def layout(sizes: list[tuple[str, int]]) -> dict[str, slice]:
    """Consecutive named slices of a flat vector: (name, length) -> name: slice, in order."""
    out, i = {}, 0
    for name, n in sizes:
        out[name] = slice(i, i + n)
        i += n
    return out
