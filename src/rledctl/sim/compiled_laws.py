"""The controllers of the compiled closed loop, in CasADi SX: one sample of each law.

They mirror :mod:`rledctl.control.hybrid` and :mod:`rledctl.control.baselines` line for line,
operation by operation as the NumPy reference computes them, so the two backends agree to
round-off:

- the redesign (``hybrid``, and ``hybrid_fixed``: σ = η = 0), eqs. (6)–(20) from q and I only:
  the embedded current I_d of eqs. (6)–(11) (w̄ by the exact first-order hold (8), w (7), α̂ by
  the discrete projection onto Π (9)–(11), I_p (13)), İ_p (15) and the voltage u (17) with the
  robust gain ρ = δ̂·(‖İ_p‖, ‖I_d‖, ‖q̇d‖) and its adaptation Ts·dδ̂/dt (18)–(20); sgn(Ĩ) or
  sat(Ĩ/ε) with a boundary layer (remark 4), optional voltage saturation;
- ``su1995`` ([16]): the same embedded I_d, the continuous Proj of (11) and the exact İ_d from
  q̇ (measured, or differenced q) and Φ̇a;
- ``computed_torque``: τ_d = rnea(q, q̇, q̈d − Kd q̃̇ − Kp q̃) on the true model, I_d = τ_d/K_N.

:func:`controller_law` picks the law of a controller object. A law is called as
``law(ctl, S, P, q_meas, I_meas, q_dot, traj, first)``: S and P are the packers of the loop
state X and the parameters p (a law adds its own fields to each, in a fixed order: part of
the generated C), q_meas (n,) [rad] and I_meas (n,) [A] the measurements, q_dot (n,) [rad/s]
the plant's true velocity (used only by laws that measure it), traj the SX q_d, q̇_d, q̈_d,
q_d⁽³⁾ at t_k and ``first`` 1 at sample 0. It returns u (n,) [V], I_d (n,) [A], α̂ and δ̂
(or (0,)) and ``state``: the next value of each X field it added.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from rledctl.errors import ConfigError

__all__ = ["controller_law"]


def controller_law(ctl):
    """The SX law of a controller object (exact types: a subclass may change the law).

    Returns ``law(ctl, S, P, q_meas, I_meas, q_dot, traj, first) → out`` (module docstring).

    Raises:
        ConfigError: the controller has no compiled form (use backend='python').
    """
    from rledctl.control.baselines import ComputedTorque, Su1995
    from rledctl.control.hybrid import HybridAdaptiveRobust

    laws = {HybridAdaptiveRobust: _hybrid_law, Su1995: _su1995_law, ComputedTorque: _ct_law}
    law = laws.get(type(ctl))
    if law is None:
        name = getattr(ctl, "name", type(ctl).__name__)
        raise ConfigError(
            f"backend 'compiled' does not support controller '{name}'; use backend='python'"
        )
    return law


def _embedded(ctl, S, P, q_meas, traj, first) -> dict[str, Any]:
    """Eqs. (6)–(11) and the δ̂ step as ``EmbeddedCurrentController._embedded`` does them.

    Sample 0 (``first`` = 1): w̄(0) from ``w_bar0``, α̂(0), δ̂(0), no update; at k ≥ 1
    w̄_k = e^{−aTs}w̄_{k−1} + c_hold q̃_{k−1} + c_ramp Δq̃_k (eq. (8), exact FOH), α̂_k =
    clip(α̂_{k−1} − σΦa,kᵀ(Δq̃_k + (Ts/γ)(κq̃_k − w_k)), Π) (eqs. (9)–(11)), δ̂_k = δ̂_{k−1} +
    Ts·dδ̂/dt|_{k−1}. Then w = w̄ + γ²q̃ (7), I_p = −γ²Γw̄ (13), I_d = I_p + Φaα̂ − γ²Γ(γ²+κ)q̃ (6).
    """
    n = ctl.n
    q_tilde_prev = S.add("q_tilde_prev", np.zeros(n))
    w_bar_prev = S.add("w_bar", np.zeros(n))
    alpha_prev = S.add("alpha_hat", ctl.alpha_hat0)
    delta_prev = S.add("delta_hat", ctl.gains.delta_hat0)
    delta_step_prev = S.add("delta_hat_step", np.zeros(3))
    e_aTs, c_hold, c_ramp = (P.add(k, getattr(ctl, "_" + k)) for k in ("e_aTs", "c_hold", "c_ramp"))
    g2 = P.add("gamma_sq", ctl._gamma_sq)
    w0 = P.add("w_bar0", -ctl._gamma_sq if ctl.gains.w_bar0 == "zero_w" else 0.0)
    Ts_over_gamma, kappa = P.add("Ts_over_gamma", ctl._Ts_over_gamma), P.add("kappa", ctl._kappa)
    sigma = P.add("sigma", ctl._sigma)
    theta_min, theta_max = P.add("theta_min", ctl.theta_min), P.add("theta_max", ctl.theta_max)
    minus_g2_Gamma = P.add("minus_g2_Gamma", ctl._minus_g2_Gamma)
    g2_Gamma_g2_kappa = P.add("g2_Gamma_g2_kappa", ctl._g2_Gamma_g2_kappa)

    phi = ctl.regressor.functions["phi_a"](q_meas, traj["qd_dot"], traj["qd_ddot"])
    q_tilde = q_meas - traj["q_d"]
    dq = q_tilde - q_tilde_prev
    w_bar = ca.if_else(
        first, w0 * q_tilde, e_aTs * w_bar_prev + c_hold * q_tilde_prev + c_ramp * dq
    )
    w = w_bar + g2 * q_tilde  # (7)
    z_dt = dq + Ts_over_gamma * (kappa * q_tilde - w)
    # σ = 0 at sample 0: α̂ − 0·Φaᵀz = α̂(0) ∈ Π exactly (one scalar switch, not p of them)
    sigma_k = ca.if_else(first, 0.0, sigma)
    alpha = _clip(alpha_prev - sigma_k * ca.mtimes(phi.T, z_dt), theta_min, theta_max)
    delta = delta_prev + delta_step_prev
    I_p = minus_g2_Gamma * w_bar  # (13)
    I_d = I_p + ca.mtimes(phi, alpha) - g2_Gamma_g2_kappa * q_tilde  # (6)
    state = {"q_tilde_prev": q_tilde, "w_bar": w_bar, "alpha_hat": alpha, "delta_hat": delta}
    return {
        "phi": phi,
        "q_tilde": q_tilde,
        "w": w,
        "I_d": I_d,
        "alpha": alpha,
        "delta": delta,
        "first": first,
        "state": state,
    }


def _voltage(ctl, P, e, I_meas, feed, feed_velocity, rates) -> dict[str, Any]:
    """u = L0·feed + R0 I_d + Ke0·v − ρ·switch(Ĩ) (17), ρ = δ̂·rates; Ts·dδ̂/dt (18)–(20)."""
    n = ctl.n
    L0, R0, Ke0 = (P.add(k, getattr(ctl, "_" + k)) for k in ("L0", "R0", "Ke0"))
    eta_Ts = P.add("eta_Ts", ctl._eta_Ts)
    I_d = e["I_d"]
    I_tilde = I_meas - I_d
    n1, n2, n3 = rates
    d = e["delta"]
    rho = d[0] * n1 + d[1] * n2 + d[2] * n3
    u = L0 * feed + R0 * I_d + Ke0 * feed_velocity - rho * _switch(ctl, P, I_tilde)
    if ctl.gains.saturate_voltage:
        u_max = P.add("u_max", np.broadcast_to(ctl._u_max, (n,)))
        u = _clip(u, -u_max, u_max)
    n_I_tilde = ca.sqrt(ca.dot(I_tilde, I_tilde))
    step = eta_Ts * ca.vertcat(n1 * n_I_tilde, n2 * n_I_tilde, n3 * n_I_tilde)
    return {"u": u, "delta_hat_step": step}


def _switch(ctl, P, I_tilde):
    """sgn(Ĩ) of (17), or sat(Ĩ/ε) with a boundary layer ε (remark 4)."""
    if ctl._inv_eps is None:
        return ca.sign(I_tilde)
    inv_eps = P.add("inv_eps", ctl._inv_eps)
    return _clip(I_tilde * inv_eps, -1.0, 1.0)


def _hybrid_law(ctl, S, P, q_meas, I_meas, q_dot, traj, first) -> dict[str, Any]:
    """The redesign (and ``hybrid_fixed``): eqs. (6)–(20) from q and I only."""
    e = _embedded(ctl, S, P, q_meas, traj, first)
    I_p_dot = P.add("two_g3_Gamma", ctl._two_g3_Gamma) * e["w"]  # (15)
    I_d, qd_dot = e["I_d"], traj["qd_dot"]
    rates = [ca.sqrt(ca.dot(v, v)) for v in (I_p_dot, I_d, qd_dot)]
    v = _voltage(ctl, P, e, I_meas, I_p_dot, qd_dot, rates)
    return _law_output(e, v)


def _su1995_law(ctl, S, P, q_meas, I_meas, q_dot_true, traj, first) -> dict[str, Any]:
    """The design of [16]: exact İ_d from q̇ (measured or differenced) and Φ̇a."""
    e = _embedded(ctl, S, P, q_meas, traj, first)
    q_prev = S.add("q_prev", np.zeros(ctl.n))
    if ctl.velocity == "difference":
        Ts = P.add("Ts", ctl.Ts)
        q_dot = ca.if_else(e["first"], ca.SX.zeros(ctl.n), (q_meas - q_prev) / Ts)
    else:
        q_dot = q_dot_true
    e["state"]["q_prev"] = q_meas
    g2, kappa = P.params["gamma_sq"], P.params["kappa"]
    two_gamma, gamma = P.add("two_gamma", ctl._two_gamma), P.add("gamma", ctl.gains.gamma)
    g2_Gamma = P.add("g2_Gamma", ctl._g2_Gamma)
    sigma, lo, hi = P.params["sigma"], P.params["theta_min"], P.params["theta_max"]
    qd_dot = traj["qd_dot"]
    q_tilde_dot = q_dot - qd_dot
    w_dot = -two_gamma * e["w"] + g2 * q_tilde_dot
    z = q_tilde_dot + (kappa * e["q_tilde"] - e["w"]) / gamma  # (10)
    y = -sigma * ca.mtimes(e["phi"].T, z)
    alpha = e["alpha"]
    outward = ca.logic_or(
        ca.logic_and(ca.ge(alpha, hi), ca.gt(y, 0.0)), ca.logic_and(ca.le(alpha, lo), ca.lt(y, 0.0))
    )
    alpha_dot = ca.if_else(outward, ca.SX.zeros(ctl.p), y)  # Proj of (11)
    phi_dot = ctl.regressor.functions["phi_a_dot"](
        q_meas, q_dot, qd_dot, traj["qd_ddot"], traj["qd_dddot"]
    )
    I_d_dot = (
        ca.mtimes(phi_dot, alpha)
        + ca.mtimes(e["phi"], alpha_dot)
        - g2_Gamma * (w_dot + kappa * q_tilde_dot)
    )
    rates = [ca.sqrt(ca.dot(v, v)) for v in (I_d_dot, e["I_d"], q_dot)]
    v = _voltage(ctl, P, e, I_meas, I_d_dot, q_dot, rates)
    return _law_output(e, v)


def _law_output(e, v) -> dict[str, Any]:
    state = dict(e["state"])
    state["delta_hat_step"] = v["delta_hat_step"]
    return {
        "u": v["u"],
        "I_d": e["I_d"],
        "alpha_hat": e["alpha"],
        "delta_hat": e["delta"],
        "state": state,
    }


def _ct_law(ctl, S, P, q_meas, I_meas, q_dot, traj, first) -> dict[str, Any]:
    """Computed torque on the true model: τ_d = rnea(q, q̇, q̈d − Kd q̃̇ − Kp q̃), I_d = τ_d/K_N,
    u = R I_d + Ke q̇ + Lω_c(I_d − I) (true values, q̇ measured)."""
    from rledctl.sim.compiled import _snapped  # the plant's model snapping, shared
    from rledctl.symbolic.regressor import full_parameters
    from rledctl.symbolic.rnea import build_symbolic_rnea

    n = ctl.n
    sym = build_symbolic_rnea(_snapped(ctl.model))
    theta = full_parameters(ctl.model, np.asarray(ctl.model.armature, float))
    rnea = ca.Function("rledctl_cl_rnea", [sym.q, sym.v, sym.a, sym.theta], [sym.tau])
    Kp, Kd = P.add("Kp", ctl.Kp), P.add("Kd", ctl.Kd)
    KN, R, Ke = (P.add("ct_" + k, getattr(ctl, "_" + k)) for k in ("KN", "R", "Ke"))
    L_wc = P.add("L_wc", ctl._L_wc)
    q_tilde = q_meas - traj["q_d"]
    q_tilde_dot = q_dot - traj["qd_dot"]
    a = traj["qd_ddot"] - Kd * q_tilde_dot - Kp * q_tilde
    tau_d = rnea(q_meas, q_dot, a, ca.DM(theta))
    I_d = tau_d / KN
    u = R * I_d + Ke * q_dot + L_wc * (I_d - I_meas)
    if ctl.saturate_voltage:
        u_max = P.add("u_max", np.broadcast_to(ctl._u_max, (n,)))
        u = _clip(u, -u_max, u_max)
    empty = ca.SX(0, 1)
    return {"u": u, "I_d": I_d, "alpha_hat": empty, "delta_hat": empty, "state": {}}


# --------------------------------------------------------------------------- helpers


def _clip(x, lo, hi):
    """min(max(x, lo), hi) as NumPy's np.minimum(np.maximum(...)) (NaN stays NaN), inline in
    the C (fmin/fmax are libm calls)."""
    y = ca.if_else(x < lo, lo, x)
    return ca.if_else(y > hi, hi, y)
