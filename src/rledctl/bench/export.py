"""Benchmark of the exported C controller (part of ``rledctl bench``).

``export_step_vs_aba``: per robot, the CPU time of one ``<name>_step`` of the exported
controller (the artefact's own ``timing.c``, built by its Makefile with ``-O2``: thread CPU
clock, median of repeats of many samples) / one ``pin.aba`` call of the plant's model from a
Python loop, the two measured alternately in the same run (rledctl.bench.core). The
issue's bounds (≤ 1 µs for the two-link arm, ≤ 5 µs for a 7-dof arm) are kept as ratios:
one pin.aba call took 1.05 µs (two_link) and 2.5 µs (panda) on the machine the goals were
set on, so the goals are 0.95 and 2.0 (ur5 shares panda's). Absolute times are details.

The setups: two_link is configs/two_link_paper.yaml; other robots their configs/<robot>.yaml
(gains: auto) when there is one, else they are skipped.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from rledctl.bench.core import BenchRow, RobotContext, Settings

__all__ = ["EXPORT_BENCHMARKS", "STEP_GOALS", "bench_export_step_vs_aba"]

#: Goals of the ratio (one C step / one pin.aba call), by robot.
STEP_GOALS = {"two_link": 0.95, "ur5": 2.0, "panda": 2.0}


def _scenario_path(name: str) -> Path | None:
    from rledctl.sim.scenario import canonical_scenario_path

    configs = canonical_scenario_path().parent
    path = configs / ("two_link_paper.yaml" if name == "two_link" else f"{name}.yaml")
    return path if path.is_file() else None


def bench_export_step_vs_aba(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """One C step of the exported controller / one pin.aba call (module docstring)."""
    from rledctl.export.artefact import export_controller
    from rledctl.export.build import build_artefact, measure_timing
    from rledctl.sim.scenario import load_scenario

    path = _scenario_path(ctx.name)
    if path is None:
        return []
    scenario = load_scenario(path)
    setup = scenario.build()
    samples = 20000 if settings.quick else 200000
    with tempfile.TemporaryDirectory(prefix="rledctl-bench-export-") as tmp:
        t0 = time.perf_counter()
        art = export_controller(setup, Path(tmp) / "c", name="bench", build=False)
        t_export = time.perf_counter() - t0
        t0 = time.perf_counter()
        if not build_artefact(art.out_dir, art.name):
            return []
        t_build = time.perf_counter() - t0
        timing = measure_timing(
            art.out_dir, art.name, setup, samples=samples, repeats=max(3, settings.repeats)
        )
    return [
        BenchRow(
            benchmark="export_step_vs_aba",
            robot=ctx.name,
            quantity=f"one exported C step (make timing, -O2, {samples} steps) / one pin.aba "
            "call from Python",
            value=timing["ratio_to_pin_aba"],
            unit="ratio",
            goal=STEP_GOALS.get(ctx.name),
            details={
                "c_step_us": timing["ns_per_step"] / 1e3,
                "pin_aba_us": timing["pin_aba_us"],
                "law": art.manifest["law"],
                "instructions": art.manifest["instructions"],
                "state_bytes": 8 * art.manifest["state_doubles"],
                "export_s": t_export,
                "build_s": t_build,
                "samples": samples,
                "clock": timing["clock"],
            },
        )
    ]


#: The export benchmarks, in run order: name → function.
EXPORT_BENCHMARKS = {"export_step_vs_aba": bench_export_step_vs_aba}
