"""``rledctl check SCENARIO``: what can be learnt about a scenario before simulating it.

:func:`check_scenario` builds the scenario (a bad file raises its one-line
:class:`~rledctl.errors.ConfigError`) and returns a :class:`CheckReport` of
:class:`Finding` s, each ``pass``, ``warn`` or ``fail`` with its numbers:

- ``build``: robot, actuators, trajectory within the joint limits;
- ``holding``: every motor holds the arm against gravity within its voltage limit (fail
  naming the joint along q_d, warn elsewhere in the range);
- ``urdf_limits``: q̇_d against the URDF's velocity limits and the joint torques the run
  needs along q_d (the true plant's D q̈_d + B q̇_d + G + friction) against its effort
  limits (warn naming the joint);
- ``plant_friction``: the friction the plant simulates (the URDF's ``<dynamics>`` by default),
  its origin, and the URDF's values when they were dropped;
- ``gain_design``: the gains ``gains: auto`` would choose, each gain it would change
  (value given, value designed, formula: docs/gain_design.md);
- ``theorem_gamma``: Theorem 1) γ ≥ max{1, κ} (a warning: sufficient, not necessary);
- ``alpha_hat0_in_pi``, ``alpha_true_in_pi``: α̂(0) ∈ Π and the true α_ak of eq. (5)
  (plant model with its payload/scaling, true K_N and J) ∈ Π, as the theorem assumes;
  ``alpha_declared_in_pi`` (with an ``uncertainty`` section): the same at every vertex of the
  declared set of plants (:mod:`rledctl.sim.uncertainty`);
- ``delta_bounds``: the δ of eq. (16) cover the true deviations; δ̂(0) against δ;
- ``friction_error``: the static error the plant's friction leaves (what the law's friction
  columns do not compensate, over the loop's static stiffness) against the accuracy goal;
- ``current_resolution``, ``boundary_layer``: ρ·Ts/L per sample, ε ≥ ρTs/(2L)
  (DESIGN.md, "Discrete-time realisation"), ρ = δ̂(0)·(‖İ_p‖, ‖I_d‖, ‖q̇_d‖) of eq. (17);
- ``electrical_time_constant``, ``rk4_substep``: Ts against L/R, the plant substep
  against RK4's stability region;
- ``stability_perfect_current``, ``stability_electrics``: eigenvalues of the sampled
  closed loop linearised at Ts (method: :mod:`rledctl.studies.stability`, the exact CasADi
  trace of the law and the plant): for the redesign's family (hybrid, hybrid_fixed, su1995)
  models (a) and (b), for any other law (computed torque, a user's) ``stability_electrics``
  from its own trace — or "not analysed: <why>" (warn) where the loop has no equilibrium
  near q_d or no trace, never a pass;
- ``start_up``: without a voltage saturation that holds the current, the run's own start-up
  simulated exactly (the compiled loop, :func:`start_up_finding`): the large-signal runaway
  of the relay and its adaptation (18)–(20) the linearisation cannot see — fail when it
  diverges, the window ended by a stopping rule (docs/gain_design.md, "Start-up runaways");
- ``peak_current``: the paper's initial-current estimate against the ratings.

For controllers other than ``hybrid``/``hybrid_fixed`` the theorem, Π, δ and current-loop
findings are not run; ``hybrid_analysis`` says "not analysed" (warn). What predicts divergence
(:func:`divergence_findings`) is one function for :func:`check_scenario` and
:func:`quick_check`, at the same :data:`POINTS`.

The module reads top to bottom: the record (:class:`Finding`, :class:`CheckReport` and their
formatting), the findings of every controller (build, holding, URDF limits, timing, the plant
step's accuracy), those of the redesign (gain design, theorem, Π, δ, current loop, stability,
peak current), then :func:`check_scenario` and :func:`quick_check`, which collect them.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from rledctl.cache import analysis
from rledctl.control.gains import theorem_conditions
from rledctl.control.hybrid import EmbeddedCurrentLaw, HybridAdaptiveRobust
from rledctl.formats import format_value, jsonable
from rledctl.interrupt import phase
from rledctl.sim.loop import substeps_for
from rledctl.sim.run import as_setup
from rledctl.sim.scenario import Scenario, load_scenario
from rledctl.sim.system import Setup
from rledctl.studies.stability import (
    RELAY_GAINS,
    linearize,
    relay_amplitude,
    sampled_data_eigenvalues,
)

__all__ = [
    "LEVELS",
    "CheckReport",
    "Finding",
    "RK4_REAL_LIMIT",
    "RESOLUTION_FRACTION",
    "ACCURACY_GOAL",
    "accuracy_warning",
    "check_scenario",
    "POINTS",
    "divergence_findings",
    "friction_error_finding",
    "holding_warning",
    "quick_check",
    "start_up_finding",
    "supply_holds_current",
]


LEVELS = ("pass", "warn", "fail")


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


def _show(x) -> str:
    if isinstance(x, (str, bool)) or x is None:
        return str(x)
    return _vec(x)


def _vec(a) -> str:
    return format_value(np.asarray(a, float), 3, zero_below=1e-12)


def _s(s: complex) -> str:
    s = complex(s)
    if abs(s.imag) < 1e-9:
        return f"{s.real:+.4g}"
    return f"{s.real:+.4g} ± {abs(s.imag):.4g}j"


def _complex(s: complex) -> list[float]:
    return [float(complex(s).real), float(complex(s).imag)]


RK4_REAL_LIMIT = 2.785  # RK4 is stable for real λh ∈ [−2.785, 0]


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
    """Ts against min L/R of eq. (2); the plant step against its integrator's stability region."""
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

    substeps = substeps_for(s, plant)
    h = s.Ts / substeps
    q_star = setup.trajectory.evaluate(0.0)[0]
    # the exponential RK4 integrates the electromechanics A of its joint groups exactly: what
    # its stages see, and what limits the step, is the rest J − A of the Jacobian
    integrator = setup.integrator
    A = integrator.plant_linear_part(plant, setup.q0)
    lam = np.linalg.eigvals(_plant_jacobian(plant, q_star) - A)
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
        f"plant step h = Ts/{substeps} = {h:.3g} s (exponential RK4, the electromechanics "
        f"exact{_groups(integrator.groups, plant.robot.joint_names)}): max|λ|·h = {worst:.3g} "
        f"for the fastest open-loop mode of the rest, |λ| = {float(np.max(np.abs(lam))):.4g} "
        f"1/s at q_d(0) "
        f"(RK4 stable for |λh| ≤ {RK4_REAL_LIMIT} on the real axis){note}"
    )
    out.append(Finding("rk4_substep", level, worst, RK4_REAL_LIMIT, msg, {"substeps": substeps}))
    return out


def _accuracy_finding(setup: Setup) -> Finding:
    """The plant step's error over the start-up against a fine-step RK4 (:func:`~rledctl.
    studies.accuracy.accuracy_probe`): ``warn`` naming the substeps that would meet the
    tolerance when the scenario's do not (the simulation, not the controller, is off)."""
    from rledctl.sim.integrator import I_TOLERANCE, Q_TOLERANCE
    from rledctl.studies.accuracy import accuracy_probe
    from rledctl.studies.stability import without_coulomb

    # Coulomb friction switches within a step where q̇ crosses zero (its tanh spans 2ε_f):
    # any fixed step resolves such a crossing only to ~c·h²/M, whatever the substeps, so the
    # integrator is judged on the plant without it and the switching's error is reported
    smooth = without_coulomb(setup)
    try:
        probe = accuracy_probe(smooth)
        switching = accuracy_probe(setup)["error"] if smooth is not setup else None
    except RuntimeError as exc:  # the start-up itself diverged: the stability findings say why
        return Finding("integration_accuracy", "warn", None, None, f"not measured: {exc}")
    e, m = probe["error"], probe["error"]["substeps"]
    without = " (the plant without its Coulomb friction)" if switching is not None else ""
    msg = (
        f"plant integration over the first {1e3 * probe['duration']:.3g} ms at Ts/{m}{without}: "
        f"max|Δq| = {e['q']:.2g} rad, max|ΔI| = {e['I']:.2g} A against RK4 at "
        f"Ts/{e['reference_substeps']} (tolerance {Q_TOLERANCE:g} rad, {I_TOLERANCE:g} A)"
    )
    if switching is not None:
        msg += (
            f"; with it max|Δq| = {switching['q']:.2g} rad, max|ΔI| = {switching['I']:.2g} A "
            "(its switching where q̇ crosses 0, resolved by no fixed step: docs/friction.md)"
        )
    if probe["within"]:
        level = "pass"
    elif probe["suggested_substeps"] is not None:
        level, k = "warn", probe["suggested_substeps"]
        s = probe["suggested_error"]
        msg += (
            f": set simulation.substeps: {k} ({s['q']:.2g} rad, {s['I']:.2g} A; "
            f"{4 * k} ABAs per sample instead of {4 * m})"
        )
    else:
        level = "warn"
        msg += ": not met with up to 8 substeps; lower Ts"
    details = {
        "error": e,
        "coulomb_switching_error": switching,
        "within": probe["within"],
        "suggested_substeps": probe["suggested_substeps"],
        "suggested_error": probe["suggested_error"],
    }
    return Finding("integration_accuracy", level, e["I"], I_TOLERANCE, msg, details)


def _holding_finding(setup: Setup) -> Finding:
    """Can every motor hold the arm against gravity within its voltage limit (eqs. (1)–(2)
    at rest), along q_d and over the joint ranges? ``fail`` naming the joint if not."""
    from rledctl.studies.sizing import holding_problems

    q_traj = setup.trajectory.evaluate(np.linspace(0.0, setup.settings.duration, 101))[0]
    along = holding_problems(setup.robot, setup.actuators, q_traj)
    if along:
        return Finding("holding", "fail", len(along), 0, "along q_d: " + "; ".join(along))
    anywhere = holding_problems(setup.robot, setup.actuators)
    if anywhere:
        msg = "along q_d every motor holds the arm; elsewhere in the range: " + "; ".join(anywhere)
        return Finding("holding", "warn", len(anywhere), 0, msg)
    limit = np.asarray(setup.actuators.voltage_limit, float)
    what = "within the voltage limit" if np.all(np.isfinite(limit)) else "(no voltage limit)"
    if np.any(np.isfinite(setup.actuators.current_limit)):
        what += " and the current ratings"
    return Finding(
        "holding", "pass", 0, 0, f"every motor holds the arm against gravity {what} over its range"
    )


def _urdf_limits_finding(setup: Setup, samples: int = 201) -> Finding:
    """q̇_d against the URDF's velocity limits, the predicted joint torques (link side: the
    true plant's RNEA along q_d, plus friction) against its effort limits; warn per joint."""
    robot, plant = setup.robot, setup.plant
    t = np.linspace(0.0, setup.settings.duration, samples)
    q_d, qd_dot, qd_ddot, _ = setup.trajectory.evaluate(t)
    model = plant.model.copy()
    model.armature = np.zeros(model.nv)
    data = model.createData()
    tau = np.array(
        [
            pin.rnea(model, data, qp, v, a)
            for qp, v, a in zip(robot.to_pin_q(q_d), qd_dot, qd_ddot, strict=True)
        ]
    )
    tau = tau + plant.friction(qd_dot)
    v_need, tau_need = np.max(np.abs(qd_dot), axis=0), np.max(np.abs(tau), axis=0)
    v_lim = np.asarray(robot.velocity_limit, float)
    e_lim = np.asarray(robot.effort_limit, float)
    problems = []
    for what, need, lim, unit in (
        ("velocity", v_need, v_lim, "rad/s"),
        ("effort", tau_need, e_lim, "N·m"),
    ):
        for i in np.flatnonzero(np.isfinite(lim) & (lim > 0) & (need > lim)):
            problems.append(
                f"joint '{robot.joint_names[i]}': the run needs {need[i]:.3g} {unit} > URDF "
                f"{what} limit {lim[i]:.3g} {unit}"
            )
    known = int(np.sum(np.isfinite(v_lim) & (v_lim > 0)) + np.sum(np.isfinite(e_lim) & (e_lim > 0)))
    details = {"max_qd_dot": v_need, "max_torque": tau_need}
    if problems:
        msg = "; ".join(problems) + " (link-side torque: D q̈_d + B q̇_d + G + friction)"
        return Finding("urdf_limits", "warn", len(problems), 0, msg, details)
    if not known:
        msg = "the URDF gives no velocity or effort limits: nothing to compare"
        return Finding("urdf_limits", "pass", 0, 0, msg, details)
    ratio_v = np.where(np.isfinite(v_lim) & (v_lim > 0), v_need / np.where(v_lim > 0, v_lim, 1), 0)
    ratio_e = np.where(
        np.isfinite(e_lim) & (e_lim > 0), tau_need / np.where(e_lim > 0, e_lim, 1), 0
    )
    msg = (
        f"q_d within the URDF's velocity limits (at most {100 * float(np.max(ratio_v)):.3g} %) "
        f"and the predicted joint torques within its effort limits (at most "
        f"{100 * float(np.max(ratio_e)):.3g} %)"
    )
    return Finding("urdf_limits", "pass", 0, 0, msg, details)


def _friction_finding(setup: Setup) -> Finding:
    """The plant's friction b [N·m·s/rad], c [N·m] and its origin (URDF / scenario / none),
    informational (``pass``); the URDF's damping and friction named when they were dropped
    (:meth:`~rledctl.sim.plant.RLEDPlant.friction_summary`)."""
    summary = setup.plant.friction_summary()
    message = summary["message"]
    if summary["dropped"]:
        message += f"; {summary['dropped']}"
    details = {k: v for k, v in summary.items() if k != "message"}
    return Finding("plant_friction", "pass", None, None, message, details)


#: The accuracy goal [rad] the friction finding compares the static error with (as
#: ``design_gains``' ``tracking_error``).
ACCURACY_GOAL = 1e-3


def friction_error_finding(setup: Setup, ctrl: HybridAdaptiveRobust) -> Finding:
    """``friction_error``: the static error the plant's friction leaves, per joint, before α̂
    learns — the torque the law's friction columns do not compensate
    (:func:`~rledctl.model.friction.uncompensated_torque`: the true friction against α̂(0)'s
    friction entries) over the loop's static stiffness K_i = K_N0,i γ²Γ_i κ (eq. (6) at low
    frequency, I = I_d). ``warn`` where it exceeds :data:`ACCURACY_GOAL`: the design cannot
    reach the goal without friction compensation (``controller.friction``) or a stiffer loop;
    ``pass`` otherwise (``pass`` with no number when the plant has no friction)."""
    from rledctl.model.friction import uncompensated_torque

    plant, reg, gains = setup.plant, setup.regressor, ctrl.gains
    true = plant.friction_model
    names = setup.robot.joint_names
    if not true.any():
        return Finding("friction_error", "pass", None, None, "plant friction: none to compensate")
    KN0 = np.asarray(setup.actuators.KN0, float)
    estimate = reg.friction_from(ctrl.alpha_hat0, KN0) if reg.friction_terms else None
    t = np.linspace(0.0, setup.settings.duration, 401)
    v_peak = np.max(np.abs(setup.trajectory.evaluate(t)[1]), axis=0)
    torque = uncompensated_torque(true, reg.friction_terms, estimate, v_peak)
    stiffness = KN0 * gains.gamma_sq * ctrl.Gamma * gains.kappa  # [N·m/rad]
    error = torque / stiffness
    i = int(np.argmax(error))
    columns = ", ".join(reg.friction_terms) if reg.friction_terms else "none"
    text = (
        f"friction left to the feedback ≤ {format_value(torque[i], 3)} N·m on '{names[i]}' "
        f"(the law's friction columns: {columns}) → static error ≈ torque / (K_N γ²Γκ = "
        f"{format_value(stiffness[i], 4)} N·m/rad) = {format_value(error[i], 3)} rad"
    )
    level = "pass"
    if error[i] > ACCURACY_GOAL:
        level = "warn"
        advice = (
            "α̂(0)'s friction entries are that far off: α̂ must learn them (σ), or start "
            "closer (controller.friction values, rledctl identify)"
            if reg.friction_terms
            else "compensate it (controller.friction: [viscous, coulomb]) or stiffen the loop"
        )
        text += f" > the accuracy goal {ACCURACY_GOAL:g} rad: {advice} (docs/friction.md)"
    details = {
        "joints": list(names),
        "uncompensated_torque": torque,
        "stiffness": stiffness,
        "static_error": error,
        "terms": list(reg.friction_terms),
    }
    return Finding("friction_error", level, float(error[i]), ACCURACY_GOAL, text, details)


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


def _rk4_amplification(z: np.ndarray) -> np.ndarray:
    """RK4's stability function R(z) = 1 + z + z²/2 + z³/6 + z⁴/24."""
    return 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24


def _groups(groups, names) -> str:
    """', {a, b} together' for the joint groups of more than one joint."""
    coupled = ["{" + ", ".join(names[i] for i in g) + "}" for g in groups if len(g) > 1]
    return f", {' and '.join(coupled)} together" if coupled else ", per joint"


RESOLUTION_FRACTION = 0.25  # warn when ρTs/L exceeds this fraction of the typical current


def _hybrid_findings(
    setup: Setup, ctrl: HybridAdaptiveRobust, points: int, uncertainty=None
) -> list[Finding]:
    from rledctl.sim.uncertainty import declared_bounds

    gains, reg, act = ctrl.gains, setup.regressor, setup.actuators
    Ts = setup.settings.Ts
    s = setup.settings
    declared = declared_bounds(
        uncertainty,
        reg,
        setup.robot,
        act,
        setup.trajectory,
        s.duration,
        base_friction=setup.plant.file_friction(),
    )
    out = [_gain_design_finding(setup, gains, declared)]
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
    alpha_true = np.asarray(reg.alpha_ak(setup.plant.model, act, setup.plant.friction_model), float)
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
    if declared is not None:
        out.append(_declared_in_pi(declared, lo, hi, reg.parameter_names))
    out.append(_delta_finding(act, gains))
    out.append(friction_error_finding(setup, ctrl))
    # the current along the trajectory at q = q_d (w = 0, so İ_p = 0): in steady state
    # I_d ≈ I = K_N⁻¹(Φa α_a + τ_f(q̇_d)), what the true plant needs (eqs. (1), (4), (5))
    T = setup.settings.duration
    t_grid = np.linspace(0.0, T, 401)
    rho, I_ff = relay_amplitude(setup, gains.delta_hat0, t_grid)  # [V], (N, n) [A]
    out += _current_findings(act, gains, Ts, rho, I_ff, t_grid)
    # linearised sampled-data stability and the start-up current: what predicts divergence
    out += divergence_findings(setup, points)
    return out


def _declared_in_pi(declared, lo, hi, names) -> Finding:
    """Every vertex of the declared set (``uncertainty``) has its α_ak inside Π: checked at
    the vertices, not assumed (warn naming the vertex and the parameter if not)."""
    width = np.where(hi > lo, hi - lo, 1.0)
    worst = (math.inf, "", 0)
    for label, alpha in zip(declared.vertex_labels, declared.alpha_vertices, strict=True):
        margin = np.minimum(alpha - lo, hi - alpha) / width
        i = int(np.argmin(margin))
        if margin[i] < worst[0]:
            worst = (float(margin[i]), label, i)
    m, label, i = worst
    count = len(declared.vertex_labels)
    inside = m >= 0.0
    msg = (
        f"the declared set's {count} vertices have α_ak {'∈' if inside else '∉'} Π; nearest a "
        f"bound: {label}, [{i}] '{names[i]}' (margin {m:+.2f} of the width)"
    )
    if not inside:
        msg += ": widen Π (gains: auto designs Π around the declared hull)"
    details = {"vertices": list(declared.vertex_labels)}
    return Finding("alpha_declared_in_pi", "pass" if inside else "warn", m, 0.0, msg, details)


def _gain_design_finding(setup: Setup, gains, declared=None) -> Finding:
    """The ``gains: auto`` design (control/gain_design.py) against the gains used: each
    gain it would change, with its value, the given one and the design's formula."""
    from rledctl.control.gain_design import DESIGNED, design_gains

    s = setup.settings
    d = design_gains(
        setup.regressor,
        setup.robot,
        setup.actuators,
        setup.trajectory,
        s.Ts,
        duration=s.duration,
        declared=declared,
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
    held = supply_holds_current(setup, gains)  # the supply caps |I| near U/R
    level = (
        "fail"
        if peak > max_current and not held
        else "warn"
        if peak > max_current or over
        else "pass"
    )
    msg = (
        f"{form} = {_vec(est)} A at t = 0; {rating}; divergence limit "
        f"max_current = {max_current:g} A"
    )
    if peak > max_current and not held:
        msg += ": the run stops as diverged at start-up"
    elif peak > max_current:
        msg += ": the voltage saturation holds |I| near U/R below it"
    elif over:
        msg += (
            f": above the current rating of {', '.join(over)} (a smaller initial error q̃(0), "
            "a smaller Γ or γ lower the start-up current)"
        )
    return Finding("peak_current", level, peak, max_current, msg)


def supply_holds_current(setup: Setup, gains) -> bool:
    """Whether the law's voltage saturation caps every |I| near U/R below ``max_current``
    (``saturate_voltage`` and a finite voltage limit on every joint, max U/R < max_current):
    then no current can run away to the divergence limit, whatever the loop does."""
    limit = np.asarray(setup.actuators.voltage_limit, float) / np.asarray(setup.actuators.R)
    saturated = bool(gains.saturate_voltage and np.all(np.isfinite(limit)))
    return saturated and float(np.max(limit)) < setup.settings.max_current


def start_up_finding(scenario: Scenario | Setup, early_stop: bool = True) -> Finding:
    """``start_up``: the run's own start-up transient, simulated exactly — the large-signal
    criterion the linearisation about q_d cannot give (docs/check.md, "Start-up runaways").

    Why. Without voltage saturation the redesign's relay and its adaptation (17)–(20) form a
    loop the linearisation does not see (δ̂ is held there: neutral at Ĩ = 0). In discrete time
    the sgn relay chatters, |Ĩ_k| ≈ ρ_k·Ts/(2L) once ρ exceeds the equivalent control, and
    (18)–(20) then integrate that chatter: δ̂_{k+1} = δ̂_k + Ts·η⊙a_k·‖Ĩ_k‖ with a = (‖İ_p‖,
    ‖I_d‖, ‖q̇_d‖) and ρ = δ̂ᵀa, i.e. δ̂_{k+1} ≈ (1 + Ts·g_k) δ̂_k along a, growing at the rate
    g = (Ts/2)·‖L⁻¹‖·Σ η_i a_i² [1/s]. ρ, the chatter and u grow as exp(∫g dt), nothing but the
    supply limits them, and g is largest in the start-up, where İ_p = 2γ³Γw and I_d ∝
    γ²Γ(γ²+κ)q̃(0) are largest (Γ×3 makes g 9× larger). Whether the transient decays before
    ∫g dt carries |I| to ``max_current`` depends on the whole nonlinear start-up, so it is
    simulated: the compiled loop of the run itself (:class:`~rledctl.sim.compiled.Simulator`,
    the library ``simulate`` then loads), from the scenario's initial state.

    The window is simulated in pieces of one compiled call each
    (:data:`~rledctl.sim.compiled.SAMPLES_PER_CALL` samples: 0.4 s at Ts = 1e-4 s) and ends
    (no divergence predicted) at the end of the first piece after the first in which (i) the
    peak |I| did not grow over the piece before and (ii) the relay-adaptation loop cannot
    reach the divergence limit in what is left of the run at its present rate:
    r·(T − t) < ln(max_current / peak|I|), r = max_i Δδ̂_i/(Δt·δ̂_i) over the piece (the
    chatter and the current scale with ρ ∝ δ̂); else at the run's end. ``early_stop=False``
    (what :func:`divergence_findings` passes when the linearised loop is unstable or marginal
    in any model, k = 0 included: held only by the relay, whose equivalent gain ρ/|Ĩ| the
    slowly growing δ̂ carries out of its stable range — z1 with Γ × 3 runs away at 1.18 s after
    0.8 s at a flat |I|): the whole run is simulated. A divergence inside
    the window is the run's own (the same loop and samples): ``fail``. Not simulated
    (``pass``) when the supply holds the current (:func:`supply_holds_current`) or the law is
    not of the redesign's family; the loop cannot be compiled: ``warn``, "not analysed"."""
    from rledctl.sim.compiled import Simulator

    setup = as_setup(scenario)
    ctrl, s = setup.controller, setup.settings
    if not isinstance(ctrl, EmbeddedCurrentLaw):
        name = getattr(ctrl, "name", type(ctrl).__name__)
        return Finding(
            "start_up",
            "pass",
            None,
            None,
            f"not simulated: law '{name}' has no relay adaptation (18)–(20) to run away",
        )
    if supply_holds_current(setup, ctrl.gains):
        limit = np.asarray(setup.actuators.voltage_limit, float) / np.asarray(setup.actuators.R)
        return Finding(
            "start_up",
            "pass",
            float(np.max(limit)),
            s.max_current,
            f"not simulated: the law saturates its voltage, |I| stays near U/R ≤ "
            f"{float(np.max(limit)):.4g} A < max_current = {s.max_current:g} A",
        )
    wall0 = time.perf_counter()
    try:
        sim = Simulator(setup)
    except (RuntimeError, NotImplementedError) as exc:
        return Finding(
            "start_up", "warn", None, None, f"not analysed: the loop does not compile: {exc}"
        )
    piece = sim.runner.samples  # one compiled call
    T, log = s.duration, sim.log
    j0, prev_peak, rate, peak = 0, None, 0.0, 0.0
    status = "running"
    while status == "running":
        status = sim.advance_to(min(T, (sim.k + piece) * s.Ts))
        if status == "interrupted":
            raise KeyboardInterrupt
        if status != "running":
            break
        j = log.j
        I_rows = log.data["I"][j0:j]
        d = log.data["delta_hat"][:j]
        peak = float(np.max(np.abs(I_rows))) if I_rows.size else 0.0
        dt = log.t[j - 1] - log.t[j0 - 1] if j0 > 0 else log.t[j - 1]
        grown = d[-1] - d[j0 - 1 if j0 > 0 else 0]
        rate = float(np.max(grown / (dt * d[-1]), initial=0.0, where=d[-1] > 0)) if dt > 0 else 0
        budget = math.log(s.max_current / max(peak, 1e-12))
        settled = prev_peak is not None and peak <= prev_peak and rate * (T - sim.time) < budget
        if early_stop and settled:
            status = "settled"
            break
        prev_peak, j0 = peak, j
    wall = time.perf_counter() - wall0
    t_end = sim.time
    details = {"window_s": t_end, "wall_time_s": wall, "peak_I_last_piece": peak}
    if status == "diverged":
        div = sim.divergence or {}
        t_div = float(div.get("t", t_end))
        return Finding(
            "start_up",
            "fail",
            t_div,
            T,
            f"the start-up runs away: the run itself, simulated exactly (compiled loop, no "
            f"voltage saturation), diverges at t = {t_div:.4g} s ({div.get('cause', 'divergence')})"
            f"; no voltage saturation bounds the start-up transient (the relay ρ·sgn(Ĩ) and its "
            f"adaptation (18)–(20) amplify their own chatter: docs/check.md) ({wall:.2f} s)",
            {**details, "t_divergence": t_div, "cause": div.get("cause")},
        )
    if status == "settled":
        growth = math.exp(rate * (T - t_end))
        room = s.max_current / max(peak, 1e-12)
        msg = (
            f"the start-up settles: simulated exactly to t = {t_end:.3g} s of {T:g} s, peak |I| "
            f"{peak:.4g} A not growing, δ̂ growing at {rate:.3g} 1/s: ×{growth:.3g} over the "
            f"rest of the run < max_current/peak|I| = {room:.3g} ({wall:.2f} s)"
        )
        return Finding("start_up", "pass", t_end, T, msg, {**details, "delta_rate": rate})
    return Finding(
        "start_up",
        "pass",
        t_end,
        T,
        f"simulated exactly over the whole run ({T:g} s; "
        + (
            "the start-up did not settle before"
            if early_stop
            else "the linearised loop is held only by the relay, so no early end"
        )
        + f"): no divergence ({wall:.2f} s)",
        details,
    )


def _stability_findings(
    setup, ctrl, alpha_true, t_pts, rho_pts, diagnose: bool = True
) -> list[Finding]:
    """The eigenvalues of ``sampled_data_eigenvalues`` as findings.

    ``diagnose`` False (the quick check, which reports only what fails) skips the second
    linearisation with the adaptation frozen when no finding fails: it only adds the
    ``max_abs_z_frozen_*`` details then, and turns no verdict.

    A finding fails (predicts divergence) only for an instability nothing bounds; what the
    nonlinearities of the law bound is a warning that says it is conservative (measured on the
    corpus of ``benchmarks/bench_check_agreement.py``):

    - model (b) unstable at the relay's deadbeat gain L/Ts but stable at a gain of its
      chattering range (:data:`~rledctl.studies.stability.RELAY_GAINS`) with the
      perfect-current loop stable: the relay holds a small limit cycle (:func:`_relay_verdict`);
    - unstable only through the adaptation (the loop with σ = η = 0 is stable): the extra
      stiffness σΦaΦaᵀ of (9) drives the mode, and the projection Π bounds α̂;
    - unstable with the adaptation frozen but the law saturating its voltage: held in a limit
      cycle by the supply and the relay (the run is bounded; it may not converge);
    - otherwise (no voltage saturation): fail, the run diverges.
    """
    Ts = setup.settings.Ts
    L = np.asarray(setup.actuators.L, float)
    eps = ctrl.gains.boundary_layer
    results = sampled_data_eigenvalues(
        setup, ctrl, alpha_true, t_pts, rho_pts, relay_factors=RELAY_GAINS
    )
    k_text = (
        "sgn → k = L/Ts = " + _vec(L / Ts) + " Ω"
        if eps is None
        else f"sat(Ĩ/ε) → k = ρ_j/ε = {np.min(rho_pts) / eps:.3g}…{np.max(rho_pts) / eps:.3g} Ω"
    )
    missing = [r for m in results.values() for r in m if r.get("reason")]
    if missing:
        reason = missing[0]["reason"]
        return [
            Finding(key, "warn", None, None, f"not analysed: {reason}")
            for key in ("stability_perfect_current", "stability_electrics")
        ]
    worst0 = max(results["electrics_k0"], key=lambda r: r["max_abs_z"])
    extra = (
        f"; robust term omitted (k = 0): max|z| = {worst0['max_abs_z']:.7g}"
        f" ({_mode(worst0['z_worst'], Ts)})"
    )
    perfect = _stability_finding(
        "stability_perfect_current",
        "perfect current tracking (I = I_d held over Ts)",
        results["perfect_current"],
        Ts,
        "",
    )
    electrics = _stability_finding(
        "stability_electrics", f"motor electrics, {k_text}", results["electrics"], Ts, extra
    )
    limit = np.asarray(setup.actuators.voltage_limit, float)
    saturated = bool(ctrl.gains.saturate_voltage and np.all(np.isfinite(limit)))
    if electrics.level == "fail":
        electrics = _relay_verdict(
            electrics, results["electrics"], perfect, Ts, saturated, worst0["max_abs_z"]
        )
    k0_z = worst0["max_abs_z"]
    diagnosis = {"max_abs_z_k0": k0_z, "saturated": saturated}
    unstable = max(perfect.value, electrics.value, k0_z) >= 1.0
    if not unstable:
        electrics = replace(electrics, details={**electrics.details, **diagnosis})
    if "fail" not in (perfect.level, electrics.level) and not unstable:
        return [perfect, electrics]
    if "fail" not in (perfect.level, electrics.level) and not diagnose:
        return [perfect, replace(electrics, details={**electrics.details, **diagnosis})]
    # what bounds the instability: the projection (adaptation-driven), or the supply; the
    # adaptation frozen is the same trace with σ = η = 0
    models = ("perfect_current", "electrics")
    frozen = sampled_data_eigenvalues(
        setup, ctrl, alpha_true, t_pts, rho_pts, models, parameters={"sigma": 0.0}
    )
    frozen_z = {m: max(r["max_abs_z"] for r in frozen[m]) for m in models}
    diagnosis.update({f"max_abs_z_frozen_{m}": frozen_z[m] for m in models})
    electrics = replace(electrics, details={**electrics.details, **diagnosis})
    if "fail" not in (perfect.level, electrics.level):
        return [perfect, electrics]
    out = []
    for f, model in ((perfect, "perfect_current"), (electrics, "electrics")):
        if f.level != "fail":
            out.append(f)
            continue
        details = {**f.details, "max_abs_z_adaptation_frozen": frozen_z[model]}
        head = f.message.removeprefix(f"unstable at Ts = {Ts:g} s: ")
        if frozen_z[model] < 1.0:
            msg = (
                f"marginal at Ts = {Ts:g} s, not a prediction of divergence: {head}; with the "
                f"adaptation frozen (σ = η = 0) max|z| = {frozen_z[model]:.7g} < 1: the "
                "adaptation's stiffness σΦaΦaᵀ of (9) drives the mode and the projection Π "
                "bounds α̂, so expect a limit cycle (a conservative warning: lower σ for margin)"
            )
            out.append(replace(f, level="warn", message=msg, details=details))
        elif saturated:
            msg = (
                f"unstable small-signal loop at Ts = {Ts:g} s, held by the voltage limit: {head}; "
                f"with the adaptation frozen max|z| = {frozen_z[model]:.7g}: the law's voltage "
                "saturation and the relay bound it in a limit cycle (bounded, it may not "
                "converge; without saturate_voltage it would diverge): lower Γ, κ or Ts"
            )
            out.append(replace(f, level="warn", message=msg, details=details))
        else:
            msg = f.message + (
                f"; with the adaptation frozen max|z| = {frozen_z[model]:.7g} and no voltage "
                "saturation: nothing bounds the growth, the run diverges"
            )
            details["growth_z"] = frozen_z[model]
            out.append(replace(f, message=msg, details=details))
    T = setup.settings.duration
    return [_within_the_run(f, Ts, T) for f in out]


#: An instability nothing bounds fails (predicts divergence) when its mode grows more than
#: this over the run's duration (the start-up's error to a runaway); a slower one warns.
DIVERGENCE_GROWTH = 1e3


def _within_the_run(f: Finding, Ts: float, duration: float) -> Finding:
    """A failing stability finding whose unbounded mode (``details["growth_z"]``, else its
    max|z|) grows less than :data:`DIVERGENCE_GROWTH` × over ``duration``: a warning that
    says so (a longer run diverges), not a prediction of divergence within this run."""
    if f.level != "fail" or f.value is None:
        return f
    z = float(f.details.get("growth_z", f.value))
    rate = math.log(z) / Ts if z > 0 else math.inf  # [1/s]
    growth = math.exp(min(rate * duration, 700.0))
    details = {**f.details, "growth_rate": rate, "growth_over_run": growth}
    if growth >= DIVERGENCE_GROWTH:
        msg = f.message + f" (its mode grows ×{growth:.3g} over the run's {duration:g} s)"
        return replace(f, message=msg, details=details)
    msg = (
        f"slowly unstable, not a prediction of divergence within the run: {f.message}; but "
        f"the unbounded mode grows at {rate:.3g} 1/s, ×{growth:.3g} over the run's "
        f"{duration:g} s (< {DIVERGENCE_GROWTH:g}×): a longer run diverges"
    )
    return replace(f, level="warn", message=msg, details=details)


def _relay_verdict(
    finding: Finding, res, perfect: Finding, Ts: float, saturated: bool, k0_z: float
) -> Finding:
    """``stability_electrics`` unstable at the relay's deadbeat gain: a warning when the
    perfect-current loop is stable and some relay gain c·L/Ts of its chattering range holds
    every unstable point (a small limit cycle: the relay bounds Ĩ by its chatter) — unless the
    law does not saturate its voltage and the loop without the robust term (k = 0) is unstable
    too: a large transient outruns the relay's slew ρ/L, the loop runs as k = 0 and nothing
    bounds it (measured: such runs diverge). Else the failure it was, saying why."""
    bad = [r for r in res if r["max_abs_z"] >= 1.0]
    scans = [dict(r.get("relay_scan") or []) for r in bad]
    factors = sorted(set.intersection(*(set(s) for s in scans))) if scans else []
    holding = [c for c in factors if all(s[c] < 1.0 for s in scans)]
    details = {**finding.details, "relay_scan": [r.get("relay_scan") for r in bad]}
    if perfect.level == "fail":
        msg = finding.message + "; the perfect-current loop is unstable too: no current loop holds"
        return replace(finding, message=msg, details=details)
    if not holding:
        tried = ", ".join(f"{c:g}" for c in factors) or "none within reach"
        msg = (
            finding.message + f"; unstable at every relay gain c·L/Ts tried (c = {tried}): the "
            "relay cannot hold it"
        )
        return replace(finding, message=msg, details=details)
    if not saturated and k0_z >= 1.0:
        msg = finding.message + (
            f"; a relay gain holds the small-signal loop, but without voltage saturation a "
            f"transient that outruns the relay's slew ρ/L runs the loop as k = 0 (max|z| = "
            f"{k0_z:.7g}): nothing bounds it, the run diverges"
        )
        return replace(finding, message=msg, details={**details, "growth_z": k0_z})
    c = holding[0]
    worst = max(bad, key=lambda r: r["max_abs_z"])
    z_c = max(s[c] for s in scans)
    fast = worst.get("fast_pair") or worst["z_worst"]
    omega = abs(np.log(complex(fast)).imag) / Ts
    msg = (
        f"marginal at Ts = {Ts:g} s, not a prediction of divergence: "
        + finding.message.removeprefix(f"unstable at Ts = {Ts:g} s: ")
        + f"; the deadbeat gain k = L/Ts is a describing-function approximation of the sgn "
        f"relay, whose equivalent gain in its chattering regime spans L/Ts…2L/Ts: at "
        f"k = {c:g}·L/Ts max|z| = {z_c:.7g} < 1 at the {len(bad)} unstable point(s), and the "
        "perfect-current loop is stable, so the relay holds a small limit cycle near "
        f"{omega:.4g} rad/s (its current error bounded by the chatter ρTs/(2L)); a conservative "
        "warning: lower Γ (or σ) for margin"
    )
    return replace(finding, level="warn", message=msg, details=details)


_NEUTRAL = "α̂ directions a static point does not excite; δ̂ left out: neutral at Ĩ = 0"


def _stability_finding(key, what, res, Ts, extra, neutral: str = _NEUTRAL) -> Finding:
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
    msg += f"; {'/'.join(str(u) for u in units)} unit eigenvalues excluded per point ({neutral})"
    msg += extra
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


#: Static points of the linearised stability check, for ``check`` and the quick check
#: before ``simulate`` alike (one function, one answer: :func:`divergence_findings`).
POINTS = 12


def check_scenario(scenario_or_path: Scenario | str | Path, points: int = POINTS) -> CheckReport:
    """Check a scenario (object or YAML path) without simulating it.

    Args:
        scenario_or_path: a :class:`~rledctl.sim.scenario.Scenario` or the path of its YAML.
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
    findings.append(_holding_finding(setup))
    findings.append(_urdf_limits_finding(setup))
    findings.append(_friction_finding(setup))
    findings += _timing_findings(setup)
    findings.append(_accuracy_finding(setup))
    ctrl = setup.controller
    if isinstance(ctrl, HybridAdaptiveRobust):
        findings += _hybrid_findings(setup, ctrl, max(1, int(points)), scenario.spec.uncertainty)
    else:
        findings.append(
            Finding(
                "hybrid_analysis",
                "warn",
                None,
                None,
                f"not analysed: controller '{name}': the theorem, Π, δ and current-loop checks "
                "are the redesign's (hybrid/hybrid_fixed); the sampled-data stability is "
                "analysed for every law (stability_electrics)",
            )
        )
        findings += divergence_findings(setup, points)
    order = {
        n: i
        for i, n in enumerate(
            (
                "build",
                "holding",
                "urdf_limits",
                "plant_friction",
                "gain_design",
                "theorem_gamma",
                "alpha_hat0_in_pi",
                "alpha_true_in_pi",
                "alpha_declared_in_pi",
                "delta_bounds",
                "friction_error",
                "current_resolution",
                "boundary_layer",
                "electrical_time_constant",
                "rk4_substep",
                "integration_accuracy",
                "stability_perfect_current",
                "stability_electrics",
                "start_up",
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


def accuracy_warning(scenario: Scenario | Setup) -> str | None:
    """The plant step's start-up error against its tolerance, quickly (``rledctl simulate``):
    the ``integration_accuracy`` finding's message when it is not a pass, else None (~0.15 s
    for 7 joints: a python-backend run of the start-up and a fine RK4 reference). A built
    Setup is used as it is (the scenario is not built again)."""
    setup = as_setup(scenario)

    def warning() -> str | None:
        finding = _accuracy_finding(setup)
        return None if finding.level == "pass" else finding.message

    return analysis(setup.content_key, "studies.check.accuracy_warning", warning)


def divergence_findings(
    scenario: Scenario | Setup, points: int = POINTS, start_up: bool = True, diagnose: bool = True
) -> list[Finding]:
    """The findings that predict divergence, for any controller: what :func:`check_scenario`
    reports and :func:`quick_check` repeats (one function, one answer).

    - the redesign's family (hybrid, hybrid_fixed, su1995: the relay of (17)):
      ``stability_perfect_current`` and ``stability_electrics`` (models (a), (b) of
      :func:`~rledctl.studies.stability.sampled_data_eigenvalues` at α̂ = α_ak, the verdicts of
      :func:`_stability_findings`), ``start_up`` (:func:`start_up_finding`: the start-up
      simulated exactly when no voltage saturation holds the current) and ``peak_current``;
    - any other :class:`~rledctl.control.law.Law` (computed torque, a user's law):
      ``stability_electrics`` from :func:`~rledctl.studies.stability.linearize` of its exact
      trace — fail when unstable (nothing the analysis knows bounds it), warn "not analysed:
      ..." when it has no equilibrium near q_d or no trace;

    at ``points`` static points q_d(t_j), t_j evenly spread over the run. ``start_up`` False
    leaves the simulated start-up out (:func:`quick_check` before ``simulate``: the run that
    follows is that simulation, and says itself when it diverges); ``diagnose`` False leaves
    out what only explains a finding that does not fail (the frozen-adaptation linearisation
    of :func:`_stability_findings`): the same verdicts.
    """
    setup = as_setup(scenario)
    ctrl = setup.controller
    t_pts = np.linspace(0.0, setup.settings.duration, max(1, int(points)))
    if isinstance(ctrl, EmbeddedCurrentLaw):
        alpha_true = setup.true_alpha_ak()
        rho, _ = relay_amplitude(setup, ctrl.gains.delta_hat0, t_pts)
        out = _stability_findings(setup, ctrl, alpha_true, t_pts, rho, diagnose)
        # the window may end early only where the small-signal loop is stable without the
        # relay: every model, the robust term omitted (k = 0) included, at max|z| < 1
        z = [f.value for f in out] + [f.details.get("max_abs_z_k0") for f in out]
        robust = all(v is not None for v in z[: len(out)]) and all(
            v < 1.0 for v in z if v is not None
        )
        if start_up:
            out.append(start_up_finding(setup, early_stop=robust))
        return out + [_peak_finding(setup, ctrl.gains, setup.robot.n)]
    return [_law_stability_finding(setup, t_pts)]


def _law_stability_finding(setup: Setup, t_pts: np.ndarray) -> Finding:
    """``stability_electrics`` of a law outside the redesign's family: the eigenvalues of its
    exact trace with the plant (:func:`~rledctl.studies.stability.linearize`, motor electrics,
    the equilibrium found by Newton's method), the equilibrium's static error q − q*."""
    Ts = setup.settings.Ts
    name = getattr(setup.controller, "name", type(setup.controller).__name__)
    points = linearize(setup, t_pts)
    missing = [p for p in points if not p.analysed]
    if missing:
        p = missing[0]
        msg = f"not analysed: {p.reason}"
        if len(missing) < len(points):
            msg += f" ({len(missing)} of {len(points)} static points)"
        return Finding("stability_electrics", "warn", None, None, msg)
    rows = [{"t": p.t, "q": p.q_star, **p.eigenvalues()} for p in points]
    offset = np.array([np.max(np.abs(p.q - p.q_star)) for p in points])
    j = int(np.argmax(offset))
    extra = (
        f"; the equilibrium's static error max|q − q*| = {offset[j]:.3g} rad "
        f"(t = {points[j].t:.3g} s)"
    )
    f = _stability_finding(
        "stability_electrics",
        f"law '{name}' with the motor electrics (its exact trace)",
        rows,
        Ts,
        extra,
        "directions that do not move: integrators the static point does not excite",
    )
    details = {**f.details, "static_error": offset}
    if f.level == "fail":
        msg = f.message + (
            "; the law has no relay or voltage limit the analysis models, nothing bounds the "
            "growth: the run diverges"
        )
        f = replace(f, message=msg, details=details)
        return _within_the_run(f, Ts, setup.settings.duration)
    return replace(f, details=details)


def holding_warning(scenario: Scenario | Setup) -> str | None:
    """The ``holding`` finding's message when it fails (a motor cannot hold the arm along q_d
    within its voltage limit: the run sags, which is no divergence), else None."""
    hold = _holding_finding(as_setup(scenario))
    return hold.message if hold.level == "fail" else None


def quick_check(scenario: Scenario | Setup, points: int = POINTS) -> list[str]:
    """What :func:`check_scenario` predicts will diverge (``rledctl simulate`` runs it first).

    The failing findings of :func:`divergence_findings` — the same function and the same
    ``points`` as the check, so the two give one answer — as one line each: ``stability_...:
    max|z| = ...`` (an instability nothing bounds: :func:`_stability_findings`) or
    ``peak_current: ...`` (the start-up current beyond ``max_current``, no saturation); the
    check's ``start_up`` (the run simulated) is not repeated before the run itself, which
    stops with status ``diverged`` and its cause where it runs away.
    [] if none. (A motor that cannot hold the arm is :func:`holding_warning`.) The frozen-
    adaptation pass that only explains a finding that does not fail is skipped (the same
    verdicts), and the answer is stored on disk under the Setup's content key
    (:func:`rledctl.cache.analysis`): a warm re-run of an unchanged scenario reads it.
    """
    setup = as_setup(scenario)
    phase("check")  # an observer (tests/test_interrupt.py): a signal during the quick check

    def predicted() -> list[str]:
        out: list[str] = []
        for f in divergence_findings(setup, points, start_up=False, diagnose=False):
            if f.level != "fail":
                continue
            if f.name.startswith("stability"):
                Ts = setup.settings.Ts
                out.append(f"{f.name}: max|z| = {f.value:.7g} ≥ 1 at Ts = {Ts:g} s")
            else:
                out.append(f"{f.name}: {f.message}")
        return out

    return list(analysis(setup.content_key, f"studies.check.quick_check/{int(points)}", predicted))
