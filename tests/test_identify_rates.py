"""The electrical fit at the rates arms run (1 kHz logs of a 1 kHz loop): the exact
zero-order-hold relation against a closed-form current, and L, R, K_e within 2 % on rledctl's
own logs and on logs of a plant written independently (tests/independent_plant.py), where the
former trapezoid fit was 9 % (rledctl's log) and 33–72 % (the independent one) off."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from excitation import identification_run, multisine_csv, scenario_of
from independent_plant import Motors, MultiSine, plant_model, simulate_log
from scipy.integrate import solve_ivp

from rledctl.logs.joint_log import JointLog
from rledctl.model.actuators import load_actuators
from rledctl.model.robot import load_robot
from rledctl.studies.identify import electrical_prediction, encoder_quantum, identify, zoh_lag

TWO_LINK_URDF = str(Path(__file__).parent.parent / "robots" / "two_link" / "two_link.urdf")
#: UR5-sized motors on the two-link arm: K_e = 12.6 V·s/rad with L/R = 1.7 ms, where the
#: back-EMF's lag inside a 1 ms sample is as large as L İ in the band of the motion.
MOTORS = {
    "delta": {"L": 1.5e-4, "R": 0.1, "Ke": 2.0},
    "joints": {
        "joint1": {
            **{"L": 0.6e-3, "R": 0.35, "KN": 12.6, "Ke": 12.6, "J": 1.0, "voltage_limit": 48},
            "nominal": {"L": 0.66e-3, "R": 0.31, "Ke": 11.5},
        },
        "joint2": {
            **{"L": 1.2e-3, "R": 1.0, "KN": 7.07, "Ke": 7.07, "J": 0.2, "voltage_limit": 48},
            "nominal": {"L": 1.1e-3, "R": 1.1, "Ke": 7.7},
        },
    },
}


#: the independent two-link plant of these tests: link inertia ±30 %, a 0.4 kg payload off the
#: axis, motors 10–20 % off nominal (K_N too), friction, 17-bit, 10 mA
INERTIA, PAYLOAD = [1.3, 0.7], (0.4, [0.5, 0.02, 0.01])


def two_link_independent_log(folder: Path, duration: float, **friction) -> dict:
    """The two-link arm with :data:`MOTORS` (written to ``folder``/motors.yaml) logged by the
    independent plant (tests/independent_plant.py) under its own 1 kHz law with a ±2 V dither:
    {"robot", "actuators", "nominal", "true", "model", "t", "q", "I", "u", "state"}.
    ``friction``: the plant's (``simulate_log``'s viscous, coulomb, coulomb_smoothing, static,
    static_smoothing; viscous [0.05, 0.03] and coulomb [0.2, 0.1] N·m by default)."""
    robot = load_robot("two_link")
    (folder / "motors.yaml").write_text(yaml.safe_dump(MOTORS))
    actuators = load_actuators(folder / "motors.yaml", robot)
    nominal = Motors(
        *(np.asarray(getattr(actuators, k), float) for k in ("L0", "R0", "Ke0", "KN0", "J0"))
    )
    true = Motors(
        nominal.L * [1.2, 0.8], nominal.R * [0.8, 1.2], nominal.Ke * [1.1, 0.9],
        nominal.KN * [1.1, 0.9], nominal.J,
    )  # fmt: skip
    model = plant_model(TWO_LINK_URDF, INERTIA, PAYLOAD)
    t, q, I, u, state = simulate_log(
        model,
        true,
        plant_model(TWO_LINK_URDF),
        nominal,
        MultiSine([0.5, 0.25], [1.2, 1.0], f0=0.4, seed=1),
        Ts=1e-3,
        duration=duration,
        dither=2.0,
        **{"viscous": [0.05, 0.03], "coulomb": [0.2, 0.1], **friction},
    )
    return {
        "robot": robot, "actuators": actuators, "nominal": nominal, "true": true,
        "model": model, "t": t, "q": q, "I": I, "u": u, "state": state,
    }  # fmt: skip


def test_zoh_lag_is_its_closed_form_and_series():
    x = np.array([1e-6, 5e-3, 9.9e-3, 1.01e-2, 0.3, 1.0, 5.0, 40.0])
    g, dg = zoh_lag(x)
    closed = 0.5 + 1.0 / np.expm1(x) - 1.0 / x
    np.testing.assert_allclose(g[3:], closed[3:], rtol=1e-12)
    np.testing.assert_allclose(g[:3], x[:3] / 12 - x[:3] ** 3 / 720, rtol=1e-9)
    assert abs(g[5] - (1 / (math.e - 1) - 0.5)) < 1e-15  # 0.0819767…
    h = 1e-6
    numeric = (zoh_lag(x + h)[0] - zoh_lag(x - h)[0]) / (2 * h)
    np.testing.assert_allclose(dg[1:], numeric[1:], rtol=1e-5, atol=1e-9)


def test_the_zoh_relation_is_exact_for_a_current_integrated_to_round_off():
    """L İ + R I = u_k − K_e q̇(t) with u held and q̇ linear in each sample, integrated by an
    ODE solver at 1e-12: the relation reproduces u_k to 1e-7 of it; the trapezoid alone (its
    lag term dropped) misses by the 1e-3 that biased L̂ at 1 kHz."""
    L, R, Ke, Ts = 0.6e-3, 0.35, 12.6, 1e-3
    rng = np.random.default_rng(3)
    K = 40
    u = rng.uniform(-10, 10, K)
    v_nodes = np.cumsum(rng.normal(0, 0.05, K + 1))  # q̇ at the sample instants, linear between
    I = [0.3]
    q = [0.0]
    for k in range(K):

        def rhs(t, y, k=k):
            v = v_nodes[k] + (v_nodes[k + 1] - v_nodes[k]) * t / Ts
            return [(u[k] - R * y[0] - Ke * v) / L, v]

        sol = solve_ivp(rhs, (0, Ts), [I[-1], q[-1]], rtol=1e-12, atol=1e-14, method="DOP853")
        I.append(sol.y[0, -1])
        q.append(sol.y[1, -1])
    I, q = np.array(I), np.array(q)
    cols = np.column_stack(
        [np.diff(I) / Ts, 0.5 * (I[1:] + I[:-1]), np.diff(q) / Ts, np.diff(v_nodes) / Ts]
    )
    u_hat, jac = electrical_prediction((L, R, Ke), cols, Ts)
    assert np.max(np.abs(u_hat - u)) < 1e-7 * np.max(np.abs(u))
    trapezoid = cols[:, :3] @ np.array([L, R, Ke])
    assert np.max(np.abs(trapezoid - u)) > 1e-3
    # the Jacobian is the derivative of the prediction
    for c, h in enumerate((1e-9, 1e-7, 1e-6)):
        theta = np.array([L, R, Ke])
        up, dn = theta.copy(), theta.copy()
        up[c] += h
        dn[c] -= h
        numeric = (
            electrical_prediction(up, cols, Ts)[0] - electrical_prediction(dn, cols, Ts)[0]
        ) / (2 * h)
        np.testing.assert_allclose(jac[:, c], numeric, rtol=1e-5, atol=1e-6 * np.abs(numeric).max())


def test_the_encoder_quantum_is_found_and_a_smooth_channel_has_none():
    q = np.sin(np.linspace(0, 6, 3000))
    step = 2 * np.pi / 2**17
    assert encoder_quantum(step * np.floor(q / step + 0.5)) == pytest.approx(step, rel=1e-6)
    assert encoder_quantum(q) == 0.0
    assert encoder_quantum(np.zeros(100)) == 0.0


def _errors(ident, L, R, Ke):
    return {
        k: np.abs(getattr(ident, k) / np.asarray(v) - 1.0)
        for k, v in (("L", L), ("R", R), ("Ke", Ke))
    }


def test_L_R_Ke_within_2_percent_on_rledctls_own_1kHz_log(tmp_path):
    """The hybrid law at Ts = 1 ms (its relay switching every sample), 17-bit, 10 mA: the
    trapezoid fit gave L −9 % and R 0.95 % (21σ) on this log."""
    (tmp_path / "motors.yaml").write_text(yaml.safe_dump(MOTORS))
    traj = multisine_csv(tmp_path / "ex.csv", [0.5, 0.25], [0.8, 0.7], 2.0, f0=0.5, seed=0)
    scenario = scenario_of(
        {
            "name": "tl_1khz",
            "robot": "two_link",
            "actuators": "motors.yaml",
            "plant": {
                "inertia_scale": [1.3, 0.7],
                "payload": {"mass": 0.4, "frame": "tool", "offset": [0.02, 0.0, 0.01]},
                "electrical": {
                    "L_scale": [1.2, 0.8],
                    "R_scale": [0.8, 1.2],
                    "Ke_scale": [1.1, 0.9],
                },
            },
            "trajectory": {"type": "csv", "path": traj.name},
            "initial": {"q_offset": 0.0, "q_dot": "desired"},
            "controller": {"name": "hybrid", "gains": "auto"},
            "simulation": {"Ts": 1e-3, "duration": 2.0},
            "measurement": {"encoder_counts": 131072, "current_noise_std": 0.01, "seed": 1},
        },
        tmp_path,
    )
    setup, result, log = identification_run(scenario)
    assert result.info["status"] == "ok"
    ident = identify(log, setup.robot, setup.actuators, regressor=setup.regressor)
    a = setup.plant.actuators
    for name, rel in _errors(ident, a.L, a.R, a.Ke).items():
        assert np.all(rel < 0.02), (name, rel)
    z = (ident.L - a.L) / ident.electrical_std[:, 0]
    assert np.all(np.abs(z) < 4.0), z


def test_L_R_Ke_within_2_percent_on_an_independent_plants_1kHz_log(tmp_path):
    """Pinocchio ABA + RK4 at Ts/10, this test's own PD + feed-forward voltage law at 1 kHz
    with a ±2 V dither, motors 10–20 % off nominal, link inertia ±30 %, a payload, friction,
    17-bit, 10 mA: the trapezoid fit gave L −73 % and −49 % on this log."""
    case = two_link_independent_log(tmp_path, duration=2.0)
    robot, actuators, true = case["robot"], case["actuators"], case["true"]
    t, q, I, u = case["t"], case["q"], case["I"], case["u"]
    log = JointLog(t=t, q=q, I=I, u=u, joint_names=robot.joint_names, source="<independent>")
    ident = identify(log, robot, actuators)
    for name, rel in _errors(ident, true.L, true.R, true.Ke).items():
        assert np.all(rel < 0.02), (name, rel)
    z = (ident.L - true.L) / ident.electrical_std[:, 0]
    assert np.all(np.abs(z) < 4.0), z
