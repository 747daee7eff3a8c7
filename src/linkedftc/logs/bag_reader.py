"""A ROS 2 bag (rosbag2: MCAP or SQLite storage, or a bare .mcap file) as a
:class:`~.recording.Recording`, read with ``rosbags``.

Topics (defaults: :mod:`.topics`, the ones ``simulate --bag`` writes) are mapped by options or
a small TOML file (:class:`BagOptions`):

    [topics]
    odom = ["/front/odom", "/rear/odom"]          # nav_msgs/Odometry, robot 1 first
    commands = ["/front/cmd", "/rear/cmd"]        # sensor_msgs/JointState, effort = commanded torque
    diagnostics = "/diagnostics"                  # optional: the true pattern (linkedftc/true_pattern)
    [offsets]                                     # seconds added to a topic's stamps (clock offsets)
    "/rear/odom" = -0.02

From robot i's odometry: its heading (the yaw of the pose's quaternion); from robot N's the
position (x, y) = P_N and v_N (twist.linear.x); from robot 1's omega_1 (twist.angular.z).  The
commands are each robot's JointState efforts, by joint name (``wheel_1r``, ...) where the names
are those, else in the order right, left.  The time of a message is its header stamp.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..model.generated import model_chain
from . import topics as T
from .cdr import decode_many, field_value
from .mcap_scan import scan_topics
from .recording import Recording, check_finite, check_stamps, truth_changes


@dataclass(frozen=True)
class BagOptions:
    """The topics to read (None: the defaults of :mod:`.topics`) and per-topic clock offsets [s]."""

    odom: tuple[str, ...] | None = None
    commands: tuple[str, ...] | None = None
    diagnostics: str | None = T.DIAGNOSTICS_TOPIC
    offsets: dict[str, float] = field(default_factory=dict)

    @classmethod
    def from_file(cls, path: Path) -> BagOptions:
        """The topic mapping and offsets of a TOML mapping file, read strictly (one line per mistake)."""
        try:
            data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise UsageError(f"mapping file {path} does not exist") from None
        except tomllib.TOMLDecodeError as exc:
            raise UsageError(f"mapping file {path}: not TOML ({exc})") from None
        unknown = set(data) - {"topics", "offsets"}
        if unknown:
            raise UsageError(f"mapping file {path}: unknown table {sorted(unknown)[0]!r}; the tables are [topics], "
                             "[offsets]")
        tp, off = data.get("topics", {}), data.get("offsets", {})
        bad = set(tp) - {"odom", "commands", "diagnostics"}
        if bad:
            raise UsageError(f"mapping file {path}: [topics] unknown key {sorted(bad)[0]!r}; the keys are odom, "
                             "commands, diagnostics")
        for k, v in off.items():
            if not isinstance(v, int | float) or isinstance(v, bool):
                raise UsageError(f"mapping file {path}: [offsets] {k!r} must be a number of seconds")
        lists = {k: tuple(tp[k]) if isinstance(tp.get(k), list) else None for k in ("odom", "commands")}
        return cls(lists["odom"], lists["commands"], tp.get("diagnostics", T.DIAGNOSTICS_TOPIC),
                   {str(k): float(v) for k, v in off.items()})


def _typestore():
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise UsageError("reading a bag needs the package rosbags: pip install 'linkedftc[ros]'") from None
    return get_typestore(Stores.ROS2_HUMBLE)


def _bag_messages(path: Path, wanted: set[str]):
    """({topic: message type} of the bag, a function: topics -> {topic: raw messages in order}).
    An uncompressed single MCAP file is walked at once (:mod:`.mcap_scan`); any other bag is read
    with rosbags."""
    _typestore()  # rosbags is needed either way (the messages are deserialised with it)
    files = [path] if path.suffix == ".mcap" else sorted(path.glob("*.mcap")) if path.is_dir() else []
    if len(files) == 1 and (fast := scan_topics(files[0], wanted)) is not None:
        out, types = fast
        return types, lambda topics: {t: out.get(t, []) for t in topics}
    from rosbags.rosbag2 import Reader

    try:
        reader = Reader(path)
        reader.open()
    except Exception as exc:  # rosbags' own errors: not a bag, damaged
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise UsageError(f"{path}: cannot be read as a ROS 2 bag ({first})") from None
    conns = {c.topic: c for c in reader.connections}

    def messages(topics):
        out = {t: [] for t in topics}
        try:
            for conn, _, raw in reader.messages(connections=[conns[t] for t in topics]):
                out[conn.topic].append(bytes(raw))
        finally:
            reader.close()
        return out

    return {t: c.msgtype for t, c in conns.items()}, messages


def _yaw(qx, qy, qz, qw):
    return np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))


def read_bag(path: Path, model: str, options: BagOptions | None = None) -> Recording:
    """The recording in bag ``path`` for ``model`` (one line naming what is missing, else)."""
    opt = options or BagOptions()
    chain = model_chain(model)
    N = len(chain.robot_parameters)
    odom = list(opt.odom or [T.odom_topic(i) for i in range(1, N + 1)])
    cmds = list(opt.commands or [T.joint_commands_topic(i) for i in range(1, N + 1)])
    for what, got in (("odometry", odom), ("command", cmds)):
        if len(got) != N:
            raise UsageError(f"{path}: {len(got)} {what} topic(s) given for the {N} robots of model '{model}'; "
                             f"give one per robot, robot 1 first")
    present, messages = _bag_messages(path, set(odom + cmds) | ({opt.diagnostics} if opt.diagnostics else set()))
    robots_in_bag = sorted({int(t.split("/")[1][5:]) for t in present
                            if t.startswith("/robot") and t.split("/")[1][5:].isdigit()})
    if opt.odom is None and robots_in_bag and len(robots_in_bag) != N:
        raise UsageError(f"{path}: the bag has {len(robots_in_bag)} robot(s) ({2 * len(robots_in_bag)} wheels) "
                         f"where model '{model}' has {N} ({len(chain.wheels)} wheels); pick the model of the "
                         "robots that were recorded (--model)")
    missing = [t for t in odom + cmds if t not in present]
    if missing:
        raise UsageError(f"{path}: no topic {', '.join(missing)} (the bag has {', '.join(sorted(present))}); "
                         "map the topics with --odom-topics/--command-topics or --mapping FILE")
    for t, want_type in [(t, T.ODOM) for t in odom] + [(t, T.JOINT_COMMANDS) for t in cmds]:
        if present[t] != want_type:
            raise UsageError(f"{path}: topic {t} is {present[t]}, not {want_type}")
    want = set(odom + cmds) | ({opt.diagnostics} if opt.diagnostics in present else set())
    raws = messages(want)
    ts = _typestore()
    types = {t: present[t] for t in want}
    streams = {t: _stream(path, t, raws[t], ts, types[t], opt.offsets.get(t, 0.0)) for t in odom + cmds}
    data = {t: [ts.deserialize_cdr(r, types[t]) for r in raws[t]] for t in want if types[t] == T.DIAGNOSTICS}
    for i, t in enumerate(cmds):
        names = streams[t]["names"]
        wheels = chain.wheels_of(i + 1)
        if names is not None and len(names) != 2:
            raise UsageError(f"{path}: topic {t} has {len(names)} joints ({', '.join(names)}) where a robot of model "
                             f"'{model}' has 2 wheels ({', '.join(wheels)}); map the topics of the right robots")
        order = [T.joint_name(w) for w in wheels]
        if names is not None and sorted(names) == sorted(order):
            streams[t]["values"] = streams[t]["values"][:, [names.index(n) for n in order]]
    base = streams[odom[-1]]["t"]
    lo = max(s["t"][0] for s in streams.values())
    hi = min(s["t"][-1] for s in streams.values())
    keep = (base >= lo) & (base <= hi)
    t = base[keep]
    if len(t) < 2:
        raise UsageError(f"{path}: the topics do not overlap in time (after the offsets); check the clocks "
                         "([offsets] of a mapping file, or --offset TOPIC=SECONDS)")
    heading = {r["heading"]: i for i, r in enumerate(chain.robot_parameters)}
    cols = {}
    for name in chain.coordinates[2:]:
        s = streams[odom[heading[name]]]
        cols[name] = np.interp(t, s["t"], np.unwrap(s["values"][:, 2]))
    sN, s1 = streams[odom[-1]], streams[odom[0]]
    cols[chain.coordinates[0]], cols[chain.coordinates[1]] = sN["values"][keep, 0], sN["values"][keep, 1]
    cols[chain.eta[0]] = sN["values"][keep, 3]
    cols[chain.eta[1]] = np.interp(t, s1["t"], s1["values"][:, 4])
    u_cols = []
    for tc in cmds:
        s = streams[tc]
        idx = np.searchsorted(s["t"], t, side="right") - 1  # the last command at or before t
        u_cols.append(s["values"][np.clip(idx, 0, None)])
    q = np.column_stack([cols[n] for n in chain.coordinates])
    eta = np.column_stack([cols[n] for n in chain.eta])
    u = np.column_stack(u_cols)
    check_finite(np.column_stack([q, eta, u]), [*chain.coordinates, *chain.eta, *chain.wheels], str(path))
    truth, law = _diagnostics(data.get(opt.diagnostics, []), opt.offsets.get(opt.diagnostics or "", 0.0))
    notes = [f"{len(base) - len(t)} sample(s) of {odom[-1]} outside the span every topic covers were dropped"] \
        if len(t) < len(base) else []
    return Recording(model, str(path), t, q, eta, u, truth, law, tuple(notes))


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


STAMP = {"header.stamp.sec": "i4", "header.stamp.nanosec": "u4"}
ODOM_FIELDS = {**STAMP, **dict.fromkeys((*(f"pose.pose.position.{c}" for c in "xy"),
                                         *(f"pose.pose.orientation.{c}" for c in "xyzw"),
                                         "twist.twist.linear.x", "twist.twist.angular.z"), "f8")}


def _decode(raws: list[bytes], ts, msgtype: str, fields_of) -> dict[str, np.ndarray]:
    """Every message's numeric fields: at once where the messages share one layout (cdr.py), else
    one by one."""
    first = ts.deserialize_cdr(raws[0], msgtype)
    fields = fields_of(first)
    fast = decode_many(raws, first, lambda m: ts.serialize_cdr(m, msgtype), lambda r: ts.deserialize_cdr(r, msgtype),
                       fields)
    if fast is not None:
        return fast
    msgs = [ts.deserialize_cdr(r, msgtype) for r in raws]
    sizes = {len(m.effort) for m in msgs} if hasattr(first, "effort") else {0}
    if len(sizes) != 1:
        raise UsageError(f"the messages have {sorted(sizes)} efforts; every command must carry one effort per wheel")
    return {p: np.array([float(field_value(m, p)) for m in msgs]) for p in fields}


def _stream(path, topic: str, raws: list, ts, msgtype: str, offset: float) -> dict:
    if not raws:
        raise UsageError(f"{path}: topic {topic} has no messages")
    first = ts.deserialize_cdr(raws[0], msgtype)
    if msgtype == T.ODOM:  # x, y, yaw, v, omega
        d = _decode(raws, ts, msgtype, lambda m: ODOM_FIELDS)
        t = d["header.stamp.sec"] + d["header.stamp.nanosec"] * 1e-9 + offset
        check_stamps(t, f"{path}: topic {topic}")
        o = [d[f"pose.pose.orientation.{c}"] for c in "xyzw"]
        norm = np.sqrt(sum(c * c for c in o))
        if (bad := np.flatnonzero(np.abs(norm - 1) > 1e-3)).size:
            raise UsageError(f"{path}: topic {topic}: the orientation of message {bad[0]} is not a unit quaternion "
                             f"(|q| = {norm[bad[0]]:.6g}); a pose's orientation must be a rotation")
        vals = np.column_stack([d["pose.pose.position.x"], d["pose.pose.position.y"], _yaw(*o),
                                d["twist.twist.linear.x"], d["twist.twist.angular.z"]])
        return {"t": t, "values": vals, "names": None}
    n_eff = len(first.effort)
    try:
        d = _decode(raws, ts, msgtype, lambda m: {**STAMP, **{f"effort[{k}]": "f8" for k in range(n_eff)}})
    except UsageError as exc:
        raise UsageError(f"{path}: topic {topic}: {exc}") from None
    t = d["header.stamp.sec"] + d["header.stamp.nanosec"] * 1e-9 + offset
    check_stamps(t, f"{path}: topic {topic}")
    names = list(first.name) if len(first.name) else None
    if names is None and n_eff != 2:
        raise UsageError(f"{path}: topic {topic} has {n_eff} efforts where a robot has 2 wheels")
    return {"t": t, "values": np.column_stack([d[f"effort[{k}]"] for k in range(n_eff)]), "names": names}


def _diagnostics(msgs: list, offset: float):
    truth, law = [], []
    for m in msgs:
        t = _stamp(m) + offset
        for st in m.status:
            if st.name == T.TRUE_PATTERN and st.message:
                truth.append((t, st.message))
            elif st.name == T.ACTIVE_LAW:
                kv = {x.key: x.value for x in st.values}
                if kv.get("law", "").isdigit():
                    law.append((t, int(kv["law"])))
    tr = truth_changes(np.array([a for a, _ in truth]), [b for _, b in truth]) if truth else ()
    lw = tuple((a, k) for i, (a, k) in enumerate(law) if i == 0 or k != law[i - 1][1])
    return tr, lw
