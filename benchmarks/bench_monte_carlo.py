"""Monte-Carlo on a 7-dof arm: 1000 uncertain Panda plants × 5 s on 2 workers
(configs/sweeps/panda_monte_carlo.yaml, `rledctl sweep`), written to results/monte_carlo.json.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_monte_carlo.py                 # the 1000-plant sweep
    .venv/bin/python benchmarks/bench_monte_carlo.py --samples 192 --members 16

Three measurements, each ratio from one run:

1. **Core·s per run** in this process (CPU time, so the load of other jobs counts less than
   in a wall time): ``--members`` points of the sweep (its declared set: payload 0.1–3 kg at
   panda_hand, inertia ×0.7–1.3, L/R/Ke ×0.8–1.2, 17-bit encoders, 10 mA noise) as one
   ensemble task (:func:`rledctl.studies.sweep` builds, ensembles, rows), on the lane engine
   and on the mapped chunk (``simulate_many(..., lanes=False)``), alternately, 2 repeats
   (best); every member's metrics equal across the engines. Plus the scenario build per
   point with ``gains: auto`` designed per point (before) and once (the sweep's base now).
2. **Compile times** of the lanes' library and of the mapped chunk (fresh, in a temporary
   cache: what a sweep's first run pays, on each worker).
3. **The sweep**: :func:`rledctl.studies.sweep.run_sweep` of ``--samples`` points on a
   ``--workers`` LocalCluster (as the sweep starts its own) into a fresh directory (the
   shared code cache warm: a second sweep's time): the cluster's start, the wall time from
   the call to the table written, the client's and each worker's CPU time. Goal: 1000
   points ≤ 60 s, start included.

On a loaded machine the wall time grows with the load (recorded before and after); the
estimate for free cores is the start, the client's CPU (keys, plan, report: serial) and the
busiest worker's CPU.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "configs" / "sweeps" / "panda_monte_carlo.yaml"
RESULTS = Path(__file__).resolve().parent / "results" / "monte_carlo.json"
GOAL_S = 60.0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1000, help="sweep points (default 1000)")
    parser.add_argument("--members", type=int, default=32, help="points of the per-run cost")
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    parser.add_argument("--skip-sweep", action="store_true", help="only the in-process parts")
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"default {RESULTS}")
    args = parser.parse_args(argv)
    from rledctl.bench.core import machine_info, write_record

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    out: dict = {"machine": machine_info(), "load_average_before": os.getloadavg()}
    out["per_run"] = _per_run(args.members, say)
    out["compile"] = _compile_times(say)
    if not args.skip_sweep:
        out["sweep"] = _sweep(args.samples, args.workers, say)
    out["load_average_after"] = os.getloadavg()
    pr, cp = out["per_run"], out["compile"]
    lines = [
        f"per run (5 s, 7 dof, {args.members} points in one task, CPU time): lanes "
        f"{pr['lanes_core_s_per_run']:.3f} core·s, map {pr['map_core_s_per_run']:.3f} core·s "
        f"({pr['map_core_s_per_run'] / pr['lanes_core_s_per_run']:.2f}×); metrics equal: "
        f"{pr['metrics_equal']}",
        f"scenario build per point: gains: auto per point {pr['build_auto_s'] * 1e3:.0f} ms, "
        f"designed once {pr['build_pinned_s'] * 1e3:.0f} ms",
        f"compile (fresh cache): lanes ({cp['lanes']} lanes) {cp['lanes_s']:.1f} s, map chunk "
        f"{cp['map_s']:.1f} s",
    ]
    if "sweep" in out:
        sw = out["sweep"]
        total, start = sw["cluster_start_s"] + sw["wall_s"], sw["cluster_start_s"]
        verdict = "met" if sw["met"] else "NOT met"
        lines.append(
            f"sweep {sw['points']} points on {args.workers} workers: {total:.1f} s (cluster "
            f"start {start:.1f} s; goal ≤ {GOAL_S:g} s for 1000: {verdict}); {sw['ok']} ok;"
            f" workers {sw['worker_core_s_per_run']:.3f} core·s a run, client "
            f"{sw['client_cpu_s']:.1f} s CPU: on {args.workers} free cores "
            f"≈ {sw['quiet_estimate_s']:.0f} s (start + client CPU + the busiest worker's CPU); "
            f"load {out['load_average_before'][0]:.1f} → {out['load_average_after'][0]:.1f}"
        )
    print("\n".join(lines))
    write_record(args.out, out)
    print(f"written {args.out}")
    return 0  # a report, not a gate


def _per_run(members: int, say) -> dict:
    import numpy as np

    from rledctl.sim.ensemble import simulate_many
    from rledctl.studies.sweep_file import load_sweep

    sweep = load_sweep(SWEEP)
    points = sweep.points()
    scenarios = [sweep.scenario(p) for p in points[:members]]
    simulate_many(scenarios[:2])  # traced and compiled (cached) before timing
    simulate_many(scenarios[:2], lanes=False)
    best: dict[str, float] = {}
    metrics: dict[str, list] = {}
    for rep in range(2):
        for engine in ("lanes", "map"):
            c0 = time.process_time()
            batch = [sweep.scenario(p) for p in points[:members]]
            results = simulate_many(batch, lanes=engine == "lanes")
            cost = (time.process_time() - c0) / members
            best[engine] = min(best.get(engine, np.inf), cost)
            metrics[engine] = [
                json.dumps({k: v for k, v in r.metrics.items() if k != "wall_time_s"})
                for r in results
            ]
            say(f"per run, {engine}, repeat {rep + 1}: {cost:.3f} core·s")
    base = sweep.base
    auto = base.with_updates(controller={"name": base.spec.controller.name, "gains": "auto"})
    build = {}
    for label, sc in (("auto", auto), ("pinned", base)):
        sc.build()  # robot, regressor cached
        c0 = time.process_time()
        for p in points[:8]:
            sc_p = sc.with_updates(plant=sweep.scenario(p).spec.plant.model_dump())
            sc_p.build()
        build[label] = (time.process_time() - c0) / 8
    return {
        "members": members,
        "duration_s": float(sweep.spec.duration),
        "lanes_core_s_per_run": best["lanes"],
        "map_core_s_per_run": best["map"],
        "metrics_equal": metrics["lanes"] == metrics["map"],
        "build_auto_s": build["auto"],
        "build_pinned_s": build["pinned"],
    }


def _compile_times(say) -> dict:
    from rledctl.sim.compiled import build_closed_loop
    from rledctl.sim.ensemble import compile_ensemble, lane_width
    from rledctl.studies.sweep_file import load_sweep

    sweep = load_sweep(SWEEP)
    setup = sweep.scenario(sweep.points()[0]).build()
    loop = build_closed_loop(setup, parametric_plant=True)
    old = os.environ.get("RLEDCTL_CACHE_DIR")
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["RLEDCTL_CACHE_DIR"] = tmp
        try:
            for engine in ("lanes", "map"):
                t0 = time.perf_counter()
                runner = compile_ensemble(setup, 32, True, loop=loop, lanes=engine == "lanes")
                times[engine] = time.perf_counter() - t0
                assert runner.engine == engine, runner.engine
                say(f"compile {engine}: {times[engine]:.1f} s")
        finally:
            if old is None:
                os.environ.pop("RLEDCTL_CACHE_DIR", None)
            else:
                os.environ["RLEDCTL_CACHE_DIR"] = old
    return {"lanes": lane_width()[0], "lanes_s": times["lanes"], "map_s": times["map"]}


def _sweep(samples: int, workers: int, say) -> dict:
    """The sweep on a LocalCluster started here as ``run_sweep`` starts its own (one-thread
    worker processes, :data:`~rledctl.studies.dask_cluster.WORKER_ENVIRON`), so the workers' CPU
    time can be read before and after: wall, client CPU and worker CPU [s]."""
    import dask
    from distributed import Client, LocalCluster

    from rledctl.studies.dask_cluster import WORKER_ENVIRON
    from rledctl.studies.sweep import run_sweep

    environ = {**dask.config.get("distributed.nanny.pre-spawn-environ"), **WORKER_ENVIRON}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mc.yaml"
        text = SWEEP.read_text().replace("base: ../", f"base: {SWEEP.parents[1]}/")
        path.write_text(text + f"samples: {samples}\n")
        say(f"sweep: {samples} points on {workers} workers ...")
        t0 = time.perf_counter()
        with (
            dask.config.set({"distributed.nanny.pre-spawn-environ": environ}),
            LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            ) as cluster,
            Client(cluster) as client,
        ):
            start = time.perf_counter() - t0
            before = client.run(time.process_time)
            t1, c1 = time.perf_counter(), time.process_time()
            table = run_sweep(path, Path(tmp) / "out", scheduler=client, progress=False)
            wall, client_cpu = time.perf_counter() - t1, time.process_time() - c1
            after = client.run(time.process_time)
    status = [r["status"] for r in table.rows]
    tasks = {r.get("ensemble_wall_time_s"): r.get("ensemble_points") for r in table.rows}
    cpu = {w: after[w] - before[w] for w in after}
    worker_cpu = sum(cpu.values())
    quiet = start + client_cpu + max(cpu.values())
    return {
        "points": samples,
        "workers": workers,
        "cluster_start_s": start,
        "wall_s": wall,
        "client_cpu_s": client_cpu,
        "worker_cpu_s": cpu,
        "worker_core_s_per_run": worker_cpu / samples,
        "quiet_estimate_s": quiet,
        "ok": status.count("ok"),
        "tasks": len(tasks),
        "task_wall_s_sum": sum(t for t in tasks if t),
        "met": samples >= 1000 and start + wall <= GOAL_S,
    }


if __name__ == "__main__":
    sys.exit(main())
