"""ROS 2 bags (logs/bags.py) written with rosbags' own writer: JointState positions and
currents (in mA, scaled), voltage commands held between messages, jittered stamps
resampled; SQLite3 and MCAP; a bag without the topic is one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

from conftest import robot_by_name  # noqa: E402
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from rledctl.errors import ConfigError  # noqa: E402
from rledctl.logs.bags import BagTopics, read_bag  # noqa: E402
from rledctl.logs.joint_log import JointLog  # noqa: E402
from rledctl.logs.readers import load_log  # noqa: E402

CONFIGS = Path(__file__).parent.parent / "configs"


def _signals(N=600, Ts=1e-3, jitter=0.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(N) * Ts + jitter * Ts * rng.uniform(-0.5, 0.5, N)
    t[0] = 0.0
    q = np.column_stack([0.5 + 0.3 * np.sin(2.0 * t), 0.2 + 0.2 * np.sin(3.1 * t + 1.0)])
    I = np.column_stack([1.5 * np.cos(2.0 * t), -0.8 + 0.5 * np.sin(5.0 * t)])
    u = np.column_stack([3.0 * np.sin(7.0 * t), 2.0 * np.cos(4.0 * t)])
    return JointLog(t=t, q=q, I=I, u=u, joint_names=("joint1", "joint2"))


def write_bag(path: Path, log: JointLog, storage, voltage_msg="array", names=None, effort=True):
    """A bag of ``log``: /joint_states (names in another order plus an extra joint, effort in
    mA, header stamps at the log's times) and /voltage_commands."""
    names = names or ("joint2", "joint1", "gripper")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    JointState = ts.types["sensor_msgs/msg/JointState"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    Float64MultiArray = ts.types["std_msgs/msg/Float64MultiArray"]
    Layout = ts.types["std_msgs/msg/MultiArrayLayout"]
    t0_ns = 1_700_000_000 * 10**9
    stamps_ns = t0_ns + np.rint(1e9 * log.t).astype(np.int64)
    perm = [log.joint_names.index(j) if j in log.joint_names else None for j in names]

    def pick(row):
        return np.array([row[k] if k is not None else 0.0 for k in perm], float)

    with Writer(path, version=8, storage_plugin=storage) as w:
        cj = w.add_connection("/joint_states", JointState.__msgtype__, typestore=ts)
        vtype = Float64MultiArray if voltage_msg == "array" else JointState
        cv = w.add_connection("/voltage_commands", vtype.__msgtype__, typestore=ts)
        for k in range(log.N):
            ns = int(stamps_ns[k])
            stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
            # the command of sample k is published just before that sample's state
            if voltage_msg == "array":
                msg = Float64MultiArray(layout=Layout(dim=[], data_offset=0), data=log.u[k].copy())
            else:
                msg = JointState(
                    header=Header(stamp=stamp, frame_id=""),
                    name=list(names),
                    position=np.zeros(len(names)),
                    velocity=np.zeros(0),
                    effort=pick(log.u[k]),
                )
            w.write(cv, ns - 1000, ts.serialize_cdr(msg, vtype.__msgtype__))
            js = JointState(
                header=Header(stamp=stamp, frame_id=""),
                name=list(names),
                position=pick(log.q[k]),
                velocity=np.zeros(len(names)),
                effort=1000.0 * pick(log.I[k]) if effort else np.zeros(0),
            )
            w.write(cj, ns, ts.serialize_cdr(js, JointState.__msgtype__))
    return path


@pytest.mark.parametrize(
    "storage, voltage_msg",
    [(StoragePlugin.SQLITE3, "array"), (StoragePlugin.MCAP, "joint_state")],
)
def test_a_bag_reads_as_the_log_it_was_written_from(tmp_path, storage, voltage_msg):
    robot = robot_by_name("two_link")
    log = _signals()
    bag = write_bag(tmp_path / "bag", log, storage, voltage_msg)
    topics = BagTopics(current_scale=1e-3)
    back = read_bag(bag, robot, topics)
    assert back.joint_names == ("joint1", "joint2")
    np.testing.assert_allclose(back.t, log.t, atol=2e-9)
    np.testing.assert_allclose(back.q, log.q, rtol=0, atol=1e-15)
    np.testing.assert_allclose(back.I, log.I, rtol=1e-15, atol=1e-15)
    np.testing.assert_array_equal(back.u, log.u)


def test_jittered_stamps_are_resampled_onto_the_median_period(tmp_path):
    robot = robot_by_name("two_link")
    log = _signals(jitter=0.4)
    assert not log.uniform
    bag = write_bag(tmp_path / "bag", log, StoragePlugin.SQLITE3, "joint_state")
    out = load_log(bag, robot, bag=BagTopics(current_scale=1e-3))
    assert out.uniform
    assert out.Ts == pytest.approx(log.Ts, rel=0.02)
    # q and I interpolate smooth signals: close to the exact values on the new grid
    exact_q = np.column_stack(
        [0.5 + 0.3 * np.sin(2.0 * out.t), 0.2 + 0.2 * np.sin(3.1 * out.t + 1.0)]
    )
    assert np.max(np.abs(out.q - exact_q)) < 1e-4


@pytest.mark.parametrize(
    "case, expected",
    [
        ("topic", "no topic '/states' in the bag (topics: /joint_states, /voltage_commands)"),
        ("joint", "topic '/joint_states': joint(s) joint1 of two_link not in its names"),
        ("field", "topic '/joint_states': field 'effort' has 0 values for 2 names"),
        ("type", "topic '/voltage_commands' is std_msgs/msg/Float64MultiArray, expected sensor"),
    ],
)
def test_a_bag_without_what_is_asked_is_one_line(tmp_path, case, expected):
    robot = robot_by_name("two_link")
    topics = BagTopics()
    kw = {}
    if case == "topic":
        topics = BagTopics(joint_states="/states")
    elif case == "joint":
        kw["names"] = ("joint2", "gripper")
    elif case == "field":
        kw["names"] = ("joint1", "joint2")
        kw["effort"] = False
    bag = write_bag(tmp_path / "bag", _signals(), StoragePlugin.SQLITE3, "joint_state", **kw)
    if case == "type":
        topics = BagTopics(voltage_topic="/joint_states", joint_states="/voltage_commands")
        bag = write_bag(tmp_path / "bag2", _signals(), StoragePlugin.SQLITE3, "array")
    with pytest.raises(ConfigError) as exc:
        read_bag(bag, robot, topics)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(bag)) and expected in msg, msg


def test_cli_identify_with_a_bag_without_the_topic_exits_2_writing_nothing(tmp_path, capsys):
    from rledctl.cli.main import main

    bag = write_bag(tmp_path / "bag", _signals(), StoragePlugin.MCAP)
    out = tmp_path / "out"
    code = main(
        [
            "identify",
            "two_link",
            str(CONFIGS / "two_link_actuators.yaml"),
            "--log",
            str(bag),
            "--out",
            str(out),
            "--joint-states",
            "/arm/joint_states",
        ]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "no topic '/arm/joint_states' in the bag" in err
    assert not out.exists()
