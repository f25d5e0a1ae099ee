"""The findings of ``rledctl check`` for the redesign (``hybrid``/``hybrid_fixed``): the
``gains: auto`` design, Theorem 1), Π membership, δ coverage, the current loop's resolution and
boundary layer, the linearised sampled-data stability and the initial-current estimate."""

from __future__ import annotations

import math

import numpy as np

from rledctl.control.hybrid import HybridAdaptiveRobust, theorem_conditions
from rledctl.sim.scenario import Setup
from rledctl.studies.check_report import Finding, _complex, _s, _show, _vec
from rledctl.studies.stability import sampled_data_eigenvalues

__all__ = ["RESOLUTION_FRACTION"]


RESOLUTION_FRACTION = 0.25  # warn when ρTs/L exceeds this fraction of the typical current


def _hybrid_findings(setup: Setup, ctrl: HybridAdaptiveRobust, points: int) -> list[Finding]:
    gains, reg, act = ctrl.gains, setup.regressor, setup.actuators
    n, Ts = setup.robot.n, setup.settings.Ts
    out = [_gain_design_finding(setup, gains)]
    # Theorem 1)
    cond = theorem_conditions(gains)["conditions"]
    c1 = cond[0]
    out.append(
        Finding(
            "theorem_gamma",
            "pass" if c1["holds"] else "warn",
            c1["lhs"],
            c1["rhs"],
            c1["message"] + "; condition 2) (P, Q > 0, eq. (21)) needs [16]'s A: not checked",
        )
    )
    # Π of eq. (11)
    lo, hi, alpha0 = ctrl.theta_min, ctrl.theta_max, ctrl.alpha_hat0
    alpha_true = np.asarray(reg.alpha_ak(setup.plant.model, act), float)
    out.append(_in_box("alpha_hat0_in_pi", "α̂(0)", alpha0, lo, hi, reg.parameter_names))
    out.append(
        _in_box(
            "alpha_true_in_pi",
            "true α_ak (plant model, true K_N, J)",
            alpha_true,
            lo,
            hi,
            reg.parameter_names,
            alpha0,
        )
    )
    out.append(_delta_finding(act, gains))
    # the current along the trajectory at q = q_d (w = 0, so İ_p = 0): in steady state
    # I_d ≈ I = K_N⁻¹(Φa α_a + τ_f(q̇_d)), what the true plant needs (eqs. (1), (4), (5))
    T = setup.settings.duration
    t_grid = np.linspace(0.0, T, 401)
    q_d, qd_dot, qd_ddot, _ = setup.trajectory.evaluate(t_grid)
    I_ff = np.einsum("kip,p->ki", reg.phi_a(q_d, qd_dot, qd_ddot), alpha_true)  # (N, n) [A]
    I_ff = I_ff + setup.plant.friction(qd_dot) / np.asarray(act.KN, float)
    d1, d2, d3 = np.asarray(gains.delta_hat0, float)
    rho = d2 * np.linalg.norm(I_ff, axis=1) + d3 * np.linalg.norm(qd_dot, axis=1)  # [V]
    out += _current_findings(act, gains, Ts, rho, I_ff, t_grid)
    # linearised sampled-data stability
    t_pts = np.linspace(0.0, T, points)
    rho_pts = np.interp(t_pts, t_grid, rho)
    out += _stability_findings(setup, ctrl, alpha_true, t_pts, rho_pts)
    out.append(_peak_finding(setup, gains, n))
    return out


def _gain_design_finding(setup: Setup, gains) -> Finding:
    """The ``gains: auto`` design (control/gain_design.py) against the gains used: each
    gain it would change, with its value, the given one and the design's formula."""
    from rledctl.control.gain_design import DESIGNED, design_gains

    s = setup.settings
    d = design_gains(
        setup.regressor, setup.robot, setup.actuators, setup.trajectory, s.Ts, duration=s.duration
    )
    used = gains.to_dict()
    used["gamma_sq"] = gains.gamma_sq
    changes = []
    for name in DESIGNED:
        a, b = d.gains[name], used.get(name)
        if name == "Gamma":
            b = gains.Gamma_diagonal(setup.robot.n).tolist()
        same = (
            a == b
            if isinstance(a, (str, bool))
            else np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-6, atol=0)
        )
        if not same:
            changes.append(
                f"{name}: given {_show(b)}, auto {_show(a)} ({d.explanations[name].formula})"
            )
    if not changes:
        msg = "the gains are those of gains: auto (docs/gain_design.md)"
    else:
        msg = f"gains: auto would change {len(changes)} gain(s): " + "; ".join(changes)
    if d.warnings:
        msg += "; design notes: " + "; ".join(d.warnings)
    return Finding("gain_design", "pass", len(changes), 0, msg, {"design": d.to_dict()})


def _in_box(key, what, alpha, lo, hi, names, alpha0=None) -> Finding:
    """Is α inside Π = [θ_min, θ_max] of eq. (11)? Names the component nearest a bound."""
    width = np.where(hi > lo, hi - lo, 1.0)
    margin = np.minimum(alpha - lo, hi - alpha) / width  # 0.5: centre, < 0: outside
    i = int(np.argmin(margin))
    inside = bool(np.all((alpha >= lo) & (alpha <= hi)))
    rel = ""
    if alpha0 is not None and alpha0[i] != 0.0:
        rel = f", {alpha[i] / alpha0[i]:.3g} × α̂(0)"
    where = "inside" if inside else "OUTSIDE"
    msg = (
        f"{what} {'∈' if inside else '∉'} Π: {int(np.sum(margin >= 0))}/{alpha.size} inside; "
        f"nearest a bound: [{i}] '{names[i]}' = {alpha[i]:.4g}{rel}, Π = [{lo[i]:.4g}, "
        f"{hi[i]:.4g}] ({where}, margin {margin[i]:+.2f} of the width)"
    )
    if not inside and alpha0 is not None:
        msg += ": the theorem assumes α_ak ∈ Π (widen Π or fix α̂(0))"
    return Finding(key, "pass" if inside else "warn", float(margin[i]), 0.0, msg, {"alpha": alpha})


def _delta_finding(act, gains) -> Finding:
    """δ of eq. (16) against the true deviations max|L−L0|, max|R−R0|, max|Ke−Ke0|."""
    dev, delta = act.true_deviation(), np.asarray(act.delta, float)
    dh0 = np.asarray(gains.delta_hat0, float)
    ratio = np.where(delta > 0, dev / np.where(delta > 0, delta, 1.0), np.where(dev > 0, np.inf, 0))
    names, units = ("L", "R", "Ke"), ("H", "Ω", "V·s/rad")
    parts = [
        f"max|{nm}−{nm}0| = {d:.3g} {'≤' if r <= 1 else '>'} δ{k + 1} = {b:.3g} {u}"
        for k, (nm, u, d, b, r) in enumerate(zip(names, units, dev, delta, ratio, strict=True))
    ]
    covered = bool(np.all(ratio <= 1.0))
    below = [f"δ̂{k + 1}" for k in range(3) if dh0[k] < delta[k]]
    note = f"δ̂(0) = ({', '.join(f'{x:.3g}' for x in dh0)}) vs δ: " + (
        f"{', '.join(below)}(0) below δ (η grows them)" if below else "δ̂(0) ≥ δ"
    )
    msg = "; ".join(parts) + f"; {note}"
    if not covered:
        msg += ": eq. (16) does not hold, the robust term of (17) may be too weak"
    return Finding("delta_bounds", "pass" if covered else "warn", float(np.max(ratio)), 1.0, msg)


def _current_findings(act, gains, Ts, rho, I_ff, t_grid) -> list[Finding]:
    """ρTs/L per sample against the typical current; ε ≥ ρTs/(2L) with a boundary layer."""
    L = np.asarray(act.L, float)
    rho_max = float(np.max(rho))
    step = rho_max * Ts / float(np.min(L))  # [A] per sample
    I_typ = float(np.max(np.abs(I_ff)))
    limit = np.asarray(act.voltage_limit, float) / np.asarray(act.R, float)
    rated = (
        f", stall current at the voltage limit {_vec(limit)} A"
        if np.all(np.isfinite(limit))
        else ""
    )
    bound = RESOLUTION_FRACTION * I_typ
    level = "warn" if I_typ > 0 and step > bound else "pass"
    msg = (
        f"ρ = δ̂(0)·(‖İ_p‖, ‖I_d‖, ‖q̇_d‖) ≤ {rho_max:.3g} V along q = q_d "
        f"(İ_p = 0 there); sgn moves I by ρTs/L = {step:.3g} A per sample against the "
        f"trajectory's current |I| ≤ {I_typ:.3g} A{rated} (warn above {RESOLUTION_FRACTION:g}×)"
    )
    out = [
        Finding("current_resolution", level, step, bound, msg, {"rho_max": rho_max, "I_typ": I_typ})
    ]
    eps = gains.boundary_layer
    need = rho_max * Ts / (2.0 * float(np.min(L)))
    if eps is None:
        msg = (
            f"sgn(Ĩ) (no boundary layer): chatter ≈ ±{need:.3g} A; a boundary layer would need "
            f"ε ≥ ρTs/(2L) = {need:.3g} A"
        )
        out.append(Finding("boundary_layer", "pass", None, need, msg))
    else:
        k_gain = rho_max / eps
        ok = eps >= need
        msg = (
            f"ε = {eps:g} A {'≥' if ok else '<'} ρTs/(2L) = {need:.3g} A; equivalent gain "
            f"ρ/ε = {k_gain:.3g} Ω, (ρ/ε)·Ts/L = {k_gain * Ts / float(np.min(L)):.3g} (< 2 needed)"
        )
        if not ok:
            msg += ": the boundary-layer current loop is unstable in discrete time"
        out.append(Finding("boundary_layer", "pass" if ok else "warn", eps, need, msg))
    return out


def _peak_finding(setup: Setup, gains, n: int) -> Finding:
    """The paper's I_d(0) estimate: γ²Γ(γ²+κ)|q̃(0)| (w̄(0) = 0) or γ²Γκ|q̃(0)| (w(0) = 0)."""
    g2, kappa = gains.gamma_sq, gains.kappa
    Gamma = gains.Gamma_diagonal(n)
    q_tilde0 = setup.q0 - setup.trajectory.evaluate(0.0)[0]
    if gains.w_bar0 == "zero":
        est, form = g2 * Gamma * (g2 + kappa) * np.abs(q_tilde0), "γ²Γ(γ²+κ)|q̃(0)| (w̄(0) = 0)"
    else:
        est, form = g2 * Gamma * kappa * np.abs(q_tilde0), "γ²Γκ|q̃(0)| (w(0) = 0)"
    peak = float(np.max(est))
    limit = np.asarray(setup.actuators.voltage_limit, float) / np.asarray(setup.actuators.R)
    max_current = setup.settings.max_current
    rating = (
        f"the supply drives at most U/R = {_vec(limit)} A"
        if np.all(np.isfinite(limit))
        else "no voltage limit or current rating given"
    )
    ratings = np.asarray(setup.actuators.current_limit, float)
    if np.any(np.isfinite(ratings)):
        rating += f"; current_limit {_vec(ratings)} A"
    over = [
        setup.robot.joint_names[i] for i in np.flatnonzero(np.isfinite(ratings) & (est > ratings))
    ]
    level = "warn" if peak > max_current or over else "pass"
    msg = (
        f"{form} = {_vec(est)} A at t = 0; {rating}; divergence limit "
        f"max_current = {max_current:g} A"
    )
    if peak > max_current:
        msg += ": the run would stop as diverged"
    elif over:
        msg += (
            f": above the current rating of {', '.join(over)} (a smaller initial error q̃(0), "
            "a smaller Γ or γ lower the start-up current)"
        )
    return Finding("peak_current", level, peak, max_current, msg)


# --------------------------------------------------------------------------- stability


def _stability_findings(setup, ctrl, alpha_true, t_pts, rho_pts) -> list[Finding]:
    """The eigenvalues of ``sampled_data_eigenvalues`` as findings."""
    Ts = setup.settings.Ts
    L = np.asarray(setup.actuators.L, float)
    eps = ctrl.gains.boundary_layer
    results = sampled_data_eigenvalues(setup, ctrl, alpha_true, t_pts, rho_pts)
    k_text = (
        "sgn → k = L/Ts = " + _vec(L / Ts) + " Ω"
        if eps is None
        else f"sat(Ĩ/ε) → k = ρ_j/ε = {np.min(rho_pts) / eps:.3g}…{np.max(rho_pts) / eps:.3g} Ω"
    )
    worst0 = max(results["electrics_k0"], key=lambda r: r["max_abs_z"])
    extra = (
        f"; robust term omitted (k = 0): max|z| = {worst0['max_abs_z']:.7g}"
        f" ({_mode(worst0['z_worst'], Ts)})"
    )
    return [
        _stability_finding(
            "stability_perfect_current",
            "perfect current tracking (I = I_d held over Ts)",
            results["perfect_current"],
            Ts,
            "",
        ),
        _stability_finding(
            "stability_electrics", f"motor electrics, {k_text}", results["electrics"], Ts, extra
        ),
    ]


def _stability_finding(key, what, res, Ts, extra) -> Finding:
    worst = max(res, key=lambda r: r["max_abs_z"])
    zmax = worst["max_abs_z"]
    pairs = [r for r in res if r["fast_pair"] is not None]
    fast = max(pairs, key=lambda r: abs(r["fast_pair"])) if pairs else None
    omegas = [abs(np.log(r["fast_pair"]).imag) / Ts for r in pairs]
    stable = zmax < 1.0
    units = sorted({r["unit"] for r in res})
    head = (
        f"{what}: max|z| = {zmax:.7g} < 1 at all {len(res)} static points"
        if stable
        else f"unstable at Ts = {Ts:g} s: {what}: max|z| = {zmax:.7g} ≥ 1"
    )
    msg = (
        f"{head} (worst t = {worst['t']:.3g} s, q* = {_vec(worst['q'])} rad: "
        f"{_mode(worst['z_worst'], Ts)})"
    )
    if fast is not None:
        z = fast["fast_pair"]
        msg += (
            f"; fast pair {_mode(z, Ts)} (|z| = {abs(z):.7g} at t = {fast['t']:.3g} s; "
            f"ω = {min(omegas):.4g}…{max(omegas):.4g} rad/s over the points)"
        )
    msg += (
        f"; {'/'.join(str(u) for u in units)} unit eigenvalues excluded per point (α̂ directions "
        "a static point does not excite; δ̂ left out: neutral at Ĩ = 0)" + extra
    )
    details = {
        "points": [
            {
                "t": r["t"],
                "q_star": r["q"],
                "max_abs_z": r["max_abs_z"],
                "z_worst": _complex(r["z_worst"]),
                "s_worst": _complex(np.log(complex(r["z_worst"])) / Ts),
                "fast_pair_s": None
                if r["fast_pair"] is None
                else _complex(np.log(r["fast_pair"]) / Ts),
                "unit_eigenvalues": r["unit"],
                "equilibrium_residual": r["residual"],
            }
            for r in res
        ]
    }
    return Finding(key, "pass" if stable else "fail", zmax, 1.0, msg, details)


def _mode(z: complex, Ts: float) -> str:
    """A mode of the sampled loop: s = ln z / Ts [1/s], or the sign-alternating z < 0."""
    z = complex(z)
    if z.imag == 0.0 and z.real < 0.0:
        return (
            f"z = {z.real:.5g}, a sign-alternating mode (ln|z|/Ts = {math.log(-z.real) / Ts:+.4g})"
        )
    if z == 0:
        return "z = 0"
    return f"s = {_s(np.log(z) / Ts)} 1/s"
