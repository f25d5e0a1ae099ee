"""Eqs. (6)–(20) of the redesign written out by hand, one by one, for chosen samples.

The independent oracle of the law in ``rledctl.control.hybrid``: plain NumPy and SciPy
quadrature, no rledctl code beyond the regressor's Φa and the actuators' nominal values,
so a change of the law's operations cannot change what it is compared with.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import quad


def filter_exact(x0: float, e0: float, e1: float, gamma: float, Ts: float) -> float:
    """Eq. (8) over one sample by quadrature, q̃ linear from e0 to e1 (independent of the code)."""
    a, b = 2.0 * gamma, -2.0 * gamma**3
    integral = quad(
        lambda s: math.exp(-a * (Ts - s)) * (e0 + (e1 - e0) * s / Ts),
        0.0,
        Ts,
        epsabs=0.0,
        epsrel=1e-13,
    )
    return math.exp(-a * Ts) * x0 + b * integral[0]


def by_hand(ctrl, samples, reg, act, traj, Ts, w_bar0="zero_w"):
    """Eqs. (6)–(20) written out one by one for each sample (t_k, q_k, I_k) of a controller
    (its gains, α̂(0) and Π), regressor, actuators, trajectory and Ts; a list of dicts."""
    g = ctrl.gains
    gam, kap, sig = g.gamma, g.kappa, g.sigma
    if g.adaptation_weights is not None:  # σW of (9): one weight per parameter
        sig = g.sigma * np.asarray(g.adaptation_weights, float)
    Gam = np.broadcast_to(g.Gamma, (2,))
    alpha, delta = ctrl.alpha_hat0.copy(), np.array(g.delta_hat0, float)
    out, prev = [], None
    for t, q, I in samples:
        q_d, qd_dot, qd_ddot, _ = traj.evaluate(t)
        q_tilde = q - q_d
        phi = reg.phi_a(q, qd_dot, qd_ddot)
        if prev is None:  # sample 0: w̄(0) from the option, no update
            w_bar = -(gam**2) * q_tilde if w_bar0 == "zero_w" else np.zeros(2)
        else:
            w_bar = np.array(
                [filter_exact(prev["w_bar"][i], prev["q_tilde"][i], q_tilde[i], gam, Ts)
                 for i in range(2)]
            )  # fmt: skip
        w = w_bar + gam**2 * q_tilde  # (7)
        unprojected = alpha.copy()
        if prev is not None:
            dq = q_tilde - prev["q_tilde"]
            unprojected = alpha - sig * (phi.T @ (dq + Ts / gam * (kap * q_tilde - w)))  # (9)–(10)
            alpha = np.clip(unprojected, ctrl.theta_min, ctrl.theta_max)  # (11)
            delta = delta + Ts * prev["delta_rate"]  # (18)–(20), explicit Euler
        I_d = phi @ alpha - gam**2 * Gam * (w + kap * q_tilde)  # (6)
        I_p = gam**2 * Gam * (gam**2 * q_tilde - w)  # (13)
        I_p_dot = 2 * gam**3 * Gam * w  # (15)
        I_tilde = I - I_d
        norms = np.array([np.linalg.norm(I_p_dot), np.linalg.norm(I_d), np.linalg.norm(qd_dot)])
        rho = delta @ norms
        switch = (
            np.sign(I_tilde)
            if g.boundary_layer is None
            else np.clip(I_tilde / g.boundary_layer, -1, 1)
        )
        u = act.L0 * I_p_dot + act.R0 * I_d + act.Ke0 * qd_dot - rho * switch  # (17)
        if g.saturate_voltage:
            u = np.clip(u, -act.voltage_limit, act.voltage_limit)
        prev = {
            "q_tilde": q_tilde, "w_bar": w_bar, "w": w, "alpha_hat": alpha,
            "unprojected": unprojected, "delta_hat": delta, "I_d": I_d, "I_p": I_p,
            "I_p_dot": I_p_dot, "I_tilde": I_tilde, "u": u,
            "delta_rate": np.array(g.eta) * norms * np.linalg.norm(I_tilde),
        }  # fmt: skip
        out.append(prev)
    return out
