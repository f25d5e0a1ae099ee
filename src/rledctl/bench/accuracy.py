"""Benchmark of the plant integrator's accuracy (part of ``rledctl bench``).

``integration_accuracy``: max|Δq| [rad] and max|ΔI| [A] of the loop's plant step (one
exponential RK4 step per sample by default, :class:`~rledctl.sim.integrator.ExponentialRK4`)
against classical RK4 at Ts/16 under the same voltages (:func:`rledctl.studies.accuracy.
integration_error`), over 1 s:

- of the setup whose per-sample cost ``closed_loop_vs_aba`` times, for each robot (the cost is
  reported at this accuracy);
- of every zoo scenario (``configs/*.yaml``), once, on the two_link pass.

The quick run (``rledctl bench``'s default) compares the first 0.02 s of the timed setup
only: the zoo's loops would each be compiled on a fresh machine.

Goals: the tolerance of :mod:`rledctl.studies.accuracy`, ≤ 1e-9 rad and ≤ 1e-7 A (issue 14).
The details give the joint groups the integrator couples and the samples compared.
"""

from __future__ import annotations

from rledctl.bench.core import BenchRow, RobotContext, Settings
from rledctl.sim.integrator import I_TOLERANCE as I_GOAL
from rledctl.sim.integrator import Q_TOLERANCE as Q_GOAL

__all__ = ["ACCURACY_BENCHMARKS", "bench_integration_accuracy"]


def _rows(robot: str, what: str, err: dict) -> list[BenchRow]:
    details = {k: err[k] for k in ("duration", "substeps", "joint_groups", "reference_substeps")}
    details |= {"samples": err["samples"], "q_dot_rad_s": err["q_dot"]}
    return [
        BenchRow(
            benchmark="integration_accuracy",
            robot=robot,
            quantity=f"max|Δ{sym}| vs RK4 at Ts/{err['reference_substeps']}, {what}",
            value=err[key],
            unit=unit,
            goal=goal,
            details=details,
        )
        for key, sym, unit, goal in (("q", "q", "rad", Q_GOAL), ("I", "I", "A", I_GOAL))
    ]


def zoo_scenarios() -> list:
    """The shipped scenario files (``configs/*.yaml`` but the actuator files)."""
    from rledctl.sim.scenario import canonical_scenario_path

    root = canonical_scenario_path().parent
    return sorted(p for p in root.glob("*.yaml") if "actuators" not in p.name)


def bench_integration_accuracy(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """The plant integrator's error (module docstring) on the timed setup and the zoo."""
    from rledctl.bench.loop import closed_loop_setup
    from rledctl.sim.scenario import load_scenario
    from rledctl.studies.accuracy import integration_error

    quick = settings.quick
    duration = 0.02 if quick else 1.0
    what = f"{duration:g} s"
    rows = _rows(
        ctx.name,
        f"{what} of the closed_loop_vs_aba setup",
        integration_error(closed_loop_setup(ctx, duration), duration, reference_substeps=16),
    )
    if ctx.name == "two_link" and not quick:
        for path in zoo_scenarios():
            setup = load_scenario(path).build()
            err = integration_error(setup, duration, reference_substeps=16)
            rows += _rows(path.stem, f"{what} of configs/{path.name}", err)
    return rows


ACCURACY_BENCHMARKS = {"integration_accuracy": bench_integration_accuracy}
