"""rledctl tune (studies/tune.py), and the issue-10 CLI items around it: --locked /
--actuated-joints, simulate --out's scenario.yaml, simulate --json's divergence cause, check's
URDF velocity/effort limits, robots' joint names, baxter.

Small search budgets: the measured 12-arm table (full settings) is in configs/README.md.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from rledctl.cli.main import main
from rledctl.cli.robot_args import joint_selection
from rledctl.errors import ConfigError
from rledctl.model.robot import load_robot
from rledctl.sim.run import simulate
from rledctl.sim.scenario import load_scenario, scenario_for
from rledctl.studies.sizing import init_robot
from rledctl.studies.tune import TuneSettings, tune, write_tuned_scenario

CONFIGS = Path(__file__).resolve().parent.parent / "configs"

SMALL = TuneSettings(
    gammas=(20.0, 40.0),
    ratios=(1.0, 2.0, 4.0, 8.0),
    scales=(0.7, 1.0),
    sigma_scales=(1.0, 2.0),
    scan_points=2,
    points=3,
    finalists=3,
    backoff=1,
    joint_steps=1,
    verify=1,
    refine_duration=2.0,
)


def test_tune_two_link_beats_the_rule_inside_its_certificate(tmp_path):
    res = init_robot("two_link", tmp_path)
    sc = scenario_for("two_link", res["actuators"]).with_updates(simulation={"duration": 4.0})
    rep = tune(sc, SMALL)
    rule, tuned = rep.rule, rep.tuned
    # the certificate: stable at every point, oscillatory modes inside 1 − margin
    lin = tuned["linear"]
    assert lin["points"] == SMALL.points and lin["max_abs_z"] < 1.0
    assert lin["max_abs_z_fast"] <= 1.0 - rep.margin["margin"] + 1e-12
    assert rep.margin["margin"] == pytest.approx(1 - math.exp(-rep.margin["min_decay"] * 1e-4))
    # rule vs tuned, both simulated over the scenario's duration
    assert rep.improved
    assert tuned["simulation"]["worst_rms"] < rule["simulation"]["worst_rms"]
    assert tuned["simulation"]["max_abs_u"] <= rule["simulation"]["max_abs_u"] * (1 + 1e-9)
    assert lin["rate"] > rule["linear"]["rate"]  # faster certified convergence
    text = rep.format()
    assert "rule (gains: auto)" in text and "tuned" in text and "certified" in text
    # the written scenario holds the tuned numbers and reproduces the tuned run exactly
    path = write_tuned_scenario(sc, rep, tmp_path / "tuned.yaml")
    head = path.read_text().split("name:")[0]
    assert "max|z|" in head and "margin" in head and "worst-joint last-quarter RMS" in head
    loaded = load_scenario(path)
    assert loaded.spec.controller.gains == json.loads(json.dumps(rep.gains))
    m = simulate(loaded, progress=False).metrics
    assert max(m["rms_q_tilde_last_quarter"]) == pytest.approx(
        tuned["simulation"]["worst_rms"], rel=1e-9
    )


def test_cli_tune_six_dof_quick(tmp_path, capsys):
    res = init_robot("ur5", tmp_path)
    out = tmp_path / "t" / "ur5_hybrid_tuned.yaml"  # <scenario name>_tuned.yaml in --out DIR
    argv = ["tune", "ur5", res["actuators"], "--quick", "--duration", "3", "--out", str(out.parent)]
    assert main([*argv, "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["out"] == str(out) and out.is_file()
    r, t = rep["rule"]["simulation"], rep["tuned"]["simulation"]
    assert t["status"] == "ok" and t["worst_rms"] <= r["worst_rms"]
    assert t["max_abs_u"] <= r["max_abs_u"] * (1 + 1e-9) <= 48.0 * (1 + 1e-9)
    assert rep["tuned"]["linear"]["max_abs_z"] < 1.0
    gains = load_scenario(out).spec.controller.gains
    assert isinstance(gains, dict) and len(gains["Gamma"]) == 6 and "auto" not in gains


def test_tune_refuses_other_controllers():
    sc = load_scenario(CONFIGS / "two_link_paper.yaml").with_updates(
        controller={"name": "computed_torque", "gains": {}}
    )
    with pytest.raises(ConfigError, match="'hybrid'"):
        tune(sc, SMALL)


# --------------------------------------------------------------------------- joint selection


def _args(**kw):
    return argparse.Namespace(**{"actuated_joints": None, "locked": None, **kw})


def test_joint_selection_parses_names_and_values():
    none = {"xacro_args": None, "package_paths": None}  # the robot file's options, not given
    assert joint_selection(_args()) == {"actuated_joints": None, "locked": None, **none}
    sel = joint_selection(_args(actuated_joints="a, b", locked=["c,d"]))
    assert sel == {"actuated_joints": ["a", "b"], "locked": ["c", "d"], **none}
    sel = joint_selection(_args(xacro_arg=["prefix:=l_", "x=a=b"], package_path=["."]))
    assert sel["xacro_args"] == {"prefix": "l_", "x": "a=b"}
    assert sel["package_paths"] == [str(Path.cwd().resolve())]
    assert joint_selection(_args(locked=["c=0.5", "d=-1"]))["locked"] == {"c": 0.5, "d": -1.0}
    for bad, match in (
        (["c=0.1", "d"], "every locked joint or for none"),
        (["c=x"], "not a finite number"),
        (["c", "c"], "given twice"),
        (["=1"], "no joint name"),
    ):
        with pytest.raises(ConfigError, match=match):
            joint_selection(_args(locked=bad))


def test_cli_locks_joints_on_regressor_and_init(tmp_path, capsys):
    argv = ["regressor", "double_pendulum", "--locked", "joint2=0.3", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["joint_names"] == ["joint1"] and out["locked_joints"] == ["joint2"]
    argv = ["init", "double_pendulum", "--actuated-joints", "joint2", "--out", str(tmp_path)]
    assert main(argv) == 0
    capsys.readouterr()
    text = (tmp_path / "double_pendulum_actuators.yaml").read_text()
    assert "  joint2:" in text and "  joint1:" not in text
    spec = load_scenario(tmp_path / "double_pendulum.yaml").spec.robot
    assert spec.actuated_joints == ["joint2"]
    assert main(["regressor", "double_pendulum", "--locked", "nope"]) == 2
    assert "cannot lock joint 'nope'" in capsys.readouterr().err


# --------------------------------------------------------------------------- simulate


def test_simulate_out_writes_the_scenario_it_ran(tmp_path, capsys):
    act = str(CONFIGS / "double_pendulum_actuators.yaml")
    common = ["--duration", "0.3", "--no-figures", "--no-check", "--json"]
    first = tmp_path / "first"
    assert main(["simulate", "double_pendulum", act, "--out", str(first), *common]) == 0
    m1 = json.loads(capsys.readouterr().out)
    assert m1["divergence"] is None
    text = (first / "scenario.yaml").read_text()
    assert "gains: auto" in text and "#   gains:" in text  # resolved numbers as a comment
    again = tmp_path / "again"
    assert main(["simulate", str(first / "scenario.yaml"), "--out", str(again), *common]) == 0
    m2 = json.loads(capsys.readouterr().out)
    assert m2["rms_q_tilde_last_quarter"] == m1["rms_q_tilde_last_quarter"]
    # the commented block is the design's numbers: uncommented, it runs the same loop
    lines = text.split("#   gains:")[1].splitlines()
    block = "gains:" + "\n".join(ln[3:] for ln in lines)
    frozen = yaml.safe_load(block)["gains"]
    sc = load_scenario(first / "scenario.yaml")
    g_auto = sc.build().controller.gains
    g_num = sc.with_updates(controller={"gains": frozen}).build().controller.gains
    assert g_num.to_dict() == g_auto.to_dict()


def test_simulate_json_carries_the_divergence_cause(tmp_path, capsys):
    paper = tmp_path / "paper_gains.yaml"
    paper.write_text("name: hybrid\ngains: {}\n")  # the paper's two-link gains: diverge here
    act = str(CONFIGS / "double_pendulum_actuators.yaml")
    argv = ["simulate", "double_pendulum", act, "--controller", str(paper), "--duration", "1"]
    code = main([*argv, "--no-check", "--no-figures", "--json", "--out", str(tmp_path / "o")])
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and out["status"] == "diverged"
    assert 0 < out["divergence"]["t"] < 1 and "exceeds" in out["divergence"]["cause"]


# --------------------------------------------------------------------------- check, robots


def test_check_compares_the_trajectory_with_the_urdf_limits():
    from rledctl.studies.check import _urdf_limits_finding

    sc = load_scenario(CONFIGS / "two_link_paper.yaml")
    assert _urdf_limits_finding(sc.build()).level == "pass"
    fast = sc.with_updates(
        trajectory={
            "type": "sinusoid",
            "offset": [0, 0],
            "amplitude": [0.5, 0.1],
            "frequency": [4.0, 0.2],
        }  # 12.6 rad/s on joint1 > the URDF's 10
    )
    f = _urdf_limits_finding(fast.build())
    assert f.level == "warn" and "joint 'joint1'" in f.message and "velocity limit 10" in f.message
    assert "joint2" not in f.message


def test_robots_json_has_the_joint_names(capsys):
    assert main(["robots", "--json"]) == 0
    robots = {r["name"]: r for r in json.loads(capsys.readouterr().out)["robots"]}
    assert robots["two_link"]["joint_names"] == ["joint1", "joint2"]
    assert len(robots["panda"]["joint_names"]) == 7


def test_baxter_loads_with_its_grippers_locked():
    robot = load_robot("baxter")
    assert robot.n == 15 and "l_gripper_r_finger_joint" in robot.locked_joints
    left = [f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
    arm = load_robot("baxter", actuated_joints=left)
    assert list(arm.joint_names) == left


@pytest.mark.slow
def test_baxter_left_arm_converges_with_init_and_auto(tmp_path):
    left = [f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
    res = init_robot("baxter", tmp_path, actuated_joints=left)
    assert res["problems"] == []
    sc = scenario_for("baxter", res["actuators"], actuated_joints=left)
    m = simulate(sc.with_updates(simulation={"duration": 10.0}), progress=False).metrics
    first = np.asarray(m["rms_q_tilde_first_second"])
    last = np.asarray(m["rms_q_tilde_last_quarter"])
    assert m["status"] == "ok" and np.all(last < 1e-3) and np.all(first / last >= 10)
    assert np.all(np.asarray(m["max_abs_u"]) <= 48.0 * (1 + 1e-9))
