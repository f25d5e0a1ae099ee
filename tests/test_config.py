"""Scenario YAML: every bad scenario gets one clear line naming the file and the key; a good
one builds; simulate → save → load → figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from file_errors import check_file_errors

from rledctl.errors import ConfigError, RledError
from rledctl.sim.plots import write_figures
from rledctl.sim.results import SimResult
from rledctl.sim.run import simulate
from rledctl.sim.scenario import canonical_scenario_path, load_scenario, scenario_for

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _write(tmp_path, data, name="s.yaml") -> Path:
    base = yaml.safe_load(canonical_scenario_path().read_text())
    base["actuators"] = str(CONFIGS / "two_link_actuators.yaml")
    for key, value in data.items():
        if value is None:
            base.pop(key, None)
        elif isinstance(value, dict) and isinstance(base.get(key), dict):
            base[key] = {**base[key], **value}
        else:
            base[key] = value
    path = tmp_path / name
    path.write_text(yaml.safe_dump(base))
    return path


def test_the_canonical_scenario_builds_the_paper_setup():
    setup = load_scenario(canonical_scenario_path()).build()
    assert setup.robot.name == "two_link" and setup.controller.name == "hybrid"
    assert setup.settings.Ts == 1e-4 and setup.settings.duration == 20.0
    np.testing.assert_allclose(setup.q0 - setup.trajectory.evaluate(0.0)[0], [0.1, -0.1])
    np.testing.assert_allclose(setup.q_dot0, setup.trajectory.evaluate(0.0)[1])
    assert setup.plant.model.inertias[2].mass == pytest.approx(1.2)  # link 2 + 0.2 kg payload
    assert setup.controller.gains.gamma_sq == pytest.approx(30.0)


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"simulation": {"Ts": -1.0}}, r"simulation\.Ts: .*greater than 0"),
        ({"simulation": {"duraton": 1.0}}, r"simulation\.duraton: unknown key"),
        ({"bogus": 1}, r"bogus: unknown key"),
        ({"trajectory": None}, r"trajectory: missing"),
        ({"actuators": "nowhere.yaml"}, r"nowhere\.yaml"),
        ({"robot": "not_a_robot"}, r"unknown robot 'not_a_robot'"),
        (
            {"plant": {"payload": {"mass": 1.0, "frame": "nowhere"}}},
            r"plant\.payload\.frame: 'nowhere' is not a frame",
        ),
        ({"plant": {"payload": {"mass": -1.0, "frame": "tool"}}}, r"plant\.payload.*mass"),
        ({"plant": {"inertia_scale": [1.0, 1.0, 1.0]}}, r"plant\.inertia_scale: expected 2"),
        ({"initial": {"q_offset": [0.1, 0.2, 0.3]}}, r"initial\.q_offset: expected 2"),
        ({"initial": {"q_dot": "fast"}}, r"initial\.q_dot"),
        ({"controller": {"name": "pid"}}, r"unknown controller 'pid'"),
        ({"controller": {"gains": {"kapa": 8}}}, r"HybridGains\.kapa: unknown gain"),
        ({"controller": {"gains": {"kappa": -8}}}, r"HybridGains\.kappa"),
        (
            {
                "trajectory": {
                    "type": "sinusoid",
                    "amplitude": [5.0, 5.0],
                    "frequency": 0.2,
                    "offset": 0.0,
                }
            },
            r"limit",
        ),
        ({"measurement": {"encoder_counts": 1}}, r"measurement\.encoder_counts"),
    ],
)
def test_bad_scenarios_get_one_line_naming_the_file_and_the_key(tmp_path, change, expected):
    path = _write(tmp_path, change)
    with pytest.raises(RledError, match=expected) as err:
        load_scenario(path).build()
    assert "\n" not in str(err.value)


def test_missing_and_malformed_scenario_files(tmp_path):
    cases = [
        ("none.yaml", None, "scenario file not found"),
        ("bad.yaml", "name: [unclosed\n", r"bad\.yaml: malformed YAML at line"),
        ("bad.yaml", "- a list\n", "top level must be a mapping"),
    ]
    check_file_errors(load_scenario, ConfigError, tmp_path, cases)


def test_simulate_save_load_and_figures(tmp_path):
    scenario = load_scenario(canonical_scenario_path()).with_updates(
        simulation={"duration": 0.2, "log_every": 20}
    )
    res = simulate(scenario, backend="python", progress=False)
    assert res.info["scenario"] == "two_link_paper" and res.t.size == 101
    res.save(tmp_path / "run")
    back = SimResult.load(tmp_path / "run")
    for name in ("t", "q", "q_des", "I", "I_des", "u", "alpha_hat", "delta_hat"):
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name))
    assert back.metrics == res.metrics
    figures = write_figures(res, tmp_path / "run")
    names = {f.name for f in figures}
    assert {"fig1_tracking_error_joint1.png", "fig2_tracking_error_joint2.png"} <= names
    assert all(f.stat().st_size > 1000 for f in figures)


def test_scenario_for_any_robot_and_actuator_file():
    sc = scenario_for(
        "two_link", CONFIGS / "two_link_actuators.yaml", simulation={"duration": 0.05}
    )
    setup = sc.build()
    assert setup.settings.duration == 0.05 and setup.controller.name == "hybrid"
    with pytest.raises(ConfigError, match="actuator file not found"):
        scenario_for("two_link", "missing.yaml")


def test_unknown_backend_is_a_clear_error():
    with pytest.raises(ConfigError, match="unknown backend 'gpu'"):
        simulate(load_scenario(canonical_scenario_path()), backend="gpu")


def test_scenario_for_locks_joints_by_name(tmp_path):
    import yaml as _yaml

    act = {
        "joints": {
            j: {"L": 1e-3, "R": 1.0, "KN": 10.0, "J": 0.5}
            for j in (
                "shoulder_pan_joint",
                "shoulder_lift_joint",
                "elbow_joint",
                "wrist_1_joint",
                "wrist_2_joint",
            )
        }
    }
    path = tmp_path / "act.yaml"
    path.write_text(_yaml.safe_dump(act))
    sc = scenario_for("ur5", path, locked=["wrist_3_joint"], simulation={"duration": 0.01})
    assert sc.build().robot.n == 5


def test_a_misspelt_scenario_key_is_named_before_what_it_leaves_missing(tmp_path):
    path = _write(tmp_path, {"trajectory": None, "trajectroy": {"type": "sinusoid"}})
    with pytest.raises(ConfigError, match="trajectroy: unknown key"):
        load_scenario(path)
