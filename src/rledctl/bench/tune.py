"""Benchmark of ``rledctl tune`` (part of ``rledctl bench``): the issue's "tune under 2 minutes
on 2 cores for a 7-dof arm".

On each 7-dof robot of the run (panda by default; the others are skipped): ``rledctl init``'s
48 V motors in a temporary directory, the ``simulate ROBOT ACTUATORS`` scenario for 10 s, and
:func:`rledctl.studies.tune.tune` with its default settings, in a fresh
``RLEDCTL_CACHE_DIR`` so that the time includes generating and compiling the closed loop
(what a user waits for on a new arm). Reported: wall time (goal ≤ 120 s) with the CPU time,
the stages' times, the candidates and simulations, and rule vs tuned worst-joint
last-quarter RMS. The quick run (``rledctl bench``'s default) does not run it: its row says so.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from rledctl.bench.core import BenchRow, RobotContext, Settings, cache_dir, full_run_only

#: Wall-time goal of one tune of a 7-dof arm [s].
GOAL_S = 120.0


def bench_tune(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """Wall time of one ``tune`` of a 7-dof arm (module docstring); [] for other arms."""
    what = "wall time of rledctl tune (init motors, 10 s scenario, fresh compile cache)"
    if (skipped := full_run_only(ctx, settings, "tune", what, dof=7)) is not None:
        return skipped
    from rledctl.sim.scenario import scenario_for
    from rledctl.studies.sizing import init_robot
    from rledctl.studies.tune import TuneSettings, tune

    tune_settings = TuneSettings()
    with tempfile.TemporaryDirectory(prefix="rledctl-bench-tune-") as tmp:
        res = init_robot(ctx.name, tmp)
        sc = scenario_for(ctx.name, res["actuators"]).with_updates(simulation={"duration": 10.0})
        fresh = Path(tmp) / "cache"
        with cache_dir(fresh):
            wall0, cpu0 = time.perf_counter(), time.process_time()
            rep = tune(sc, tune_settings)
            wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    r, t = rep.rule["simulation"], rep.tuned["simulation"]
    return [
        BenchRow(
            benchmark="tune",
            robot=ctx.name,
            quantity="wall time of rledctl tune (init motors, 10 s scenario, fresh compile cache)",
            value=wall,
            unit="s",
            goal=GOAL_S,
            details={
                "cpu_s": cpu,
                "stages_s": rep.timings,
                "candidates": len(rep.search),
                "simulations": sum(1 for s in rep.search if s.get("sim")),
                "improved": rep.improved,
                "rule_worst_rms": r["worst_rms"],
                "tuned_worst_rms": t["worst_rms"],
                "rule_peak_u": r["max_abs_u"],
                "tuned_peak_u": t["max_abs_u"],
            },
        )
    ]


TUNE_BENCHMARKS = {"tune": bench_tune}
