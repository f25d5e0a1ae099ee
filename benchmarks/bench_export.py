"""Benchmark the exported C controller and write benchmarks/results/export.json.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_export.py            # two_link, ur5, panda
    .venv/bin/python benchmarks/bench_export.py --quick --robots two_link

The benchmark lives in :mod:`rledctl.bench.export` (``rledctl bench`` runs it too): one C step of
the exported controller (its own timing.c, -O2) / one pin.aba call, measured in the same run.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rledctl.bench.export import EXPORT_BENCHMARKS
from rledctl.bench.run import script_main

RESULTS = Path(__file__).resolve().parent / "results" / "export.json"

if __name__ == "__main__":
    sys.exit(script_main(__doc__.splitlines()[0], RESULTS, list(EXPORT_BENCHMARKS)))
