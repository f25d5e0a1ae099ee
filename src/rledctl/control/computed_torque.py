"""Perfect-model computed torque with a high-gain current loop, as a law (full knowledge)::

    τ_d = rnea_true(q, q̇, q̈d − Kd q̃̇ − Kp q̃) + τ_f(q̇)    (true inertias, armature = true J;
                                                 τ_f the friction model it is given)
    I_d = K_N⁻¹ τ_d                              (true K_N)
    u = R I_d + Ke q̇ + L ω_c (I_d − I)            (true L, R, Ke)

so that L İ = (R + Lω_c)(I_d − I): a first-order current loop of bandwidth ω_c + R/L. It
measures q̇ (declared) and knows the true plant: the best case the redesign is compared with.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rledctl.control.law import Law
from rledctl.control.model_functions import rnea_function
from rledctl.errors import ConfigError
from rledctl.formats import per_joint
from rledctl.model.friction import MIN_SMOOTHING, JointFriction, friction_torque
from rledctl.ops import Ops

__all__ = ["ComputedTorque"]


class ComputedTorque(Law):
    """Perfect-model computed torque (module docstring).

    Args:
        robot_true: the plant's :class:`~rledctl.model.robot.RobotModel` (its ``model`` is copied).
        actuators: the plant's :class:`~rledctl.model.actuators.ActuatorSet` (true values used).
        trajectory: the desired q_d(t), for ``reset``/``step``.
        Ts: sample period [s].
        Kp, Kd: scalar or (n,) gains [1/s², 1/s]; default ω², 2ω with ω = 20 rad/s.
        current_bandwidth: ω_c [rad/s]; default 0.2/Ts.
        saturate_voltage: clip u to ± the actuators' ``voltage_limit``.
        friction: a :class:`~rledctl.model.friction.JointFriction` compensated with the
            measured q̇ (the plant's when the law is built with it), or None.
        friction_smoothing: ε_f [rad/s] of its Coulomb term (a number or (n,)).
    """

    name = "computed_torque"
    inputs = ("q", "I", "q_dot")

    def __init__(
        self,
        robot_true,
        actuators,
        trajectory,
        Ts: float,
        Kp: ArrayLike | None = None,
        Kd: ArrayLike | None = None,
        current_bandwidth: float | None = None,
        saturate_voltage: bool = False,
        friction: JointFriction | None = None,
        friction_smoothing=MIN_SMOOTHING,
    ):
        super().__init__(robot_true.n, Ts)
        n = self.n
        for what, obj in (("actuators", actuators), ("trajectory", trajectory)):
            if obj is not None and obj.n != n:
                raise ConfigError(f"{self.name}: {what} has {obj.n} joints, the robot has {n}")
        omega = 20.0
        self.Kp = _gain("Kp", omega**2 if Kp is None else Kp, n)
        self.Kd = _gain("Kd", 2.0 * omega if Kd is None else Kd, n)
        wc = 0.2 / self.Ts if current_bandwidth is None else current_bandwidth
        self.current_bandwidth = float(_gain("current_bandwidth", wc, 1)[0])
        self.robot, self.actuators, self.trajectory = robot_true, actuators, trajectory
        self.model = robot_true.model.copy()
        self.model.armature = np.array(actuators.J, dtype=float)
        self.saturate_voltage = bool(saturate_voltage)
        self.friction = friction if friction is not None and friction.any() else None
        self.friction_smoothing = friction_smoothing
        self.functions = {"rnea": rnea_function(robot_true, self.model)}

    def initial_state(self) -> dict[str, np.ndarray]:
        """No state: the law is static."""
        return {}

    def parameters(self) -> dict[str, np.ndarray]:
        """The gains and the true motor values.

        Kp: position gain per joint [1/s^2]
        Kd: velocity gain per joint [1/s]
        KN: torque constant per joint [N m/A]
        R: armature resistance per joint [Ohm]
        Ke: back-EMF constant per joint [V s/rad]
        L_wc: L * omega_c per joint: the current loop's gain [Ohm]
        u_max: voltage limit per joint, |u| <= u_max [V]
        """
        a = self.actuators
        out = {
            "Kp": self.Kp,
            "Kd": self.Kd,
            "KN": np.asarray(a.KN, float),
            "R": np.asarray(a.R, float),
            "Ke": np.asarray(a.Ke, float),
            "L_wc": np.asarray(a.L, float) * self.current_bandwidth,
        }
        if self.saturate_voltage:
            out["u_max"] = np.broadcast_to(np.asarray(a.voltage_limit, float), (self.n,)).copy()
        if self.friction is not None:
            fp = self.friction.plant_parameters(self.friction_smoothing)
            out.update({f"friction_{k}": v for k, v in fp.items()})
        return out

    def update(self, ops: Ops, x, y: Mapping[str, Any], r, p, first):
        """τ_d, I_d and u at one sample from q, I and the measured q̇."""
        q, q_dot, I = y["q"], y["q_dot"], y["I"]
        q_tilde = q - r["q_d"]
        q_tilde_dot = q_dot - r["qd_dot"]
        a = r["qd_ddot"] - p["Kd"] * q_tilde_dot - p["Kp"] * q_tilde
        tau_d = ops.call(self.functions["rnea"], q, q_dot, a)
        if self.friction is not None:  # the friction model, on the measured q̇
            fp = {k[len("friction_") :]: v for k, v in p.items() if k.startswith("friction_")}
            tau_d = tau_d + friction_torque(ops, q_dot, fp)
        I_d = tau_d / p["KN"]
        u = p["R"] * I_d + p["Ke"] * q_dot + p["L_wc"] * (I_d - I)
        if "u_max" in p:
            u = ops.clip(u, -p["u_max"], p["u_max"])
        signals = {"I_d": I_d, "q_tilde": q_tilde, "q_tilde_dot": q_tilde_dot, "tau_d": tau_d}
        return u, signals, {}


def _gain(name: str, value: ArrayLike, n: int) -> np.ndarray:
    return per_joint(value, n, f"computed_torque.{name}", "positive")
