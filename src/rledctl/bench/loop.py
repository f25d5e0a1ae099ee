"""Benchmarks of the compiled closed loop (part of ``rledctl bench``).

Also run alone by ``benchmarks/bench_closed_loop.py`` (writes benchmarks/results/closed_loop.json).

Per robot, as ratios measured in the same run and interleaved (rledctl.bench.core):

- ``step_causes`` (full run): the per-sample cost of the step with one change at a time
  (-O3, logging every sample / every 100th, one joint group / each joint alone, plant
  friction, the law's friction columns, the plant's numbers compiled in, the nested MX chain
  of the earlier chunk, CasADi's C with its null test at every input read, CasADi's if_else
  as it writes it, -O1) over the
  base step's: what a regression is made of;
- ``step_breakdown`` (full run): one sample's operations by part (the ABA, Φa, the law,
  α̂'s projection, the integrator's linear part) and kind (add, mul, div, sin/cos, sqrt,
  selects, comparisons), each part's C alone timed on the run's states, and the share of the
  step that depends on the reference only;
- ``closed_loop_vs_aba``: per-sample CPU time of ``run_compiled`` (measurement, controller,
  ``substeps`` exponential RK4 steps of the plant = 4·substeps ABAs — one step, 4 ABAs, by
  default —, logging, the Python driver per chunk) / one ``pin.aba`` call from a Python
  loop; goal ≤ 0.35 (two_link), ≤ 1.0 (ur5), ≤ 1.2 (panda) (issue 32); its details hold the
  samples run one at a time (a partial last block, the last sample) and their cost in the
  library's step against CasADi's VM (which ran them before: ~0.4 ms a sample), the part of
  a sample spent outside the chunk (``python_side_us``) and in it the reference's share
  (``reference_us``: a chunk's rows of the trajectory, ``fill_reference``) and the log's
  (``log_us``: ``log_chunk`` copying the logged rows into fresh memory);
- ``simulate_vs_aba`` (ur5, panda): CPU time of a whole ``simulate()`` of the shipped 10 s
  config (configs/ur5.yaml, configs/panda.yaml; loading, set-up, the run, the result; warm
  caches) / (one ``pin.aba`` call × its samples); goal ≤ 1.3 (ur5), ≤ 1.5 (panda) (issue 32);
  its details split a sample: the config's own chunk (``chunk_us``, ``chunk_ratio``: its law
  and plant are not closed_loop_vs_aba's), the rest (``beyond_chunk_us``; of it the run's
  ``run_beyond_chunk_us``, ``reference_us``, and ``load_build_us``, ``keyed_start_us``);
- ``compiled_vs_python``: per-sample python backend / compiled backend on the same setup;
- ``closed_loop_compile``: first build in a fresh ``RLEDCTL_CACHE_DIR`` (SX step, MX chunk, C,
  gcc, load; goal ≤ 60 s for panda) and cached start-up (the same with the library found in a
  second fresh cache holding a copy; goal ≤ 0.5 s) — absolute, machine-dependent times;
- ``long_run_memory`` (two_link): peak RSS of a subprocess running the paper case for 1000 s at
  Ts = 1e-4 s logged every 1 ms (10⁷ samples, 10⁶ rows); goal ≤ 1 GiB.

The setups: two_link is configs/two_link_paper.yaml; ur5 and panda (7 arm joints) get a simple
actuator set (L = 1 mH, R = 1 Ω, K_N = 10 N·m/A, J = 0.5 kg·m²), sinusoids about the reference
posture and the redesign with a boundary layer (stable on both without tuning).

Each benchmark is ``bench_*(ctx, settings) -> list[BenchRow]`` as in :mod:`rledctl.bench.core`.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from rledctl.bench.core import (
    BenchRow,
    RobotContext,
    Settings,
    not_in_quick_run,
    time_fresh_and_cached,
)
from rledctl.interrupt import run_process


def _configs() -> Path:
    from rledctl.sim.scenario import canonical_scenario_path

    return canonical_scenario_path().parent


#: Goals of the per-sample ratio, by robot (others: context only; issue 32).
STEP_GOALS = {"two_link": 0.35, "ur5": 1.0, "panda": 1.2}

#: Goals of a whole simulate() of the shipped 10 s config over its samples' pin.aba calls.
SIMULATE_GOALS = {"ur5": 1.3, "panda": 1.5}


def closed_loop_setup(ctx: RobotContext, duration: float, **simulation):
    """The benchmark's setup of a robot (module docstring), lasting ``duration`` [s]."""
    from rledctl.control import HybridAdaptiveRobust, HybridGains
    from rledctl.model.actuators import ActuatorSet
    from rledctl.model.trajectory import Sinusoid
    from rledctl.sim.loop import LoopSettings
    from rledctl.sim.plant import RLEDPlant
    from rledctl.sim.scenario import load_scenario
    from rledctl.sim.system import Setup

    if ctx.name == "two_link":
        sim = {"duration": duration, **simulation}
        return (
            load_scenario(_configs() / "two_link_paper.yaml").with_updates(simulation=sim).build()
        )
    robot = ctx.robot
    joints = {j: {"L": 1e-3, "R": 1.0, "KN": 10.0, "J": 0.5} for j in robot.joint_names}
    actuators = ActuatorSet.from_dict({"joints": joints}, robot)
    trajectory = Sinusoid(robot.q_reference, 0.2, 0.3)
    gains = HybridGains(kappa=5.0, gamma=math.sqrt(30.0), Gamma=0.5, sigma=50.0, boundary_layer=2.0)
    Ts = simulation.pop("Ts", 1e-4)
    controller = HybridAdaptiveRobust(ctx.regressor, actuators, gains, trajectory, Ts, robot)
    q_d0, qd_dot0, _, _ = trajectory.evaluate(0.0)
    settings = LoopSettings(**{"Ts": Ts, "duration": duration, "log_every": 10, **simulation})
    plant = RLEDPlant(robot, actuators)
    return Setup.from_plant(plant, controller, trajectory, q_d0 + 0.02, qd_dot0, settings=settings)


def bench_closed_loop_vs_aba(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """Per-sample ``run_compiled`` time / one ``pin.aba`` call from Python, interleaved.

    Times are the CPU time of this thread (``time.thread_time``), so that the time slices a
    shared machine gives to other processes count in neither (the wall times, which they
    do count in, are in the details). The run lasts a whole number of chunks (10 in full
    mode): a run is padded up to whole chunks, at most one chunk (4000 samples) per run.
    """
    import pinocchio as pin

    from rledctl.sim.compiled import SAMPLES_PER_CALL, compile_loop, run_compiled

    chunks = 2 if settings.quick else 10
    setup = closed_loop_setup(ctx, 1.0)
    steps = chunks * SAMPLES_PER_CALL - 1
    setup = setup.with_changes(settings=replace(setup.settings, duration=steps * setup.settings.Ts))
    runner = compile_loop(setup)
    model = setup.plant.model
    data = model.createData()
    rng = np.random.default_rng(settings.seed)
    N = settings.samples * 5
    q = setup.robot.to_pin_q(setup.robot.random_configuration(rng, N))
    v, tau = rng.normal(size=(N, ctx.robot.n)), rng.normal(size=(N, ctx.robot.n))
    wall: dict[str, list[float]] = {"compiled": [], "aba": [], "chunk": []}

    def compiled() -> float:
        w0, t0 = time.perf_counter(), time.thread_time()
        res = run_compiled(setup, progress=False, runner=runner)
        t, w = time.thread_time() - t0, time.perf_counter() - w0
        assert res.info["status"] == "ok", res.info["divergence"]
        assert int(res.info["steps"]) == steps
        wall["compiled"].append(w / steps)
        return t / steps

    def chunk_only() -> float:
        X, R, Z = chunk_arrays(runner, setup)  # r as run_compiled fills it
        w0, t0 = time.perf_counter(), time.thread_time()
        runner(X, R, runner.loop.p_value, np.empty_like(X), Z)
        wall["chunk"].append((time.perf_counter() - w0) / runner.samples)
        return (time.thread_time() - t0) / runner.samples

    def aba_loop() -> float:
        aba = pin.aba
        w0, t0 = time.perf_counter(), time.thread_time()
        for k in range(N):
            aba(model, data, q[k], v[k], tau[k])
        wall["aba"].append((time.perf_counter() - w0) / N)
        return (time.thread_time() - t0) / N

    compiled(), aba_loop(), chunk_only()  # warm-up
    for values in wall.values():
        values.clear()
    t_c, t_a, t_k = [], [], []
    for _ in range(settings.repeats):
        t_c.append(compiled())
        t_a.append(aba_loop())
        t_k.append(chunk_only())
    ratios = [c / a for c, a in zip(t_c, t_a, strict=True)]
    ratios_chunk = [c / a for c, a in zip(t_k, t_a, strict=True)]
    reference_us = 1e6 * _reference_cost(runner, setup)
    log_us = 1e6 * _log_cost(runner, setup)
    one_at_a_time = _one_at_a_time_cost(runner, setup)
    ratios_wall = [c / a for c, a in zip(wall["compiled"], wall["aba"], strict=True)]
    details = {
        "closed_loop_us": 1e6 * statistics.median(t_c),
        "chunk_only_us": 1e6 * statistics.median(t_k),
        "pin_aba_us": 1e6 * statistics.median(t_a),
        "ratios": ratios,
        "chunk_only_ratio": statistics.median(ratios_chunk),
        # outside the chunk, a sample: the reference (fill_reference: the trajectory's rows
        # for each chunk), the log (log_chunk: the logged rows copied into fresh memory) and
        # the rest (the driver, set-up and result of a run)
        "python_side_us": 1e6 * (statistics.median(t_c) - statistics.median(t_k)),
        "reference_us": reference_us,
        "log_us": log_us,
        "wall_ratio": statistics.median(ratios_wall),
        "wall_us": {k: 1e6 * statistics.median(v) for k, v in wall.items()},
        "step_instructions": runner.loop.step.n_instructions(),
        "aba_per_sample": 4 * runner.loop.substeps,
        "samples_per_call": runner.samples,
        "samples": steps,
        "compiled": runner.compiled,
        "clock": "thread_time",
        **one_at_a_time,
    }
    return [
        BenchRow(
            benchmark="closed_loop_vs_aba",
            robot=ctx.name,
            quantity=(
                f"per-sample run_compiled ({4 * runner.loop.substeps} ABAs + controller + "
                f"logging; {steps} samples) / one pin.aba call, median of {settings.repeats}"
            ),
            value=statistics.median(ratios),
            unit="ratio",
            goal=STEP_GOALS.get(ctx.name),
            details=details,
        )
    ]


def _reference_cost(runner, setup, repeats: int = 5) -> float:
    """CPU seconds a sample of filling one chunk's reference rows r (``fill_reference``: the
    trajectory evaluated in Python, as :class:`~rledctl.sim.compiled.Simulator` does before
    each chunk), median of ``repeats``."""
    from rledctl.sim.compiled import fill_reference

    R = np.zeros((runner.samples, runner.loop.n_r))
    t = np.arange(runner.samples) * setup.settings.Ts
    times = []
    for _ in range(repeats):
        t0 = time.thread_time()
        fill_reference(R, t, setup.trajectory, runner.loop.n)
        times.append((time.thread_time() - t0) / runner.samples)
    return statistics.median(times)


def _log_cost(runner, setup, chunks: int = 10, repeats: int = 3) -> float:
    """CPU seconds a sample of logging ``chunks`` compiled chunks (:func:`~rledctl.sim.
    compiled.log_chunk`: the logged rows of each chunk's Z and R copied into a fresh
    :class:`~rledctl.sim.run_record.RunLog`, as a run does), after one chunk computed Z;
    median of ``repeats``."""
    from rledctl.sim.compiled import fill_reference, log_chunk
    from rledctl.sim.run_record import RunLog

    loop, S, le = runner.loop, runner.samples, runner.loop.log_every
    X = loop.initial_state(setup.q0, setup.q_dot0, setup.I0)
    R = np.zeros((S, loop.n_r))
    fill_reference(R, np.arange(S) * setup.settings.Ts, setup.trajectory, loop.n)
    Z, X_end = np.empty((runner.blocks, loop.state.size + loop.signals.size)), np.empty_like(X)
    p = loop.p_value
    runner(X, R, p, X_end, Z)
    sig = loop.signals.slices
    size = {k: sig[k].stop - sig[k].start for k in ("alpha_hat", "delta_hat")}
    starts, steps = le * np.arange(runner.blocks), 10 * chunks * S  # no block holds the end
    times = []
    for _ in range(repeats):
        rows = chunks * runner.blocks
        log = RunLog(rows, loop.n, size["alpha_hat"], size["delta_hat"], loop.law_signals)
        t0 = time.thread_time()
        for _ in range(chunks):
            end = log_chunk(loop, setup, log, p, R, Z, X_end, R[:, 0], starts, 0, steps, loop.rows)
            assert end is None, end  # no replay: only the copies are timed
        times.append((time.thread_time() - t0) / (chunks * S))
    return statistics.median(times)


def _one_at_a_time_cost(runner, setup) -> dict:
    """The samples of ``setup``'s run that are not in whole compiled blocks (a partial last
    block and the last sample: run one at a time) and the CPU µs of one such sample in the
    library's step and in CasADi's VM (what ran them before issue 32)."""
    s = setup.settings
    steps = int(round(s.duration / s.Ts))
    le, S = runner.loop.log_every, runner.samples
    single = steps % S % le + 1  # the tail short of a block, and the last sample
    X = runner.loop.initial_state(setup.q0, setup.q_dot0, setup.I0)
    r = np.concatenate([[0.0], *setup.trajectory.evaluate(0.0), np.zeros(runner.loop.n)])
    p = runner.loop.p_value
    out = {}
    for name, call in (("library", runner.sample), ("vm", runner.loop.step)):
        call(X, r, p)
        t0 = time.thread_time()
        for _ in range(20):
            call(X, r, p)
        out[f"one_sample_{name}_us"] = 1e6 * (time.thread_time() - t0) / 20
    return {"samples_one_at_a_time": single, **out}


def bench_simulate_vs_aba(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """CPU time of a whole ``simulate()`` of configs/<robot>.yaml (10 s; loading, set-up,
    run, result; warm caches) / (one ``pin.aba`` call × its samples), interleaved."""
    import pinocchio as pin

    from rledctl.sim.compiled import compile_loop
    from rledctl.sim.run import simulate
    from rledctl.sim.scenario import load_scenario

    path = _configs() / f"{ctx.name}.yaml"
    if ctx.name not in SIMULATE_GOALS or not path.is_file():
        return []
    first = simulate(load_scenario(path), progress=False)  # warm: the library is cached
    steps = int(first.info["steps"])
    setup = load_scenario(path).build()
    runner = compile_loop(setup)
    model = setup.plant.model
    data = model.createData()
    rng = np.random.default_rng(settings.seed)
    N = settings.samples * 5
    robot = ctx.robot
    q = robot.to_pin_q(robot.random_configuration(rng, N))
    v, tau = rng.normal(size=(N, robot.n)), rng.normal(size=(N, robot.n))
    t_s, t_a, wall, setup_s = [], [], [], []
    parts: dict[str, list[float]] = {"load_build": [], "keyed_start": [], "run": [], "chunk": []}
    for _ in range(settings.repeats):
        w0, t0 = time.perf_counter(), time.thread_time()
        res = simulate(load_scenario(path), progress=False)
        t_s.append(time.thread_time() - t0)
        wall.append(time.perf_counter() - w0)
        setup_s.append(wall[-1] - float(res.info["wall_time_s"]))
        assert res.info["status"] == "ok", res.info["divergence"]
        t0 = time.thread_time()
        for k in range(N):
            pin.aba(model, data, q[k], v[k], tau[k])
        t_a.append((time.thread_time() - t0) / N)
        for name, seconds in _simulate_parts(path).items():
            parts[name].append(seconds)
    ratios = [s / (a * steps) for s, a in zip(t_s, t_a, strict=True)]
    part = {k: statistics.median(v) for k, v in parts.items()}
    aba_s = statistics.median(t_a)
    return [
        ctx.row(
            "simulate_vs_aba",
            f"whole simulate() of configs/{path.name} ({steps} samples; loading, set-up, run, "
            f"result; warm caches) / (one pin.aba call × {steps}), median of {settings.repeats}",
            statistics.median(ratios),
            "ratio",
            goal=SIMULATE_GOALS[ctx.name],
            simulate_s=statistics.median(t_s),
            wall_s=statistics.median(wall),
            outside_the_run_wall_s=statistics.median(setup_s),
            pin_aba_us=1e6 * aba_s,
            ratios=ratios,
            clock="thread_time",
            # where a sample of the whole simulate() goes (CPU µs a sample, a simulate()'s
            # parts timed between the repeats): the config's own compiled chunks in its run
            # (its law and plant differ from closed_loop_vs_aba's setup), the rest of the run
            # (reference, log, driver), loading and building the scenario, the keyed start
            chunk_us=1e6 * part["chunk"] / steps,
            chunk_ratio=part["chunk"] / steps / aba_s,
            beyond_chunk_us=1e6 * (statistics.median(t_s) - part["chunk"]) / steps,
            run_beyond_chunk_us=1e6 * (part["run"] - part["chunk"]) / steps,
            load_build_us=1e6 * part["load_build"] / steps,
            keyed_start_us=1e6 * part["keyed_start"] / steps,
            reference_us=1e6 * _reference_cost(runner, setup),
            step_instructions=runner.loop.step.n_instructions(),
        )
    ]


def _simulate_parts(path: Path) -> dict[str, float]:
    """CPU seconds of the parts of a simulate() of ``path``: ``load_build`` (load_scenario and
    build), ``keyed_start`` (compile_loop: the library found by the content key), ``run``
    (run_compiled with that runner) and, of the run, ``chunk`` (its compiled chunks' calls)."""
    from rledctl.sim.compiled import compile_loop, run_compiled
    from rledctl.sim.scenario import load_scenario

    t0 = time.thread_time()
    setup = load_scenario(path).build()
    t1 = time.thread_time()
    runner = _TimedChunks(compile_loop(setup))
    t2 = time.thread_time()
    run_compiled(setup, progress=False, runner=runner)  # type: ignore[arg-type]
    t3 = time.thread_time()
    return {"load_build": t1 - t0, "keyed_start": t2 - t1, "run": t3 - t2, "chunk": runner.cpu_s}


class _TimedChunks:
    """A :class:`~rledctl.sim.compiled.CompiledLoop` whose chunk calls add their CPU time
    to ``cpu_s`` (everything else delegated): a run's own chunks timed inside it."""

    def __init__(self, runner):
        self.runner, self.cpu_s = runner, 0.0

    def __getattr__(self, name):
        return getattr(self.runner, name)

    def __call__(self, *arrays) -> None:
        t0 = time.thread_time()
        self.runner(*arrays)
        self.cpu_s += time.thread_time() - t0


def bench_compiled_vs_python(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """Per-sample python backend time / compiled backend time on the same setup."""
    from rledctl.sim.compiled import compile_loop, run_compiled
    from rledctl.sim.run import simulate

    duration = 0.02 if settings.quick else 0.1
    setup = closed_loop_setup(ctx, duration)
    runner = compile_loop(setup)
    t_p, t_c = [], []
    for _ in range(max(1, settings.repeats // 2)):
        s = closed_loop_setup(ctx, duration)
        res = simulate(s, backend="python")
        t_p.append(res.info["wall_time_s"])
        long = setup.with_changes(settings=replace(setup.settings, duration=20 * duration))
        t_c.append(run_compiled(long, progress=False, runner=runner).info["wall_time_s"] / 20)
    speedup = statistics.median(t_p) / statistics.median(t_c)
    steps = int(round(duration / setup.settings.Ts))
    python_us, compiled_us = (1e6 * statistics.median(t) / steps for t in (t_p, t_c))
    quantity = (
        f"per-sample python backend ({duration:g} s run) / compiled backend "
        f"({20 * duration:g} s run) (speed-up)"
    )
    return [
        ctx.row(
            "compiled_vs_python",
            quantity,
            speedup,
            "ratio",
            python_us=python_us,
            compiled_us=compiled_us,
        )
    ]


def bench_closed_loop_compile(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """First build in a fresh cache and cached start-up (library copied to a second cache)."""
    from rledctl.sim.compiled import compile_loop

    setup = closed_loop_setup(ctx, 0.01)
    timed = time_fresh_and_cached(lambda: compile_loop(setup), usable=lambda r: r.compiled)
    if timed is None:
        return []
    runner, t_first, t_cached = timed
    return [
        ctx.row(
            "closed_loop_compile",
            "first build in a fresh cache (SX step + MX chunk + C + gcc + load)",
            t_first,
            "s",
            goal=60.0 if ctx.name == "panda" else None,
            step_instructions=runner.loop.step.n_instructions(),
        ),
        ctx.row(
            "closed_loop_compile",
            "cached start-up (the library and layouts found by the setup's content key, no "
            "trace; load)"
            if setup.content_key is not None
            else "cached start-up (SX step + MX chunk + C + hash + load)",
            t_cached,
            "s",
            goal=0.5,
        ),
    ]


_MEMORY_CHILD = """
import json, resource, sys, time
from rledctl.sim.scenario import load_scenario
from rledctl.sim.compiled import compile_loop, run_compiled
sim = {"duration": float(sys.argv[2]), "Ts": 1e-4, "log_every": 10}
setup = load_scenario(sys.argv[1]).with_updates(simulation=sim).build()
runner = compile_loop(setup)
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
res = run_compiled(setup, progress=False, runner=runner)
wall = time.perf_counter() - t0
arrays = sum(getattr(res, k).nbytes for k in ("t", "q", "q_des", "I", "I_des", "u",
                                                "alpha_hat", "delta_hat"))
print(json.dumps({"maxrss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                  "maxrss_before_run_kib": before, "wall_s": wall, "rows": int(res.t.size),
                  "log_bytes": arrays, "status": res.info["status"]}))
"""


def bench_long_run_memory(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """Peak RSS of a 1000 s paper-case run (Ts = 1e-4 s, 1 ms logging) in a subprocess."""
    if ctx.name != "two_link":
        return []
    duration = 10.0 if settings.quick else 1000.0
    proc = run_process(
        [
            sys.executable,
            "-c",
            _MEMORY_CHILD,
            str(_configs() / "two_link_paper.yaml"),
            str(duration),
        ],
        env=dict(os.environ),
    )
    if proc.returncode != 0:
        raise RuntimeError(f"memory benchmark failed: {proc.stderr.strip()[-500:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    return [
        BenchRow(
            benchmark="long_run_memory",
            robot=ctx.name,
            quantity=f"peak RSS of a {duration:g} s run at Ts = 1e-4 s, 1 ms logging (subprocess)",
            value=out["maxrss_kib"] / 2**20,
            unit="GiB",
            goal=1.0 if duration >= 1000 else None,
            details={**out, "simulated_s": duration, "samples": int(round(duration / 1e-4))},
        )
    ]


def chunk_arrays(runner, setup) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One compiled chunk's inputs from the start of ``setup``'s run: X₀ (the loop's initial
    state), R (samples, n_r) filled as a run fills it (:func:`~rledctl.sim.compiled.
    fill_reference`, no current noise) and an empty Z (blocks, nX + ny)."""
    from rledctl.sim.compiled import fill_reference

    loop = runner.loop
    X = loop.initial_state(setup.q0, setup.q_dot0, setup.I0)
    R = np.zeros((runner.samples, loop.n_r))
    fill_reference(R, np.arange(runner.samples) * setup.settings.Ts, setup.trajectory, loop.n)
    Z = np.empty((runner.blocks, loop.state.size + loop.signals.size))
    return X, R, Z


def _chunk_cost(runner, setup) -> float:
    """CPU seconds per sample of one compiled chunk of ``runner`` (as ``chunk_only``)."""
    X, R, Z = chunk_arrays(runner, setup)
    t0 = time.thread_time()
    runner(X, R, runner.loop.p_value, np.empty_like(X), Z)
    return (time.thread_time() - t0) / runner.samples


class _MXChain:
    """The chunk as it was compiled before issue 32 — CasADi's nested MX chain of the step
    (:func:`~rledctl.sim.compiled.closed_loop_chunk`, copies of X and Z at every level) — with
    a runner's step, blocks and flags, callable as a :class:`CompiledLoop` chunk."""

    def __init__(self, runner):
        from rledctl.sim.compiled import FLAGS, closed_loop_chunk, in_place_call, native_flags
        from rledctl.symbolic.codegen import compile_function

        self.loop, self.blocks, self.samples = runner.loop, runner.blocks, runner.samples
        chunk = closed_loop_chunk(runner.loop.step, runner.loop.log_every, runner.blocks)
        self._call = in_place_call(compile_function(chunk, FLAGS + native_flags()))

    def __call__(self, X0, R, p, X_end, Z) -> None:
        self._call((X0, R, p), (X_end, Z))


def _guarded_loop(runner, flags, **source_options):
    """``runner``'s loop with CasADi's C as it generates it (every input element read through
    its null test: ``loop_source(..., unguarded=False)``; or another ``loop_source`` option,
    ``source_options``) built with ``flags``: a :class:`~rledctl.sim.compiled.CompiledLoop`
    (its build time: C generation and gcc)."""
    import functools

    from rledctl.sim.compiled import CompiledLoop, loop_source
    from rledctl.symbolic.codegen import build_library

    loop = runner.loop
    t0 = time.perf_counter()
    options = source_options or {"unguarded": False}
    source = functools.partial(loop_source, loop.step, loop.log_every, **options)
    name = "rledctl_cl_loop_" + "_".join({"unguarded": "guarded"}.get(k, k) for k in options)
    lib = build_library(name, source, tuple(flags), None)
    return CompiledLoop(loop, runner.blocks, lib is not None, time.perf_counter() - t0, lib)


def bench_step_causes(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """What the per-sample cost is made of: the benchmark's step (``closed_loop_vs_aba``'s)
    against one change at a time, each compiled on its own, timed interleaved (CPU time of a
    whole chunk) — the compiler's -O3 or -O1 instead of -O2, CasADi's C with its null test
    at every input element read (at -O1: the loop before; at -O2), CasADi's if_else as it
    writes it (``loop_source(..., one_select=False)``), logging every sample or
    every 100th instead of every 10th, all joints in one integration group or each joint on its own,
    viscous + Coulomb friction in the plant (b = 2 N·m·s/rad, c = 1 N·m), and the law's
    friction columns. One row per change: its per-sample cost over the base step's (issue 32:
    name what moved), the plant's numbers compiled in instead of inputs, and the nested MX
    chain the chunk was before issue 32. Full run only (ten libraries to build)."""
    if settings.quick:
        return not_in_quick_run(
            ctx, "step_causes", "per-sample cost of -O3, logging, joint groups, friction"
        )
    from rledctl.control import HybridAdaptiveRobust
    from rledctl.sim.compiled import FLAGS, LOOP_FLAGS, compile_loop, native_flags
    from rledctl.sim.plant import PlantDeviations, RLEDPlant

    base = closed_loop_setup(ctx, 1.0)
    s = base.settings
    plant = RLEDPlant(
        base.robot, base.actuators, PlantDeviations(viscous_friction=2.0, coulomb_friction=1.0)
    )
    law = base.controller
    friction_law = HybridAdaptiveRobust(
        ctx.regressor.with_friction(("viscous", "coulomb")),
        law.actuators,
        law.gains,
        law.trajectory,
        law.Ts,
        base.robot,
    )
    o3 = tuple("-O3" if f == "-O2" else f for f in LOOP_FLAGS) + native_flags()
    variants = {
        "base": (base, {}),
        "-O3": (base, {"flags": o3}),
        "the unguarded C at -O1": (base, {"flags": FLAGS + native_flags()}),
        "log every sample": (base.with_changes(settings=replace(s, log_every=1)), {}),
        "log every 100th": (base.with_changes(settings=replace(s, log_every=100)), {}),
        "one joint group": (base.with_changes(settings=replace(s, coupling_threshold=0.0)), {}),
        "joints alone": (base.with_changes(settings=replace(s, coupling_threshold=1e9)), {}),
        "plant friction": (base.with_changes(plant=plant), {}),
        "law friction columns": (base.with_changes(controller=friction_law), {}),
        "the plant's numbers compiled in": (base, {"parametric_plant": False}),
    }
    runners = {k: (compile_loop(setup, **kw), setup) for k, (setup, kw) in variants.items()}
    build_s = {k: r.build_time_s for k, (r, _) in runners.items()}
    for label, flags in (
        ("CasADi's guarded C at -O1 (the loop before issue 32's unguarded reads)", FLAGS),
        ("CasADi's guarded C at -O2", LOOP_FLAGS),
    ):
        runners[label] = (_guarded_loop(runners["base"][0], flags + native_flags()), base)
        build_s[label] = runners[label][0].build_time_s
    label = "CasADi's if_else as it writes it (a select, its complement and their sum)"
    runners[label] = (
        _guarded_loop(runners["base"][0], LOOP_FLAGS + native_flags(), one_select=False),
        base,
    )
    build_s[label] = runners[label][0].build_time_s
    runners["the nested MX chain (the chunk before issue 32)"] = (
        _MXChain(runners["base"][0]),
        base,
    )
    times: dict[str, list[float]] = {k: [] for k in runners}
    for runner, setup in runners.values():  # warm-up
        _chunk_cost(runner, setup)
    for _ in range(settings.repeats):
        for k, (runner, setup) in runners.items():
            times[k].append(_chunk_cost(runner, setup))
    med = {k: statistics.median(v) for k, v in times.items()}
    rows = []
    for k, v in med.items():
        if k == "base":
            continue
        runner = runners[k][0]
        rows.append(
            BenchRow(
                benchmark="step_causes",
                robot=ctx.name,
                quantity=(
                    f"per-sample chunk cost with {k} / the base step's (unguarded C at -O2, log "
                    f"every 10th, joint groups from the tolerance, no friction, parametric "
                    f"plant, the C chunk driver), median of {settings.repeats}"
                ),
                value=v / med["base"],
                unit="ratio",
                details={
                    "us": 1e6 * v,
                    "base_us": 1e6 * med["base"],
                    "build_s": build_s.get(k),
                    "base_build_s": build_s["base"],
                    "step_instructions": runner.loop.step.n_instructions(),
                    "base_step_instructions": runners["base"][0].loop.step.n_instructions(),
                    "joint_groups": [list(g) for g in runner.loop.integrator.groups],
                },
            )
        )
    return rows


#: Operation kinds of :func:`bench_step_breakdown`: CasADi op code names → the kind counted.
_OP_KINDS = {
    **dict.fromkeys(("ADD", "SUB", "NEG"), "add/sub"),
    **dict.fromkeys(("MUL", "SQ", "TWICE"), "mul"),
    **dict.fromkeys(("DIV", "INV"), "div"),
    **dict.fromkeys(("SIN", "COS"), "sin/cos"),
    "SQRT": "sqrt",
    **dict.fromkeys(("FMIN", "FMAX"), "fmin/fmax"),
    "IF_ELSE_ZERO": "select",
    **dict.fromkeys(("LT", "LE", "EQ", "NE", "NOT", "AND", "OR"), "compare/logic"),
    **dict.fromkeys(("FABS", "FLOOR", "SIGN"), "fabs/floor/sign"),
}


def operation_counts(fn, depends_on: int | None = None) -> dict[str, int]:
    """The arithmetic of an SX Function by kind (:data:`_OP_KINDS`; ``other`` for the rest,
    inputs, outputs, constants and calls not counted), and ``total``. With ``depends_on``
    (an input index): only the operations that depend on none of the inputs but that one
    and constants (e.g. the reference r of the step: what a pass ahead of the loop could
    compute)."""
    import casadi as ca

    kinds = {getattr(ca, f"OP_{k}"): v for k, v in _OP_KINDS.items()}
    skip = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_CALL, ca.OP_PARAMETER}
    out: dict[str, int] = dict.fromkeys(sorted(set(_OP_KINDS.values())) + ["other"], 0)
    deps: dict[int, int] = {}  # work slot → bit set of the inputs it depends on
    for k in range(fn.n_instructions()):
        op, ins = fn.instruction_id(k), fn.instruction_input(k)
        if op == ca.OP_OUTPUT:
            continue
        d = 1 << ins[0] if op == ca.OP_INPUT else 0
        for j in ins if op != ca.OP_INPUT else ():
            d |= deps.get(j, 0) if j >= 0 else 0
        for j in fn.instruction_output(k):
            deps[j] = d
        if op in skip or (depends_on is not None and d != 1 << depends_on):
            continue
        out[kinds.get(op, "other")] += 1
    out["total"] = sum(out.values())
    return out


def bench_step_breakdown(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """What one sample of the benchmark's step (``closed_loop_vs_aba``'s) computes, by part
    and by kind of operation, each part's C alone timed on the run's own states (its
    generated C in a loop over 512 samples: :func:`~rledctl.symbolic.codegen.compile_batched`
    with :data:`~rledctl.sim.compiled.LOOP_FLAGS`) and its share of the whole chunk's
    per-sample time (value: time × uses a sample / the chunk's time a sample). Parts: the
    plant's ABA (4·substeps uses), the law's Φa(q, q̇d, q̈d), the whole law update (Φa, the
    filter, α̂'s update and projection, I_d, the voltage), the α̂ update and box projection
    alone, Φaα̂, and the exponential RK4's linear part and electrics (the residual N an
    opaque call). A part alone reads its inputs from and writes its outputs to memory, which
    the step keeps in registers (Φa's 6 × 140 numbers for ur5): its time is an upper bound of
    its share. A last row: the whole step's operations (ABAs expanded), and how many of
    them depend on the reference r only (what a pass ahead of the loop could compute). Full
    run only (six libraries to build)."""
    if settings.quick:
        return not_in_quick_run(ctx, "step_breakdown", "operations and C time by part")
    import casadi as ca

    from rledctl.control.law import Inputs
    from rledctl.ops import CASADI
    from rledctl.sim.compiled import (
        LOOP_FLAGS,
        build_closed_loop,
        compile_loop,
        inertia_pattern,
        native_flags,
    )
    from rledctl.symbolic.codegen import compile_batched
    from rledctl.symbolic.dynamics import aba_function, snapped_model

    setup = closed_loop_setup(ctx, 1.0)
    runner = compile_loop(setup)
    loop, law, plant = runner.loop, setup.controller, setup.plant
    n, le, N = loop.n, loop.log_every, 512
    X0, R, Z = chunk_arrays(runner, setup)
    p = np.ascontiguousarray(loop.p_value)
    chunk_s = _chunk_cost(runner, setup)
    runner(X0, R, p, np.empty_like(X0), Z)
    pick = np.linspace(0, runner.blocks - 1, N).astype(int)  # the run's states
    X, Rk = Z[pick, : loop.state.size], R[pick * le]
    sx, sp = loop.state.slices, loop.params.slices
    q, I = X[:, :n], X[:, 2 * n : 3 * n]
    qd, qdd = Rk[:, 1 + n : 1 + 2 * n], Rk[:, 1 + 2 * n : 1 + 3 * n]

    def par(name):
        return np.tile(p[sp[name]], (N, 1))

    parts: dict[str, tuple] = {}  # label → (Function, numeric inputs, uses a sample)
    aba = aba_function(snapped_model(plant.model), "rledctl_bd_aba", True, inertia_pattern(plant))
    aba_in = [q, X[:, n : 2 * n], par("plant.KN") * I, par("plant.inertias"), par("plant.armature")]
    parts["ABA (one)"] = (aba, aba_in, 4 * loop.substeps)
    phi = law.functions["phi_a"].casadi_function()
    parts["Φa(q, q̇d, q̈d)"] = (phi, [q, qd, qdd], 1)
    xs = {k: ca.SX.sym("x_" + k, np.size(v)) for k, v in law.initial_state().items()}
    ps = {k: ca.SX.sym("p_" + k, np.size(v)) for k, v in law.parameters().items()}
    qs, Is, first = ca.SX.sym("q", n), ca.SX.sym("I", n), ca.SX.sym("first")
    rs = {k: ca.SX.sym(k, n) for k in ("q_d", "qd_dot", "qd_ddot", "qd_dddot")}
    rs["t"] = ca.SX.sym("t")
    y = Inputs(law.name, tuple(law.inputs), {"q": qs, "I": Is})
    u, _, x_next = law.update(CASADI, xs, y, rs, ps, first)
    law_sym = [*xs.values(), qs, Is, rs["q_d"], rs["qd_dot"], rs["qd_ddot"], *ps.values(), first]
    law_fn = ca.Function("rledctl_bd_law", law_sym, [u, *x_next.values()], {"cse": True})
    law_in = [X[:, sx["law." + k]] for k in xs] + [q, I, Rk[:, 1 : 1 + n], qd, qdd]
    law_in += [par("law." + k) for k in ps] + [np.zeros((N, 1))]
    parts["law update (all of it)"] = (law_fn, law_in, 1)
    phi_sx = phi.call([qs, rs["qd_dot"], rs["qd_ddot"]])[0]
    nz = [(i, j) for j in range(phi_sx.shape[1]) for i in range(n) if not phi_sx[i, j].is_zero()]
    phi_in = ca.SX.zeros(*phi_sx.shape)
    for i, j in nz:
        phi_in[i, j] = ca.SX.sym(f"phi_{i}_{j}")
    phi_nz = ca.vertcat(*[phi_in[i, j] for i, j in nz])
    phis = np.array([np.asarray(phi(q[k], qd[k], qdd[k])) for k in range(N)])
    phi_num = np.stack([phis[:, i, j] for i, j in nz], axis=1)
    m = phi_sx.shape[1]
    z_dt, a_hat = ca.SX.sym("z_dt", n), ca.SX.sym("alpha_hat", m)
    sigma, lo, hi = ca.SX.sym("sigma", ps["sigma"].numel()), ca.SX.sym("lo", m), ca.SX.sym("hi", m)
    new_alpha = CASADI.clip(a_hat - sigma * ca.mtimes(phi_in.T, z_dt), lo, hi)
    proj = ca.Function("rledctl_bd_proj", [phi_nz, z_dt, a_hat, sigma, lo, hi], [new_alpha])
    alpha = X[:, sx["law.alpha_hat"]]
    z_num = 1e-6 * np.random.default_rng(settings.seed).normal(size=(N, n))
    bounds = [par("law.sigma"), par("law.theta_min"), par("law.theta_max")]
    parts["α̂ update + box projection"] = (proj, [phi_num, z_num, alpha, *bounds], 1)
    prod = ca.Function("rledctl_bd_phi_alpha", [phi_nz, a_hat], [ca.mtimes(phi_in, a_hat)])
    parts["Φa α̂"] = (prod, [phi_num, alpha], 1)
    integ, values = loop.integrator, setup.parameter_values()["integrator"]
    cs = {k: ca.SX.sym("c_" + k, np.size(v)) for k, v in values.items()}
    x_sym, u_sym, x_any = ca.SX.sym("x", 3 * n), ca.SX.sym("u", n), ca.SX.sym("x_any", 3 * n)
    residual = ca.Function("rledctl_bd_N", [x_any], [x_any[n : 2 * n]], {"never_inline": True})
    x1 = integ.step(CASADI, lambda x: residual(x), x_sym, u_sym, cs)
    step_fn = ca.Function("rledctl_bd_rk4", [x_sym, u_sym, *cs.values()], [x1], {"cse": True})
    rk4_in = [X[:, : 3 * n], X[:, sx["u_prev"]]] + [par("integrator." + k) for k in cs]
    parts["exponential RK4: linear part + electrics (N opaque)"] = (step_fn, rk4_in, loop.substeps)
    flags = LOOP_FLAGS + native_flags()
    rows = []
    for label, (fn, arrays, uses) in parts.items():
        fn = ca.Function(fn.name(), fn.sx_in(), [ca.densify(o) for o in fn.call(fn.sx_in())])
        batch = compile_batched(fn, flags)
        ns = float("nan")
        if batch is not None:
            arrays = [np.ascontiguousarray(a, dtype=float) for a in arrays]
            batch(*arrays)
            times = []
            for _ in range(max(5, settings.repeats)):
                t0 = time.thread_time()
                for _ in range(10):
                    batch(*arrays)
                times.append((time.thread_time() - t0) / (10 * N))
            ns = 1e9 * statistics.median(times)
        ops = operation_counts(fn)
        rows.append(
            ctx.row(
                "step_breakdown",
                f"{label}: its C alone ({uses} a sample) × uses / the whole chunk, a sample",
                ns * 1e-9 * uses / chunk_s,
                "ratio",
                ns_per_use=ns,
                uses_per_sample=uses,
                operations=ops,
                chunk_ns_per_sample=1e9 * chunk_s,
            )
        )
    whole = build_closed_loop(setup, inline_dynamics=True).step
    ops, ref_only = operation_counts(whole), operation_counts(whole, depends_on=1)
    rows.append(
        ctx.row(
            "step_breakdown",
            "the whole step's operations (ABAs expanded): the share that depends on the "
            "reference r only (what a batched pass ahead of the loop could compute)",
            ref_only["total"] / ops["total"],
            "ratio",
            operations=ops,
            reference_only=ref_only,
            chunk_ns_per_sample=1e9 * chunk_s,
        )
    )
    return rows


#: The closed-loop benchmarks, in run order: name → function.
LOOP_BENCHMARKS = {
    "closed_loop_vs_aba": bench_closed_loop_vs_aba,
    "simulate_vs_aba": bench_simulate_vs_aba,
    "step_causes": bench_step_causes,
    "step_breakdown": bench_step_breakdown,
    "compiled_vs_python": bench_compiled_vs_python,
    "closed_loop_compile": bench_closed_loop_compile,
    "long_run_memory": bench_long_run_memory,
}
