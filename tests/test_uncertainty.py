"""Declared uncertainty: the scenario section, its plants, the design and check built on it,
the sweep's axes and the CLI's options (sim/uncertainty.py, issue 21)."""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np
import pytest

from rledctl.cli.uncertainty_args import add_uncertainty_arguments, apply_uncertainty
from rledctl.errors import ConfigError
from rledctl.sim.plant import Payload, PlantDeviations, plant_model
from rledctl.sim.scenario import load_scenario
from rledctl.sim.uncertainty import (
    DeclaredUncertainty,
    declared_bounds,
    sweep_axes,
)
from rledctl.studies.check import check_scenario

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

#: A set on the double pendulum with every part declared, numbers that expose a slip.
SET = {
    "payload": {
        "mass": [0.05, 0.9],
        "frame": "link2",
        "com_box": [[0.0, -0.02, 0.01], [0.03, 0.02, 0.07]],
    },
    "inertia_scale": [0.65, 1.35],
    "electrical": {"L_scale": [0.8, 1.25], "R_scale": [0.85, 1.2], "KN_scale": [0.9, 1.15]},
    "measurement": {"encoder_counts": 65536, "current_noise_std": 0.004},
    "samples": 12,
    "seed": 7,
}


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(CONFIGS / "double_pendulum.yaml").with_updates(uncertainty=SET)


@pytest.fixture(scope="module")
def unc(scenario):
    return DeclaredUncertainty.of(scenario)


@pytest.mark.parametrize(
    "section, message",
    [
        ({"inertia_scale": [1.3, 0.7]}, r"uncertainty\.inertia_scale: expected \[low, high\]"),
        ({"payload": {"mass": [1.0], "frame": "link2"}}, r"uncertainty\.payload\.mass: expected"),
        (
            {"payload": {"mass": [0, 1], "frame": "link2", "com_box": [[0, 0, 0], [1, 1]]}},
            r"uncertainty\.payload\.com_box: expected two corners",
        ),
        (
            {"electrical": {"L_scale": [0.8, 1.2], "J_scale": [1, 2]}},
            r"electrical\.J_scale: unknown key",
        ),
        ({"electrical": {"R_scale": [0.0, 1.2]}}, r"R_scale: expected \[low, high\] with 0 < low"),
        ({"samples": 0}, r"uncertainty\.samples"),
    ],
)
def test_a_bad_section_is_one_line_naming_the_key(section, message):
    base = load_scenario(CONFIGS / "double_pendulum.yaml")
    with pytest.raises(ConfigError, match=message) as err:
        base.with_updates(uncertainty=section)
    assert "\n" not in str(err.value)
    assert str(err.value).startswith(str(CONFIGS / "double_pendulum.yaml"))


def test_vertices_are_the_corners_of_mass_inertia_and_motors(unc):
    verts = unc.vertices()
    assert len(verts) == 8
    masses = sorted({v.payload_mass for v in verts})
    assert masses == [0.05, 0.9]
    assert {v.inertia_scale for v in verts} == {(0.65, 0.65), (1.35, 1.35)}
    fast = [v for v in verts if "motors fast" in v.label]
    slow = [v for v in verts if "motors slow" in v.label]
    assert len(fast) == len(slow) == 4
    for v in fast:  # the quick corner: K_N high, L low, R high
        assert v.motor_scale == {"L": (0.8, 0.8), "R": (1.2, 1.2), "KN": (1.15, 1.15)}
    for v in slow:
        assert v.motor_scale == {"L": (1.25, 1.25), "R": (0.85, 0.85), "KN": (0.9, 0.9)}
    # the centre of mass at the box corner farthest from the frame's origin
    assert all(v.payload_com == (0.03, 0.02, 0.07) for v in verts)


def test_samples_are_a_seeded_latin_hypercube_inside_the_box(unc):
    a, b = unc.sample(), unc.sample()
    assert [s.to_dict() for s in a] == [s.to_dict() for s in b]
    assert len(a) == 12
    masses = np.array([s.payload_mass for s in a])
    strata = np.floor((masses - 0.05) / (0.9 - 0.05) * 12).astype(int)
    assert sorted(strata) == list(range(12))  # one draw in each of the 12 strata
    inertia = np.array([s.inertia_scale for s in a])
    assert inertia.shape == (12, 2) and np.all((inertia >= 0.65) & (inertia <= 1.35))
    assert not np.allclose(inertia[:, 0], inertia[:, 1])  # each link on its own
    com = np.array([s.payload_com for s in a])
    assert np.all(com >= [0.0, -0.02, 0.01]) and np.all(com <= [0.03, 0.02, 0.07])
    assert unc.sample(seed=8)[0].payload_mass != a[0].payload_mass


def test_scenarios_carry_each_plant_and_the_declared_sensors(scenario, unc):
    plant = unc.vertices()[-1]
    (sc,) = unc.scenarios(scenario, [plant])
    spec = sc.spec
    assert spec.plant.payload.mass == plant.payload_mass
    assert spec.plant.payload.offset == list(plant.payload_com)
    assert spec.plant.inertia_scale == list(plant.inertia_scale)
    assert spec.plant.electrical.KN_scale == list(plant.motor_scale["KN"])
    assert spec.plant.electrical.voltage_limit == 12.0  # the base's limit kept
    assert spec.measurement.encoder_counts == 65536
    assert spec.measurement.current_noise_std == 0.004
    setup = sc.build()
    act0 = scenario.build().actuators
    np.testing.assert_allclose(setup.actuators.KN, act0.KN * plant.motor_scale["KN"], rtol=1e-15)
    np.testing.assert_allclose(setup.actuators.L, act0.L * plant.motor_scale["L"], rtol=1e-15)
    np.testing.assert_allclose(setup.actuators.KN0, act0.KN0)  # the controller's unchanged


def test_alpha_hull_holds_every_sampled_plant(scenario, unc):
    """The hull is exact in the inertia factors and K_N (α_ak is linear in each link's
    parameters and in 1/K_N per row): every plant's α_ak — by Pinocchio's own parameters via
    the regressor, plant by plant — lies inside it, and the vertices touch it."""
    setup = scenario.build()
    reg, robot, act = setup.regressor, setup.robot, setup.actuators
    b = declared_bounds(scenario.spec.uncertainty, reg, robot, act, setup.trajectory, 10.0)
    width = b.alpha_hi - b.alpha_lo
    assert np.all(width[reg.rigid_index()] > 0)  # (its friction entries: b/K_N over K_N)
    for s in unc.sample(count=40, seed=3):
        dev = unc.deviations(s)
        alpha = reg.alpha_ak(plant_model(robot, dev), unc.actuators(s, act))
        assert np.all(alpha >= b.alpha_lo - 1e-12 * np.abs(alpha))
        assert np.all(alpha <= b.alpha_hi + 1e-12 * np.abs(alpha))
    # the corners the hull is built from are inside it too (link 1 low at K_N high; the
    # heaviest payload at its farthest corner)
    lo_plant = PlantDeviations(inertia_scale=(0.65, 1.0))
    alpha = reg.alpha_ak(plant_model(robot, lo_plant), act.with_true(KN_scale=1.15))
    assert np.min(alpha - b.alpha_lo) >= -1e-12
    heavy = PlantDeviations(payloads=(Payload(0.9, "link2", (0.03, 0.02, 0.07)),))
    alpha = reg.alpha_ak(plant_model(robot, heavy), act)
    assert np.all((alpha >= b.alpha_lo) & (alpha <= b.alpha_hi))


def test_auto_designs_pi_around_the_declared_set_and_check_says_so(scenario):
    setup = scenario.build()
    g = setup.controller.gains
    assert g.theta_min is not None and g.theta_max is not None
    report = check_scenario(scenario, points=2)
    f = report.finding("alpha_declared_in_pi")
    assert f.level == "pass" and f.value > 0.0, f.message
    assert "8 vertices" in f.message
    # the same set with Π tight around α̂(0) (±5 %): check names a vertex outside it
    narrow = {k: v for k, v in g.to_dict().items() if v is not None and k != "gamma"}
    narrow.update(gamma_sq=g.gamma_sq, theta_min=None, theta_max=None, projection_margin=0.05)
    narrow.pop("projection_floor", None)
    report = check_scenario(
        scenario.with_updates(controller={"name": "hybrid", "gains": narrow}), points=1
    )
    f = report.finding("alpha_declared_in_pi")
    assert f.level == "warn" and f.value < 0.0 and "vertex payload" in f.message, f.message
    assert report.finding("gain_design").value > 0  # auto would change Π back


def test_sweep_axes_cover_every_uncertain_number(unc):
    axes, fixed = sweep_axes(unc)
    n = unc.n
    assert axes["plant.payload.mass"] == {"low": 0.05, "high": 0.9}
    assert {f"plant.payload.offset[{k}]" for k in range(3)} <= set(axes)
    for i, name in itertools.product(range(n), ("L", "R", "KN")):
        assert axes[f"plant.electrical.{name}_scale[{i}]"] == {
            "low": SET["electrical"][f"{name}_scale"][0],
            "high": SET["electrical"][f"{name}_scale"][1],
        }
    assert fixed["plant.inertia_scale"] == [1.0] * n
    assert fixed["measurement.encoder_counts"] == 65536
    assert len(axes) == 1 + 3 + n + 3 * n


def test_a_sweep_file_takes_the_declared_set_as_its_axes(tmp_path, scenario):
    from rledctl.sim.scenario_file import write_scenario
    from rledctl.studies.sweep_file import load_sweep

    write_scenario(scenario, tmp_path / "base.yaml", resolve_auto=False)
    (tmp_path / "sweep.yaml").write_text(
        "name: declared\nbase: base.yaml\nuncertainty: from_scenario\nbackend: compiled\n"
        "axes:\n  plant.payload.mass: {low: 0.2, high: 0.3}\n"
    )
    sweep = load_sweep(tmp_path / "sweep.yaml")
    assert sweep.spec.sampling == "lhs" and sweep.spec.samples == 12 and sweep.spec.seed == 7
    points = sweep.points()
    assert len(points) == 12
    masses = [p["plant.payload.mass"] for p in points]
    assert min(masses) >= 0.2 and max(masses) <= 0.3  # the file's own axis wins
    sc = sweep.scenario(points[0])
    assert sc.spec.plant.electrical.R_scale == [
        points[0][f"plant.electrical.R_scale[{i}]"] for i in range(2)
    ]
    assert sc.spec.measurement.current_noise_std == 0.004
    (tmp_path / "bad.yaml").write_text(
        "name: x\nbase: ../bad_base.yaml\nuncertainty: from_scenario\n"
    )
    (tmp_path.parent / "bad_base.yaml").write_text(
        (CONFIGS / "double_pendulum.yaml")
        .read_text()
        .replace("double_pendulum_actuators.yaml", str(CONFIGS / "double_pendulum_actuators.yaml"))
    )
    with pytest.raises(ConfigError, match="has no uncertainty section"):
        load_sweep(tmp_path / "bad.yaml")


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_uncertainty_arguments(p)
    return p.parse_args(list(argv))


def test_cli_options_build_the_section():
    base = load_scenario(CONFIGS / "double_pendulum.yaml")
    args = _args(
        "--payload-range",
        "0.1:2.5@link2",
        "--com-box",
        "0,0,0:0.01,0,0.05",
        "--inertia-range",
        "0.75:1.2",
        "--motor-range",
        "L=0.9:1.1",
        "--motor-range",
        "KN=0.95:1.05",
        "--declare-encoder-counts",
        "4096",
        "--declare-current-noise",
        "0.02",
        "--samples",
        "5",
        "--sample-seed",
        "3",
    )
    u = apply_uncertainty(base, args).spec.uncertainty
    assert u.payload.mass == [0.1, 2.5] and u.payload.frame == "link2"
    assert u.payload.com_box == [[0.0, 0.0, 0.0], [0.01, 0.0, 0.05]]
    assert u.inertia_scale == [0.75, 1.2]
    assert u.electrical.L_scale == [0.9, 1.1] and u.electrical.KN_scale == [0.95, 1.05]
    assert u.measurement.encoder_counts == 4096 and u.measurement.current_noise_std == 0.02
    assert (u.samples, u.seed) == (5, 3)
    assert apply_uncertainty(base, _args()) is base


@pytest.mark.parametrize(
    "argv, message",
    [
        (("--payload-range", "3"), r"--payload-range 3: expected LOW:HIGH@FRAME"),
        (("--payload-range", "a:b@link2"), r"--payload-range a:b: expected LOW:HIGH"),
        (("--com-box", "0,0,0:1,1,1"), r"--com-box: give --payload-range"),
        (("--motor-range", "J=1:2"), r"--motor-range J=1:2: expected NAME=LOW:HIGH"),
        (("--inertia-range", "1.3:0.7"), r"uncertainty\.inertia_scale: expected \[low, high\]"),
    ],
)
def test_cli_options_are_refused_in_one_line(argv, message):
    base = load_scenario(CONFIGS / "double_pendulum.yaml")
    with pytest.raises(ConfigError, match=message) as err:
        apply_uncertainty(base, _args(*argv))
    assert "\n" not in str(err.value)
