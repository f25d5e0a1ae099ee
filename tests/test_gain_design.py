"""gains: auto (control/gain_design.py): the design's identities and its closed loop.

Identities: κ = γ ≥ max{1, κ}; every joint the same fast pair ω_i² = K_N0 Γ_i γ²(γ²+κ)/M_min,i
below the sampled-data limit √(4fγ/(3Ts)) and the electrical corner R0/L0; δ̂(0) = δ;
Π from the declared uncertainty; saturation iff a voltage limit. Closed loop: arms the
design was not tuned on (a random 3-link URDF written here, the double pendulum) converge;
the linearised sampled-data loop of ``rledctl check`` is stable; the paper case keeps the
paper's gains.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rledctl.control.gain_design import DESIGNED, design_gains
from rledctl.control.gains import HybridGains
from rledctl.sim.run import simulate
from rledctl.sim.scenario import load_scenario, scenario_for
from rledctl.studies.check import check_scenario
from rledctl.studies.sizing import init_robot

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def _design(robot="double_pendulum", actuators=None, **kw):
    act = actuators or CONFIGS / f"{robot}_actuators.yaml"
    setup = scenario_for(robot, act).build()
    d = design_gains(
        setup.regressor,
        setup.robot,
        setup.actuators,
        setup.trajectory,
        setup.settings.Ts,
        duration=setup.settings.duration,
        **kw,
    )
    return setup, d


def random_urdf(path: Path, seed: int = 3, links: int = 3) -> Path:
    """A serial arm with random lengths, masses and axes (y or z), revolute joints."""
    rng = np.random.default_rng(seed)
    parts = ['<robot name="rand_arm">', '<link name="base"/>']
    parent, prev = "base", 0.1
    for i in range(links):
        m = rng.uniform(0.5, 3.0)
        ln = rng.uniform(0.2, 0.5)
        ixx = m * ln * ln / 12
        axis = "0 1 0" if i % 2 == 0 else "0 0 1"
        parts += [
            f'<link name="l{i}"><inertial><origin xyz="0 0 {ln / 2:.4f}"/><mass value="{m:.4f}"/>'
            f'<inertia ixx="{ixx:.5f}" iyy="{ixx:.5f}" izz="{m * 1e-3:.5f}" ixy="0" ixz="0" '
            'iyz="0"/></inertial></link>',
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="l{i}"/>'
            f'<origin xyz="0 0 {prev:.4f}"/><axis xyz="{axis}"/>'
            '<limit lower="-2.5" upper="2.5" effort="60" velocity="3"/></joint>',
        ]
        parent, prev = f"l{i}", ln
    parts.append("</robot>")
    path.write_text("\n".join(parts))
    return path


def test_design_identities():
    setup, d = _design()
    g, j = d.gains, d.joints
    gamma = math.sqrt(g["gamma_sq"])
    assert g["kappa"] == pytest.approx(gamma)
    assert gamma >= max(1.0, g["kappa"]) - 1e-12  # Theorem 1)
    act = setup.actuators
    Gamma = np.asarray(g["Gamma"])
    omega_sq = act.KN0 * Gamma * g["gamma_sq"] * (g["gamma_sq"] + g["kappa"]) / j["M_min"]
    omega = np.minimum(j["omega_limit_Ts"], act.R0 / act.L0)
    np.testing.assert_allclose(np.sqrt(omega_sq), omega, rtol=1e-12)
    assert j["omega_limit_Ts"] == pytest.approx(math.sqrt(4 * 0.4 * gamma / (3 * 1e-4)))
    np.testing.assert_allclose(g["delta_hat0"], act.delta)
    assert g["saturate_voltage"] is bool(np.all(np.isfinite(act.voltage_limit)))
    assert g["projection_margin"] == pytest.approx(1.0)  # 2 × the default uncertainty 0.5
    assert g["w_bar0"] == "zero_w"
    assert set(d.explanations) == set(DESIGNED)
    assert all(e.formula for e in d.explanations.values())
    HybridGains.from_dict(g)  # a valid gains mapping
    assert "Gamma" in d.format() and d.to_dict()["gains"]["kappa"] == g["kappa"]


def test_same_loop_on_every_joint_whatever_the_inertia():
    # Γ_i ∝ M_min,i / K_N,i: a joint 10× lighter gets 10× less Γ and the same ω
    setup, d = _design()
    j = d.joints
    np.testing.assert_allclose(j["omega"], j["omega"][0], rtol=1e-12)
    assert np.all(np.asarray(j["omega_at_M_max"]) <= np.asarray(j["omega"]) * (1 + 1e-12))


def test_sigma_meets_the_stated_rate_or_the_stiffness_cap():
    _, d = _design(robot="ur5")
    j, g = d.joints, d.gains
    gamma = math.sqrt(g["gamma_sq"])
    lam = np.asarray(j["adaptation_rate"])
    np.testing.assert_allclose(
        lam, g["sigma"] * np.asarray(j["phi_sq"]) / (gamma**3 * np.asarray(g["Gamma"]))
    )
    slow = -j["slow_root"]
    # either some joint learns at the stated rate (the slow root) or σ hit the cap
    cap = np.asarray(g["Gamma"]) * g["gamma_sq"] * (g["gamma_sq"] + g["kappa"])
    ratio = g["sigma"] * np.asarray(j["phi_sq"]) / cap
    assert np.max(lam) >= slow * (1 - 1e-9) or np.max(ratio) == pytest.approx(1.0)
    assert np.max(ratio) <= 1.0 + 1e-9


def test_overrides_and_a_larger_Ts():
    _, d = _design(overrides={"sigma": 0.5, "gamma_sq": 100})
    assert d.gains["sigma"] == 0.5 and d.gains["gamma_sq"] == pytest.approx(100.0)
    assert d.gains["kappa"] == pytest.approx(10.0)
    assert "sigma" in d.overridden
    _, slow = _design()
    setup, _ = _design()
    d10 = design_gains(
        setup.regressor, setup.robot, setup.actuators, setup.trajectory, 1e-3, duration=10
    )
    # 2γTs ≤ 0.02: γ lowered to 0.01/Ts = 10 (with a warning), ω_Ts = √(4fγ/(3Ts))
    assert d10.gains["gamma_sq"] == pytest.approx(100.0)
    assert any("γ lowered" in w for w in d10.warnings)
    assert d10.joints["omega_limit_Ts"] == pytest.approx(math.sqrt(4 * 0.4 * 10 / 3e-3))
    assert d10.joints["omega_limit_Ts"] < slow.joints["omega_limit_Ts"]


def test_scenario_gains_auto_and_overrides():
    sc = load_scenario(CONFIGS / "double_pendulum.yaml")
    assert sc.spec.controller.gains == "auto"
    g_auto = sc.build().controller.gains
    sc2 = sc.with_updates(controller={"name": "hybrid", "gains": {"auto": True, "sigma": 0.3}})
    g2 = sc2.build().controller.gains
    assert g2.sigma == 0.3
    np.testing.assert_allclose(g2.Gamma, g_auto.Gamma)


def test_paper_case_keeps_the_paper_gains():
    g = load_scenario(CONFIGS / "two_link_paper.yaml").build().controller.gains
    assert g.kappa == 8.0 and g.gamma_sq == pytest.approx(30.0)
    np.testing.assert_allclose(g.Gamma_diagonal(2), 15.0)
    assert g.sigma == 0.2


def test_linearised_loop_of_the_design_is_stable():
    sc = load_scenario(CONFIGS / "double_pendulum.yaml")
    report = check_scenario(sc, points=3)
    for name in ("stability_perfect_current", "stability_electrics", "theorem_gamma"):
        assert report.finding(name).level == "pass", report.finding(name).message


def test_an_arm_nobody_tuned_converges(tmp_path):
    urdf = random_urdf(tmp_path / "rand_arm.urdf")
    res = init_robot(urdf, tmp_path / "init", voltage=48.0)
    assert res["problems"] == []
    sc = scenario_for(urdf, res["actuators"]).with_updates(simulation={"duration": 3.0})
    m = simulate(sc, backend="compiled", progress=False).metrics
    assert m["status"] == "ok"
    first = np.asarray(m["rms_q_tilde_first_second"])
    last = np.asarray(m["rms_q_tilde_last_quarter"])
    assert np.all(last < 1e-3) and np.all(first / last >= 5), (first, last)
    assert np.all(np.asarray(m["max_abs_u"]) <= 48.0 * (1 + 1e-9))


def test_coupled_fast_mode_with_the_adaptation_stiffness_sits_at_the_sampled_data_limit():
    """UR5: the highest frequency of M(q) q̈ = −K q along q_d, K = diag(K_N0 (γ²Γ(γ²+κ) +
    σ‖Φa,i(q)‖²)), M by Pinocchio's CRBA with J0 as armature, equals ω_Ts/√f after the
    design's scaling (it was 581 rad/s before it, 0.79 × ω² above the limit)."""
    import pinocchio as pin

    setup, d = _design(robot="ur5", actuators=CONFIGS / "ur5_actuators.yaml")
    g, act, robot = d.gains, setup.actuators, setup.robot
    t = np.linspace(0.0, 10.0, 200)
    q, qd, qdd, _ = setup.trajectory.evaluate(t)
    phi_sq = np.sum(np.asarray(setup.regressor.phi_a(q, qd, qdd)) ** 2, axis=2)
    model = robot.model.copy()
    model.armature = np.asarray(act.J0, float)
    data = model.createData()
    hf = g["gamma_sq"] * (g["gamma_sq"] + g["kappa"])
    omega_max = 0.0
    for qk, p2 in zip(robot.to_pin_q(q), phi_sq, strict=True):
        M = pin.crba(model, data, qk)
        M = np.triu(M) + np.triu(M, 1).T
        K = np.asarray(act.KN0) * (np.asarray(g["Gamma"]) * hf + g["sigma"] * p2)
        w2 = np.linalg.eigvals(np.linalg.solve(M, np.diag(K))).real.max()
        omega_max = max(omega_max, float(np.sqrt(w2)))
    limit = d.joints["omega_limit_Ts"] / math.sqrt(0.4)
    assert omega_max == pytest.approx(limit, rel=1e-9), (omega_max, limit)
    assert any("scaled by 0.789" in w for w in d.warnings), d.warnings
