"""The model quantities a law may use, as :class:`~rledctl.ops.ModelFunction` on both backends.

A law calls them through the operations facade, ``ops.call(fn, *args)``: the python
backend evaluates the NumPy form (Pinocchio, or the regressor's compiled evaluators), the
compiled backend and the C export trace the CasADi form into the generated code. What a
law gets from its :class:`~rledctl.control.registry.LawContext` (``ctx.gravity``,
``ctx.rnea``, ...) is the **nominal** model the controller is designed on: the nominal
URDF's inertias and the actuators' nominal rotor inertias J0 as armature, never the plant's
truth (payloads, scaled inertias, off-nominal motors):

=====================  =======================================================================
``rnea(q, q̇, q̈)``      τ = (D(q) + J0) q̈ + B(q, q̇) q̇ + G(q) [N·m], the inverse dynamics (eq. (1))
``gravity(q)``          G(q) [N·m] (``pin.computeGeneralizedGravity``)
``inertia(q)``          M(q) = D(q) + diag(J0) [kg·m²], symmetric (n, n) (``pin.crba``)
``phi_a(q, q̇d, q̈d)``   Φa of eq. (4), (n, Σm_i): Φa α_a = rnea(q, q̇d, q̈d)
``phi_a_dot(q, q̇,``    dΦa/dt, (n, Σm_i), needed by designs that measure q̇ ([16])
``q̇d, q̈d, qd⁽³⁾)``
=====================  =======================================================================

q is one coordinate per joint (a continuous joint is its angle); vectors are (n,).
The CasADi forms are the symbolic RNEA of :mod:`rledctl.symbolic.rnea` with the model's
inertias as constants (M(q) as ∂τ/∂q̈, G(q) as τ(q, 0, 0)); the NumPy forms are Pinocchio's
algorithms on a copy of the model with ``armature = J0`` — two independent computations,
held to round-off against each other by the tests.

Every function of one nominal model is built once (``nominal_model_functions`` is cached
per regressor and J0), so the laws of a sweep's points share them and their hashes.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from rledctl.cache import LRUCache, WeakMemo, weak_memo_table
from rledctl.ops import ModelFunction

__all__ = [
    "ModelFunctions",
    "gravity_function",
    "inertia_function",
    "nominal_model_functions",
    "regressor_functions",
    "rnea_function",
]


def rnea_function(robot, model: pin.Model) -> ModelFunction:
    """τ = RNEA(q, q̇, q̈) [N·m] of ``model`` (its armature included) on both backends.

    Args:
        robot: the :class:`~rledctl.model.robot.RobotModel` (``to_pin_q`` maps q for Pinocchio).
        model: the ``pin.Model`` whose inertias and ``armature`` are used (not copied: copy it
            first if it changes later).
    """
    return _dynamics_functions(robot, model)["rnea"]


def gravity_function(robot, model: pin.Model) -> ModelFunction:
    """G(q) = RNEA(q, 0, 0) [N·m] of ``model`` on both backends
    (``pin.computeGeneralizedGravity``)."""
    return _dynamics_functions(robot, model)["gravity"]


def inertia_function(robot, model: pin.Model) -> ModelFunction:
    """M(q) = D(q) + diag(armature) [kg·m²], the symmetric (n, n) joint-space inertia of
    ``model`` on both backends (``pin.crba``, its upper triangle mirrored; symbolically
    ∂τ/∂q̈ of the RNEA, which is exact: τ is linear in q̈; its upper triangle mirrored too)."""
    return _dynamics_functions(robot, model)["inertia"]


def _dynamics_functions(robot, model: pin.Model) -> dict[str, ModelFunction]:
    """RNEA, G and M of ``model``, their CasADi forms built from one symbolic pass on first use."""
    data = model.createData()
    n = robot.n
    passes: list = []

    def symbolic_pass():
        if not passes:
            passes.append(_symbolic_rnea(robot, model))
        return passes[0]

    def rnea_numeric(q, v, a):
        return pin.rnea(model, data, robot.to_pin_q(q), np.asarray(v, float), np.asarray(a, float))

    def rnea_symbolic() -> ca.Function:
        q, v, a, tau = symbolic_pass()
        return ca.Function("rledctl_rnea", [q, v, a], [tau], ["q", "v", "a"], ["tau"])

    def gravity_numeric(q):
        return pin.computeGeneralizedGravity(model, data, robot.to_pin_q(q))

    def gravity_symbolic() -> ca.Function:
        q, v, a, tau = symbolic_pass()
        zero = ca.DM.zeros(n)
        G = ca.substitute(tau, ca.vertcat(v, a), ca.vertcat(zero, zero))
        return ca.Function("rledctl_gravity", [q], [G], ["q"], ["G"])

    def inertia_numeric(q):
        M = np.array(pin.crba(model, data, robot.to_pin_q(q)), dtype=float)
        return np.triu(M) + np.triu(M, 1).T

    def inertia_symbolic() -> ca.Function:
        q, v, a, tau = symbolic_pass()
        J = ca.substitute(ca.jacobian(tau, a), v, ca.DM.zeros(n))  # free of q̇ already
        M = ca.SX.zeros(n, n)
        for i in range(n):  # the upper triangle mirrored (as pin.crba): exactly symmetric
            for j in range(i, n):
                M[i, j] = M[j, i] = J[i, j]
        return ca.Function("rledctl_inertia", [q], [ca.densify(M)], ["q"], ["M"])

    return {
        "rnea": ModelFunction("rnea", rnea_numeric, rnea_symbolic),
        "gravity": ModelFunction("gravity", gravity_numeric, gravity_symbolic),
        "inertia": ModelFunction("inertia", inertia_numeric, inertia_symbolic),
    }


def _symbolic_rnea(robot, model: pin.Model) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """(q, v, a, τ(q, v, a)) in SX with ``model``'s inertias and armature as constants."""
    from rledctl.symbolic.dynamics import snapped_model
    from rledctl.symbolic.regressor import full_parameters
    from rledctl.symbolic.rnea import build_symbolic_rnea

    sym = build_symbolic_rnea(snapped_model(model))
    theta = full_parameters(model, np.asarray(model.armature, float))
    rnea = ca.Function("rledctl_rnea_theta", [sym.q, sym.v, sym.a, sym.theta], [sym.tau])
    q, v, a = (ca.SX.sym(k, robot.n) for k in ("q", "v", "a"))
    return q, v, a, rnea(q, v, a, ca.DM(theta))


_REGRESSOR_FUNCTIONS: WeakMemo = weak_memo_table("control.model_functions.regressor")


def regressor_functions(regressor) -> dict[str, ModelFunction]:
    """Φa(q, q̇d, q̈d) of eq. (4) and Φ̇a(q, q̇, q̇d, q̈d, qd⁽³⁾) as :class:`ModelFunction`
    (one pair per regressor, so every law of one arm shares them, and their hashes)."""
    return _REGRESSOR_FUNCTIONS.get_or_compute(
        regressor,
        lambda: {
            "phi_a": ModelFunction("phi_a", regressor.phi_a, regressor.functions["phi_a"]),
            "phi_a_dot": ModelFunction(
                "phi_a_dot", regressor.phi_a_dot, regressor.functions["phi_a_dot"]
            ),
        },
    )


@dataclass(frozen=True, eq=False)
class ModelFunctions:
    """The nominal model's functions of one arm (module docstring's table).

    Attributes:
        rnea: τ(q, q̇, q̈) [N·m]; gravity: G(q) [N·m]; inertia: M(q) (n, n) [kg·m²];
        phi_a: Φa(q, q̇d, q̈d) (n, Σm_i); phi_a_dot: Φ̇a(q, q̇, q̇d, q̈d, qd⁽³⁾) (n, Σm_i).
    """

    rnea: ModelFunction
    gravity: ModelFunction
    inertia: ModelFunction
    phi_a: ModelFunction
    phi_a_dot: ModelFunction

    def as_dict(self) -> dict[str, ModelFunction]:
        """name → function, e.g. for a law's ``functions`` attribute."""
        return {k: getattr(self, k) for k in ("rnea", "gravity", "inertia", "phi_a", "phi_a_dot")}


_NOMINAL: WeakMemo = weak_memo_table("control.model_functions.nominal")


def nominal_model_functions(robot, regressor, actuators) -> ModelFunctions:
    """The functions of the nominal model: ``robot``'s inertias with armature = the
    actuators' nominal J0 (cached per regressor and J0; at most 8 J0 per regressor).

    Args:
        robot: the nominal :class:`~rledctl.model.robot.RobotModel`.
        regressor: its :class:`~rledctl.symbolic.regressor.AugmentedRegressor`.
        actuators: an :class:`~rledctl.model.actuators.ActuatorSet` (only J0 is used).
    """
    J0 = np.asarray(actuators.J0, float)
    key = (id(robot), J0.tobytes())
    per_regressor = _NOMINAL.get_or_compute(regressor, lambda: LRUCache(8))
    hit = per_regressor.get(key)
    if hit is not None and hit[0] is robot:
        return hit[1]
    model = robot.model.copy()
    model.armature = J0.copy()
    funcs = ModelFunctions(**_dynamics_functions(robot, model), **regressor_functions(regressor))
    per_regressor.put(key, (robot, funcs))
    return funcs
