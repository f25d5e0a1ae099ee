"""The redesigned hybrid adaptive/robust controller as a law: position and current feedback only.

Embedded current (eqs. (6)–(11)), from q (no q̇):

    I_d = Φa(q, q̇d, q̈d) α̂ − γ²Γ(w + κq̃)            (6)
    w = w̄ + γ²q̃,   dw̄/dt = −2γw̄ − 2γ³q̃             (7), (8)
    dα̂/dt = Proj(α̂, −σWΦaᵀz),  z = q̃̇ − w/γ + κq̃/γ   (9)–(11)

(W = diag(``adaptation_weights``) > 0, per parameter; W = I without them: the paper's σ.)

Voltage (eqs. (13)–(20)), from I and the embedded signals (no Φ̇a, no q̇):

    I_p = γ²Γ(γ²q̃ − w),   İ_p = 2γ³Γw                 (13), (15)
    u = L0 İ_p + R0 I_d + Ke0 q̇d − (δ̂1‖İ_p‖ + δ̂2‖I_d‖ + δ̂3‖q̇d‖) sgn(Ĩ)    (17)
    dδ̂/dt = (η1‖İ_p‖, η2‖I_d‖, η3‖q̇d‖)·‖Ĩ‖,   Ĩ = I − I_d                 (18)–(20)

Discrete-time realisation at sample t_k (docs/architecture.md, "The discrete-time
realisation of the redesign"): (8) is integrated exactly with q̃
linear between samples; ∫Φaᵀz dt over a sample is Φa,kᵀ[Δq̃_k + (Ts/γ)(κq̃_k − w_k)] with
Δq̃_k = q̃_k − q̃_{k−1} (position increments: no velocity measured or differentiated),
followed by the box projection onto Π; (18)–(20) are integrated by explicit Euler.

Sample 0 (``first``): w̄(0) per ``HybridGains.w_bar0``, α̂(0) and δ̂(0), no update (Δq̃ = 0).
At sample k ≥ 1 the filter and α̂ advance with the new sample, and δ̂_k = δ̂_{k−1} +
Ts·dδ̂/dt|_{k−1} (the rate of the previous sample, held with u_{k−1} over [t_{k−1}, t_k));
u_k uses α̂_k and δ̂_k.

The law (:class:`HybridAdaptiveRobust`) is written once against :mod:`rledctl.ops`:
the python backend evaluates it with NumPy, the compiled backend traces it into C. Its
inputs are ``("q", "I")``: it cannot read q̇ on either backend.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from rledctl.control.gains import HybridGains, with_adaptation_off
from rledctl.control.law import Law
from rledctl.control.model_functions import regressor_functions
from rledctl.errors import ConfigError
from rledctl.ops import Ops

__all__ = ["EmbeddedCurrentLaw", "HybridAdaptiveRobust", "hybrid_fixed", "projection_set"]


class EmbeddedCurrentLaw(Law):
    """Shared by the redesign and the [16] baseline: Π, the w̄ filter, α̂ and I_d (6)–(11),
    and the voltage law's robust part (17)–(20).

    Args:
        regressor: the :class:`~rledctl.symbolic.regressor.AugmentedRegressor` of the arm.
        actuators: an :class:`~rledctl.model.actuators.ActuatorSet`; only its nominal L0, R0,
            Ke0, KN0, J0 and ``voltage_limit`` are used.
        gains: :class:`HybridGains`.
        trajectory: the desired q_d(t), for ``reset``/``step`` (the simulator passes r).
        Ts: sample period [s].
        nominal_robot: the model α̂(0) and Π come from (default: ``regressor.robot``).
        name: the registry name it runs under (default: the class's ``name``).

    Attributes:
        gains, regressor, actuators, alpha_hat0, theta_min, theta_max, Gamma, p, weights (the
        adaptation weights W (p,) or None).
    """

    def __init__(
        self, regressor, actuators, gains, trajectory, Ts, nominal_robot=None, *, name=None
    ):
        if name is not None:
            self.name = name
        if not isinstance(gains, HybridGains):
            raise ConfigError(f"{self.name}: gains must be HybridGains, got {type(gains).__name__}")
        super().__init__(regressor.n, Ts)
        n = self.n
        for what, obj in (("actuators", actuators), ("trajectory", trajectory)):
            if obj is not None and obj.n != n:
                raise ConfigError(f"{self.name}: {what} has {obj.n} joints, the robot has {n}")
        self.regressor, self.actuators, self.gains = regressor, actuators, gains
        self.trajectory = trajectory
        self.alpha_hat0, self.theta_min, self.theta_max = projection_set(
            regressor, actuators, gains, nominal_robot
        )
        self.p = self.alpha_hat0.size
        self.weights = None
        if gains.adaptation_weights is not None:
            self.weights = _sized("adaptation_weights", gains.adaptation_weights, self.p)
        self.Gamma = gains.Gamma_diagonal(n)
        self.functions = regressor_functions(regressor)

    def initial_state(self) -> dict[str, np.ndarray]:
        """q̃_{k−1}, w̄_{k−1}, α̂_{k−1}, δ̂_{k−1} and Ts·dδ̂/dt|_{k−1}, at their sample-0 values."""
        n = self.n
        return {
            "q_tilde_prev": np.zeros(n),
            "w_bar": np.zeros(n),
            "alpha_hat": self.alpha_hat0.copy(),
            "delta_hat": np.array(self.gains.delta_hat0, float),
            "delta_hat_step": np.zeros(3),
        }

    def parameters(self) -> dict[str, np.ndarray]:
        """The numbers of eqs. (6)–(20) at Ts (all gains enter only through these).

        e_aTs: exp(-2 gamma Ts): the w_bar filter of eq. (8) over one sample
        c_hold: eq. (8) exact over Ts: weight of q_tilde_{k-1}
        c_ramp: eq. (8) exact over Ts: weight of the increment of q_tilde
        gamma_sq: gamma^2 of eq. (7)
        w_bar0: w_bar(0) = w_bar0 * q_tilde(0) (-gamma^2: w(0) = 0; 0: w_bar(0) = 0)
        Ts_over_gamma: Ts / gamma (the integral of z over a sample, eq. (10))
        kappa: kappa of eqs. (6), (10)
        sigma: the adaptation gain of eq. (9), sigma * W per alpha_hat entry (0: none)
        theta_min: lower bounds of Pi, eq. (11), one per alpha_hat entry
        theta_max: upper bounds of Pi, eq. (11), one per alpha_hat entry
        minus_g2_Gamma: -gamma^2 Gamma per joint, eq. (13) [A/rad]
        g2_Gamma_g2_kappa: gamma^2 Gamma (gamma^2 + kappa) per joint, eq. (6)
        L0: nominal armature inductance per joint [H], eq. (17)
        R0: nominal armature resistance per joint [Ohm], eq. (17)
        Ke0: nominal back-EMF constant per joint [V s/rad], eq. (17)
        eta_Ts: eta * Ts: the delta_hat adaptation of eqs. (18)-(20) per sample
        inv_eps: 1/epsilon of the boundary layer sat(I_tilde/epsilon) [1/A]
        u_max: voltage limit per joint, |u| <= u_max [V]
        """
        g, Ts, gains = self.gains.gamma, self.Ts, self.gains
        a, b = 2.0 * g, -2.0 * g**3  # (8): dw̄/dt = −a w̄ + b q̃, exact over Ts (q̃ linear)
        g2_Gamma = g * g * self.Gamma
        out = {
            "e_aTs": math.exp(-a * Ts),
            "c_hold": b * (-math.expm1(-a * Ts)) / a,
            "c_ramp": b * (a * Ts + math.expm1(-a * Ts)) / (a * a * Ts),
            "gamma_sq": g * g,
            "w_bar0": -g * g if gains.w_bar0 == "zero_w" else 0.0,
            "Ts_over_gamma": Ts / g,
            "kappa": gains.kappa,
            "sigma": gains.sigma if self.weights is None else gains.sigma * self.weights,
            "theta_min": self.theta_min,
            "theta_max": self.theta_max,
            "minus_g2_Gamma": -g2_Gamma,
            "g2_Gamma_g2_kappa": g2_Gamma * (g * g + gains.kappa),
            "L0": np.asarray(self.actuators.L0, float),
            "R0": np.asarray(self.actuators.R0, float),
            "Ke0": np.asarray(self.actuators.Ke0, float),
            "eta_Ts": np.asarray(gains.eta, float) * Ts,
        }
        if gains.boundary_layer is not None:
            out["inv_eps"] = 1.0 / gains.boundary_layer
        if gains.saturate_voltage:
            out["u_max"] = np.broadcast_to(
                np.asarray(self.actuators.voltage_limit, float), (self.n,)
            ).copy()
        return {k: np.atleast_1d(np.asarray(v, float)) for k, v in out.items()}

    def embedded(self, ops: Ops, x, q, r, p, first) -> dict[str, Any]:
        """Eqs. (6)–(11) and δ̂_k at sample k: q̃, Φa, w̄, w, α̂, δ̂, I_p, I_d (a dict).

        Sample 0 (``first``): w̄(0) = w_bar0·q̃(0), α̂(0), δ̂(0), no update. Sample k ≥ 1:
        w̄_k = e^{−aTs}w̄_{k−1} + c_hold q̃_{k−1} + c_ramp Δq̃_k (eq. (8), exact FOH),
        α̂_k = clip(α̂_{k−1} − σWΦa,kᵀ(Δq̃_k + (Ts/γ)(κq̃_k − w_k)), Π) (eqs. (9)–(11)),
        δ̂_k = δ̂_{k−1} + Ts·dδ̂/dt|_{k−1}. Then w = w̄ + γ²q̃ (7), I_p = −γ²Γw̄ (13) and
        I_d = I_p + Φaα̂ − γ²Γ(γ² + κ)q̃ (6) = (12) + (14).
        """
        phi = ops.call(self.functions["phi_a"], q, r["qd_dot"], r["qd_ddot"])
        q_tilde = q - r["q_d"]
        q_tilde_prev = x["q_tilde_prev"]
        dq = q_tilde - q_tilde_prev  # Δq̃_k
        w_bar = ops.where(
            first,
            p["w_bar0"] * q_tilde,
            p["e_aTs"] * x["w_bar"] + p["c_hold"] * q_tilde_prev + p["c_ramp"] * dq,
        )
        w = w_bar + p["gamma_sq"] * q_tilde  # (7)
        z_dt = dq + p["Ts_over_gamma"] * (p["kappa"] * q_tilde - w)  # ∫z dt over the sample
        # σ = 0 at sample 0: α̂ − 0·Φaᵀz = α̂(0) ∈ Π exactly (σ or σW: one switch)
        sigma_k = ops.where(first, 0.0, p["sigma"])
        alpha = ops.clip(
            x["alpha_hat"] - sigma_k * ops.mtimes(ops.transpose(phi), z_dt),
            p["theta_min"],
            p["theta_max"],
        )
        delta = x["delta_hat"] + x["delta_hat_step"]  # (18)–(20), explicit Euler
        I_p = p["minus_g2_Gamma"] * w_bar  # (13): γ²Γ(γ²q̃ − w) = −γ²Γw̄ by (7)
        I_d = I_p + ops.mtimes(phi, alpha) - p["g2_Gamma_g2_kappa"] * q_tilde  # (6)
        return {
            "phi": phi,
            "q_tilde": q_tilde,
            "w_bar": w_bar,
            "w": w,
            "alpha_hat": alpha,
            "delta_hat": delta,
            "I_p": I_p,
            "I_d": I_d,
        }

    def voltage(self, ops: Ops, e, I, p, feed, feed_velocity, rates) -> tuple[Any, Any, Any]:
        """u = L0·feed + R0 I_d + Ke0·feed_velocity − ρ·switch(Ĩ) of (17), ρ = δ̂·rates, and
        Ts·dδ̂/dt = Ts η ∘ rates ‖Ĩ‖ of (18)–(20); returns (u, Ĩ, Ts·dδ̂/dt)."""
        I_d, d = e["I_d"], e["delta_hat"]
        I_tilde = I - I_d
        n1, n2, n3 = rates
        rho = d[0] * n1 + d[1] * n2 + d[2] * n3
        if "inv_eps" in p:  # sat(Ĩ/ε), a boundary layer (remark 4)
            switch = ops.clip(I_tilde * p["inv_eps"], -1.0, 1.0)
        else:
            switch = ops.sign(I_tilde)
        u = p["L0"] * feed + p["R0"] * I_d + p["Ke0"] * feed_velocity - rho * switch
        if "u_max" in p:
            u = ops.clip(u, -p["u_max"], p["u_max"])
        n_I_tilde = ops.norm(I_tilde)
        eta_Ts = p["eta_Ts"]
        step = ops.vector(
            [
                eta_Ts[0] * (n1 * n_I_tilde),
                eta_Ts[1] * (n2 * n_I_tilde),
                eta_Ts[2] * (n3 * n_I_tilde),
            ]
        )
        return u, I_tilde, step

    def next_state(self, e, step) -> dict[str, Any]:
        return {
            "q_tilde_prev": e["q_tilde"],
            "w_bar": e["w_bar"],
            "alpha_hat": e["alpha_hat"],
            "delta_hat": e["delta_hat"],
            "delta_hat_step": step,
        }


class HybridAdaptiveRobust(EmbeddedCurrentLaw):
    """The redesigned controller (eqs. (6)–(20)): measures q and I only, never q̇ or Φ̇a.

    Args: as :class:`EmbeddedCurrentLaw` (``name`` default ``"hybrid"``).

    ``step(t_k, q_k, I_k)`` must be called at t_k = t0 + k·Ts; calling it again at the same
    sample (notably ``step(t0, q0, I0)`` right after ``reset(t0, q0, I0)``) advances nothing
    and returns the same u.
    """

    name = "hybrid"
    inputs = ("q", "I")

    def parameters(self) -> dict[str, np.ndarray]:
        """The embedded-current law's numbers, and:

        two_g3_Gamma: 2 gamma^3 Gamma per joint, eq. (15)
        """
        out = super().parameters()
        out["two_g3_Gamma"] = 2.0 * self.gains.gamma**3 * self.Gamma  # 2γ³Γ of (15)
        return out

    def update(self, ops: Ops, x, y: Mapping[str, Any], r, p, first):
        """Eqs. (6)–(20) at one sample from q and I (see the module docstring)."""
        e = self.embedded(ops, x, y["q"], r, p, first)
        I_p_dot = p["two_g3_Gamma"] * e["w"]  # (15): İ_p = 2γ³Γw
        qd_dot = r["qd_dot"]
        rates = (ops.norm(I_p_dot), ops.norm(e["I_d"]), ops.norm(qd_dot))
        u, I_tilde, step = self.voltage(ops, e, y["I"], p, I_p_dot, qd_dot, rates)
        signals = {k: e[k] for k in ("I_d", "alpha_hat", "delta_hat", "q_tilde", "w", "I_p")}
        signals.update(I_p_dot=I_p_dot, I_tilde=I_tilde, u=u)
        return u, signals, self.next_state(e, step)


def hybrid_fixed(
    regressor, actuators, gains: HybridGains, trajectory, Ts: float, nominal_robot=None
) -> HybridAdaptiveRobust:
    """The redesign with adaptation off: σ = 0 and η = 0, so α̂ ≡ α̂(0), δ̂ ≡ δ̂(0).

    Same arguments as :class:`HybridAdaptiveRobust`; its ``name`` is ``"hybrid_fixed"``.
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


def projection_set(
    regressor, actuators, gains: HybridGains, nominal_robot=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """α̂_ak(0) and the box Π = [θ_min, θ_max] of eq. (11), each (p,).

    α̂(0) = ``gains.alpha_hat0`` or α_ak (eq. (5)) of the nominal model: ``nominal_robot``
    (default ``regressor.robot``) with the nominal rotor inertias J0 and torque constants
    KN0 (and the nominal friction in a friction regressor's entries). Unless given
    explicitly, θ = α̂(0) ∓ (margin·|α̂(0)| + floor), the floor being
    ``gains.projection_floor`` or 0.1 × max|α̂(0)| over the parameter's row block; the
    viscous and Coulomb entries' lower bound is at least 0 (friction does not push).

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
    lo = alpha0 - half
    for term in ("viscous", "coulomb"):  # b, c ≥ 0: Π need not hold negative friction
        if term in regressor.friction_terms:
            i = regressor.friction_index(term)
            lo[i] = np.minimum(alpha0[i], np.maximum(lo[i], 0.0))
    lo = lo if gains.theta_min is None else _sized("theta_min", gains.theta_min, p)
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
