"""``rledctl sweep SWEEP.yaml``: a gain / robustness sweep on Dask (:mod:`rledctl.studies.sweep`).

Prints the best (non-dominated) configurations and the per-controller robustness table;
the files are written by :func:`rledctl.studies.sweep.run_sweep`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rledctl.cli.common import print_json, quiet_stdout
from rledctl.errors import ConfigError


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep_file", metavar="SWEEP.yaml", help="sweep file (rledctl.studies.sweep)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler's address")
    p.add_argument("--workers", type=int, metavar="N", help="local workers (default: all cores)")
    p.add_argument("--out", metavar="DIR", help="results directory (default out/sweeps/<name>)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON only")


def run(args: argparse.Namespace) -> int:
    """Run the sweep, then print the best configurations and the per-controller table."""
    from rledctl.studies.sweep import format_best, format_robustness, load_sweep, run_sweep

    if args.workers is not None and (args.workers < 1 or args.scheduler):
        raise ConfigError("--workers: a positive count, for the local cluster (no --scheduler)")
    sweep = load_sweep(args.sweep_file)
    out = Path(args.out or Path("out") / "sweeps" / sweep.name)
    with quiet_stdout(args.json):
        table = run_sweep(sweep, out, args.scheduler, args.workers, sys.stderr.isatty())
    summary = json.loads(table.files["summary"].read_text())
    if args.json:
        print_json({**summary, "out": str(out), "files": table.files})
        return 0
    counts = ", ".join(f"{v} {k}" for k, v in summary["status"].items())
    print(f"{sweep.name}: {len(table)} points ({table.ran} run, {table.reused} reused): {counts}")
    print(f"\nbest configurations (non-dominated, RMS q̃ last ¼ vs peak |u|):\n{format_best(table)}")
    print(f"\nper controller:\n{format_robustness(summary['robustness'])}")
    print(f"\nresults in {out}/ (results.csv, results.parquet, pareto.png, summary.json)")
    return 0
