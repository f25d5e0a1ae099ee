"""How fast the command line answers (part of ``rledctl bench``; issue 22).

``cli_latency`` (one row each, on the ur5 context only — the numbers do not depend on the arm
of the other rows): the wall time of real subprocesses, median of ``repeats``, each measured
in the same run as a bare ``python -c pass`` (reported beside it, and the start-up it
includes):

- ``import rledctl`` beyond a bare interpreter (goal ≤ 0.4 s);
- ``rledctl --help`` (goal ≤ 0.5 s);
- ``rledctl simulate configs/ur5.yaml --duration 1 --no-figures``, warm: the compiled library
  is in the cache from a first run (goal ≤ 1.2 s).

Wall times of whole commands are what a user waits for, so these goals are absolute (the
bare interpreter beside them says how fast this machine starts Python at all).
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

from rledctl.bench.core import BenchRow, RobotContext, Settings
from rledctl.interrupt import run_process

__all__ = ["CLI_BENCHMARKS", "bench_cli_latency"]

#: Goals [s] (issue 22).
GOALS = {"import": 0.4, "help": 0.5, "simulate": 1.2}


def _wall(argv: list[str], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run_process(argv, check=True)  # killed with its children if interrupted
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_cli_latency(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """Wall times of ``import rledctl``, ``rledctl --help`` and a warm 1 s UR5 simulation."""
    from rledctl.sim.scenario import canonical_scenario_path

    ur5 = canonical_scenario_path().parent / "ur5.yaml"
    if ctx.name != "ur5" or not ur5.is_file():
        return []
    repeats = 3 if settings.samples < Settings().samples else 5
    py = sys.executable
    cli = [py, "-m", "rledctl.cli.main"]
    bare = _wall([py, "-c", "pass"], repeats)
    with tempfile.TemporaryDirectory(prefix="rledctl-bench-cli-") as tmp:
        run = cli + ["simulate", str(ur5), "--duration", "1", "--no-figures", "--force"]
        run += ["--out", str(Path(tmp) / "run")]
        _wall(run, 1)  # warm: the library compiled (or loaded) once
        walls = {
            "import": _wall([py, "-c", "import rledctl"], repeats) - bare,
            "help": _wall(cli + ["--help"], repeats),
            "simulate": _wall(run, repeats),
        }
    quantities = {
        "import": "wall time of `import rledctl` beyond a bare `python -c pass`",
        "help": "wall time of `rledctl --help`",
        "simulate": "wall time of a warm `rledctl simulate configs/ur5.yaml --duration 1`",
    }
    return [
        BenchRow(
            benchmark="cli_latency",
            robot=ctx.name,
            quantity=quantities[k],
            value=v,
            unit="s",
            goal=GOALS[k],
            details={"bare_python_s": bare, "repeats": repeats, "ratio_to_bare": (v / bare)},
        )
        for k, v in walls.items()
    ]


CLI_BENCHMARKS = {"cli_latency": bench_cli_latency}
