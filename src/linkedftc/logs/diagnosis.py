"""The diagnosis of a recorded run: the identified pattern over time and, where the true one is
known, each failure's detection delays (:func:`diagnose`, :class:`Diagnosis`).

The identified pattern at t is the bank's pattern of the law the monitor holds at t
(:mod:`.monitor`).  For each window [a, b) of the true schedule: ``time_to_true_law`` (from a to
the first time the monitor holds the true law), ``time_to_hold_true_law`` (to the switch after
which it holds it to the window's end; None when it does not end on it), the share of the
window on it, and the same delay of the recorded run's own monitor where the log has it (a run
folder, a bag of ``simulate --bag``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .. import __version__
from .monitor import MonitorRun, MonitorSettings, MonitorStructure, run_monitor
from .recording import Recording

if TYPE_CHECKING:
    from ..scenarios.scenario import Scenario


@dataclass(frozen=True)
class Diagnosis:
    """What an offline diagnosis of a recorded log found: the identified law over time and per failure window."""

    recording: Recording
    scenario: Scenario
    bank: list[str]
    run: MonitorRun
    segments: np.ndarray  # (t_start, t_end, law 1-based) of the identified law
    windows: list[dict]
    monitor_time: float

    @property
    def duration(self) -> float:
        """The recorded time span [s]."""
        return float(self.recording.t[-1] - self.recording.t[0])

    def summary(self) -> dict:
        """What ``--json`` prints and diagnosis.json holds."""
        rec, sc = self.recording, self.scenario
        dt = np.diff(rec.t)
        return {
            "log": rec.source, "model": rec.model, "linkedftc": __version__,
            "samples": rec.n, "t_start": float(rec.t[0]), "t_end": float(rec.t[-1]),
            "sampling": {"median_period": float(np.median(dt)), "min_period": float(dt.min()),
                         "max_period": float(dt.max())},
            "monitor": {"name": sc.monitor.name, "c1": sc.monitor.c1, "c2": sc.monitor.c2, "lambda": sc.monitor.lam,
                        "hysteresis_factor": sc.monitor.hysteresis_factor,
                        "hysteresis_margin": sc.monitor.hysteresis_margin, "gamma": sc.switching.gamma,
                        "T_min": sc.switching.T_min, "scenario": sc.name},
            "bank": self.bank,
            "identified": [{"t_start": float(a), "t_end": float(b), "law": int(k), "pattern": self.bank[int(k) - 1]}
                           for a, b, k in self.segments],
            "switches": len(self.run.switches),
            "windows": self.windows,
            "truth_known": bool(rec.truth),
            "all_identified": all(w["time_to_hold_true_law"] is not None for w in self.windows)
            if self.windows else None,
            "notes": list(rec.notes),
            "speed": {"monitor_time_s": self.monitor_time, "samples_per_second": rec.n / self.monitor_time
                      if self.monitor_time > 0 else None, "backend": self.run.backend},
        }


def segments_of(t: np.ndarray, run: MonitorRun) -> np.ndarray:
    """(t_start, t_end, law) of the law the monitor held, from its switches at sample times."""
    starts = np.concatenate([[t[0]], t[run.switches[:, 0]]]) if len(run.switches) else np.array([t[0]])
    laws = np.concatenate([[1], run.switches[:, 1]]) if len(run.switches) else np.array([1])
    ends = np.concatenate([starts[1:], [t[-1]]])
    return np.column_stack([starts, ends, laws]).astype(float)


def _held_from(segs: np.ndarray, law: int, a: float, b: float) -> tuple[float | None, float | None, float]:
    """(first time on ``law`` in [a, b), start of the last segment there if it is ``law``, time on it)."""
    inside = segs[(segs[:, 1] > a) & (segs[:, 0] < b)]
    on = inside[inside[:, 2] == law]
    first = max(on[0, 0], a) - a if len(on) else None
    held = max(inside[-1, 0], a) - a if len(inside) and inside[-1, 2] == law else None
    time_on = float(np.sum(np.clip(on[:, 1], a, b) - np.clip(on[:, 0], a, b))) if len(on) else 0.0
    return first, held, time_on


def _segments_from_changes(changes, t_end: float) -> np.ndarray:
    starts = np.array([a for a, _ in changes], dtype=float)
    ends = np.append(starts[1:], t_end)
    return np.column_stack([starts, ends, [k for _, k in changes]]).astype(float)


def window_table(rec: Recording, bank: list[str], segs: np.ndarray) -> list[dict]:
    """Per window of the known true schedule, the detection delays (empty without truth)."""
    t_end = float(rec.t[-1])
    recorded = _segments_from_changes(rec.recorded_law, t_end) if rec.recorded_law else None
    out = []
    for i, (a, label) in enumerate(rec.truth):
        b = rec.truth[i + 1][0] if i + 1 < len(rec.truth) else t_end
        if b <= a:
            continue
        law = bank.index(label) + 1 if label in bank else 0
        first, held, on = _held_from(segs, law, a, b)
        inside = segs[(segs[:, 1] > a) & (segs[:, 0] < b)]
        times = {int(k): float(np.sum((np.clip(inside[:, 1], a, b) - np.clip(inside[:, 0], a, b))[inside[:, 2] == k]))
                 for k in np.unique(inside[:, 2])}
        w = {"window": i + 1, "start": a, "end": b, "true_pattern": label, "true_law": law,
             "identified_law": max(times, key=times.__getitem__) if times else None,
             "time_to_true_law": first, "time_to_hold_true_law": held, "share_on_true_law": on / (b - a),
             "switches": int(np.sum((segs[1:, 0] >= a) & (segs[1:, 0] < b)))}
        if recorded is not None:
            r_first, r_held, r_on = _held_from(recorded, law, a, b)
            w.update(recorded_time_to_true_law=r_first, recorded_time_to_hold_true_law=r_held,
                     recorded_share_on_true_law=r_on / (b - a))
        out.append(w)
    return out


def diagnose(rec: Recording, sc: Scenario, log=None) -> Diagnosis:
    """Run the monitor of scenario ``sc`` (its model, bank, [monitor], [switching], [parameters])
    offline on ``rec``."""
    bank = [b.label for b in sc.bank]
    ms = MonitorStructure(sc.model, tuple(b.sigma for b in sc.bank), sc.monitor.name)
    t0 = time.perf_counter()
    run = run_monitor(ms, MonitorSettings.from_scenario(sc), rec.q, rec.eta, rec.u, rec.t, log=log)
    elapsed = time.perf_counter() - t0
    segs = segments_of(rec.t, run)
    return Diagnosis(rec, sc, bank, run, segs, window_table(rec, bank, segs), elapsed)
