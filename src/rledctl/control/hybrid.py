"""The redesigned hybrid adaptive/robust controller: position and current feedback only.

Embedded current (eqs. (6)–(11)), from q (no q̇):

    I_d = Φa(q, q̇d, q̈d) α̂ − γ²Γ(w + κq̃)            (6)
    w = w̄ + γ²q̃,   dw̄/dt = −2γw̄ − 2γ³q̃             (7), (8)
    dα̂/dt = Proj(α̂, −σΦaᵀz),  z = q̃̇ − w/γ + κq̃/γ    (9)–(11)

Voltage (eqs. (13)–(20)), from I and the embedded signals (no Φ̇a, no q̇):

    I_p = γ²Γ(γ²q̃ − w),   İ_p = 2γ³Γw                 (13), (15)
    u = L0 İ_p + R0 I_d + Ke0 q̇d − (δ̂1‖İ_p‖ + δ̂2‖I_d‖ + δ̂3‖q̇d‖) sgn(Ĩ)    (17)
    dδ̂/dt = (η1‖İ_p‖, η2‖I_d‖, η3‖q̇d‖)·‖Ĩ‖,   Ĩ = I − I_d                 (18)–(20)

Discrete-time realisation at sample t_k (DESIGN.md): (8) is integrated exactly with q̃
linear between samples; ∫Φaᵀz dt over a sample is Φa,kᵀ[Δq̃_k + (Ts/γ)(κq̃_k − w_k)] with
Δq̃_k = q̃_k − q̃_{k−1} (position increments: no velocity measured or differentiated),
followed by the box projection onto Π; (18)–(20) are integrated by explicit Euler.

Sample 0 is the one given to ``reset(t0, q0, I0)``: w̄(0) per ``HybridGains.w_bar0``,
α̂(0) and δ̂(0), no update (Δq̃ = 0). At sample k ≥ 1 the filter and α̂ advance with the
new sample, and δ̂_k = δ̂_{k−1} + Ts·dδ̂/dt|_{k−1} (the rate of the previous sample, held
with u_{k−1} over [t_{k−1}, t_k)); u_k uses α̂_k and δ̂_k. Calling ``step`` again at the
same sample (``step(t0, ...)`` after ``reset``) advances nothing and returns the same u.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rledctl.control.base import ControllerBase, ControllerState
from rledctl.control.gains import HybridGains, theorem_conditions, with_adaptation_off
from rledctl.control.projection import box_project
from rledctl.errors import ConfigError

__all__ = [
    "HybridGains",
    "HybridAdaptiveRobust",
    "HybridState",
    "EmbeddedState",
    "EmbeddedCurrentController",
    "projection_set",
    "theorem_conditions",
    "with_adaptation_off",
]


@dataclass(eq=False)
class EmbeddedState(ControllerState):
    """Evolving quantities of the embedded current law, eqs. (6)–(11), and of δ̂.

    Attributes (beyond :class:`ControllerState`):
        q_tilde: q̃_k = q_k − q_d(t_k) (n,) [rad].
        q_tilde_prev: q̃ at the last advanced sample (n,) [rad] (Δq̃ of the α̂ update).
        w_bar: w̄_k of eq. (8) (n,) [rad] (γ a pure number, see :class:`HybridGains`).
        w: w_k = w̄_k + γ²q̃_k of eq. (7) (n,) [rad].
        I_p: I_p,k = γ²Γ(γ²q̃_k − w_k) of eq. (13) (n,) [A]; I_d = I_p + I_c (12).
        I_tilde: Ĩ_k = I_k − I_d,k (n,) [A].
        delta_hat_step: Ts·dδ̂/dt at sample k, eqs. (18)–(20) (3,): added to δ̂ at k+1.
    """

    q_tilde: np.ndarray
    q_tilde_prev: np.ndarray
    w_bar: np.ndarray
    w: np.ndarray
    I_p: np.ndarray
    I_tilde: np.ndarray
    delta_hat_step: np.ndarray


@dataclass(eq=False)
class HybridState(EmbeddedState):
    """State of :class:`HybridAdaptiveRobust`: adds İ_p = 2γ³Γw (n,) [A/s] of eq. (15)."""

    I_p_dot: np.ndarray


class EmbeddedCurrentController(ControllerBase):
    """Shared by the redesign and the [16] baseline: Π, the w̄ filter, α̂ and I_d (6)–(11)."""

    def __init__(self, regressor, actuators, gains, trajectory, Ts, nominal_robot=None):
        if not isinstance(gains, HybridGains):
            raise ConfigError(f"{self.name}: gains must be HybridGains, got {type(gains).__name__}")
        super().__init__(regressor.n, Ts)
        n = self.n
        for what, obj in (("actuators", actuators), ("trajectory", trajectory)):
            if obj.n != n:
                raise ConfigError(f"{self.name}: {what} has {obj.n} joints, the robot has {n}")
        self.regressor, self.actuators, self.gains, self.trajectory = (
            regressor,
            actuators,
            gains,
            trajectory,
        )
        self.alpha_hat0, self.theta_min, self.theta_max = projection_set(
            regressor, actuators, gains, nominal_robot
        )
        self.p = self.alpha_hat0.size
        g, Ts = gains.gamma, self.Ts
        self.Gamma = gains.Gamma_diagonal(n)
        self._kappa, self._sigma, self._gamma_sq = gains.kappa, gains.sigma, g * g
        self._g2_Gamma = g * g * self.Gamma  # γ²Γ (n,)
        self._minus_g2_Gamma = -self._g2_Gamma
        self._g2_Gamma_g2_kappa = self._g2_Gamma * (g * g + gains.kappa)  # γ²Γ(γ² + κ)
        self._Ts_over_gamma = Ts / g
        # (8) dw̄/dt = −a w̄ + b q̃, a = 2γ, b = −2γ³, exact over Ts for q̃ linear in between
        a, b = 2.0 * g, -2.0 * g**3
        self._e_aTs = math.exp(-a * Ts)
        self._c_hold = b * (-math.expm1(-a * Ts)) / a
        self._c_ramp = b * (a * Ts + math.expm1(-a * Ts)) / (a * a * Ts)
        self._half_Ts = 0.5 * Ts
        self._L0, self._R0, self._Ke0 = (
            np.array(getattr(actuators, k)) for k in ("L0", "R0", "Ke0")
        )
        self._u_max = np.array(actuators.voltage_limit, dtype=float)
        self._eta_Ts = gains.eta * Ts  # η Ts: the Euler step of (18)–(20) per unit rate
        self._inv_eps = None if gains.boundary_layer is None else 1.0 / gains.boundary_layer

    def _initial_fields(self, t0: float, q0: np.ndarray) -> dict[str, Any]:
        """Fields of the state at sample 0: α̂(0), δ̂(0), q̃(0) and w̄(0) (w_bar0 option)."""
        q_tilde = q0 - self.trajectory.evaluate(t0)[0]
        w_bar = -self._gamma_sq * q_tilde if self.gains.w_bar0 == "zero_w" else np.zeros(self.n)
        zeros = np.zeros(self.n)
        return {
            "t": float(t0),
            "k": 0,
            "I_d": zeros.copy(),
            "u": zeros.copy(),
            "alpha_hat": self.alpha_hat0.copy(),
            "delta_hat": self.gains.delta_hat0.copy(),
            "q_tilde": q_tilde,
            "q_tilde_prev": q_tilde.copy(),
            "w_bar": w_bar,
            "w": w_bar + self._gamma_sq * q_tilde,
            "I_p": zeros.copy(),
            "I_tilde": zeros.copy(),
            "delta_hat_step": np.zeros(3),
        }

    def _embedded(self, s: EmbeddedState, t, q_meas, q_d, qd_dot, qd_ddot) -> np.ndarray:
        """Advance (8), (9)–(11), δ̂ to sample t if it is a new one; set q̃, w, I_p, I_d.

        A new sample is t > t_{k−1} + Ts/2; a repeated call at the same sample (e.g. the
        first ``step(t0, ...)`` after ``reset(t0, ...)``) advances nothing.

        Returns:
            Φa,k = Φa(q_k, q̇d, q̈d) (n, p) of eq. (4) (one call of ``regressor.phi_a``).
        """
        q_tilde = q_meas - q_d
        phi = self.regressor.phi_a(q_meas, qd_dot, qd_ddot)
        if t - s.t > self._half_Ts:
            q_tilde_prev = s.q_tilde_prev
            dq = q_tilde - q_tilde_prev  # Δq̃_k
            # (8), exact for q̃ linear over the sample (a = 2γ, b = −2γ³):
            # w̄_k = e^{−aTs} w̄_{k−1} + b[(1−e^{−aTs})/a q̃_{k−1} + (aTs−1+e^{−aTs})/(a²Ts) Δq̃_k]
            s.w_bar = self._e_aTs * s.w_bar + self._c_hold * q_tilde_prev + self._c_ramp * dq
            w = s.w_bar + self._gamma_sq * q_tilde  # (7)
            if self._sigma != 0.0:
                # (9)–(11): α̂_k = Π[α̂_{k−1} − σ Φa,kᵀ(Δq̃_k + (Ts/γ)(κq̃_k − w_k))]
                z_dt = dq + self._Ts_over_gamma * (self._kappa * q_tilde - w)
                alpha = s.alpha_hat - self._sigma * (z_dt @ phi)
                s.alpha_hat = box_project(alpha, self.theta_min, self.theta_max, out=alpha)
            # (18)–(20), explicit Euler over [t_{k−1}, t_k): δ̂_k = δ̂_{k−1} + Ts·dδ̂/dt|_{k−1}
            s.delta_hat = s.delta_hat + s.delta_hat_step
            s.q_tilde_prev, s.t, s.k = q_tilde, float(t), s.k + 1
        else:
            w = s.w_bar + self._gamma_sq * q_tilde  # (7)
        s.q_tilde, s.w = q_tilde, w
        # (13): I_p = γ²Γ(γ²q̃ − w) = −γ²Γ w̄ by (7)
        I_p = s.I_p = self._minus_g2_Gamma * s.w_bar
        # (6) = (12) + (14): I_d = I_p + I_c, I_c = Φa α̂ − γ²Γ(γ² + κ)q̃
        s.I_d = I_p + phi @ s.alpha_hat - self._g2_Gamma_g2_kappa * q_tilde
        return phi

    def _switch(self, I_tilde: np.ndarray) -> np.ndarray:
        """sgn(Ĩ) of (17), or sat(Ĩ/ε) with a boundary layer ε (remark 4)."""
        if self._inv_eps is None:
            return np.sign(I_tilde)
        return np.minimum(np.maximum(I_tilde * self._inv_eps, -1.0), 1.0)

    def _saturate(self, u: np.ndarray) -> np.ndarray:
        if self.gains.saturate_voltage:
            np.maximum(u, -self._u_max, out=u)
            np.minimum(u, self._u_max, out=u)
        return u


class HybridAdaptiveRobust(EmbeddedCurrentController):
    """The redesigned controller (eqs. (6)–(20)): measures q and I only, never q̇ or Φ̇a.

    Args:
        regressor: the :class:`~rledctl.symbolic.regressor.AugmentedRegressor` of the arm.
        actuators: an :class:`~rledctl.model.actuators.ActuatorSet`; only its nominal L0, R0, Ke0,
            KN0, J0 and ``voltage_limit`` are used (passing ``actuators.nominal()`` is the same).
        gains: :class:`HybridGains`.
        trajectory: the desired q_d(t) (a :class:`~rledctl.model.trajectory.Trajectory`).
        Ts: sample period [s].
        nominal_robot: the model α̂(0) and Π come from (default: ``regressor.robot``).
        name: registry name (default ``"hybrid"``).

    ``step(t_k, q_k, I_k)`` must be called at t_k = t0 + k·Ts; calling it again at the same
    sample (notably ``step(t0, q0, I0)`` right after ``reset(t0, q0, I0)``) advances nothing
    and returns the same u.
    """

    name = "hybrid"
    needs_velocity = False

    def __init__(
        self,
        regressor,
        actuators,
        gains: HybridGains,
        trajectory,
        Ts: float,
        nominal_robot=None,
        *,
        name: str | None = None,
    ):
        if name is not None:
            self.name = name
        super().__init__(regressor, actuators, gains, trajectory, Ts, nominal_robot)
        self._two_g3_Gamma = 2.0 * gains.gamma**3 * self.Gamma  # 2γ³Γ of (15)
        self.state: HybridState | None = None

    def reset(self, t0: float, q0: np.ndarray, I0: np.ndarray) -> None:
        """Sample 0: α̂(0), δ̂(0), q̃(0), w̄(0) from ``gains.w_bar0``; no update (Δq̃ = 0)."""
        q0, I0 = self._vector(q0, "q0"), self._vector(I0, "I0")
        self.state = HybridState(**self._initial_fields(t0, q0), I_p_dot=np.zeros(self.n))
        self.step(t0, q0, I0)

    def step(self, t: float, q_meas: np.ndarray, I_meas: np.ndarray) -> np.ndarray:
        """Voltage u_k (n,) [V] of eq. (17) from the measured q_k (n,) [rad] and I_k (n,) [A]."""
        s = self.state
        if s is None:
            self._require_state()
        q_d, qd_dot, qd_ddot, _ = self.trajectory.evaluate(t)
        self._embedded(s, t, q_meas, q_d, qd_dot, qd_ddot)  # (6)–(14): s.w, s.I_p, s.I_d
        I_d = s.I_d
        I_p_dot = s.I_p_dot = self._two_g3_Gamma * s.w  # (15): İ_p = 2γ³Γw
        I_tilde = s.I_tilde = I_meas - I_d  # Ĩ = I − I_d
        n_Ip_dot = math.sqrt(I_p_dot @ I_p_dot)
        n_I_d = math.sqrt(I_d @ I_d)
        n_qd_dot = math.sqrt(qd_dot @ qd_dot)
        d1, d2, d3 = s.delta_hat
        rho = d1 * n_Ip_dot + d2 * n_I_d + d3 * n_qd_dot
        # (17): u = L0 İ_p + R0 I_d + Ke0 q̇d − ρ sgn(Ĩ)
        u = self._L0 * I_p_dot + self._R0 * I_d + self._Ke0 * qd_dot - rho * self._switch(I_tilde)
        s.u = self._saturate(u)
        # (18)–(20): dδ̂/dt = η ∘ (‖İ_p‖, ‖I_d‖, ‖q̇d‖) ‖Ĩ‖, integrated at the next sample
        n_I_tilde = math.sqrt(I_tilde @ I_tilde)
        s.delta_hat_step = self._eta_Ts * np.array(
            (n_Ip_dot * n_I_tilde, n_I_d * n_I_tilde, n_qd_dot * n_I_tilde)
        )
        return s.u


def projection_set(
    regressor, actuators, gains: HybridGains, nominal_robot=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """α̂_ak(0) and the box Π = [θ_min, θ_max] of eq. (11), each (p,).

    α̂(0) = ``gains.alpha_hat0`` or α_ak (eq. (5)) of the nominal model: ``nominal_robot``
    (default ``regressor.robot``) with the nominal rotor inertias J0 and torque constants
    KN0. Unless given explicitly, θ = α̂(0) ∓ (margin·|α̂(0)| + floor), the floor being
    ``gains.projection_floor`` or 0.1 × max|α̂(0)| over the parameter's row block.

    Raises:
        ConfigError: a given array has the wrong length, or α̂(0) ∉ Π (naming the parameter).
    """
    p = regressor.m_total
    if gains.alpha_hat0 is None:
        robot = regressor.robot if nominal_robot is None else nominal_robot
        alpha0 = np.asarray(regressor.alpha_ak(robot, actuators.nominal()), dtype=float)
    else:
        alpha0 = _sized("alpha_hat0", gains.alpha_hat0, p)
    if gains.projection_floor is None:
        floor = np.zeros(p)
        fallback = 0.1 * float(np.max(np.abs(alpha0), initial=0.0)) or 1.0
        for sl in regressor.row_slices:
            floor[sl] = 0.1 * float(np.max(np.abs(alpha0[sl]), initial=0.0)) or fallback
    else:
        floor = np.full(p, gains.projection_floor)
    half = gains.projection_margin * np.abs(alpha0) + floor
    lo = alpha0 - half if gains.theta_min is None else _sized("theta_min", gains.theta_min, p)
    hi = alpha0 + half if gains.theta_max is None else _sized("theta_max", gains.theta_max, p)
    names = regressor.parameter_names
    for i in range(p):
        if not lo[i] <= alpha0[i] <= hi[i]:
            raise ConfigError(
                f"HybridGains.alpha_hat0: alpha_hat0[{i}] = {alpha0[i]:g} ({names[i]}) is outside "
                f"Π = [{lo[i]:g}, {hi[i]:g}]"
            )
    return alpha0, lo, hi


def _sized(name: str, value: np.ndarray, p: int) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.shape != (p,):
        raise ConfigError(f"HybridGains.{name}: {a.size} values, the regressor has p = {p}")
    return a
