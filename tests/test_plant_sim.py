"""The RLED plant (eqs. 1–2) and the sampled-data loop: energy balance, RK4 order,
measurement model, divergence handling and logging."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import robot_by_name

from rledctl.model.actuators import ActuatorSet
from rledctl.model.trajectory import Sinusoid
from rledctl.sim.loop import LoopSettings, Measurement
from rledctl.sim.plant import Payload, PlantDeviations, RLEDPlant, plant_model
from rledctl.sim.run import simulate
from rledctl.sim.system import Setup


def _actuators(robot, KN=1.0, L=2e-3, R=1.5, J=0.05) -> ActuatorSet:
    data = {"joints": {j: {"L": L, "R": R, "KN": KN, "Ke": KN, "J": J} for j in robot.joint_names}}
    return ActuatorSet.from_dict(data, robot)


class OpenLoopVoltage:
    """u(t) = a·sin(ω t) per joint, ignoring the measurements (a test signal source)."""

    name = "open_loop"

    def __init__(self, amplitude, omega):
        self.amplitude, self.omega = np.asarray(amplitude, float), omega

    def reset(self, t0, q0, I0):
        self.seen = []

    def step(self, t, q_meas, I_meas):
        self.seen.append((q_meas.copy(), I_meas.copy()))
        return self.amplitude * np.sin(self.omega * t + np.arange(len(self.amplitude)))

    def log(self):
        return {"I_des": np.zeros(len(self.amplitude))}


def _augmented_rk4(plant, x, u, h):
    """RK4 on (x, W) with Ẇ = uᵀI − IᵀRI: the electrical work the supply puts in, net of losses."""
    n = plant.n
    R = plant.actuators.R

    def f(z):
        xdot = plant.state_derivative(z[:-1], u)
        I = z[2 * n : 3 * n]
        return np.append(xdot, u @ I - I @ (R * I))

    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.mark.parametrize("name", ["two_link", "ur5"])
def test_open_loop_energy_balance_with_gravity_off(name):
    """d/dt(½q̇ᵀ(D+J)q̇ + ½IᵀLI) = uᵀI − IᵀRI when K_N = K_e: the mismatch over a 1 s run is
    the integrator's error, so it is small and falls ~16× when the RK4 step halves."""
    robot = robot_by_name(name)
    plant = RLEDPlant(robot, _actuators(robot))
    plant.model.gravity.linear[:] = 0.0
    n = robot.n
    rng = np.random.default_rng(3)
    z0 = np.concatenate(
        [
            robot.q_reference + 0.1 * rng.normal(size=n),
            0.2 * rng.normal(size=n),
            rng.normal(size=n),
            [0.0],
        ]
    )
    Ts = 1e-3

    def mismatch(substeps):
        z = z0.copy()
        e0 = plant.energy(z[:n], z[n : 2 * n], z[2 * n : 3 * n])
        for k in range(1000):  # 1 s, ZOH voltage changing every Ts
            u = 3.0 * np.sin(7.0 * k * Ts + np.arange(n))
            for _ in range(substeps):
                z = _augmented_rk4(plant, z, u, Ts / substeps)
        e1 = plant.energy(z[:n], z[n : 2 * n], z[2 * n : 3 * n])
        stored = (e1["kinetic"] + e1["magnetic"]) - (e0["kinetic"] + e0["magnetic"])
        return abs(stored - z[-1]) / max(abs(z[-1]), e0["kinetic"] + e0["magnetic"])

    coarse, fine = mismatch(4), mismatch(8)
    assert fine < 1e-6, f"relative energy mismatch {fine:.3e} with 8 RK4 substeps"
    assert coarse / fine > 10.0, f"mismatch {coarse:.3e} → {fine:.3e}: not the integrator's O(h⁴)"


def test_rk4_error_shrinks_sixteenfold_when_the_step_halves():
    robot = robot_by_name("two_link")
    plant = RLEDPlant(robot, _actuators(robot, L=5e-2, R=1.0))
    x0 = np.array([0.3, -0.4, 0.5, -0.2, 1.0, -1.0])
    u = np.array([2.0, -1.0])

    def run(h, T=0.5):
        x = x0.copy()
        for _ in range(int(round(T / h))):
            x = plant.rk4_step(x, u, h)
        return x

    ref = run(0.5 / 4096)
    errors = [np.max(np.abs(run(h) - ref)) for h in (0.5 / 64, 0.5 / 128, 0.5 / 256)]
    ratios = [errors[i] / errors[i + 1] for i in range(2)]
    for r in ratios:
        assert 12.0 < r < 20.0, f"error ratios {ratios} (errors {errors}): RK4 should give ~16"


def test_plant_model_applies_inertia_scale_and_payload():
    robot = robot_by_name("two_link")
    dev = PlantDeviations(inertia_scale=1.5, payloads=(Payload(0.7, "tool", (0.0, 0.0, 0.0)),))
    model = plant_model(robot, dev)
    m2 = robot.model.inertias[2].mass
    assert model.inertias[1].mass == pytest.approx(1.5 * robot.model.inertias[1].mass)
    assert model.inertias[2].mass == pytest.approx(1.5 * m2 + 0.7)
    # the payload sits at the tool frame, 1 m along link 2's x axis
    tool = robot.model.frames[robot.model.getFrameId("tool")].placement.translation
    com = model.inertias[2].lever
    expected = (1.5 * m2 * robot.model.inertias[2].lever + 0.7 * tool) / (1.5 * m2 + 0.7)
    np.testing.assert_allclose(com, expected, atol=1e-12)


def test_plant_errors_name_the_bad_field():
    robot = robot_by_name("two_link")
    from rledctl.errors import ConfigError

    with pytest.raises(ConfigError, match="payload frame 'nowhere' not found"):
        plant_model(robot, PlantDeviations(payloads=(Payload(1.0, "nowhere"),)))
    with pytest.raises(ConfigError, match="inertia_scale"):
        plant_model(robot, PlantDeviations(inertia_scale=-1.0))
    with pytest.raises(ConfigError, match="plant.viscous must be finite and >= 0"):
        RLEDPlant(robot, _actuators(robot), PlantDeviations(viscous_friction=[-1.0, 0.0]))


def test_friction_opposes_motion_and_is_off_by_default():
    robot = robot_by_name("two_link")
    plain = RLEDPlant(robot, _actuators(robot))
    assert np.all(plain.friction(np.array([1.0, -2.0])) == 0.0)
    rough = RLEDPlant(
        robot, _actuators(robot), PlantDeviations(viscous_friction=0.5, coulomb_friction=0.2)
    )
    tau_f = rough.friction(np.array([1.0, -2.0]))
    np.testing.assert_allclose(tau_f, [0.5 + 0.2, -1.0 - 0.2], rtol=1e-6)


def test_loop_logs_every_kth_sample_and_the_controller_sees_only_sampled_q_and_I():
    robot = robot_by_name("two_link")
    plant = RLEDPlant(robot, _actuators(robot))
    ctrl = OpenLoopVoltage([1.0, -1.0], 5.0)
    traj = Sinusoid(offset=0.0, amplitude=0.1, frequency=0.5, n=2)
    res = simulate(
        Setup.from_plant(
            plant,
            ctrl,
            traj,
            q0=np.zeros(2),
            settings=LoopSettings(Ts=1e-3, duration=0.1, log_every=10),
            measurement=Measurement(encoder_counts=4096),
        ),
        backend="python",
    )
    assert res.info["status"] == "ok"
    np.testing.assert_allclose(res.t, np.arange(11) * 1e-2, atol=1e-12)
    quantum = 2 * np.pi / 4096
    q_seen = np.array([s[0] for s in ctrl.seen])
    np.testing.assert_allclose(q_seen / quantum, np.round(q_seen / quantum), atol=1e-9)
    assert len(ctrl.seen) == 101


def test_current_noise_is_seeded_and_reproducible():
    robot = robot_by_name("two_link")
    runs = []
    for seed in (1, 1, 2):
        ctrl = OpenLoopVoltage([1.0, 1.0], 3.0)
        simulate(
            Setup.from_plant(
                RLEDPlant(robot, _actuators(robot)),
                ctrl,
                Sinusoid(0.0, 0.1, 0.5, n=2),
                q0=np.zeros(2),
                settings=LoopSettings(Ts=1e-3, duration=0.05),
                measurement=Measurement(current_noise_std=0.1, seed=seed),
            ),
            backend="python",
        )
        runs.append(np.array([s[1] for s in ctrl.seen]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])
    assert 0.05 < np.std(runs[0][1:] - runs[0][1:].mean(axis=0)) < 0.5


def test_divergence_stops_the_run_with_time_and_cause_and_keeps_the_log():
    robot = robot_by_name("two_link")
    plant = RLEDPlant(robot, _actuators(robot))

    class Runaway(OpenLoopVoltage):
        def step(self, t, q_meas, I_meas):
            return np.full(2, 1e3 * (1 + t * 1e3))

    res = simulate(
        Setup.from_plant(
            plant,
            Runaway([0, 0], 0),
            Sinusoid(0.0, 0.1, 0.5, n=2),
            q0=np.zeros(2),
            settings=LoopSettings(Ts=1e-4, duration=1.0, max_current=50.0, log_every=5),
        ),
        backend="python",
    )
    assert res.info["status"] == "diverged"
    div = res.info["divergence"]
    assert "max_current" in div["cause"] and 0 < div["t"] < 1.0
    assert res.t[-1] == pytest.approx(div["t"])
    assert len(res.t) >= 2 and np.max(np.abs(res.I[-1])) > 50.0
    assert res.metrics["status"] == "diverged"


def test_a_massless_intermediate_link_gives_a_finite_plant(tmp_path):
    """A zero-mass link between two joints (common in URDFs) is scaled without NaN."""
    from rledctl import load_robot

    urdf = tmp_path / "massless.urdf"
    urdf.write_text(
        """<robot name="massless"><link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="3"/></joint>
  <link name="l1"><inertial><mass value="0"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="3"/></joint>
  <link name="l2"><inertial><origin xyz="0.2 0 0"/><mass value="1.0"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
</robot>"""
    )
    robot = load_robot(urdf)
    joints = {j: {"L": 1e-3, "R": 1.0, "KN": 1.0, "J": 0.01} for j in robot.joint_names}
    actuators = ActuatorSet.from_dict({"joints": joints}, robot)
    plant = RLEDPlant(robot, actuators, PlantDeviations(inertia_scale=1.2))
    for i in range(1, plant.model.njoints):
        assert np.all(np.isfinite(np.asarray(plant.model.inertias[i].toDynamicParameters())))
    q_ddot, I_dot = plant.dynamics(np.array([0.1, 0.2]), np.zeros(2), np.ones(2), np.zeros(2))
    assert np.all(np.isfinite(q_ddot)) and np.all(np.isfinite(I_dot))
