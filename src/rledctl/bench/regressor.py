"""Benchmarks of the symbolic pass and its compiled evaluators, reported as ratios.

Machines are noisy (and this one shares its cores), so a verdict is a ratio of two
measurements taken in the same run, interleaved so that load on another core affects
both alike; absolute times are kept for context only. The one exception is the
derivation time, whose goal (≤ 1 s for a 7-dof arm) is an absolute wall time: it is
the median of repeats and flagged as machine-dependent.

Each benchmark is one function ``(context, settings) -> list[BenchRow]`` listed in
:data:`REGRESSOR_BENCHMARKS`; :mod:`rledctl.bench.run` runs them with the loop's.
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    pass

from rledctl.bench.core import BenchRow, RobotContext, Settings, time_fresh_and_cached

__all__ = ["REGRESSOR_BENCHMARKS", "bench_compile", "bench_derivation", "bench_phi_a_vs_pinocchio"]


# --------------------------------------------------------------------------- benchmarks


def bench_derivation(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """Wall time of ``derive_regressor`` (symbolic RNEA + per-row base-parameter reduction).

    Goal ≤ 1 s for a 7-dof arm (an absolute, machine-dependent wall time: median of
    ``derivation_repeats`` derivations, the first one being the context's). With
    ``blas_single_thread`` the same derivation runs, interleaved, in a worker process
    whose BLAS is limited to one thread; the ratio default / one thread shows what BLAS
    threading costs the small QR and least-squares problems of the reduction (a lot
    when another process holds the other core).
    """
    from rledctl.symbolic.regressor import derive_regressor

    n = ctx.robot.n
    times = [ctx.regressor.derivation_time_s]
    single: list[float] = []
    with _single_thread_worker(ctx.name, settings.blas_single_thread) as worker:
        for k in range(settings.derivation_repeats):
            if k:
                times.append(derive_regressor(ctx.robot).derivation_time_s)
            if worker is not None:
                single.append(worker())
    single = [t for t in single if math.isfinite(t)]
    rows = [
        ctx.row(
            "derivation",
            f"derive_regressor wall time (n = {n}, absolute, machine-dependent)",
            statistics.median(times),
            "s",
            goal=1.0 if n <= 7 else None,
            times_s=times,
            n=n,
            m_total=ctx.regressor.m_total,
        )
    ]
    if single:
        default, one = statistics.median(times), statistics.median(single)
        quantity = (
            f"derivation, default BLAS threads / 1 BLAS thread: {default:.3g} s vs {one:.3g} s"
        )
        rows.append(
            ctx.row(
                "derivation",
                quantity,
                default / one,
                "ratio",
                times_s=times,
                single_thread_times_s=single,
            )
        )
    return rows


def bench_phi_a_vs_pinocchio(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """Per-sample time of batched Φa (compiled C, N samples in one call) over
    ``pin.computeJointTorqueRegressor`` called once per sample from a Python loop.

    The two are timed alternately ``repeats`` times after a warm-up of each; the
    verdict is the median of the paired ratios (goal ≤ 0.5 for arms with n ≥ 6). For
    context, the time of allocating and first touching an output of Φa's size
    (``output_alloc_us``): interleaved with other Python work it is most of Φa's time.
    """
    import pinocchio as pin

    robot, reg = ctx.robot, ctx.regressor
    rng = np.random.default_rng(settings.seed)
    N = settings.samples
    q = robot.random_configuration(rng, N)
    v, a = rng.normal(size=(N, robot.n)), rng.normal(size=(N, robot.n))
    q_pin = robot.to_pin_q(q)
    model = robot.model
    data = model.createData()

    def phi_batch() -> float:
        t = time.perf_counter()
        reg.phi_a(q, v, a)
        return (time.perf_counter() - t) / N

    def phi_blocks() -> float:
        t = time.perf_counter()
        reg.phi_a_blocks(q, v, a)
        return (time.perf_counter() - t) / N

    def pin_loop() -> float:
        regressor = pin.computeJointTorqueRegressor
        t = time.perf_counter()
        for k in range(N):
            regressor(model, data, q_pin[k], v[k], a[k])
        return (time.perf_counter() - t) / N

    def output_alloc() -> float:  # what phi_a spends on a fresh (N, n, Σm_i) output
        t = time.perf_counter()
        np.empty((N, reg.m_total, robot.n)).fill(0.0)
        return (time.perf_counter() - t) / N

    # warm-up: compile or load the cached C, then let the allocator settle (the first
    # calls of a large output page-fault their memory in)
    reg.phi_a(q[:2], v[:2], a[:2])
    for _ in range(3):
        phi_batch()
    pin_loop()
    reg.phi_a_blocks(q[:2], v[:2], a[:2])
    phi_blocks()
    t_phi, t_pin, t_alloc, t_blk = [], [], [], []
    for _ in range(settings.repeats):
        t_phi.append(phi_batch())
        t_pin.append(pin_loop())
        t_blk.append(phi_blocks())
        t_alloc.append(output_alloc())
    goal = 0.5 if robot.n >= 6 else None
    pinocchio_us = 1e6 * statistics.median(t_pin)

    def ratio_row(benchmark: str, what: str, key: str, t: list[float], **details) -> BenchRow:
        ratios = [p / r for p, r in zip(t, t_pin, strict=True)]
        us = {key: 1e6 * statistics.median(t), "pinocchio_us": pinocchio_us, "ratios": ratios}
        return ctx.row(
            benchmark, f"{what} (N={N})", statistics.median(ratios), "ratio", goal, **us, **details
        )

    return [
        ratio_row(
            "phi_a_vs_pinocchio",
            "per-sample batched phi_a / pin.computeJointTorqueRegressor loop",
            "phi_a_us",
            t_phi,
            output_alloc_us=1e6 * statistics.median(t_alloc),
            phi_a_shape=[robot.n, reg.m_total],
            pinocchio_shape=[robot.n, 10 * robot.n],
            evaluator=type(reg.evaluator("phi_a")).__name__,
        ),
        ratio_row(
            "phi_a_blocks_vs_pinocchio",
            "per-sample batched phi_a in block storage (Σm_i values) / pin loop",
            "phi_a_blocks_us",
            t_blk,
            phi_a_blocks_shape=[reg.m_total],
        ),
    ]


def bench_compile(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """First-call time of the compiled Φa (generate C, compile, load, evaluate) in a
    fresh temporary cache, against its cached start-up (generate C, hash, load the
    library from the cache, evaluate) with the library copied to a second fresh cache
    so that it is really loaded from disk. Context only: no goal.
    """
    from rledctl.symbolic.codegen import compile_batched

    fn = ctx.regressor.functions["phi_a"]
    n = ctx.robot.n
    x = np.zeros((1, n))

    def build():
        batch = compile_batched(fn)
        if batch is not None:
            batch(x, x, x)
        return batch

    timed = time_fresh_and_cached(build, usable=lambda batch: batch is not None)
    if timed is None:  # no compiler: nothing to measure
        return []
    _, t_first, t_cached = timed
    first_ms, cached_ms = 1e3 * t_first, 1e3 * t_cached
    return [
        ctx.row(
            "compile",
            "phi_a first call in a fresh cache (generate C + compile + load)",
            first_ms,
            "ms",
        ),
        ctx.row("compile", "phi_a cached start-up (generate C + hash + load)", cached_ms, "ms"),
        ctx.row(
            "compile",
            "first call / cached start-up",
            t_first / t_cached,
            "ratio",
            first_ms=first_ms,
            cached_ms=cached_ms,
        ),
    ]


#: The benchmark table, in run order: name → function.
REGRESSOR_BENCHMARKS: dict[str, Callable] = {
    "derivation": bench_derivation,
    "phi_a_vs_pinocchio": bench_phi_a_vs_pinocchio,
    "compile": bench_compile,
}


_WORKER = """
import json, sys
from rledctl import load_robot
from rledctl.symbolic.regressor import derive_regressor
robot = load_robot(sys.argv[1])
derive_regressor(robot)  # warm-up, like the in-process context's first derivation
print("ready", flush=True)
for _ in sys.stdin:
    print(json.dumps(derive_regressor(robot).derivation_time_s), flush=True)
"""

_ONE_THREAD = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def _single_thread_worker(robot: str, enabled: bool) -> Iterator[Callable[[], float] | None]:
    """A worker process (BLAS limited to one thread) deriving ``robot``'s regressor on
    request; yields a function returning one derivation time [s] (NaN on failure)."""
    if not enabled:
        yield None
        return
    env = {**os.environ, **dict.fromkeys(_ONE_THREAD, "1")}
    proc = subprocess.Popen(
        [sys.executable, "-c", _WORKER, robot],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    assert proc.stdin is not None and proc.stdout is not None
    ready = proc.stdout.readline().strip() == "ready"

    def derive_once() -> float:
        if not ready or proc.poll() is not None:
            return math.nan
        proc.stdin.write("derive\n")
        proc.stdin.flush()
        line = proc.stdout.readline()
        return float(line) if line.strip() else math.nan

    try:
        yield derive_once
    except BaseException:  # interrupted (or failed): the worker is not waited for
        proc.kill()
        raise
    finally:
        proc.stdin.close()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
