"""ActuatorSet: loading, gear conversion, δ of eq. (16), nominal/true semantics, bad input."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from rledctl.errors import ConfigError
from rledctl.model.actuators import ActuatorSet, load_actuators
from rledctl.model.robot import load_robot

EXAMPLE = Path(__file__).resolve().parents[1] / "configs" / "example_actuators.yaml"
DELETE = object()

BASE = {
    "joints": {
        "joint1": {"L": 1.0e-3, "R": 1.0, "KN": 1.0, "J": 0.05, "nominal": {"R": 1.1}},
        "joint2": {
            "motor": {"Kt": 0.05, "rotor_inertia": 2.0e-5, "gear_ratio": 20},
            "L": 1.0e-3,
            "R": 1.0,
        },
    }
}


@pytest.fixture(scope="module")
def robot():
    return load_robot("two_link")


@pytest.fixture(scope="module")
def example(robot) -> ActuatorSet:
    return load_actuators(EXAMPLE, robot)


def _write(tmp_path: Path, data, name: str = "act.yaml") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data), encoding="utf-8")
    return path


def _with(changes: dict[str, object]) -> dict:
    """BASE with dotted keys set (or removed with DELETE)."""
    data = copy.deepcopy(BASE)
    for dotted, value in changes.items():
        *parents, last = dotted.split(".")
        node = data
        for key in parents:
            node = node.setdefault(key, {})
        if value is DELETE:
            del node[last]
        else:
            node[last] = value
    return data


# ------------------------------------------------------------------------- loading


def test_example_loads_true_values_and_nominal_in_joint_order(example):
    assert example.joint_names == ("joint1", "joint2")
    assert example.n == 2
    np.testing.assert_allclose(example.L, [1e-3, 1e-3])
    np.testing.assert_allclose(example.R, [1.0, 1.0])
    np.testing.assert_allclose(example.KN, [1.0, 1.0])
    np.testing.assert_allclose(example.J, [0.05, 0.05])
    np.testing.assert_allclose(example.voltage_limit, [48.0, 48.0])
    np.testing.assert_allclose(example.L0, [0.9e-3, 1.15e-3])
    np.testing.assert_allclose(example.R0, [1.1, 0.85])
    np.testing.assert_allclose(example.Ke0, [0.9, 1.15])
    np.testing.assert_allclose(example.KN0, example.KN)  # nominal defaults to the true value
    np.testing.assert_allclose(example.J0, example.J)
    assert example.source == str(EXAMPLE)


def test_example_nominal_is_10_to_15_percent_off(example):
    for true, nom in ((example.L, example.L0), (example.R, example.R0), (example.Ke, example.Ke0)):
        rel = np.abs(nom - true) / true
        assert np.all((rel >= 0.1 - 1e-12) & (rel <= 0.15 + 1e-12))


def test_gear_form_gives_KN_Kt_N_Ke_Kb_N_and_J_Jm_N_squared(tmp_path, robot):
    data = _with(
        {
            "joints.joint2.motor": {
                "Kt": 0.05,
                "Kb": 0.06,
                "rotor_inertia": 2e-5,
                "gear_ratio": 50,
                "J_gear": 0.01,
            }
        }
    )
    act = load_actuators(_write(tmp_path, data), robot)
    assert act.KN[1] == pytest.approx(0.05 * 50)
    assert act.Ke[1] == pytest.approx(0.06 * 50)
    assert act.J[1] == pytest.approx(2e-5 * 50**2 + 0.01)


def test_Ke_defaults_to_KN_direct_and_to_Kt_times_N_in_gear_form(tmp_path, robot):
    act = load_actuators(_write(tmp_path, BASE), robot)
    assert act.Ke[0] == act.KN[0] == 1.0
    assert act.Ke[1] == pytest.approx(0.05 * 20) == act.KN[1]
    assert np.all(np.isinf(act.voltage_limit))  # no limit given


def test_numbers_written_as_strings_are_accepted(tmp_path, robot):
    text = EXAMPLE.read_text(encoding="utf-8").replace("L: 1.0e-3 ", "L: 1e-3 ")
    act = load_actuators(_write(tmp_path, text), robot)
    np.testing.assert_allclose(act.L, [1e-3, 1e-3])


# --------------------------------------------------------------------------- delta


def test_delta_from_margin_is_margin_times_true_deviation(example):
    np.testing.assert_allclose(example.true_deviation(), [1.5e-4, 0.15, 0.15])
    np.testing.assert_allclose(example.delta, 1.5 * example.true_deviation())


def test_delta_margin_defaults_to_1_5_and_is_used_when_given(tmp_path, robot):
    default = load_actuators(_write(tmp_path, BASE, "a.yaml"), robot)
    np.testing.assert_allclose(default.delta, [0.0, 1.5 * 0.1, 0.0])
    doubled = load_actuators(_write(tmp_path, _with({"delta_margin": 2.0}), "b.yaml"), robot)
    np.testing.assert_allclose(doubled.delta, [0.0, 2.0 * 0.1, 0.0])


def test_delta_is_zero_when_nominal_equals_true(tmp_path, robot):
    act = load_actuators(_write(tmp_path, _with({"joints.joint1.nominal": {}})), robot)
    np.testing.assert_array_equal(act.delta, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(act.true_deviation(), [0.0, 0.0, 0.0])


def test_explicit_delta_is_kept_even_below_true_deviation(tmp_path, robot):
    data = _with({"delta": {"L": 2e-4, "R": 0.01, "Ke": 0.1}})
    act = load_actuators(_write(tmp_path, data), robot)
    np.testing.assert_array_equal(act.delta, [2e-4, 0.01, 0.1])
    assert act.true_deviation()[1] > act.delta[1]  # not covered: kept, a checker warns later


def test_partial_explicit_delta_derives_the_rest_from_margin(tmp_path, robot):
    act = load_actuators(_write(tmp_path, _with({"delta": {"L": 5e-4}})), robot)
    np.testing.assert_allclose(act.delta, [5e-4, 1.5 * 0.1, 0.0])


# --------------------------------------------------------------- nominal / with_true


def test_nominal_has_true_values_equal_to_nominal_and_same_delta(example):
    nom = example.nominal()
    for k in ("L", "R", "Ke", "KN", "J"):
        np.testing.assert_array_equal(getattr(nom, k), getattr(example, k + "0"))
        np.testing.assert_array_equal(getattr(nom, k + "0"), getattr(example, k + "0"))
    np.testing.assert_array_equal(nom.delta, example.delta)
    np.testing.assert_array_equal(nom.voltage_limit, example.voltage_limit)
    np.testing.assert_array_equal(nom.true_deviation(), [0.0, 0.0, 0.0])
    assert nom.joint_names == example.joint_names


def test_with_true_replaces_or_scales_true_values_and_keeps_nominal_and_delta(example):
    plant = example.with_true(R=[2.0, 3.0], KN=1.2, J=0.07, L_scale=1.1, Ke_scale=[0.9, 1.0])
    np.testing.assert_allclose(plant.R, [2.0, 3.0])
    np.testing.assert_allclose(plant.KN, [1.2, 1.2])
    np.testing.assert_allclose(plant.J, [0.07, 0.07])
    np.testing.assert_allclose(plant.L, 1.1 * example.L)
    np.testing.assert_allclose(plant.Ke, [0.9, 1.0] * example.Ke)
    for k in ("L0", "R0", "Ke0", "KN0", "J0", "delta", "voltage_limit"):
        np.testing.assert_array_equal(getattr(plant, k), getattr(example, k))
    np.testing.assert_allclose(example.R, [1.0, 1.0])  # original untouched
    np.testing.assert_allclose(example.with_true(R_scale=2.0).R, [2.0, 2.0])


def test_with_true_rejects_value_and_scale_together_and_nonpositive_values(example):
    with pytest.raises(ConfigError, match="R or R_scale"):
        example.with_true(R=1.0, R_scale=2.0)
    with pytest.raises(ConfigError, match="field 'L'"):
        example.with_true(L_scale=-1.0)


def test_actuator_set_is_frozen_and_its_arrays_read_only(example):
    with pytest.raises(dataclasses.FrozenInstanceError):
        example.R = np.ones(2)  # type: ignore[misc]
    with pytest.raises(ValueError):
        example.R[0] = 5.0


def test_to_dict_from_dict_round_trip_is_exact(example, robot, tmp_path):
    again = ActuatorSet.from_dict(example.to_dict(), robot)
    via_yaml = load_actuators(_write(tmp_path, example.to_dict()), robot)
    for other in (again, via_yaml):
        assert other.joint_names == example.joint_names
        for k in (*(f.name for f in dataclasses.fields(ActuatorSet)),):
            if k not in ("joint_names", "source"):
                np.testing.assert_array_equal(getattr(other, k), getattr(example, k), err_msg=k)
    assert again.source == "<dict>"
    no_limit = ActuatorSet.from_dict(_with({}), robot).to_dict()
    assert "voltage_limit" not in no_limit["joints"]["joint1"]


# ----------------------------------------------------------------------- bad input

BAD_FIELDS = [
    # (changes to BASE, joint or None, field or None, message fragment)
    ({"joints.joint2.R": -1}, "joint2", "R", "must be > 0 (got -1.0)"),
    ({"joints.joint1.L": 0}, "joint1", "L", "must be > 0 (got 0.0)"),
    ({"joints.joint1.KN": -2.0}, "joint1", "KN", "must be > 0"),
    ({"joints.joint1.J": 0.0}, "joint1", "J", "must be > 0"),
    ({"joints.joint1.Ke": 0.0}, "joint1", "Ke", "must be > 0"),
    ({"joints.joint1.voltage_limit": 0}, "joint1", "voltage_limit", "must be > 0"),
    ({"joints.joint2.motor.Kt": 0}, "joint2", "motor.Kt", "must be > 0"),
    ({"joints.joint2.motor.gear_ratio": -50}, "joint2", "motor.gear_ratio", "must be > 0"),
    ({"joints.joint2.motor.rotor_inertia": 0}, "joint2", "motor.rotor_inertia", "must be > 0"),
    ({"joints.joint1.nominal.R": -1.0}, "joint1", "nominal.R", "must be > 0 (got -1.0)"),
    ({"joints.joint1.L": float("nan")}, "joint1", "L", "must be a finite number (got nan)"),
    ({"joints.joint1.R": float("inf")}, "joint1", "R", "must be a finite number (got inf)"),
    ({"joints.joint1.J": float("-inf")}, "joint1", "J", "must be a finite number (got -inf)"),
    ({"joints.joint2.motor.Kt": float("nan")}, "joint2", "motor.Kt", "finite number"),
    ({"joints.joint1.voltage_limit": float("inf")}, "joint1", "voltage_limit", "finite"),
    ({"joints.joint1.nominal.L": float("nan")}, "joint1", "nominal.L", "finite number"),
    ({"joints.joint1.L": "abc"}, "joint1", "L", "expected a number, got 'abc'"),
    ({"joints.joint1.R": True}, "joint1", "R", "expected a number, got True"),
    ({"joints.joint1.R": [1, 2]}, "joint1", "R", "expected a number"),
    ({"joints.joint1.R": None}, "joint1", "R", "expected a number, got None"),
    ({"joints.joint1.Lx": 1.0}, "joint1", "Lx", "unknown field 'Lx'"),
    ({"joints.joint2.motor.Ktx": 1.0}, "joint2", "motor.Ktx", "unknown field 'motor.Ktx'"),
    ({"joints.joint1.nominal.voltage_limit": 3}, "joint1", "nominal.voltage_limit", "unknown"),
    ({"joints.joint1.R": DELETE}, "joint1", "R", "required"),
    ({"joints.joint2.motor.gear_ratio": DELETE}, "joint2", "motor.gear_ratio", "required"),
    ({"joints.joint2.KN": 2.0}, "joint2", "motor", "conflicts with KN"),
    ({"joints.joint2.Ke": 2.0, "joints.joint2.J": 1.0}, "joint2", "motor", "conflicts with J, Ke"),
    ({"joints.joint1.KN": DELETE, "joints.joint1.J": DELETE}, "joint1", "KN", "or motor:"),
    ({"joints.joint1.J": DELETE}, "joint1", "J", "required"),
    ({"joints.joint2": None}, "joint2", None, "expected a mapping, got None"),
    ({"joints.joint1.nominal": 3}, "joint1", "nominal", "expected a mapping, got 3"),
    (
        {"joints.elbow": BASE["joints"]["joint1"]},
        "elbow",
        None,
        "not an actuated joint of two_link (actuated: joint1, joint2)",
    ),
    ({"joints.joint2": DELETE}, None, None, "missing joints: joint2"),
    ({"joints": DELETE}, None, "joints", "required"),
    ({"joints": [1, 2]}, None, "joints", "expected a mapping"),
    ({"extra": 1}, None, "extra", "unknown field 'extra'"),
    ({"delta_margin": 0.5}, None, "delta_margin", "must be >= 1 (got 0.5)"),
    ({"delta_margin": float("nan")}, None, "delta_margin", "finite number"),
    ({"delta": {"R": -0.1}}, None, "delta.R", "must be >= 0 (got -0.1)"),
    ({"delta": {"X": 0.1}}, None, "delta.X", "unknown field 'delta.X'"),
]


@pytest.mark.parametrize(("changes", "joint", "field", "fragment"), BAD_FIELDS)
def test_bad_field_raises_one_line_naming_file_joint_and_field(
    tmp_path, robot, changes, joint, field, fragment
):
    path = _write(tmp_path, _with(changes))
    with pytest.raises(ConfigError) as info:
        load_actuators(path, robot)
    msg = str(info.value)
    assert type(info.value) is ConfigError
    assert "\n" not in msg
    assert msg.startswith(f"{path}: ")
    assert fragment in msg
    if joint is not None:
        assert f"joint '{joint}'" in msg
    if field is not None:
        assert f"field '{field}'" in msg or f"unknown field '{field}'" in msg


def test_example_message_format_is_exact(tmp_path, robot):
    path = _write(tmp_path, _with({"joints.joint2.R": -1.0}))
    with pytest.raises(ConfigError) as info:
        load_actuators(path, robot)
    assert str(info.value) == f"{path}: joint 'joint2': field 'R': must be > 0 (got -1.0)"


def test_unknown_joint_message_names_the_robot_and_its_joints(tmp_path):
    ur5 = load_robot("ur5")
    path = _write(tmp_path, _with({"joints.elbow": BASE["joints"]["joint1"]}))
    with pytest.raises(ConfigError, match=r"joint 'elbow': not an actuated joint of ur5 \("):
        load_actuators(path, ur5)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("joints:\n  joint1: {L: 1\n  joint2: [\n", "line "),
        ("joints:\n\tjoint1: 1\n", "malformed YAML at line 2"),
        ("- 1\n- 2\n", "top level must be a mapping (got list)"),
        ("", "top level must be a mapping (got empty document)"),
        ("just a string\n", "top level must be a mapping (got str)"),
    ],
)
def test_malformed_file_raises_one_line_naming_file(tmp_path, robot, text, fragment):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_actuators(path, robot)
    msg = str(info.value)
    assert type(info.value) is ConfigError and "\n" not in msg
    assert msg.startswith(f"{path}: ") and fragment in msg


def test_missing_file_and_directory_raise_config_error(tmp_path, robot):
    with pytest.raises(ConfigError, match=r"nope\.yaml: file not found"):
        load_actuators(tmp_path / "nope.yaml", robot)
    with pytest.raises(ConfigError, match="not a file"):
        load_actuators(tmp_path, robot)


def test_from_dict_rejects_non_mapping_and_names_source(robot):
    with pytest.raises(ConfigError, match=r"^<dict>: top level must be a mapping"):
        ActuatorSet.from_dict([1, 2], robot)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"^cfg: joint 'joint1': field 'L'"):
        ActuatorSet.from_dict(_with({"joints.joint1.L": -1}), robot, source="cfg")


def test_a_misspelt_field_is_named_not_the_field_it_leaves_missing(tmp_path):
    from rledctl import load_robot
    from rledctl.model.actuators import load_actuators

    path = tmp_path / "a.yaml"
    path.write_text(
        "joints:\n  joint1: {L: 1.0e-3, Rr: 1.0, KN: 1.0, J: 0.5}\n"
        "  joint2: {L: 1.0e-3, R: 1.0, KN: 1.0, J: 0.5}\n"
    )
    with pytest.raises(ConfigError, match=r"joint 'joint1': unknown field 'Rr'"):
        load_actuators(path, load_robot("two_link"))


def test_a_joint_or_field_written_twice_is_an_error_not_the_last_one(tmp_path, robot):
    """PyYAML keeps the last of two equal keys; rledctl names the key and both lines."""
    text = (
        "joints:\n"
        "  joint1: {L: 1.0e-3, R: 1.0, KN: 1.0, J: 0.5}\n"
        "  joint2: {L: 1.0e-3, R: 1.0, KN: 1.0, J: 0.5}\n"
        "  joint1: {L: 2.0e-3, R: 1.0, KN: 1.0, J: 0.5}\n"
    )
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_actuators(path, robot)
    assert str(info.value) == (
        f"{path}: line 4: duplicate key 'joint1' (first at line 2): a key may appear once "
        "per mapping"
    )
