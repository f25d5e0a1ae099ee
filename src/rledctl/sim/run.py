"""``simulate``: a scenario through one of the two backends, which run the same loop.

- ``"compiled"`` (default): the loop traced with CasADi, generated C compiled once and
  cached (:mod:`rledctl.sim.compiled`);
- ``"python"``: the loop evaluated with NumPy and Pinocchio's ABA
  (:mod:`rledctl.sim.python_backend`), the readable reference and the backend of plain
  Python controllers.

Both evaluate :func:`rledctl.sim.loop.closed_loop_sample` — one measurement model, one law,
one plant step (the exponential RK4 of :mod:`rledctl.sim.integrator`), one divergence
check — and agree to round-off (tests/test_compiled.py).
"""

from __future__ import annotations

import numpy as np

from rledctl.errors import ConfigError
from rledctl.sim.python_backend import run_python
from rledctl.sim.results import SimResult
from rledctl.sim.system import Setup

__all__ = ["BACKENDS", "as_setup", "limit_reports", "simulate"]

#: The backends ``simulate`` knows.
BACKENDS = ("compiled", "python")


def simulate(
    scenario,
    backend: str = "compiled",
    progress: bool | None = None,
    parametric_plant: bool = True,
    info: dict | None = None,
    compiled=None,
    keep_partial: bool | None = None,
) -> SimResult:
    """Run one closed loop: a :class:`~rledctl.sim.scenario.Scenario`, a path to its YAML, or a
    :class:`~rledctl.sim.system.Setup` already built from one (or by hand).

    The one public way to run a single simulation on either backend (many runs at once:
    :func:`rledctl.sim.ensemble.simulate_many`). A scenario is built once here; pass a built
    Setup to reuse what a caller already derived from it (``rledctl simulate`` checks the
    Setup it then runs).

    Args:
        scenario: the scenario object or file, or a built Setup.
        backend: ``"compiled"`` (default; CasADi's VM with one warning if there is no C
            compiler) or ``"python"`` (the reference, and the one for plain Python
            controllers). They run the same loop and agree to round-off, which the paper
            case's sgn(Ĩ) relay amplifies over seconds.
        progress: progress bar (None: automatic).
        parametric_plant: compiled backend only: the plant's inertial parameters and rotor
            inertias are inputs of the generated code rather than constants (the default), so
            runs that differ only in the plant's inertias or payload masses (a sweep) share
            one library (:func:`~rledctl.sim.compiled.build_closed_loop`); False compiles
            the numbers in.
        info: extra entries for the result's ``info``.
        compiled: compiled backend only: a :class:`~rledctl.sim.compiled.CompiledLoop` of
            this setup's structure to reuse (``compile_loop``; a tune's candidates, an
            accuracy probe), instead of tracing and loading the library again.
        keep_partial: on Ctrl-C (KeyboardInterrupt) or SIGTERM during the run: True returns
            the partial result (``info["status"] = "interrupted"``), False re-raises; None
            (default) as the enclosing :func:`rledctl.interrupt.partial_runs` says, and
            outside one re-raise, so that a caller's loop of runs stops (``rledctl
            simulate`` opts in).

    The peaks are those of every controller sample, not of the logged ones
    (:data:`~rledctl.sim.loop.PEAKS`): ``info["over_current_limit"]`` lists the joints
    whose peak |I| exceeded the actuators' ``current_limit`` and for how long (one line
    each; [] if none or no rating given); ``info["over_effort_limit"]`` the joints whose
    torque |K_N·I| exceeded the URDF's ``<limit effort>`` (:func:`limit_reports`: joint,
    limit, peak, time over, one line; [] if none);
    ``info["plant_friction"]`` the friction the plant simulated and where it came from
    (:meth:`~rledctl.sim.plant.RLEDPlant.friction_summary`, with a ``dropped`` line when
    the URDF's damping or friction was not simulated).
    """
    if backend not in BACKENDS:
        raise ConfigError(f"unknown backend '{backend}' (available: {', '.join(BACKENDS)})")
    setup = as_setup(scenario)
    info = {"scenario": setup.name, **(info or {})}
    if keep_partial is not None:
        from rledctl.interrupt import partial_runs

        with partial_runs(bool(keep_partial)):
            return simulate(
                scenario=setup,
                backend=backend,
                progress=progress,
                parametric_plant=parametric_plant,
                info=info,
                compiled=compiled,
            )
    if backend == "compiled":
        from rledctl.sim.compiled import run_compiled

        result = run_compiled(
            setup, info, progress, runner=compiled, parametric_plant=parametric_plant
        )
    else:
        if compiled is not None:
            raise ConfigError("simulate: a compiled loop is reused by the compiled backend only")
        result = run_python(setup, info, progress)
    result.info.update(limit_reports(setup.plant, result))
    result.info["plant_friction"] = setup.plant.friction_summary()
    return result


def limit_reports(plant, result: SimResult) -> dict[str, list]:
    """``over_current_limit`` (lines, :meth:`~rledctl.model.actuators.ActuatorSet.
    over_current_limit`) and ``over_effort_limit`` (records, :meth:`~rledctl.sim.plant.
    RLEDPlant.effort_limit_records`) of a run on ``plant``: the peak |I| [A] and |K_N·I|
    [N·m] (true K_N) over every controller sample (:meth:`SimResult.peak_abs`) and the time
    [s] over each limit the loop counted (``info["time_over_*_limit"]``; zero if absent)."""
    peak = result.peak_abs("I")
    zero = [0.0] * plant.n
    over_current = result.info.get("time_over_current_limit") or zero
    over_effort = result.info.get("time_over_effort_limit") or zero
    KN = np.asarray(plant.actuators.KN, float)
    return {
        "over_current_limit": plant.actuators.over_current_limit(peak, over_current),
        "over_effort_limit": plant.effort_limit_records(KN * peak, over_effort),
    }


def as_setup(scenario) -> Setup:
    """``scenario`` built into a :class:`~rledctl.sim.system.Setup`: a Setup as it is, a
    :class:`~rledctl.sim.scenario.Scenario` built, a path loaded and built."""
    if isinstance(scenario, Setup):
        return scenario
    from rledctl.sim.scenario import Scenario, load_scenario

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    return scenario.build()
