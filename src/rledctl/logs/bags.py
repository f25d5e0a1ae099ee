"""ROS bags as identification logs, read without a ROS install: ROS 2 (rosbag2: SQLite3 or
MCAP) and ROS 1 (a ``.bag`` file: the many public logs of real arms recorded under ROS 1).

:func:`read_bag` reads, with the pure-Python ``rosbags`` package (the optional ``identify``
extra), a ``sensor_msgs/msg/JointState`` topic for the positions and currents and a topic
of voltage commands, and returns a :class:`~rledctl.logs.joint_log.JointLog` at the joint-state
stamps (validate and resample it with :func:`~rledctl.logs.joint_log.validate_log` and
:func:`~rledctl.logs.joint_log.resample_uniform`, or read it through
:func:`~rledctl.logs.readers.load_log`). :class:`BagTopics` says where things are:

- positions: ``JointState.position`` [rad], matched to the robot's joints by ``name``
  (messages that name none of them — another driver publishing on the same topic, a
  gripper's — are skipped);
- currents: the JointState field ``current_field`` (``effort`` by default: drives commonly
  publish the measured current there) times ``current_scale`` (e.g. 0.001 for mA);
- voltages: ``voltage_topic``, a JointState (field ``voltage_field``, by ``name``) or a
  ``std_msgs/msg/Float64MultiArray`` (``data`` in the robot's joint order), times
  ``voltage_scale``. A command is held until the next one: each joint-state sample gets the
  last command at or before its stamp (samples before the first command are dropped).
  ``voltage_topic=None``: a bag of what real arms publish, positions and effort only (the
  mechanics-only identification); the effort is then current or torque as the reader's
  :class:`~rledctl.logs.joint_log.EffortSpec` says;
- velocities: the JointState's ``velocity`` when every message has one per joint (else
  none: the identification differentiates the positions).

Stamps are the messages' ``header.stamp`` (the bag's receive time where a stamp is zero);
with Float64MultiArray voltages (no header) every topic is timed by the bag's receive time,
so that both are on one clock.
Errors are one :class:`~rledctl.errors.ConfigError` line naming the bag and the problem.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rledctl.errors import ConfigError
from rledctl.logs.joint_log import JointLog

__all__ = ["BagTopics", "read_bag"]

JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT_ARRAY = "std_msgs/msg/Float64MultiArray"
_FIELDS = ("position", "velocity", "effort")


@dataclass(frozen=True)
class BagTopics:
    """Where a bag holds the log's quantities (module docstring).

    Attributes:
        joint_states: the JointState topic of the positions and currents.
        current_field: the JointState field of the currents (``effort`` or ``velocity``).
        current_scale: factor from the field's unit to A.
        voltage_topic: the topic of the voltage commands (JointState or Float64MultiArray),
            or None (no voltages: the mechanics-only identification).
        voltage_field: the JointState field of the voltages (when the topic is a JointState).
        voltage_scale: factor from the topic's unit to V.
    """

    joint_states: str = "/joint_states"
    current_field: str = "effort"
    current_scale: float = 1.0
    voltage_topic: str | None = "/voltage_commands"
    voltage_field: str = "effort"
    voltage_scale: float = 1.0

    def __post_init__(self) -> None:
        for name in ("current_field", "voltage_field"):
            if getattr(self, name) not in _FIELDS:
                raise ConfigError(
                    f"bag: {name} must be one of {', '.join(_FIELDS)}, got {getattr(self, name)!r}"
                )
        if self.current_field == "position":
            raise ConfigError("bag: current_field 'position' is the positions' field")


def read_bag(path: str | Path, robot, topics: BagTopics | None = None) -> JointLog:
    """Read a rosbag2 directory (or its ``.db3`` / ``.mcap`` file), or a ROS 1 ``.bag`` file,
    into a JointLog.

    Args:
        path: the bag directory (with ``metadata.yaml``), a storage file inside it, or a ROS 1
            bag file (its message definitions are in it; types normalised to ROS 2 names).
        robot: the :class:`~rledctl.model.robot.RobotModel` whose joints are read.
        topics: :class:`BagTopics` (defaults if None).

    Raises:
        ConfigError: not a bag, ``rosbags`` missing, a topic absent or of another type, a
            joint or a field missing from the messages, no voltage command before the
            last joint state.
    """
    topics = topics or BagTopics()
    p = Path(path)
    where = str(p)
    ros1 = p.is_file() and p.suffix == ".bag"
    bag = p if p.is_dir() or ros1 else p.parent
    if not ros1 and not (bag / "metadata.yaml").is_file():
        raise ConfigError(f"{where}: not a rosbag2 bag (no metadata.yaml beside it)")
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.rosbag2 import Reader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise ConfigError(
            f"{where}: reading ROS bags needs the 'rosbags' package "
            "(pip install 'rledctl[identify]')"
        ) from None
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    try:
        if ros1:  # ROS 1: the bag's own message definitions, types in ROS 2 names
            reader = AnyReader([bag])
            reader.open()
            deserialize = reader.deserialize
        else:
            reader = Reader(bag)
            reader.open()
            deserialize = typestore.deserialize_cdr
    except Exception as exc:  # rosbags raises its own error types for unreadable bags
        kind = "ROS 1" if ros1 else "rosbag2"
        raise ConfigError(f"{where}: unreadable {kind} bag ({exc})") from None
    try:
        by_topic = {c.topic: c for c in reader.connections}
        listed = ", ".join(sorted(by_topic)) or "none"
        wanted = [(topics.joint_states, (JOINT_STATE,))]
        if topics.voltage_topic is not None:
            wanted.append((topics.voltage_topic, (JOINT_STATE, FLOAT_ARRAY)))
        for topic, kinds in wanted:
            if topic not in by_topic:
                raise ConfigError(f"{where}: no topic '{topic}' in the bag (topics: {listed})")
            if by_topic[topic].msgtype not in kinds:
                raise ConfigError(
                    f"{where}: topic '{topic}' is {by_topic[topic].msgtype}, expected "
                    f"{' or '.join(kinds)}"
                )
        header = (
            topics.voltage_topic is None or by_topic[topics.voltage_topic].msgtype == JOINT_STATE
        )
        states = _read_joint_states(
            reader, by_topic[topics.joint_states], deserialize, robot, topics, where, header
        )
        volts = None
        if topics.voltage_topic is not None:
            volts = _read_voltages(
                reader, by_topic[topics.voltage_topic], deserialize, robot, topics, where
            )
    finally:
        reader.close()
    t, q, I, v = states
    if volts is None:
        t0 = int(t[0])
        return JointLog(
            t=1e-9 * (t - t0).astype(float),
            q=q,
            I=I,
            u=None,
            joint_names=robot.joint_names,
            source=where,
            info={"bag": {"topics": dict(topics.__dict__), "t0_stamp_ns": t0}},
            v=v,
        )
    tv, u = volts
    held = np.searchsorted(tv, t, side="right") - 1
    keep = held >= 0
    if not keep.any():
        raise ConfigError(
            f"{where}: no voltage command on '{topics.voltage_topic}' before the last joint state"
        )
    t0 = int(t[keep][0])
    return JointLog(
        t=1e-9 * (t[keep] - t0).astype(float),
        q=q[keep],
        I=I[keep],
        u=u[held[keep]],
        joint_names=robot.joint_names,
        source=where,
        info={"bag": {"topics": dict(topics.__dict__), "t0_stamp_ns": t0}},
        v=None if v is None else v[keep],
    )


# --------------------------------------------------------------------------- helpers


def _stamp(msg, timestamp: int, use_header: bool = True) -> int:
    """The message's time in integer ns (seconds since 1970 as a float lose ~0.2 µs)."""
    header = getattr(msg, "header", None)
    if use_header and header is not None and (header.stamp.sec or header.stamp.nanosec):
        return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return int(timestamp)


def _index(names, robot, where: str, topic: str) -> list[int]:
    names = list(names)
    missing = [j for j in robot.joint_names if j not in names]
    if missing:
        raise ConfigError(
            f"{where}: topic '{topic}': joint(s) {', '.join(missing)} of {robot.name} not in its "
            f"names ({', '.join(names) or 'none'})"
        )
    return [names.index(j) for j in robot.joint_names]


def _field(msg, name: str, index, where: str, topic: str) -> np.ndarray:
    values = np.asarray(getattr(msg, name), float)
    if values.size <= max(index):
        raise ConfigError(
            f"{where}: topic '{topic}': field '{name}' has {values.size} values for "
            f"{len(msg.name)} names (is it published?)"
        )
    return values[index]


def _read_joint_states(reader, conn, deserialize, robot, topics, where: str, use_header: bool):
    t, q, I, v = [], [], [], []
    names, index = None, None
    velocity = topics.current_field != "velocity"
    ours, others = set(robot.joint_names), 0
    for _, timestamp, raw in reader.messages(connections=[conn]):
        msg = deserialize(raw, conn.msgtype)
        if msg.name != names:
            if ours.isdisjoint(msg.name):  # another publisher's joints (a gripper driver)
                others += 1
                continue
            names, index = list(msg.name), _index(msg.name, robot, where, conn.topic)
        t.append(_stamp(msg, timestamp, use_header))
        q.append(_field(msg, "position", index, where, conn.topic))
        I.append(_field(msg, topics.current_field, index, where, conn.topic))
        if velocity and np.asarray(msg.velocity).size > max(index):
            v.append(np.asarray(msg.velocity, float)[index])
        else:
            velocity = False
    if not t:
        what = f" naming {robot.name}'s joints ({others} of other joints)" if others else ""
        raise ConfigError(f"{where}: topic '{conn.topic}' has no messages{what}")
    order = np.argsort(np.asarray(t, np.int64), kind="stable")
    return (
        np.asarray(t, np.int64)[order],
        np.asarray(q)[order],
        np.asarray(I)[order] * topics.current_scale,
        np.asarray(v)[order] if velocity else None,
    )


def _read_voltages(reader, conn, deserialize, robot, topics: BagTopics, where: str):
    t, u = [], []
    names, index = None, None
    for _, timestamp, raw in reader.messages(connections=[conn]):
        msg = deserialize(raw, conn.msgtype)
        if conn.msgtype == FLOAT_ARRAY:
            data = np.asarray(msg.data, float)
            if data.size != robot.n:
                raise ConfigError(
                    f"{where}: topic '{conn.topic}': {data.size} values, {robot.name} has "
                    f"{robot.n} joints (Float64MultiArray data in joint order)"
                )
            t.append(int(timestamp))
            u.append(data)
        else:
            if msg.name != names:
                names, index = list(msg.name), _index(msg.name, robot, where, conn.topic)
            t.append(_stamp(msg, timestamp))
            u.append(_field(msg, topics.voltage_field, index, where, conn.topic))
    if not t:
        raise ConfigError(f"{where}: topic '{conn.topic}' has no messages")
    order = np.argsort(np.asarray(t, np.int64), kind="stable")
    return np.asarray(t, np.int64)[order], np.asarray(u)[order] * topics.voltage_scale
