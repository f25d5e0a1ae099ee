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


def _row_stiffness(setup, d):
    """(n,) mean over q_d (10 s, 200 samples) of Σ_j (σW)_j Φa,ij²: row i's adaptation
    stiffness over K_N, from the gains and Φa alone."""
    g, reg = d.gains, setup.regressor
    sw = g["sigma"] * np.asarray(g.get("adaptation_weights", np.ones(reg.m_total)))
    t = np.linspace(0.0, 10.0, 200)
    q, qd, qdd, _ = setup.trajectory.evaluate(t)
    return np.mean(np.asarray(reg.phi_a(q, qd, qdd)) ** 2 @ sw, axis=0)


@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_every_row_learns_at_the_stated_rate_or_sits_at_its_stiffness_cap(robot):
    """σW of (9) per row: λ_a,i = mean Σ_j (σW)_j Φa,ij² / (γ³Γ_i) is the slow root on every
    row, or that row's adaptation stiffness is at its cap (the fast pair's γ²Γ_i(γ²+κ)); the
    largest weight is 1 (σ is σW's largest entry) and every weight is > 0 (V of (26) > 0)."""
    setup, d = _design(robot=robot, actuators=CONFIGS / f"{robot}_actuators.yaml")
    j, g = d.joints, d.gains
    gamma = math.sqrt(g["gamma_sq"])
    Gamma = np.asarray(g["Gamma"])
    stiff = _row_stiffness(setup, d)
    lam = stiff / (gamma**3 * Gamma)
    np.testing.assert_allclose(j["adaptation_rate"], lam, rtol=1e-9)
    slow = -j["slow_root"]
    ratio = stiff / (Gamma * g["gamma_sq"] * (g["gamma_sq"] + g["kappa"]))
    at_rate = np.isclose(lam, slow, rtol=1e-6)
    at_cap = np.isclose(ratio, 1.0, rtol=1e-6)
    assert np.all(at_rate | at_cap), (lam, ratio)
    assert np.all(ratio <= 1.0 + 1e-9)
    w = np.asarray(g["adaptation_weights"])
    assert w.max() == pytest.approx(1.0) and w.min() > 0.0


def test_adaptation_weights_follow_the_parameters_uncertainty():
    """Within a row's block W ∝ r_j² + f_i, r_j = u|α̂(0)_j| (no declared set), the floor f_i
    spending KNOWN_SHARE of the row's weighted excitation (an independent transcription of
    adaptation_directions); the uniform weighting is one weight per block."""
    from rledctl.control.gain_design import KNOWN_SHARE

    setup, d = _design(robot="ur5", actuators=CONFIGS / "ur5_actuators.yaml")
    reg = setup.regressor
    w = np.asarray(d.gains["adaptation_weights"])
    alpha0 = np.asarray(reg.alpha_ak(setup.robot, setup.actuators.nominal()))
    t = np.linspace(0.0, 10.0, 200)
    q, qd, qdd, _ = setup.trajectory.evaluate(t)
    phi = np.asarray(reg.phi_a(q, qd, qdd))
    for i, sl in enumerate(reg.row_slices):
        g = np.mean(phi[:, i, sl] ** 2, axis=0)
        r2 = (0.5 * alpha0[sl]) ** 2
        v = r2 + KNOWN_SHARE * float(r2 @ g) / float(g.sum())
        np.testing.assert_allclose(w[sl] / w[sl].max(), v / v.max(), rtol=1e-9)
    _, uniform = _design(
        robot="ur5", actuators=CONFIGS / "ur5_actuators.yaml", adaptation_weighting="uniform"
    )
    wu = np.asarray(uniform.gains.get("adaptation_weights", np.ones(reg.m_total)))
    for sl in reg.row_slices:  # W = I within each block (a joint's scale may differ)
        np.testing.assert_allclose(wu[sl], wu[sl][0], rtol=1e-12)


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


def test_coupled_fast_modes_with_the_adaptation_stiffness_sit_at_the_sampled_data_limit():
    """Z1: the highest frequency of M(q) q̈ = −K q along q_d, K = diag(K_N0 (γ²Γ(γ²+κ) +
    Σ_j (σW)_j Φa,ij(q)²)), M by Pinocchio's CRBA with J0 as armature, is at the sampled-data
    limit ω_Ts/√f after the design's scaling (above it before: joints 2–4 carry the mode),
    and the joints that do not carry it keep their Γ (ω_i = ω_Ts at M_min,i)."""
    import pinocchio as pin

    setup, d = _design(robot="z1", actuators=CONFIGS / "z1_actuators.yaml")
    g, act, robot = d.gains, setup.actuators, setup.robot
    t = np.linspace(0.0, 10.0, 200)
    q, qd, qdd, _ = setup.trajectory.evaluate(t)
    reg = setup.regressor
    sw = g["sigma"] * np.asarray(g["adaptation_weights"])
    stiff = np.asarray(reg.phi_a(q, qd, qdd)) ** 2 @ sw
    model = robot.model.copy()
    model.armature = np.asarray(act.J0, float)
    data = model.createData()
    hf = g["gamma_sq"] * (g["gamma_sq"] + g["kappa"])
    omega_max = 0.0
    for qk, s2 in zip(robot.to_pin_q(q), stiff, strict=True):
        M = pin.crba(model, data, qk)
        M = np.triu(M) + np.triu(M, 1).T
        K = np.asarray(act.KN0) * (np.asarray(g["Gamma"]) * hf + s2)
        w2 = np.linalg.eigvals(np.linalg.solve(M, np.diag(K))).real.max()
        omega_max = max(omega_max, float(np.sqrt(w2)))
    limit = d.joints["omega_limit_Ts"] / math.sqrt(0.4)
    assert limit * 0.99 <= omega_max <= limit * (1 + 1e-6), (omega_max, limit)
    scaled = [w for w in d.warnings if w.startswith("Γ and σ scaled on")]
    assert scaled, d.warnings
    # the same Γ on the joints no mode above the limit moved: their ω_i = ω_Ts at M_min
    omega = np.asarray(d.joints["omega"])
    kept = np.isclose(omega, d.joints["omega_limit_Ts"], rtol=1e-6)
    assert np.count_nonzero(kept) >= 2, omega
    names = np.asarray(d.joints["names"])
    assert all(name not in scaled[0] for name in names[kept]), (scaled, names[kept])
