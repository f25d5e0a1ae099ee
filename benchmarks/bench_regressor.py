"""Benchmark the symbolic regressor against Pinocchio and write benchmarks/results/regressor.json.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_regressor.py            # two_link, ur5, panda
    .venv/bin/python benchmarks/bench_regressor.py --quick --robots two_link

The same functions as ``rledctl bench`` (:func:`rledctl.bench.run.run_benchmarks`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rledctl.bench.run import format_table, run_benchmarks, to_json

RESULTS = Path(__file__).resolve().parent / "results" / "regressor.json"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples and repeats")
    parser.add_argument("--robots", nargs="+", default=["two_link", "ur5", "panda"])
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"default {RESULTS}")
    args = parser.parse_args(argv)

    def progress(msg: str) -> None:
        print(f"bench: {msg}", file=sys.stderr, flush=True)

    result = run_benchmarks(robots=tuple(args.robots), quick=args.quick, progress=progress)
    print(format_table(result))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(to_json(result) + "\n")
    print(f"\nwritten {args.out}")
    return 0  # a report, not a gate: machines are noisy (see goals_met in the JSON)


if __name__ == "__main__":
    sys.exit(main())
