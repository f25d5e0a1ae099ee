"""Example laws to copy: what a user's law looks like, written only against the public API.

:class:`PDCurrent` — PD on the position error with a backward-difference velocity, the
nominal model's inverse dynamics through Φa (eqs. (4)–(5): Φa(q, q̇_d, a)·α_ak is
K_N⁻¹ of the nominal D a + C q̇_d + G), and a proportional current loop::

    q̇_k ≈ (q_k − q_{k−1})/Ts                 (q̇_d(0) at sample 0)
    a = q̈_d − K_d (q̇ − q̇_d) − K_p q̃
    I_d = Φa(q, q̇_d, a) α_ak(nominal)          [A]
    u = R0 I_d + K_e0 q̇ + L0 ω_c (I_d − I)     [V]

It is velocity-free (``inputs = ("q", "I")``), so it runs on both backends, in sweeps and in
the C export. The tests and ``rledctl bench`` use it as "a user's law"; a copy of this file
with another name registered is how a law of your own starts (docs/custom_laws.md).
Nothing is registered on import: :func:`register_pd_current` does it under a name.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rledctl.control.law import Law
from rledctl.control.registry import LawContext, register_law

__all__ = ["PDCurrent", "register_pd_current"]


class PDCurrent(Law):
    """PD with a backward-difference velocity, nominal inverse dynamics via Φa, a current loop.

    The law of the module docstring (velocity-free).

    Args:
        ctx: the :class:`~rledctl.control.registry.LawContext` (regressor, actuators, Ts...).
        Kp: position gain [1/s²]; Kd: velocity gain [1/s].
        current_bandwidth: ω_c of the current loop [rad/s] (default 0.2/Ts).
    """

    name = "pd_current"
    inputs = ("q", "I")

    def __init__(self, ctx: LawContext, Kp=400.0, Kd=40.0, current_bandwidth=None):
        super().__init__(ctx.robot.n, ctx.Ts)
        self.trajectory = ctx.trajectory
        act = ctx.nominal  # what the controller believes: L0, R0, Ke0, KN0, J0
        self.alpha = ctx.alpha_ak  # eq. (5) of the nominal model
        self.R0, self.Ke0, self.L0 = act.R, act.Ke, act.L
        self.Kp, self.Kd = float(Kp), float(Kd)
        self.wc = 0.2 / ctx.Ts if current_bandwidth is None else float(current_bandwidth)
        self.functions = {"phi_a": ctx.phi_a}

    def initial_state(self) -> dict[str, np.ndarray]:
        """q_prev: the last measured q [rad], for the backward difference."""
        return {"q_prev": np.zeros(self.n)}

    def parameters(self) -> dict[str, np.ndarray]:
        """The gains and the nominal model's numbers.

        Kp: position gain [1/s^2]
        Kd: velocity gain [1/s]
        alpha: alpha_ak of eq. (5), nominal: I_d = Phi_a(q, qd_dot, a) alpha [A]
        R0: nominal armature resistance per joint [Ohm]
        Ke0: nominal back-EMF constant per joint [V s/rad]
        L_wc: L0 * omega_c per joint: the current loop's gain [Ohm]
        inv_Ts: 1/Ts [1/s] (of the backward difference)
        """
        return {
            "Kp": np.array([self.Kp]),
            "Kd": np.array([self.Kd]),
            "alpha": self.alpha,
            "R0": self.R0,
            "Ke0": self.Ke0,
            "L_wc": self.L0 * self.wc,
            "inv_Ts": np.array([1.0 / self.Ts]),
        }

    def update(self, ops, x, y, r, p, first):
        q, I = y["q"], y["I"]
        q_dot = ops.where(first, r["qd_dot"], (q - x["q_prev"]) * p["inv_Ts"])
        a = r["qd_ddot"] - p["Kd"] * (q_dot - r["qd_dot"]) - p["Kp"] * (q - r["q_d"])
        phi = ops.call(self.functions["phi_a"], q, r["qd_dot"], a)
        I_d = ops.mtimes(phi, p["alpha"])
        u = p["R0"] * I_d + p["Ke0"] * q_dot + p["L_wc"] * (I_d - I)
        return u, {"I_d": I_d, "q_dot_estimate": q_dot}, {"q_prev": q}


def register_pd_current(name: str = "pd_current") -> None:
    """Register :class:`PDCurrent` under ``name``; a scenario's ``controller.gains`` are its
    keyword arguments (``Kp``, ``Kd``, ``current_bandwidth``)."""

    def factory(gains: dict[str, Any], ctx: LawContext) -> PDCurrent:
        law = PDCurrent(ctx, **gains)
        law.name = name
        return law

    register_law(name, factory)
