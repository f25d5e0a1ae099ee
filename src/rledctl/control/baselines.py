"""Baselines the redesign is compared with: the design of [16], computed torque, fixed gains.

- :class:`Su1995`: the hybrid adaptive/robust controller of [16] that the paper improves
  on. Same I_d (6) and α̂ law (9)–(11), but the voltage law uses the exact İ_d, hence the
  joint velocity q̇ and the regressor's time derivative Φ̇a.
- :class:`ComputedTorque`: perfect-model computed torque with a high-gain current loop on
  the TRUE robot and motors (full knowledge, full state): the best case.
- :func:`hybrid_fixed`: the redesign with adaptation off (σ = 0, η = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from rledctl.control.base import ControllerBase, ControllerState
from rledctl.control.hybrid import (
    EmbeddedCurrentController,
    EmbeddedState,
    HybridAdaptiveRobust,
    HybridGains,
    with_adaptation_off,
)
from rledctl.control.projection import project
from rledctl.errors import ConfigError

__all__ = [
    "Su1995",
    "Su1995State",
    "ComputedTorque",
    "ComputedTorqueState",
    "hybrid_fixed",
]

_VELOCITY = ("measured", "difference")


@dataclass(eq=False)
class Su1995State(EmbeddedState):
    """State of :class:`Su1995` (beyond :class:`~rledctl.control.hybrid.EmbeddedState`).

    Attributes:
        q_prev: q at the last advanced sample (n,) [rad] (for the backward difference).
        q_dot: the velocity q̇_k used at this sample (n,) [rad/s].
        alpha_hat_dot: Proj(α̂, −σΦaᵀz) of eq. (9) (p,) [1/s · unit of α̂].
        I_d_dot: exact İ_d (n,) [A/s].
    """

    q_prev: np.ndarray
    q_dot: np.ndarray
    alpha_hat_dot: np.ndarray
    I_d_dot: np.ndarray


class Su1995(EmbeddedCurrentController):
    """The design of [16]: I_d of (6) with the α̂ law (9)–(11), and the voltage law

        u = L0 İ_d + R0 I_d + Ke0 q̇ − (δ̂1‖İ_d‖ + δ̂2‖I_d‖ + δ̂3‖q̇‖) sgn(Ĩ),
        dδ̂/dt = (η1‖İ_d‖, η2‖I_d‖, η3‖q̇‖)·‖Ĩ‖,

    with the exact İ_d = Φ̇a α̂ + Φa α̂̇ − γ²Γ(ẇ + κ q̃̇), ẇ = −2γw + γ²q̃̇, Φ̇a from
    ``regressor.phi_a_dot(q, q̇, q̇d, q̈d, qd⁽³⁾)`` and α̂̇ = Proj(α̂, −σΦaᵀz) (the
    continuous-time Proj of eq. (11): zero where the projection is active), with
    z = q̃̇ − w/γ + κq̃/γ (eq. (10)).

    Args (as :class:`~rledctl.control.hybrid.HybridAdaptiveRobust`, plus):
        velocity: ``"measured"`` uses the q̇ passed to ``step``; ``"difference"`` ignores it
            and uses the backward difference (q_k − q_{k−1})/Ts, as a real drive would
            (0 at the first sample).
    """

    name = "su1995"
    needs_velocity = True

    def __init__(
        self,
        regressor,
        actuators,
        gains: HybridGains,
        trajectory,
        Ts: float,
        nominal_robot=None,
        velocity: str = "measured",
    ):
        if velocity not in _VELOCITY:
            raise ConfigError(
                f"su1995: velocity must be one of {', '.join(_VELOCITY)}, got {velocity!r}"
            )
        super().__init__(regressor, actuators, gains, trajectory, Ts, nominal_robot)
        self.velocity = velocity
        self._two_gamma = 2.0 * gains.gamma
        self.state: Su1995State | None = None

    def reset(self, t0: float, q0: np.ndarray, I0: np.ndarray) -> None:
        """Sample 0 as the redesign's; q̇ = 0 until a velocity is given (or differenced)."""
        q0, I0 = self._vector(q0, "q0"), self._vector(I0, "I0")
        self.state = Su1995State(
            **self._initial_fields(t0, q0),
            q_prev=q0.copy(),
            q_dot=np.zeros(self.n),
            alpha_hat_dot=np.zeros(self.p),
            I_d_dot=np.zeros(self.n),
        )
        self._output(t0, q0, I0, np.zeros(self.n))

    def step(
        self,
        t: float,
        q_meas: np.ndarray,
        I_meas: np.ndarray,
        q_dot_meas: np.ndarray | None = None,
    ) -> np.ndarray:
        """Voltage u_k (n,) [V] from q_k [rad], I_k [A] and q̇_k [rad/s] (see ``velocity``)."""
        s = self._require_state()
        if self.velocity == "difference":
            if t - s.t > self._half_Ts:
                s.q_dot = (q_meas - s.q_prev) / self.Ts
                s.q_prev = np.array(q_meas, dtype=float)
            q_dot = s.q_dot
        elif q_dot_meas is None:
            raise ValueError("su1995 (velocity='measured'): step() needs q_dot_meas")
        else:
            q_dot = q_dot_meas
        return self._output(t, q_meas, I_meas, q_dot)

    def _output(self, t, q_meas, I_meas, q_dot) -> np.ndarray:
        s = self.state
        q_d, qd_dot, qd_ddot, qd_dddot = self.trajectory.evaluate(t)
        phi = self._embedded(s, t, q_meas, q_d, qd_dot, qd_ddot)  # (6)–(11)
        s.q_dot = np.array(q_dot, dtype=float)
        q_tilde_dot = s.q_dot - qd_dot
        w_dot = -self._two_gamma * s.w + self._gamma_sq * q_tilde_dot  # ẇ = −2γw + γ²q̃̇
        z = q_tilde_dot + (self._kappa * s.q_tilde - s.w) / self.gains.gamma  # (10)
        s.alpha_hat_dot = project(
            s.alpha_hat, -self._sigma * (z @ phi), self.theta_min, self.theta_max
        )  # (9)
        phi_dot = self.regressor.phi_a_dot(q_meas, s.q_dot, qd_dot, qd_ddot, qd_dddot)
        I_d_dot = s.I_d_dot = (
            phi_dot @ s.alpha_hat
            + phi @ s.alpha_hat_dot
            - self._g2_Gamma * (w_dot + self._kappa * q_tilde_dot)
        )
        I_d = s.I_d
        I_tilde = s.I_tilde = I_meas - I_d
        n_Id_dot = math.sqrt(I_d_dot @ I_d_dot)
        n_I_d = math.sqrt(I_d @ I_d)
        n_q_dot = math.sqrt(s.q_dot @ s.q_dot)
        d1, d2, d3 = s.delta_hat
        rho = d1 * n_Id_dot + d2 * n_I_d + d3 * n_q_dot
        u = self._L0 * I_d_dot + self._R0 * I_d + self._Ke0 * s.q_dot - rho * self._switch(I_tilde)
        s.u = self._saturate(u)
        n_I_tilde = math.sqrt(I_tilde @ I_tilde)
        s.delta_hat_step = self._eta_Ts * np.array(
            (n_Id_dot * n_I_tilde, n_I_d * n_I_tilde, n_q_dot * n_I_tilde)
        )
        return s.u


@dataclass(eq=False)
class ComputedTorqueState(ControllerState):
    """State of :class:`ComputedTorque`: q̃ (n,) [rad], q̃̇ (n,) [rad/s], τ_d (n,) [N·m]."""

    q_tilde: np.ndarray
    q_tilde_dot: np.ndarray
    tau_d: np.ndarray


class ComputedTorque(ControllerBase):
    """Perfect-model computed torque with a high-gain current loop (full knowledge, q̇ measured).

        τ_d = rnea_true(q, q̇, q̈d − Kd q̃̇ − Kp q̃)    (true inertias, armature = true J)
        I_d = K_N⁻¹ τ_d                              (true K_N)
        u = R I_d + Ke q̇ + L ω_c (I_d − I)            (true L, R, Ke)

    so that L İ = (R + Lω_c)(I_d − I): a first-order current loop of bandwidth ω_c + R/L.

    Args:
        robot_true: the plant's :class:`~rledctl.model.robot.RobotModel` (its ``model`` is copied).
        actuators: the plant's :class:`~rledctl.model.actuators.ActuatorSet` (true values used).
        trajectory: the desired q_d(t).
        Ts: sample period [s].
        Kp, Kd: scalar or (n,) gains [1/s², 1/s]; default ω², 2ω with ω = 20 rad/s.
        current_bandwidth: ω_c [rad/s]; default 0.2/Ts.
        saturate_voltage: clip u to ± the actuators' ``voltage_limit``.
    """

    name = "computed_torque"
    needs_velocity = True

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
    ):
        super().__init__(robot_true.n, Ts)
        n = self.n
        for what, obj in (("actuators", actuators), ("trajectory", trajectory)):
            if obj.n != n:
                raise ConfigError(f"{self.name}: {what} has {obj.n} joints, the robot has {n}")
        omega = 20.0
        self.Kp = _gain("Kp", omega**2 if Kp is None else Kp, n)
        self.Kd = _gain("Kd", 2.0 * omega if Kd is None else Kd, n)
        wc = 0.2 / self.Ts if current_bandwidth is None else current_bandwidth
        self.current_bandwidth = float(_gain("current_bandwidth", wc, 1)[0])
        self.robot, self.actuators, self.trajectory = robot_true, actuators, trajectory
        self.model = robot_true.model.copy()
        self.model.armature = np.array(actuators.J, dtype=float)
        self._data = self.model.createData()
        self._KN, self._R, self._Ke = (np.array(getattr(actuators, k)) for k in ("KN", "R", "Ke"))
        self._L_wc = np.array(actuators.L) * self.current_bandwidth
        self._u_max = np.array(actuators.voltage_limit, dtype=float)
        self.saturate_voltage = bool(saturate_voltage)
        self.state: ComputedTorqueState | None = None

    def reset(self, t0: float, q0: np.ndarray, I0: np.ndarray) -> None:
        """Create the state; the signals of sample 0 are computed with q̇ = 0."""
        q0, I0 = self._vector(q0, "q0"), self._vector(I0, "I0")
        z = np.zeros(self.n)
        self.state = ComputedTorqueState(
            t=float(t0),
            k=0,
            I_d=z.copy(),
            u=z.copy(),
            alpha_hat=np.zeros(0),
            delta_hat=np.zeros(0),
            q_tilde=z.copy(),
            q_tilde_dot=z.copy(),
            tau_d=z.copy(),
        )
        self.step(t0, q0, I0, z)

    def step(
        self, t: float, q_meas: np.ndarray, I_meas: np.ndarray, q_dot_meas: np.ndarray | None = None
    ) -> np.ndarray:
        """Voltage u (n,) [V] from q [rad], I [A] and the measured q̇ [rad/s]."""
        s = self._require_state()
        if q_dot_meas is None:
            raise ValueError("computed_torque: step() needs q_dot_meas")
        if t - s.t > 0.5 * self.Ts:
            s.t, s.k = float(t), s.k + 1
        q_d, qd_dot, qd_ddot, _ = self.trajectory.evaluate(t)
        s.q_tilde = q_meas - q_d
        s.q_tilde_dot = q_dot_meas - qd_dot
        a = qd_ddot - self.Kd * s.q_tilde_dot - self.Kp * s.q_tilde
        q_pin = self.robot.to_pin_q(q_meas)
        s.tau_d = np.array(pin.rnea(self.model, self._data, q_pin, np.asarray(q_dot_meas), a))
        s.I_d = s.tau_d / self._KN
        u = self._R * s.I_d + self._Ke * q_dot_meas + self._L_wc * (s.I_d - I_meas)
        if self.saturate_voltage:
            u = np.minimum(np.maximum(u, -self._u_max), self._u_max)
        s.u = u
        return u


def hybrid_fixed(
    regressor,
    actuators,
    gains: HybridGains,
    trajectory,
    Ts: float,
    nominal_robot=None,
) -> HybridAdaptiveRobust:
    """The redesign with adaptation off: σ = 0 and η = 0, so α̂ ≡ α̂(0), δ̂ ≡ δ̂(0).

    Same arguments as :class:`~rledctl.control.hybrid.HybridAdaptiveRobust`; its ``name`` is
    ``"hybrid_fixed"``.
    """
    return HybridAdaptiveRobust(
        regressor,
        actuators,
        with_adaptation_off(gains),
        trajectory,
        Ts,
        nominal_robot,
        name="hybrid_fixed",
    )


def _gain(name: str, value: ArrayLike, n: int) -> np.ndarray:
    try:
        a = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"computed_torque.{name}: expected numbers, got {value!r}") from None
    if a.size == 1:
        a = np.full(n, float(a[0]))
    if a.size != n:
        raise ConfigError(f"computed_torque.{name}: expected 1 or {n} values, got {a.size}")
    if not np.all(np.isfinite(a)) or np.any(a <= 0.0):
        raise ConfigError(f"computed_torque.{name}: must be finite and > 0, got {a.tolist()}")
    return a
