"""The exported WAM commands as a ROS 2 bag (rosbag2 format version 8, MCAP storage), written
and read with the pure-Python ``rosbags`` library (message types of ROS 2 Humble).

A bag is a directory (``metadata.yaml`` and one ``.mcap`` file) with three topics:

- ``/joint_trajectory``: one ``trajectory_msgs/msg/JointTrajectory``, the whole command stream:
  the joint names and points (positions, velocities, accelerations, time_from_start) of the JSON
  export, value for value; header stamp 0 (in ROS: "start when received");
- ``/joint_command``: one ``sensor_msgs/msg/JointState`` per control cycle (a row of the CSV):
  the four WAM joints, position [rad], velocity [rad/s] and in ``effort`` the feed-forward torques
  [N m] (:func:`bat_opt.trajectory.export.wam_torques`: the planar inverse-dynamics torques on
  WAM joints 2 and 4, 0 on joints 1 and 3);
- ``/bat_opt/plan``: one ``std_msgs/msg/String``, the export's metadata as JSON (the JSON
  export's ``meta``).

Clock: the file's t = 0 (the first row) is :data:`EPOCH_NS`; a JointState's header stamp and
every message's bag (log) time is EPOCH_NS + t in whole nanoseconds (t's nanoseconds as the JSON's
``time_from_start``), so stamp - EPOCH_NS is the row's time. The trajectory and the plan are
logged at EPOCH_NS, before the first command.

:func:`write_bag` writes the bag into a temporary directory next to the target and renames it
into place: a failed write leaves no directory behind, and an existing path is never replaced.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from bat_opt.extras import require

require("rosbags", "a ROS 2 bag (export --format rosbag2)")

from rosbags.highlevel import AnyReader  # noqa: E402  (after the one-line message of a missing extra)
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from bat_opt.trajectory.commands import Commands
from bat_opt.trajectory.export import meta, time_from_start, wam_arrays, wam_torques
from bat_opt.trajectory.wam import JOINT_NAMES

#: bag (log) time and JointState stamp of the file's t = 0 [ns since the Unix epoch]: 1 s, so that
#: no stamp is 0 (ROS reads a zero stamp as "unset", and ``ros2 bag play --clock`` then starts
#: the simulated clock at a valid time)
EPOCH_NS = 1_000_000_000
#: topic -> message type
TOPICS = {"/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
          "/joint_command": "sensor_msgs/msg/JointState",
          "/bat_opt/plan": "std_msgs/msg/String"}
#: the message definitions written into the bag
TYPESTORE = Stores.ROS2_HUMBLE
#: rosbag2 metadata version (8: read by Humble and later)
BAG_VERSION = 8


def _f64(a) -> np.ndarray:
    """A float64[] field: rosbags serialises numpy arrays, not lists."""
    return np.ascontiguousarray(a, dtype=np.float64)


def messages(problem, plan, cmd: Commands):
    """The bag's messages in log order: (topic, log time [ns], message object)."""
    ts = get_typestore(TYPESTORE)
    T = ts.types
    Time, Duration, Header = (T["builtin_interfaces/msg/Time"], T["builtin_interfaces/msg/Duration"],
                              T["std_msgs/msg/Header"])
    q, dq, ddq = wam_arrays(problem, cmd)
    effort = wam_torques(problem, cmd)
    durations = [time_from_start(float(t)) for t in cmd.t]
    points = [T["trajectory_msgs/msg/JointTrajectoryPoint"](
        positions=_f64(q[k]), velocities=_f64(dq[k]), accelerations=_f64(ddq[k]), effort=_f64([]),
        time_from_start=Duration(sec=s, nanosec=n)) for k, (s, n) in enumerate(durations)]
    yield "/bat_opt/plan", EPOCH_NS, T["std_msgs/msg/String"](
        data=json.dumps(meta(problem, plan, cmd), separators=(",", ":")))
    yield "/joint_trajectory", EPOCH_NS, T["trajectory_msgs/msg/JointTrajectory"](
        header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""), joint_names=list(JOINT_NAMES), points=points)
    for k, (s, n) in enumerate(durations):
        stamp = EPOCH_NS + s * 1_000_000_000 + n
        sec, nanosec = divmod(stamp, 1_000_000_000)
        yield "/joint_command", stamp, T["sensor_msgs/msg/JointState"](
            header=Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=""), name=list(JOINT_NAMES),
            position=_f64(q[k]), velocity=_f64(dq[k]), effort=_f64(effort[k]))


def write_bag(path, problem, plan, cmd: Commands) -> None:
    """Write the commands of ``cmd`` as a ROS 2 bag at ``path``, a directory that must not exist.

    The bag is written into a temporary directory next to ``path`` (``.NAME.XXXX.tmp``), its
    files synced, and renamed into place; on any failure (OSError, rosbags' WriterError) the
    temporary directory is removed and the error raised, leaving no ``path``."""
    path = Path(path)
    if path.exists() or path.is_symlink():
        raise FileExistsError(17, "exists already; a bag is written as a new directory", str(path))
    ts = get_typestore(TYPESTORE)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.resolve().parent))
    try:
        bag = tmp / path.name          # the storage file is NAME.mcap, as in the final bag
        with Writer(bag, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP) as writer:
            conns = {topic: writer.add_connection(topic, msgtype, typestore=ts) for topic, msgtype in TOPICS.items()}
            for topic, stamp, msg in messages(problem, plan, cmd):
                writer.write(conns[topic], stamp, ts.serialize_cdr(msg, TOPICS[topic]))
        for f in bag.iterdir():
            with open(f, "rb") as fh:
                os.fsync(fh.fileno())
        os.rename(bag, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def read_bag(path) -> dict:
    """Read a bag of :func:`write_bag` back: {"t" [s] (from the JointState stamps), "q" [rad],
    "dq" [rad/s], "effort" [N m] (N, 4) from /joint_command, "trajectory" {"t", "q", "dq", "ddq"}
    from /joint_trajectory, "meta" from /bat_opt/plan}."""
    with AnyReader([Path(path)]) as reader:
        got = {topic: [] for topic in TOPICS}
        for conn, _, raw in reader.messages():
            got[conn.topic].append(reader.deserialize(raw, conn.msgtype))
    js, (traj,), (plan,) = got["/joint_command"], got["/joint_trajectory"], got["/bat_opt/plan"]
    pts = traj.points
    return {"t": np.array([(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec - EPOCH_NS) * 1e-9 for m in js]),
            "q": np.array([m.position for m in js]), "dq": np.array([m.velocity for m in js]),
            "effort": np.array([m.effort for m in js]),
            "trajectory": {"t": np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in pts]),
                           "q": np.array([p.positions for p in pts]), "dq": np.array([p.velocities for p in pts]),
                           "ddq": np.array([p.accelerations for p in pts])},
            "meta": json.loads(plan.data)}
