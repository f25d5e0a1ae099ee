"""bench/mujoco.py: the MuJoCo model is the same arm as rledctl's; without mujoco the
benchmark's row says so instead of failing."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from conftest import DATA

from rledctl import load_robot
from rledctl.bench.core import RobotContext, Settings
from rledctl.bench.mujoco import bench_closed_loop_vs_mujoco, mujoco_model


def test_without_mujoco_the_row_says_so(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco raises ImportError
    robot = load_robot("two_link")
    (row,) = bench_closed_loop_vs_mujoco(RobotContext("two_link", robot, None), Settings())
    assert row.benchmark == "closed_loop_vs_mujoco" and math.isnan(row.value)
    assert "not installed" in row.quantity and "mujoco" in row.details["missing"]
    assert row.met is None


@pytest.mark.parametrize("name", ["two_link", "ur5", "panda", str(DATA / "mjcf/ur5_motors.xml")])
def test_the_mujoco_model_is_the_same_arm(name):
    mujoco = pytest.importorskip("mujoco")
    import pinocchio as pin

    robot = load_robot(name)
    J = np.linspace(0.1, 0.5, robot.n)
    m = mujoco_model(robot, J, 1e-4)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 and m.opt.timestep == 1e-4
    d = mujoco.MjData(m)
    model = robot.model.copy()
    model.armature = J.copy()
    data = model.createData()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = robot.random_configuration(rng)
        v, tau = rng.normal(size=robot.n), 10 * rng.normal(size=robot.n)
        d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, v, tau
        mujoco.mj_forward(m, d)
        ref = pin.aba(model, data, robot.to_pin_q(q), v, tau)
        assert np.max(np.abs(d.qacc - ref)) <= 1e-12 * max(1.0, np.max(np.abs(ref)))
