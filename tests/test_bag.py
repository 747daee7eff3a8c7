"""The ROS 2 bag of a run (logs/bag_writer.py), read back with rosbags: every topic's count,
order, stamps and values against trajectory.npz, the frames, and the diagnostics."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

import linkedftc
from linkedftc.logs import topics as T
from linkedftc.logs.bag_writer import export_bag
from linkedftc.outputs.drawing import points_at
from linkedftc.outputs.run_reader import read_run
from linkedftc.scenarios.loop_inputs import input_stream

rosbag2 = pytest.importorskip("rosbags.rosbag2")
typesys = pytest.importorskip("rosbags.typesys")


@pytest.fixture(scope="module")
def run_and_bag(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bag")
    sc = linkedftc.load_scenario("paper").with_overrides(
        {"duration": 105.0, "monitor.name": "memory", "logging.commanded": True})
    linkedftc.simulate(sc, progress=False).save(tmp / "run", plots=False)
    bag = export_bag(tmp / "run", tmp / "run.bag")
    return read_run(tmp / "run"), bag


@pytest.fixture(scope="module")
def parsed(run_and_bag):
    return _messages(run_and_bag[1])


def _messages(bag):
    ts = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
    out: dict[str, list] = {}
    with rosbag2.Reader(bag) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        for c, stamp, raw in r.messages():
            out.setdefault(c.topic, []).append((stamp, ts.deserialize_cdr(raw, c.msgtype)))
    return types, out


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def test_the_bag_is_mcap_with_the_documented_topics(run_and_bag, parsed):
    run, bag = run_and_bag
    assert len(list(bag.glob("*.mcap"))) == 1 and (bag / "metadata.yaml").is_file()
    types, _ = parsed
    assert types == {T.odom_topic(1): T.ODOM, T.odom_topic(2): T.ODOM,
                     T.joint_states_topic(1): T.JOINT_STATES, T.joint_states_topic(2): T.JOINT_STATES,
                     T.joint_commands_topic(1): T.JOINT_COMMANDS, T.joint_commands_topic(2): T.JOINT_COMMANDS,
                     T.REFERENCE_TOPIC: T.POSE, T.DIAGNOSTICS_TOPIC: T.DIAGNOSTICS}


def test_every_topic_matches_the_trajectory(run_and_bag, parsed):
    run, bag = run_and_bag
    _, msgs = parsed
    c = dict(run.columns)
    n, t_ns = len(c["t"]), np.rint(c["t"] * 1e9).astype(np.int64)
    # Odometry is what the sensors gave: the logged state plus the run's noise, drawn again.
    sc = run.load_scenario()
    steps = np.rint(c["t"] / sc.dt).astype(np.int64)
    noise = input_stream(sc).next(0, int(steps[-1]) + 1)[steps, :6]
    assert np.abs(noise).max() > 0.05
    for j, k in enumerate(("x", "y", "theta2", "theta1", "v2", "omega1")):
        c[k] = c[k] + noise[:, j]
    q = np.column_stack([c[k] for k in ("x", "y", "theta2", "theta1")])
    _, xy = points_at("nominal", q, list(run.scenario["parameters"].values()))
    p = run.scenario["parameters"]
    for topic in (T.odom_topic(1), T.odom_topic(2), T.joint_states_topic(1), T.joint_commands_topic(2),
                  T.REFERENCE_TOPIC):
        stamps = np.array([s for s, _ in msgs[topic]])
        assert len(stamps) == n, topic
        np.testing.assert_array_equal(stamps, t_ns)  # in order, one per row, bag time = header time
        np.testing.assert_array_equal([_stamp(m) for _, m in msgs[topic]], t_ns)
    for robot, point, heading in ((1, "P1", "theta1"), (2, "P2", "theta2")):
        odo = [m for _, m in msgs[T.odom_topic(robot)]]
        assert {m.header.frame_id for m in odo} == {"odom"}
        assert {m.child_frame_id for m in odo} == {f"robot{robot}/base_link"}
        pos = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in odo])
        np.testing.assert_allclose(pos, xy[:, ("P1", "C1", "P2").index(point)], atol=1e-12)
        yaw = np.array([2 * np.arctan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w) for m in odo])
        np.testing.assert_allclose(np.angle(np.exp(1j * (yaw - c[heading]))), 0, atol=1e-12)
        v = np.array([m.twist.twist.linear.x for m in odo])
        w = np.array([m.twist.twist.angular.z for m in odo])
        if robot == 2:
            np.testing.assert_allclose(v, c["v2"], atol=1e-12)  # v_2 through P2's Jacobian: eta[0] to rounding
        else:
            np.testing.assert_allclose(w, c["omega1"], atol=1e-12)
        js = [m for _, m in msgs[T.joint_states_topic(robot)]]
        cmd = [m for _, m in msgs[T.joint_commands_topic(robot)]]
        wheels = (f"{robot}r", f"{robot}l")
        assert all(list(m.name) == [f"wheel_{x}" for x in wheels] for m in js + cmd)
        tau, u = (np.column_stack([c[f"{k}_{x}"] for x in wheels]) for k in ("tau", "u"))
        np.testing.assert_array_equal(np.array([m.effort for m in js]), tau)  # delivered
        np.testing.assert_array_equal(np.array([m.effort for m in cmd]), u)  # commanded
        speed = np.array([m.velocity for m in js])
        b, r = p[f"b{robot}"], p[f"r{robot}"]
        np.testing.assert_allclose(speed[:, 0] * r, v + b * w, atol=1e-9)
        np.testing.assert_allclose(speed[:, 1] * r, v - b * w, atol=1e-9)
    # Robot 1's speed along its heading is what its hinge point moves at (no side slip).
    ref = [m for _, m in msgs[T.REFERENCE_TOPIC]]
    np.testing.assert_array_equal([m.pose.position.x for m in ref], c["x_d"])
    np.testing.assert_array_equal([m.pose.position.y for m in ref], c["y_d"])


def test_diagnostics_carry_the_true_pattern_and_every_switch(run_and_bag, parsed):
    run, bag = run_and_bag
    _, msgs = parsed
    diag = msgs[T.DIAGNOSTICS_TOPIC]
    stamps = [s for s, _ in diag]
    assert stamps == sorted(stamps) and stamps[0] == 0
    true = {}
    law = []
    for s, m in diag:
        st = {x.name: x for x in m.status}
        true[s] = st[T.TRUE_PATTERN].message
        law.append((s, int(dict((kv.key, kv.value) for kv in st[T.ACTIVE_LAW].values)["law"])))
    changes = [(s, p) for i, (s, p) in enumerate(sorted(true.items())) if i == 0 or p != sorted(true.items())[i - 1][1]]
    assert changes == [(0, "1111"), (100 * 10**9, "0111")]
    seg = run.law_segments()
    expected = [(int(round(a * 1e9)), int(k)) for i, (a, _, k) in enumerate(seg) if i == 0 or k != seg[i - 1][2]]
    got = [x for i, x in enumerate(law) if i == 0 or x[1] != law[i - 1][1]]
    assert got == expected and len(expected) >= 2  # the switch to law 2 after the failure at 100 s


def test_a_run_without_commanded_torques_has_no_command_topic(run_and_bag, tmp_path):
    run, _ = run_and_bag
    sc = linkedftc.load_scenario("paper-noise-free").with_overrides({"duration": 2.0})
    linkedftc.simulate(sc, progress=False).save(tmp_path / "run", plots=False)
    types, msgs = _messages(export_bag(tmp_path / "run", tmp_path / "b"))
    assert T.joint_commands_topic(1) not in types and len(msgs[T.odom_topic(1)]) == 200


@pytest.mark.skipif(shutil.which("mcap") is None,
                    reason="the mcap CLI (a Go binary, not the pip library `mcap`) is not installed")
def test_mcap_info_reads_the_bag(run_and_bag):
    _, bag = run_and_bag
    out = subprocess.run(["mcap", "info", str(next(bag.glob("*.mcap")))], capture_output=True, text=True)
    assert out.returncode == 0 and "/robot1/odom" in out.stdout
