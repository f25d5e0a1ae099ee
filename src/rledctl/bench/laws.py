"""A user's law timed against the redesign on the compiled backend (``rledctl bench``).

Both rows measure the same thing: the per-sample CPU time of ``run_compiled`` with the
user's law / the same with the built-in redesign, on the same arm, trajectory, initial
state and loop settings, in one run (interleaved repeats, median ratio; the generated C
alone — one chunk call, no Python driver — is in the details). The goal, ≤ 1.5, is issue
11's: a law written outside rledctl is not a second-class citizen of the generated C.

- ``custom_law_vs_redesign`` (part of every ``rledctl bench``): the example law
  :class:`~rledctl.control.examples.PDCurrent`, registered under :data:`USER_LAW`, per
  robot on :func:`rledctl.bench.loop.closed_loop_setup` (the paper case on two_link, the
  redesign with a boundary layer on ur5 and panda).
- ``law_vs_redesign`` (``rledctl bench --law FILE[:NAME] [--scenario S]``,
  :func:`bench_law`): any law — a plugin file and the name it registers, or a controller
  file ``{plugin, name, gains}`` — on any scenario (default the paper case).

Each benchmark is ``bench_*(ctx, settings) -> list[BenchRow]`` as in :mod:`rledctl.bench.core`;
:func:`law_timing_row` is the measurement both share.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from rledctl.bench.core import BenchRow, RobotContext, Settings, machine_info
from rledctl.control import LawContext, available_laws, build_law, load_plugin
from rledctl.control.examples import register_pd_current
from rledctl.errors import ConfigError
from rledctl.sim.scenario import Scenario

__all__ = [
    "LAW_BENCHMARKS",
    "USER_LAW",
    "bench_custom_law_vs_redesign",
    "bench_law",
    "law_controller",
    "law_timing_row",
]

#: Registry name of the benchmark's example user law.
USER_LAW = "bench_pd_current"

#: Goal of the per-sample ratio user law / redesign (every robot).
GOAL = 1.5


# --------------------------------------------------------------------------- the measurement


def law_timing_row(
    user,
    redesign,
    settings: Settings,
    *,
    benchmark: str,
    robot: str,
    quantity: str,
    details: dict | None = None,
) -> BenchRow:
    """Per-sample ``run_compiled`` CPU time of the Setup ``user`` / the Setup ``redesign``.

    CPU time of this thread (``time.thread_time``) per simulated sample, as in
    :func:`rledctl.bench.loop.bench_closed_loop_vs_aba`; each run lasts a whole number of
    chunks (2 quick, 10 full) at the setups' Ts, whatever their duration. The pair
    alternates its order every repeat (ABBA), so a drift of the machine's load weighs on
    both alike; a warm-up run of each comes first (first calls, the law's first trace).

    Raises:
        ConfigError: a run diverged or stopped early (one line: time it where it runs).
    """
    from rledctl.bench.loop import chunk_arrays
    from rledctl.sim.compiled import SAMPLES_PER_CALL, compile_loop, run_compiled

    chunks = 2 if settings.quick else 10
    steps = chunks * SAMPLES_PER_CALL - 1
    setups = {}
    for which, s in (("user", user), ("redesign", redesign)):
        timed = replace(s.settings, duration=steps * s.settings.Ts, progress=False)
        setups[which] = s.with_changes(settings=timed)
    runners = {k: compile_loop(s) for k, s in setups.items()}
    wall: dict[str, list[float]] = {k: [] for k in setups}
    chunk: dict[str, list[float]] = {k: [] for k in setups}

    def run(which: str) -> float:
        setup, runner = setups[which], runners[which]
        w0, t0 = time.perf_counter(), time.thread_time()
        res = run_compiled(setup, progress=False, runner=runner)
        t, w = time.thread_time() - t0, time.perf_counter() - w0
        if res.info["status"] != "ok" or int(res.info["steps"]) != steps:
            div = res.info.get("divergence") or {}
            raise ConfigError(
                f"bench: the law '{setup.controller.name}' on {robot} stopped at t = "
                f"{div.get('t', float('nan')):.4g} s ({div.get('cause', res.info['status'])}) "
                f"within the {steps * setup.settings.Ts:.3g} s timed: time it on a scenario "
                "where it runs"
            )
        wall[which].append(w / steps)
        return t / steps

    def chunk_only(which: str) -> float:
        setup, runner = setups[which], runners[which]
        loop = runner.loop
        X, R, Z = chunk_arrays(runner, setup)
        t0 = time.thread_time()
        runner(X, R, np.ascontiguousarray(loop.p_value, float), np.empty_like(X), Z)
        return (time.thread_time() - t0) / runner.samples

    for which in setups:  # warm-up
        run(which), chunk_only(which)
    for values in wall.values():
        values.clear()
    times: dict[str, list[float]] = {k: [] for k in setups}
    for i in range(settings.repeats):
        order = ("user", "redesign") if i % 2 == 0 else ("redesign", "user")
        for which in order:
            times[which].append(run(which))
            chunk[which].append(chunk_only(which))
    ratios = [u / h for u, h in zip(times["user"], times["redesign"], strict=True)]
    chunk_ratios = [u / h for u, h in zip(chunk["user"], chunk["redesign"], strict=True)]
    wall_ratios = [u / h for u, h in zip(wall["user"], wall["redesign"], strict=True)]
    step = {k: r.loop.step for k, r in runners.items()}
    return BenchRow(
        benchmark=benchmark,
        robot=robot,
        quantity=f"{quantity}, {steps} samples, median of {settings.repeats}",
        value=statistics.median(ratios),
        unit="ratio",
        goal=GOAL,
        details={
            "user_us": 1e6 * statistics.median(times["user"]),
            "redesign_us": 1e6 * statistics.median(times["redesign"]),
            "ratios": ratios,
            "chunk_only_ratio": statistics.median(chunk_ratios),
            "chunk_only_us": {k: 1e6 * statistics.median(v) for k, v in chunk.items()},
            "wall_ratio": statistics.median(wall_ratios),
            "step_instructions": {k: f.n_instructions() for k, f in step.items()},
            "user_law": setups["user"].controller.name,
            "redesign": setups["redesign"].controller.name,
            "samples": steps,
            "Ts": setups["user"].settings.Ts,
            "compiled": all(r.compiled for r in runners.values()),
            "clock": "thread_time",
            **(details or {}),
        },
    )


# --------------------------------------------------------------------------- the example law


def bench_custom_law_vs_redesign(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """The example law (:class:`~rledctl.control.examples.PDCurrent`) / the redesign on
    :func:`rledctl.bench.loop.closed_loop_setup` of the robot (:func:`law_timing_row`)."""
    from rledctl.bench.loop import closed_loop_setup

    register_pd_current(USER_LAW)  # idempotent: a re-registration replaces it
    base = closed_loop_setup(ctx, 1.0)
    law_ctx = LawContext(
        base.robot,
        base.regressor or ctx.regressor,
        base.actuators,
        base.trajectory,
        base.settings.Ts,
        base.plant,
    )
    user = base.with_changes(controller=build_law(USER_LAW, {}, law_ctx))
    row = law_timing_row(
        user,
        base,
        settings,
        benchmark="custom_law_vs_redesign",
        robot=ctx.name,
        quantity="per-sample run_compiled, a user's law (pd_current) / the redesign",
    )
    return [row]


#: The law benchmarks of every ``rledctl bench``, in run order: name → function.
LAW_BENCHMARKS = {"custom_law_vs_redesign": bench_custom_law_vs_redesign}


# --------------------------------------------------------------------------- any law


def law_controller(spec: str) -> dict:
    """The scenario ``controller`` section of ``rledctl bench --law``'s argument.

    ``spec`` is a controller file (``.yaml``/``.yml``: ``{name, gains, plugin}``, the plugin
    relative to it), or a plugin ``FILE.py[:NAME]``: the file is imported and NAME is the law
    it registers (it may be left out when the file registers exactly one); no gains.

    Raises:
        ConfigError: the file is missing, registers no law, or several without a NAME.
    """
    from rledctl.sim.scenario import read_controller_file

    if spec.endswith((".yaml", ".yml")):
        return read_controller_file(spec)
    path, _, name = spec.partition(".py:") if ".py:" in spec else (spec, "", "")
    if name or spec.endswith(".py:"):
        path = path + ".py"
    if not path.endswith(".py"):
        raise ConfigError(
            f"bench --law {spec}: give a plugin FILE.py[:NAME] or a controller file (.yaml)"
        )
    before = set(available_laws())
    load_plugin(str(Path(path).resolve()))
    new = [n for n in available_laws() if n not in before]
    if not name:
        if len(new) != 1:
            found = ", ".join(new) if new else "none it had not registered already"
            raise ConfigError(
                f"bench --law {spec}: the file registers {found}: name the law, {path}:NAME"
            )
        name = new[0]
    if name not in available_laws():
        raise ConfigError(
            f"bench --law {spec}: no law '{name}' (registered: {', '.join(available_laws())})"
        )
    return {"plugin": str(Path(path).resolve()), "name": name}


def bench_law(
    law: str,
    scenario: str | Path | Scenario | None = None,
    quick: bool = False,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """``rledctl bench --law``: the law ``law`` (:func:`law_controller`) / the redesign on
    ``scenario`` (default the paper case, configs/two_link_paper.yaml), in one run.

    The redesign is the scenario's own controller when it is ``hybrid``, else ``hybrid``
    with ``gains: auto`` on the scenario; the user's law gets the scenario's gains when the
    scenario's controller is that law, else those of ``law`` (a controller file's) or its
    factory's defaults.

    Returns:
        The result of :func:`rledctl.bench.run.run_benchmarks` (``machine``, ``settings``,
        ``results`` with one ``law_vs_redesign`` row, ``goals_met``, ``wall_time_s``).
    """
    from rledctl.sim.scenario import canonical_scenario_path, load_scenario

    say = progress or (lambda _msg: None)
    settings = Settings.for_mode(quick)
    t0 = time.perf_counter()
    if isinstance(scenario, Scenario):  # rledctl bench SCENARIO | ROBOT ACTUATORS --law
        sc = scenario
    else:
        sc = load_scenario(scenario if scenario is not None else canonical_scenario_path())
    controller = law_controller(law)
    own = sc.spec.controller
    if "gains" not in controller:
        controller["gains"] = own.gains if own.name == controller["name"] else {}
    user_sc = sc.with_updates(controller=controller)
    if own.name == "hybrid":
        redesign_sc = sc
    else:
        redesign_sc = sc.with_updates(
            controller={"name": "hybrid", "gains": "auto", "plugin": None}
        )
    say(f"{sc.name}: building the law '{controller['name']}' and the redesign")
    user, redesign = user_sc.build(), redesign_sc.build()
    say(f"{sc.name}: timing '{controller['name']}' against the redesign")
    row = law_timing_row(
        user,
        redesign,
        settings,
        benchmark="law_vs_redesign",
        robot=str(user.plant.robot.name),
        quantity=(
            f"per-sample run_compiled, the law '{controller['name']}' / the redesign, "
            f"on '{sc.name}'"
        ),
        details={"scenario": str(sc.where()), "law_spec": law},
    )
    return {
        "machine": machine_info(),
        "settings": {
            **{k: getattr(settings, k) for k in ("samples", "repeats", "seed")},
            "quick": quick,
            "law": law,
            "scenario": str(sc.where()),
        },
        "results": [row.as_dict()],
        "goals_met": row.met is not False,
        "wall_time_s": time.perf_counter() - t0,
    }
