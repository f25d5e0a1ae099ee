"""The nominal model's quantities on a law's context (RNEA, G(q), M(q), Φa, α_a / α_ak, the
nominal actuator constants): evaluated with NumPy and traced with CasADi, each held against
Pinocchio's own algorithm on the nominal model with armature = J0 (the oracle), to round-off.

Arms: ur5 (6 revolute joints) and the skewed 4-dof arm of tests/data (revolute, prismatic,
continuous and revolute joints about skewed axes): gravity, couplings and the continuous
joint's (cos, sin) coordinates all enter.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from conftest import regressor_by_name, relative_error, robot_by_name

from rledctl.control import CASADI, NUMPY, LawContext
from rledctl.model.actuators import ActuatorSet


def _context(name: str) -> LawContext:
    """A context whose nominal J0 and KN0 differ from the true J and KN per joint."""
    robot = robot_by_name(name)
    joints = {}
    for i, j in enumerate(robot.joint_names):
        joints[j] = {
            "L": 1e-3 * (1 + 0.1 * i),
            "R": 0.8 + 0.05 * i,
            "KN": 3.0 + 0.7 * i,
            "J": 0.11 + 0.03 * i,
            "nominal": {"J": 0.37 - 0.04 * i, "KN": 2.5 + 0.9 * i, "R": 0.9 + 0.01 * i},
        }
    act = ActuatorSet.from_dict({"joints": joints}, robot)
    return LawContext(robot, regressor_by_name(name), act, None, 1e-4)


def _oracle(ctx: LawContext):
    """Pinocchio on a copy of the nominal model with armature = J0 (built here, not by rledctl)."""
    model = ctx.robot.model.copy()
    model.armature = np.array([0.37 - 0.04 * i for i in range(ctx.robot.n)])
    return model, model.createData()


def _states(ctx: LawContext, k: int = 5):
    rng = np.random.default_rng(1234)
    n = ctx.robot.n
    qs = ctx.robot.random_configuration(rng, k)
    return [(qs[i], rng.normal(size=n) * 1.3, rng.normal(size=n) * 2.1) for i in range(k)]


def _traced(fn, *values):
    """ops.call(CASADI, fn, symbols) turned into a Function and evaluated at ``values``."""
    syms = [ca.SX.sym(f"x{i}", np.size(v)) for i, v in enumerate(values)]
    out = CASADI.call(fn, *syms)
    return np.array(ca.Function("traced", syms, [out])(*values), dtype=float).squeeze()


@pytest.mark.parametrize("name", ["ur5", "skew_prismatic"])
def test_gravity_rnea_and_inertia_match_pinocchio_numerically_and_traced(name):
    ctx = _context(name)
    model, data = _oracle(ctx)
    for q, v, a in _states(ctx):
        qp = ctx.robot.to_pin_q(q)
        G = pin.computeGeneralizedGravity(model, data, qp)
        tau = pin.rnea(model, data, qp, v, a)
        M = np.array(pin.crba(model, data, qp))
        M = np.triu(M) + np.triu(M, 1).T
        assert np.max(np.abs(G)) > 1.0 and np.max(np.abs(M - np.diag(np.diag(M)))) > 1e-2
        for ops_name, call in (
            ("numpy", lambda fn, *x: NUMPY.call(fn, *x)),
            ("casadi", _traced),
        ):
            got = {
                "gravity": call(ctx.gravity, q),
                "rnea": call(ctx.rnea, q, v, a),
                "inertia": call(ctx.inertia, q),
            }
            for what, want in (("gravity", G), ("rnea", tau), ("inertia", M)):
                err = relative_error(got[what].reshape(np.shape(want)), want)
                assert err < 1e-12, f"{name} {what} ({ops_name}): relative error {err:.2e}"
        # M is symmetric and carries J0 on its diagonal (D(q) alone does not)
        M_sym = _traced(ctx.inertia, q)
        assert np.array_equal(M_sym, M_sym.T)
        bare = ctx.robot.model.copy()
        D = np.array(pin.crba(bare, bare.createData(), qp))
        assert relative_error(np.diag(M_sym) - np.diag(D), model.armature) < 1e-12


@pytest.mark.parametrize("name", ["ur5", "skew_prismatic"])
def test_phi_a_times_the_contexts_alpha_is_the_nominal_rnea(name):
    ctx = _context(name)
    model, data = _oracle(ctx)
    KN0 = np.array([2.5 + 0.9 * i for i in range(ctx.robot.n)])
    assert np.allclose(ctx.nominal.KN, KN0) and np.allclose(ctx.nominal.J, model.armature)
    assert np.allclose(ctx.nominal.R, [0.9 + 0.01 * i for i in range(ctx.robot.n)])
    for q, v, a in _states(ctx, 3):
        tau = pin.rnea(model, data, ctx.robot.to_pin_q(q), v, a)
        G = pin.computeGeneralizedGravity(model, data, ctx.robot.to_pin_q(q))
        for call in (NUMPY.call, _traced):
            phi = np.asarray(call(ctx.phi_a, q, v, a))
            assert relative_error(phi @ ctx.alpha_a, tau) < 1e-11
            assert relative_error(phi @ ctx.alpha_ak, tau / KN0) < 1e-11
            phi0 = np.asarray(call(ctx.phi_a, q, 0 * v, 0 * a))
            assert relative_error(phi0 @ ctx.alpha_a, G) < 1e-11
        phi_dot = NUMPY.call(ctx.phi_a_dot, q, v, v, a, a)
        assert phi_dot.shape == phi.shape


def test_model_functions_are_shared_by_contexts_of_one_nominal_model():
    a, b = _context("ur5"), _context("ur5")
    assert a.gravity is b.gravity and a.model_functions() == b.model_functions()
    assert set(a.model_functions()) == {"rnea", "gravity", "inertia", "phi_a", "phi_a_dot"}
