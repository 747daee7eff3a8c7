"""`linkedftc diagnose BAG`: bags written by `simulate --bag` / `export bag`, then damaged as
real recordings are (messages dropped, stamps jittered, a topic's clock offset, topics renamed),
rewritten with rosbags; and the bags it refuses with one line."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

import linkedftc
from linkedftc.cli import main
from linkedftc.logs.bag_writer import export_bag

rosbag2 = pytest.importorskip("rosbags.rosbag2")
typesys = pytest.importorskip("rosbags.typesys")

#: The paper's first two windows, the failure at 8 s (logged at the controller's rate).
SHORT = {"duration": 12.0, "monitor.name": "memory", "logging.commanded": True, "logging.interval": 0.001,
         "failures[1].time": 8.0, "failures[2].time": 20.0, "failures[3].time": 30.0, "failures[4].time": 40.0}


def rewrite(src, dst, rng, *, drop=0.0, jitter=0.0, offsets=None, rename=None, extra_robot=False, swap=None,
            storage=None, thin=1, scale_w=None):
    """Copy bag ``src`` to ``dst``: each non-diagnostic message dropped with probability ``drop``, its
    header stamp moved by U(-jitter, jitter) plus ``offsets[topic]`` [s], topics renamed, robot 2's
    topics also published as robot 3's, or the stamps of messages ``swap = (topic, i)`` and i+1
    swapped; only every ``thin``-th message of a topic kept; ``scale_w = (topic, k)``: the pose's
    quaternion scaled by k (an Odometry, deserialised and serialised again).  The stamp is the header's first
    field: bytes 4-12 of the CDR message."""
    ts = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
    offsets, rename = offsets or {}, rename or {}
    with rosbag2.Reader(src) as r:
        msgs = [(c.topic, c.msgtype, t, bytes(raw)) for c, t, raw in r.messages()]
    if thin > 1:
        count: dict[str, int] = {}
        kept = []
        for m in msgs:
            count[m[0]] = count.get(m[0], -1) + 1
            if m[0] == "/diagnostics" or count[m[0]] % thin == 0:
                kept.append(m)
        msgs = kept
    if swap:
        idx = [i for i, m in enumerate(msgs) if m[0] == swap[0]][swap[1]:swap[1] + 2]
        (a, b) = idx
        ra, rb = bytearray(msgs[a][3]), bytearray(msgs[b][3])
        ra[4:12], rb[4:12] = msgs[b][3][4:12], msgs[a][3][4:12]
        msgs[a], msgs[b] = (*msgs[a][:3], bytes(ra)), (*msgs[b][:3], bytes(rb))
    if scale_w:
        for i, m in enumerate(msgs):
            if m[0] == scale_w[0]:
                msg = ts.deserialize_cdr(m[3], m[1])
                o = msg.pose.pose.orientation
                o.x, o.y, o.z, o.w = (scale_w[1] * v for v in (o.x, o.y, o.z, o.w))
                msgs[i] = (*m[:3], bytes(ts.serialize_cdr(msg, m[1])))
    w = rosbag2.Writer(dst, version=9, storage_plugin=storage or rosbag2.StoragePlugin.MCAP)
    w.open()
    conns = {}
    for topic, mtype, t, raw in msgs:
        if topic != "/diagnostics" and drop and rng.random() < drop:
            continue
        if topic != "/diagnostics" and (jitter or topic in offsets):
            sec, nsec = struct.unpack_from("<iI", raw, 4)
            ns = sec * 10**9 + nsec + int(round((rng.uniform(-jitter, jitter) + offsets.get(topic, 0.0)) * 1e9))
            raw = raw[:4] + struct.pack("<iI", *divmod(ns, 10**9)) + raw[12:]
        names = [rename.get(topic, topic)] + ([topic.replace("robot2", "robot3")] if extra_robot and "robot2" in topic
                                               else [])
        for name in names:
            if name not in conns:
                conns[name] = w.add_connection(name, mtype, typestore=ts)
            w.write(conns[name], t, raw)
    w.close()
    return dst


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bagdiag")
    sc = linkedftc.load_scenario("paper").with_overrides(SHORT)
    res = linkedftc.simulate(sc, progress=False)
    res.save(tmp / "run", plots=False)
    return res, export_bag(tmp / "run", tmp / "run.bag"), tmp


def _diagnose_json(capsys, argv) -> dict:
    assert main([*argv, "--monitor", "memory", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_a_damaged_bag_with_a_clock_offset_and_renamed_topics(short_bag, tmp_path, capsys):
    res, bag, _ = short_bag
    own = [w["time_to_hold_true_law"] for w in res.windows][:2]
    clean = _diagnose_json(capsys, ["diagnose", str(bag), "--out", str(tmp_path / "c")])
    assert [w["time_to_hold_true_law"] for w in clean["windows"]] == pytest.approx(own, abs=5e-3)
    assert [w["recorded_time_to_hold_true_law"] for w in clean["windows"]] == pytest.approx(own, abs=1e-9)
    rename = {"/robot1/odom": "/front/odom", "/robot2/joint_commands": "/rear/effort_cmd"}
    bad = rewrite(bag, tmp_path / "bad", np.random.default_rng(3), drop=0.05, jitter=1e-4,
                  offsets={"/robot1/odom": 0.25}, rename=rename)
    (tmp_path / "map.toml").write_text('[topics]\nodom = ["/front/odom", "/robot2/odom"]\n'
                                       'commands = ["/robot1/joint_commands", "/rear/effort_cmd"]\n'
                                       '[offsets]\n"/front/odom" = -0.25\n')
    s = _diagnose_json(capsys, ["diagnose", str(bad), "--mapping", str(tmp_path / "map.toml"),
                                "--out", str(tmp_path / "d")])
    got = [w["time_to_hold_true_law"] for w in s["windows"]]
    assert s["all_identified"] and got[1] <= own[1] + 0.1, (got, own)
    # The same by options, and the .mcap file alone
    mcap = next(bad.glob("*.mcap"))
    s2 = _diagnose_json(capsys, ["diagnose", str(mcap), "--odom-topics", "/front/odom,/robot2/odom",
                                 "--command-topics", "/robot1/joint_commands,/rear/effort_cmd",
                                 "--offset", "/front/odom=-0.25", "--out", str(tmp_path / "e")])
    assert [w["time_to_hold_true_law"] for w in s2["windows"]] == got
    # A bag that the fast MCAP walk does not take (SQLite storage) is read by rosbags: the same result.
    lite = rewrite(bad, tmp_path / "lite", np.random.default_rng(0), storage=rosbag2.StoragePlugin.SQLITE3)
    assert list(lite.glob("*.db3"))
    s3 = _diagnose_json(capsys, ["diagnose", str(lite), "--mapping", str(tmp_path / "map.toml"),
                                 "--out", str(tmp_path / "f")])
    assert [w["time_to_hold_true_law"] for w in s3["windows"]] == got


def _refusal(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("linkedftc diagnose: error: "), err
    return err[0]


def test_bags_that_cannot_be_diagnosed(short_bag, tmp_path, capsys):
    _, bag, tmp = short_bag
    out = str(tmp_path / "d")
    rng = np.random.default_rng(0)
    renamed = rewrite(bag, tmp_path / "r", rng, rename={"/robot2/joint_commands": "/x"}, thin=20)
    assert "no topic /robot2/joint_commands" in _refusal(capsys, ["diagnose", str(renamed), "--out", out])
    three = rewrite(bag, tmp_path / "3", rng, extra_robot=True, thin=20)
    assert "the bag has 3 robot(s) (6 wheels) where model 'nominal' has 2 (4 wheels)" in _refusal(
        capsys, ["diagnose", str(three), "--out", out])
    unsorted = rewrite(bag, tmp_path / "u", rng, swap=("/robot1/joint_commands", 100), thin=20)
    assert "topic /robot1/joint_commands: time stamps not increasing (unsorted) at sample 101" in _refusal(
        capsys, ["diagnose", str(unsorted), "--out", out])
    doubled = rewrite(bag, tmp_path / "q", rng, thin=20, scale_w=("/robot2/odom", 2.0))
    assert "topic /robot2/odom: the orientation of message 0 is not a unit quaternion (|q| = 2)" in _refusal(
        capsys, ["diagnose", str(doubled), "--out", out])
    far = rewrite(bag, tmp_path / "f", rng, offsets={"/robot1/odom": 100.0}, thin=20)
    assert "do not overlap in time" in _refusal(capsys, ["diagnose", str(far), "--out", out])
    assert "is /robot1/odom" not in _refusal(capsys, ["diagnose", str(bag), "--odom-topics", "/robot1/odom",
                                                      "--out", out])
    wrong = _refusal(capsys, ["diagnose", str(bag), "--command-topics", "/robot1/odom,/robot2/odom", "--out", out])
    assert "topic /robot1/odom is nav_msgs/msg/Odometry, not sensor_msgs/msg/JointState" in wrong
    (tmp_path / "m.toml").write_text("[topic]\n")
    assert "unknown table 'topic'" in _refusal(capsys, ["diagnose", str(bag), "--mapping", str(tmp_path / "m.toml"),
                                                        "--out", out])
    old = tmp / "old"
    sc = linkedftc.load_scenario("paper-noise-free").with_overrides({"duration": 1.0})
    linkedftc.simulate(sc, progress=False).save(old, plots=False)
    assert "no topic /robot1/joint_commands" in _refusal(
        capsys, ["diagnose", str(export_bag(old, tmp_path / "o")), "--out", out])


def test_simulate_bag_and_export_bag_commands(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["simulate", "paper", "--duration", "2", "--bag", "--no-plots", "--quiet", "--out", str(run)]) == 0
    assert (run / "bag" / "metadata.yaml").is_file() and len(list((run / "bag").glob("*.mcap"))) == 1
    assert "u_1r" in (run / "trajectory.csv").read_text().splitlines()[0]
    assert main(["export", "bag", str(run), "--out", str(tmp_path / "b")]) == 0
    assert "wrote" in capsys.readouterr().out
    assert main(["export", "bag", str(run), "--out", str(tmp_path / "b")]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["export", "bag", str(run), "--out", str(tmp_path / "b"), "--force"]) == 0
    (tmp_path / "thesis").mkdir()
    (tmp_path / "thesis" / "chapter1.tex").write_text("precious")
    assert main(["export", "bag", str(run), "--out", str(tmp_path / "thesis"), "--force"]) == 2
    assert "is not a bag" in capsys.readouterr().err and (tmp_path / "thesis" / "chapter1.tex").is_file()


@pytest.mark.slow
def test_done_when_the_paper_bag_damaged_gives_its_five_patterns(tmp_path, capsys):
    """Issue 21's done-when: `simulate paper --monitor memory --bag` (logged at 1 kHz), its bag
    with 5 % of the messages dropped, 0.1 ms of stamp jitter and a 0.25 s offset on robot 1's
    odometry, diagnosed: the five patterns, none later than the loop's slowest plus 0.1 s."""
    run = tmp_path / "run"
    assert main(["simulate", "paper", "--monitor", "memory", "--bag", "--set", "logging.interval=0.001",
                 "--no-plots", "--quiet", "--out", str(run)]) == 0
    own = [w["time_to_hold_true_law"] for w in json.loads((run / "summary.json").read_text())["windows"]]
    bad = rewrite(run / "bag", tmp_path / "bad", np.random.default_rng(7), drop=0.05, jitter=1e-4,
                  offsets={"/robot1/odom": 0.25})
    s = _diagnose_json(capsys, ["diagnose", str(bad), "--offset", "/robot1/odom=-0.25", "--out", str(tmp_path / "d")])
    got = [w["time_to_hold_true_law"] for w in s["windows"]]
    assert s["all_identified"] and [w["identified_law"] for w in s["windows"]] == [1, 2, 3, 4, 5], s["windows"]
    assert max(got) <= max(own) + 0.1, (got, own)


@pytest.mark.slow
def test_from_the_installed_wheel_in_an_empty_folder(tmp_path_factory):
    """The wheel with its `ros` extra, in a fresh venv, from an empty folder: `simulate --bag`
    of the paper (its windows shortened to 8 s, logged at 1 kHz), then `diagnose` of the bag."""
    from wheel_env import _offline, _retrying, installed_wheel

    we = installed_wheel(tmp_path_factory.mktemp("wheel"))
    python = str(we.bin / "python")
    _retrying(lambda: _offline("--python", python, "install", f"{we.wheel}[ros]"), (f"{we.wheel}[ros]",))
    here = we.empty_folder("bags")
    sets = [x for k, v in {"duration": 40, "logging.interval": 0.001,
                            **{f"failures[{i}].time": 8 * i for i in range(1, 5)}}.items()
            for x in ("--set", f"{k}={v}")]
    sim = we.run("simulate", "paper", "--monitor", "memory", "--bag", *sets, "--no-plots", "--quiet", "--out", "run",
                 cwd=here)
    assert sim.returncode == 0, sim.stderr[-2000:]
    diag = we.run("diagnose", "run/bag", "--monitor", "memory", "--json", "--out", "d", cwd=here)
    assert diag.returncode == 0, diag.stderr[-2000:]
    s = json.loads(diag.stdout)
    assert s["all_identified"] and [w["identified_law"] for w in s["windows"]] == [1, 2, 3, 4, 5]
    assert sorted(p.name for p in here.iterdir()) == ["d", "run"]
