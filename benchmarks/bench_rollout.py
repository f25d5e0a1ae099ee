"""Benchmark the batch API: 64 gain vectors through ``rollout`` against the same 64 runs as
scenarios through ``simulate_many`` (one ensemble structure), measured in one run.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_rollout.py                  # ur5, 64 vectors, 2 s
    .venv/bin/python benchmarks/bench_rollout.py --config two_link_paper --count 64

Goal (issue 33): an optimiser evaluates 64 gain vectors in one build, at ≤ 1.2× the cost of
one ensemble of 64 (``simulate_many`` of 64 scenarios whose gains differ). Both are timed warm
(their libraries built once before), interleaved over ``--repeats``; the ratio of the
medians is the verdict. Writes benchmarks/results/rollout.json. Not a test: nothing fails.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from rledctl.bench.core import write_record

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "rollout.json"


def main() -> None:
    from rledctl.sim.ensemble import law_parameters_for, rollout, simulate_many
    from rledctl.sim.scenario import load_scenario

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="ur5")
    parser.add_argument("--count", type=int, default=64)
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    scenario = load_scenario(ROOT / "configs" / f"{args.config}.yaml").with_updates(
        simulation={"duration": args.duration}
    )
    setup = scenario.build()
    g = setup.controller.gains.to_dict()
    g["gamma_sq"] = setup.controller.gains.gamma_sq
    base = {k: v for k, v in g.items() if v is not None and k != "gamma"}
    factors = np.random.default_rng(0).uniform(0.3, 3.0, args.count)
    gains = [{**base, "sigma": float(base["sigma"]) * f} for f in factors]
    scenarios = [
        scenario.with_updates(controller={"name": scenario.spec.controller.name, "gains": gi})
        for gi in gains
    ]

    def batch():
        return rollout(setup, [law_parameters_for(setup, gi) for gi in gains], progress=False)

    def ensemble():
        return simulate_many(scenarios)

    batch(), ensemble()  # build (and cache) both libraries
    times = {"rollout": [], "simulate_many": []}
    for _ in range(args.repeats):
        for name, fn in (("rollout", batch), ("simulate_many", ensemble)):
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in times.items()}
    ratio = med["rollout"] / med["simulate_many"]
    row = {
        "config": args.config,
        "count": args.count,
        "duration_s": args.duration,
        "rollout_s": med["rollout"],
        "simulate_many_s": med["simulate_many"],
        "ratio": ratio,
        "goal": 1.2,
        "met": ratio <= 1.2,
    }
    print(
        f"{args.config}: {args.count} gain vectors × {args.duration:g} s: rollout "
        f"{med['rollout']:.2f} s, simulate_many {med['simulate_many']:.2f} s: ratio "
        f"{ratio:.2f} (goal ≤ 1.2)"
    )
    write_record(RESULTS, row)


if __name__ == "__main__":
    main()
