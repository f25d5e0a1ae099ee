"""One base-parameter set for the whole arm (issue 30 items 2 and 4): its rank against an
independent rank computation on Pinocchio's joint torque regressor, α_ak as its linear map
(two rows sharing a parameter give one estimate), and the 95 % intervals' coverage over 20
seeds of logs of the independently written plant (tests/independent_plant.py)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from independent_plant import MultiSine, perturbed_arm, simulate_log
from test_identify_rates import MOTORS

from rledctl.logs.joint_log import JointLog
from rledctl.model.actuators import load_actuators
from rledctl.model.robot import load_robot
from rledctl.studies.base_parameters import base_parameters
from rledctl.studies.identify import IdentifySettings, identify
from rledctl.symbolic.regressor import derive_regressor, full_parameters

IIWA = Path(__file__).parent / "data" / "corpus" / "kuka_iiwa.urdf"


def _pinocchio_rank(robot, K=300, seed=7) -> int:
    """The rank of Pinocchio's ``computeJointTorqueRegressor`` (10 columns per body) with one
    armature column per joint (q̈_i in row i), stacked over K random states: by the SVD,
    singular values above 1e-9 × the largest (a tolerance of its own, not rledctl's QR)."""
    model = robot.model
    data = model.createData()
    rng = np.random.default_rng(seed)
    n = robot.n
    rows = []
    for _ in range(K):
        q = robot.to_pin_q(robot.random_configuration(rng))
        v, a = rng.normal(size=n), rng.normal(size=n)
        Y = pin.computeJointTorqueRegressor(model, data, q, v, a)
        rows.append(np.hstack([Y, np.diag(a)]))
    sv = np.linalg.svd(np.vstack(rows), compute_uv=False)
    return int(np.sum(sv > 1e-9 * sv[0]))


@pytest.mark.parametrize(
    "name",
    ["two_link", pytest.param(str(IIWA), marks=pytest.mark.slow)],  # 6 s to derive
)
def test_the_whole_arm_set_has_the_rank_of_the_stacked_torque_regressor(name):
    robot = load_robot(name)
    reg = derive_regressor(robot)
    base = base_parameters(reg)
    rank = _pinocchio_rank(robot)
    assert base.r == rank, (base.r, rank)
    assert base.r < reg.m_total  # fewer than the per-row combinations: rows share them
    # α_a of any parameters is the map T·β of the base parameters (no refit)
    rng = np.random.default_rng(3)
    theta = full_parameters(robot.model, np.zeros(robot.n)) * rng.uniform(0.5, 1.5, 11 * robot.n)
    np.testing.assert_allclose(
        (base.T @ base.of(theta))[base.moved], (reg.combination @ theta)[base.moved], atol=1e-9
    )


def _open_loop_log(robot, regressor, KN, theta_scale=1.2, seed=0, noise=0.005):
    """A synthetic log: an analytic multi-sine, the current of inverse dynamics (Pinocchio's
    RNEA with armature) divided by K_N, 5 mA white noise — no closed loop, no filters."""
    model = robot.model.copy()
    for j in range(1, model.njoints):
        Y = model.inertias[j]
        model.inertias[j] = pin.Inertia(Y.mass * theta_scale, Y.lever, Y.inertia * theta_scale)
    model.armature = np.full(robot.n, 0.5)
    data = model.createData()
    traj = MultiSine([0.5, 0.25], [1.2, 1.0], f0=0.4, seed=seed)
    t = 1e-3 * np.arange(3000)
    q, I = np.empty((t.size, 2)), np.empty((t.size, 2))
    rng = np.random.default_rng(seed)
    for k, tk in enumerate(t):
        qk, vk, ak = traj(tk)
        q[k] = qk
        I[k] = pin.rnea(model, data, qk, vk, ak) / KN + noise * rng.standard_normal(2)
    return JointLog(t=t, q=q, I=I, u=None, joint_names=robot.joint_names, source="<synthetic>")


def test_two_rows_sharing_a_parameter_give_one_estimate(tmp_path):
    """The two-link arm's m[link2]-led combinations appear in both rows: the whole-arm fit
    estimates them once (β̂), and each row's α̂_ak is k̂_i·T_i β̂/K_N0,i exactly; the per-row
    fit gives the two rows two different numbers for the same physical combination."""
    robot = load_robot("two_link")
    reg = derive_regressor(robot)
    (tmp_path / "motors.yaml").write_text(yaml.safe_dump(MOTORS))
    actuators = load_actuators(tmp_path / "motors.yaml", robot)
    KN = np.asarray(actuators.KN0, float) * [1.1, 0.9]  # the torque constants are not K_N0
    log = _open_loop_log(robot, reg, KN)
    ident = identify(log, robot, actuators, regressor=reg, mechanics_only=True)
    base, fit = ident.base, ident.base_fit
    assert base.r == 7 and reg.m_total > base.r
    KN0 = reg.expand_rows(actuators.KN0)
    gains = reg.expand_rows(fit.gain)
    np.testing.assert_allclose(ident.alpha_ak, gains * (base.T @ fit.beta) / KN0, rtol=1e-12)
    # a combination both rows carry: the same row of T in both blocks
    row1, row2 = reg.row_slices
    shared = [
        (a, b)
        for a in range(row1.start, row1.stop)
        for b in range(row2.start, row2.stop)
        if np.count_nonzero(base.T[a]) == 1 and np.array_equal(base.T[a], base.T[b])
    ]
    assert shared, "no combination in both rows"
    per_row = identify(
        log,
        robot,
        actuators,
        regressor=reg,
        mechanics_only=True,
        settings=IdentifySettings(whole_arm=False),
    )
    for a, b in shared:
        torque = ident.alpha_ak * KN0 / gains  # α_a: one number for the two rows
        assert torque[a] == pytest.approx(torque[b], rel=1e-12)
        rows = per_row.alpha_ak * reg.expand_rows(KN)
        assert abs(rows[a] / rows[b] - 1) > 1e-6  # the per-row fit: two estimates
    # the per-joint gains K_N0/K_N: their ratio is the torque constants' (the common scale
    # is the gauge Σ ln k = 0)
    ratio = fit.gain[0] / fit.gain[1]
    KN0_ = np.asarray(actuators.KN0, float)
    assert ratio == pytest.approx((KN[1] / KN0_[1]) / (KN[0] / KN0_[0]), rel=0.01)
    J = dataclasses.replace(actuators, J=np.full(2, 0.5))
    truth = reg.alpha_a(_scaled(robot.model, 1.2), J) / reg.expand_rows(KN)
    big = np.abs(truth) > 0.05 * np.abs(truth).max()
    assert np.max(np.abs(ident.alpha_ak[big] / truth[big] - 1)) < 0.01


def _scaled(model, s):
    model = model.copy()
    for j in range(1, model.njoints):
        Y = model.inertias[j]
        model.inertias[j] = pin.Inertia(Y.mass * s, Y.lever, Y.inertia * s)
    return model


# ------------------------------------------------------------------ coverage (slow)


def _independent_case(robot, actuators, seed, duration=8.0):
    """The UR5 on the independent plant: payload 5 kg (its rating) off the flange axis,
    link inertia ±30 %, motors ±20 % (K_N ±10 %), friction, 17-bit, 10 mA, a 1 kHz loop."""
    rng = np.random.default_rng(seed)
    n = robot.n
    nominal_model = pin.buildModelFromUrdf(str(robot.urdf_path))
    nom, true, model = perturbed_arm(nominal_model, actuators, rng, 5.0)
    t, q, I, uu, _ = simulate_log(
        model,
        true,
        nominal_model,
        nom,
        MultiSine(robot.q_reference, np.full(n, 0.6), f0=0.25, seed=seed),
        Ts=1e-3,
        duration=duration,
        substeps=4,
        viscous=rng.uniform(0.5, 2.0, n),
        coulomb=rng.uniform(0.2, 0.8, n),
        dither=2.0,
        seed=seed,
    )
    log = JointLog(t=t, q=q, I=I, u=uu, joint_names=robot.joint_names, source=f"<ur5 {seed}>")
    return model, true, log


@pytest.mark.slow
def test_the_95_percent_intervals_cover_90_to_98_percent_over_20_independent_seeds(tmp_path):
    from rledctl.studies.sizing import init_robot

    robot = load_robot("ur5")
    info = init_robot("ur5", tmp_path)
    actuators = load_actuators(info["actuators"], robot)
    reg = derive_regressor(robot)
    inside = total = 0
    box_inside = box_total = 0
    payload = []  # per seed, the worst payload-carrying α_ak (led by wrist_3's m, mc)
    carrying = np.array(
        [
            p.split(": ", 1)[1].startswith(
                ("m[wrist_3_link]", "mc_x[wrist_3_link]", "mc_z[wrist_3")
            )
            for p in reg.parameter_names
        ]
    )
    for seed in range(20):
        model, true, log = _independent_case(robot, actuators, seed)
        ident = identify(log, robot, actuators, regressor=reg, mechanics_only=True)
        truth = reg.alpha_a(model, dataclasses.replace(actuators, J=true.J))
        truth = truth / reg.expand_rows(true.KN)
        est = ~ident.held
        lo, hi = ident.confidence_interval()
        inside += int(np.sum(((lo <= truth) & (truth <= hi))[est]))
        total += int(est.sum())
        big = np.zeros(truth.size, bool)
        for sl in reg.row_slices:
            big[sl] = np.abs(truth[sl]) > 0.05 * np.abs(truth[sl]).max()
        sel = carrying & big & est
        payload.append(float(np.max(np.abs(ident.alpha_ak[sel] / truth[sel] - 1))))
        plo, phi = ident.projection_box()
        box_inside += int(np.sum((plo <= truth) & (truth <= phi)))
        box_total += truth.size
    share = inside / total
    print(f"coverage of the 95 % intervals: {share:.3f} ({inside}/{total})")
    print(f"Π holds the truth: {box_inside}/{box_total}")
    print("payload-carrying worst per seed:", np.round(payload, 4))
    assert 0.90 <= share <= 0.98, share
    assert box_inside == box_total
    # the per-row fit of the same logs: 9–130 % (one row alone cannot tell the payload)
    assert np.median(payload) < 0.02, payload


def test_the_consistent_fit_runs_without_voltages_through_the_whole_arm_gains(tmp_path):
    """--consistent in the mechanics-only mode: a physical arm (pseudo-inertia ⪰ 0) whose
    α_ak is k̂_i E_i θ̂/K_N0,i with the whole-arm fit's gains, near the truth of a log whose
    torque constants are 10 % off K_N0."""
    pytest.importorskip("cvxpy")
    from rledctl.studies.identify_consistent import pseudo_inertia

    robot = load_robot("two_link")
    reg = derive_regressor(robot)
    (tmp_path / "motors.yaml").write_text(yaml.safe_dump(MOTORS))
    actuators = load_actuators(tmp_path / "motors.yaml", robot)
    KN = np.asarray(actuators.KN0, float) * [1.1, 0.9]
    log = _open_loop_log(robot, reg, KN)
    ident = identify(log, robot, actuators, regressor=reg, mechanics_only=True, consistent=True)
    c = ident.consistent
    assert c["status"] == "optimal" and ident.mechanics_only
    theta = np.array(c["theta"])
    for j in range(robot.n):
        assert np.linalg.eigvalsh(pseudo_inertia(theta[10 * j : 10 * j + 10])).min() > -1e-8
    gain = reg.expand_rows(c["torque_constant_ratio"])
    KN0 = reg.expand_rows(actuators.KN0)
    np.testing.assert_allclose(ident.alpha_ak, reg.combination @ theta * gain / KN0, rtol=1e-12)
    J = dataclasses.replace(actuators, J=np.full(2, 0.5))
    truth = reg.alpha_a(_scaled(robot.model, 1.2), J) / reg.expand_rows(KN)
    big = np.abs(truth) > 0.05 * np.abs(truth).max()
    assert np.max(np.abs(ident.alpha_ak[big] / truth[big] - 1)) < 0.02
