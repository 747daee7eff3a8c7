"""The run's work outside the C loop stays exact: the per-step inputs (noise stream, true
pattern) written chunk by chunk into reused buffers, filled by a thread while the loop runs,
and the per-window metrics computed on the rows of each window, all equal, bit for bit, the
direct formulas (one draw of the whole stream, ``true_pattern_at`` of every step time, and
boolean masks over every row and segment)."""

from __future__ import annotations

import concurrent.futures as cf
import json

import numpy as np
import pytest

import linkedftc.runs.simulation as simulate_module
from linkedftc.loop.input_stream import InputStream
from linkedftc.outputs.metrics import HOLD_MIN, SETTLE_TIME, _time_on, law_segments, window_metrics
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.loop_inputs import input_stream, loop_structure
from linkedftc.scenarios.scenario import load_scenario, load_scenario_dict, true_pattern_at


def _reference_inputs(sc, n: int) -> np.ndarray:
    """U of steps 0 .. n - 1 in one piece: one draw of the whole noise stream, scaled, and
    the true pattern of every step time (the formulas InputStream must reproduce)."""
    st = loop_structure(sc)
    U, n_noise = np.empty((n, st.n_u)), st.n_noise
    rng = np.random.default_rng(sc.noise.seed)
    U[:, :n_noise] = rng.standard_normal((n, n_noise)) * np.asarray(sc.noise.std, dtype=float)
    sigmas = np.array([f.pattern.sigma for f in sc.failures], dtype=float)
    U[:, st.u_layout["sigma"]] = sigmas[true_pattern_at(sc, np.arange(n) * sc.dt)]
    return U


def _odd_grid():
    """dt = 3 ms with failure times off the step grid, one a hair after a step time."""
    return load_scenario("paper").with_overrides({
        "duration": 1.998, "dt": 0.003, "logging.interval": 0.003, "failures[1].time": 0.3,
        "failures[2].time": 0.7, "failures[3].time": 1.0000000001, "failures[4].time": 1.4})


@pytest.mark.parametrize("make", [lambda: load_scenario("paper").with_overrides({"duration": 120.0}), _odd_grid],
                         ids=["paper", "odd-grid"])
def test_chunks_of_any_size_equal_one_draw(make):
    sc = make()
    n = round(sc.duration / sc.dt)
    ref = _reference_inputs(sc, n)
    stream, parts, i0 = input_stream(sc), [], 0
    buffer = np.full((20000, loop_structure(sc).n_u), np.nan)  # reused, as simulate does
    for size in (1, 7, 20000, 3, 20000, 20000, 20000, 20000, 20000):
        size = min(size, n - i0)
        if size <= 0:
            break
        parts.append(stream.fill(buffer[:size], i0).copy() if size == 20000 else stream.next(i0, size))
        i0 += size
    if i0 < n:
        parts.append(stream.next(i0, n - i0))
    got = np.vstack(parts)
    assert got.shape == ref.shape
    assert got.tobytes() == ref.tobytes()  # bit for bit, signed zeros included


@pytest.mark.parametrize("dt", [0.001, 0.003, 0.0007, 0.01, 0.01 / 3])
def test_first_steps_of_the_windows_agree_with_true_pattern_at(dt):
    base = load_scenario("paper-noise-free").to_dict()
    times = [0.0, 0.3, 0.7, 1.0000000001, 2.0 - 1e-12, 2.1, 50 * dt, 77 * dt + 1e-10, 1e6]
    for k in range(1, len(times)):
        data = dict(base, duration=round(3.0 / dt) * dt, dt=dt, logging={"interval": dt},
                    failures=[{"time": 0.0, "pattern": "1111"}, {"time": times[k], "pattern": "0111"}])
        sc = load_scenario_dict(data, "grid")
        n = round(sc.duration / sc.dt)
        want = true_pattern_at(sc, np.arange(n) * sc.dt)
        starts = InputStream.first_steps([f.time for f in sc.failures], sc.dt)
        got = np.searchsorted(starts, np.arange(n), side="right") - 1
        assert np.array_equal(np.clip(got, 0, None), want), times[k]


def test_noise_free_stream_draws_nothing():
    sc = load_scenario("paper-noise-free").with_overrides({"duration": 3.0})
    stream = input_stream(sc)
    state = stream.rng.bit_generator.state
    U = stream.next(0, 3000)
    assert stream.rng.bit_generator.state == state
    n_noise = loop_structure(sc).n_noise
    assert not U[:, :n_noise].any()
    assert np.array_equal(U[:, n_noise:], _reference_inputs(sc, 3000)[:, n_noise:])


class _SerialExecutor:
    """An executor that runs each task at once, in the caller's thread."""

    def __init__(self, *args, **kwargs):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def submit(self, fn, *args):
        future = cf.Future()
        future.set_result(fn(*args))
        return future


def test_prefetch_thread_changes_nothing(monkeypatch):
    sc = load_scenario("paper").with_overrides({"duration": 3.0})
    monkeypatch.setattr(simulate_module, "CHUNK_STEPS", 700)
    threaded = simulate(sc, progress=False)
    monkeypatch.setattr(simulate_module, "ThreadPoolExecutor", _SerialExecutor)
    serial = simulate(sc, progress=False)
    assert threaded.logs.tobytes() == serial.logs.tobytes()
    assert np.array_equal(threaded.events, serial.events)
    assert json.dumps(threaded.windows) == json.dumps(serial.windows)


# ------------------------------------------------------------------------------ window metrics


def _held(inside: np.ndarray, true_law: int, a: float, b: float) -> float | None:
    """When the final stretch on the true law began, if it lasts HOLD_MIN (half a short window)."""
    if not len(inside) or inside[-1, 2] != true_law:
        return None
    start = max(inside[-1, 0], a) - a
    return start if (b - a) - start >= min(HOLD_MIN, (b - a) / 2) else None


def _reference_window_metrics(res) -> list[dict]:
    """The per-window metrics with boolean masks over every row and every segment."""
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
        times = {int(law): _time_on(segs, law, a, b) for law in np.unique(inside[:, 2])}
        settle = min(a + SETTLE_TIME, b)
        admissible = [k + 1 for k, p in enumerate(sc.bank)
                      if all(s <= t for s, t in zip(p.sigma, f.pattern.sigma, strict=True))]
        w = {
            "window": i + 1, "start": a, "end": b, "true_pattern": f.pattern.label, "true_law": true_law,
            "n_switches": int(np.sum((res.events[:, 0] * sc.dt >= a) & (res.events[:, 0] * sc.dt < b)))
            if len(res.events) else 0,
            "time_to_true_law": max(first[0, 0], a) - a if len(first) else None,
            "time_to_hold_true_law": _held(inside, true_law, a, b),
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
        wheels = res.structure.chain.wheels
        tau = np.abs(res.tau[rows]) if rows.any() else np.full((1, len(wheels)), np.nan)
        for j, wheel in enumerate(wheels):
            w[f"peak_tau_{wheel}"] = float(np.nanmax(tau[:, j]))
        out.append(w)
    return out


def _chattering():
    """The paper at 20 s with a failure every 4 s: thousands of switches in every window."""
    return load_scenario("paper").with_overrides({
        "duration": 20.0, "failures[1].time": 4.0, "failures[2].time": 8.0, "failures[3].time": 12.0,
        "failures[4].time": 16.0})


def _diverging():
    data = load_scenario("paper-noise-free").to_dict()
    data.update(duration=60.0, allow_noncompensable=True,
                failures=[{"time": 0.0, "pattern": "1111"}, {"time": 1.0, "pattern": "0011"}])
    return load_scenario_dict(data, "diverging")


@pytest.mark.parametrize("make", [_chattering, _odd_grid, _diverging,
                                  lambda: load_scenario("paper-noise-free").with_overrides({"duration": 30.0})],
                         ids=["chattering", "odd-grid", "diverging", "noise-free"])
def test_window_metrics_equal_the_masked_formulas(make):
    res = simulate(make(), progress=False)
    want = _reference_window_metrics(res)
    assert json.dumps(window_metrics(res)) == json.dumps(want)  # every float to the last bit
    assert json.dumps(res.windows) == json.dumps(want)
