"""Benchmark the compiled closed loop and write benchmarks/results/closed_loop.json.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_closed_loop.py            # two_link, ur5, panda
    .venv/bin/python benchmarks/bench_closed_loop.py --quick --robots two_link

The benchmarks themselves live in :mod:`rledctl.bench.loop` (``rledctl bench`` runs them too);
see that module's docstring for what each ratio means and its goal.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rledctl.bench.loop import LOOP_BENCHMARKS
from rledctl.bench.run import script_main

RESULTS = Path(__file__).resolve().parent / "results" / "closed_loop.json"

if __name__ == "__main__":
    sys.exit(script_main(__doc__.splitlines()[0], RESULTS, list(LOOP_BENCHMARKS)))
