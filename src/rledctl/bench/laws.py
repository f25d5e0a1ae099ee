"""Benchmark of a user's law on the compiled backend (part of ``rledctl bench``).

``custom_law_vs_redesign``: per robot, the per-sample CPU time of ``run_compiled`` with a
user's law / the same with the built-in redesign, on the same arm, trajectory, initial state
and loop settings (:func:`rledctl.bench.loop.closed_loop_setup`: the paper case on two_link,
the redesign with a boundary layer on ur5 and panda), interleaved repeats, median ratio;
goal ≤ 1.5 (issue 11: a law written outside rledctl is not a second-class citizen of the
generated C). The generated C alone (one chunk call, no Python driver) is in the details.

The user's law is :class:`PDCurrent` below, written as a user would (a :class:`Law` subclass
against :mod:`rledctl.control.ops`, built by name after :func:`register_law`), the same law
as ``tests/custom_laws.py``. It is defined here rather than loaded from a file because the
package cannot import tests/ and may be installed without the repository; what is measured —
the traced sample in the generated C — does not depend on how the class was imported (the
plugin path itself is tested in tests/test_laws.py).

Each benchmark is ``bench_*(ctx, settings) -> list[BenchRow]`` as in :mod:`rledctl.bench.core`.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import replace

import numpy as np

from rledctl.bench.core import BenchRow, RobotContext, Settings
from rledctl.bench.loop import closed_loop_setup
from rledctl.control import Law, LawContext, build_law, register_law, regressor_functions

__all__ = ["LAW_BENCHMARKS", "PDCurrent", "USER_LAW", "bench_custom_law_vs_redesign"]

#: Registry name of the benchmark's user law.
USER_LAW = "bench_pd_current"

#: Goal of the per-sample ratio user law / redesign (every robot).
GOAL = 1.5


# --------------------------------------------------------------------------- a user's law
# A user law, written as a user would (nothing below uses rledctl internals), registered
# with register_law and built by name, as a scenario's `controller: {name: ...}` would be.


class PDCurrent(Law):
    """PD with a backward-difference velocity, the nominal inverse dynamics through Φa and a
    proportional current loop (velocity-free: inputs q and I)::

        q̇_k ≈ (q_k − q_{k−1})/Ts            (q̇_d at sample 0)
        a = q̈d − Kd (q̇ − q̇d) − Kp q̃
        I_d = Φa(q, q̇d, a) α_ak(nominal)
        u = R0 I_d + Ke0 q̇ + L0 ω_c (I_d − I)

    Kp [1/s²], Kd [1/s], ω_c [rad/s] (default 0.2/Ts).
    """

    name = USER_LAW
    inputs = ("q", "I")

    def __init__(self, ctx, Kp=400.0, Kd=40.0, current_bandwidth=None):
        super().__init__(ctx.regressor.n, ctx.Ts)
        self.trajectory = ctx.trajectory
        act = ctx.actuators.nominal()
        self.alpha = np.asarray(ctx.regressor.alpha_ak(ctx.robot, act), float)
        self.R0, self.Ke0, self.L0 = (np.asarray(getattr(act, k), float) for k in ("R", "Ke", "L"))
        self.Kp, self.Kd = float(Kp), float(Kd)
        self.wc = 0.2 / ctx.Ts if current_bandwidth is None else float(current_bandwidth)
        self.functions = regressor_functions(ctx.regressor)

    def initial_state(self):
        return {"q_prev": np.zeros(self.n)}

    def parameters(self):
        return {
            "Kp": np.array([self.Kp]),
            "Kd": np.array([self.Kd]),
            "alpha": self.alpha,
            "R0": self.R0,
            "Ke0": self.Ke0,
            "L_wc": self.L0 * self.wc,
            "inv_Ts": np.array([1.0 / self.Ts]),
        }

    def update(self, ops, x, y, r, p, first):
        q, I = y["q"], y["I"]
        q_dot = ops.where(first, r["qd_dot"], (q - x["q_prev"]) * p["inv_Ts"])
        a = r["qd_ddot"] - p["Kd"] * (q_dot - r["qd_dot"]) - p["Kp"] * (q - r["q_d"])
        phi = ops.call(self.functions["phi_a"], q, r["qd_dot"], a)
        I_d = ops.mtimes(phi, p["alpha"])
        u = p["R0"] * I_d + p["Ke0"] * q_dot + p["L_wc"] * (I_d - I)
        return u, {"I_d": I_d}, {"q_prev": q}


def make_pd_current(gains, ctx):
    return PDCurrent(ctx, **gains)


# --------------------------------------------------------------------------- the benchmark


def bench_custom_law_vs_redesign(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """Per-sample ``run_compiled`` time, user law / redesign, same setup, interleaved.

    CPU time of this thread (``time.thread_time``) per simulated sample, as in
    :func:`rledctl.bench.loop.bench_closed_loop_vs_aba`; the run lasts a whole number of
    chunks (2 quick, 10 full). The pair alternates its order every repeat (ABBA), so a
    drift of the machine's load weighs on both alike.
    """
    from rledctl.sim.compiled import SAMPLES_PER_CALL, compile_loop, run_compiled

    register_law(USER_LAW, make_pd_current)  # idempotent: a re-registration replaces it
    chunks = 2 if settings.samples < 1000 else 10
    base = closed_loop_setup(ctx, 1.0)
    steps = chunks * SAMPLES_PER_CALL - 1
    base = replace(base, settings=replace(base.settings, duration=steps * base.settings.Ts))
    law_ctx = LawContext(
        base.robot,
        base.regressor or ctx.regressor,
        base.actuators,
        base.trajectory,
        base.settings.Ts,
        base.plant,
    )
    setups = {
        "user": replace(base, controller=build_law(USER_LAW, {}, law_ctx)),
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
