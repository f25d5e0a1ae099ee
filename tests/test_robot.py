"""Robot loading: zoo, bundled and URDF sources, locking, continuous joints, and one clear
line for every URDF that cannot be used."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import DATA, robot_by_name
from file_errors import check_file_errors

from rledctl import ModelError, load_robot
from rledctl.model.sources import bundled_robots

GOOD_LINK = """
  <link name="{name}">
    <inertial><origin xyz="0.1 0 0"/><mass value="{mass}"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>"""


def _urdf(
    tmp_path,
    joint_type="revolute",
    mass="1.0",
    ixx="0.01",
    extra_joint="",
    link2=None,
    filename="arm.urdf",
):
    link2 = link2 if link2 is not None else GOOD_LINK.format(name="l2", mass=mass, ixx=ixx)
    text = f"""<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  {GOOD_LINK.format(name="l1", mass="1.0", ixx="0.01")}
  <joint name="j2" type="{joint_type}"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>{extra_joint}</joint>
  {link2}
</robot>"""
    path = tmp_path / filename
    path.write_text(text)
    return path


def test_zoo_arms_load_with_their_joint_types_and_default_locks():
    panda = robot_by_name("panda")
    assert panda.n == 7 and set(panda.locked_joints) == {
        "panda_finger_joint1",
        "panda_finger_joint2",
    }
    kinova = robot_by_name("kinova")
    assert kinova.joint_types.count("continuous") == 3 and kinova.model.nq == 9
    assert robot_by_name("ur5").n == 6 and robot_by_name("z1").n == 6
    assert robot_by_name("skew_prismatic").joint_types == (
        "revolute",
        "prismatic",
        "continuous",
        "revolute",
    )


def test_bundled_two_link_is_a_vertical_planar_arm_under_gravity():
    assert "two_link" in bundled_robots()
    robot = load_robot("two_link")
    assert robot.n == 2 and robot.joint_names == ("joint1", "joint2")
    data = robot.model.createData()
    g = pin.computeGeneralizedGravity(robot.model, data, np.zeros(2))
    assert np.all(np.abs(g) > 1.0), "gravity must load both joints in the horizontal pose"


def test_to_pin_q_round_trip_for_continuous_joints(rng):
    robot = robot_by_name("kinova")
    theta = rng.uniform(-np.pi, np.pi, size=(10, robot.n))
    q_pin = robot.to_pin_q(theta)
    assert q_pin.shape == (10, 9)
    np.testing.assert_allclose(robot.from_pin_q(q_pin), theta, atol=1e-12)
    np.testing.assert_allclose(q_pin[:, 0] ** 2 + q_pin[:, 1] ** 2, 1.0)


def test_actuated_and_locked_joints_by_name():
    robot = load_robot("ur5", locked={"wrist_3_joint": 0.5})
    assert robot.n == 5 and robot.locked_joints == ("wrist_3_joint",)
    assert robot.locked_values == (0.5,)
    sub = load_robot("ur5", actuated_joints=["shoulder_lift_joint", "elbow_joint"])
    assert sub.joint_names == ("shoulder_lift_joint", "elbow_joint")


def test_unsupported_joints_and_names_are_refused_with_the_joint_named(tmp_path):
    with pytest.raises(ModelError, match="joint 'j2' is planar"):
        load_robot(_urdf(tmp_path, joint_type="planar"))
    with pytest.raises(ModelError, match="joint 'j2' is free-flyer"):
        load_robot(_urdf(tmp_path, joint_type="floating"))
    mimic = '<mimic joint="j1" multiplier="1"/>'
    # a mimic joint is locked by default (issue 20); this one mimics the arm joint j1, so
    # one warning says it does not follow j1
    with pytest.warns(UserWarning, match=r"j2 \(mimics j1\) locked where the relation puts"):
        assert load_robot(_urdf(tmp_path, extra_joint=mimic)).n == 1
    assert load_robot(_urdf(tmp_path, extra_joint=mimic), locked=["j2"]).n == 1
    bad = _edit(
        _urdf(tmp_path, filename="bad_mimic.urdf"),
        '<axis xyz="0 0 1"/>',
        '<axis xyz="0 0 1"/><mimic joint="nope"/>',
    )
    with pytest.raises(ModelError, match=r"joint 'j1' <mimic joint='nope'>: not another mov"):
        load_robot(bad)
    with pytest.raises(ModelError, match="cannot lock joint 'nope'"):
        load_robot("ur5", locked=["nope"])
    with pytest.raises(ModelError, match="cannot actuate joint 'nope'"):
        load_robot("ur5", actuated_joints=["nope"])
    with pytest.raises(ModelError, match="unknown robot 'not_a_robot'"):
        load_robot("not_a_robot")


@pytest.mark.parametrize(
    ("kwargs", "expected"),
    [
        ({"mass": "-1.0"}, r"link 'l2' <inertial>: mass -1.0 must be finite and non-negative"),
        ({"mass": "abc"}, r"link 'l2' <inertial>: mass 'abc' is not a number"),
        ({"ixx": "-0.5"}, r"link 'l2' <inertial> <inertia>: not positive semidefinite"),
        (
            {"link2": '<link name="l2"/>'},
            r"link 'l2' \(child of moving joint 'j2'\) has no <inertial>",
        ),
    ],
)
def test_unusable_urdf_gets_one_line_naming_the_file_and_the_element(tmp_path, kwargs, expected):
    path = _urdf(tmp_path, **kwargs)
    with pytest.raises(ModelError, match=expected) as err:
        load_robot(path)
    message = str(err.value)
    assert message.startswith(str(path)) and "\n" not in message


def test_missing_and_malformed_files(tmp_path):
    cases = [
        ("missing.urdf", None, "URDF file not found"),
        (
            "bad.urdf",
            "<robot name='x'><link name='a'></robot>",
            r"bad.urdf: malformed XML: mismatched tag: line 1",
        ),
        ("other.urdf", "<sdf/>", "root element is <sdf>"),
    ]
    check_file_errors(load_robot, ModelError, tmp_path, cases)


def test_random_configuration_respects_limits(rng):
    robot = robot_by_name("panda")
    q = robot.random_configuration(rng, 500)
    assert np.all(q >= robot.q_lower) and np.all(q <= robot.q_upper)
    dp = robot_by_name("double_pendulum")  # URDF writes lower = upper = 0: no limit
    assert np.all(np.isinf(dp.q_lower)) and np.ptp(dp.random_configuration(rng, 50)) > 1.0
    assert DATA.is_dir()


def test_unresolvable_package_meshes_warn_but_the_robot_loads(tmp_path):
    visual = (
        '<link name="l2"><visual><geometry><mesh filename="package://my_arm/meshes/l2.stl"/>'
        "</geometry></visual>"
        '<inertial><origin xyz="0.1 0 0"/><mass value="1.0"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'
    )
    path = _urdf(tmp_path, link2=visual)
    with pytest.warns(UserWarning, match=r"1 mesh file\(s\) not found .*dynamics need no meshes"):
        robot = load_robot(path)
    assert robot.n == 2


def test_urdf_without_meshes_loads_without_warnings(tmp_path, recwarn):
    robot = load_robot(_urdf(tmp_path))
    assert robot.n == 2
    assert not [w for w in recwarn if "mesh" in str(w.message)]


# --- descriptions that used to run as "ok" (issue 13): physics and Pinocchio's rules ----------

_LOOP = '<joint name="back" type="fixed"><parent link="l2"/><child link="l1"/></joint>'
_POINT = (
    '<link name="{name}"><inertial><origin xyz="0.05 0 0"/><mass value="{mass}"/>'
    '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>'
)


def _edit(path, old, new, count=1):
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, count))
    return path


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (('lower="-1" upper="1"', 'lower="1" upper="-1"'), r"joint 'j1' <limit .*>: lower > upper"),
        (('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'), r"joint 'j1' <axis xyz='0 0 0'>: a zero"),
        (('<axis xyz="0 0 1"/>', '<axis xyz="0 nan 1"/>'), r"joint 'j1' <axis .*>: expected 3 f"),
        (('velocity="1"/></joint>', 'velocity="-1"/></joint>'), r"<limit velocity='-1'>: must be"),
        (("</robot>", _LOOP + "</robot>"), r"link 'l1' is the child of joints 'j1' and 'back'"),
        (('<parent link="base"/>', '<parent link="l2"/>'), r"kinematic loop l1 → l2 → l1"),
        (("</robot>", '<link name="stray"/></robot>'), r"2 root links \('base', 'stray'\)"),
        (('mass value="1.0"', 'mass value="1e30"'), r"link 'l1' <inertial>: mass 1e\+30 kg is bey"),
        (('mass value="1.0"', 'mass value="inf"'), r"mass inf must be finite"),
        (
            (
                'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"',
                'ixx="0.01" iyy="-0.01" izz="0.03"',
            ),
            r"link 'l1' <inertial> <inertia>: not positive semidefinite",
        ),
        (('<joint name="j2"', '<joint name="j1"'), r"two joints are named 'j1'"),
        (('<origin xyz="0.3 0 0"/>', '<origin xyz="0.3 0"/>'), r"joint 'j2' <origin xyz='0.3 0'>"),
    ],
    ids=[
        "inverted-limits",
        "zero-axis",
        "nan-axis",
        "negative-velocity",
        "link-child-twice",
        "cycle",
        "two-roots",
        "huge-mass",
        "inf-mass",
        "negative-moment",
        "duplicate-joint",
        "short-origin",
    ],
)
def test_physically_impossible_urdf_is_one_line_naming_the_element(tmp_path, edit, expected):
    path = _edit(_urdf(tmp_path), *edit)
    with pytest.raises(ModelError, match=expected) as err:
        load_robot(path)
    message = str(err.value)
    assert message.startswith(str(path)) and "\n" not in message


def test_a_joint_moving_no_mass_is_refused_unless_locked(tmp_path):
    massless = (
        '<link name="l2"><inertial><mass value="0"/>'
        '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>'
    )
    path = _urdf(tmp_path, link2=massless)
    with pytest.raises(ModelError, match=r"joint 'j2' moves no mass: link 'l2'"):
        load_robot(path)
    assert load_robot(path, locked=["j2"]).n == 1
    # mass further down the chain counts: j2 carries l2 (massless) and a massive l3
    carried = massless + (
        '<joint name="j3" type="fixed"><parent link="l2"/><child link="l3"/>'
        '<origin xyz="0.2 0 0"/></joint>' + _POINT.format(name="l3", mass="0.5")
    )
    assert load_robot(_urdf(tmp_path, link2=carried, filename="carried.urdf")).n == 2


def test_point_masses_with_zero_inertia_are_accepted(tmp_path):
    """A tool/sensor frame: zero (or tiny) mass and zero inertia on a fixed joint, and a point
    mass with zero inertia on a moving joint; the mass counts in the dynamics."""
    tool = (
        '<joint name="tool_joint" type="fixed"><parent link="l2"/><child link="tool"/>'
        '<origin xyz="0.2 0 0"/></joint>'
        + _POINT.format(name="tool", mass="0.3")
        + '<joint name="frame_joint" type="fixed"><parent link="tool"/><child link="frame"/>'
        "</joint>" + _POINT.format(name="frame", mass="0.0001")
    )
    with_tool = load_robot(_edit(_urdf(tmp_path), "</robot>", tool + "</robot>"))
    plain = load_robot(_urdf(tmp_path, filename="plain.urdf"))
    assert with_tool.n == plain.n == 2
    mass = [sum(robot.model.inertias[i].mass for i in range(3)) for robot in (with_tool, plain)]
    assert mass[0] == pytest.approx(mass[1] + 0.3001)
    moving = load_robot(
        _urdf(tmp_path, link2=_POINT.format(name="l2", mass="0.5"), filename="m.urdf")
    )
    assert moving.model.inertias[2].mass == 0.5


def test_a_non_unit_axis_is_normalised(tmp_path):
    ref = load_robot(_urdf(tmp_path))
    scaled = load_robot(
        _edit(_urdf(tmp_path, filename="s.urdf"), '<axis xyz="0 1 0"/>', '<axis xyz="0 3 0"/>')
    )
    q, v, a = np.array([0.3, -0.4]), np.array([0.5, 1.0]), np.array([-1.0, 2.0])
    np.testing.assert_allclose(
        pin.rnea(scaled.model, scaled.model.createData(), q, v, a),
        pin.rnea(ref.model, ref.model.createData(), q, v, a),
        rtol=1e-14,
    )


def test_the_parser_output_is_folded_into_the_one_line(tmp_path, capfd):
    """urdfdom prints its errors on fd 2; rledctl captures them into its own line."""
    path = _edit(
        _urdf(tmp_path), '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>', "</joint>"
    )
    with pytest.raises(ModelError) as err:
        load_robot(path)
    assert "j1" in str(err.value) and "does not specify limits" in str(err.value)
    captured = capfd.readouterr()
    assert captured.err == "" and captured.out == ""


def test_yourdfpy_parses_a_urdf_once_per_content(tmp_path, monkeypatch):
    """The yourdfpy check is remembered by content (issue 22: its import costs ~0.4 s per
    command): the same bytes are not parsed again, changed bytes are, and `rledctl cache
    clear` forgets the markers (a file it refuses leaves no marker: it raises first)."""
    import shutil

    import yourdfpy

    from rledctl.model.sources import urdf_path
    from rledctl.model.urdf import clear_check_markers

    monkeypatch.setenv("RLEDCTL_CACHE_DIR", str(tmp_path / "cache"))
    calls = []
    original = yourdfpy.URDF.load

    def counting(*args, **kwargs):
        calls.append(args[0])
        return original(*args, **kwargs)

    monkeypatch.setattr(yourdfpy.URDF, "load", counting)
    urdf = tmp_path / "arm.urdf"
    shutil.copy(urdf_path("two_link"), urdf)
    load_robot(str(urdf))
    load_robot(str(urdf))
    assert len(calls) == 1
    urdf.write_text(urdf.read_text() + "\n<!-- edited -->\n")
    load_robot(str(urdf))
    assert len(calls) == 2
    assert clear_check_markers() == 2
    load_robot(str(urdf))
    assert len(calls) == 3


@pytest.mark.parametrize(
    ("srdf", "said"),
    [
        ("<robot name='panda'><group_state name='x' group='all'>", "unexpected end of data"),
        ("<robot name='panda'></robot>", "it has no posture 'default' (postures: none)"),
        (None, "file not found"),
    ],
    ids=["malformed", "no-posture", "missing"],
)
def test_an_srdf_that_loses_the_reference_posture_is_said_naming_the_file(
    tmp_path, monkeypatch, srdf, said
):
    """issue 31: a broken SRDF silently lost the reference posture (the arm's q_reference, the
    locked joints' values, init's start). The posture is still lost, but one Notice names
    the file and why."""
    import dataclasses
    import warnings

    import rledctl.model.robot as robot_module
    from rledctl.errors import Notice
    from rledctl.model.sources import resolve_source

    good = load_robot("panda").q_reference  # the SRDF's 'default' posture
    path = tmp_path / "panda.srdf"
    if srdf is not None:
        path.write_text(srdf)
    source = dataclasses.replace(resolve_source("panda"), srdf=path)
    monkeypatch.setattr(robot_module, "resolve_source", lambda *_a, **_k: source)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = load_robot("panda")
    notes = [str(w.message) for w in caught if issubclass(w.category, Notice)]
    notes = [m for m in notes if ".srdf" in m]
    assert len(notes) == 1 and notes[0].startswith(f"{path}: the reference posture 'default'")
    assert said in notes[0], notes
    # what was lost: the SRDF's posture (joint 2 at -0.785 rad) for the neutral one
    assert good[1] == pytest.approx(-0.785398) and robot.q_reference[1] == 0.0
