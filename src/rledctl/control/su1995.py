"""The design of [16] that the paper improves on, as a law: it needs q̇ and Φ̇a.

Same I_d (6) and α̂ law (9)–(11) as the redesign, but the voltage law uses the exact İ_d:

    u = L0 İ_d + R0 I_d + Ke0 q̇ − (δ̂1‖İ_d‖ + δ̂2‖I_d‖ + δ̂3‖q̇‖) sgn(Ĩ),
    dδ̂/dt = (η1‖İ_d‖, η2‖I_d‖, η3‖q̇‖)·‖Ĩ‖,
    İ_d = Φ̇a α̂ + Φa α̂̇ − γ²Γ(ẇ + κ q̃̇),   ẇ = −2γw + γ²q̃̇,

with Φ̇a = Φ̇a(q, q̇, q̇d, q̈d, qd⁽³⁾) and α̂̇ = Proj(α̂, −σΦaᵀz) (the continuous-time Proj of
eq. (11): zero where the projection is active), z = q̃̇ − w/γ + κq̃/γ (eq. (10)).

``velocity="measured"`` declares q̇ as an input (the plant's own); ``"difference"`` does not:
it uses the backward difference (q_k − q_{k−1})/Ts as a real drive would (0 at sample 0),
and its inputs are ``("q", "I")`` like the redesign's.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rledctl.control.hybrid import EmbeddedCurrentLaw
from rledctl.errors import ConfigError
from rledctl.ops import Ops

__all__ = ["Su1995"]

_VELOCITY = ("measured", "difference")


class Su1995(EmbeddedCurrentLaw):
    """The design of [16] (see the module docstring).

    Args (as :class:`~rledctl.control.hybrid.HybridAdaptiveRobust`, plus):
        velocity: ``"measured"`` (q̇ an input) or ``"difference"`` ((q_k − q_{k−1})/Ts).
    """

    name = "su1995"

    def __init__(self, *args, velocity: str = "measured", **kwargs):
        if velocity not in _VELOCITY:
            raise ConfigError(
                f"su1995: velocity must be one of {', '.join(_VELOCITY)}, got {velocity!r}"
            )
        super().__init__(*args, **kwargs)
        self.velocity = velocity
        self.inputs = ("q", "I", "q_dot") if velocity == "measured" else ("q", "I")

    def initial_state(self) -> dict[str, np.ndarray]:
        """The redesign's fields, plus q_{k−1} for the backward difference."""
        return {**super().initial_state(), "q_prev": np.zeros(self.n)}

    def parameters(self) -> dict[str, np.ndarray]:
        """The embedded-current law's numbers, and:

        two_gamma: 2 gamma (w_dot = -2 gamma w + gamma^2 q_tilde_dot)
        gamma: gamma of eq. (10)
        g2_Gamma: gamma^2 Gamma per joint [A/rad]
        Ts: the sample period Ts [s] (of the backward difference)
        """
        out = super().parameters()
        g = self.gains.gamma
        out.update(
            two_gamma=np.array([2.0 * g]),
            gamma=np.array([g]),
            g2_Gamma=g * g * self.Gamma,
            Ts=np.array([self.Ts]),
        )
        return out

    def update(self, ops: Ops, x, y: Mapping[str, Any], r, p, first):
        """[16]'s law at one sample from q, I and q̇ (measured or differenced)."""
        q = y["q"]
        e = self.embedded(ops, x, q, r, p, first)
        if self.velocity == "difference":
            q_dot = ops.where(first, ops.zeros(self.n), (q - x["q_prev"]) / p["Ts"])
        else:
            q_dot = y["q_dot"]
        qd_dot = r["qd_dot"]
        q_tilde_dot = q_dot - qd_dot
        w_dot = -p["two_gamma"] * e["w"] + p["gamma_sq"] * q_tilde_dot  # ẇ = −2γw + γ²q̃̇
        z = q_tilde_dot + (p["kappa"] * e["q_tilde"] - e["w"]) / p["gamma"]  # (10)
        phi, alpha = e["phi"], e["alpha_hat"]
        y_alpha = -p["sigma"] * ops.mtimes(ops.transpose(phi), z)
        outward = ops.outward(alpha, y_alpha, p["theta_min"], p["theta_max"])
        alpha_dot = ops.where(outward, 0.0 * y_alpha, y_alpha)  # Proj of (11)
        phi_dot = ops.call(
            self.functions["phi_a_dot"], q, q_dot, qd_dot, r["qd_ddot"], r["qd_dddot"]
        )
        I_d_dot = (
            ops.mtimes(phi_dot, alpha)
            + ops.mtimes(phi, alpha_dot)
            - p["g2_Gamma"] * (w_dot + p["kappa"] * q_tilde_dot)
        )
        rates = (ops.norm(I_d_dot), ops.norm(e["I_d"]), ops.norm(q_dot))
        u, I_tilde, step = self.voltage(ops, e, y["I"], p, I_d_dot, q_dot, rates)
        signals = {k: e[k] for k in ("I_d", "alpha_hat", "delta_hat", "q_tilde", "w", "I_p")}
        signals.update(q_dot=q_dot, alpha_hat_dot=alpha_dot, I_d_dot=I_d_dot, I_tilde=I_tilde)
        x_next = self.next_state(e, step)
        x_next["q_prev"] = q
        return u, signals, x_next
