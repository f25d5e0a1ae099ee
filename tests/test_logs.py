"""Identification logs (logs/joint_log.py): the CSV format, its validation, resampling, and a
simulated run's log carrying exactly the q and I its controller saw."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import robot_by_name

from rledctl.control import LawStepper
from rledctl.errors import ConfigError
from rledctl.logs.joint_log import (
    JointLog,
    log_columns,
    log_from_result,
    read_log_csv,
    resample_uniform,
    write_log_csv,
)
from rledctl.model.actuators import load_actuators
from rledctl.sim.loop import Measurement
from rledctl.sim.run import simulate
from rledctl.sim.scenario import load_scenario

CONFIGS = __import__("pathlib").Path(__file__).parent.parent / "configs"


def _log(N=400, Ts=1e-3, seed=0) -> JointLog:
    rng = np.random.default_rng(seed)
    t = np.arange(N) * Ts
    q = np.column_stack([0.5 + 0.3 * np.sin(2.1 * t), 0.2 + 0.4 * np.cos(1.3 * t)])
    return JointLog(
        t=t,
        q=q,
        I=rng.normal(0.0, 2.0, (N, 2)),
        u=rng.normal(0.0, 5.0, (N, 2)),
        joint_names=("joint1", "joint2"),
    )


@pytest.fixture(scope="module")
def robot():
    return robot_by_name("two_link")


@pytest.fixture(scope="module")
def actuators(robot):
    return load_actuators(CONFIGS / "two_link_actuators.yaml", robot)


def test_a_written_log_reads_back_bit_for_bit_in_the_robots_joint_order(tmp_path, robot):
    log = _log()
    path = write_log_csv(log, tmp_path / "log.csv")
    header = [s for s in path.read_text().splitlines() if not s.startswith("#")][0]
    assert header.split(",") == log_columns(("joint1", "joint2"))
    # columns in another order, and an extra column, read the same
    lines = path.read_text().splitlines()
    data = np.loadtxt(path, delimiter=",", comments="#", skiprows=2)
    order = [0, 3, 2, 1, 6, 5, 4]
    names = ["t", "I_joint1", "q_joint2", "q_joint1", "u_joint2", "u_joint1", "I_joint2"]
    shuffled = tmp_path / "shuffled.csv"
    shuffled.write_text(
        "\n".join(
            [lines[0], ",".join(names + ["q_des_joint1"])]
            + [",".join(f"{v:.17g}" for v in row) + ",0" for row in data[:, order]]
        )
    )
    for p in (path, shuffled):
        back = read_log_csv(p, robot)
        assert back.joint_names == ("joint1", "joint2")
        for name in ("t", "q", "I", "u"):
            np.testing.assert_array_equal(getattr(back, name), getattr(log, name))


def _write(tmp_path, log, edit=None, name="bad.csv"):
    path = write_log_csv(log, tmp_path / name)
    if edit is not None:
        lines = path.read_text().splitlines()
        path.write_text("\n".join(edit(lines)) + "\n")
    return path


@pytest.mark.parametrize(
    "case, expected",
    [
        ("missing_joint", "missing column(s) q_joint2, I_joint2, u_joint2 (joint(s) joint2"),
        ("nan", "column I_joint1 has no finite value"),  # one NaN row: a lost sample
        ("text", "line 53: 'abc' is not a number"),
        ("time_back", "line 54: t = 0.049 s is not after the previous t = 0.049 s, with other"),
        ("degrees", "joint 'joint1': q spans"),
        ("milliamps", "(mA? currents must be in A)"),
        ("millivolts", "(mV? voltages must be in V)"),
        ("gap", "a gap of 0.05 s"),
        ("short", "only 20 samples"),
        ("empty", "empty log"),
    ],
)
def test_a_bad_log_is_one_line_naming_the_file_and_the_problem(
    tmp_path, robot, actuators, case, expected
):
    log = _log()
    a = dataclasses.replace(
        actuators, voltage_limit=np.full(2, 48.0), current_limit=np.full(2, 20.0)
    )
    edit = None
    if case == "missing_joint":

        def edit(lines):
            keep = [0, 1, 3, 5]  # t, q_joint1, I_joint1, u_joint1
            return [lines[0]] + [",".join(r.split(",")[k] for k in keep) for r in lines[1:]]

    elif case == "nan":
        log.I[:, 0] = math.nan
    elif case == "text":

        def edit(lines):
            lines[52] = lines[52].split(",", 1)[0] + ",abc," + lines[52].split(",", 2)[2]
            return lines

    elif case == "time_back":
        log.t[51] = log.t[49]
    elif case == "degrees":
        log = dataclasses.replace(log, q=np.degrees(log.q))
    elif case == "milliamps":
        log = dataclasses.replace(log, I=1000.0 * log.I)
    elif case == "millivolts":
        log = dataclasses.replace(log, u=1000.0 * log.u)
    elif case == "gap":
        log = dataclasses.replace(log, t=np.where(log.t > 0.2, log.t + 0.049, log.t))
    elif case == "short":
        log = dataclasses.replace(log, t=log.t[:20], q=log.q[:20], I=log.I[:20], u=log.u[:20])
    elif case == "empty":

        def edit(lines):
            return ["# nothing here"]

    path = _write(tmp_path, log, edit)
    with pytest.raises(ConfigError) as exc:
        read_log_csv(path, robot, a)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(path)), msg
    assert expected in msg, msg


def test_degrees_are_named_when_the_positions_fit_the_limits_once_converted(tmp_path, robot):
    log = _log()
    path = _write(tmp_path, dataclasses.replace(log, q=np.degrees(log.q)))
    with pytest.raises(ConfigError, match="degrees"):
        read_log_csv(path, robot)


def test_irregular_stamps_are_resampled_with_q_and_I_linear_and_u_held(robot):
    rng = np.random.default_rng(3)
    Ts = 1e-3
    t = np.cumsum(rng.uniform(0.5, 1.5, 500)) * Ts
    t -= t[0]
    q = np.column_stack([0.1 + 2.0 * t, -0.3 + 0.5 * t])  # linear: interpolation is exact
    I = np.column_stack([1.0 - 3.0 * t, 2.0 * t])
    u = rng.normal(size=(500, 2))
    log = JointLog(t=t, q=q, I=I, u=u, joint_names=robot.joint_names)
    assert not log.uniform
    out = resample_uniform(log)
    assert out.uniform and out.Ts == pytest.approx(np.median(np.diff(t)))
    np.testing.assert_allclose(out.q, np.column_stack([0.1 + 2.0 * out.t, -0.3 + 0.5 * out.t]))
    np.testing.assert_allclose(out.I, np.column_stack([1.0 - 3.0 * out.t, 2.0 * out.t]))
    held = np.searchsorted(t, out.t, side="right") - 1  # the last stamp at or before
    np.testing.assert_array_equal(out.u, u[held])


class _Recorder:
    """A plain controller around the redesign that records the q and I it is given."""

    def __init__(self, law):
        self.law, self.seen = LawStepper(law), []
        for k in ("name", "Ts", "n", "theta_min", "theta_max"):
            setattr(self, k, getattr(law, k))
        self.needs_velocity, self.state = False, None

    def reset(self, t0, q0, I0):
        self.law.reset(t0, q0, I0)

    def step(self, t, q_meas, I_meas):
        self.seen.append((t, np.array(q_meas), np.array(I_meas)))
        return self.law.step(t, q_meas, I_meas)

    def log(self):
        return self.law.log()


def test_a_simulated_log_holds_the_q_and_I_the_controller_saw(tmp_path):
    scenario = load_scenario(CONFIGS / "two_link_paper.yaml").with_updates(
        simulation={"duration": 0.05, "log_every": 1},
        measurement={"encoder_counts": 4096, "current_noise_std": 0.05, "seed": 11},
    )
    setup = scenario.build()
    recorder = _Recorder(setup.controller)
    result = simulate(setup.with_changes(controller=recorder), backend="python")
    log = log_from_result(result, setup.measurement, setup.robot.joint_types)
    seen_t = np.array([s[0] for s in recorder.seen])
    first = np.searchsorted(seen_t, seen_t, side="left")  # step is called once per sample
    assert np.unique(first).size == log.N
    np.testing.assert_allclose(log.t, seen_t[np.unique(first)], atol=1e-12)
    q_seen = np.array([s[1] for s in recorder.seen])[np.unique(first)]
    I_seen = np.array([s[2] for s in recorder.seen])[np.unique(first)]
    np.testing.assert_array_equal(log.q, q_seen)
    np.testing.assert_allclose(log.I, I_seen, rtol=0, atol=1e-12)
    assert np.std(log.I - result.I) == pytest.approx(0.05, rel=0.2)  # the noise is there
    np.testing.assert_array_equal(log.u, result.u)


def test_a_log_needs_every_sample_and_a_completed_run():
    scenario = load_scenario(CONFIGS / "two_link_paper.yaml").with_updates(
        simulation={"duration": 0.01, "log_every": 10}
    )
    setup = scenario.build()
    result = simulate(setup, backend="python")
    with pytest.raises(ConfigError, match="log_every: 1"):
        log_from_result(result, Measurement(), setup.robot.joint_types)


def test_simulate_log_csv_writes_a_readable_log_with_the_sensing(tmp_path):
    from rledctl.cli.main import main

    scenario = tmp_path / "s.yaml"
    text = (CONFIGS / "two_link_paper.yaml").read_text()
    text = text.replace(
        "actuators: two_link_actuators.yaml", f"actuators: {CONFIGS}/two_link_actuators.yaml"
    )
    scenario.write_text(text + "measurement: {encoder_counts: 131072, current_noise_std: 0.01}\n")
    out, log_path = tmp_path / "run", tmp_path / "log.csv"
    code = main(
        [
            "simulate",
            str(scenario),
            "--duration",
            "0.1",
            "--out",
            str(out),
            "--no-figures",
            "--no-check",
            "--log-csv",
            str(log_path),
        ]
    )
    assert code == 0
    log = read_log_csv(log_path, robot_by_name("two_link"))
    assert log.N == 1001 and log.Ts == pytest.approx(1e-4)
    quantum = 2 * math.pi / 131072
    np.testing.assert_allclose(log.q / quantum, np.rint(log.q / quantum), atol=1e-6)
    assert "current_noise_std 0.01" in log_path.read_text().splitlines()[2]


def test_a_saved_result_directory_reads_as_the_same_log_as_simulate_log_csv(tmp_path):
    from rledctl.cli.main import main
    from rledctl.logs.readers import load_log

    scenario = tmp_path / "s.yaml"
    text = (
        (CONFIGS / "two_link_paper.yaml")
        .read_text()
        .replace(
            "actuators: two_link_actuators.yaml", f"actuators: {CONFIGS}/two_link_actuators.yaml"
        )
    )
    scenario.write_text(
        text.replace("log_every: 10 ", "log_every: 1  ")
        + "measurement: {encoder_counts: 65536, current_noise_std: 0.02, seed: 5}\n"
    )
    out, log_path = tmp_path / "run", tmp_path / "log.csv"
    args = ["simulate", str(scenario), "--duration", "0.06", "--out", str(out)]
    assert main([*args, "--no-figures", "--no-check", "--log-csv", str(log_path)]) == 0
    robot = robot_by_name("two_link")
    from_dir = load_log(out, robot)
    from_csv = read_log_csv(log_path, robot)
    for name in ("t", "q", "I", "u"):
        np.testing.assert_array_equal(getattr(from_dir, name), getattr(from_csv, name))
    assert from_dir.source == str(out)


def test_a_continuous_joint_logged_wrapped_reads_as_its_continuous_angle(tmp_path):
    """A driver that reports a continuous joint in (−π, π] (the Kinova's joint 4 swinging
    ±0.3 rad about its reference π: 5 wraps in 1 s) writes steps of ≈2π that a differentiated
    q would take for a motion of 6000 rad/s: read_log_csv gives back the continuous angle (to
    round-off of the 2π added), the revolute joints untouched, the wraps counted in
    info["unwrapped"]."""
    from rledctl.model.robot import load_robot

    robot = load_robot("kinova")
    assert robot.joint_types[3] == "continuous" and robot.joint_types[1] == "revolute"
    N = 1000
    t = np.arange(N) * 1e-3
    theta = np.tile(robot.q_reference, (N, 1)) + 0.3 * np.sin(2 * np.pi * 2.5 * t)[:, None]
    wrapped = theta.copy()
    cont = [i for i, k in enumerate(robot.joint_types) if k == "continuous"]
    wrapped[:, cont] = np.angle(np.exp(1j * theta[:, cont]))
    crossings = int(np.sum(np.abs(np.diff(wrapped[:, 3])) > np.pi))
    assert crossings == 5 and np.all(np.abs(np.diff(wrapped[:, [0, 5]], axis=0)) < np.pi)
    I = np.zeros((N, robot.n))
    log = JointLog(t=t, q=wrapped, I=I, u=I.copy(), joint_names=robot.joint_names)
    back = read_log_csv(write_log_csv(log, tmp_path / "wrapped.csv"), robot)
    np.testing.assert_allclose(back.q[:, cont], theta[:, cont], rtol=0, atol=1e-12)
    keep = [i for i in range(robot.n) if i not in cont]
    assert np.array_equal(back.q[:, keep], wrapped[:, keep])
    assert back.info["unwrapped"] == {robot.joint_names[3]: 5}
    # a log of the continuous angle is read as written, nothing recorded
    plain = read_log_csv(
        write_log_csv(dataclasses.replace(log, q=theta), tmp_path / "p.csv"), robot
    )
    assert np.array_equal(plain.q, theta) and "unwrapped" not in plain.info
