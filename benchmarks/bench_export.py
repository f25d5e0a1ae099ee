"""Benchmark the exported C controller and write benchmarks/results/export.json.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_export.py            # two_link, ur5, panda
    .venv/bin/python benchmarks/bench_export.py --quick --robots two_link

The benchmark lives in :mod:`rledctl.bench.export` (``rledctl bench`` runs it too): one C step of
the exported controller (its own timing.c, -O2) / one pin.aba call, measured in the same run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rledctl.bench.export import EXPORT_BENCHMARKS
from rledctl.bench.run import format_table, run_benchmarks, to_json

RESULTS = Path(__file__).resolve().parent / "results" / "export.json"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples and repeats")
    parser.add_argument("--robots", nargs="+", default=["two_link", "ur5", "panda"])
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"default {RESULTS}")
    args = parser.parse_args(argv)
    result = run_benchmarks(
        tuple(args.robots),
        args.quick,
        list(EXPORT_BENCHMARKS),
        progress=lambda m: print(m, file=sys.stderr, flush=True),
    )
    print(format_table(result))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(to_json(result) + "\n")
    print(f"\nwritten {args.out}")
    return 0  # a report, not a gate: machines are noisy (see goals_met in the JSON)


if __name__ == "__main__":
    sys.exit(main())
