"""The symbolic pass against Pinocchio: Y, Φa·α_a = rnea (eq. 4), block structure, minimality,
the Christoffel properties the proof uses, and Φ̇a against finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import IDENTITY_ROBOTS, regressor_by_name, relative_error, robot_by_name

from rledctl.symbolic.regressor import full_parameters

N_SAMPLES = 200
TOL = 1e-10


class _Act:
    """The two actuator fields the regressor reads (rotor inertia J, torque constant K_N)."""

    def __init__(self, J, KN):
        self.J, self.KN = np.asarray(J, float), np.asarray(KN, float)


def _samples(robot, rng, N=N_SAMPLES):
    q = robot.random_configuration(rng, N)
    return q, rng.normal(size=(N, robot.n)), rng.normal(size=(N, robot.n))


@pytest.mark.parametrize("name", IDENTITY_ROBOTS)
def test_Y_equals_pinocchio_regressor_and_Y_pi_equals_rnea(name, rng):
    robot, reg = robot_by_name(name), regressor_by_name(name)
    model, data = robot.model, robot.model.createData()
    q, v, a = _samples(robot, rng)
    Y = reg.Y(q, v, a)
    assert Y.shape == (N_SAMPLES, robot.n, 11 * robot.n)
    theta = full_parameters(model, np.zeros(robot.n))
    worst_Y = worst_tau = 0.0
    for k in range(N_SAMPLES):
        qp = robot.to_pin_q(q[k])
        Y_pin = pin.computeJointTorqueRegressor(model, data, qp, v[k], a[k])
        worst_Y = max(worst_Y, relative_error(Y[k][:, : 10 * robot.n], Y_pin[:, : 10 * robot.n]))
        tau = pin.rnea(model, data, qp, v[k], a[k])
        worst_tau = max(worst_tau, relative_error(Y[k] @ theta, tau))
    assert worst_Y < TOL, f"{name}: Y vs computeJointTorqueRegressor rel. error {worst_Y:.3e}"
    assert worst_tau < TOL, f"{name}: Y·π vs rnea rel. error {worst_tau:.3e}"


@pytest.mark.parametrize("name", IDENTITY_ROBOTS)
def test_phi_a_times_alpha_a_equals_rnea_with_armature(name, rng):
    robot, reg = robot_by_name(name), regressor_by_name(name)
    J = rng.uniform(0.01, 0.5, robot.n)
    model = robot.model.copy()
    model.armature = J
    data = model.createData()
    alpha_a = reg.alpha_a(robot, _Act(J, np.ones(robot.n)))
    q, qd_dot, qd_ddot = _samples(robot, rng)
    phi = reg.phi_a(q, qd_dot, qd_ddot)
    worst = max(
        relative_error(
            phi[k] @ alpha_a, pin.rnea(model, data, robot.to_pin_q(q[k]), qd_dot[k], qd_ddot[k])
        )
        for k in range(N_SAMPLES)
    )
    assert worst < TOL, f"{name}: Φa·α_a vs rnea(armature=J) rel. error {worst:.3e}"


@pytest.mark.parametrize("name", IDENTITY_ROBOTS)
def test_alpha_ak_is_alpha_a_divided_by_KN_per_row_block(name, rng):
    robot, reg = robot_by_name(name), regressor_by_name(name)
    act = _Act(rng.uniform(0.01, 0.5, robot.n), rng.uniform(0.5, 2.0, robot.n))
    alpha_a, alpha_ak = reg.alpha_a(robot, act), reg.alpha_ak(robot, act)
    for i, sl in enumerate(reg.row_slices):
        np.testing.assert_allclose(alpha_ak[sl] * act.KN[i], alpha_a[sl], rtol=1e-14, atol=0)
    q, v, a = _samples(robot, rng, 20)
    # eq. (5): K_N⁻¹ Φa α_a = Φa α_ak
    lhs = reg.phi_a(q, v, a) @ alpha_a / act.KN
    np.testing.assert_allclose(reg.phi_a(q, v, a) @ alpha_ak, lhs, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", IDENTITY_ROBOTS)
def test_phi_a_row_uses_only_its_own_block(name, rng):
    robot, reg = robot_by_name(name), regressor_by_name(name)
    phi = reg.phi_a(*_samples(robot, rng))
    assert phi.shape[2] == reg.m_total == sum(reg.row_sizes) == len(reg.parameter_names)
    for i, sl in enumerate(reg.row_slices):
        outside = np.delete(phi[:, i, :], np.r_[sl], axis=1)
        assert np.all(outside == 0.0), f"{name}: row {i} has entries outside its block"
        assert sl.stop - sl.start == reg.row_sizes[i]


@pytest.mark.parametrize("name", IDENTITY_ROBOTS)
def test_phi_a_has_full_column_rank_and_each_row_block_is_minimal(name, rng):
    robot, reg = robot_by_name(name), regressor_by_name(name)
    samples = _samples(robot, rng, 400)
    phi = reg.phi_a(*samples)
    stacked = phi.reshape(-1, reg.m_total)
    # column-normalised so that the rank test does not depend on parameter units
    normed = stacked / np.linalg.norm(stacked, axis=0)
    s = np.linalg.svd(normed, compute_uv=False)
    assert s[-1] / s[0] > 1e-8, (
        f"{name}: stacked Φa is rank deficient (σmin/σmax {s[-1] / s[0]:.2e})"
    )
    for i, sl in enumerate(reg.row_slices):
        block = phi[:, i, sl] / np.linalg.norm(phi[:, i, sl], axis=0)
        rank = np.linalg.matrix_rank(block, tol=1e-8 * np.linalg.norm(block, 2))
        assert rank == reg.row_sizes[i], (
            f"{name}: row {i} block rank {rank} < m_i {reg.row_sizes[i]}"
        )
    # and no smaller block reproduces row i: every column of Y_i lies in the span of Φa,i
    Y = reg.Y(*samples)
    for i, sl in enumerate(reg.row_slices):
        B = phi[:, i, sl]
        coef, *_ = np.linalg.lstsq(B, Y[:, i, :], rcond=None)
        assert relative_error(B @ coef, Y[:, i, :]) < 1e-9


@pytest.mark.parametrize("name", ["two_link", "double_pendulum", "ur5", "kinova", "skew_prismatic"])
def test_christoffel_B_is_symmetric_in_its_velocity_arguments_and_Mdot_minus_2B_is_skew(name, rng):
    robot, reg = robot_by_name(name), regressor_by_name(name)
    model, data = robot.model, robot.model.createData()
    for _ in range(20):
        q = robot.random_configuration(rng)
        v, w = rng.normal(size=robot.n), rng.normal(size=robot.n)
        M, Bv, G = reg.christoffel(q, v)
        _, Bw, _ = reg.christoffel(q, w)
        qp = robot.to_pin_q(q)
        # B(q, q̇)q̇ is Pinocchio's Coriolis/centripetal torque, M its mass matrix, G gravity
        assert relative_error(Bv @ v + G.ravel(), pin.nonLinearEffects(model, data, qp, v)) < TOL
        assert relative_error(M, pin.crba(model, data, qp)) < TOL
        # B(q, q̇)q̇d = B(q, q̇d)q̇ (used for B_d in the proof of the theorem)
        assert relative_error(Bv @ w, Bw @ v) < TOL
        # Ṁ − 2B skew: Ṁ along v by a central difference of the mass matrix
        h = 1e-6
        Mp = reg.christoffel(q + h * v, v)[0]
        Mm = reg.christoffel(q - h * v, v)[0]
        S = (Mp - Mm) / (2 * h) - 2 * Bv
        assert np.max(np.abs(S + S.T)) < 1e-6 * max(1.0, np.max(np.abs(M)))


@pytest.mark.parametrize("name", ["two_link", "ur5", "panda", "kinova"])
def test_phi_a_dot_matches_central_difference_along_a_smooth_trajectory(name):
    robot, reg = robot_by_name(name), regressor_by_name(name)
    n = robot.n
    k = np.arange(1, n + 1)
    w = 1.3 * k

    def q_of(t):  # the robot's motion (not the desired one): its own q(t), q̇(t)
        return robot.q_reference + 0.3 * np.sin(0.7 * k * t), 0.3 * 0.7 * k * np.cos(0.7 * k * t)

    def qd(t):  # desired trajectory and its derivatives up to third order
        return (
            0.5 * np.sin(w * t),
            0.5 * w * np.cos(w * t),
            -0.5 * w**2 * np.sin(w * t),
            -0.5 * w**3 * np.cos(w * t),
        )

    h = 1e-5
    worst = 0.0
    for t in np.linspace(0.0, 2.0, 15):
        q, q_dot = q_of(t)
        _, v, a, j = qd(t)
        dphi = reg.phi_a_dot(q, q_dot, v, a, j)
        fd = (
            reg.phi_a(q_of(t + h)[0], *qd(t + h)[1:3]) - reg.phi_a(q_of(t - h)[0], *qd(t - h)[1:3])
        ) / (2 * h)
        worst = max(worst, relative_error(dphi, fd))
    assert worst < 1e-7, f"{name}: Φ̇a vs central difference rel. error {worst:.3e}"


def test_batched_and_single_evaluations_agree_and_vm_equals_compiled(rng):
    from rledctl.symbolic.regressor import derive_regressor

    robot = robot_by_name("ur5")
    reg = regressor_by_name("ur5")
    vm = derive_regressor(robot, compiled=False)
    q, v, a = _samples(robot, rng, 7)
    batch = reg.phi_a(q, v, a)
    for k in range(7):
        np.testing.assert_array_equal(reg.phi_a(q[k], v[k], a[k]), batch[k])
    # one sample (the python backend's path): the batch's layout, so a product with it rounds
    # as the batch's does; a wrong size is named
    single, alpha = reg.phi_a(q[0], v[0], a[0]), rng.standard_normal(batch.shape[-1])
    assert single.flags.f_contiguous == batch[0].flags.f_contiguous
    np.testing.assert_array_equal(single @ alpha, batch[0] @ alpha)
    with pytest.raises(ValueError, match=r"input of shape \(5,\), expected \(6,\)"):
        reg.evaluator("phi_a").one(q[0][:5], v[0], a[0])
    np.testing.assert_allclose(vm.phi_a(q, v, a), batch, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(vm.phi_a(q[0], v[0], a[0]), batch[0], rtol=1e-13, atol=1e-13)
    assert vm.row_sizes == reg.row_sizes


def test_two_link_base_parameters_are_the_textbook_ones():
    reg = regressor_by_name("two_link")
    # τ2 depends on link 2's (Iyy, m·c_x, m·c_z) and J2; τ1 on those plus link 1's and m2
    assert reg.row_sizes == (6, 4)
    assert reg.parameter_names[-1] == "tau2: J[joint2]"
    assert any("m[link2]" in name for name in reg.parameter_names[:6])


@pytest.mark.parametrize("name", ["two_link", "panda", "kinova"])
def test_block_storage_holds_all_of_phi_a_and_its_products(name, rng):
    robot, reg = robot_by_name(name), regressor_by_name(name)
    q, v, a = _samples(robot, rng, 50)
    dense = reg.phi_a(q, v, a)
    blocks = reg.phi_a_blocks(q, v, a)
    assert blocks.shape == (50, reg.m_total)
    np.testing.assert_array_equal(reg.blocks_to_dense(blocks), dense)
    alpha, z = rng.normal(size=reg.m_total), rng.normal(size=(50, robot.n))
    np.testing.assert_allclose(
        reg.times_alpha(blocks, alpha), dense @ alpha, rtol=1e-12, atol=1e-12
    )
    np.testing.assert_allclose(
        reg.transpose_times(blocks, z), np.einsum("kij,ki->kj", dense, z), rtol=1e-12, atol=1e-12
    )
    single = reg.phi_a_blocks(q[0], v[0], a[0])
    np.testing.assert_array_equal(single, blocks[0])
