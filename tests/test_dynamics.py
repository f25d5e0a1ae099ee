"""Symbolic forward dynamics (ABA in CasADi) against Pinocchio's ABA with armature."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import IDENTITY_ROBOTS, relative_error, robot_by_name

from rledctl.sim.plant import Payload, PlantDeviations, plant_model
from rledctl.symbolic.dynamics import aba_function


@pytest.mark.parametrize("name", IDENTITY_ROBOTS)
def test_symbolic_aba_equals_pinocchio_aba_with_armature(name, rng):
    robot = robot_by_name(name)
    model = robot.model.copy()
    model.armature = rng.uniform(0.01, 0.3, robot.n)
    f = aba_function(model)
    data = model.createData()
    worst = 0.0
    for _ in range(200):
        q = robot.random_configuration(rng)
        v, tau = rng.normal(size=robot.n), 5 * rng.normal(size=robot.n)
        ref = pin.aba(model, data, robot.to_pin_q(q), v, tau)
        worst = max(worst, relative_error(np.array(f(q, v, tau)).ravel(), ref))
    assert worst < 1e-10, f"{name}: symbolic ABA vs pin.aba rel. error {worst:.3e}"


def test_symbolic_aba_follows_plant_deviations(rng):
    robot = robot_by_name("two_link")
    model = plant_model(robot, PlantDeviations(1.2, (Payload(0.5, "tool", (0.0, 0.0, 0.0), 0.05),)))
    model.armature = np.array([0.05, 0.05])
    f = aba_function(model)
    data = model.createData()
    q, v, tau = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
    ref = pin.aba(model, data, q, v, tau)
    assert relative_error(np.array(f(q, v, tau)).ravel(), ref) < 1e-12
