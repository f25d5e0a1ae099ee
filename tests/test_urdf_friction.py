"""The URDF's <dynamics damping friction> are the plant's viscous and Coulomb friction by
default (overridable, droppable, stated), checked against MuJoCo's reading of the same file and
a hand computation on Pinocchio's ABA; a run names the joints whose K_N·I exceeded the URDF's
<limit effort>."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from rledctl.cli.main import main
from rledctl.errors import ModelError
from rledctl.model.actuators import ActuatorSet
from rledctl.model.robot import load_robot
from rledctl.sim.plant import PlantDeviations, RLEDPlant
from rledctl.sim.run import simulate
from rledctl.sim.scenario import load_scenario, scenario_for

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
ACTUATORS = {
    "panda": "panda_actuators.yaml",
    "double_pendulum_continuous": "double_pendulum_actuators.yaml",
    "z1": "z1_actuators.yaml",
}


def _urdf_dynamics(robot) -> tuple[np.ndarray, np.ndarray]:
    """(damping, friction) of the actuated joints, read from the URDF's XML here (0 if absent)."""
    joints = {j.get("name"): j for j in ET.parse(robot.urdf_path).getroot().findall("joint")}
    out = []
    for attr in ("damping", "friction"):
        values = []
        for name in robot.joint_names:
            dyn = joints[name].find("dynamics")
            values.append(float(dyn.get(attr, 0.0)) if dyn is not None else 0.0)
        out.append(np.array(values))
    return out[0], out[1]


def _nominal(robot: str):
    """The scenario `rledctl simulate ROBOT ACTUATORS` runs (no payload, no inertia scale)."""
    return scenario_for(robot, CONFIGS / ACTUATORS[robot])


def _two_link_urdf(tmp_path: Path, dynamics: str = "", effort: str = "100") -> Path:
    """robots/two_link with ``dynamics`` added to joint2 and the effort limits replaced."""
    src = Path(__file__).resolve().parents[1] / "robots" / "two_link" / "two_link.urdf"
    root = ET.parse(src).getroot()
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        if limit is not None:
            limit.set("effort", effort)
        if joint.get("name") == "joint2" and dynamics:
            joint.append(ET.fromstring(dynamics))
    path = tmp_path / "two_link.urdf"
    path.write_text(ET.tostring(root, encoding="unicode"))
    return path


@pytest.mark.parametrize("name", ["panda", "double_pendulum_continuous", "z1", "two_link"])
def test_the_robot_holds_the_urdfs_damping_and_friction(name):
    robot = load_robot(name)
    damping, friction = _urdf_dynamics(robot)
    np.testing.assert_array_equal(robot.joint_damping, damping)
    np.testing.assert_array_equal(robot.joint_friction, friction)
    expected = {
        "panda": ([0.003] * 7, [0.0] * 7),
        "double_pendulum_continuous": ([0.05] * 2, [0.0] * 2),
        "z1": ([1.0, 2.0, 1.0, 1.0, 1.0, 1.0], [1.0, 2.0, 1.0, 1.0, 1.0, 1.0]),
        "two_link": ([0.0, 0.0], [0.0, 0.0]),
    }[name]
    np.testing.assert_array_equal(robot.joint_damping, expected[0])
    np.testing.assert_array_equal(robot.joint_friction, expected[1])


def test_a_joint_without_dynamics_gets_zero_and_bad_values_are_one_line(tmp_path):
    path = _two_link_urdf(tmp_path, '<dynamics damping="0.37" friction="0.21"/>')
    robot = load_robot(path)
    np.testing.assert_array_equal(robot.joint_damping, [0.0, 0.37])
    np.testing.assert_array_equal(robot.joint_friction, [0.0, 0.21])
    for dyn, msg in (
        ('<dynamics damping="-0.5"/>', r"joint 'joint2' <dynamics damping='-0.5'>: must be >= 0"),
        ('<dynamics friction="abc"/>', r"joint 'joint2' <dynamics friction='abc'>: not a finite"),
        ('<dynamics friction="inf"/>', r"<dynamics friction='inf'>: not a finite number"),
    ):
        (tmp_path / "bad").mkdir(exist_ok=True)
        with pytest.raises(ModelError, match=msg):
            load_robot(_two_link_urdf(tmp_path / "bad", dyn))


def _qacc_against_mujoco(setup, rng, states: int = 30) -> float:
    """max |q̈_rledctl − q̈_MuJoCo| / max |q̈_MuJoCo| at random states, MuJoCo reading the
    URDF's damping itself; τ = K_N·I as MuJoCo's applied joint force."""
    mujoco = pytest.importorskip("mujoco")
    from rledctl.bench.mujoco import mujoco_model

    plant, robot = setup.plant, setup.robot
    KN, J = np.asarray(plant.actuators.KN, float), np.asarray(plant.actuators.J, float)
    m = mujoco_model(robot, J, 1e-4, damping="urdf")
    np.testing.assert_array_equal(m.dof_damping, robot.joint_damping)  # MuJoCo's own reading
    d = mujoco.MjData(m)
    worst = scale = 0.0
    for _ in range(states):
        q = robot.random_configuration(rng)
        v, I = 2.0 * rng.normal(size=robot.n), 3.0 * rng.normal(size=robot.n)
        d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, v, KN * I
        mujoco.mj_forward(m, d)
        q_ddot = plant.dynamics(q, v, I, np.zeros(robot.n))[0]
        worst = max(worst, float(np.max(np.abs(q_ddot - d.qacc))))
        scale = max(scale, float(np.max(np.abs(d.qacc))))
    return worst / scale


@pytest.mark.parametrize("name", ["panda", "double_pendulum_continuous"])
def test_the_urdfs_damping_matches_mujocos_joint_damping(name):
    """Measured: 7.8e-16 (panda), 3.6e-16 (double pendulum) relative with the damping on both
    sides; dropped on rledctl's side the difference is 5.7e-4 and 4.4e-2, and said."""
    scenario = _nominal(name)
    setup = scenario.build()
    summary = setup.plant.friction_summary()
    assert summary["origin"] == {"viscous": "urdf", "coulomb": "none"} and not summary["dropped"]
    assert "URDF <dynamics damping>" in summary["message"]
    assert _qacc_against_mujoco(setup, np.random.default_rng(3)) <= 1e-9

    dropped = scenario.without_urdf_friction().build()
    assert _qacc_against_mujoco(dropped, np.random.default_rng(3)) > 1e-4
    line = dropped.plant.friction_summary()["dropped"]
    b = setup.robot.joint_damping[0]
    assert f"damping {b:g} N·m·s/rad is not simulated" in line, line
    assert dropped.plant.friction_summary()["message"] == "plant friction: none"


@pytest.mark.parametrize("smoothing", [None, 0.02])
def test_the_urdfs_coulomb_friction_is_c_tanh_on_pinocchios_aba(smoothing):
    """Z1 (damping and friction 1–2 in its URDF): q̈ = ABA(q, q̇, K_N I − b q̇ − c tanh(q̇/ε_f))
    by hand on Pinocchio, b and c read from the XML here, ε_f the scenario's; velocities about
    ε_f so tanh is neither linear nor saturated."""
    scenario = _nominal("z1")
    if smoothing is not None:
        scenario = scenario.with_updates(plant={"friction": {"smoothing": smoothing}})
    setup = scenario.build()
    plant, robot = setup.plant, setup.robot
    b, c = _urdf_dynamics(robot)
    # smoothing: auto (the default) chooses ε_f per joint for the plant step (tested below)
    eps = np.asarray(plant.friction_summary()["coulomb_smoothing"], float)
    if smoothing is not None:
        assert np.all(eps == smoothing)
    else:
        assert eps.shape == (robot.n,) and np.all(eps >= 1e-3) and np.any(eps > 1e-3)
    assert plant.friction_summary()["origin"] == {"viscous": "urdf", "coulomb": "urdf"}
    model = robot.model.copy()
    model.armature = np.asarray(plant.actuators.J, float).copy()
    data = model.createData()
    KN = np.asarray(plant.actuators.KN, float)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = robot.random_configuration(rng)
        v, I = eps * rng.uniform(-3, 3, size=robot.n), rng.normal(size=robot.n)
        tau = KN * I - b * v - c * np.tanh(v / eps)
        expected = pin.aba(model, data, robot.to_pin_q(q), v, tau)
        got = plant.dynamics(q, v, I, np.zeros(robot.n))[0]
        assert np.max(np.abs(got - expected)) <= 1e-12 * np.max(np.abs(expected))
        # the friction is a visible part of q̈ here (not lost in round-off)
        tau0 = KN * I
        assert np.max(np.abs(pin.aba(model, data, robot.to_pin_q(q), v, tau0) - got)) > 1.0


def test_sliding_coulomb_friction_against_mujoco():
    """|q̇| ≥ 0.05 rad/s ≫ ε_f: c·tanh(q̇/ε_f) = c·sgn(q̇) in floating point, so MuJoCo with
    the URDF's damping and the force K_N I − c sgn(q̇) is the same plant (z1)."""
    mujoco = pytest.importorskip("mujoco")
    from rledctl.bench.mujoco import mujoco_model

    setup = _nominal("z1").build()
    plant, robot = setup.plant, setup.robot
    _, c = _urdf_dynamics(robot)
    KN = np.asarray(plant.actuators.KN, float)
    m = mujoco_model(robot, np.asarray(plant.actuators.J, float), 1e-4, damping="urdf")
    d = mujoco.MjData(m)
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = robot.random_configuration(rng)
        v = rng.choice([-1.0, 1.0], size=robot.n) * rng.uniform(0.05, 2.0, size=robot.n)
        I = rng.normal(size=robot.n)
        d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, v, KN * I - c * np.sign(v)
        mujoco.mj_forward(m, d)
        got = plant.dynamics(q, v, I, np.zeros(robot.n))[0]
        assert np.max(np.abs(got - d.qacc)) <= 1e-9 * np.max(np.abs(d.qacc))


def test_plant_friction_overrides_and_drop():
    """Absent: the URDF's; a part given: that part (the other stays the URDF's); from_urdf:
    false: none, and the URDF's values are named; the controller's model is unchanged."""
    base = _nominal("z1")
    b, c = _urdf_dynamics(base.build_robot())
    default = base.build()
    p = default.plant.parameters()
    np.testing.assert_array_equal(p["viscous"], b)
    np.testing.assert_array_equal(p["coulomb"], c)

    over = base.with_updates(plant={"friction": {"viscous": 0.4}}).build().plant
    np.testing.assert_array_equal(over.parameters()["viscous"], np.full(6, 0.4))
    np.testing.assert_array_equal(over.parameters()["coulomb"], c)
    s = over.friction_summary()
    assert s["origin"] == {"viscous": "scenario", "coulomb": "urdf"}
    assert "overriding the URDF's [1, 2, 1, 1, 1, 1]" in s["message"]

    dropped = base.without_urdf_friction().build()
    assert "viscous" not in dropped.plant.parameters()  # no friction at all in the plant
    s = dropped.plant.friction_summary()
    assert s["origin"] == {"viscous": "none", "coulomb": "none"} and not s["from_urdf"]
    assert s["dropped"].startswith(
        "the URDF's <dynamics> damping [1, 2, 1, 1, 1, 1] N·m·s/rad and friction "
        "[1, 2, 1, 1, 1, 1] N·m are not simulated"
    )
    kept = base.with_updates(plant={"friction": {"coulomb": 0.3}}).without_urdf_friction()
    plant = kept.build().plant
    np.testing.assert_array_equal(plant.parameters()["coulomb"], np.full(6, 0.3))
    np.testing.assert_array_equal(plant.parameters()["viscous"], np.zeros(6))
    # the friction is a plant deviation: with its friction columns off (controller.friction:
    # none) the controller's parameters do not change with it; by default (auto) the law
    # compensates the file's friction while the plant takes it, and not once it is dropped
    assert default.regressor.friction_terms == ("viscous", "coulomb")
    assert dropped.regressor.friction_terms == ()
    rigid = base.with_updates(controller={"friction": "none"}).build()
    ctrl_default = rigid.parameter_values()["law"]
    ctrl_dropped = dropped.parameter_values()["law"]
    assert ctrl_default.keys() == ctrl_dropped.keys()
    for key in ctrl_default:
        np.testing.assert_array_equal(ctrl_default[key], ctrl_dropped[key])

    two_link = load_scenario(CONFIGS / "two_link_paper.yaml").build().plant.friction_summary()
    assert two_link["message"] == "plant friction: none" and two_link["dropped"] is None


def test_plant_deviations_given_directly_name_the_urdfs_values():
    robot = load_robot("double_pendulum_continuous")
    data = {"joints": {j: {"L": 1e-3, "R": 2.0, "KN": 1.0, "J": 0.0125} for j in robot.joint_names}}
    plant = RLEDPlant(robot, ActuatorSet.from_dict(data, robot), PlantDeviations())
    s = plant.friction_summary()
    assert s["message"] == "plant friction: none"
    assert "damping 0.05 N·m·s/rad is not simulated (PlantDeviations given" in s["dropped"]


def test_check_states_the_friction_and_the_drop(capsys):
    argv = ["check", str(CONFIGS / "double_pendulum.yaml"), "--points", "1", "--json"]
    main(argv)
    finding = {f["name"]: f for f in json.loads(capsys.readouterr().out)["findings"]}
    f = finding["plant_friction"]
    assert f["level"] == "pass"
    assert "viscous b = 0.05 N·m·s/rad (URDF <dynamics damping>)" in f["message"]
    main([*argv, "--no-urdf-friction"])
    f = {f["name"]: f for f in json.loads(capsys.readouterr().out)["findings"]}["plant_friction"]
    assert f["message"].startswith("plant friction: none; the URDF's <dynamics> damping 0.05")
    assert f["details"]["from_urdf"] is False


def test_simulate_out_states_the_friction_and_reproduces_the_drop(tmp_path, capsys):
    out = tmp_path / "o"
    argv = [
        "simulate",
        str(CONFIGS / "double_pendulum.yaml"),
        "--duration",
        "0.02",
        "--backend",
        "python",
        "--no-figures",
        "--no-check",
        "--no-urdf-friction",
        "--json",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    printed = json.loads(capsys.readouterr().out)
    assert "damping 0.05 N·m·s/rad is not simulated" in printed["plant_friction"]["dropped"]
    info = json.loads((out / "info.json").read_text())
    assert info["plant_friction"]["origin"] == {"viscous": "none", "coulomb": "none"}
    assert info["plant_friction"]["urdf_damping"] == [0.05, 0.05]
    written = yaml.safe_load((out / "scenario.yaml").read_text())
    assert written["plant"]["friction"]["from_urdf"] is False
    again = load_scenario(out / "scenario.yaml").build().plant.friction_summary()
    assert again["dropped"] and again["message"] == "plant friction: none"

    assert main([*argv[:-4], "--json", "--out", str(tmp_path / "with"), "--force"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["plant_friction"]["origin"]["viscous"] == "urdf"
    assert printed["plant_friction"]["viscous"] == [0.05, 0.05]


def test_over_effort_limit_by_hand():
    """K_N = (1.5, 2.5), limit 100 N·m: joint 1 at 60, 80, 72 A (90, 120, 108 N·m) is over
    at the 2nd and 3rd of five samples 0.1 s apart (0.2 s, peak 120); joint 2 at 30 A never;
    the last sample counts no time."""
    robot = load_robot("two_link")
    data = {
        "joints": {
            j: {"L": 1e-3, "R": 1.0, "KN": kn, "J": 0.1}
            for j, kn in zip(robot.joint_names, (1.5, 2.5), strict=True)
        }
    }
    plant = RLEDPlant(robot, ActuatorSet.from_dict(data, robot))
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    I = np.array([[60.0, 30.0], [80.0, -30.0], [-72.0, 30.0], [10.0, 0.0], [70.0, 0.0]])
    (rec,) = plant.over_effort_limit(t, I)
    assert rec["joint"] == "joint1" and rec["effort_limit"] == 100.0
    assert rec["peak_torque"] == pytest.approx(120.0, rel=1e-15)
    assert rec["time_over"] == pytest.approx(0.2, rel=1e-12)
    assert rec["message"] == (
        "joint 'joint1': |K_N·I| exceeded the URDF effort limit 100 N·m for 0.2 s "
        "(peak 120 N·m, 1.2×)"
    )
    I[4, 0] = 70.0 / 0.6  # the last sample over the limit: no time beyond the run
    assert plant.over_effort_limit(t, I)[0]["time_over"] == pytest.approx(0.2, rel=1e-12)
    assert plant.over_effort_limit(t, np.clip(I, -60.0, 60.0)) == []


def test_a_run_beyond_the_effort_limit_reports_duration_and_peak(tmp_path, capsys):
    """The paper case starts with |I| of 412 / 479 A at K_N = 1 against two_link's 100 N·m:
    both joints are reported, time and peak over every controller sample — as computed here
    from the I of a run that logs every sample, while the run itself logs one in ten; with
    the limit at 1000 N·m nothing is."""
    paper = load_scenario(CONFIGS / "two_link_paper.yaml").with_updates(
        simulation={"duration": 0.2}
    )
    result = simulate(paper, progress=False)
    assert result.info["log_every"] == 10
    every = simulate(paper.with_updates(simulation={"log_every": 1}), progress=False)
    KN = np.asarray(paper.build().plant.actuators.KN, float)
    torque = np.abs(every.I * KN)
    held = np.diff(every.t)
    records = {r["joint"]: r for r in result.info["over_effort_limit"]}
    assert sorted(records) == ["joint1", "joint2"]
    for i, name in enumerate(result.joint_names):
        over = torque[:-1, i] > 100.0
        assert 0.0 < held[over].sum() < 0.2
        assert records[name]["time_over"] == pytest.approx(held[over].sum(), rel=1e-9)
        assert records[name]["peak_torque"] == torque[:, i].max()
        assert records[name]["effort_limit"] == 100.0

    urdf = _two_link_urdf(tmp_path, effort="1000")
    roomy = paper.with_updates(robot={"source": str(urdf)})
    assert simulate(roomy, progress=False).info["over_effort_limit"] == []

    argv = [
        "simulate",
        str(CONFIGS / "two_link_paper.yaml"),
        "--duration",
        "0.2",
        "--no-figures",
        "--no-check",
        "--json",
        "--out",
        str(tmp_path / "o"),
    ]
    assert main(argv) == 0
    captured = capsys.readouterr()
    lines = [ln for ln in captured.err.splitlines() if "URDF effort limit" in ln]
    assert len(lines) == 2 and lines[0].startswith("rledctl: warning: joint 'joint1': |K_N·I|")
    printed = json.loads(captured.out)["over_effort_limit"]
    assert [r["joint"] for r in printed] == ["joint1", "joint2"]
    assert printed[1]["peak_torque"] == pytest.approx(records["joint2"]["peak_torque"])
