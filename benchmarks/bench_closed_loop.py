"""Benchmark the compiled closed loop and write benchmarks/results/closed_loop.json.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_closed_loop.py            # two_link, ur5, panda
    .venv/bin/python benchmarks/bench_closed_loop.py --quick --robots two_link

The benchmarks themselves live in :mod:`rledctl.bench.loop` (``rledctl bench`` runs them too);
see that module's docstring for what each ratio means and its goal.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rledctl.bench.loop import LOOP_BENCHMARKS
from rledctl.bench.run import format_table, run_benchmarks, to_json

RESULTS = Path(__file__).resolve().parent / "results" / "closed_loop.json"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs, fewer repeats")
    parser.add_argument("--robots", nargs="+", default=["two_link", "ur5", "panda"])
    parser.add_argument("--only", nargs="+", choices=list(LOOP_BENCHMARKS), help="some benchmarks")
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"default {RESULTS}")
    args = parser.parse_args(argv)
    names = args.only or list(LOOP_BENCHMARKS)
    result = run_benchmarks(
        tuple(args.robots),
        args.quick,
        names,
        progress=lambda m: print(m, file=sys.stderr, flush=True),
    )
    print(format_table(result))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(to_json(result) + "\n")
    print(f"\nwritten {args.out}")
    return 0  # a report, not a gate: machines are noisy (see goals_met in the JSON)


if __name__ == "__main__":
    sys.exit(main())
