"""A run folder as a ROS 2 bag (rosbag2, MCAP storage), written with ``rosbags`` (no ROS install).

The topics and frames are :mod:`.topics`'s; every logged row becomes one message per topic,
stamped (header and bag time) with the row's simulation time.  Odometry and wheel speeds are
what the run's sensors gave (the logged state of trajectory.npz plus the run's own sensor
noise, :mod:`.measurement`), the reference and the torques are the run's (the delivered tau
and, where the run logged them, ``logging.commanded``, which ``simulate --bag`` turns on, the
commanded u, without which a bag cannot be diagnosed).  The bag is staged as a hidden sibling and renamed into place
when complete.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..outputs.run_reader import RunRecord, read_run
from . import topics as T
from .cdr import serialize_many
from .kinematics import robot_motion
from .measurement import measured_columns


def rosbags_modules():
    """(Writer, StoragePlugin, typestore) of ``rosbags``; a one-line refusal without it."""
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise UsageError("ROS 2 bags need the package rosbags: pip install 'linkedftc[ros]' "
                         "(or pip install rosbags)") from None
    return Writer, StoragePlugin, get_typestore(Stores.ROS2_HUMBLE)


def stamps_ns(t: np.ndarray) -> np.ndarray:
    """Simulation times [s] as integer nanoseconds (the bag's clock)."""
    return np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


class _Messages:
    """Builders of the bag's messages from ``typestore`` (header, pose, odometry, joint state)."""

    def __init__(self, ts):
        self.ts, self.m = ts, ts.types

    def header(self, v, frame):
        m = self.m
        return m["std_msgs/msg/Header"](stamp=m["builtin_interfaces/msg/Time"](sec=v["sec"], nanosec=v["nanosec"]),
                                        frame_id=frame)

    def pose(self, x, y, yaw_cos, yaw_sin):
        m = self.m
        return m["geometry_msgs/msg/Pose"](position=m["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                           orientation=m["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=yaw_sin,
                                                                                         w=yaw_cos))

    def odometry(self, v, robot):
        m = self.m
        cov = np.zeros(36)
        twist = m["geometry_msgs/msg/Twist"](linear=m["geometry_msgs/msg/Vector3"](x=v["v"], y=0.0, z=0.0),
                                             angular=m["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=v["w"]))
        pose = self.pose(v["x"], v["y"], v["qw"], v["qz"])
        return m[T.ODOM](header=self.header(v, T.WORLD_FRAME), child_frame_id=T.base_frame(robot),
                         pose=m["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
                         twist=m["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov))

    def joint_state(self, v, names, velocity):
        eff = np.array([v[f"e{k}"] for k in range(len(names))], dtype=float)
        vel = np.array([v[f"w{k}"] for k in range(len(names))], dtype=float) if velocity else np.zeros(0)
        return self.m[T.JOINT_STATES](header=self.header(v, ""), name=list(names), position=np.zeros(0),
                                      velocity=vel, effort=eff)

    def reference(self, v):
        return self.m[T.POSE](header=self.header(v, T.WORLD_FRAME), pose=self.pose(v["x"], v["y"], v["qw"], v["qz"]))

    def diagnostics(self, ns, statuses):
        m = self.m
        st = [m["diagnostic_msgs/msg/DiagnosticStatus"](
            level=0, name=name, message=message, hardware_id="linkedftc",
            values=[m["diagnostic_msgs/msg/KeyValue"](key=k, value=str(val)) for k, val in values])
            for name, message, values in statuses]
        sec, nsec = divmod(int(ns), 10**9)
        head = m["std_msgs/msg/Header"](stamp=m["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id="")
        return m[T.DIAGNOSTICS](header=head, status=st)


def _stamp_fields(ns: np.ndarray) -> dict:
    sec, nsec = np.divmod(ns, 10**9)
    return {"sec": sec.astype(np.int32), "nanosec": nsec.astype(np.uint32)}


def _yaw(theta: np.ndarray) -> dict:
    return {"qw": np.cos(theta / 2), "qz": np.sin(theta / 2)}


def diagnostic_events(run: RunRecord) -> list[tuple[float, list]]:
    """(time, statuses) at the start and at each change of the true pattern or the active law;
    a status is (name, message, key-values)."""
    sc = run.scenario
    bank = sc["bank"]
    changes: dict[float, dict] = {}
    for f in sc["failures"]:
        extra = [(f"effectiveness_{w}", e) for w, e in (f.get("effectiveness") or {}).items()]
        extra += [(f"stuck_{w}", s) for w, s in (f.get("stuck") or {}).items()]
        changes.setdefault(float(f["time"]), {})["true"] = (f["pattern"], extra)
    seg = run.law_segments()
    last = None
    for start, _, law in seg:
        if law != last:
            changes.setdefault(float(start), {})["law"] = int(law)
            last = law
    verdict = run.summary.get("verdict")
    out, state = [], {}
    for t in sorted(changes):
        if t > run.duration + 1e-12:
            continue
        state.update(changes[t])
        label, extra = state.get("true", ("", []))
        law = state.get("law", 1)
        statuses = [(T.TRUE_PATTERN, label, [("pattern", label), *extra]),
                    (T.ACTIVE_LAW, bank[law - 1], [("law", law), ("pattern", bank[law - 1])])]
        if verdict is not None:
            statuses.append(_verdict_status(verdict))
        out.append((t, statuses))
    return out


def _verdict_status(verdict) -> tuple:
    if isinstance(verdict, dict):
        head = verdict.get("verdict", verdict.get("status", ""))
        return (T.VERDICT, str(head), [(str(k), v) for k, v in verdict.items() if not isinstance(v, dict | list)])
    return (T.VERDICT, str(verdict), [])


def is_bag_folder(path: Path) -> bool:
    """A rosbag2 folder: metadata.yaml and storage files only (what --force may replace)."""
    return path.is_dir() and (path / "metadata.yaml").is_file() and all(
        p.is_file() and (p.name == "metadata.yaml" or p.suffix in (".mcap", ".db3")) for p in path.iterdir())


def write_bag(run: RunRecord, path: Path, *, force: bool = False) -> Path:
    """Write the bag of ``run`` to folder ``path`` (rosbag2: metadata.yaml and one .mcap)."""
    Writer, StoragePlugin, ts = rosbags_modules()
    path = Path(path)
    if path.exists() and not force:
        raise UsageError(f"{path} exists; choose another path or add --force to replace it")
    if path.exists() and not is_bag_folder(path):
        raise UsageError(f"{path} exists and is not a bag (a folder of metadata.yaml and .mcap files); "
                         "it is never replaced: choose another path")
    sc, cols = run.scenario, run.columns
    from ..model.generated import model_chain

    chain = model_chain(sc["model"])
    t = cols["t"]
    ns = stamps_ns(t)
    stamp = _stamp_fields(ns)
    measured = measured_columns(run)
    q = np.column_stack([measured[c] for c in chain.coordinates])
    eta = np.column_stack([measured[c] for c in chain.eta])
    motion = robot_motion(sc["model"], q, eta, list(sc["parameters"].values()))
    msgs = _Messages(ts)
    serialize = lambda m: ts.serialize_cdr(m, m.__msgtype__)  # noqa: E731
    streams: list[tuple[str, str, list[bytes]]] = []
    for i, robot in enumerate(chain.robot_parameters, start=1):
        mo = motion[:, i - 1]
        vals = {**stamp, "x": mo[:, 0], "y": mo[:, 1], **_yaw(mo[:, 2]), "v": mo[:, 3], "w": mo[:, 4]}
        kinds = {"sec": "i4", "nanosec": "u4", **dict.fromkeys(("x", "y", "qw", "qz", "v", "w"), "f8")}
        streams.append((T.odom_topic(i), T.ODOM, serialize_many(serialize, lambda v, r=i: msgs.odometry(v, r), kinds,  # type: ignore[misc]
                                                                 vals)))
        names = [T.joint_name(w) for w in robot["wheels"]]
        tau = [cols[f"tau_{w}"] for w in robot["wheels"]]
        vals = {**stamp, "w0": mo[:, 5], "w1": mo[:, 6], "e0": tau[0], "e1": tau[1]}
        kinds = {"sec": "i4", "nanosec": "u4", **dict.fromkeys(("w0", "w1", "e0", "e1"), "f8")}
        streams.append((T.joint_states_topic(i), T.JOINT_STATES,
                        serialize_many(serialize, lambda v, nm=names: msgs.joint_state(v, nm, True), kinds, vals)))  # type: ignore[misc]
        if all(f"u_{w}" in cols for w in robot["wheels"]):
            u = [cols[f"u_{w}"] for w in robot["wheels"]]
            vals = {**stamp, "e0": u[0], "e1": u[1]}
            kinds = {"sec": "i4", "nanosec": "u4", "e0": "f8", "e1": "f8"}
            streams.append((T.joint_commands_topic(i), T.JOINT_COMMANDS,
                            serialize_many(serialize, lambda v, nm=names: msgs.joint_state(v, nm, False), kinds, vals)))  # type: ignore[misc]
    vals = {**stamp, "x": cols["x_d"], "y": cols["y_d"], **_yaw(cols["theta_d"])}
    kinds = {"sec": "i4", "nanosec": "u4", "x": "f8", "y": "f8", "qw": "f8", "qz": "f8"}
    streams.append((T.REFERENCE_TOPIC, T.POSE, serialize_many(serialize, msgs.reference, kinds, vals)))
    diag = [(int(stamps_ns(np.array([te]))[0]), st) for te, st in diagnostic_events(run)]
    diag_bytes = [bytes(serialize(msgs.diagnostics(n, st))) for n, st in diag]

    # Staged in a hidden sibling, under the final name (the .mcap file is named after its folder).
    stage_dir = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    stage = stage_dir / path.name
    shutil.rmtree(stage_dir, ignore_errors=True)
    try:
        stage_dir.mkdir()
        w = Writer(stage, version=9, storage_plugin=StoragePlugin.MCAP)
        w.open()
        try:
            conns = [(w.add_connection(topic, mtype, typestore=ts), data) for topic, mtype, data in streams]
            dconn = w.add_connection(T.DIAGNOSTICS_TOPIC, T.DIAGNOSTICS, typestore=ts)
            # Bag time order: rows in time, within a row the topics in a fixed order.
            n_diag, j = len(diag), 0
            for k in range(len(ns)):
                while j < n_diag and diag[j][0] <= ns[k]:
                    w.write(dconn, diag[j][0], diag_bytes[j])
                    j += 1
                for conn, data in conns:
                    w.write(conn, int(ns[k]), data[k])
            for n, b in zip([d[0] for d in diag[j:]], diag_bytes[j:], strict=True):
                w.write(dconn, n, b)
        finally:
            w.close()
        if path.exists():
            shutil.rmtree(path)
        os.replace(stage, path)
    finally:
        shutil.rmtree(stage_dir, ignore_errors=True)
    return path


def write_run_bag(run_dir: Path) -> Path:
    """The bag of the run in folder ``run_dir`` (complete but for it), as ``run_dir/bag``."""
    return write_bag(read_run(run_dir), Path(run_dir) / "bag", force=True)


def export_bag(run_dir: Path, out: Path | None = None, *, force: bool = False) -> Path:
    """``linkedftc export bag RUN_DIR``: the bag of a run folder (default RUN_DIR/bag)."""
    run = read_run(run_dir)
    return write_bag(run, Path(out) if out is not None else Path(run_dir) / "bag", force=force)
