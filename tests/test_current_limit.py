"""The actuators' current rating (``current_limit`` [A]): read, written, overridden by a
scenario, and compared with the currents by holding, ``rledctl check``, ``simulate`` and
``tune``'s candidate filter (checked, never enforced by the plant)."""

from __future__ import annotations

import json
import types
from pathlib import Path

import numpy as np
import pytest

from rledctl.cli.main import main
from rledctl.errors import ConfigError
from rledctl.model.actuators import ActuatorSet, load_actuators
from rledctl.model.robot import load_robot
from rledctl.sim.run import simulate
from rledctl.sim.scenario import load_scenario
from rledctl.studies.check import check_scenario
from rledctl.studies.sizing import holding_problems

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _two_link_yaml(tmp_path: Path, rating: str) -> Path:
    text = (CONFIGS / "two_link_actuators.yaml").read_text()
    lines = []
    for line in text.splitlines():
        lines.append(line)
        if line.strip().startswith("R:") and line.startswith("    "):
            lines.append(f"    current_limit: {rating}")
    path = tmp_path / "rated.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_read_written_and_checked(tmp_path):
    robot = load_robot("two_link")
    act = load_actuators(_two_link_yaml(tmp_path, "25.0"), robot)
    np.testing.assert_array_equal(act.current_limit, [25.0, 25.0])
    again = ActuatorSet.from_dict(act.to_dict(), robot)
    np.testing.assert_array_equal(again.current_limit, act.current_limit)
    plain = load_actuators(CONFIGS / "two_link_actuators.yaml", robot)
    assert np.all(np.isinf(plain.current_limit)) and "current_limit" not in str(plain.to_dict())
    assert act.over_current_limit([24.0, 30.0]) == [
        "joint 'joint2': peak |I| = 30 A exceeds its current_limit 25 A (1.2×)"
    ]
    assert plain.over_current_limit([1e9, 1e9]) == []
    with pytest.raises(ConfigError, match=r"joint 'joint1': field 'current_limit': must be > 0"):
        load_actuators(_two_link_yaml(tmp_path, "-3"), robot)


def test_holding_needs_the_current_within_the_rating():
    """Two-link at rest: joint 1 holds ~28 N·m with K_N = 1 → ~28 A; a 5 A drive cannot."""
    robot = load_robot("two_link")
    act = load_actuators(CONFIGS / "two_link_actuators.yaml", robot)
    assert holding_problems(robot, act) == []
    weak = ActuatorSet.from_dict(
        {
            **act.to_dict(),
            "joints": {k: {**v, "current_limit": 5.0} for k, v in act.to_dict()["joints"].items()},
        },
        robot,
    )
    lines = holding_problems(robot, weak)
    assert lines and all("> current_limit 5 A" in ln for ln in lines)
    assert "joint 'joint1'" in lines[0]


def test_check_and_simulate_compare_the_currents_with_the_rating():
    """The paper case starts with |I| in the hundreds of amperes (412/479 A over every sample):
    a 100 A rating shows in check's peak_current, in SimResult.info and on simulate's stderr."""
    base = load_scenario(CONFIGS / "two_link_paper.yaml")
    rated = base.with_updates(
        plant={"electrical": {"current_limit": 100.0}}, simulation={"duration": 0.2}
    )
    finding = check_scenario(rated, points=1).finding("peak_current")
    assert finding.level == "warn" and "current rating" in finding.message
    result = simulate(rated, progress=False)
    assert len(result.info["over_current_limit"]) == 2
    assert (
        simulate(base.with_updates(simulation={"duration": 0.2}), progress=False).info[
            "over_current_limit"
        ]
        == []
    )


def test_simulate_cli_warns_per_joint(capsys, tmp_path):
    actuators = _two_link_yaml(tmp_path, "100")
    argv = ["simulate", "two_link", str(actuators), "--duration", "0.2", "--json", "--no-figures"]
    code = main([*argv, "--out", str(tmp_path / "out"), "--no-check"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "exceeds its current_limit 100 A" in err
    assert len(json.loads(out)["over_current_limit"]) >= 1


def test_tune_candidates_are_capped_by_the_rating():
    """The filter uses the rating instead of the stall current U/R (no worse than the rule)."""
    from rledctl.studies.tune import _Candidates

    robot = load_robot("two_link")
    act = load_actuators(CONFIGS / "two_link_actuators.yaml", robot)
    rated = ActuatorSet.from_dict(
        {
            **act.to_dict(),
            "joints": {
                k: {**v, "current_limit": 50.0, "voltage_limit": 1000.0}
                for k, v in act.to_dict()["joints"].items()
            },
        },
        robot,
    )
    stub = types.SimpleNamespace(act=rated, S=types.SimpleNamespace(current_slack=0.0, chatter=2))
    sim = {"status": "ok", "max_abs_u": 10.0, "max_abs_I_joint": [60.0, 10.0], "tv_per_s": [1, 1]}
    ok, why = _Candidates.sim_ok(stub, sim, None)
    assert not ok and "> 50 A (joint 0)" in why
    sim["max_abs_I_joint"] = [49.0, 10.0]
    assert _Candidates.sim_ok(stub, sim, None) == (True, "")


def test_a_scenario_limit_of_the_wrong_length_is_one_line():
    scenario = load_scenario(CONFIGS / "ur5.yaml")
    for key in ("voltage_limit", "current_limit"):
        with pytest.raises(
            ConfigError, match=rf"plant.electrical: {key}: expected 1 or 6 values, got 2"
        ):
            scenario.with_updates(plant={"electrical": {key: [1.0, 2.0]}}).build()
