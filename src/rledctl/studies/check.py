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
- ``plant_friction``: the friction the plant simulates (the URDF's ``<dynamics>`` by default,
  unknown to the controller), its origin, and the URDF's values when they were dropped;
- ``gain_design``: the gains ``gains: auto`` would choose, each gain it would change
  (value given, value designed, formula: docs/gain_design.md);
- ``theorem_gamma``: Theorem 1) γ ≥ max{1, κ} (a warning: sufficient, not necessary);
- ``alpha_hat0_in_pi``, ``alpha_true_in_pi``: α̂(0) ∈ Π and the true α_ak of eq. (5)
  (plant model with its payload/scaling, true K_N and J) ∈ Π, as the theorem assumes;
- ``delta_bounds``: the δ of eq. (16) cover the true deviations; δ̂(0) against δ;
- ``current_resolution``, ``boundary_layer``: ρ·Ts/L per sample, ε ≥ ρTs/(2L)
  (DESIGN.md, "Discrete-time realisation"), ρ = δ̂(0)·(‖İ_p‖, ‖I_d‖, ‖q̇_d‖) of eq. (17);
- ``electrical_time_constant``, ``rk4_substep``: Ts against L/R, the plant substep
  against RK4's stability region;
- ``stability_perfect_current``, ``stability_electrics``: eigenvalues of the sampled
  closed loop linearised at Ts (method: :mod:`rledctl.studies.stability`);
- ``peak_current``: the paper's initial-current estimate against the ratings.

For controllers other than ``hybrid``/``hybrid_fixed`` only ``build`` and the Ts/L/R
findings apply; ``hybrid_analysis`` says so.

The record lives in :mod:`rledctl.studies.check_report`, the findings for every controller in
:mod:`rledctl.studies.check_plant` and those of the redesign in
:mod:`rledctl.studies.check_hybrid`; :class:`Finding` and :class:`CheckReport` are re-exported here.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from rledctl.control.hybrid import HybridAdaptiveRobust
from rledctl.sim.scenario import Scenario, load_scenario
from rledctl.studies.check_hybrid import _hybrid_findings, _stability_findings
from rledctl.studies.check_plant import (
    _accuracy_finding,
    _build_finding,
    _friction_finding,
    _holding_finding,
    _timing_findings,
    _urdf_limits_finding,
)
from rledctl.studies.check_report import CheckReport, Finding

__all__ = ["CheckReport", "Finding", "accuracy_warning", "check_scenario", "quick_check"]


def check_scenario(scenario_or_path: Scenario | str | Path, points: int = 12) -> CheckReport:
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
                "holding",
                "urdf_limits",
                "plant_friction",
                "gain_design",
                "theorem_gamma",
                "alpha_hat0_in_pi",
                "alpha_true_in_pi",
                "delta_bounds",
                "current_resolution",
                "boundary_layer",
                "electrical_time_constant",
                "rk4_substep",
                "integration_accuracy",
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


def accuracy_warning(scenario: Scenario) -> str | None:
    """The plant step's start-up error against its tolerance, quickly (``rledctl simulate``):
    the ``integration_accuracy`` finding's message when it is not a pass, else None (~0.15 s
    for 7 joints: a python-backend run of the start-up and a fine RK4 reference)."""
    finding = _accuracy_finding(scenario.build())
    return None if finding.level == "pass" else finding.message


def quick_check(scenario: Scenario, points: int = 3) -> list[str]:
    """What :func:`check_scenario` predicts will go wrong, quickly (``rledctl simulate``).

    Holding against gravity (eqs. (1)–(2) at rest) and the sampled-data eigenvalues of the
    linearised loop (:mod:`rledctl.studies.stability`) at ``points`` static points.

    Returns:
        One line per predicted failure ([] if none): the joint that cannot be held, or
        ``the linearised sampled-data loop is unstable ... max|z| = ...``.
    """
    setup = scenario.build()
    out: list[str] = []
    hold = _holding_finding(setup)
    if hold.level == "fail":
        out.append(hold.message)
    ctrl = setup.controller
    if isinstance(ctrl, HybridAdaptiveRobust):
        alpha_true = np.asarray(setup.regressor.alpha_ak(setup.plant.model, setup.actuators))
        T = setup.settings.duration
        t_pts = np.linspace(0.0, T, max(1, int(points)))
        d = np.asarray(ctrl.gains.delta_hat0, float)
        q_d, qd_dot, qd_ddot, _ = setup.trajectory.evaluate(t_pts)
        I_ff = np.einsum("kip,p->ki", setup.regressor.phi_a(q_d, qd_dot, qd_ddot), alpha_true)
        rho = d[1] * np.linalg.norm(I_ff, axis=1) + d[2] * np.linalg.norm(qd_dot, axis=1)
        for f in _stability_findings(setup, ctrl, alpha_true, t_pts, rho):
            if f.level == "fail":
                out.append(f"{f.name}: max|z| = {f.value:.7g} ≥ 1 at Ts = {setup.settings.Ts:g} s")
    return out
