"""How fast the command line answers (part of ``rledctl bench``; issue 22).

``cli_latency`` (one row each, on the ur5 context only — the numbers do not depend on the arm
of the other rows): the wall time of real subprocesses, median of ``repeats``, each measured
in the same run as a bare ``python -c pass`` (reported beside it, and the start-up it
includes):

- ``import rledctl`` beyond a bare interpreter (goal ≤ 0.4 s);
- ``rledctl --help`` (goal ≤ 0.5 s);
- ``rledctl simulate configs/ur5.yaml --duration 1 --no-figures``, warm: the compiled library
  is in the cache from a first run (goal ≤ 1.2 s);
- the same with its figures (goal ≤ 1.2 s, issue 32), timed interleaved with the one before
  (at least 5 pairs: the difference is small against a loaded machine's noise);
- the figures' share of that command, (with − without) / with, the median of the paired
  repetitions' ratios (goal ≤ 0.2: a run's figures cost at most a fifth of it);
- the same share for the paper's case, ``rledctl simulate configs/two_link_paper.yaml
  --duration 1`` (its seven figures, Fig. 1 and Fig. 2 among them), paired the same way: context,
  no goal (issue 32's is the UR5 command's; the paper case's run is shorter, so the same
  figures are a larger share of it: 0.18–0.21 quiet where the UR5's is 0.13–0.18).

Wall times of whole commands are what a user waits for, so these goals are absolute (the
bare interpreter beside them says how fast this machine starts Python at all). "Warm" includes
Python's bytecode: the commands run without ``PYTHONDONTWRITEBYTECODE`` (set, and with a
``pip install --no-compile``, every command compiles rledctl and its dependencies from source
again: measured +0.5–1.5 s a command on this machine), so the first run writes it as a user's
first command does.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from rledctl.bench.core import BenchRow, RobotContext, Settings
from rledctl.interrupt import run_process

__all__ = ["CLI_BENCHMARKS", "bench_cli_latency"]

#: Goals [s] (issues 22 and 32; the figures' share is a ratio).
GOALS = {
    "import": 0.4,
    "help": 0.5,
    "simulate": 1.2,
    "simulate_figures": 1.2,
    "figures": 0.2,
}
#: The rows that are the figures' share (a ratio), and the scenario each ran.
SHARES = {"figures": "ur5.yaml", "figures_paper": "two_link_paper.yaml"}


def _once(argv: list[str]) -> float:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    t0 = time.perf_counter()
    run_process(argv, check=True, env=env)  # killed with its children if interrupted
    return time.perf_counter() - t0


def _wall(argv: list[str], repeats: int) -> float:
    return statistics.median(_once(argv) for _ in range(repeats))


def _figure_pairs(
    cli: list[str], scenario: Path, out: Path, n: int
) -> tuple[list[tuple[float, float]], list[str]]:
    """``n`` interleaved (without, with its figures) wall times [s] of a warm 1 s
    ``rledctl simulate scenario``, and the figures' names."""
    run = cli + ["simulate", str(scenario), "--duration", "1", "--force"]
    bare_run = run + ["--no-figures", "--out", str(out / "run")]
    figures_run = run + ["--out", str(out / "figures")]
    _once(bare_run)  # warm: the library compiled (or loaded) once, the bytecode written
    _once(figures_run)  # and the figures' modules' bytecode
    pairs = [(_once(bare_run), _once(figures_run)) for _ in range(n)]
    return pairs, sorted(p.name for p in (out / "figures").glob("*.png"))


def bench_cli_latency(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """Wall times of ``import rledctl``, ``rledctl --help`` and a warm 1 s UR5 simulation
    without and with its figures, the figures' share of the latter, and their share of the
    paper's case."""
    from rledctl.sim.scenario import canonical_scenario_path

    configs = canonical_scenario_path().parent
    if ctx.name != "ur5" or not all((configs / f).is_file() for f in SHARES.values()):
        return []
    repeats = 3 if settings.quick else 5
    py = sys.executable
    cli = [py, "-m", "rledctl.cli.main"]
    bare = _wall([py, "-c", "pass"], repeats)
    walls = {
        "import": _wall([py, "-c", "import rledctl"], repeats) - bare,
        "help": _wall(cli + ["--help"], repeats),
    }
    runs = {}
    with tempfile.TemporaryDirectory(prefix="rledctl-bench-cli-") as tmp:
        for k, name in SHARES.items():
            runs[k] = _figure_pairs(cli, configs / name, Path(tmp) / k, max(5, repeats))
    pairs = runs["figures"][0]
    walls["simulate"] = statistics.median(p[0] for p in pairs)
    walls["simulate_figures"] = statistics.median(p[1] for p in pairs)
    for k, (share_pairs, _) in runs.items():
        walls[k] = statistics.median((f - b) / f for b, f in share_pairs)
    ur5 = "`rledctl simulate configs/ur5.yaml --duration 1"
    n_ur5 = len(runs["figures"][1])
    quantities = {
        "import": "wall time of `import rledctl` beyond a bare `python -c pass`",
        "help": "wall time of `rledctl --help`",
        "simulate": f"wall time of a warm {ur5} --no-figures`",
        "simulate_figures": f"wall time of a warm {ur5}` with its {n_ur5} figures",
    } | {
        k: f"the figures' share ({len(runs[k][1])} figures) of a warm `rledctl simulate "
        f"configs/{name} --duration 1`: (with − --no-figures) / with"
        for k, name in SHARES.items()
    }
    return [
        BenchRow(
            benchmark="cli_latency",
            robot=ctx.name,
            quantity=quantities[k],
            value=v,
            unit="ratio" if k in SHARES else "s",
            goal=GOALS.get(k),
            details={
                "bare_python_s": bare,
                "repeats": repeats if k in ("import", "help") else len(pairs),
            }
            | (
                {"scenario": f"configs/{SHARES[k]}", "pairs_s": runs[k][0], "figures": runs[k][1]}
                if k in SHARES
                else {"ratio_to_bare": v / bare}
            ),
        )
        for k, v in walls.items()
    ]


CLI_BENCHMARKS = {"cli_latency": bench_cli_latency}
