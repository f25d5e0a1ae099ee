"""Sweep throughput on Dask: runs/s with 2 worker processes vs 1, written to results/sweep.json.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_sweep.py                 # 12 runs of 0.5 s, 5 repeats
    .venv/bin/python benchmarks/bench_sweep.py --runs 8 --duration 0.2 --repeats 1

Both clusters (``LocalCluster(n_workers=w, threads_per_worker=1, processes=True)``, w = 1, 2)
are started and warmed first (every worker imports rledctl and builds the scenario, so the
regressor is derived before timing); then the same sweep (the paper case, κ on a grid of
``--runs`` values) is timed on each, alternating 1, 2, 1, 2, ... into fresh output
directories; runs/s is the median per worker count and the ratio the median of the paired
(same-repeat) ratios. Cluster start-up is not timed. The mean wall time of one run on 2
workers over that on 1 (``task_slowdown_2_vs_1``) tells whether two cores were really free.
Goal: 2 workers ≥ 1.7 × 1 worker on a 2-core machine. On a machine whose cores are shared
with other jobs the ratio is noisy (the load average is recorded before and after).
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

from rledctl.bench.core import write_record
from rledctl.studies.sweep import run_sweep
from rledctl.studies.sweep_file import load_sweep

RESULTS = Path(__file__).resolve().parent / "results" / "sweep.json"
BASE = Path(__file__).resolve().parents[1] / "configs" / "two_link_paper.yaml"
GOAL = 1.7


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=12, help="runs per sweep (default 12)")
    parser.add_argument("--duration", type=float, default=0.5, help="simulated s per run")
    parser.add_argument("--repeats", type=int, default=5, help="timed sweeps per worker count")
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"default {RESULTS}")
    args = parser.parse_args(argv)
    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.WARNING)

    work = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    sweep = load_sweep(_sweep_file(work, args.runs, args.duration))
    load_before = os.getloadavg()
    clients = {}
    clusters = []
    try:
        for w in (1, 2):
            cluster = LocalCluster(
                n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None
            )
            clusters.append(cluster)
            clients[w] = Client(cluster)
            clients[w].run(_warm, str(BASE))
        times: dict[int, list[float]] = {1: [], 2: []}
        task: dict[int, list[float]] = {1: [], 2: []}
        for r in range(args.repeats):
            for w in (1, 2):
                t0 = time.perf_counter()
                table = run_sweep(sweep, work / f"w{w}_r{r}", scheduler=clients[w], progress=False)
                times[w].append(time.perf_counter() - t0)
                assert table.ran == args.runs, (table.ran, args.runs)
                task[w].append(statistics.mean(r["wall_time_s"] for r in table))
                print(
                    f"bench_sweep: {w} worker(s), repeat {r + 1}: {times[w][-1]:.2f} s",
                    file=sys.stderr,
                )
    finally:
        for c in clients.values():
            c.close()
        for c in clusters:
            c.close()
    rate = {w: args.runs / statistics.median(t) for w, t in times.items()}
    paired = [t1 / t2 for t1, t2 in zip(times[1], times[2], strict=True)]
    ratio = statistics.median(paired)
    slowdown = statistics.median(task[2]) / statistics.median(task[1])
    result = {
        "benchmark": "sweep_throughput",
        "machine": {
            "cpu_count": os.cpu_count(),
            "load_average_before": load_before,
            "load_average_after": os.getloadavg(),
            "python": platform.python_version(),
            "platform": platform.platform(),
        },
        "settings": {
            "runs": args.runs,
            "duration_s": args.duration,
            "repeats": args.repeats,
            "scenario": "configs/two_link_paper.yaml (python backend)",
        },
        "wall_time_s": {str(w): t for w, t in times.items()},
        "runs_per_s": {str(w): v for w, v in rate.items()},
        "ratio_2_vs_1": ratio,
        "ratio_per_repeat": paired,
        "mean_task_wall_s": {str(w): t for w, t in task.items()},
        "task_slowdown_2_vs_1": slowdown,
        "dispatch_efficiency": ratio * slowdown / 2,  # 1.0: all loss is CPU contention
        "goal": GOAL,
        "met": ratio >= GOAL,
        "note": "cores shared with other jobs: the ratio is noisy (see load averages)",
    }
    print(
        f"sweep throughput: 1 worker {rate[1]:.3f} runs/s, 2 workers {rate[2]:.3f} runs/s, "
        f"ratio {ratio:.2f} (median of {len(paired)} paired repeats: "
        f"{', '.join(f'{x:.2f}' for x in paired)}; goal ≥ {GOAL}: "
        f"{'met' if ratio >= GOAL else 'NOT met'})\n"
        f"each run took {slowdown:.2f}× as long on 2 workers as on 1 (1.0: two free cores); "
        f"load average {load_before[0]:.2f} → {result['machine']['load_average_after'][0]:.2f}"
    )
    write_record(args.out, result)
    print(f"written {args.out}")
    return 0  # a report, not a gate


def _sweep_file(work: Path, runs: int, duration: float) -> Path:
    kappas = [round(4.0 + 8.0 * k / max(1, runs - 1), 6) for k in range(runs)]
    path = work / "bench.yaml"
    path.write_text(
        f"name: bench_sweep\nbase: {BASE}\nsampling: grid\nduration: {duration}\n"
        f"axes:\n  controller.gains.kappa: {kappas}\n"
    )
    return path


def _warm(base: str) -> None:
    """On a worker: import rledctl, load the robot and derive its regressor (cached)."""
    from rledctl.sim.scenario import load_scenario

    load_scenario(base).build()


if __name__ == "__main__":
    sys.exit(main())
