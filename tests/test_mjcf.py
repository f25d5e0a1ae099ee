"""MJCF arms (issue 20, part 4; issue 30, item 6): compiled by MuJoCo and the Pinocchio model
built from what MuJoCo compiled, held against MuJoCo on the same file, what rledctl cannot
represent refused on one line, and ``rledctl init`` using the file's motors. A mesh-only arm
of another package (dm_control's Kinova Jaco, a dev dependency) is held against MuJoCo too.

The arm is tests/data/mjcf/ur5_motors.xml: the UR5's kinematics and inertias in MJCF with
torque motors (gear 101, ctrlrange), armature, damping, default classes, angles in degrees,
a tool flange with products of inertia and a gripper whose inertia comes from its geoms.
MuJoCo (a dev dependency) is the independent oracle: M(q) + armature, gravity, inverse
dynamics with damping and forward dynamics, constraints (joint limits) disabled.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
import yaml
from conftest import DATA, relative_error

from rledctl import ModelError, load_robot
from rledctl.cli.main import main
from rledctl.model.actuators import load_actuators
from rledctl.model.mjcf import read_mjcf
from rledctl.sim.run import simulate
from rledctl.sim.scenario import load_scenario
from rledctl.studies.sizing import init_robot

ARM = DATA / "mjcf" / "ur5_motors.xml"


def _mujoco(path):
    """MuJoCo's model of ``path`` with constraints (joint limits, contacts) disabled."""
    mujoco = pytest.importorskip("mujoco")
    m = mujoco.MjModel.from_xml_path(str(path))
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(
        mujoco.mjtDisableBit.mjDSBL_CONTACT
    )
    return mujoco, m, mujoco.MjData(m)


def _agreement(path, samples: int = 25) -> dict[str, float]:
    """Worst relative error of rledctl's model (+ MuJoCo's armature and damping, which the
    RobotModel leaves to the actuators and the plant) against MuJoCo: M, g, τ (mj_inverse),
    q̈ (mj_forward), over random states in [-2, 2]."""
    mujoco, m, d = _mujoco(path)
    robot = load_robot(path)
    model = robot.model.copy()
    model.armature = np.array(m.dof_armature)
    data = model.createData()
    damping = np.array(m.dof_damping)
    rng = np.random.default_rng(7)
    worst = {"M": 0.0, "g": 0.0, "tau": 0.0, "qdd": 0.0}
    for _ in range(samples):
        q, v, a = (rng.uniform(-2, 2, robot.n) for _ in range(3))
        d.qpos[:], d.qvel[:] = q, 0.0
        mujoco.mj_forward(m, d)
        M_mj = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M_mj)
        worst["M"] = max(worst["M"], relative_error(robot.inertia(q, m.dof_armature), M_mj))
        g = pin.computeGeneralizedGravity(model, data, q)
        worst["g"] = max(worst["g"], relative_error(g, d.qfrc_bias))
        d.qvel[:], d.qacc[:] = v, a
        mujoco.mj_inverse(m, d)
        tau = pin.rnea(model, data, q, v, a) + damping * v
        worst["tau"] = max(worst["tau"], relative_error(tau, d.qfrc_inverse))
        d.qfrc_applied[:] = tau
        mujoco.mj_forward(m, d)
        qdd = pin.aba(model, data, q, v, tau - damping * v)
        worst["qdd"] = max(worst["qdd"], relative_error(qdd, d.qacc))
    return worst


def test_mjcf_arm_dynamics_equal_mujocos_to_round_off():
    worst = _agreement(ARM)
    # measured: M 1.8e-15, g 2.7e-15, τ 2.8e-15, q̈ 1e-13 (q̈ through a solve)
    assert worst["M"] < 1e-13 and worst["g"] < 1e-13 and worst["tau"] < 1e-13, worst
    assert worst["qdd"] < 1e-11, worst


def test_mjcf_limits_motors_gravity_and_home_are_the_files():
    robot = load_robot(ARM)
    assert robot.file_format == "mjcf" and robot.urdf_path == ARM.resolve()
    assert robot.name == "ur5_motors" and robot.n == 6
    # ranges in degrees (the compiler default), the class's ±360°, elbow's own ±180°,
    # wrist_3 limited="false"
    np.testing.assert_allclose(robot.q_upper[:5], np.radians([360, 360, 180, 360, 360]))
    assert robot.q_lower[5] == -np.inf and robot.q_upper[5] == np.inf
    # effort limit = gear · max|ctrlrange| (a <motor>, and a bias-free <general>)
    np.testing.assert_allclose(robot.effort_limit, [101 * 1.485] * 3 + [101 * 0.2772] * 3)
    np.testing.assert_array_equal(robot.velocity_limit, np.inf)
    np.testing.assert_allclose(robot.q_reference, [0, -1.5708, 1.5708, -1.5708, -1.5708, 0])
    # the rigid-body model keeps no rotor inertia or friction: they are the actuators' and
    # the plant's
    assert not np.any(robot.model.armature) and not np.any(robot.model.damping)
    desc = read_mjcf(ARM)
    assert [j.armature for j in desc.joints.values()] == [0.18362] * 3 + [0.061206] * 3
    wrist_3, elbow = desc.motors["wrist_3_joint"], desc.motors["elbow_joint"]
    assert (wrist_3.kind, wrist_3.gain, wrist_3.name) == ("torque", 1.0, "wrist_3")
    assert elbow.gear == 101


def test_the_mjcf_arm_is_the_urdf_ur5_without_its_tool(tmp_path):
    """The transcription: without the flange and gripper, the MJCF arm's M and g are those of
    example-robot-data's ur5 URDF (to the URDF's rounded π/2, 1.57079632679)."""
    text = ARM.read_text()
    start = text.index('<body name="tool_flange"')
    end = text.index("</body>", text.index("</body>", text.index('<body name="gripper"')) + 1)
    bare = tmp_path / "ur5_bare.xml"
    bare.write_text(text[:start] + text[end + len("</body>") :])
    mjcf, urdf = load_robot(bare), load_robot("ur5")
    rng = np.random.default_rng(3)
    for q in rng.uniform(-3, 3, (8, 6)):
        assert relative_error(mjcf.inertia(q, np.zeros(6)), urdf.inertia(q, np.zeros(6))) < 1e-9
        g = [pin.computeGeneralizedGravity(r.model, r.model.createData(), q) for r in (mjcf, urdf)]
        assert relative_error(g[0], g[1]) < 1e-9


_PROBE = """<mujoco model="probe">
  <compiler angle="degree"/>
  <option gravity="0.3 0 -9.7"/>
  <worldbody>
    <body name="b1" pos="0 0 0.1">
      <joint name="hinge1" axis="1 0 0" range="-90 60" ref="30"/>
      <inertial pos="0 0.1 0.2" mass="1.3" diaginertia="0.011 0.021 0.031"/>
      <body name="b2" pos="0 0 0.3" euler="10 20 30">
        <joint name="slide2" type="slide" axis="0 1 0" range="-0.5 0.4" ref="0.2"/>
        <inertial pos="0.02 0.1 0.2" mass="2.1" fullinertia="0.05 0.04 0.03 0.001 -0.002 0.003"/>
        <body name="b3" pos="0 0 0.3" quat="0.9 0.1 0.2 0.3">
          <joint name="hinge3" axis="0 1 1" ref="-40"/>
          <geom type="capsule" fromto="0 0 0 0.2 0 0.1" size="0.03" density="2700"/>
          <geom type="box" size="0.02 0.03 0.04" pos="0.2 0 0.1" mass="0.4"
                contype="0" conaffinity="0"/>
          <geom type="sphere" size="0.05" group="4" mass="3" contype="0" conaffinity="0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_what_pinocchios_parser_gets_wrong_is_corrected(tmp_path):
    """Against MuJoCo's compiled model of the same file: a slide joint's range is in metres
    (Pinocchio converts it as degrees), ranges are not shifted by ``ref``, gravity is
    <option gravity>, a visual-only geom (contype = conaffinity = 0) weighs, a geom in a
    group outside inertiagrouprange (5: here, 4 is inside; see below) counts as in MuJoCo."""
    path = tmp_path / "probe.xml"
    path.write_text(_PROBE.replace('group="4"', 'group="6"'))  # outside 0..5: no mass
    mujoco, m, _ = _mujoco(path)
    robot = load_robot(path)
    np.testing.assert_allclose(robot.q_lower[:2], m.jnt_range[:2, 0], rtol=1e-15)
    np.testing.assert_allclose(robot.q_upper[:2], m.jnt_range[:2, 1], rtol=1e-15)
    assert robot.q_lower[2] == -np.inf  # no range: not limited (autolimits)
    np.testing.assert_array_equal(robot.model.gravity.linear, m.opt.gravity)
    np.testing.assert_allclose(robot.q_reference, m.qpos0)  # the joints' ref, in rad and m
    assert sum(i.mass for i in robot.model.inertias) == pytest.approx(sum(m.body_mass), 1e-14)
    worst = _agreement(path)
    assert max(worst.values()) < 1e-11, worst
    path.write_text(_PROBE)  # group 4 is inside 0..5: the sphere weighs 3 kg
    mujoco, m, _ = _mujoco(path)
    assert sum(i.mass for i in load_robot(path).model.inertias) == pytest.approx(
        sum(m.body_mass), 1e-14
    )


def test_includes_and_a_scene_file_load_the_included_arm(tmp_path):
    (tmp_path / "arm.xml").write_text(ARM.read_text())
    scene = tmp_path / "scene.xml"
    scene.write_text(
        '<mujoco model="scene"><include file="arm.xml"/><worldbody><light pos="0 0 3"/>'
        '<geom name="floor" type="plane" size="2 2 0.1"/></worldbody></mujoco>'
    )
    robot = load_robot(scene)
    assert robot.joint_names == load_robot(ARM).joint_names
    worst = _agreement(scene, samples=5)
    assert max(worst.values()) < 1e-11, worst


_BODY = '<inertial pos="0 0 0.1" mass="1" diaginertia="0.01 0.01 0.002"/>'


@pytest.mark.parametrize(
    ("world", "expected"),
    [
        (
            f'<body name="b"><freejoint/>{_BODY}</body>',
            r"body 'b' has a free joint \(<freejoint>\): .*fixed-base",
        ),
        (
            f'<body name="b"><joint name="j" type="ball"/>{_BODY}</body>',
            r"joint 'j' in body 'b' is a ball joint: rledctl supports hinge and slide joints",
        ),
        (
            f'<body name="b"><joint name="j1" axis="1 0 0"/><joint name="j2"/>{_BODY}</body>',
            r"body 'b' has 2 joints \(j1, j2\): rledctl needs one joint per body",
        ),
        (
            f'<body name="b"><joint axis="0 0 1"/>{_BODY}</body>',
            r"body 'b' has a <joint> without a name \(name it",
        ),
        (  # a mesh MuJoCo cannot read: MuJoCo's own message, on one line
            '<body name="b"><joint name="j"/><geom type="mesh" mesh="m"/></body>',
            r"MuJoCo cannot compile it: .*'m\.stl'",
        ),
        (f"<body name='b'>{_BODY}</body>", r"no hinge or slide joint in <worldbody>"),
        (
            f'<body name="b"><joint name="j" class="big"/>{_BODY}</body>',
            r"MuJoCo cannot compile it: .*unknown default class name 'big'",
        ),
    ],
)
def test_what_cannot_be_represented_is_one_line_naming_the_file(tmp_path, world, expected):
    path = tmp_path / "arm.xml"
    asset = '<asset><mesh name="m" file="m.stl"/></asset>' if "mesh=" in world else ""
    path.write_text(f"<mujoco>{asset}<worldbody>{world}</worldbody></mujoco>")
    with pytest.raises(ModelError, match=expected) as err:
        load_robot(path)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_frames_and_inertiafromgeom_true_load_as_mujoco_compiles_them(tmp_path):
    """What Pinocchio's MJCF parser could not read (a <frame>, inertias from geoms with
    inertiafromgeom="true" over a given <inertial>) loads as MuJoCo compiles it."""
    path = tmp_path / "arm.xml"
    path.write_text(
        '<mujoco><compiler inertiafromgeom="true"/><worldbody>'
        '<frame pos="0 0 1" euler="0.3 0 0.2"><body name="b"><joint name="j" axis="0 1 0"/>'
        f'{_BODY}<geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.04"/>'
        '<body name="c" pos="0.3 0 0"><joint name="k" axis="1 1 0"/>'
        '<geom type="box" size="0.05 0.02 0.03" pos="0.05 0 0"/></body></body></frame>'
        "</worldbody></mujoco>"
    )
    _mujoco_, m, _ = _mujoco(path)
    assert m.body_mass[1] == pytest.approx(1000 * np.pi * 0.04**2 * (0.3 + 4 / 3 * 0.04))  # capsule
    robot = load_robot(path)
    assert sum(i.mass for i in robot.model.inertias) == pytest.approx(sum(m.body_mass), 1e-14)
    worst = _agreement(path, samples=10)
    assert max(worst.values()) < 1e-11, worst


def test_malformed_files_are_one_line(tmp_path):
    path = tmp_path / "arm.xml"
    path.write_text("<mujoco><worldbody></mujoco>")
    with pytest.raises(ModelError, match=r"arm\.xml: malformed XML"):
        load_robot(path)
    path.write_text("<sdf version='1.7'/>")
    with pytest.raises(ModelError, match=r"expected <robot> \(URDF\) or <mujoco> \(MJCF\)"):
        load_robot(path)


def test_a_motor_on_a_joint_that_does_not_exist_is_refused_naming_both(tmp_path, capsys):
    """issue 31: ``<motor joint="no_such_joint">`` was dropped without a word (the run said ok
    and check passed). MuJoCo refuses such a file, and so does rledctl since it compiles the
    file with MuJoCo: one line naming the file, the motor and the joint; exit 2 on the CLI."""
    path = tmp_path / "arm.xml"
    path.write_text(ARM.read_text().replace('joint="wrist_2_joint"', 'joint="no_such_joint"'))
    with pytest.raises(ModelError) as info:
        load_robot(path)
    text = str(info.value)
    assert text.startswith(str(path)) and "\n" not in text
    assert "'no_such_joint'" in text and "'wrist_2'" in text, text
    act = tmp_path / "act.yaml"
    act.write_text("L: 0.001\nR: 1\nKe: 0.1\nKN: 0.1\nJ: 0.0001\n")
    assert main(["check", str(path), str(act)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no_such_joint" in err[0] and "wrist_2" in err[0], err


def test_springs_are_said_to_be_unmodelled(tmp_path):
    path = tmp_path / "arm.xml"
    path.write_text(
        f'<mujoco><worldbody><body name="b"><joint name="j" stiffness="3"/>{_BODY}</body>'
        "</worldbody></mujoco>"
    )
    with pytest.warns(UserWarning, match=r"joint stiffness \(springs\) of j is not modelled"):
        load_robot(path)


def test_init_uses_the_mjcf_motors_and_says_so(tmp_path):
    res = init_robot(ARM, tmp_path)
    robot = load_robot(ARM)
    act = load_actuators(res["actuators"], robot)
    sug = res["suggestion"]
    np.testing.assert_array_equal(sug["gear_ratio"], 101.0)
    armature = [0.18362] * 3 + [0.061206] * 3
    np.testing.assert_allclose(act.J, armature, rtol=1e-5)  # 6 digits of rotor_inertia = J/N²
    np.testing.assert_allclose(sug["rotor_inertia"] * 101.0**2, armature, rtol=1e-14)
    assert np.all(sug["tau_peak"] >= robot.effort_limit * (1 - 1e-12))
    notes = " | ".join(res["notes"])
    assert "gear ratio from <motor gear> for every joint (6)" in notes
    assert "torque limit |gear|·ctrlrange" in notes and "J = joint armature" in notes
    assert "damping → the scenario's plant.friction.viscous" in notes
    scenario = yaml.safe_load(open(res["scenario"]))
    assert scenario["robot"] == str(ARM.resolve())
    assert scenario["plant"]["friction"]["viscous"] == [0.8] * 3 + [0.25] * 3
    text = open(res["actuators"]).read()
    assert "from the MJCF: <motor name='elbow'>: gear 101, torque limit 150 N·m" in text
    assert res["problems"] == []


def test_cli_init_then_simulate_an_mjcf_arm(tmp_path, capsys):
    assert main(["init", str(ARM), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "ur5_motors.xml: gear ratio from <motor gear>" in out and "wrote" in out
    run = ["--duration", "1", "--no-figures", "--json"]
    code = main(["simulate", str(tmp_path / "ur5_motors.yaml"), *run, "--out", str(tmp_path / "r")])
    assert code == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["status"] == "ok" and metrics["t_end"] == pytest.approx(1.0)
    assert np.all(np.asarray(metrics["rms_q_tilde_last_quarter"]) < 0.02)


def test_cli_check_and_regressor_take_an_mjcf_arm(tmp_path, capsys):
    assert main(["init", str(ARM), "--out", str(tmp_path)]) == 0
    assert main(["check", str(tmp_path / "ur5_motors.yaml")]) == 0
    assert "0 fail" in capsys.readouterr().out
    assert main(["regressor", str(ARM), "--check", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["format"] == "mjcf" and out["n"] == 6


def test_an_mjcf_arm_is_animated_as_link_geometry():
    from rledctl.viz.scene import robot_scene

    scene = robot_scene(load_robot(ARM))
    assert scene.geometry == "link geometry" and scene.n_triangles > 0
    assert any("MJCF" in note for note in scene.notes)
    frames = {load_robot(ARM).model.frames[b.frame_id].name for b in scene.bodies}
    assert {"upper_arm_link", "forearm_link", "wrist_3_link"} <= frames


@pytest.mark.slow
def test_mjcf_arm_init_converges_over_10_s(tmp_path):
    """init + the defaults (the file's damping in the plant), 10 s compiled: last-quarter RMS
    < 1e-3 rad, ≥ 5× below the first second on every joint (measured: 7.6e-6 … 3.0e-4 rad,
    ratios 31 … 1258)."""
    res = init_robot(ARM, tmp_path)
    m = simulate(load_scenario(res["scenario"]), progress=False).metrics
    first = np.asarray(m["rms_q_tilde_first_second"])
    last = np.asarray(m["rms_q_tilde_last_quarter"])
    assert m["status"] == "ok" and np.all(last < 1e-3) and np.all(first / last >= 5), (first, last)


def _dm_control_file(relative: str):
    """A file of the installed dm_control package (a dev dependency), without importing it."""
    import importlib.util

    spec = importlib.util.find_spec("dm_control")
    assert spec is not None and spec.origin, "dm_control (the dev extra) is not installed"
    from pathlib import Path

    return Path(spec.origin).parent / relative


def _mujoco_M_and_rnea(path, robot, samples: int = 20) -> dict[str, float]:
    """Worst relative error of the RobotModel's M(q) + armature against ``mj_fullM`` and of
    Pinocchio's RNEA (no armature) against ``mj_rne`` (its RNE, which adds no armature) at
    random states: q within the limits, q̇, q̈ ~ U[-2, 2]."""
    mujoco, m, d = _mujoco(path)
    model = robot.model
    data = model.createData()
    rng = np.random.default_rng(11)
    worst = {"M": 0.0, "rnea": 0.0}
    for _ in range(samples):
        q = robot.random_configuration(rng)
        v, a = rng.uniform(-2, 2, (2, robot.n))
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        worst["M"] = max(worst["M"], relative_error(robot.inertia(q, m.dof_armature), M))
        d.qacc[:] = a
        rne = np.zeros(m.nv)
        mujoco.mj_rne(m, d, 1, rne)
        worst["rnea"] = max(worst["rnea"], relative_error(pin.rnea(model, data, q, v, a), rne))
    return worst


def test_a_mesh_only_arm_of_another_package_has_mujocos_M_and_rnea():
    """dm_control's Kinova Jaco (third_party/kinova/jaco_arm.xml): no body has an <inertial>,
    every inertia is MuJoCo's of its mesh geoms (the fixed base's too) — refused before
    rledctl let MuJoCo compile MJCF. M(q) and the RNEA equal MuJoCo's to ≤ 1e-10 relative
    (measured 1.1e-16 and 1.5e-15)."""
    import xml.etree.ElementTree as ET

    path = _dm_control_file("third_party/kinova/jaco_arm.xml")
    root = ET.parse(path).getroot()
    assert not list(root.iter("inertial")) and root.find(".//geom[@mesh='arm']") is not None
    robot = load_robot(path)
    assert robot.joint_names == tuple(f"joint_{k}" for k in range(1, 7))
    np.testing.assert_allclose(robot.q_lower[1:3], [0.820305, 0.331613])
    worst = _mujoco_M_and_rnea(path, robot)
    assert worst["M"] <= 1e-10 and worst["rnea"] <= 1e-10, worst
    # the file's armature, damping and frictionloss reach init (the actuators and the plant)
    desc = read_mjcf(path)
    assert [j.armature for j in desc.joints.values()] == [4.0] * 3 + [2.0] * 3
    assert [j.frictionloss for j in desc.joints.values()] == [2.0] * 3 + [1.0] * 3


ROBOSUITE = DATA / "corpus" / "mjcf"


def test_init_takes_a_gear_of_one_as_no_reduction(tmp_path):
    """robosuite's arms write <motor gear="1" ctrlrange="-80 80">: the control is the joint
    torque and no reduction is stated. init keeps the torque limits (80 … 9 N·m) and sizes
    the reduction by the rule (N = 100, so J = 4e-4·K_N·N = 0.32 kg·m²), not N = 1 (J 100×
    smaller: the arm's own inertia then dominates and the loop converged 20–250× worse)."""
    res = init_robot(ROBOSUITE / "robosuite_sawyer.xml", tmp_path)
    sug = res["suggestion"]
    np.testing.assert_array_equal(sug["gear_ratio"], 100.0)
    np.testing.assert_allclose(sug["J"], 4e-4 * sug["KN"] * 100.0, rtol=1e-14)
    robot = load_robot(ROBOSUITE / "robosuite_sawyer.xml")
    np.testing.assert_array_equal(robot.effort_limit, [80, 80, 40, 40, 9, 9, 9])
    notes = " | ".join(res["notes"])
    assert "gear 1 (control = joint torque, no reduction stated) for every joint (7)" in notes
    assert "gear ratio by the rule (100)" in notes and "torque limit |gear|·ctrlrange" in notes
    # a real gear stays the gear ratio (ur5_motors.xml: 101, test_init_uses_the_mjcf_motors...)
    np.testing.assert_array_equal(
        init_robot(ARM, tmp_path / "ur5")["suggestion"]["gear_ratio"], 101
    )


@pytest.mark.slow
@pytest.mark.parametrize("name", ["robosuite_sawyer", "robosuite_jaco"])
def test_robosuite_arms_converge_through_init_and_simulate(tmp_path, name):
    """init + the defaults, 10 s compiled: last-quarter RMS < 1e-3 rad and ≥ 20× below the
    first second on every joint (measured: Sawyer ≤ 1.6e-4 rad, ratios ≥ 60; Jaco ≤ 1.9e-5,
    ratios ≥ 520; with N = |gear| = 1 before: 4.1e-3 and 4.3e-3 rad, ratios down to 3 and 2.5)."""
    res = init_robot(ROBOSUITE / f"{name}.xml", tmp_path)
    m = simulate(load_scenario(res["scenario"]), progress=False).metrics
    first = np.asarray(m["rms_q_tilde_first_second"])
    last = np.asarray(m["rms_q_tilde_last_quarter"])
    assert m["status"] == "ok" and np.all(last < 1e-3) and np.all(first / last >= 20), (first, last)


@pytest.mark.slow
@pytest.mark.parametrize(
    "relative", ["third_party/kinova/jaco_arm.xml", "mjcf/test_assets/robot_arm.xml"]
)
def test_dm_control_arms_converge_through_init_and_simulate(tmp_path, relative):
    """dm_control's Kinova Jaco (mesh-only bodies, MuJoCo's mesh inertias) and its test robot
    arm, as a user would: init + the defaults (their joints' damping in the plant and in the
    law's friction columns), 10 s compiled: last-quarter RMS < 1e-3 rad and ≥ 20× below the
    first second on every joint (measured: ≤ 7.7e-5 and ≤ 3.4e-5 rad, ratios ≥ 120)."""
    res = init_robot(_dm_control_file(relative), tmp_path)
    m = simulate(load_scenario(res["scenario"]), progress=False).metrics
    first = np.asarray(m["rms_q_tilde_first_second"])
    last = np.asarray(m["rms_q_tilde_last_quarter"])
    assert m["status"] == "ok" and np.all(last < 1e-3) and np.all(first / last >= 20), (first, last)
