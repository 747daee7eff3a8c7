"""The lane loop (loop/lanes.py, lane_loop.py, runs/lane_simulation.py) against the scalar loop.

Each run of a lane batch must give the scalar loop's results: bit for bit with exact math
(the same IEEE operations, libm per lane), within the stated bound with vector libm; runs that
stop early (jackknife, a non-finite state) or are shorter leave the others undisturbed.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from linkedftc.errors import UsageError
from linkedftc.loop.lane_loop import get_lane_loop, lane_key, lane_target
from linkedftc.loop.lanes import LaneUnsupported, emit_lane_step
from linkedftc.runs.lane_simulation import simulate_lanes
from linkedftc.runs.simulation import simulate
from linkedftc.scenarios.loop_inputs import loop_structure
from linkedftc.scenarios.scenario import load_scenario

#: 25 000 steps: the lanes cross a chunk boundary (CHUNK_STEPS = 20 000).
DURATION = 25.0
#: Vector libm (libmvec sin, cos: a few ulp from libm) against the scalar loop: every logged
#: value within this, relative to max(1, |value|) (measured below 1e-12 over whole 500-s paper
#: runs, docs/choices.md), and the same switching events and stops.
VECTOR_BOUND = 1e-9


@pytest.fixture(scope="module")
def paper_runs():
    """Eight lanes: seeds, a gain, a jackknife at step 5, a non-finite state, a shorter run."""
    base = load_scenario("paper").with_overrides({"duration": DURATION})
    scs = [base.with_overrides({"noise.seed": s}) for s in (1, 2, 3)]
    scs += [base.with_overrides({"gains.k1": 2.0}), base.with_overrides({"gains.k1": 1e4}),
            base.with_overrides({"switching.gamma": 1e5}), base.with_overrides({"duration": 7.5}),
            base.with_overrides({"noise.seed": 4})]
    return scs, [simulate(sc, progress=False) for sc in scs]


def _same(a, b) -> bool:
    return (a.steps == b.steps and a.status == b.status and a.t_fail == b.t_fail
            and np.array_equal(a.logs, b.logs) and np.array_equal(a.events, b.events) and a.windows == b.windows)


def test_exact_lanes_equal_the_scalar_loop_bit_for_bit(paper_runs):
    scs, ref = paper_runs
    loop = get_lane_loop(loop_structure(scs[0]), "exact")
    assert loop is not None and loop.width >= 2
    scs, ref = scs[:loop.width], ref[:loop.width]
    assert {r.status for r in ref} >= {0} and (loop.width < 8 or {r.status for r in ref} == {0, 1, 2})
    out = simulate_lanes(scs, loop)
    for a, b in zip(ref, out, strict=True):
        assert _same(a, b), (a.scenario.name, a.status, b.status, a.steps, b.steps)


def test_vector_libm_lanes_stay_within_the_bound(paper_runs):
    scs, ref = paper_runs
    loop = get_lane_loop(loop_structure(scs[0]), "vector")
    scs, ref = scs[:loop.width], ref[:loop.width]
    out = simulate_lanes(scs, loop)
    for a, b in zip(ref, out, strict=True):
        assert (a.steps, a.status) == (b.steps, b.status) and np.array_equal(a.events, b.events)
        assert a.logs.shape == b.logs.shape
        assert np.max(np.abs(a.logs - b.logs) / np.maximum(1.0, np.abs(a.logs)), initial=0.0) <= VECTOR_BOUND


def test_fewer_runs_than_lanes_and_a_lone_lane(paper_runs):
    scs, ref = paper_runs
    loop = get_lane_loop(loop_structure(scs[0]), "exact")
    (one,) = simulate_lanes([scs[6]], loop)
    assert _same(one, ref[6])
    with pytest.raises(ValueError, match="share the loop structure"):
        simulate_lanes([scs[0], scs[0].with_overrides({"logging.interval": 0.02})], loop)


def test_emitter_refuses_what_it_cannot_reproduce():
    x = ca.MX.sym("x")
    with pytest.raises(LaneUnsupported, match="not an SX function"):
        emit_lane_step(ca.Function("f", [x], [x * 2]), 4)
    s = ca.SX.sym("s")
    c = emit_lane_step(ca.Function("g", [s], [ca.if_else(s < 1, ca.sin(s), ca.fabs(s))]), 4)
    assert "LF_MAP1(sin, " in c and "LF_ABS_MASK" in c


def test_the_key_covers_the_instruction_set(monkeypatch):
    """A library is keyed on the lane width, -march and the math: never loaded for another CPU."""
    st = loop_structure(load_scenario("paper"))
    monkeypatch.setenv("LINKEDFTC_LANE_ISA", "base")
    base = lane_target()
    assert base.width == 2 and base.march is None
    keys = {lane_key(st, "cc", base), lane_key(st, "cc", lane_target("vector"))}
    monkeypatch.delenv("LINKEDFTC_LANE_ISA")
    best = lane_target()
    keys.add(lane_key(st, "cc", best))
    assert len(keys) == (2 if best.isa == "base" else 3)
    monkeypatch.setenv("LINKEDFTC_LANE_ISA", "v9")
    with pytest.raises(UsageError, match="LINKEDFTC_LANE_ISA='v9'"):
        lane_target()
