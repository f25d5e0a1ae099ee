"""``rledctl check SCENARIO``: what can be learnt about a scenario before simulating it.

:func:`check_scenario` builds the scenario (a bad file raises its one-line
:class:`~rledctl.errors.ConfigError`) and returns a :class:`CheckReport` of
:class:`Finding` s, each ``pass``, ``warn`` or ``fail`` with its numbers:

- ``build``: robot, actuators, trajectory within the joint limits;
- ``theorem_gamma``: Theorem 1) γ ≥ max{1, κ} (a warning: sufficient, not necessary);
- ``alpha_hat0_in_pi``, ``alpha_true_in_pi``: α̂(0) ∈ Π and the true α_ak of eq. (5)
  (plant model with its payload/scaling, true K_N and J) ∈ Π, as the theorem assumes;
- ``delta_bounds``: the δ of eq. (16) cover the true deviations; δ̂(0) against δ;
- ``current_resolution``, ``boundary_layer``: ρ·Ts/L per sample, ε ≥ ρTs/(2L)
  (DESIGN.md, "Discrete-time realisation"), ρ = δ̂(0)·(‖İ_p‖, ‖I_d‖, ‖q̇_d‖) of eq. (17);
- ``electrical_time_constant``, ``rk4_substep``: Ts against L/R, the plant substep
  against RK4's stability region;
- ``stability_perfect_current``, ``stability_electrics``: eigenvalues of the sampled
  closed loop linearised at Ts (method below);
- ``peak_current``: the paper's initial-current estimate against the ratings.

For controllers other than ``hybrid``/``hybrid_fixed`` only ``build`` and the Ts/L/R
findings apply; ``hybrid_analysis`` says so.

Linearisation (``stability_*``). At ``points`` times t_j evenly spread over the run,
the loop is linearised about the *static* point q* = q_d(t_j) with the controller's
trajectory frozen at q_d ≡ q*, q̇_d = q̈_d = 0 (as in robots/two_link/README.md). This
is an exact equilibrium of the sampled loop: q̇ = 0, I* = Φa(q*, 0, 0) α_ak (the true
gravity current, K_N I* = G(q*)), q̃ = 0, w̄ = 0, α̂ = α_ak (in the interior of Π: the
projection is inactive). The speed-dependent terms of the moving trajectory (B(q, q̇_d),
K_e q̇_d, the q̇_d, q̈_d columns of Φa) are left out; they are small against the fast
mode and a moving "equilibrium" would be only approximate. The one-sample map
(controller ``step`` at t_k, u held, plant RK4 over Ts with the scenario's substeps,
``step`` at t_k+1) is differentiated by central differences on the actual Python
plant (Pinocchio ABA) and controller code. Two models:

(a) perfect current tracking: I = I_d,k held over Ts; state (q, q̇, w̄, α̂);
(b) motor electrics (2) with the robust term of (17) replaced by a linear gain,
    u = L0 İ_p + R0 I_d + v_eq − k (I − I_d); state (q, q̇, I, w̄, α̂). v_eq = (R − R0) I*
    is the relay's equivalent control at the equilibrium (a constant: no effect on the
    Jacobian). With a boundary layer ε, k = ρ_j/ε (its slope, ρ_j along the trajectory at
    t_j). With sgn, k_i = L_i/Ts: in discrete time a relay with enough amplitude ρ flips
    Ĩ's sign every sample, so the mean current follows I_d within about one sample — a
    deadbeat gain, the middle of the sampled current loop's stable range 0 < k < 2L/Ts.
    (The describing function at the chatter amplitude ρTs/(2L), 8L/(πTs), lies beyond
    that range and is no small-signal gain.) The same model with k = 0 (robust term
    omitted) is reported alongside.

α̂ enters the map only through Φa(q*, 0, 0) α̂ and Φa(q*, 0, 0)ᵀ z at first order, so
the α̂ directions in the null space of Φa(q*, 0, 0) are exact unit eigenvalues
(parameter directions a static point does not excite); they are removed analytically
(all p of them when σ = 0), δ̂ is neutral at Ĩ = 0 and left out, and any remaining
|z − 1| < 1e-9 is excluded too. Reported: max |z| over the other eigenvalues (PASS if
< 1 at every point, FAIL "unstable at Ts = …" otherwise), s = ln z / Ts of that mode
and of the "fast pair", the fastest lightly damped oscillatory pair (:func:`_fast_pair`).
The excited α̂ directions are kept: the Δq̃ part of the update (9) makes Φa α̂ carry
−σΦaΦaᵀq̃, an extra stiffness that dominates γ²Γ(γ²+κ) when σ is large. The
linearisation cannot see the relay's slew limit ρ/L (a large transient may still
chatter or cycle), nor the voltage saturation.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from rledctl.config import Scenario, Setup, load_scenario
from rledctl.control.hybrid import HybridAdaptiveRobust, theorem_conditions
from rledctl.results import jsonable
from rledctl.trajectory import Trajectory

__all__ = ["CheckReport", "Finding", "check_scenario"]

LEVELS = ("pass", "warn", "fail")
UNIT_TOL = 1e-9  # |z − 1| below this: an unexcited direction, excluded
RESOLUTION_FRACTION = 0.25  # warn when ρTs/L exceeds this fraction of the typical current
RK4_REAL_LIMIT = 2.785  # RK4 is stable for real λh ∈ [−2.785, 0]


@dataclass(frozen=True)
class Finding:
    """One checked item: ``level`` is ``"pass"``, ``"warn"`` or ``"fail"``.

    ``value`` and ``bound`` are the compared numbers (units in ``message``; None if the
    item has none); ``details`` holds further numbers for ``--json``.
    """

    name: str
    level: str
    value: Any
    bound: Any
    message: str
    details: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.level not in LEVELS:
            raise ValueError(f"Finding.level must be one of {LEVELS}, got {self.level!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able fields (arrays as lists, non-finite numbers as strings)."""
        return jsonable(
            {
                "name": self.name,
                "level": self.level,
                "value": self.value,
                "bound": self.bound,
                "message": self.message,
                "details": self.details,
            }
        )


@dataclass
class CheckReport:
    """The findings of :func:`check_scenario`; ``ok`` is True when none is ``"fail"``."""

    scenario: str
    path: str | None
    controller: str
    findings: list[Finding]
    wall_time_s: float = 0.0

    @property
    def ok(self) -> bool:
        return all(f.level != "fail" for f in self.findings)

    def counts(self) -> dict[str, int]:
        """Number of findings per level."""
        return {lv: sum(f.level == lv for f in self.findings) for lv in LEVELS}

    def finding(self, name: str) -> Finding:
        """The finding called ``name`` (KeyError if absent)."""
        for f in self.findings:
            if f.name == name:
                return f
        raise KeyError(f"no finding '{name}' (have: {', '.join(f.name for f in self.findings)})")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able report: scenario, controller, ok, counts and every finding."""
        return jsonable(
            {
                "scenario": self.scenario,
                "path": self.path,
                "controller": self.controller,
                "ok": self.ok,
                "counts": self.counts(),
                "wall_time_s": self.wall_time_s,
                "findings": [f.to_dict() for f in self.findings],
            }
        )

    def format(self) -> str:
        """Human-readable text: a header, one line per finding, a summary line."""
        where = f" ({self.path})" if self.path else ""
        lines = [f"check {self.scenario}{where}, controller {self.controller}"]
        width = max((len(f.name) for f in self.findings), default=0)
        for f in self.findings:
            text = " ".join(f.message.split())  # one line, whatever the message holds
            lines.append(f"  {f.level.upper():4s}  {f.name.ljust(width)}  {text}")
        c = self.counts()
        verdict = "ok" if self.ok else "FAILED"
        lines.append(
            f"{verdict}: {c['pass']} pass, {c['warn']} warn, {c['fail']} fail "
            f"({self.wall_time_s:.2f} s)"
        )
        return "\n".join(lines)


def check_scenario(scenario_or_path: Scenario | str | Path, points: int = 12) -> CheckReport:
    """Check a scenario (object or YAML path) without simulating it.

    Args:
        scenario_or_path: a :class:`~rledctl.config.Scenario` or the path of its YAML.
        points: number of static points q_d(t_j) of the linearised stability check
            (t_j evenly spread over [0, duration]); keep it small for n = 7 arms.

    Returns:
        The :class:`CheckReport` (method and findings: module docstring).

    Raises:
        ConfigError: the scenario does not load or build (one line, for the CLI).
    """
    wall0 = time.perf_counter()
    scenario = (
        scenario_or_path
        if isinstance(scenario_or_path, Scenario)
        else load_scenario(scenario_or_path)
    )
    setup = scenario.build()
    name = scenario.spec.controller.name
    findings = [_build_finding(setup, name)]
    findings += _timing_findings(setup)
    ctrl = setup.controller
    if isinstance(ctrl, HybridAdaptiveRobust):
        findings += _hybrid_findings(setup, ctrl, max(1, int(points)))
    else:
        findings.append(
            Finding(
                "hybrid_analysis",
                "pass",
                None,
                None,
                f"controller '{name}': the theorem, Π, δ, current-loop and linearised "
                "stability checks are for hybrid/hybrid_fixed and do not apply",
            )
        )
    order = {
        n: i
        for i, n in enumerate(
            (
                "build",
                "theorem_gamma",
                "alpha_hat0_in_pi",
                "alpha_true_in_pi",
                "delta_bounds",
                "current_resolution",
                "boundary_layer",
                "electrical_time_constant",
                "rk4_substep",
                "stability_perfect_current",
                "stability_electrics",
                "peak_current",
            )
        )
    }
    findings.sort(key=lambda f: order.get(f.name, len(order)))
    return CheckReport(
        scenario=scenario.name,
        path=str(scenario.path) if scenario.path else None,
        controller=name,
        findings=findings,
        wall_time_s=time.perf_counter() - wall0,
    )


# --------------------------------------------------------------------------- findings


def _build_finding(setup: Setup, controller: str) -> Finding:
    """The scenario built: robot, actuators, trajectory inside the joint limits."""
    robot, traj, s = setup.robot, setup.trajectory, setup.settings
    b = traj.bounds(s.duration, samples=2001)
    msg = (
        f"{robot.name}: n = {robot.n} ({', '.join(robot.joint_names)}), actuators "
        f"{Path(setup.actuators.source).name}, controller {controller}, Ts = {s.Ts:g} s; "
        f"q_d within the joint limits over [0, {s.duration:g}] s; max|q̇_d| = "
        f"{_vec(b['qd_dot'])} rad/s, max|q̈_d| = {_vec(b['qd_ddot'])} rad/s², "
        f"max|q_d⁽³⁾| = {_vec(b['qd_dddot'])} rad/s³"
    )
    return Finding("build", "pass", robot.n, None, msg, {k: v for k, v in b.items()})


def _timing_findings(setup: Setup) -> list[Finding]:
    """Ts against min L/R of eq. (2); the RK4 substep against its stability region."""
    act, s, plant = setup.actuators, setup.settings, setup.plant
    tau_e = np.asarray(act.L) / np.asarray(act.R)  # electrical time constants [s]
    tmin = float(np.min(tau_e))
    ratio = s.Ts / tmin
    level = "pass" if ratio <= 1.0 else "warn"
    msg = (
        f"Ts = {s.Ts:g} s = {ratio:.3g} × min L/R = {tmin:.3g} s "
        f"({1 / ratio:.3g} samples per electrical time constant)"
    )
    if level == "warn":
        msg += ": the current is not resolved by the controller's samples"
    out = [Finding("electrical_time_constant", level, s.Ts, tmin, msg, {"L_over_R": tau_e})]

    substeps = s.substeps or max(1, math.ceil(s.Ts / plant.suggested_substep()))
    h = s.Ts / substeps
    q_star = setup.trajectory.evaluate(0.0)[0]
    lam = np.linalg.eigvals(_plant_jacobian(plant, q_star))
    lam_h = np.abs(lam) * h
    worst = float(np.max(lam_h))
    amp = np.abs(_rk4_amplification(lam * h))
    unstable = bool(np.any((amp > 1.0 + 1e-12) & (lam.real < 0.0)))
    if unstable or worst > RK4_REAL_LIMIT:
        level = "fail"
        note = ": beyond RK4's stability region, the simulated plant diverges numerically"
    elif worst > 0.5:
        level, note = "warn", ": stable but coarse (max|λ|h ≤ 0.5 resolves the fastest mode)"
    else:
        level, note = "pass", ""
    msg = (
        f"plant substep h = Ts/{substeps} = {h:.3g} s: max|λ|·h = {worst:.3g} for the open-loop "
        f"plant's fastest mode |λ| = {float(np.max(np.abs(lam))):.4g} 1/s at q_d(0) "
        f"(RK4 stable for |λh| ≤ {RK4_REAL_LIMIT} on the real axis){note}"
    )
    out.append(Finding("rk4_substep", level, worst, RK4_REAL_LIMIT, msg, {"substeps": substeps}))
    return out


def _hybrid_findings(setup: Setup, ctrl: HybridAdaptiveRobust, points: int) -> list[Finding]:
    gains, reg, act = ctrl.gains, setup.regressor, setup.actuators
    n, Ts = setup.robot.n, setup.settings.Ts
    out = []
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
    level = "warn" if peak > max_current else "pass"
    msg = (
        f"{form} = {_vec(est)} A at t = 0 (information); {rating}; divergence limit "
        f"max_current = {max_current:g} A"
    )
    if level == "warn":
        msg += ": the run would stop as diverged"
    return Finding("peak_current", level, peak, max_current, msg)


# --------------------------------------------------------------------------- stability


def _stability_findings(setup, ctrl, alpha_true, t_pts, rho_pts) -> list[Finding]:
    """Eigenvalues of the linearised one-sample map at static points, models (a) and (b)."""
    Ts = setup.settings.Ts
    act = setup.actuators
    L = np.asarray(act.L, float)
    eps = ctrl.gains.boundary_layer
    results: dict[str, list[dict]] = {"a": [], "b": [], "b0": []}
    for t, rho in zip(t_pts, rho_pts, strict=True):
        q_star = setup.trajectory.evaluate(float(t))[0]
        lin = _Linearisation(setup, ctrl, q_star, alpha_true)
        k = L / Ts if eps is None else np.full(L.size, rho / eps)
        for key, model, gain in (("a", "current", None), ("b", "electrics", k)):
            results[key].append({"t": float(t), "q": q_star, "k": gain, **lin.eig(model, gain)})
        results["b0"].append({"t": float(t), **lin.eig("electrics", np.zeros(L.size))})
    k_text = (
        "sgn → k = L/Ts = " + _vec(L / Ts) + " Ω"
        if eps is None
        else f"sat(Ĩ/ε) → k = ρ_j/ε = {np.min(rho_pts) / eps:.3g}…{np.max(rho_pts) / eps:.3g} Ω"
    )
    worst0 = max(results["b0"], key=lambda r: r["max_abs_z"])
    extra = (
        f"; robust term omitted (k = 0): max|z| = {worst0['max_abs_z']:.7g}"
        f" ({_mode(worst0['z_worst'], Ts)})"
    )
    return [
        _stability_finding(
            "stability_perfect_current",
            "perfect current tracking (I = I_d held over Ts)",
            results["a"],
            Ts,
            "",
        ),
        _stability_finding(
            "stability_electrics", f"motor electrics, {k_text}", results["b"], Ts, extra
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


class _Linearisation:
    """The sampled closed loop about the static point q* (module docstring), by finite differences.

    A shallow copy of the controller gets the frozen trajectory q_d ≡ q*, an unbounded Π
    (interior linearisation), no voltage saturation and δ̂ = 0 (the robust term is replaced
    by the explicit gain of model (b)); the scenario's controller is not touched.
    """

    def __init__(self, setup: Setup, ctrl: HybridAdaptiveRobust, q_star, alpha_true):
        self.plant, self.n = setup.plant, setup.robot.n
        s = setup.settings
        self.Ts = s.Ts
        self.substeps = s.substeps or max(1, math.ceil(s.Ts / self.plant.suggested_substep()))
        self.h = s.Ts / self.substeps
        c = copy.copy(ctrl)
        c.trajectory = _Hold(q_star)
        c.theta_min = np.full(ctrl.p, -np.inf)
        c.theta_max = np.full(ctrl.p, np.inf)
        c.gains = replace(ctrl.gains, saturate_voltage=False)
        c.state = None
        self.ctrl, self.q_star, self.alpha_star = c, np.asarray(q_star, float), alpha_true
        n = self.n
        phi = np.asarray(setup.regressor.phi_a(q_star, np.zeros(n), np.zeros(n)))
        self.I_star = phi @ alpha_true  # K_N I* = G(q*) of the plant [A]
        # excited α̂ directions: an orthonormal basis of range(Φa(q*, 0, 0)ᵀ)
        if ctrl.gains.sigma == 0.0:
            self.B = np.zeros((ctrl.p, 0))
        else:
            _, sv, Vt = np.linalg.svd(phi, full_matrices=False)
            r = int(np.sum(sv > 1e-10 * max(float(sv[0]) if sv.size else 0.0, 1e-300)))
            self.B = Vt[:r].T
        self.t0 = 1.0
        c.reset(self.t0, self.q_star, self.I_star)
        R = np.asarray(self.plant.actuators.R, float)
        self._u_star = self._control(
            self.q_star, self.I_star, np.zeros(n), np.zeros(self.B.shape[1])
        )
        self.v_eq = R * self.I_star - self._u_star  # relay's equivalent control [V]

    def eig(self, model: str, k: np.ndarray | None) -> dict[str, Any]:
        """max|z| (non-unit), that z, the fast pair z, unit-eigenvalue count, F(x*) − x*."""
        n, r = self.n, self.B.shape[1]
        electrics = model == "electrics"
        x0 = np.concatenate(
            [self.q_star, np.zeros(n)]
            + ([self.I_star] if electrics else [])
            + [np.zeros(n), np.zeros(r)]
        )
        scale = np.concatenate(
            [np.full(n, 1e-6), np.full(n, 1e-5)]
            + ([1e-5 * np.maximum(1.0, np.abs(self.I_star))] if electrics else [])
            + [np.full(n, 1e-6), np.full(r, 1e-6)]
        )

        def fmap(x: np.ndarray) -> np.ndarray:
            return self._map(x, electrics, k)

        residual = float(np.max(np.abs(fmap(x0) - x0)))
        jac = np.empty((x0.size, x0.size))
        for j in range(x0.size):
            xp, xm = x0.copy(), x0.copy()
            xp[j] += scale[j]
            xm[j] -= scale[j]
            jac[:, j] = (fmap(xp) - fmap(xm)) / (xp[j] - xm[j])
        z = np.linalg.eigvals(jac)
        unit = np.abs(z - 1.0) < UNIT_TOL
        zs = z[~unit]
        p = self.ctrl.p
        n_unit = int(np.sum(unit)) + (p - r)
        if zs.size == 0:
            return {
                "max_abs_z": 0.0,
                "z_worst": 0j,
                "fast_pair": None,
                "unit": n_unit,
                "residual": residual,
            }
        i = int(np.argmax(np.abs(zs)))
        fast = _fast_pair(zs, self.Ts)
        return {
            "max_abs_z": float(np.abs(zs[i])),
            "z_worst": complex(zs[i]),
            "fast_pair": fast,
            "unit": n_unit,
            "residual": residual,
        }

    # ------------------------------------------------------------------ helpers

    def _set_state(self, q, w_bar, c) -> None:
        s = self.ctrl.state
        s.t, s.k = self.t0, 1
        s.q_tilde_prev = q - self.q_star
        s.w_bar = np.array(w_bar, float)
        s.alpha_hat = self.alpha_star + self.B @ c
        s.delta_hat = np.zeros(3)
        s.delta_hat_step = np.zeros(3)

    def _control(self, q, I, w_bar, c) -> np.ndarray:
        """u_k of (17) with δ̂ = 0 (no robust term) at the state of sample k [V]."""
        self._set_state(q, w_bar, c)
        return np.array(self.ctrl.step(self.t0, q, I))

    def _map(self, x: np.ndarray, electrics: bool, k: np.ndarray | None) -> np.ndarray:
        """One sample: x_k → x_k+1, x = (q, q̇, [I,] w̄, c) with α̂ = α* + B c."""
        n = self.n
        q, v = x[:n], x[n : 2 * n]
        off = 3 * n if electrics else 2 * n
        I = x[2 * n : 3 * n] if electrics else None
        w_bar, c = x[off : off + n], x[off + n :]
        s = self.ctrl.state
        if electrics:
            u = self._control(q, I, w_bar, c) + self.v_eq - k * (I - s.I_d)
            xp = np.concatenate([q, v, I])
            for _ in range(self.substeps):
                xp = self.plant.rk4_step(xp, u, self.h)
            q1, v1, I1 = xp[:n], xp[n : 2 * n], xp[2 * n :]
        else:
            self._control(q, self.I_star, w_bar, c)
            I1 = s.I_d.copy()  # perfect current tracking: I = I_d,k held over Ts
            q1, v1 = _rk4_mechanical(self.plant, q, v, I1, self.h, self.substeps)
        self.ctrl.step(self.t0 + self.Ts, q1, I1)  # advances w̄ (8) and α̂ (9)–(11)
        parts = [q1, v1] + ([I1] if electrics else [])
        c1 = self.B.T @ (s.alpha_hat - self.alpha_star)
        return np.concatenate(parts + [s.w_bar, c1])


class _Hold(Trajectory):
    """q_d ≡ q* (n,) [rad], q̇_d = q̈_d = q_d⁽³⁾ = 0: the frozen trajectory of a static point."""

    def __init__(self, q_star: np.ndarray):
        self._q = np.asarray(q_star, float).copy()
        self.n = self._q.size

    def _evaluate(self, t):
        zeros = np.zeros((t.size, self.n))
        return (np.tile(self._q, (t.size, 1)), zeros, zeros.copy(), zeros.copy())


def _rk4_mechanical(plant, q, v, I, h, substeps):
    """Eq. (1) alone with the current I (n,) [A] held: ``substeps`` RK4 steps of h [s]."""
    u0 = np.zeros_like(I)

    def acc(qq, vv):
        return plant.dynamics(qq, vv, I, u0)[0]

    for _ in range(substeps):
        a1 = acc(q, v)
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
        a2 = acc(q2, v2)
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
        a3 = acc(q3, v3)
        q4, v4 = q + h * v3, v + h * a3
        a4 = acc(q4, v4)
        q, v = (
            q + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4),
            v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
        )
    return q, v


def _plant_jacobian(plant, q: np.ndarray) -> np.ndarray:
    """∂ẋ/∂x of eqs. (1)–(2) at rest at q with the gravity current, u = R I (3n, 3n)."""
    n = plant.n
    q_pin = plant.robot.to_pin_q(q)
    g = np.asarray(pin.computeGeneralizedGravity(plant.model, plant.model.createData(), q_pin))
    I0 = g / np.asarray(plant.actuators.KN, float)
    u = np.asarray(plant.actuators.R, float) * I0
    x0 = np.concatenate([q, np.zeros(n), I0])
    jac = np.empty((3 * n, 3 * n))
    for j in range(3 * n):
        d = 1e-6 * max(1.0, abs(x0[j]))
        xp, xm = x0.copy(), x0.copy()
        xp[j] += d
        xm[j] -= d
        jac[:, j] = (plant.state_derivative(xp, u) - plant.state_derivative(xm, u)) / (2 * d)
    return jac


def _fast_pair(z: np.ndarray, Ts: float) -> complex | None:
    """The "fast pair": of the oscillatory z (Im z > 0) with s = ln z / Ts below half the
    Nyquist frequency (|Im s| < π/(2Ts)) and lightly damped (ζ = −Re s/|s| < 0.5), the one
    of highest frequency; if none is, the least damped oscillatory z. None if z has no pair.
    """
    pairs = z[z.imag > 1e-12]
    if pairs.size == 0:
        return None
    s = np.log(pairs) / Ts
    zeta = -s.real / np.abs(s)
    light = (np.abs(s.imag) < np.pi / (2 * Ts)) & (zeta < 0.5)
    if np.any(light):
        cand = pairs[light]
        return complex(cand[int(np.argmax(np.abs(np.log(cand).imag)))])
    return complex(pairs[int(np.argmax(np.abs(pairs)))])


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


def _rk4_amplification(z: np.ndarray) -> np.ndarray:
    """RK4's stability function R(z) = 1 + z + z²/2 + z³/6 + z⁴/24."""
    return 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24


# --------------------------------------------------------------------------- formatting


def _vec(a) -> str:
    a = np.atleast_1d(np.asarray(a, float))
    a = np.where(np.abs(a) < 1e-12, 0.0, a)
    return "(" + ", ".join(f"{x:.3g}" for x in a) + ")" if a.size > 1 else f"{a[0]:.3g}"


def _s(s: complex) -> str:
    s = complex(s)
    if abs(s.imag) < 1e-9:
        return f"{s.real:+.4g}"
    return f"{s.real:+.4g} ± {abs(s.imag):.4g}j"


def _complex(s: complex) -> list[float]:
    return [float(complex(s).real), float(complex(s).imag)]
