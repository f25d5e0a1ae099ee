"""The findings of ``rledctl check`` about the plant and the trajectory, for every controller:
``build``, ``holding`` (gravity against the voltage limit), ``urdf_limits`` (q̇_d and the
joint torques against the URDF's limits), ``electrical_time_constant`` and ``rk4_substep``
(Ts against L/R, the plant step against RK4's stability region), ``integration_accuracy``
(the plant step's error over the start-up against the tolerance), ``plant_friction`` (the
friction the plant simulates, where it came from, and the URDF's when dropped)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from rledctl.sim.loop import substeps_for
from rledctl.sim.scenario import Setup
from rledctl.studies.check_report import Finding, _vec

__all__ = ["RK4_REAL_LIMIT"]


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
    from rledctl.studies.accuracy import I_TOLERANCE, Q_TOLERANCE, accuracy_probe

    try:
        probe = accuracy_probe(setup)
    except RuntimeError as exc:  # the start-up itself diverged: the stability findings say why
        return Finding("integration_accuracy", "warn", None, None, f"not measured: {exc}")
    e, m = probe["error"], probe["error"]["substeps"]
    msg = (
        f"plant integration over the first {1e3 * probe['duration']:.3g} ms at Ts/{m}: "
        f"max|Δq| = {e['q']:.2g} rad, max|ΔI| = {e['I']:.2g} A against RK4 at "
        f"Ts/{e['reference_substeps']} (tolerance {Q_TOLERANCE:g} rad, {I_TOLERANCE:g} A)"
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
    details = {"error": e, "suggested_substeps": probe["suggested_substeps"]}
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
