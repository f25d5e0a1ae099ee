"""issue 30: identification on logs in the shapes real loggers write, never used by the other
tests — stamps in unix-epoch seconds or integer nanoseconds, gaps, repeated and reordered
rows, NaN rows, NaN in columns rledctl ignores, a prismatic joint in mm, ROS 2 bags with a
second publisher on /joint_states, a velocity field of zeros or in deg/s. The log is the
two-link arm of the independent plant (tests/independent_plant.py via
test_identify_rates.two_link_independent_log: Pinocchio ABA + RK4 under its own 1 kHz law),
never rledctl's simulator; each test fails on the code before its fix (silently wrong, or a
refusal of valid input)."""

from __future__ import annotations

import dataclasses
import json
import warnings

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from test_identify_rates import two_link_independent_log

from rledctl.errors import ConfigError, Notice
from rledctl.logs.joint_log import JointLog, validate_log
from rledctl.logs.readers import load_log, load_logs
from rledctl.model.robot import load_robot
from rledctl.studies.identify import identify
from rledctl.symbolic.regressor import derive_regressor

READ = {"mechanics_only": True}


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    """The independent two-link plant's 4 s log (q, I, the true q̇), its robot and motors, the
    regressor, and the clean log's estimate and σ (the reference every shape is held to)."""
    tmp = tmp_path_factory.mktemp("userlogs")
    case = two_link_independent_log(tmp, duration=4.0)
    case["tmp"] = tmp
    case["regressor"] = derive_regressor(case["robot"])
    clean = load_log(_csv(case, "clean", case["t"]), case["robot"], case["actuators"], **READ)
    ident = identify(
        clean, case["robot"], case["actuators"], regressor=case["regressor"], mechanics_only=True
    )
    case["clean"], case["alpha"], case["std"] = clean, ident.alpha_ak, ident.alpha_ak_std
    return case


def _csv(case, name, t, q=None, I=None, t_format="%.17g", extra=None):
    """The log as a CSV ``t, q_<joint>..., I_<joint>...`` (``extra``: {column: values})."""
    joints = case["robot"].joint_names
    q = case["q"] if q is None else q
    I = case["I"] if I is None else I
    header = ["t", *(f"q_{j}" for j in joints), *(f"I_{j}" for j in joints)]
    cols = [None, q, I]
    for column, values in (extra or {}).items():
        header.append(column)
        cols.append(np.asarray(values, float)[:, None])
    path = case["tmp"] / f"{name}.csv"
    body = np.hstack(cols[1:])
    stamps = [t_format % x for x in np.asarray(t).tolist()]  # integers stay exact
    rows = [
        s + "," + ",".join(f"{x:.17g}" for x in row) for s, row in zip(stamps, body, strict=True)
    ]
    path.write_text("\n".join([",".join(header), *rows]) + "\n")
    return path


def _load(case, path, **kw):
    return load_log(path, case["robot"], case["actuators"], **READ, **kw)


def _estimate(case, logs):
    ident = identify(
        logs, case["robot"], case["actuators"], regressor=case["regressor"], mechanics_only=True
    )
    return ident.alpha_ak


def _same_samples(a: JointLog, b: JointLog) -> None:
    assert a.N == b.N
    np.testing.assert_allclose(a.t - a.t[0], b.t - b.t[0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.I, b.I)


# ------------------------------------------------------------------------------- stamps


def test_stamps_in_integer_nanoseconds_or_ms_are_refused_then_read_exactly(arm, capsys):
    """`rostopic echo -p` writes %time in integer ns since the epoch (1.7e18): read as seconds,
    its 1e6 s "period" identified silently wrong (the estimate 69 % off, two scale warnings);
    now one line naming the unit, and declared (time_unit="ns") the stamps are the clean
    ones exactly (subtracted in integers: float64 holds 1.7e18 ns to 256 ns only)."""
    from rledctl.cli.main import main

    ns = 1_700_000_000 * 10**9 + np.arange(arm["t"].size, dtype=np.int64) * 10**6
    path = _csv(arm, "epoch_ns", ns, t_format="%d")
    with pytest.raises(ConfigError, match=r"t in ns\? declare it \(--time-unit ns\)"):
        _load(arm, path)
    log = _load(arm, path, time_unit="ns")
    _same_samples(log, arm["clean"])
    assert log.info["t0"] == "1700000000000000000" and log.Ts == pytest.approx(1e-3, rel=1e-12)
    ms = _csv(arm, "ms", 1e3 * arm["t"])
    with pytest.raises(ConfigError, match=r"median sample period is 1 s.*t in ms\?"):
        _load(arm, ms)
    _same_samples(_load(arm, ms, time_unit="ms"), arm["clean"])
    # the CLI: one line, nothing written; then --time-unit ns identifies the clean estimate
    out = arm["tmp"] / "ident_ns"
    base = ["identify", "two_link", str(arm["tmp"] / "motors.yaml"), "--log", str(path)]
    base += ["--mechanics-only", "--no-figures", "--out", str(out)]
    assert main(base) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--time-unit ns" in err and not out.exists(), err
    assert main([*base, "--time-unit", "ns", "--json"]) == 0
    capsys.readouterr()
    record = json.loads((out / "identification.json").read_text())
    estimate = np.array([a["estimate"] for a in record["alpha_ak"]])
    np.testing.assert_allclose(estimate, arm["alpha"], rtol=1e-9, atol=1e-12)


def test_unix_epoch_seconds_keep_the_period_exact(arm):
    """t ≈ 1.7e9 s in float64 (ulp 2.4e-7 s): the median of the rounded periods was off by up
    to 2.4e-4 of 1 ms, the estimate by 1.2e-4 of max|α| (0.2σ); now the stamps are rebased
    exactly and a uniform log's period is its mean: the clean estimate to round-off."""
    log = _load(arm, _csv(arm, "epoch_s", arm["t"] + 1.7e9))
    np.testing.assert_allclose(_estimate(arm, log), arm["alpha"], rtol=1e-9, atol=1e-12)
    assert log.t[0] == 0.0 and float(log.info["t0"]) == 1.7e9
    assert abs(log.Ts - 1e-3) < 1e-15
    # a uniform log's period is its mean, not the median of its rounded periods
    t = 1.7e9 + 1e-3 * np.arange(arm["t"].size)
    raw = JointLog(t=t, q=arm["q"], I=arm["I"], u=None, joint_names=arm["robot"].joint_names)
    assert abs(raw.Ts - 1e-3) < 1e-9 < abs(float(np.median(np.diff(t))) - 1e-3)


def test_a_gap_of_dropped_packets_splits_the_log_into_its_stretches(arm, capsys):
    """50 ms of dropped packets in the middle (51 periods): load_log still refuses it in one
    line, now naming the split; load_logs (and the CLI) give the two stretches, each its own
    log on its own uniform clock — nothing interpolated across the gap — and the estimate
    from both is the clean log's within 3σ (measured 1.8σ: the filters' edges at the gap
    are lost). Before, the CLI refused the log."""
    from rledctl.cli.main import main

    keep = np.ones(arm["t"].size, bool)
    keep[2000:2050] = False
    path = _csv(arm, "gap", arm["t"][keep], arm["q"][keep], arm["I"][keep])
    with pytest.raises(ConfigError, match="a gap of 0.051 s.*split the log there"):
        _load(arm, path)
    with pytest.warns(Notice, match="1 gap"):
        parts = load_logs(path, arm["robot"], arm["actuators"], **READ)
    assert [p.N for p in parts] == [2000, 1951]
    assert "stretch 1 of 2" in parts[0].source and "stretch 2 of 2" in parts[1].source
    assert all(p.uniform and abs(p.Ts - 1e-3) < 1e-12 for p in parts)
    np.testing.assert_array_equal(parts[1].q, arm["q"][2050:])
    z = np.abs(_estimate(arm, parts) - arm["alpha"]) / arm["std"]
    assert np.max(z[arm["std"] > 0]) < 3.0, np.max(z)
    out = arm["tmp"] / "ident_gap"
    args = ["identify", "two_link", str(arm["tmp"] / "motors.yaml"), "--log", str(path)]
    assert main([*args, "--mechanics-only", "--no-figures", "--out", str(out)]) == 0
    assert "split the log into 2 stretches" in capsys.readouterr().err


def test_repeated_and_reordered_rows_read_as_the_log_and_a_second_run_is_refused(arm):
    """A row logged twice and two rows swapped (a logger's threads) were refused ("time must
    increase strictly"); now the repeat is dropped and the rows sorted (a Notice counts
    them): the clean samples exactly. Two rows at one stamp with other values, and a file
    holding two runs (t back to 0), stay one-line refusals."""
    t, q, I = arm["t"], arm["q"], arm["I"]
    twice = np.insert(np.arange(t.size), 1500, 1500)
    with pytest.warns(Notice, match="1 repeated rows dropped"):
        _same_samples(_load(arm, _csv(arm, "twice", t[twice], q[twice], I[twice])), arm["clean"])
    swap = np.arange(t.size)
    swap[[1500, 1501]] = [1501, 1500]
    with pytest.warns(Notice, match="2 reordered rows"):
        _same_samples(_load(arm, _csv(arm, "swap", t[swap], q[swap], I[swap])), arm["clean"])
    same = t.copy()
    same[1501] = same[1500]
    with pytest.raises(ConfigError, match="line 1503: .* with other values"):
        _load(arm, _csv(arm, "same", same))
    runs = np.concatenate([t[:2000], t[:2001]])
    with pytest.raises(ConfigError, match="goes back 2 s .* two runs in one file"):
        _load(arm, _csv(arm, "runs", runs))


def test_nan_in_a_column_rledctl_ignores_is_ignored_and_a_nan_row_is_a_lost_sample(arm):
    """A gripper's effort column with NaN (a column the two-link arm does not read) refused
    the whole log; now it is ignored (the clean samples exactly). A row with a NaN position is
    a lost sample: dropped (a Notice), its slot refilled on the clock (N kept) and left out of
    the fit with what the fit's filters spread of it. A column with no finite value is still
    one line naming it."""
    n = arm["t"].size
    finger = np.zeros(n)
    finger[100:110] = np.nan
    path = _csv(arm, "nan_extra", arm["t"], extra={"q_finger": np.zeros(n), "I_finger": finger})
    _same_samples(_load(arm, path), arm["clean"])
    q = arm["q"].copy()
    q[1200, 0] = np.nan
    with pytest.warns(Notice, match="1 non finite rows dropped"):
        log = _load(arm, _csv(arm, "nan_row", arm["t"], q))
    assert log.N == n and log.info["conditioning"]["clock"]["missing_slots"] == 1
    np.testing.assert_allclose(np.delete(log.q, 1200, 0), np.delete(arm["q"], 1200, 0), atol=1e-12)
    # three lost samples: their slots interpolated moved the estimate by 7σ (the dither-driven
    # current is rough); now the fit leaves out what its filters spread of them (±0.19 s): the
    # estimate is that of the clean log with the same samples left out, to 0.34σ (measured)
    q[1201:1203, 1] = np.nan
    with pytest.warns(Notice, match="3 non finite rows dropped"):
        lost = _load(arm, _csv(arm, "nan_rows", arm["t"], q))
    assert lost.filled == pytest.approx([1.2, 1.201, 1.202], abs=1e-12)
    same = dataclasses.replace(arm["clean"], filled=lost.filled)
    sigma = np.where(arm["std"] > 0, arm["std"], np.inf)
    shift = np.abs(_estimate(arm, lost) - _estimate(arm, same)) / sigma
    assert np.max(shift) < 0.5, np.max(shift)
    dead = arm["I"].copy()
    dead[:, 1] = np.nan
    with pytest.raises(ConfigError, match="column I_joint2 has no finite value"):
        _load(arm, _csv(arm, "nan_column", arm["t"], I=dead))


def test_a_prismatic_joint_logged_in_mm_is_named():
    """tests/data/lift_arm.urdf (a 0–0.4 m lift): its position in mm was "wrong joint or
    unit?"; now "mm? positions must be in m"."""
    from pathlib import Path

    robot = load_robot(str(Path(__file__).parent / "data" / "lift_arm.urdf"))
    t = 1e-3 * np.arange(200)
    q = np.column_stack([0.2 + 0.1 * np.sin(t), 0.3 * np.sin(2 * t)])
    log = JointLog(
        t=t, q=q * [1e3, 1.0], I=np.zeros((200, 2)), u=None, joint_names=robot.joint_names
    )
    with pytest.raises(ConfigError, match=r"joint 'lift'.*\(mm\? positions must be in m\)"):
        validate_log(log, robot)
    validate_log(
        JointLog(t=t, q=q, I=np.zeros((200, 2)), u=None, joint_names=robot.joint_names), robot
    )


# --------------------------------------------------------------------------------- bags


def _bag(case, name, velocity=None, gripper=False):
    """A rosbag2 (MCAP) of the log: /joint_states at epoch stamps in ns, the arm's joints in
    the other order plus a finger, effort in A; ``velocity`` (N, n) in the velocity field
    (None: empty); ``gripper``: a second driver's messages (two fingers only) in between."""
    ts = get_typestore(Stores.ROS2_HUMBLE)
    JointState = ts.types["sensor_msgs/msg/JointState"]
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    stamps = 1_700_000_000 * 10**9 + np.arange(case["t"].size, dtype=np.int64) * 10**6
    path = case["tmp"] / name

    def message(ns, names, position, velocity, effort):
        header = Header(stamp=Time(sec=int(ns // 10**9), nanosec=int(ns % 10**9)), frame_id="")
        msg = JointState(
            header=header,
            name=names,
            position=np.asarray(position, float),
            velocity=np.asarray(velocity, float),
            effort=np.asarray(effort, float),
        )
        return ts.serialize_cdr(msg, JointState.__msgtype__)

    names = ["joint2", "joint1", "finger"]
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/joint_states", JointState.__msgtype__, typestore=ts)
        for k, ns in enumerate(stamps):
            q, I = case["q"][k], case["I"][k]
            v = [] if velocity is None else [*velocity[k][::-1], 0.0]
            w.write(c, int(ns), message(ns, names, [q[1], q[0], 0.01], v, [I[1], I[0], 0.0]))
            if gripper and k % 10 == 0:
                fingers = ["finger_left", "finger_right"]
                w.write(
                    c, int(ns) + 500_000, message(ns + 500_000, fingers, [0.01] * 2, [], [0.0] * 2)
                )
    return path


def test_a_bag_with_a_second_publisher_on_joint_states_reads_as_the_arms_log(arm):
    """A gripper driver publishing its own JointState messages (two fingers only) on
    /joint_states refused the bag ("joint(s) joint1, joint2 ... not in its names"); now those
    messages are skipped: the same samples as the bag without them."""
    plain = _load(arm, _bag(arm, "plain"))
    _same_samples(_load(arm, _bag(arm, "two_publishers", gripper=True)), plain)
    _same_samples(plain, arm["clean"])


def test_a_csv_with_quoted_cells_reads_as_the_same_log(arm):
    """A spreadsheet's or ``csv.QUOTE_ALL``'s export quotes every cell (``"t","q_joint1"``,
    ``"0.001"``), and one where the comma is the decimal mark separates cells by semicolons:
    both were refused ("missing column(s) t, q_joint1 …"); each is the same log."""
    joints = arm["robot"].joint_names
    header = ["t", *(f"q_{j}" for j in joints), *(f"I_{j}" for j in joints)]
    table = np.column_stack([arm["t"], arm["q"], arm["I"]])
    lines = [",".join(f'"{c}"' for c in header)]
    lines += [",".join(f'"{x!r}"' for x in map(float, row)) for row in table]
    path = arm["tmp"] / "quoted.csv"
    path.write_text("\n".join(lines) + "\n")
    _same_samples(_load(arm, path), arm["clean"])
    # the same with semicolons between the cells and the decimal comma (a German Excel's)
    path.write_text("\n".join(s.replace(",", ";").replace(".", ",") for s in lines) + "\n")
    _same_samples(_load(arm, path), arm["clean"])


def _reads_as_the_clean_log(case, name, lines, notice):
    """``lines`` written as ``name`` and read with the ``notice`` of how: the same samples as
    the clean log and its estimate to round-off. Returns (the log, the file)."""
    path = case["tmp"] / name
    path.write_text("\n".join(lines) + "\n")
    with pytest.warns(Notice, match=notice):
        log = _load(case, path)
    _same_samples(log, case["clean"])
    np.testing.assert_allclose(_estimate(case, log), case["alpha"], rtol=1e-9, atol=1e-12)
    return log, path


def test_rostopic_echo_csv_of_joint_states_reads_as_the_same_log(arm):
    """``rostopic echo -p /joint_states > log.csv`` (ROS 1's CSV: %time and
    field.header.stamp in ns, field.name<k> text cells, field.position<k>, field.effort<k>;
    here the arm's joints in the other order with a finger, and a gripper driver's messages of
    another width in between) was refused ("missing column(s) t, q_joint1"); it is read by the
    names each message carries: the same samples as the clean log, the estimate to
    round-off, the gripper's rows dropped and counted; a message naming only some of the
    robot's joints is refused naming the line."""
    stamps = 1_700_000_000 * 10**9 + np.arange(arm["t"].size, dtype=np.int64) * 10**6
    head = "%time,field.header.seq,field.header.stamp,field.header.frame_id,"
    head += ",".join(f"field.{f}{k}" for f in ("name", "position", "effort") for k in range(3))
    lines = [head]
    for k, ns in enumerate(stamps):
        q, I = arm["q"][k], arm["I"][k]
        cells = [str(ns + 40_000), str(k), str(ns), "", "joint2", "joint1", "finger"]
        cells += [repr(float(x)) for x in (q[1], q[0], 0.01, I[1], I[0], 0.0)]
        lines.append(",".join(cells))
        if k % 25 == 0:  # a gripper driver's message: two fingers, another width
            lines.append(f"{ns + 500_000},{k},{ns + 500_000},,fl,fr,0.01,0.01,0.0,0.0")
    log, path = _reads_as_the_clean_log(
        arm, "rostopic.csv", lines, r"rostopic echo -p.*rows of other messages dropped"
    )
    assert log.info["t0"] == str(stamps[0])  # the header stamps, not the receive times
    partial = lines[:3] + [lines[3].replace("joint1", "elbow")] + lines[4:]  # the second message
    path.write_text("\n".join(partial) + "\n")
    with pytest.raises(ConfigError, match=r"line 4: the message names joint2 but not joint1"):
        _load(arm, path)


def test_a_plotjuggler_csv_of_joint_states_reads_as_the_same_log(arm):
    """PlotJuggler's CSV export (``__time`` in epoch seconds, one column per series named
    ``<topic>/<joint>/position|effort``; here the arm's joints in the other order, the
    header's stamp series, and a gripper topic exported beside it whose samples fall between
    the arm's, its rows' arm cells empty) was refused ("missing column(s) t, q_joint1"); it
    is read by the series names: the same samples as the clean log, the estimate to
    round-off, the gripper's rows dropped and counted. Two topics naming the arm's joints,
    a topic without effort series, and a joint with no series are each one line."""
    t0 = 1_700_000_000
    head = [
        "__time",
        "/gripper/joint_states/finger/position",
        "/joint_states/header/stamp",
        "/joint_states/joint2/position",
        "/joint_states/joint1/position",
        "/joint_states/joint2/effort",
        "/joint_states/joint1/effort",
    ]
    lines = [",".join(head)]
    for k in range(arm["t"].size):
        q, I = arm["q"][k], arm["I"][k]
        stamp = f"{t0 + k // 1000}.{k % 1000:03d}000"  # 1 kHz, as PlotJuggler prints
        cells = [stamp, "", stamp, *(repr(float(x)) for x in (q[1], q[0], I[1], I[0]))]
        lines.append(",".join(cells))
        if k % 25 == 0:  # the gripper's sample, 0.5 ms later
            lines.append(f"{stamp[:-3]}500,0.01,,,,,")
    log, path = _reads_as_the_clean_log(
        arm, "plotjuggler.csv", lines, r"PlotJuggler CSV of /joint_states.*rows of other series"
    )
    assert log.info["t0"] == f"{t0}.000000"
    cases = {
        "two topics": (
            [*head, "/cmd/joint1/position", "/cmd/joint2/position"],
            r"2 topics naming two_link's joints \(/cmd, /joint_states\): export the one",
        ),
        "no effort": (head[:5], r"/joint_states has no effort series"),
        "no joint1": (
            [c for c in head if "joint1" not in c],
            r"no <topic>/<joint>/position series for joint1 of two_link's joints",
        ),
    }
    for columns, message in cases.values():
        keep = [head.index(c) if c in head else None for c in columns]
        body = [
            ",".join(row[k] if k is not None else "0.1" for k in keep)
            for row in (line.split(",") for line in lines[1:])
        ]
        path.write_text("\n".join([",".join(columns), *body]) + "\n")
        with pytest.raises(ConfigError, match=message):
            _load(arm, path)


def test_a_ros1_bag_reads_as_the_same_log(arm):
    """A ROS 1 bag (the format of many real arms' public logs: rosbag record under Noetic)
    of the same /joint_states was refused ("not a rosbag2 bag"); it is read through rosbags'
    AnyReader with the bag's own message definitions: the same samples as the rosbag2 of the
    same messages, and the clean log's estimate to round-off; a file that is not a bag is
    one line naming it."""
    from rosbags.rosbag1 import Writer as Writer1

    ts = get_typestore(Stores.ROS1_NOETIC)
    JointState = ts.types["sensor_msgs/msg/JointState"]
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    stamps = 1_700_000_000 * 10**9 + np.arange(arm["t"].size, dtype=np.int64) * 10**6
    path = arm["tmp"] / "noetic.bag"
    with Writer1(path) as w:
        c = w.add_connection("/joint_states", JointState.__msgtype__, typestore=ts)
        for k, ns in enumerate(stamps):
            q, I = arm["q"][k], arm["I"][k]
            stamp = Time(sec=int(ns // 10**9), nanosec=int(ns % 10**9))
            msg = JointState(
                header=Header(seq=k, stamp=stamp, frame_id=""),
                name=["joint2", "joint1", "finger"],
                position=np.array([q[1], q[0], 0.01]),
                velocity=np.array([], float),
                effort=np.array([I[1], I[0], 0.0]),
            )
            w.write(c, int(ns), ts.serialize_ros1(msg, JointState.__msgtype__))
    log = _load(arm, path)
    _same_samples(log, _load(arm, _bag(arm, "same_as_ros2")))
    _same_samples(log, arm["clean"])
    np.testing.assert_allclose(_estimate(arm, log), arm["alpha"], rtol=1e-9, atol=1e-12)
    broken = arm["tmp"] / "broken.bag"
    broken.write_bytes(b"not a bag")
    with pytest.raises(ConfigError, match=r"broken.bag: unreadable ROS 1 bag"):
        _load(arm, broken)


def test_a_velocity_field_of_zeros_is_not_read_and_one_in_deg_s_is_refused(arm):
    """Drivers that measure no velocity fill JointState.velocity with zeros: it was read as
    the velocity (the conditioning's correlation skipped a flat channel) and the estimate came
    out 48 % off with a scale warning; now a channel constant on a moving joint is not read
    (a Notice) — the estimate is the clean one. A velocity in deg/s (correlation 1, so it
    passed) is refused naming the unit; the true velocity in rad/s passes."""
    n = arm["t"].size
    with pytest.warns(Notice, match="velocity channel of moving joint.*joint1, joint2"):
        log = _load(arm, _bag(arm, "zero_velocity", velocity=np.zeros((n, 2))))
    assert log.v is None and log.info["conditioning"]["velocity_not_measured"] == [
        "joint1",
        "joint2",
    ]
    np.testing.assert_allclose(_estimate(arm, log), arm["alpha"], rtol=1e-9, atol=1e-12)
    v = arm["state"]["v"]
    with pytest.raises(ConfigError, match=r"joint 'joint1'.*57.\d+× the derivative.*deg/s\?"):
        _load(arm, _bag(arm, "velocity_deg", velocity=np.degrees(v)))
    with warnings.catch_warnings():
        warnings.simplefilter("error", Notice)
        assert _load(arm, _bag(arm, "velocity", velocity=v)).v is not None


def test_positions_in_degrees_inside_wide_limits_are_refused(arm):
    """The two-link arm with limits and velocity limits wide enough that its log in degrees
    (28–72°) passes the reader's unit checks: the fit's effort scale k came out 0.0056 /
    0.0018 on the two joints, two warnings, and an estimate and Π far from the truth were
    written (a small motion's k: 0.019 / 0.015, Π missing 8 of 10 true entries); now k below
    1/10 on every revolute joint is one line naming degrees among the wrong units. In rad the
    same robot identifies (k within [0.5, 2])."""
    import re

    text = (arm["robot"].urdf_path).read_text()
    text = re.sub(r'lower="[^"]*"', 'lower="-100"', text)
    text = re.sub(r'upper="[^"]*"', 'upper="100"', text)
    text = re.sub(r'velocity="[^"]*"', 'velocity="1000"', text)
    (arm["tmp"] / "wide.urdf").write_text(text)
    wide = load_robot(str(arm["tmp"] / "wide.urdf"))
    assert wide.joint_names == arm["robot"].joint_names and wide.q_upper[0] == 100
    reg = derive_regressor(wide)
    path = _csv(arm, "degrees", arm["t"], q=np.degrees(arm["q"]))
    log = load_log(path, wide, arm["actuators"], **READ)  # the reader's checks pass
    with pytest.raises(ConfigError, match=r"under 1/10× .* every revolute joint .* degrees"):
        identify(log, wide, arm["actuators"], regressor=reg, mechanics_only=True)
    rad = load_log(_csv(arm, "rad", arm["t"]), wide, arm["actuators"], **READ)
    ident = identify(rad, wide, arm["actuators"], regressor=reg, mechanics_only=True)
    assert np.all((ident.effort_scale > 0.5) & (ident.effort_scale < 2)), ident.effort_scale


def test_a_locked_joint_logged_elsewhere_than_its_lock_is_a_warning(tmp_path):
    """tests/data/lift_arm.urdf with its shoulder locked at 0 (the lift alone actuated): a log
    whose q_shoulder sits at 0.5 rad was read without a word (the column ignored, the model's
    link 0.5 rad away from the arm's); now one warning naming the joint and both values. At
    its lock value: none."""
    from pathlib import Path

    robot = load_robot(
        str(Path(__file__).parent / "data" / "lift_arm.urdf"), locked={"shoulder": 0}
    )
    assert robot.joint_names == ("lift",) and robot.locked_joints == ("shoulder",)
    t = 1e-3 * np.arange(200)
    lift = 0.2 + 0.1 * np.sin(t)

    def csv(name, shoulder):
        table = np.column_stack([t, lift, np.zeros_like(t), np.full_like(t, shoulder)])
        path = tmp_path / name
        np.savetxt(path, table, delimiter=",", header="t,q_lift,I_lift,q_shoulder", comments="")
        return path

    with pytest.warns(UserWarning, match=r"'shoulder' is locked at 0 .* spans \[0.5, 0.5\]"):
        load_log(csv("elsewhere.csv", 0.5), robot, **READ)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        load_log(csv("at_lock.csv", 0.0), robot, **READ)


def test_an_effort_channel_that_lags_the_encoders_is_found_and_read_later(arm, capsys):
    """A logger whose effort channel trails its encoders by 12.3 ms (12.3 samples at 1 kHz: the
    effort stamped late; the delay applied to the plant's current here, the oracle).
    Uncorrected, the estimate moves by hundreds of σ. ``fit_effort_lag`` finds the delay to
    0.5 ms and the estimate returns to within 2σ of the clean log's; a known ``effort_lag``
    gives the same; another delayed log is validated with it; on the clean log no lag is
    found and the estimate is unchanged to the bit."""
    from rledctl.studies.identify import IdentifySettings, validate_identification

    lag = 0.0123
    t = arm["t"]
    delayed_I = np.column_stack([np.interp(t - lag, t, arm["I"][:, i]) for i in range(2)])
    delayed = _load(arm, _csv(arm, "delayed", t, I=delayed_I))

    def run(log, **kw):
        return identify(
            log, arm["robot"], arm["actuators"], regressor=arm["regressor"],
            mechanics_only=True, settings=IdentifySettings(**kw),
        )  # fmt: skip

    plain = run(delayed)
    found = run(delayed, fit_effort_lag=True)
    known = run(delayed, effort_lag=lag)
    (shift,) = set(found.cutoffs["effort_lag_s"])
    assert abs(shift - lag) < 5e-4
    assert any("lag the position by 12" in w for w in found.warnings)
    z_plain = np.abs(plain.alpha_ak - arm["alpha"]) / arm["std"]
    z_found = np.abs(found.alpha_ak - arm["alpha"]) / arm["std"]
    assert np.max(z_plain) > 100.0  # measured 493σ: the delay is not noise to the fit
    assert np.max(z_found) < 2.0  # measured 1.1σ (the delayed current's own interpolation)
    np.testing.assert_allclose(known.alpha_ak, found.alpha_ak, rtol=0, atol=0.2 * arm["std"].max())
    # a second log of the same logger: validated with the lag the identification found
    rms = [validate_identification(x, delayed, arm["regressor"], arm["actuators"]).current_rms
           for x in (found, plain)]  # fmt: skip
    assert np.all(rms[0] < 0.5 * rms[1])
    # the CLI: --effort-lag MS reads it as the known lag, auto finds it; a lag that is not a
    # number is refused by the parser (its usage line, then the reason), nothing written
    from rledctl.cli.main import main

    base = ["identify", "two_link", str(arm["tmp"] / "motors.yaml"), "--log"]
    base += [str(arm["tmp"] / "delayed.csv"), "--mechanics-only", "--no-figures", "--json"]
    for value, expected in (("12.3", lag), ("auto", shift)):
        out = arm["tmp"] / f"ident_lag_{value}"
        assert main([*base, "--effort-lag", value, "--out", str(out)]) == 0
        record = json.loads((out / "identification.json").read_text())
        assert record["cutoffs_Hz"]["effort_lag_s"] == pytest.approx([expected] * 2, abs=1e-9)
    capsys.readouterr()
    assert main([*base, "--effort-lag", "soon", "--out", str(arm["tmp"] / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "'soon': give a lag in milliseconds" in err[-1] and not (arm["tmp"] / "x").exists()
    # the clean log: nothing found, nothing changed
    clean = run(arm["clean"], fit_effort_lag=True)
    assert clean.cutoffs["effort_lag_s"] == [0.0, 0.0]
    assert not any("lag" in w for w in clean.warnings)
    np.testing.assert_array_equal(clean.alpha_ak, arm["alpha"])


def test_a_universal_robots_rtde_recording_is_read_as_it_is_written(arm):
    """A UR arm's own logger (RTDE: its record.py writes space-delimited ``timestamp
    actual_q_0 … actual_qd_0 … actual_current_0 …`` and other fields; ur_rtde the same with
    commas) is read without renaming a column: joint k the robot's k-th, the other fields
    ignored, the estimate the clean log's to round-off; a recording of another joint count is
    refused in one line naming both counts."""
    n = arm["robot"].n
    cells = {"timestamp": arm["t"] + 5321.25}  # seconds since the controller started
    for k in range(n):
        cells[f"target_q_{k}"] = arm["q"][:, k] + 0.01
        cells[f"actual_q_{k}"] = arm["q"][:, k]
    for k in range(n):
        cells[f"actual_current_{k}"] = arm["I"][:, k]
    for k in range(6):
        cells[f"actual_TCP_pose_{k}"] = np.full(arm["t"].size, 0.1 * k)
    cells["robot_mode"] = np.full(arm["t"].size, 7.0)
    for delimiter, name in ((" ", "rtde_record.csv"), (",", "ur_rtde.csv")):
        path = arm["tmp"] / name
        rows = [
            delimiter.join(f"{v:.17g}" for v in row)
            for row in np.column_stack(list(cells.values()))
        ]
        path.write_text(delimiter.join(cells) + "\n" + "\n".join(rows) + "\n")
        with pytest.warns(Notice, match="Universal Robots RTDE recording"):
            log = _load(arm, path)
        _same_samples(log, arm["clean"])
        assert "actual_TCP_pose_0" in log.info["columns_ignored"]
        note = log.info["format"]
        assert "actual_q_k, actual_current_k → q_<joint k>, I_<joint k>" in note, note
        assert f"1: {arm['robot'].joint_names[1]}" in note, note
        np.testing.assert_allclose(_estimate(arm, log), arm["alpha"], rtol=1e-9, atol=1e-12)
    six = {"timestamp": arm["t"], **{f"actual_q_{k}": arm["q"][:, 0] for k in range(6)}}
    path = arm["tmp"] / "six.csv"
    rows = [" ".join(f"{v:.17g}" for v in row) for row in np.column_stack(list(six.values()))]
    path.write_text(" ".join(six) + "\n" + "\n".join(rows) + "\n")
    with pytest.raises(ConfigError, match=r"RTDE recording with 6 joints .* 2 actuated joints"):
        _load(arm, path)


def test_a_friction_sharp_at_reversal_beside_a_smooth_one_is_told_apart(tmp_path):
    """The independent two-link plant with a friction of two parts (tests/independent_plant.py:
    0.12 / 0.06 N·m · tanh(q̇/0.05) + 0.12 / 0.06 N·m · tanh(q̇/0.001) + viscous): one Coulomb
    column cannot be both. With ``static_friction`` the sharp part gets its column (at the ε
    floor, 3× the differentiated velocity's noise) beside the smooth one. The oracle is the
    plant's friction curve over its true K_N from 0.003 to 2 rad/s. On joint 1, whose
    reversals are slow enough to tell the two shapes, the two columns follow it within 10 %
    of its level at speed (measured 8 %) where the one column misses it by 44 % (the residual,
    10 mA of noise, moves by 0.3 %). Joint 2 passes its reversals too fast for the log to tell them
    (measured: its sharp coefficient ≈ 0, the curve as the one column's, 47–53 % off at
    0.003 rad/s): its residual is not worse. Off (the default): the one column's result."""
    from rledctl.studies.identify import IdentifySettings, validate_identification

    friction = {"viscous": [0.05, 0.03], "coulomb": [0.12, 0.06], "coulomb_smoothing": 0.05,
                "static": [0.12, 0.06], "static_smoothing": 1e-3}  # fmt: skip
    case = two_link_independent_log(tmp_path, duration=4.0, **friction)
    case["tmp"] = tmp_path
    robot, actuators = case["robot"], case["actuators"]
    regressor = derive_regressor(robot)
    log = load_log(_csv(case, "two_part", case["t"]), robot, actuators, **READ)

    def run(**kw):
        return identify(log, robot, actuators, regressor=regressor, mechanics_only=True,
                        settings=IdentifySettings(**kw))  # fmt: skip

    one, two = run(), run(static_friction=True)
    assert not np.any(one.cutoffs["static_friction_smoothing"])
    assert one.extra_terms == ()
    eps_s = np.asarray(two.cutoffs["static_friction_smoothing"])
    assert eps_s[0] > 0 and two.cutoffs["coulomb_smoothing"][0] > 3 * eps_s[0]
    KN = case["true"].KN
    v = np.array([0.003, 0.01, 0.03, 0.1, 0.3, 1.0, 2.0])
    errors = {}
    for name, ident in (("one", one), ("two", two)):
        worst = []
        for i in range(2):
            truth = (friction["viscous"][i] * v + friction["coulomb"][i] * np.tanh(v / 0.05)
                     + friction["static"][i] * np.tanh(v / 1e-3)) / KN[i]  # fmt: skip
            e = ident.cutoffs["coulomb_smoothing"][i]
            model = ident.viscous[i] * v + ident.coulomb[i] * np.tanh(v / e)
            if name == "two" and eps_s[i] > 0:
                model = model + ident.extra_terms[i][-1] * (np.tanh(v / eps_s[i]) - np.tanh(v / e))
            level = (friction["coulomb"][i] + friction["static"][i]) / KN[i]
            worst.append(float(np.max(np.abs(model - truth))) / level)
        errors[name] = worst
    assert errors["two"][0] < 0.10 and errors["one"][0] > 0.3, errors
    r_one = validate_identification(one, log, regressor, actuators).current_rms
    r_two = validate_identification(two, log, regressor, actuators).current_rms
    # the current noise (10 mA) dominates the residual: the shape's share of it is small
    assert np.all(r_two <= 1.01 * r_one), (r_one, r_two)
