"""Benchmark rledctl identify (a 7-dof, 20 s, 1 kHz log; FIGAROH beside it where installed)
and write benchmarks/results/identify.json.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_identify.py --robots panda  # the 7-dof arms only

(``--quick`` only says that the quick run does not run it.) The same function as the identify
row of ``rledctl bench --full`` (:mod:`rledctl.bench.identify`);
FIGAROH is optional (``pip install figaroh``): without it the second row says why.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rledctl.bench.run import script_main

RESULTS = Path(__file__).resolve().parent / "results" / "identify.json"

if __name__ == "__main__":
    sys.exit(script_main(__doc__.splitlines()[0], RESULTS, benchmarks=["identify"]))
