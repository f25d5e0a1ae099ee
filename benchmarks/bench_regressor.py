"""Benchmark the symbolic regressor against Pinocchio and write benchmarks/results/regressor.json.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_regressor.py            # two_link, ur5, panda
    .venv/bin/python benchmarks/bench_regressor.py --quick --robots two_link

The same functions as ``rledctl bench`` (:func:`rledctl.bench.run.run_benchmarks`).
"""

from __future__ import annotations

import sys
from pathlib import Path

from rledctl.bench.run import script_main

RESULTS = Path(__file__).resolve().parent / "results" / "regressor.json"

if __name__ == "__main__":
    sys.exit(script_main(__doc__.splitlines()[0], RESULTS))
