"""Checks of a derived regressor against Pinocchio: the identities Y, Y·π and Φa·α_a.

:func:`check_regressor` is what ``rledctl regressor --check`` runs and prints.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from rledctl.symbolic.regressor import AugmentedRegressor

__all__ = ["CHECK_TOL", "check_regressor", "relative_error"]

#: Relative (and, outside the row blocks, absolute) tolerance of :func:`check_regressor`.
CHECK_TOL = 1e-10


def check_regressor(reg: AugmentedRegressor, samples: int = 200, seed: int = 0) -> dict:
    """Largest relative errors of a regressor against Pinocchio over random (q, v, a).

    ``Y_vs_regressor``: Y (first 10n columns) vs ``pin.computeJointTorqueRegressor``;
    ``Y_pi_vs_rnea``: Y·[π; 0] vs ``pin.rnea``; ``phi_alpha_vs_rnea``: Φa·α_a vs
    ``pin.rnea`` with ``model.armature = J``, J ~ U[0.01, 0.5] per joint;
    ``phi_outside_blocks``: largest |Φa| entry outside its row block (absolute).
    A relative error of a sample is max|x − ref| / max|ref|.
    """
    import pinocchio as pin

    from rledctl.symbolic.regressor import full_parameters

    robot = reg.robot
    n = robot.n
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng, samples)
    v, a = rng.normal(size=(samples, n)), rng.normal(size=(samples, n))
    J = rng.uniform(0.01, 0.5, n)
    model = robot.model
    data = model.createData()
    model_J = model.copy()
    model_J.armature = J
    data_J = model_J.createData()
    pi = full_parameters(model, np.zeros(n))
    alpha_a = reg.alpha_a(robot, _Actuators(J=J, KN=np.ones(n)))
    Y, phi = reg.Y(q, v, a), reg.phi_a(q, v, a)
    q_pin = robot.to_pin_q(q)
    worst = dict.fromkeys(("Y_vs_regressor", "Y_pi_vs_rnea", "phi_alpha_vs_rnea"), 0.0)
    for k in range(samples):
        Y_pin = pin.computeJointTorqueRegressor(model, data, q_pin[k], v[k], a[k])
        tau = pin.rnea(model, data, q_pin[k], v[k], a[k])
        tau_J = pin.rnea(model_J, data_J, q_pin[k], v[k], a[k])
        for key, x, ref in (
            ("Y_vs_regressor", Y[k][:, : 10 * n], Y_pin[:, : 10 * n]),
            ("Y_pi_vs_rnea", Y[k] @ pi, tau),
            ("phi_alpha_vs_rnea", phi[k] @ alpha_a, tau_J),
        ):
            worst[key] = max(worst[key], relative_error(x, ref))
    mask = np.ones((n, reg.m_total), dtype=bool)
    for i, sl in enumerate(reg.row_slices):
        mask[i, sl] = False
    worst["phi_outside_blocks"] = float(np.max(np.abs(phi[:, mask]), initial=0.0))
    return {
        "samples": samples,
        "seed": seed,
        "tolerance": CHECK_TOL,
        "errors": worst,
        "ok": all(e <= CHECK_TOL for e in worst.values()),  # NaN fails
    }


def relative_error(x: np.ndarray, ref: np.ndarray) -> float:
    """max |x − ref| / max |ref|."""
    scale = max(float(np.max(np.abs(ref))), 1e-300)
    return float(np.max(np.abs(np.asarray(x) - np.asarray(ref))) / scale)


@dataclass(frozen=True)
class _Actuators:
    """The two actuator fields ``alpha_a`` reads: rotor inertia J, torque constant K_N."""

    J: np.ndarray
    KN: np.ndarray
