"""Benchmark of a user's law on the compiled backend (part of ``rledctl bench``).

``custom_law_vs_redesign``: per robot, the per-sample CPU time of ``run_compiled`` with a
user's law / the same with the built-in redesign, on the same arm, trajectory, initial state
and loop settings (:func:`rledctl.bench.loop.closed_loop_setup`: the paper case on two_link,
the redesign with a boundary layer on ur5 and panda), interleaved repeats, median ratio;
goal ≤ 1.5 (issue 11: a law written outside rledctl is not a second-class citizen of the
generated C). The generated C alone (one chunk call, no Python driver) is in the details.

The user's law is :class:`~rledctl.control.examples.PDCurrent`, the example law written as a
user would (a :class:`Law` subclass against :mod:`rledctl.ops`), registered under
:data:`USER_LAW` and built by name as a scenario's ``controller: {name: ...}`` would be (the
tests load the same law through a plugin file, tests/custom_laws.py); what is measured — the
traced sample in the generated C — does not depend on how the class was imported.

Each benchmark is ``bench_*(ctx, settings) -> list[BenchRow]`` as in :mod:`rledctl.bench.core`.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import replace

import numpy as np

from rledctl.bench.core import BenchRow, RobotContext, Settings
from rledctl.bench.loop import closed_loop_setup
from rledctl.control import LawContext, build_law
from rledctl.control.examples import register_pd_current

__all__ = ["LAW_BENCHMARKS", "USER_LAW", "bench_custom_law_vs_redesign"]

#: Registry name of the benchmark's user law.
USER_LAW = "bench_pd_current"

#: Goal of the per-sample ratio user law / redesign (every robot).
GOAL = 1.5


# --------------------------------------------------------------------------- the benchmark


def bench_custom_law_vs_redesign(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """Per-sample ``run_compiled`` time, user law / redesign, same setup, interleaved.

    CPU time of this thread (``time.thread_time``) per simulated sample, as in
    :func:`rledctl.bench.loop.bench_closed_loop_vs_aba`; the run lasts a whole number of
    chunks (2 quick, 10 full). The pair alternates its order every repeat (ABBA), so a
    drift of the machine's load weighs on both alike.
    """
    from rledctl.sim.compiled import SAMPLES_PER_CALL, compile_loop, run_compiled

    register_pd_current(USER_LAW)  # idempotent: a re-registration replaces it
    chunks = 2 if settings.samples < 1000 else 10
    base = closed_loop_setup(ctx, 1.0)
    steps = chunks * SAMPLES_PER_CALL - 1
    base = base.with_changes(settings=replace(base.settings, duration=steps * base.settings.Ts))
    law_ctx = LawContext(
        base.robot,
        base.regressor or ctx.regressor,
        base.actuators,
        base.trajectory,
        base.settings.Ts,
        base.plant,
    )
    setups = {
        "user": base.with_changes(controller=build_law(USER_LAW, {}, law_ctx)),
        "redesign": base,
    }
    runners = {k: compile_loop(s) for k, s in setups.items()}
    wall: dict[str, list[float]] = {k: [] for k in setups}
    chunk: dict[str, list[float]] = {k: [] for k in setups}

    def run(which: str) -> float:
        setup, runner = setups[which], runners[which]
        w0, t0 = time.perf_counter(), time.thread_time()
        res = run_compiled(setup, progress=False, runner=runner)
        t, w = time.thread_time() - t0, time.perf_counter() - w0
        if res.info["status"] != "ok" or int(res.info["steps"]) != steps:
            raise RuntimeError(f"{ctx.name}, {which} law: {res.info['divergence']}")
        wall[which].append(w / steps)
        return t / steps

    def chunk_only(which: str) -> float:
        setup, runner = setups[which], runners[which]
        loop = runner.loop
        X = loop.initial_state(setup.q0, setup.q_dot0, setup.I0)
        R = np.zeros((runner.samples, loop.n_r))
        t = np.arange(runner.samples) * setup.settings.Ts
        R[:, 0] = t
        n = loop.n
        for i, d in enumerate(setup.trajectory.evaluate(t)):
            R[:, 1 + i * n : 1 + (i + 1) * n] = d
        Z = np.empty((runner.blocks, loop.state.size + loop.signals.size))
        t0 = time.thread_time()
        runner(X, R, np.ascontiguousarray(loop.p_value, float), np.empty_like(X), Z)
        return (time.thread_time() - t0) / runner.samples

    for which in setups:  # warm-up: first calls, page faults, the law's first trace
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
    details = {
        "user_us": 1e6 * statistics.median(times["user"]),
        "redesign_us": 1e6 * statistics.median(times["redesign"]),
        "ratios": ratios,
        "chunk_only_ratio": statistics.median(chunk_ratios),
        "chunk_only_us": {k: 1e6 * statistics.median(v) for k, v in chunk.items()},
        "wall_ratio": statistics.median(wall_ratios),
        "step_instructions": {k: f.n_instructions() for k, f in step.items()},
        "user_law": USER_LAW,
        "redesign": base.controller.name,
        "samples": steps,
        "compiled": all(r.compiled for r in runners.values()),
        "clock": "thread_time",
    }
    return [
        BenchRow(
            benchmark="custom_law_vs_redesign",
            robot=ctx.name,
            quantity="per-sample run_compiled, a user's law (pd_current) / the redesign",
            value=statistics.median(ratios),
            unit="ratio",
            goal=GOAL,
            details=details,
        )
    ]


#: The law benchmarks, in run order: name → function.
LAW_BENCHMARKS = {"custom_law_vs_redesign": bench_custom_law_vs_redesign}
