"""A 300-plant robustness sweep of the paper case on 2 workers: one Dask task per point (the
path before ensembles) vs ensembles, in one run; written to results/ensemble.json.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_ensemble.py                  # 300 plants of 5 s, 2 repeats
    .venv/bin/python benchmarks/bench_ensemble.py --points 40 --duration 1 --repeats 1

The measurement is rledctl.bench.ensemble.run_comparison (also ``rledctl bench``'s
``ensemble_sweep`` row in full mode): both paths on the same warm LocalCluster, alternately,
every point's metrics compared. Goal: ensembles / one task per point ≤ 1/3 (≥ 3× faster).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rledctl.bench.core import write_record
from rledctl.bench.ensemble import run_comparison

RESULTS = Path(__file__).resolve().parent / "results" / "ensemble.json"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=300, help="plants (default 300)")
    parser.add_argument("--duration", type=float, default=5.0, help="simulated s per run")
    parser.add_argument("--repeats", type=int, default=2, help="timed sweeps per path")
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"default {RESULTS}")
    args = parser.parse_args(argv)
    m = run_comparison(
        args.points,
        args.duration,
        args.repeats,
        args.workers,
        say=lambda s: print(s, file=sys.stderr),
    )
    d = m.details
    print(
        f"{args.points} plants of {args.duration:g} s on {args.workers} workers: one task per "
        f"point {d['old_s_per_run'] * 1e3:.1f} ms/run, ensembles "
        f"{d['ensemble_s_per_run'] * 1e3:.1f} ms/run: {d['speedup']:.2f}× faster "
        f"(goal ≥ 3: {'met' if m.met else 'NOT met'}); "
        f"{d['identical_points']}/{d['points']} points with identical metrics "
        f"(max |difference| {d['max_abs_metric_difference']:g}); load {d['load_average_before']}"
    )
    write_record(args.out, m.as_dict())
    print(f"written {args.out}")
    return 0  # a report, not a gate


if __name__ == "__main__":
    sys.exit(main())
