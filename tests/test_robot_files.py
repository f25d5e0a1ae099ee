"""Real arm files load as they come (issue 20 parts 1, 2; issue 24's mimic item): inertias
that break the triangle inequality load with one warning or are balanced on request; gripper
and mimic joints are locked by one rule, mimic joints where their relation puts them."""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from conftest import DATA

from rledctl import ModelError, Notice, load_robot
from rledctl.cli.main import main
from rledctl.model.inertia import nearest_consistent_inertia
from rledctl.model.sources import urdf_path
from rledctl.studies.sizing import EFFORT_CAP, suggest_actuators

CORPUS = DATA / "corpus"

# the forearm's principal moments (kg·m²) and the rotation of its principal axes in the
# <inertial> frame: 0.0231 > 0.0042 + 0.0185 by 0.0004, 1.762 % of 0.0227
FOREARM_MOMENTS = np.array([0.0042, 0.0185, 0.0231])
FOREARM_RPY = (0.3, -0.2, 0.5)


def _forearm_inertia() -> np.ndarray:
    R = pin.rpy.rpyToMatrix(*FOREARM_RPY)
    return R @ np.diag(FOREARM_MOMENTS) @ R.T


def _inertia_xml(I: np.ndarray) -> str:
    I = np.asarray(I, float).tolist()
    return (
        f'ixx="{I[0][0]!r}" ixy="{I[0][1]!r}" ixz="{I[0][2]!r}" iyy="{I[1][1]!r}" '
        f'iyz="{I[1][2]!r}" izz="{I[2][2]!r}"'
    )


def _arm_urdf(path, forearm: np.ndarray, mujoco: bool = False):
    """A 3-joint arm (masses 2.3, 1.7, 0.64 kg) whose 'forearm' has inertia ``forearm``."""
    ext = (
        '<mujoco><compiler discardvisual="true" fusestatic="false" balanceinertia="false" '
        'inertiafromgeom="false" autolimits="true"/></mujoco>'
        if mujoco
        else ""
    )
    text = f"""<?xml version="1.0"?>
<robot name="{path.stem}">{ext}
  <link name="base"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="40" velocity="2"/></joint>
  <link name="upper"><inertial><origin xyz="0.02 0.01 0.11" rpy="0.1 0 0"/><mass value="2.3"/>
    <inertia ixx="0.031" ixy="0.002" ixz="0" iyy="0.027" iyz="0.001" izz="0.0087"/></inertial>
  </link>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="forearm"/>
    <origin xyz="0 0.05 0.27" rpy="0 0.4 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="25" velocity="2"/></joint>
  <link name="forearm"><inertial><origin xyz="0.13 0 0.02" rpy="0 0.2 -0.1"/>
    <mass value="1.7"/><inertia {_inertia_xml(forearm)}/></inertial></link>
  <joint name="wrist" type="revolute"><parent link="forearm"/><child link="hand_link"/>
    <origin xyz="0.25 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="8" velocity="3"/></joint>
  <link name="hand_link"><inertial><origin xyz="0.04 0.003 0"/><mass value="0.64"/>
    <inertia ixx="0.0009" ixy="0" ixz="0.0001" iyy="0.0011" iyz="0" izz="0.0012"/></inertial>
  </link>
</robot>"""
    path.write_text(text)
    return path


def _caught(fn):
    """(result, [UserWarning messages that are not notices], [Notice messages])."""
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        out = fn()
    notes = [str(w.message) for w in seen if issubclass(w.category, Notice)]
    warns = [
        str(w.message)
        for w in seen
        if issubclass(w.category, UserWarning) and not issubclass(w.category, Notice)
    ]
    return out, warns, notes


def _body_inertia(model: pin.Model, joint: str) -> pin.Inertia:
    return model.inertias[model.getJointId(joint)]


# --------------------------------------------------------------------- inertias (part 1)


def test_triangle_violation_loads_as_given_with_one_warning_naming_link_and_percent(tmp_path):
    path = _arm_urdf(tmp_path / "arm.urdf", _forearm_inertia())
    robot, warns, notes = _caught(lambda: load_robot(path))
    assert robot.n == 3 and not notes
    assert len(warns) == 1 and "\n" not in warns[0]
    excess = FOREARM_MOMENTS[2] - FOREARM_MOMENTS[0] - FOREARM_MOMENTS[1]
    percent = 100 * excess / (FOREARM_MOMENTS[0] + FOREARM_MOMENTS[1])
    assert f"{percent:.3g}" == "1.76"
    assert "'forearm' by 1.76 % (0.0231 > 0.0042 + 0.0185 kg·m²)" in warns[0], warns[0]
    assert "--balance-inertia" in warns[0] and "'upper'" not in warns[0]
    assert [v.link for v in robot.inertia_violations] == ["forearm"]
    # loaded as given: the body inertia is Pinocchio's own reading of the file
    as_given = pin.buildModelFromUrdf(str(path))
    for j in ("shoulder", "elbow", "wrist"):
        np.testing.assert_array_equal(
            _body_inertia(robot.model, j).toDynamicParameters(),
            _body_inertia(as_given, j).toDynamicParameters(),
        )


def test_balance_inertia_moves_each_inconsistent_link_to_its_nearest_consistent_inertia(
    tmp_path,
):
    path = _arm_urdf(tmp_path / "arm.urdf", _forearm_inertia())
    robot, warns, notes = _caught(lambda: load_robot(path, balance_inertia=True))
    assert not warns and len(notes) == 1
    assert "'forearm' 0.0042, 0.0185, 0.0231 → 0.004333, 0.01863, 0.02297 kg·m²" in notes[0]
    assert not robot.inertia_violations and [b.link for b in robot.inertia_balance] == ["forearm"]
    as_given = pin.buildModelFromUrdf(str(path))
    for j in ("shoulder", "wrist"):  # consistent links are untouched
        np.testing.assert_array_equal(
            _body_inertia(robot.model, j).toDynamicParameters(),
            _body_inertia(as_given, j).toDynamicParameters(),
        )
    new, old = _body_inertia(robot.model, "elbow"), _body_inertia(as_given, "elbow")
    assert new.mass == old.mass
    np.testing.assert_array_equal(new.lever, old.lever)
    I_new, I_old = np.array(new.inertia), np.array(old.inertia)  # about the COM, joint frame
    d = np.linalg.eigvalsh(I_new)
    assert abs(d[2] - d[0] - d[1]) <= 1e-14 * d[2], d  # on the boundary: the smallest change
    excess = FOREARM_MOMENTS[2] - FOREARM_MOMENTS[0] - FOREARM_MOMENTS[1]
    change = np.linalg.norm(I_new - I_old)
    np.testing.assert_allclose(change, excess / np.sqrt(3), rtol=1e-11)
    # the projection onto a convex set C: <I_old − P, C − P> ≤ 0 for every consistent C
    rng = np.random.default_rng(7)
    worst = -np.inf
    for _ in range(3000):
        Q, _r = np.linalg.qr(rng.normal(size=(3, 3)))
        sigma = rng.exponential(0.01, size=3) * (rng.random(3) > 0.2)  # some on the boundary
        Sigma = Q @ np.diag(sigma) @ Q.T
        C = np.trace(Sigma) * np.eye(3) - Sigma  # consistent: Σ = ½tr(C)·1 − C ⪰ 0
        worst = max(worst, float(np.sum((I_old - I_new) * (C - I_new))))
    assert worst <= 1e-18, worst
    # what the docs compare it with: clipping Σ's negative eigenvalue changes more (e/√2)
    Sigma = 0.5 * np.trace(I_old) * np.eye(3) - I_old
    s, V = np.linalg.eigh(Sigma)
    Sigma_c = V @ np.diag(np.maximum(s, 0)) @ V.T
    clipped = np.trace(Sigma_c) * np.eye(3) - Sigma_c
    np.testing.assert_allclose(np.linalg.norm(clipped - I_old), excess / np.sqrt(2), rtol=1e-11)


def test_balanced_model_rnea_matches_mujoco_on_the_hand_balanced_file(tmp_path):
    import mujoco

    robot = load_robot(_arm_urdf(tmp_path / "arm.urdf", _forearm_inertia()), balance_inertia=True)
    # the oracle: the test's own projection, written into a file MuJoCo reads (its check is
    # strict at the boundary, so d₃ sits 1e-12 relative inside it)
    I = _forearm_inertia()
    d, R = np.linalg.eigh(I)
    e = d[2] - d[0] - d[1]
    d = d + np.array([e / 3, e / 3, -e / 3 - 1e-12 * d[2]])
    oracle = _arm_urdf(tmp_path / "oracle.urdf", R @ np.diag(d) @ R.T, mujoco=True)
    m = mujoco.MjModel.from_xml_string(oracle.read_text())
    data = mujoco.MjData(m)
    assert m.nv == robot.n == 3
    pdata = robot.model.createData()
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, v, a = rng.uniform(-1.5, 1.5, size=(3, 3))
        data.qpos[:], data.qvel[:], data.qacc[:] = q, v, a
        mujoco.mj_inverse(m, data)
        tau = pin.rnea(robot.model, pdata, q, v, a)
        np.testing.assert_allclose(tau, data.qfrc_inverse, rtol=1e-9, atol=1e-9 * np.abs(tau).max())
    # and the unbalanced file differs by more than that: the test can fail
    unbalanced = load_robot(tmp_path / "arm.urdf")
    tau_u = pin.rnea(unbalanced.model, unbalanced.model.createData(), q, v, a)
    assert np.abs(tau_u - data.qfrc_inverse).max() > 1e-6 * np.abs(tau).max()


def test_nearest_consistent_inertia_keeps_a_consistent_one_and_fixes_a_flat_one():
    rod = np.diag([0.0, 0.02, 0.02])  # a thin rod: on the boundary, consistent
    np.testing.assert_array_equal(nearest_consistent_inertia(rod), rod)
    flat = np.diag([0.0, 0.0, 0.03])  # no body has a single non-zero moment
    np.testing.assert_allclose(nearest_consistent_inertia(flat), np.diag([0.01, 0.01, 0.02]))


def test_negative_moment_is_still_refused_in_one_line(tmp_path):
    path = _arm_urdf(tmp_path / "arm.urdf", np.diag([0.004, -0.001, 0.004]))
    with pytest.raises(ModelError, match=r"link 'forearm' <inertial> <inertia>: not positive semi"):
        load_robot(path, balance_inertia=True)


def test_real_xarm6_loads_with_one_warning_and_balances_with_a_note():
    path = CORPUS / "xarm6_robot.urdf"
    robot, warns, notes = _caught(lambda: load_robot(path))
    assert robot.n == 6 and len(warns) == 1 and not notes
    assert "'link2' by 0.742 % (0.0269 > 0.00306 + 0.0236 kg·m²)" in warns[0]
    assert "'link3' by 15.6 %" in warns[0]
    balanced, warns, notes = _caught(lambda: load_robot(path, balance_inertia=True))
    assert not warns and len(notes) == 1
    assert [b.link for b in balanced.inertia_balance] == ["link2", "link3"]
    np.testing.assert_allclose(
        [b.relative for b in balanced.inertia_balance], [3.2e-3, 6.5e-2], rtol=0.02
    )


# --------------------------------------------------------------- grippers, mimic (part 2)


def _frame_placements(model: pin.Model, q: np.ndarray) -> dict[str, np.ndarray]:
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return {
        f.name: data.oMf[i].homogeneous
        for i, f in enumerate(model.frames)
        if f.type == pin.FrameType.BODY
    }


def test_panda_with_fingers_loads_seven_joints_with_the_fingers_on_their_mimic_relation():
    path = urdf_path("panda")  # example-robot-data's panda with its hand and fingers
    robot, warns, notes = _caught(lambda: load_robot("panda"))
    assert robot.n == 7 and not warns and len(notes) == 1
    assert "panda_finger_joint1 = 0.001 m, panda_finger_joint2 = 0.001 m" in notes[0]
    assert "--actuated-joints" in notes[0]
    locked = dict(zip(robot.locked_joints, robot.locked_values, strict=True))
    # the SRDF sets finger 1 to 0.001; finger 2 mimics it (multiplier 1, offset 0)
    assert locked == {"panda_finger_joint1": 0.001, "panda_finger_joint2": 0.001}
    assert robot.mimic_relations == {"panda_finger_joint2": ("panda_finger_joint1", 1.0, 0.0)}
    # the q of the full model the reduction used: every body where the full model puts it
    full = pin.buildModelFromUrdf(str(path))
    theta = np.array([0.3, -0.5, 0.2, -2.0, 0.1, 1.4, 0.6])
    q_full = np.concatenate([theta, [0.001, 0.001]])
    reduced = _frame_placements(robot.model, theta)
    expected = _frame_placements(full, q_full)
    for name in ("panda_leftfinger", "panda_rightfinger", "panda_hand"):
        np.testing.assert_allclose(reduced[name], expected[name], atol=1e-15)
    wrong = _frame_placements(full, np.concatenate([theta, [0.001, 0.0]]))  # issue 24's bug
    moved = reduced["panda_rightfinger"][:3, 3] - wrong["panda_rightfinger"][:3, 3]
    np.testing.assert_allclose(np.linalg.norm(moved), 0.001, rtol=1e-9)


MIMIC_GRIPPER = """
  <joint name="tool_mount" type="fixed"><parent link="hand_link"/><child link="tool"/>
    <origin xyz="0.08 0 0"/></joint>
  <link name="tool"><inertial><mass value="0.37"/>
    <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0005"/></inertial></link>
  <joint name="jaw_left" type="prismatic"><parent link="tool"/><child link="pad_left"/>
    <origin xyz="0.03 0.01 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.1"/></joint>
  <link name="pad_left"><inertial><mass value="0.052"/>
    <inertia ixx="2e-6" ixy="0" ixz="0" iyy="3e-6" iyz="0" izz="4e-6"/></inertial></link>
  <joint name="jaw_right" type="prismatic"><parent link="tool"/><child link="pad_right"/>
    <origin xyz="0.03 -0.01 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="0.2" effort="20" velocity="0.1"/>
    <mimic joint="jaw_left" multiplier="-2" offset="0.1"/></joint>
  <link name="pad_right"><inertial><mass value="0.052"/>
    <inertia ixx="2e-6" ixy="0" ixz="0" iyy="3e-6" iyz="0" izz="4e-6"/></inertial></link>
"""


def _gripper_arm(tmp_path):
    consistent = np.diag([0.004, 0.018, 0.02])
    path = _arm_urdf(tmp_path / "gripper_arm.urdf", consistent)
    path.write_text(path.read_text().replace("</robot>", MIMIC_GRIPPER + "</robot>"))
    return path


@pytest.mark.parametrize(
    ("locked", "jaw_left", "jaw_right"),
    [(None, 0.0, 0.1), ({"jaw_left": 0.013}, 0.013, 0.074), ({"jaw_right": 0.06}, 0.02, 0.06)],
    ids=["reference", "leader-given", "follower-given"],
)
def test_mimic_joint_is_locked_at_multiplier_times_leader_plus_offset(
    tmp_path, locked, jaw_left, jaw_right
):
    path = _gripper_arm(tmp_path)
    robot, warns, notes = _caught(lambda: load_robot(path, locked=locked))
    assert robot.joint_names == ("shoulder", "elbow", "wrist") and not warns
    values = dict(zip(robot.locked_joints, robot.locked_values, strict=True))
    assert values["jaw_left"] == pytest.approx(jaw_left, abs=1e-15)
    assert values["jaw_right"] == pytest.approx(-2 * values["jaw_left"] + 0.1, abs=1e-15)
    assert values["jaw_right"] == pytest.approx(jaw_right, abs=1e-15)
    if locked is None:
        assert len(notes) == 1 and "jaw_right = 0.1 m (mimics jaw_left: -2·q + 0.1)" in notes[0]
    full = pin.buildModelFromUrdf(str(path))
    theta = np.array([0.4, -0.7, 1.1])
    reduced = _frame_placements(robot.model, theta)
    expected = _frame_placements(full, np.concatenate([theta, [jaw_left, jaw_right]]))
    for name in ("pad_left", "pad_right"):
        np.testing.assert_allclose(reduced[name], expected[name], atol=1e-15)


def test_locked_values_that_contradict_a_mimic_relation_are_one_line(tmp_path):
    with pytest.raises(ModelError, match=r"joint 'jaw_right' locked at 0.05, but it mimics 'jaw"):
        load_robot(_gripper_arm(tmp_path), locked={"jaw_left": 0.01, "jaw_right": 0.05})


def test_actuating_gripper_joints_explicitly_says_the_relation_is_not_enforced(tmp_path):
    arm = ["shoulder", "elbow", "wrist"]
    path = _gripper_arm(tmp_path)
    robot, warns, notes = _caught(
        lambda: load_robot(path, actuated_joints=[*arm, "jaw_left", "jaw_right"])
    )
    assert robot.n == 5 and not notes
    assert len(warns) == 1 and "jaw_right actuated on its own" in warns[0]
    robot, warns, notes = _caught(lambda: load_robot(path, actuated_joints=[*arm, "jaw_left"]))
    assert robot.n == 4 and len(warns) == 1 and "jaw_right (mimics jaw_left) locked" in warns[0]


def _gripper_joints(source):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_robot(source).gripper_joints


def test_gripper_rule_on_real_files():
    erd = urdf_path("panda").parents[2]  # example-robot-data's robots/
    so100 = _gripper_joints(erd / "so_arm_description/urdf/so100.urdf")
    assert so100 == ("gripper",)  # wrist_roll moves a link named 'gripper' but carries it
    assert _gripper_joints(erd / "bravo7_description/urdf/bravo7_gripper.urdf") == (
        "bravo_finger1_joint",
        "bravo_finger2_joint",
    )
    xarm = _gripper_joints(CORPUS / "xarm6_with_gripper.urdf")
    assert set(xarm) == {
        "drive_joint",
        "left_finger_joint",
        "left_inner_knuckle_joint",
        "right_outer_knuckle_joint",
        "right_finger_joint",
        "right_inner_knuckle_joint",
    }
    for source in ("ur5", "kinova", "xarm7", "bravo7_no_ee", "double_pendulum"):
        assert _gripper_joints(source) == (), source
    assert _gripper_joints(DATA / "skew_prismatic.urdf") == ()


def test_an_arm_whose_last_link_is_named_hand_keeps_its_wrist(tmp_path):
    robot = load_robot(_arm_urdf(tmp_path / "arm.urdf", np.diag([0.004, 0.018, 0.02])))
    assert robot.joint_names == ("shoulder", "elbow", "wrist") and robot.gripper_joints == ()


def test_the_zoo_has_no_special_cases_the_rule_locks_its_grippers():
    import rledctl.model.sources as zoo

    assert not hasattr(zoo, "ZOO_DEFAULT_LOCKED")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        assert load_robot("z1").locked_joints == ("jointGripper",)
        baxter = load_robot("baxter")
    assert set(baxter.locked_joints) == {
        "l_gripper_l_finger_joint",
        "l_gripper_r_finger_joint",
        "r_gripper_l_finger_joint",
        "r_gripper_r_finger_joint",
    }
    assert baxter.mimic_relations["l_gripper_r_finger_joint"] == (
        "l_gripper_l_finger_joint",
        -1.0,
        0.0,
    )


def test_real_gripper_files_load_without_locking_by_hand():
    erd = urdf_path("panda").parents[2]
    cases = {
        CORPUS / "xarm6_with_gripper.urdf": 6,
        CORPUS / "pybullet_panda.urdf": 7,
        erd / "so_arm_description/urdf/so100.urdf": 5,  # joint and link both named 'gripper'
        erd / "bravo7_description/urdf/bravo7_gripper.urdf": 6,  # fingers without <inertial>
    }
    for path, n in cases.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            assert load_robot(path).n == n, path


def test_a_file_that_is_all_gripper_locks_nothing(tmp_path):
    text = (
        '<robot name="g"><link name="gripper_base"/>'
        + MIMIC_GRIPPER.replace('parent link="hand_link"', 'parent link="gripper_base"')
        + "</robot>"
    )
    path = tmp_path / "g.urdf"
    path.write_text(text)
    robot, warns, _ = _caught(lambda: load_robot(path))
    assert robot.joint_names == ("jaw_left", "jaw_right") and "actuated on its own" in warns[0]


def test_bad_mimic_elements_are_one_line(tmp_path):
    path = _gripper_arm(tmp_path)
    text = path.read_text()
    path.write_text(text.replace('multiplier="-2"', 'multiplier="x"'))
    with pytest.raises(ModelError, match=r"joint 'jaw_right' <mimic multiplier='x'>: expected a"):
        load_robot(path)
    looped = text.replace(
        '<axis xyz="0 1 0"/>\n    <limit lower="0" upper="0.04"',
        '<axis xyz="0 1 0"/><mimic joint="jaw_right"/>\n    <limit lower="0" upper="0.04"',
    )
    path.write_text(looped)
    with pytest.raises(ModelError, match="the mimic relations loop"):
        load_robot(path)


# ------------------------------------------------------------------- CLI, scenario, init


def test_init_with_balance_inertia_writes_it_into_the_scenario_and_prints_a_note(tmp_path, capsys):
    src = CORPUS / "xarm6_robot.urdf"
    assert main(["init", str(src), "--out", str(tmp_path / "as_given")]) == 0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "triangle" in line]
    assert len(lines) == 1 and lines[0].startswith("rledctl: warning: ") and "link2" in lines[0]
    assert main(["init", str(src), "--out", str(tmp_path / "b"), "--balance-inertia"]) == 0
    err = capsys.readouterr().err
    assert "triangle" not in err
    notes = [line for line in err.splitlines() if line.startswith("rledctl: note: ")]
    assert len(notes) == 1 and "'link2' 0.003058, 0.02364, 0.0269 → 0.003124" in notes[0]
    import yaml

    scenario = yaml.safe_load((tmp_path / "b" / "xarm6_robot.yaml").read_text())
    assert scenario["robot"] == {"source": str(src.resolve()), "balance_inertia": True}
    from rledctl.sim.scenario import load_scenario

    built = load_scenario(tmp_path / "b" / "xarm6_robot.yaml").build_robot()
    assert [b.link for b in built.inertia_balance] == ["link2", "link3"]


def test_balance_inertia_reaches_every_robot_command(capsys):
    src = str(CORPUS / "xarm6_robot.urdf")
    assert main(["regressor", src, "--balance-inertia", "--json"]) == 0
    assert "balance_inertia: moved" in capsys.readouterr().err
    for command in ("simulate", "check", "tune", "export", "init", "regressor"):
        assert main([command, "--help"]) == 0
        assert "--balance-inertia" in capsys.readouterr().out, command


def test_init_does_not_size_motors_for_a_placeholder_effort_limit(tmp_path, capsys):
    report = {
        "velocity_limit": np.array([5.0, 2.0]),
        "effort_limit": np.array([1e4, 12.0]),
        "gravity_max": np.array([0.0, 1.9]),
        "D_max": np.array([2.04, 0.37]),
    }
    sug = suggest_actuators(report, 48.0)
    need = np.maximum(3 * report["gravity_max"], 10 * (report["D_max"] + sug["J"]))
    np.testing.assert_allclose(sug["tau_peak"], [EFFORT_CAP * need[0], 12.0])
    assert list(sug["effort_capped"]) == [True, False]
    assert (
        main(["init", str(CORPUS / "TwoJointRobot_w_fixedJoints.urdf"), "--out", str(tmp_path)])
        == 0
    )
    notes = [x for x in capsys.readouterr().err.splitlines() if "effort limits" in x]
    assert len(notes) == 1 and "joint_1 1e+04 → " in notes[0] and "joint_2 1e+04 → " in notes[0]


def test_robot_spec_takes_balance_inertia():
    from rledctl.sim.scenario_spec import RobotSpec

    assert RobotSpec(source="x.urdf").balance_inertia is False
    assert RobotSpec(source="x.urdf", balance_inertia=True).balance_inertia is True


def test_corpus_files_are_the_packaged_ones_without_geometry():
    """tests/data/corpus/README.md: the copies keep every element but <visual>/<collision>."""
    for path in CORPUS.glob("*.urdf"):
        root = ET.parse(path).getroot()
        assert not list(root.iter("visual")) and not list(root.iter("collision")), path
        assert list(root.iter("inertial")), path
    assert (CORPUS / "README.md").is_file() and (CORPUS / "LICENSE.pybullet.txt").is_file()


# ----------------------------------------------------------- issue 30, item 6: files real arms


def _with_camera(path, joint_type: str = "fixed", parent: str = "base", inertia: str = ""):
    """``path``'s arm with a 'camera' link on ``parent`` whose inertia is not positive
    semidefinite (as tiago's antennas: −3.5e-8 kg·m²), through a joint of ``joint_type``."""
    bad = inertia or 'ixx="1e-7" ixy="0" ixz="0" iyy="-4e-8" iyz="0" izz="1e-7"'
    limit = '<limit lower="-1" upper="1" effort="5" velocity="1"/>' if joint_type != "fixed" else ""
    text = path.read_text().replace(
        "</robot>",
        f'<joint name="camera_mount" type="{joint_type}"><parent link="{parent}"/>'
        f'<child link="camera"/><origin xyz="0.1 0 0.05"/><axis xyz="0 0 1"/>{limit}</joint>'
        f'<link name="camera"><inertial><mass value="0.01"/><inertia {bad}/></inertial>'
        "</link></robot>",
    )
    path.write_text(text)
    return path


def test_an_inertia_defect_no_actuated_joint_moves_is_one_notice_and_ignored(tmp_path):
    """A non-PSD inertia on a link welded to the base (a fixed joint, or a locked revolute
    joint on the base) loads with one Notice naming it; the arm's dynamics are the file's
    without that link (Pinocchio on the file with the camera removed)."""
    clean = _arm_urdf(tmp_path / "clean.urdf", np.diag([0.004, 0.005, 0.006]))
    oracle = load_robot(clean)
    for joint_type, locked in (("fixed", None), ("revolute", ["camera_mount"])):
        path = _with_camera(
            _arm_urdf(tmp_path / "arm.urdf", np.diag([0.004, 0.005, 0.006])), joint_type
        )
        robot, warns, notes = _caught(lambda p=path, lk=locked: load_robot(p, locked=lk))
        assert robot.joint_names == ("shoulder", "elbow", "wrist") and not warns
        assert len(notes) == 1 and "\n" not in notes[0], notes
        assert "ignored the inertia defects of camera" in notes[0]
        assert "not positive semidefinite" in notes[0] and "no actuated joint moves it" in notes[0]
        q = np.array([0.3, -0.7, 1.1])
        np.testing.assert_allclose(robot.inertia(q, 0), oracle.inertia(q, 0), rtol=1e-14)
        for r in (robot, oracle):
            r.model.gravity.linear = np.array([0.0, 0.0, -9.81])
        g = [
            pin.computeGeneralizedGravity(r.model, r.model.createData(), q) for r in (robot, oracle)
        ]
        np.testing.assert_allclose(g[0], g[1], rtol=1e-14)


def test_an_inertia_defect_an_actuated_joint_moves_is_still_refused(tmp_path):
    """The same defect on a link an actuated joint moves — actuated itself, fixed to a moving
    link, or below a locked joint that an actuated one carries — is refused in one line."""
    diag = np.diag([0.004, 0.005, 0.006])
    cases = [
        (_with_camera(_arm_urdf(tmp_path / "a.urdf", diag), "revolute"), None),
        (_with_camera(_arm_urdf(tmp_path / "b.urdf", diag), "fixed", "forearm"), None),
        (_with_camera(_arm_urdf(tmp_path / "c.urdf", diag), "revolute", "upper"), ["camera_mount"]),
    ]
    for path, locked in cases:
        with pytest.raises(ModelError, match=r"link 'camera' <inertial> <inertia>: not positive"):
            load_robot(path, locked=locked)
    # a mass without an <inertia> is a defect of the same kind
    path = _arm_urdf(tmp_path / "d.urdf", diag)
    path.write_text(
        path.read_text().replace(
            "</robot>",
            '<joint name="m" type="fixed"><parent '
            'link="base"/><child link="plate"/></joint><link name="plate"><inertial><mass '
            'value="2"/></inertial></link></robot>',
        )
    )
    robot, _, notes = _caught(lambda: load_robot(path))
    assert robot.n == 3 and "mass 2.0 kg but no <inertia>" in notes[0]
    path.write_text(
        path.read_text().replace(
            '<parent link="base"/><child link="plate"/>',
            '<parent link="hand_link"/><child link="plate"/>',
        )
    )
    with pytest.raises(ModelError, match=r"link 'plate' <inertial>: mass 2.0 kg but no <inertia>"):
        load_robot(path)


def test_zoo_tiago_loads_and_its_regressor_identities_hold(capsys):
    """example-robot-data's tiago and tiago_no_hand (non-PSD antennas fixed to the base):
    they load with a Notice, and `rledctl regressor tiago --check` passes."""
    for name in ("tiago", "tiago_no_hand"):
        robot, warns, notes = _caught(lambda n=name: load_robot(n))
        assert "torso_lift_joint" in robot.joint_names and "arm_7_joint" in robot.joint_names
        defect = [n for n in notes if "inertia defects" in n]
        assert len(defect) == 1 and "base_antenna_left_link" in defect[0], notes
    assert main(["regressor", "tiago", "--check", "--json"]) == 0
    import json

    out = json.loads(capsys.readouterr().out)
    assert out["n"] == 12 and out["check"]["ok"] is True, out["check"]


def test_a_zoo_arm_whose_loader_adds_a_free_flyer_loads_fixed_base():
    """so101: example-robot-data's loader adds a free flyer to a fixed-base URDF; rledctl
    loads that URDF fixed to the world, says so, and the model is Pinocchio's of the URDF."""
    robot, _, notes = _caught(lambda: load_robot("so101"))
    assert any("adds a free flyer to so101.urdf" in n and "base fixed" in n for n in notes)
    assert robot.n == 5 and robot.model.nq == 5 and "gripper" in robot.locked_joints
    full = pin.buildModelFromUrdf(str(urdf_path("so101")))
    assert full.joints[1].shortname() != "JointModelFreeFlyer"
    q = np.array([0.2, -0.4, 0.6, -0.3, 0.5])
    reduced = pin.buildReducedModel(full, [full.getJointId("gripper")], pin.neutral(full))
    M = pin.crba(reduced, reduced.createData(), q)
    np.testing.assert_allclose(robot.inertia(q, 0), np.triu(M) + np.triu(M, 1).T, rtol=1e-13)


def test_init_reports_a_prismatic_joint_in_its_units(tmp_path, capsys):
    """tests/data/lift_arm.urdf: a prismatic lift (4 kg carriage + a 1.5 kg link: G = 5.5 kg ·
    9.81 m/s² = 54 N) under a revolute shoulder. init's table and the actuator file say N, kg,
    m/s, N/A for the lift and N·m, kg·m², rad/s for the shoulder."""
    assert main(["init", str(DATA / "lift_arm.urdf"), "--out", str(tmp_path)]) == 0
    rows = {line.split()[0]: line for line in capsys.readouterr().out.splitlines() if line}
    lift, shoulder = rows["lift"].split(), rows["shoulder"].split()
    assert lift[1:3] == ["54", "N"] and lift[3:7] == ["5.5", "…", "5.5", "kg"], lift
    assert "m/s" in lift and "N/A" in lift and "N·m" not in rows["lift"]
    assert not any(unit in shoulder for unit in ("N", "kg", "m/s", "N/A"))
    text = (tmp_path / "lift_arm_actuators.yaml").read_text()
    lift_block = text[text.index("  lift:") : text.index("  shoulder:")]
    assert "prismatic; worst |G| over the range = 53.96 N; D_ii = 5.5 … 5.5 kg" in lift_block
    assert "velocity limit 0.3 m/s" in lift_block and "K_N = 80 N/A" in lift_block
    assert "rad" not in lift_block and "N·m" not in lift_block
    assert "N·m; D_ii" in text[text.index("  shoulder:") :]
