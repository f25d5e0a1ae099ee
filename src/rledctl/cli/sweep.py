"""``rledctl sweep SWEEP.yaml``: a gain / robustness sweep on Dask (:mod:`rledctl.studies.sweep`).

Prints the best (non-dominated) configurations and the per-controller robustness table;
the files are written by :func:`rledctl.studies.sweep.run_sweep` into ``--out DIR`` (default
``out/sweep/<sweep name>``).

Exit codes: 0 every point ran and stayed bounded; :data:`EXIT_DIVERGED` (3) some points
diverged (a result: their rows say where and why); :data:`EXIT_FAILED` (4) some points
could not run (a failure: an error building or running them, or a task Dask lost; a rerun
retries them); 2 a user error (bad sweep file, unreachable scheduler). Failed rows are
counted by cause on stderr; what Dask printed is in ``OUT/sweep.log``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rledctl.cli.common import positive_int, print_json, print_table, quiet_stdout
from rledctl.cli.output_args import add_output_arguments, output_dir
from rledctl.errors import ConfigError

#: Exit code when some points diverged and every point ran.
EXIT_DIVERGED = 3
#: Exit code when some points could not run.
EXIT_FAILED = 4


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep_file", metavar="SWEEP.yaml", help="sweep file (rledctl.studies.sweep)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler's address")
    p.add_argument(
        "--workers", type=positive_int, metavar="N", help="local workers (default: all cores)"
    )
    add_output_arguments(p, "sweep", "creates", name="sweep name")
    p.add_argument(
        "--no-ensembles",
        action="store_true",
        help="one Dask task per point (compiled points that differ only in numbers otherwise "
        "run together as ensembles)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the sweep, then print the best configurations and the per-controller table."""
    from rledctl.studies.sweep import run_sweep
    from rledctl.studies.sweep_file import load_sweep
    from rledctl.studies.sweep_table import best_rows, robustness_rows

    if args.workers is not None and args.scheduler:
        raise ConfigError("--workers: a count for the local cluster (no --scheduler)")
    sweep = load_sweep(args.sweep_file)
    out = output_dir(args, "sweep", sweep.name)
    with quiet_stdout(args.json):
        table = run_sweep(
            sweep,
            out,
            args.scheduler,
            args.workers,
            sys.stderr.isatty(),
            ensembles=not getattr(args, "no_ensembles", False),
        )
    summary = json.loads(table.files["summary"].read_text())
    code = exit_code(summary["status"])
    if args.json:
        print_json({**summary, "out": str(out), "files": table.files, "exit_code": code})
    else:
        counts = ", ".join(f"{v} {k}" for k, v in summary["status"].items())
        print(
            f"{sweep.name}: {len(table)} points ({table.ran} run, {table.reused} reused): {counts}"
        )
        if table.rerun:
            reasons = "; ".join(f"{why} ({n})" for why, n in table.rerun.items())
            print(f"reran {sum(table.rerun.values())} finished point(s): {reasons}")
        print("\nbest configurations (non-dominated, RMS q̃ last ¼ vs peak |u|):")
        header, cells, more = best_rows(table)
        print_table(header, cells)
        if more:
            print(f"({more} more non-dominated runs in summary.json)")
        print("\nper controller:")
        print_table(*robustness_rows(summary["robustness"]))
        print(f"\nresults in {out}/ (results.csv, results.parquet, pareto.png, summary.json)")
    line = failure_line(summary["failures"], table.files.get("log"))
    if line:
        print(f"rledctl: {line}", file=sys.stderr)
    return code


def exit_code(status: dict[str, int]) -> int:
    """0 all ok, :data:`EXIT_FAILED` if a point could not run, else :data:`EXIT_DIVERGED`
    if one diverged (from the summary's status counts)."""
    if status.get("error"):
        return EXIT_FAILED
    return EXIT_DIVERGED if status.get("diverged") else 0


def failure_line(failures: dict[str, dict[str, int]], log: Path | None = None) -> str:
    """One line: how many rows failed and why (the three most frequent causes per status)."""
    if not failures:
        return ""
    total = sum(sum(c.values()) for c in failures.values())
    parts = []
    for status, label in (("diverged", "diverged"), ("error", "could not run")):
        causes = failures.get(status)
        if not causes:
            continue
        top = sorted(causes.items(), key=lambda kv: -kv[1])
        shown = ", ".join(f"{cause} ×{n}" for cause, n in top[:3])
        more = f", {len(top) - 3} other cause(s)" if len(top) > 3 else ""
        parts.append(f"{sum(causes.values())} {label} ({shown}{more})")
    where = f"; Dask's messages: {log}" if log is not None and "error" in failures else ""
    return f"{total} row(s) failed: " + "; ".join(parts) + where
