"""Per-failure-window metrics of a closed-loop run (tracking, identification, torques).

The applied law is known exactly between switches (the loop records every switch), so the
identification metrics are exact; error and torque statistics use the logged samples.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np

from ..scenarios.faults import describe as describe_faults

if TYPE_CHECKING:
    from ..outputs.result import SimulationResult

#: Time after a failure from which the share of time on the true law is also reported.
SETTLE_TIME = 2.0
#: The shortest final stretch on the true law that counts as holding it (clipped to half the
#: window): a law that comes back 10 ms before the next failure by chance was never held.
HOLD_MIN = 1.0


def law_segments(events: np.ndarray, steps: int, dt: float, first_law: int = 1) -> np.ndarray:
    """Rows (t_start, t_end, law) of the applied law (1-based) over [0, steps * dt)."""
    starts = np.concatenate([[0], events[:, 0]]) * dt if len(events) else np.array([0.0])
    laws = np.concatenate([[first_law], events[:, 1] + 1]) if len(events) else np.array([first_law])
    ends = np.concatenate([starts[1:], [steps * dt]])
    return np.column_stack([starts, ends, laws])


def hold_time(inside: np.ndarray, true_law: int, a: float, b: float) -> float | None:
    """The time from ``a`` to the last switch onto ``true_law`` in the window [a, b), after which it
    stays in force to ``b`` for at least :data:`HOLD_MIN` (clipped to half the window); None when
    it never holds.  ``inside``: the rows (t_start, t_end, law) of :func:`law_segments` that meet
    the window, in time order."""
    t_held = max(inside[-1, 0], a) - a if len(inside) and inside[-1, 2] == true_law else None
    if t_held is not None and (b - a) - t_held < min(HOLD_MIN, (b - a) / 2):
        return None  # back on the true law only at the very end: never held
    return t_held


def _time_on(segs: np.ndarray, law: int, a: float, b: float) -> float:
    lo, hi = np.clip(segs[:, 0], a, b), np.clip(segs[:, 1], a, b)
    return float(np.sum((hi - lo) * (segs[:, 2] == law)))


def time_on_laws(segs: np.ndarray, laws: Iterable[int], a: float, b: float) -> float:
    """The time in [a, b) that any of ``laws`` (1-based) was in force, from rows (t_start, t_end, law)."""
    lo, hi = np.clip(segs[:, 0], a, b), np.clip(segs[:, 1], a, b)
    return float(np.sum((hi - lo) * np.isin(segs[:, 2], list(laws))))


class _TimeOn:
    """``_time_on(segs, law, a, b)``, the same floats, at a fraction of the cost.

    :func:`_time_on` sums ``(clip(end) - clip(start)) * (law == k)`` over every segment; a
    segment that does not meet (a, b) gives an exact +0.0.  Where the segments are sorted
    (those of :func:`law_segments` are), the terms are computed only on the contiguous rows
    that meet (a, b), written into an array of zeros of the full length and summed there with
    ``np.sum``: the same terms in the same places, so the same pairwise sum.  Unsorted
    segments fall back to :func:`_time_on`.
    """

    def __init__(self, segs: np.ndarray):
        self.segs = segs
        self.sums: dict[Any, Any] = {}
        self.spans: dict[Any, Any] = {}
        self.sorted = _is_sorted(segs[:, 0]) and _is_sorted(segs[:, 1])
        self.zeros = np.zeros(len(segs))

    def meet(self, a: float, b: float) -> slice | np.ndarray:
        """The segments that meet (a, b): end > a and start < b (a slice where sorted)."""
        if self.sorted:
            return slice(int(np.searchsorted(self.segs[:, 1], a, side="right")),
                         int(np.searchsorted(self.segs[:, 0], b, side="left")))
        return (self.segs[:, 1] > a) & (self.segs[:, 0] < b)

    def __call__(self, law: int, a: float, b: float) -> float:
        key = (law, a, b)
        if key not in self.sums:
            if not self.sorted:
                self.sums[key] = _time_on(self.segs, law, a, b)
                return float(self.sums[key])
            if (a, b) not in self.spans:
                m = self.meet(a, b)
                s = self.segs[m]
                self.spans[a, b] = m, np.clip(s[:, 1], a, b) - np.clip(s[:, 0], a, b), s[:, 2]
            m, span, laws = self.spans[a, b]
            self.zeros[m] = span * (laws == law)
            self.sums[key] = float(np.sum(self.zeros))
            self.zeros[m] = 0.0
        return float(self.sums[key])


def _rows_in(sorted_: bool, values: np.ndarray, a: float, b: float) -> slice | np.ndarray:
    """The entries with a <= value < b: a slice where ``values`` is sorted (a run's log
    times and switch times always are), else a mask (the same entries)."""
    if sorted_:
        return slice(int(np.searchsorted(values, a, side="left")), int(np.searchsorted(values, b, side="left")))
    return (values >= a) & (values < b)


def _count(rows: slice | np.ndarray) -> int:
    return rows.stop - rows.start if isinstance(rows, slice) else int(np.sum(rows))


def _is_sorted(values: np.ndarray) -> bool:
    return bool(np.all(values[1:] >= values[:-1]))


def peak_key(wheel: str) -> str:
    """The metric of a window that holds the peak |torque| of ``wheel``: ``peak_tau_1r``."""
    return f"peak_tau_{wheel}"


def window_metrics(res: SimulationResult) -> list[dict[str, Any]]:
    """One dict per failure window [t_i, t_{i+1}) of the true schedule (clipped to the run)."""
    sc = res.scenario
    t_end = res.steps * sc.dt
    segs = law_segments(res.events, res.steps, sc.dt)
    time_on = _TimeOn(segs)
    t, taus, wheels = res.t, res.tau, res.structure.chain.wheels
    switch_t = res.events[:, 0] * sc.dt
    t_sorted, switch_sorted = _is_sorted(t), _is_sorted(switch_t)
    laws = segs[:, 2].astype(np.int64)
    out = []
    for i, f in enumerate(sc.failures):
        a = f.time
        b = min(sc.failures[i + 1].time if i + 1 < len(sc.failures) else sc.duration, t_end)
        if a >= b:
            break
        true_law = res.bank_index[i]
        rows = _rows_in(t_sorted, t, a, b)
        err = res.errors_at(rows)
        meet = time_on.meet(a, b)
        inside, inside_laws = segs[meet], laws[meet]
        first = inside[inside_laws == true_law]
        t_first = max(first[0, 0], a) - a if len(first) else None
        t_held = hold_time(inside, true_law, a, b)
        # the laws applied in the window, ascending (as np.unique(inside[:, 2]))
        present = np.flatnonzero(np.bincount(inside_laws)) if len(inside) else np.array([], dtype=np.int64)
        times = {int(law): time_on(int(law), a, b) for law in present}
        settle = min(a + SETTLE_TIME, b)
        # A law is admissible when it drives only motors that work (sigma_k <= sigma_true): it
        # then acts as designed even if it is not the true one (the proof of Theorem 1).
        admissible = [k + 1 for k, p in enumerate(sc.bank)
                      if all(s <= t for s, t in zip(p.sigma, f.pattern.sigma, strict=True))]
        w = {
            "window": i + 1,
            "start": a,
            "end": b,
            "true_pattern": f.pattern.label,
            "true_law": true_law,
            "n_switches": _count(_rows_in(switch_sorted, switch_t, a, b)) if len(res.events) else 0,
            "time_to_true_law": t_first,
            "time_to_hold_true_law": t_held,
            "share_on_true_law": time_on(true_law, a, b) / (b - a),
            "share_on_true_law_after_settle": time_on(true_law, settle, b) / (b - settle)
            if b > settle else None,
            "share_on_admissible_law": sum(time_on(k, a, b) for k in admissible) / (b - a),
            "dominant_law": max(times, key=times.__getitem__) if times else None,
        }
        if f.effectiveness or f.stuck:  # issue 10: a partial fault beside the 0/1 pattern
            w["partial_faults"] = describe_faults(f.effectiveness, f.stuck)
        for j, name in enumerate(("x", "y", "theta")):
            e = err[:, j] if len(err) else np.array([np.nan])
            w[f"max_abs_e_{name}"] = float(np.nanmax(np.abs(e)))
            w[f"rms_e_{name}"] = float(np.sqrt(np.nanmean(e**2)))
            w[f"final_e_{name}"] = float(e[-1])
        tau = np.abs(taus[rows]) if len(err) else np.full((1, len(wheels)), np.nan)
        for j, wheel in enumerate(wheels):
            w[peak_key(wheel)] = float(np.nanmax(tau[:, j]))
        out.append(w)
    return out


def dominant_sequence(windows: list[dict[str, Any]]) -> str:
    """The dominant law of each window, consecutive repeats merged: e.g. "1->2->3->4->5"."""
    seq: list[int] = []
    for w in windows:
        if w["dominant_law"] is not None and (not seq or seq[-1] != w["dominant_law"]):
            seq.append(w["dominant_law"])
    return "->".join(map(str, seq))
