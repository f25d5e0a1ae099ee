"""``rledctl bench``: every benchmark (regressor and closed loop) on every robot, in one run:
quick by default (under a minute), the long one with ``full``."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

from rledctl.bench.accuracy import ACCURACY_BENCHMARKS
from rledctl.bench.cli import CLI_BENCHMARKS
from rledctl.bench.core import (
    Benchmark,
    BenchRow,
    RobotContext,
    Settings,
    format_table,
    machine_info,
    to_json,
)
from rledctl.bench.ensemble import ENSEMBLE_BENCHMARKS
from rledctl.bench.export import EXPORT_BENCHMARKS
from rledctl.bench.identify import IDENTIFY_BENCHMARKS
from rledctl.bench.laws import LAW_BENCHMARKS
from rledctl.bench.loop import LOOP_BENCHMARKS
from rledctl.bench.mujoco import MUJOCO_BENCHMARKS
from rledctl.bench.regressor import REGRESSOR_BENCHMARKS
from rledctl.bench.tune import TUNE_BENCHMARKS
from rledctl.interrupt import partial_runs

__all__ = ["BENCHMARKS", "run_benchmarks", "script_main"]

#: The benchmark table, in run order: name → function.
BENCHMARKS: dict[str, Benchmark] = {
    **REGRESSOR_BENCHMARKS,
    **LOOP_BENCHMARKS,
    **ACCURACY_BENCHMARKS,  # the plant integrator's error vs fine-step RK4 (bench/accuracy.py)
    **MUJOCO_BENCHMARKS,  # the loop's sample vs MuJoCo's RK4 step (optional dependency)
    **LAW_BENCHMARKS,
    **EXPORT_BENCHMARKS,
    **TUNE_BENCHMARKS,  # rledctl tune of a 7-dof arm (bench/tune.py)
    **ENSEMBLE_BENCHMARKS,  # a 300-plant sweep: ensembles vs one task per point (two_link)
    **CLI_BENCHMARKS,  # how fast the command line answers (ur5 row; bench/cli.py)
    **IDENTIFY_BENCHMARKS,  # rledctl identify of a 7-dof 20 s 1 kHz log, FIGAROH beside it
}


@partial_runs(False)  # an interrupt ends the benchmarks (no row of a partial run)
def run_benchmarks(
    robots: Sequence[str] = ("two_link", "ur5", "panda"),
    full: bool = False,
    benchmarks: Sequence[str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Run every benchmark of :data:`BENCHMARKS` on every robot, in one run.

    Args:
        robots: robot names or URDF paths (``load_robot``).
        full: the long run (``rledctl bench --full``: N = 2000, 5 repeats, the 300-plant
            sweep on 2 workers, tune with a fresh cache, ...); default the quick one
            (:meth:`Settings.for_mode`; each row says what it ran).
        benchmarks: names of the benchmarks to run (default: all, in table order).
        progress: called with a short message before each step (e.g. print to stderr).

    Returns:
        dict: ``{"machine": machine_info(), "settings": {...}, "results": [row dicts],
        "goals_met": bool, "wall_time_s": float}``; a row is :meth:`BenchRow.as_dict`.
    """
    from rledctl.model.robot import load_robot
    from rledctl.symbolic.regressor import derive_regressor

    quick = not full
    settings = Settings.for_mode(quick)
    names = list(BENCHMARKS) if benchmarks is None else list(benchmarks)
    unknown = [b for b in names if b not in BENCHMARKS]
    if unknown:
        from rledctl.errors import ConfigError

        raise ConfigError(
            f"unknown benchmark(s) {', '.join(unknown)}: known {', '.join(BENCHMARKS)}"
        )
    say = progress or (lambda _msg: None)
    t0 = time.perf_counter()
    rows: list[BenchRow] = []
    for name in robots:
        say(f"{name}: loading and deriving the regressor")
        robot = load_robot(name)
        ctx = RobotContext(name=str(name), robot=robot, regressor=derive_regressor(robot))
        for bench in names:
            say(f"{name}: {bench}")
            rows += BENCHMARKS[bench](ctx, settings)
    return {
        "machine": machine_info(),
        "settings": {**asdict(settings), "full": full, "robots": [str(r) for r in robots]},
        "results": [r.as_dict() for r in rows],
        "goals_met": all(r.met is not False for r in rows),
        "wall_time_s": time.perf_counter() - t0,
    }


def script_main(
    description: str,
    results: Path,
    benchmarks: Sequence[str] | None = None,
    argv: list[str] | None = None,
) -> int:
    """The ``benchmarks/bench_*.py`` scripts: run ``benchmarks`` (default: all) with
    ``--quick``, ``--robots``, ``--only`` and ``--out`` (default ``results``), print the table,
    write the JSON. A script measures what it is for: the full run unless ``--quick``.
    Returns 0: a report, not a gate (machines are noisy; see ``goals_met``)."""
    import argparse
    import sys

    names = list(BENCHMARKS) if benchmarks is None else list(benchmarks)
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--quick", action="store_true", help="fewer samples and repeats")
    parser.add_argument("--robots", nargs="+", default=["two_link", "ur5", "panda"])
    parser.add_argument("--only", nargs="+", choices=names, help="some of the benchmarks")
    parser.add_argument("--out", type=Path, default=results, help=f"default {results}")
    args = parser.parse_args(argv)
    result = run_benchmarks(
        tuple(args.robots),
        not args.quick,
        args.only or names,
        progress=lambda m: print(f"bench: {m}", file=sys.stderr, flush=True),
    )
    print(format_table(result))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(to_json(result) + "\n")
    print(f"\nwritten {args.out}")
    return 0
