"""``rledctl excite``: the Fourier-series trajectory, the optimised excitation, its limits,
its criterion against a plain sinusoid, the files and the one-line errors."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from conftest import regressor_by_name, robot_by_name

from rledctl.cli.main import main
from rledctl.errors import ConfigError
from rledctl.model.actuators import load_actuators
from rledctl.model.trajectory import FourierSeries, trajectory_from_config
from rledctl.sim.run import simulate
from rledctl.sim.scenario import load_scenario
from rledctl.studies.excite import (
    ExcitationProblem,
    design_excitation,
    excitation_limits,
    identification_criterion,
    plain_sinusoid,
)

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
TWO_LINK_ACT = CONFIGS / "two_link_actuators.yaml"
UR5_ACT = CONFIGS / "ur5_actuators.yaml"


def _fourier() -> FourierSeries:
    return FourierSeries(
        0.4,
        q0=[0.2, -0.5],
        a=[[0.6, -0.3, 0.1], [0.2, 0.5, -0.4]],
        b=[[0.1, 0.3, -0.2], [-0.7, 0.0, 0.25]],
    )


# ----------------------------------------------------------------- the trajectory


def test_fourier_derivatives_match_central_differences_of_the_one_below() -> None:
    # (f(t+h) − f(t−h))/(2h) − f'(t) = h²/6 f'''(ξ): with ω_max = 2π·0.4·3 = 7.5 rad/s the
    # remainder is ≤ h²ω²/6 ≈ 9.4e-8 of the derivative's peak; round-off ε|f|/h ≈ 1e-12.
    traj = _fourier()
    h = 1e-4
    t = np.linspace(-3.0, 7.0, 801)
    now = traj.evaluate(t)
    plus, minus = traj.evaluate(t + h), traj.evaluate(t - h)
    for k in range(3):
        numeric = (plus[k] - minus[k]) / (2 * h)
        scale = np.abs(now[k + 1]).max()
        assert np.abs(numeric - now[k + 1]).max() <= 2e-7 * scale, k


def test_fourier_closed_form_at_a_quarter_period() -> None:
    # one joint, f = 0.25 Hz: ω = π/2, at t = 1 s ωt = π/2 and 2ωt = π, so by hand
    # q = q0 + a1/ω + b2/(2ω), q̇ = b1 − a2, q̈ = −ω a1 − 2ω b2, q⁽³⁾ = −ω² b1 + 4ω² a2.
    q0, a1, a2, b1, b2 = 0.3, 0.5, -0.2, 0.1, 0.4
    w = math.pi / 2
    traj = FourierSeries(0.25, [q0], [[a1, a2]], [[b1, b2]])
    q, v, acc, jerk = traj.evaluate(1.0)
    assert q[0] == pytest.approx(q0 + a1 / w + b2 / (2 * w), abs=1e-14)
    assert v[0] == pytest.approx(b1 - a2, abs=1e-14)
    assert acc[0] == pytest.approx(-w * a1 - 2 * w * b2, abs=1e-14)
    assert jerk[0] == pytest.approx(-(w**2) * b1 + 4 * w**2 * a2, abs=1e-14)
    # t = 0: q = q0 − b1/ω − b2/(2ω), q̇ = a1 + a2, q̈ = ω b1 + 2ω b2
    q, v, acc, _ = traj.evaluate(0.0)
    assert q[0] == pytest.approx(q0 - b1 / w - b2 / (2 * w), abs=1e-14)
    assert v[0] == pytest.approx(a1 + a2, abs=1e-14)
    assert acc[0] == pytest.approx(w * b1 + 2 * w * b2, abs=1e-14)
    assert traj.period == 4.0 and traj.harmonics == 2


def test_fourier_section_round_trips_and_bad_sections_name_the_key() -> None:
    traj = _fourier()
    again = trajectory_from_config(traj.to_config(), n=2)
    t = np.linspace(0, 5, 7)
    for x, y in zip(traj.evaluate(t), again.evaluate(t), strict=True):
        np.testing.assert_array_equal(x, y)
    good = traj.to_config()
    for bad, needle in [
        ({**good, "a": [[1.0, 2.0]]}, "trajectory.a: expected 2 lists"),
        ({**good, "b": [[1.0], [2.0]]}, "trajectory.b: 1 harmonics, a has 3"),
        ({**good, "base_frequency": 0}, "trajectory.base_frequency: must be > 0"),
        ({**good, "q0": [0.0, math.nan]}, "trajectory.q0"),
        ({k: v for k, v in good.items() if k != "b"}, "trajectory.b: required"),
        ({**good, "omega": 1}, "trajectory.omega: unknown key"),
    ]:
        with pytest.raises(ConfigError, match=needle.replace("(", r"\(")) as exc:
            trajectory_from_config(bad, n=2)
        assert "\n" not in str(exc.value)


# ----------------------------------------------------------------- the design


def _urdf_limits(robot) -> dict[str, np.ndarray]:
    """Position and velocity limits read from the URDF with yourdfpy (not Pinocchio)."""
    urdf = yourdfpy.URDF.load(str(robot.urdf_path), build_scene_graph=False, load_meshes=False)
    out = {"lower": [], "upper": [], "velocity": []}
    for name in robot.joint_names:
        limit = urdf.joint_map[name].limit
        out["lower"].append(limit.lower)
        out["upper"].append(limit.upper)
        out["velocity"].append(limit.velocity)
    return {k: np.array(v, float) for k, v in out.items()}


def _estimated_voltage_current(robot, act, traj, t):
    """u and I along traj from Pinocchio's RNEA with armature J0 and İ by central differences
    in time (independent of the module's analytic τ̇)."""
    model = robot.model.copy()
    model.armature = np.asarray(act.J0, float)
    data = model.createData()

    def current(times):
        q, v, a, _ = traj.evaluate(times)
        tau = np.array(
            [pin.rnea(model, data, *x) for x in zip(robot.to_pin_q(q), v, a, strict=True)]
        )
        return tau / act.KN0

    h = 1e-5
    I = current(t)
    I_dot = (current(t + h) - current(t - h)) / (2 * h)
    v = traj.evaluate(t)[1]
    return act.L0 * I_dot + act.R0 * I + act.Ke0 * v, I


#: The designs the tests share: robot → (actuator file, duration [s], design options).
DESIGNS = {
    "two_link": (TWO_LINK_ACT, 8.0, dict(harmonics=5, starts=2, max_iterations=100, seed=2)),
    "ur5": (UR5_ACT, 10.0, dict(harmonics=3, starts=1, max_iterations=40, seed=0)),
}


def _design(name: str, **changes):
    """(robot, actuators, design_excitation of DESIGNS[name] at 128 samples, with changes)."""
    path, duration, options = DESIGNS[name]
    robot = robot_by_name(name)
    act = load_actuators(path, robot)
    options = {**options, "samples": 128, "regressor": regressor_by_name(name), **changes}
    return robot, act, design_excitation(robot, act, duration, **options)


@pytest.fixture(scope="module")
def two_link_design():
    return _design("two_link")


@pytest.fixture(scope="module")
def ur5_design():
    return _design("ur5")


@pytest.mark.parametrize("design", ["two_link_design", "ur5_design"])
def test_excitation_stays_within_the_urdf_and_motor_limits_sampled_densely(design, request):
    robot, act, ex = request.getfixturevalue(design)
    traj = ex.trajectory
    assert traj.starts_at_rest() and ex.duration == traj.period
    t = np.linspace(0.0, traj.period, 20001)  # 156× the design's grid
    q, v, acc, _ = traj.evaluate(t)
    urdf = _urdf_limits(robot)
    margin = 0.05 * (urdf["upper"] - urdf["lower"])
    # inside the range less the 5 % margin, 80 % of the velocity limit, the 5 rad/s² bound:
    # between the design's samples too (the grid bounds are tightened by cos(πH/N))
    tol = 1e-9
    assert np.all(q >= urdf["lower"] + margin - tol), q.min(axis=0)
    assert np.all(q <= urdf["upper"] - margin + tol), q.max(axis=0)
    assert np.all(np.abs(v) <= 0.8 * urdf["velocity"] + tol), np.abs(v).max(axis=0)
    assert np.all(np.abs(acc) <= 5.0 + tol), np.abs(acc).max(axis=0)
    u, I = _estimated_voltage_current(robot, act, traj, t[::10])
    limit = np.asarray(act.voltage_limit, float)
    bounded = np.isfinite(limit)
    assert np.all(np.abs(u[:, bounded]) <= 0.8 * limit[bounded] * (1 + 1e-3))
    # the report's peaks are these numbers
    np.testing.assert_allclose(ex.peaks["voltage"], np.abs(u).max(axis=0), rtol=2e-3)
    np.testing.assert_allclose(ex.peaks["current"], np.abs(I).max(axis=0), rtol=2e-3)
    # and the motion is not timid: some bound is (nearly) reached on every joint
    use = np.maximum.reduce(
        [
            np.abs(v).max(axis=0) / (0.8 * urdf["velocity"]),
            np.abs(acc).max(axis=0) / 5.0,
            (q.max(axis=0) - q.min(axis=0)) / (urdf["upper"] - urdf["lower"] - 2 * margin),
        ]
    )
    assert np.all(use > 0.5), use


def _criteria(name: str, design):
    """The plain sinusoid's criterion and the design's, on 1024 samples of its period."""
    _, act, ex = design
    reg = regressor_by_name(name)
    t = np.arange(1024) * (ex.duration / 1024)
    sinusoid = identification_criterion(reg, act, plain_sinusoid(ex.trajectory, t, ex.limits), t)
    return sinusoid, identification_criterion(reg, act, ex.trajectory, t)


def test_excitation_is_better_conditioned_than_the_plain_sinusoid_two_link(two_link_design):
    _, act, ex = two_link_design
    reg = regressor_by_name("two_link")
    sinusoid, optimised = _criteria("two_link", two_link_design)
    # on the design's own grid, the criterion with İ exact is the optimiser's (İ spectral)
    grid = np.arange(ex.samples) * (ex.duration / ex.samples)
    again = identification_criterion(reg, act, ex.trajectory, grid)
    assert again.condition_number == pytest.approx(ex.criterion.condition_number, rel=1e-9)
    start = ex.optimisation["starts"]
    assert min(s["objective"] for s in start) == pytest.approx(again.condition_number, rel=1e-6)
    # measured: 14.4 against 26.0 (1.8×) at seed 2 (1.6–10× over seeds 0–3; 12 starts of the
    # default design reach 12.7: near the optimum). A sinusoid sweeping the whole range is a
    # fair excitation of a 2-link arm; the scenario's 0.2 rad sinusoid scores 3.4e4
    assert sinusoid.condition_number > 1.5 * optimised.condition_number, (
        sinusoid.condition_number,
        optimised.condition_number,
    )
    assert optimised.condition_number < 20


def test_excitation_is_better_conditioned_than_the_plain_sinusoid_ur5(ur5_design):
    sinusoid, optimised = _criteria("ur5", ur5_design)
    # measured: 3.9e2 against 2.0e7 (5e4×; 4.5e3–5e4× over seeds 0–2), the random start 4.8e9
    assert sinusoid.condition_number > 1000 * optimised.condition_number, (
        sinusoid.condition_number,
        optimised.condition_number,
    )
    start = ur5_design[2].optimisation["starts"][0]
    assert start["objective"] < 1e-3 * start["start_objective"]


def test_logdet_criterion_maximises_the_information(two_link_design):
    robot, act, ex = two_link_design
    reg = regressor_by_name("two_link")
    _, _, d_optimal = _design("two_link", criterion="logdet")
    t = np.arange(128) * (8.0 / 128)
    sinusoid = identification_criterion(
        reg, act, plain_sinusoid(d_optimal.trajectory, t, ex.limits), t
    )
    # measured: log det(WᵀW/N) 49.5 against 43.7 (the cond design) and 38.8 (the sinusoid)
    assert d_optimal.criterion.log_det > ex.criterion.log_det + 2.0
    assert d_optimal.criterion.log_det > sinusoid.log_det + 5.0
    assert d_optimal.optimisation["starts"][0]["objective"] < 0  # −log det, minimised


def test_problem_gradient_and_jacobian_match_finite_differences():
    robot = robot_by_name("two_link")
    act = load_actuators(TWO_LINK_ACT, robot).with_true()
    limits = excitation_limits(robot, _with_voltage_limit(act, 30.0), max_acceleration=4.0)
    problem = ExcitationProblem(
        regressor_by_name("two_link"),
        _with_voltage_limit(act, 30.0),
        limits,
        6.0,
        3,
        96,
        "cond",
        True,
        True,
    )
    y = problem.initial_point(np.random.default_rng(5), first=True)
    g, J = problem.gradient(y), problem.jacobian(y)
    h = 1e-6
    for k in range(y.size):
        e = np.zeros_like(y)
        e[k] = h
        numeric = (problem.objective(y + e) - problem.objective(y - e)) / (2 * h)
        assert numeric == pytest.approx(g[k], rel=1e-5, abs=1e-7), k
        numeric_J = (problem.constraints(y + e) - problem.constraints(y - e)) / (2 * h)
        np.testing.assert_allclose(J[:, k], numeric_J, rtol=1e-5, atol=1e-8)


def _with_voltage_limit(act, volts: float):
    from dataclasses import replace

    return replace(act, voltage_limit=np.full(act.n, volts))


def test_fixed_start_begins_at_the_reference_posture_at_rest():
    changes = dict(harmonics=3, starts=1, max_iterations=30, seed=0, start=[0.3, -0.2])
    _, _, ex = _design("two_link", **changes)
    q, v, acc, _ = ex.trajectory.evaluate(0.0)
    np.testing.assert_allclose(q, [0.3, -0.2], atol=1e-12)
    np.testing.assert_allclose(np.r_[v, acc], 0.0, atol=1e-12)
    end = ex.trajectory.evaluate(ex.duration)
    np.testing.assert_allclose(end[0], q, atol=1e-9)


def test_period_must_divide_the_duration_and_limits_must_be_feasible():
    robot = robot_by_name("two_link")
    act = load_actuators(TWO_LINK_ACT, robot)
    reg = regressor_by_name("two_link")
    with pytest.raises(ConfigError, match="too short for one period of 3 s"):
        design_excitation(robot, act, 2.0, period=3.0, regressor=reg)
    with pytest.raises(ConfigError, match="not a whole number of periods of 3 s"):
        design_excitation(robot, act, 7.0, period=3.0, regressor=reg)
    with pytest.raises(ConfigError, match="harmonics must be >= 2"):
        design_excitation(robot, act, 6.0, harmonics=1, regressor=reg)
    # 0.5 V cannot hold the arm: gravity at the reference posture (both links horizontal)
    # needs 9.81 N·m / 1 N·m/A · 1 Ω ≈ 9.8 V
    with pytest.raises(ConfigError, match=r"infeasible limits: at rest at the reference posture"):
        design_excitation(robot, _with_voltage_limit(act, 0.5), 6.0, regressor=reg)
    # the time budget stops the search but keeps a feasible answer
    ex = design_excitation(robot, act, 6.0, harmonics=3, starts=3, time_budget=1e-3, regressor=reg)
    assert len(ex.optimisation["starts"]) == 1


def test_missing_urdf_limits_are_assumed_and_said(tmp_path):
    from rledctl.model.robot import load_robot

    text = robot_by_name("two_link").urdf_path.read_text()
    text = text.replace('type="revolute"', 'type="continuous"').replace(
        '<limit lower="-3.14159" upper="3.14159" velocity="10" effort="100"/>', ""
    )
    urdf = tmp_path / "free.urdf"
    urdf.write_text(text)
    robot = load_robot(urdf)
    act = load_actuators(TWO_LINK_ACT, robot)
    limits = excitation_limits(robot, act)
    said = "\n".join(limits.assumed)
    assert "joint 'joint1': no position limits in the URDF: assumed [-3.142, 3.142] rad" in said
    assert "joint 'joint2': no velocity limit in the URDF: assumed 2 rad/s" in said
    assert "no acceleration bound given: assumed 5 rad/s²" in said
    assert "no voltage_limit in the actuator file for joint1, joint2" in said
    np.testing.assert_allclose(limits.velocity, 0.8 * 2.0)


# ----------------------------------------------------------------- the command


def test_cli_writes_the_files_and_the_yaml_simulates(tmp_path, capsys):
    out = tmp_path / "exc"
    code = main(
        [
            "excite",
            "two_link",
            str(TWO_LINK_ACT),
            "--duration",
            "2",
            "--out",
            str(out),
            "--harmonics",
            "3",
            "--starts",
            "1",
            "--start",
            "reference",
            "--csv-period",
            "0.001",
            "--json",
        ]
    )
    stdout, err = capsys.readouterr()
    assert code == 0, err
    report = json.loads(stdout)
    assert report["simulated"]["status"] == "ok" and report["simulated"]["violations"] == []
    assert (
        report["criterion"]["condition_number"]
        < report["baselines"]["scenario"]["condition_number"]
    )
    assert set(report["out"]) == {"excitation.yaml", "excitation.csv", "report.json", "report.txt"}
    assert json.loads((out / "report.json").read_text())["trajectory"] == report["trajectory"]
    assert "peaks: estimate" in (out / "report.txt").read_text()

    scenario = load_scenario(out / "excitation.yaml")
    setup = scenario.build()
    assert isinstance(setup.trajectory, FourierSeries)
    assert setup.trajectory.to_config() == report["trajectory"]
    assert scenario.spec.simulation.duration == 2.0
    result = simulate(scenario.with_updates(simulation={"duration": 0.2}), backend="python")
    assert result.info["status"] == "ok"
    assert np.abs(result.q_tilde).max() < 1e-3

    with open(out / "excitation.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == [
        "t",
        "q_joint1",
        "q_joint2",
        "qd_joint1",
        "qd_joint2",
        "qdd_joint1",
        "qdd_joint2",
    ]
    table = np.array(rows[1:], float)
    assert table.shape == (2001, 7)
    np.testing.assert_allclose(np.diff(table[:, 0]), 0.001, atol=1e-12)
    q, v, acc, _ = setup.trajectory.evaluate(table[:, 0])
    np.testing.assert_allclose(table[:, 1:], np.hstack([q, v, acc]), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(table[0, 1:3], setup.robot.q_reference, atol=1e-9)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--duration", "2", "--period", "3"], "too short for one period"),
        (["--duration", "7", "--period", "3"], "not a whole number of periods"),
        (["--duration", "6", "--harmonics", "1"], "harmonics must be >= 2"),
        (["--duration", "6", "--margin", "0.6"], "position margin must be in [0, 0.5)"),
        (["--duration", "6", "--fraction", "2"], "limit fraction must be in (0, 1]"),
    ],
)
def test_cli_bad_inputs_are_one_line(tmp_path, capsys, args, needle):
    code = main(["excite", "two_link", str(TWO_LINK_ACT), "--out", str(tmp_path / "x"), *args])
    _, err = capsys.readouterr()
    assert code == 2
    assert _error_lines(err) == [_error_lines(err)[0]] and needle in err, err
    assert not (tmp_path / "x").exists()


def test_an_acceleration_bound_that_leaves_the_arm_unmoved_is_refused_with_the_numbers(
    tmp_path, capsys
):
    """issue 31: ``--max-acceleration 1e-9`` wrote a trajectory of 1e-10 rad (cond 2.9e16)
    with exit 0 and no warning. A periodic q with |q̈| ≤ a over a period T moves at most
    a·T²/4 (|q̇| ≤ a·T/2, as q̇ has zero mean): 4e-9 rad here, so W is singular to the last
    digit: refused, one line with the condition number and the move; nothing written."""
    out = tmp_path / "x"
    args = ["excite", "two_link", str(TWO_LINK_ACT), "--out", str(out), "--duration", "4"]
    code = main([*args, "--max-acceleration", "1e-9", "--starts", "1", "--no-sim"])
    _, err = capsys.readouterr()
    assert code == 2 and not out.exists(), err
    (line,) = _error_lines(err)
    assert "no identifiable excitation" in line and "max cond(W_b) = " in line, line
    assert "|q̈| ≤ 1e-09 rad/s² (--max-acceleration)" in line, line
    moved = float(line.split("' ")[1].split(" rad")[0])
    assert 0 <= moved <= 1e-9 * 4**2 / 4, line
    # 1e-3 rad/s²: it moves ~4e-4 rad, cond ~6e7: written, with a warning giving the number
    code = main([*args, "--max-acceleration", "1e-3", "--starts", "1", "--no-sim"])
    _, err = capsys.readouterr()
    warned = [w for w in err.splitlines() if w.startswith("rledctl: warning: excite: a poor")]
    assert code == 0 and len(warned) == 1, err
    cond = float(warned[0].split("max cond(W_b) = ")[1].split()[0])
    assert cond > 1e4
    report = json.loads((out / "report.json").read_text())
    assert report["criterion"]["condition_number"] == pytest.approx(cond, rel=1e-2)


def test_cli_infeasible_voltage_is_one_line(tmp_path, capsys):
    text = TWO_LINK_ACT.read_text().replace("    R: 1.0 ", "    voltage_limit: 0.5\n    R: 1.0 ")
    act = tmp_path / "weak.yaml"
    act.write_text(text)
    code = main(["excite", "two_link", str(act), "--duration", "6", "--out", str(tmp_path / "x")])
    _, err = capsys.readouterr()
    assert code == 2 and "infeasible limits" in err and "voltage_limit" in err, err
    assert len(_error_lines(err)) == 1, err


def _error_lines(err: str) -> list[str]:
    """stderr without the progress lines: the error must be one ``rledctl: error:`` line."""
    lines = [line for line in err.splitlines() if not line.startswith("rledctl excite: ")]
    assert all(line.startswith("rledctl: error: ") for line in lines), lines
    return lines


@pytest.mark.slow
def test_seven_dof_excitation_beats_the_sinusoid_and_simulates(tmp_path, capsys):
    code = main(
        [
            "excite",
            str(CONFIGS / "panda.yaml"),
            "--duration",
            "10",
            "--out",
            str(tmp_path),
            "--json",
        ]
    )
    stdout, err = capsys.readouterr()
    assert code == 0, err
    report = json.loads(stdout)
    assert report["simulated"]["status"] == "ok", report["simulated"]
    assert report["improvement"]["sinusoid"] > 10, report["improvement"]
    assert report["simulated"]["violations"] == [], report["simulated"]["violations"]


def test_a_reference_posture_on_a_joint_limit_still_gives_a_feasible_start(tmp_path):
    """The xArm7's reference posture has joint 4 at 0 rad, its URDF range [−0.19, 3.93] rad,
    [0.014, 3.72] after excite's 5 % margin: the first start, the reference posture clipped
    to that range, sat on the bound with no room and its round-off past it ("infeasible
    limits: … joint 'joint4' needs q = 1.85 rad from the range's centre (bound 1.85)", on
    every call). It is taken 5 % of the range inside: the design runs, inside the limits."""
    from rledctl.studies.sizing import init_robot

    robot = robot_by_name("xarm7")
    act = load_actuators(init_robot("xarm7", tmp_path)["actuators"], robot)
    ex = design_excitation(
        robot,
        act,
        4.0,
        regressor=regressor_by_name("xarm7"),
        harmonics=2,
        starts=1,
        max_iterations=1,
        samples=96,
        electrical=False,
    )
    q0 = ex.trajectory.evaluate(0.0)[0]
    lo, hi = ex.limits.q_lower, ex.limits.q_upper
    assert np.all((lo <= q0) & (q0 <= hi)), (q0, lo, hi)
    assert q0[3] >= lo[3] + 0.04 * (hi[3] - lo[3]), (q0[3], lo[3])
    assert np.all(ex.peaks["q_min"] >= lo - 1e-9) and np.all(ex.peaks["q_max"] <= hi + 1e-9)
