"""Benchmark of ensembles in a sweep (part of ``rledctl bench``; two_link only).

``ensemble_sweep``: a Monte-Carlo robustness sweep of the paper case
(configs/two_link_paper.yaml, the redesign, like configs/sweeps/robustness_paper.yaml with
its plant-uncertainty axes: ±30 % inertia per link, ±20 % L, R, Ke; Latin hypercube) on one
``LocalCluster`` of 2 one-thread worker processes, run the way it ran before ensembles (one
Dask task per point: ``run_sweep(..., ensembles=False)``) and with ensembles
(``ensembles=True``: up to 32 points per task in one generated function), alternately
into fresh output directories, in the same run. The value is the wall time of the ensemble
path over that of the old path (median of the paired repeats), goal ≤ 1/3: a speed-up of at
least 3 (``details.speedup``, old / ensemble). Every point's metrics of the two paths are
compared (``details.identical_points``, ``details.max_abs_metric_difference``).

Both paths start warm: the cluster is started and every worker has built the scenario and
loaded (or compiled) both paths' libraries before timing, so neither pays gcc or the
imports; cluster start-up is not timed. Full mode: 300 points of 5 s, 2 repeats (the old
path takes ~20–40 s per repeat on a shared 2-core machine). The quick run measures the
engine alone in this process instead (16 plants of 0.5 s: one ``simulate`` each vs
``simulate_many``; no goal), which keeps ``rledctl bench`` (quick by default) short.
"""

from __future__ import annotations

import math
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from rledctl.bench.core import BenchRow, RobotContext, Settings

__all__ = ["ENSEMBLE_BENCHMARKS", "GOAL", "bench_ensemble_sweep", "sweep_text"]

#: Speed-up (old path / ensemble path wall time) to reach; the row's goal is its inverse.
GOAL = 3.0

_AXES = """axes:
  plant.inertia_scale[0]: {low: 0.7, high: 1.3}
  plant.inertia_scale[1]: {low: 0.7, high: 1.3}
  plant.electrical.L_scale: {low: 0.8, high: 1.2}
  plant.electrical.R_scale: {low: 0.8, high: 1.2}
  plant.electrical.Ke_scale: {low: 0.8, high: 1.2}
"""


def sweep_text(base: Path, points: int, duration: float, name: str = "bench_ensemble") -> str:
    """The benchmark's sweep file: ``points`` LHS plants of the paper case, ``duration`` s."""
    return (
        f"name: {name}\nbase: {base}\nsampling: lhs\nsamples: {points}\nseed: 0\n"
        f"duration: {duration}\nbackend: compiled\n"
        "fixed:\n  plant.inertia_scale: [1.0, 1.0]\n" + _AXES
    )


def bench_ensemble_sweep(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """Old path / ensemble path wall time of one robustness sweep on 2 workers."""
    if ctx.name != "two_link":
        return []
    if settings.quick:  # quick: the engine alone, in this process (no cluster)
        return [run_in_process(16, 0.5)]
    return [run_comparison(300, 5.0, 2, workers=2)]


def run_in_process(points: int, duration: float) -> BenchRow:
    """The quick run's row: the same sweep's points in this process, one
    ``simulate(parametric_plant=True)`` each vs :func:`~rledctl.sim.ensemble.
    simulate_many` (context only: no Dask, so not the goal's measurement)."""
    from rledctl.sim.ensemble import simulate_many
    from rledctl.sim.run import simulate
    from rledctl.sim.scenario import canonical_scenario_path
    from rledctl.studies.sweep_file import load_sweep

    with tempfile.TemporaryDirectory(prefix="rledctl-bench-ensemble-") as tmp:
        path = Path(tmp) / "sweep.yaml"
        path.write_text(sweep_text(canonical_scenario_path(), points, duration))
        sweep = load_sweep(path)
    from threadpoolctl import threadpool_limits

    scenarios = [sweep.scenario(p) for p in sweep.points()]
    # one BLAS thread, as in a Dask worker: OpenBLAS threads spinning against another
    # process make each run's small expm (the integrator's coefficients) ~1000× slower
    with threadpool_limits(1):
        simulate_many(scenarios[:2])  # warm: libraries compiled or loaded, regressor derived
        simulate(scenarios[0], progress=False, parametric_plant=True)
        t0 = time.perf_counter()
        old = [simulate(s, progress=False, parametric_plant=True) for s in scenarios]
        t_old = time.perf_counter() - t0
        t0 = time.perf_counter()
        new = simulate_many(scenarios)
        t_new = time.perf_counter() - t0
    same = sum(
        all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("t", "q", "I", "u"))
        for a, b in zip(old, new, strict=True)
    )
    return BenchRow(
        benchmark="ensemble_sweep",
        robot="two_link",
        quantity=(
            f"{points} plants ({duration:g} s runs) in this process: simulate_many / one "
            "run_compiled each (quick: no Dask; the goal is the full run's)"
        ),
        value=t_new / t_old,
        unit="ratio",
        details={
            "speedup": t_old / t_new,
            "old_s": t_old,
            "ensemble_s": t_new,
            "identical_points": same,
            "points": points,
            "engine": new[0].info.get("ensemble", {}),
        },
    )


def run_comparison(
    points: int, duration: float, repeats: int, workers: int = 2, say=None
) -> BenchRow:
    """The measurement of :func:`bench_ensemble_sweep` for any size (also used by
    benchmarks/bench_ensemble.py)."""
    import logging

    from distributed import Client, LocalCluster

    from rledctl.sim.scenario import canonical_scenario_path
    from rledctl.studies.sweep import run_sweep
    from rledctl.studies.sweep_file import load_sweep

    say = say or (lambda _m: None)
    logging.getLogger("distributed").setLevel(logging.WARNING)
    base = canonical_scenario_path()
    load_before = _load()
    with tempfile.TemporaryDirectory(prefix="rledctl-bench-ensemble-") as tmp:
        work = Path(tmp)
        path = work / "sweep.yaml"
        path.write_text(sweep_text(base, points, duration))
        sweep = load_sweep(path)
        warm = work / "warm.yaml"
        warm.write_text(sweep_text(base, points, 0.01, name="bench_ensemble_warm"))
        times: dict[str, list[float]] = {"old": [], "ensemble": []}
        tables = {}
        with (
            LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            ) as cluster,
            Client(cluster) as client,
        ):
            say("ensemble_sweep: warming the workers (both paths, 0.01 s runs)")
            t0 = time.perf_counter()
            for ens in (False, True):  # imports, regressor, both paths' libraries compiled
                run_sweep(load_sweep(warm), work / f"w{ens}", client, progress=False, ensembles=ens)
            t_warm = time.perf_counter() - t0
            for r in range(repeats):
                for label, ens in (("old", False), ("ensemble", True)):
                    t0 = time.perf_counter()
                    out = work / f"{label}_{r}"
                    table = run_sweep(sweep, out, client, progress=False, ensembles=ens)
                    times[label].append(time.perf_counter() - t0)
                    assert table.ran == points, (table.ran, points)
                    tables[label] = table
                    say(f"ensemble_sweep: {label} path, repeat {r + 1}: {times[label][-1]:.2f} s")
    same, worst, statuses = _compare(tables["old"].rows, tables["ensemble"].rows)
    paired = [e / o for o, e in zip(times["old"], times["ensemble"], strict=True)]
    ratio = statistics.median(paired)
    return BenchRow(
        benchmark="ensemble_sweep",
        robot="two_link",
        quantity=(
            f"{points}-plant robustness sweep ({duration:g} s runs, {workers} workers): "
            "wall time with ensembles / one task per point (≤ 1/3: ≥ 3× faster)"
        ),
        value=ratio,
        unit="ratio",
        goal=1.0 / GOAL,
        details={
            "speedup": 1.0 / ratio,
            "speedups": [1.0 / x for x in paired],
            "old_s": times["old"],
            "ensemble_s": times["ensemble"],
            "old_s_per_run": statistics.median(times["old"]) / points,
            "ensemble_s_per_run": statistics.median(times["ensemble"]) / points,
            "identical_points": same,
            "points": points,
            "max_abs_metric_difference": worst,
            "status_counts": statuses,
            "warm_up_s": t_warm,
            "duration_s": duration,
            "workers": workers,
            "load_average_before": load_before,
            "load_average_after": _load(),
        },
    )


def _compare(old: list[dict], new: list[dict]) -> tuple[int, float, dict]:
    """(points whose rows are equal apart from wall time, the largest |difference| of a
    numeric column, status counts of the ensemble path)."""
    from rledctl.studies.sweep import TIMING_COLUMNS

    by_key = {r["key"]: r for r in new}
    same, worst = 0, 0.0
    statuses: dict[str, int] = {}
    for a in old:
        b = by_key[a["key"]]
        statuses[b["status"]] = statuses.get(b["status"], 0) + 1
        keys = (set(a) | set(b)) - set(TIMING_COLUMNS)
        equal = True
        for k in keys:
            va, vb = a.get(k), b.get(k)
            if va == vb:
                continue
            equal = False
            if isinstance(va, (int, float)) and isinstance(vb, (int, float)):
                if math.isfinite(va) and math.isfinite(vb):
                    worst = max(worst, abs(va - vb))
                    continue
            worst = math.inf
        same += equal
    return same, worst, statuses


def _load() -> list[float] | None:
    try:
        return list(os.getloadavg())
    except OSError:
        return None


#: The ensemble benchmarks, in run order: name → function.
ENSEMBLE_BENCHMARKS = {"ensemble_sweep": bench_ensemble_sweep}
