"""rledctl init (studies/sizing.py): the sized template, the holding check, the CLI, the zoo.

The slow test is the issue's acceptance: for every arm of ``rledctl robots``, init + the
default ``simulate ARM ACTUATORS`` scenario (gains: auto) for 10 s on the compiled backend:
status ok, last-quarter RMS q̃ < 1e-3 rad and first-second/last-quarter ≥ 10 on every joint,
|u| within the voltage limit (measured table: configs/README.md). The plant is the rigid-body
dynamics with the sized motors: the URDF's <dynamics damping friction> (on by default, unknown to
the controller; z1 and xarm7 have 1–10 N·m·s/rad and 1–2 N·m) are dropped, as when this
acceptance was set (their effect: configs/README.md, "The URDF's friction").
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rledctl.cli.main import main
from rledctl.model.actuators import load_actuators
from rledctl.model.robot import load_robot
from rledctl.model.sources import bundled_robots, zoo_robots
from rledctl.sim.run import simulate
from rledctl.sim.scenario import load_scenario, scenario_for
from rledctl.studies.sizing import holding_problems, init_robot, joint_report, suggest_actuators


def test_sizing_rule_identities():
    robot = load_robot("double_pendulum")
    rep = joint_report(robot, samples=64)
    assert rep["names"] == list(robot.joint_names)
    assert np.all(rep["D_max"] >= rep["D_min"]) and np.all(rep["D_min"] > 0)
    s = suggest_actuators(rep, voltage=24.0)
    np.testing.assert_allclose(s["KN"], 24.0 / (2 * s["q_dot_max"]))
    np.testing.assert_allclose(s["R"], 24.0 * s["KN"] / (2 * s["tau_peak"]))
    np.testing.assert_allclose(s["Kt"] * s["gear_ratio"], s["KN"])
    np.testing.assert_allclose(s["rotor_inertia"] * s["gear_ratio"] ** 2, s["J"])
    assert np.all(s["tau_peak"] >= 3 * rep["gravity_max"] - 1e-12)
    assert np.all(s["hold_voltage"] <= 24.0 / 6 + 1e-9)  # holding takes ≤ V/6


def test_init_writes_a_template_and_a_scenario(tmp_path):
    res = init_robot("double_pendulum", tmp_path, voltage=12.0)
    robot = load_robot("double_pendulum")
    text = (tmp_path / "double_pendulum_actuators.yaml").read_text()
    for name in robot.joint_names:
        assert f"  {name}:" in text
    assert "worst |G|" in text and "D_ii" in text and "velocity limit" in text
    act = load_actuators(res["actuators"], robot)
    assert np.all(act.voltage_limit == 12.0)
    assert res["problems"] == [] and holding_problems(robot, act) == []
    sc = load_scenario(res["scenario"])
    assert sc.spec.controller.gains == "auto"
    assert sc.build().controller.gains.saturate_voltage


def test_weak_motor_is_named(tmp_path):
    res = init_robot("double_pendulum", tmp_path)
    robot = load_robot("double_pendulum")
    act = load_actuators(res["actuators"], robot)
    weak = replace(act, R=act.R * np.array([1.0, 1e3]))
    lines = holding_problems(robot, weak)
    assert len(lines) == 1 and "'joint2'" in lines[0] and "cannot hold" in lines[0]


def test_cli_init(tmp_path, capsys):
    assert main(["init", "double_pendulum", "--voltage", "24", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "joint1" in out and "hold [V]" in out
    assert (tmp_path / "double_pendulum.yaml").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("robot", [*bundled_robots(), *zoo_robots()])
def test_zoo_init_auto_converges(robot, tmp_path):
    res = init_robot(robot, tmp_path)
    sc = scenario_for(robot, res["actuators"]).with_updates(simulation={"duration": 10.0})
    m = simulate(sc.without_urdf_friction(), backend="compiled", progress=False).metrics
    assert m["status"] == "ok"
    first = np.asarray(m["rms_q_tilde_first_second"])
    last = np.asarray(m["rms_q_tilde_last_quarter"])
    assert np.all(last < 1e-3), last
    assert np.all(first / last >= 10), first / last
    assert np.all(np.asarray(m["max_abs_u"]) <= 48.0 * (1 + 1e-9))
