"""xacro arms (issue 20, part 3): expanded with the PyPI xacro, ``$(find PKG)`` and
``package://`` resolved on disk, the expansion cached by content, errors on one line, and
``rledctl init`` → ``rledctl simulate`` with no hand conversion.

The arm is tests/data/xacro: a 4-dof arm of aluminium tubes in a ROS-style workspace
(``ws/src/demo_arm_description`` with its ``package.xml``; its macros in the package
``demo_arm_common``, whose directory is ``common_macros``, found by its package.xml; an
optional gripper in ``extra/gripper_pkg``, outside the workspace, found only with
``--package-path``). The masses are checked against the tube formula computed here.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import DATA

from rledctl import ModelError, load_robot
from rledctl.cli.main import main
from rledctl.model.packages import find_package, resolve_package_uri
from rledctl.model.xacro import clear_expansions, expand_xacro, expansions
from rledctl.sim.run import simulate
from rledctl.sim.scenario import load_scenario

XACRO = DATA / "xacro"
ARM = XACRO / "ws/src/demo_arm_description/urdf/demo_arm.urdf.xacro"
EXTRA = XACRO / "extra"


@pytest.fixture(autouse=True)
def _own_cache(monkeypatch, tmp_path):
    """Each test expands into its own cache (the expansions are counted and cleared)."""
    monkeypatch.setenv("RLEDCTL_CACHE_DIR", str(tmp_path / "cache"))


def _tube_mass(r_o: float, L: float, m_motor: float, t: float = 0.003) -> float:
    """Aluminium tube (2700 kg/m³) of outer radius r_o, wall t, length L, plus its motor."""
    return math.pi * (r_o**2 - (r_o - t) ** 2) * L * 2700.0 + m_motor


def _joint_mass(robot, joint: str) -> float:
    return robot.model.inertias[robot.model.getJointId(joint)].mass


def test_find_package_by_manifest_name_by_directory_and_by_package_path():
    start = ARM
    # a sibling package whose directory (common_macros) is not its name (demo_arm_common)
    assert find_package("demo_arm_common", start) == (XACRO / "ws/src/common_macros").resolve()
    # the package holding the file, an ancestor
    own = find_package("demo_arm_description", start)
    assert own == (XACRO / "ws/src/demo_arm_description").resolve()
    # outside the ancestors: only through a package path (searched below it)
    assert find_package("demo_gripper", start) is None
    assert find_package("demo_gripper", start, [EXTRA]) == (EXTRA / "gripper_pkg").resolve()
    mesh = resolve_package_uri("package://demo_arm_description/meshes/base.stl", start)
    assert mesh == own / "meshes/base.stl"
    assert resolve_package_uri("package://demo_arm_description/meshes/none.stl", start) is None


def test_xacro_arm_expands_macros_math_and_includes_into_the_tube_masses():
    robot = load_robot(ARM)
    assert robot.name == "demo_arm" and robot.file_format == "urdf"
    assert robot.joint_names == ("base_yaw", "shoulder", "elbow", "wrist_pitch")
    np.testing.assert_allclose(robot.q_upper, np.radians([170, 120, 150, 170]), rtol=1e-15)
    np.testing.assert_array_equal(robot.effort_limit, [60, 90, 45, 12])
    # the macro's tube formula and motor masses, evaluated by xacro, against this file's
    for joint, (r_o, L, m_motor) in {
        "base_yaw": (0.05, 0.12, 1.6),
        "shoulder": (0.045, 0.42, 1.3),
        "elbow": (0.035, 0.36, 0.8),
    }.items():
        assert _joint_mass(robot, joint) == pytest.approx(_tube_mass(r_o, L, m_motor), rel=1e-14)
    # the wrist carries its tube, its motor and the payload (default payload_mass 0.4)
    wrist = _tube_mass(0.03, 0.11, 0.45) + 0.4
    assert _joint_mass(robot, "wrist_pitch") == pytest.approx(wrist, rel=1e-14)


def test_xacro_args_change_names_and_the_payload():
    robot = load_robot(ARM, xacro_args={"prefix": "left_", "payload_mass": "1.5"})
    assert robot.joint_names == ("left_base_yaw", "left_shoulder", "left_elbow", "left_wrist_pitch")
    wrist = _tube_mass(0.03, 0.11, 0.45) + 1.5
    assert _joint_mass(robot, "left_wrist_pitch") == pytest.approx(wrist, rel=1e-14)


def test_an_include_from_a_package_path_adds_the_gripper():
    with pytest.raises(ModelError) as err:
        load_robot(ARM, xacro_args={"with_gripper": "true"})
    line = str(err.value)
    assert "\n" not in line and str(ARM.resolve()) in line
    assert "$(find demo_gripper)" in line and "--package-path" in line
    robot = load_robot(ARM, xacro_args={"with_gripper": "true"}, package_paths=[EXTRA])
    wrist = _tube_mass(0.03, 0.11, 0.45) + 0.4 + 0.72
    assert _joint_mass(robot, "wrist_pitch") == pytest.approx(wrist, rel=1e-14)


def test_the_expansion_has_absolute_mesh_paths_and_is_cached_by_content(recwarn):
    first = expand_xacro(ARM)
    again = expand_xacro(ARM)
    other = expand_xacro(ARM, {"payload_mass": "0.9"})
    assert first == again != other and set(expansions()) == {first, other}
    text = first.read_text()
    stl = (XACRO / "ws/src/demo_arm_description/meshes/base.stl").resolve()
    assert f'filename="{stl}"' in text and "package://" not in text
    load_robot(ARM)
    assert not [w for w in recwarn if "mesh" in str(w.message)]  # the mesh resolved
    assert clear_expansions() == 2 and expansions() == []


def _write(tmp_path: Path, name: str, body: str) -> Path:
    path = tmp_path / name
    path.write_text(f'<robot name="a" xmlns:xacro="http://www.ros.org/wiki/xacro">{body}</robot>')
    return path


_LINK = (
    '<link name="base"/><joint name="j" type="revolute"><parent link="base"/>'
    '<child link="l"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="5" '
    'velocity="1"/></joint><link name="l"><inertial><mass value="{mass}"/>'
    '<origin xyz="0.1 0 0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" '
    'izz="0.01"/></inertial></link>'
)


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        (  # an argument used but never declared, and not given
            _LINK.format(mass="$(arg mass)"),
            r"xacro argument 'mass' has no value and no default \(give --xacro-arg mass:=VALUE",
        ),
        (  # an xacro:arg without default
            '<xacro:arg name="mass"/>' + _LINK.format(mass="$(arg mass)"),
            r"missing attribute 'default' \(give every <xacro:arg> a default",
        ),
        (
            '<xacro:include filename="$(find no_such_pkg)/urdf/x.xacro"/>',
            r"\$\(find no_such_pkg\): no package 'no_such_pkg' among the ancestors .* "
            r"\(give --package-path DIR",
        ),
        ('<link name="base"></lnk>', r"malformed XML: mismatched tag"),
        ('<xacro:include filename="missing.xacro"/>', r"xacro cannot read .*missing\.xacro"),
        (
            '<xacro:macro name="m" params="x"><link name="${x}"/></xacro:macro><xacro:m y="1"/>',
            r"xacro: Invalid parameter \"y\"",
        ),
        (  # what the URDF checks find names the xacro file and its expansion
            _LINK.format(mass="-2"),
            r"\(expanded to .*\.urdf\): link 'l' <inertial>: mass -2.0 must be",
        ),
    ],
)
def test_xacro_errors_are_one_line_naming_the_file(tmp_path, body, expected):
    path = _write(tmp_path, "arm.urdf.xacro", body)
    with pytest.raises(ModelError, match=expected) as err:
        load_robot(path)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_a_malformed_included_file_is_named(tmp_path):
    (tmp_path / "part.xacro").write_text("<robot><link name='x'></robot>")
    path = _write(tmp_path, "arm.urdf.xacro", '<xacro:include filename="part.xacro"/>')
    with pytest.raises(ModelError, match=r"arm\.urdf\.xacro \(in .*part\.xacro\): malformed XML"):
        load_robot(path)


def test_cli_xacro_arguments_errors_are_one_line(tmp_path, capsys):
    assert main(["regressor", str(ARM), "--xacro-arg", "payload_mass"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "rledctl: error: --xacro-arg payload_mass: expected NAME:=VALUE"
    ]
    assert main(["regressor", str(ARM), "--package-path", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--package-path" in err[0] and "not a directory" in err[0]


def test_xacro_options_for_another_source_are_refused():
    with pytest.raises(
        ModelError, match=r"ur5: --xacro-arg apply to xacro files \(\*\.xacro\) only"
    ):
        load_robot("ur5", xacro_args={"a": "1"})
    with pytest.raises(ModelError, match=r"ur5_motors\.xml: --package-path apply to xacro files"):
        load_robot(DATA / "mjcf" / "ur5_motors.xml", package_paths=[EXTRA])


def test_cli_init_then_simulate_a_xacro_arm_with_arguments(tmp_path, capsys):
    out = tmp_path / "arm"
    args = ["--xacro-arg", "payload_mass:=0.8", "--xacro-arg", "with_gripper:=true"]
    assert main(["init", str(ARM), *args, "--package-path", str(EXTRA), "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    spec = yaml.safe_load((out / "demo_arm.yaml").read_text())["robot"]
    assert spec["source"] == str(ARM.resolve())
    assert spec["xacro_args"] == {"payload_mass": "0.8", "with_gripper": "true"}
    assert spec["package_paths"] == [str(EXTRA.resolve())]
    robot = load_scenario(out / "demo_arm.yaml").build_robot()
    wrist = _tube_mass(0.03, 0.11, 0.45) + 0.8 + 0.72
    assert _joint_mass(robot, "wrist_pitch") == pytest.approx(wrist, rel=1e-14)
    run = ["--duration", "1", "--no-figures", "--out", str(out / "run"), "--json"]
    assert main(["simulate", str(out / "demo_arm.yaml"), *run]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["status"] == "ok" and metrics["t_end"] == pytest.approx(1.0)
    assert metrics["joint_names"] == ["base_yaw", "shoulder", "elbow", "wrist_pitch"]


def test_cli_check_and_regressor_take_a_xacro_arm(tmp_path, capsys):
    assert main(["init", str(ARM), "--out", str(tmp_path)]) == 0
    assert main(["check", str(tmp_path / "demo_arm.yaml")]) == 0
    assert "0 fail" in capsys.readouterr().out
    args = ["--xacro-arg", "prefix:=r_", "--check", "--json"]
    assert main(["regressor", str(ARM), *args]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["joint_names"][0] == "r_base_yaw" and out["format"] == "urdf"
    assert out["urdf"].endswith("demo_arm.urdf") and "xacro" in out["urdf"]


def test_a_sweeps_resume_key_hashes_the_expansion_with_its_arguments(tmp_path):
    main(["init", str(ARM), "--out", str(tmp_path)])
    scenario = load_scenario(tmp_path / "demo_arm.yaml")
    plain = scenario.inputs()
    robot = {"source": str(ARM.resolve()), "xacro_args": {"payload_mass": 2}}
    heavier = scenario.with_updates(robot=robot).inputs()
    assert str(expand_xacro(ARM)) in plain and str(ARM.resolve()) in plain
    assert str(expand_xacro(ARM, {"payload_mass": "2"})) in heavier
    assert plain != heavier


@pytest.mark.slow
def test_xacro_arm_init_converges_over_10_s(tmp_path):
    """init + the defaults, 10 s compiled: last-quarter RMS < 1e-3 rad, ≥ 5× below the first
    second, on every joint (measured: last quarter 3.7e-6 … 1.9e-5 rad, ratios ≥ 500)."""
    main(["init", str(ARM), "--out", str(tmp_path)])
    m = simulate(load_scenario(tmp_path / "demo_arm.yaml"), progress=False).metrics
    first = np.asarray(m["rms_q_tilde_first_second"])
    last = np.asarray(m["rms_q_tilde_last_quarter"])
    assert m["status"] == "ok" and np.all(last < 1e-3) and np.all(first / last >= 5), (first, last)
