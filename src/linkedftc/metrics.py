"""Per-failure-window metrics of a closed-loop run (tracking, identification, torques).

The applied law is known exactly between switches (the loop records every switch), so the
identification metrics are exact; error and torque statistics use the logged samples.
"""

from __future__ import annotations

import numpy as np

#: Time after a failure from which the share of time on the true law is also reported.
SETTLE_TIME = 2.0


def law_segments(events: np.ndarray, steps: int, dt: float, first_law: int = 1) -> np.ndarray:
    """Rows (t_start, t_end, law) of the applied law (1-based) over [0, steps * dt)."""
    starts = np.concatenate([[0], events[:, 0]]) * dt if len(events) else np.array([0.0])
    laws = np.concatenate([[first_law], events[:, 1] + 1]) if len(events) else np.array([first_law])
    ends = np.concatenate([starts[1:], [steps * dt]])
    return np.column_stack([starts, ends, laws])


def _time_on(segs: np.ndarray, law: int, a: float, b: float) -> float:
    lo, hi = np.clip(segs[:, 0], a, b), np.clip(segs[:, 1], a, b)
    return float(np.sum((hi - lo) * (segs[:, 2] == law)))


def window_metrics(res) -> list[dict]:
    """One dict per failure window [t_i, t_{i+1}) of the true schedule (clipped to the run)."""
    sc = res.scenario
    t_end = res.steps * sc.dt
    segs = law_segments(res.events, res.steps, sc.dt)
    out = []
    for i, f in enumerate(sc.failures):
        a = f.time
        b = min(sc.failures[i + 1].time if i + 1 < len(sc.failures) else sc.duration, t_end)
        if a >= b:
            break
        true_law = res.bank_index[i]
        rows = (res.t >= a) & (res.t < b)
        err = res.errors[rows]
        inside = segs[(segs[:, 1] > a) & (segs[:, 0] < b)]
        first = inside[inside[:, 2] == true_law]
        t_first = max(first[0, 0], a) - a if len(first) else None
        t_held = max(inside[-1, 0], a) - a if len(inside) and inside[-1, 2] == true_law else None
        times = {int(law): _time_on(segs, law, a, b) for law in np.unique(inside[:, 2])}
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
            "n_switches": int(np.sum((res.events[:, 0] * sc.dt >= a) & (res.events[:, 0] * sc.dt < b)))
            if len(res.events) else 0,
            "time_to_true_law": t_first,
            "time_to_hold_true_law": t_held,
            "share_on_true_law": _time_on(segs, true_law, a, b) / (b - a),
            "share_on_true_law_after_settle": _time_on(segs, true_law, settle, b) / (b - settle)
            if b > settle else None,
            "share_on_admissible_law": sum(_time_on(segs, k, a, b) for k in admissible) / (b - a),
            "dominant_law": max(times, key=times.get) if times else None,
        }
        for j, name in enumerate(("x", "y", "theta")):
            e = err[:, j] if len(err) else np.array([np.nan])
            w[f"max_abs_e_{name}"] = float(np.nanmax(np.abs(e)))
            w[f"rms_e_{name}"] = float(np.sqrt(np.nanmean(e**2)))
            w[f"final_e_{name}"] = float(e[-1])
        tau = np.abs(res.tau[rows]) if rows.any() else np.full((1, 4), np.nan)
        for j, wheel in enumerate(("1r", "1l", "2r", "2l")):
            w[f"peak_tau_{wheel}"] = float(np.nanmax(tau[:, j]))
        out.append(w)
    return out


def dominant_sequence(windows: list[dict]) -> str:
    """The dominant law of each window, consecutive repeats merged: e.g. "1->2->3->4->5"."""
    seq: list[int] = []
    for w in windows:
        if w["dominant_law"] is not None and (not seq or seq[-1] != w["dominant_law"]):
            seq.append(w["dominant_law"])
    return "->".join(map(str, seq))
