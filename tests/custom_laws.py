"""A user's law, defined outside rledctl: PD on the position error with a backward-difference
velocity, the nominal model's dynamics through Φa, and a proportional current loop.

    q̇_k ≈ (q_k − q_{k−1})/Ts                 (q̇_d(0) at sample 0)
    a = q̈d − Kd (q̇ − q̇d) − Kp q̃
    I_d = Φa(q, q̇d, a) α_ak(nominal)          (K_N⁻¹ of the nominal inverse dynamics)
    u = R0 I_d + Ke0 q̇ + L0 ω_c (I_d − I)

Velocity-free (inputs q and I), registered as ``pd_current``. Loaded by the tests as a plugin
(``controller: {plugin: custom_laws.py, name: pd_current}``), so a sweep's workers find it.
"""

from __future__ import annotations

import numpy as np

from rledctl.control import Law, register_law, regressor_functions


class PDCurrent(Law):
    """The law of the module docstring; Kp [1/s²], Kd [1/s], ω_c [rad/s] scalars."""

    name = "pd_current"
    inputs = ("q", "I")

    def __init__(self, ctx, Kp=400.0, Kd=40.0, current_bandwidth=None):
        super().__init__(ctx.regressor.n, ctx.Ts)
        self.trajectory = ctx.trajectory
        act = ctx.actuators.nominal()
        self.alpha = np.asarray(ctx.regressor.alpha_ak(ctx.robot, act), float)
        self.R0, self.Ke0, self.L0 = (np.asarray(getattr(act, k), float) for k in ("R", "Ke", "L"))
        self.Kp, self.Kd = float(Kp), float(Kd)
        self.wc = 0.2 / ctx.Ts if current_bandwidth is None else float(current_bandwidth)
        self.functions = regressor_functions(ctx.regressor)

    def initial_state(self):
        return {"q_prev": np.zeros(self.n)}

    def parameters(self):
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


@register_law("pd_current")
def make_pd_current(gains, ctx):
    return PDCurrent(ctx, **gains)
