"""What every benchmark shares: settings, a measurement row, the per-robot context, the
machine description and the table/JSON formatting (``rledctl bench``).

Machines are noisy (and this one shares its cores), so a verdict is a ratio of two
measurements taken in the same run, interleaved so that load on another core affects
both alike; absolute times are kept for context only.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from rledctl.formats import jsonable

if TYPE_CHECKING:
    from rledctl.model.robot import RobotModel
    from rledctl.symbolic.regressor import AugmentedRegressor

__all__ = [
    "Benchmark",
    "BenchRow",
    "RobotContext",
    "Settings",
    "cache_dir",
    "format_table",
    "result_lines",
    "result_rows",
    "machine_info",
    "full_run_only",
    "not_in_quick_run",
    "time_fresh_and_cached",
    "to_json",
]


@dataclass(frozen=True)
class Settings:
    """How much work each benchmark does (``quick`` shrinks every count).

    Attributes:
        samples: N, batch size of the per-sample timings.
        repeats: interleaved repeats of a timed pair (median taken).
        derivation_repeats: derivations per robot (median taken).
        blas_single_thread: also time the derivation with BLAS limited to one thread.
        seed: seed of the random states.
        quick: the quick run (``rledctl bench``'s default; ``--full`` is the long one): each
            benchmark also shortens what it simulates, or skips what takes minutes, and says
            so in its rows.
    """

    samples: int = 2000
    repeats: int = 5
    derivation_repeats: int = 3
    blas_single_thread: bool = True
    seed: int = 0
    quick: bool = False

    @classmethod
    def for_mode(cls, quick: bool) -> Settings:
        if quick:
            return cls(
                samples=200, repeats=3, derivation_repeats=1, blas_single_thread=False, quick=True
            )
        return cls()


@dataclass
class BenchRow:
    """One row of the benchmark table.

    Attributes:
        benchmark: which benchmark produced it (``"derivation"``, ``"phi_a_vs_pinocchio"``...).
        robot: robot name.
        quantity: what ``value`` is, in words.
        value: the measured number, in ``unit``.
        unit: ``"ratio"``, ``"s"``, ``"ms"``, ``"µs"``, or a physical unit (``"rad"``, ``"A"``).
        goal: upper bound the value should stay under, or None (context only).
        details: the absolute times behind a ratio, and settings [µs, s, ...].
    """

    benchmark: str
    robot: str
    quantity: str
    value: float
    unit: str
    goal: float | None = None
    details: dict = field(default_factory=dict)

    @property
    def met(self) -> bool | None:
        """Whether ``value <= goal`` (None without a goal)."""
        return None if self.goal is None else bool(self.value <= self.goal)

    def as_dict(self) -> dict:
        return {**asdict(self), "met": self.met}


@dataclass
class RobotContext:
    """What the benchmarks of one robot share: the robot and its regressor (derived once)."""

    name: str
    robot: RobotModel
    regressor: AugmentedRegressor

    def row(
        self, benchmark: str, quantity: str, value: float, unit: str, goal=None, **details
    ) -> BenchRow:
        """A :class:`BenchRow` of this robot (``details`` given as keywords)."""
        return BenchRow(benchmark, self.name, quantity, value, unit, goal, details)


Benchmark = Callable[[RobotContext, Settings], list[BenchRow]]


def full_run_only(
    ctx: RobotContext, settings: Settings, benchmark: str, what: str, dof: int | None = None
) -> list[BenchRow] | None:
    """The rows of a full-run-only benchmark that is not run here: [] on an arm of other than
    ``dof`` joints (if given), :func:`not_in_quick_run`'s row in a quick run; None: run it."""
    if dof is not None and ctx.robot.n != dof:
        return []
    return not_in_quick_run(ctx, benchmark, what) if settings.quick else None


def not_in_quick_run(ctx: RobotContext, benchmark: str, what: str) -> list[BenchRow]:
    """The row of a benchmark that only the full run runs (a workflow of tens of seconds):
    value NaN, its quantity saying what ``rledctl bench --full`` measures there."""
    quantity = f"{what}: not run in the quick run (rledctl bench --full runs it)"
    return [BenchRow(benchmark, ctx.name, quantity, float("nan"), "s")]


# --------------------------------------------------------------------------- reporting


def machine_info() -> dict:
    """CPU model, cores, load, Python and library versions (the context of the numbers)."""
    import casadi
    import pinocchio

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = os.cpu_count()
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "cores_usable": usable,
        "load_average": load,
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "pinocchio": pinocchio.__version__,
        "casadi": casadi.__version__,
        "numpy": np.__version__,
    }


def format_table(result: dict) -> str:
    """The result of :func:`run_benchmarks` as plain text: :func:`result_lines` around the
    table of :func:`result_rows` (its columns aligned, the values right-aligned)."""
    head, foot = result_lines(result)
    header, rows = result_rows(result)
    table = [header, *rows]
    widths = [max(len(row[i]) for row in table) for i in range(len(header) - 1)]
    lines = list(head)
    for row in table:
        cells = [
            c.ljust(w) if i != 2 else c.rjust(w)
            for i, (c, w) in enumerate(zip(row, widths, strict=False))
        ]
        lines.append("  ".join([*cells, row[-1]]).rstrip())
    return "\n".join([*lines, *foot])


def result_lines(result: dict) -> tuple[list[str], list[str]]:
    """The lines before the table of a result of :func:`run_benchmarks` (the machine and
    the settings) and after it (the goals missed, the wall time)."""
    m = result["machine"]
    load = m.get("load_average")
    head = [
        f"machine: {m['cpu']}, {m['cores']} cores ({m['cores_usable']} usable)"
        + (f", load {load[0]:.2f}" if load else ""),
        f"python {m['python']}, pinocchio {m['pinocchio']}, casadi {m['casadi']}, "
        f"numpy {m['numpy']}",
        f"settings: N = {result['settings']['samples']}, {result['settings']['repeats']} "
        f"interleaved repeats{' (quick)' if result['settings']['quick'] else ''}",
        "",
    ]
    missed = [r for r in result["results"] if r["met"] is False]
    foot = [
        "",
        "all goals met"
        if not missed
        else f"{len(missed)} goal(s) missed: "
        + ", ".join(f"{r['robot']} {r['benchmark']}" for r in missed),
        f"benchmark wall time {result['wall_time_s']:.1f} s",
    ]
    return head, foot


def result_rows(result: dict) -> tuple[list[str], list[list[str]]]:
    """``(header, cells)`` of a result's table: robot, benchmark, value, goal, verdict
    (ok / MISSED) and what the value measures, one row per benchmark."""
    header = ["robot", "benchmark", "value", "goal", "", "quantity"]
    rows = []
    for r in result["results"]:
        goal = "" if r["goal"] is None else f"≤ {r['goal']:g}"
        verdict = {None: "", True: "ok", False: "MISSED"}[r["met"]]
        rows.append([r["robot"], r["benchmark"], _value(r), goal, verdict, _quantity(r)])
    return header, rows


def to_json(result: dict) -> str:
    """The result of :func:`run_benchmarks` as JSON text (non-finite numbers → null)."""
    return json.dumps(jsonable(result), indent=2, ensure_ascii=False, allow_nan=False)


def write_record(path: Path, record: dict | list) -> None:
    """Write a benchmark script's record to ``path`` as JSON (its folder made): the machine's
    facts (:func:`machine_info`) under ``"machine"`` beside the record's own keys (a list
    under ``"results"``), NumPy numbers as plain ones, non-finite numbers as null."""
    body = record if isinstance(record, dict) else {"results": record}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(to_json({"machine": machine_info(), **body}) + "\n")


def _value(row: dict) -> str:
    unit = row["unit"]
    return f"{row['value']:.3f}" if unit == "ratio" else f"{row['value']:.3g} {unit}"


def _quantity(row: dict) -> str:
    d = row["details"]
    if row["benchmark"] == "phi_a_vs_pinocchio":
        return (
            f"{row['quantity']}: {d['phi_a_us']:.2f} µs vs {d['pinocchio_us']:.2f} µs "
            f"(of which allocating Φa's output ≈ {d['output_alloc_us']:.2f} µs)"
        )
    return row["quantity"]


@contextmanager
def cache_dir(path: Path) -> Iterator[None]:
    """Point the code-generation cache at ``path`` for the duration of the block."""
    old = os.environ.get("RLEDCTL_CACHE_DIR")
    os.environ["RLEDCTL_CACHE_DIR"] = str(path)
    try:
        yield
    finally:
        if old is None:
            del os.environ["RLEDCTL_CACHE_DIR"]
        else:
            os.environ["RLEDCTL_CACHE_DIR"] = old


T = TypeVar("T")


def time_fresh_and_cached(
    build: Callable[[], T], usable: Callable[[T], bool]
) -> tuple[T, float, float] | None:
    """Wall times [s] of ``build()`` (a compile-and-load) in a fresh temporary
    code-generation cache, then in a second fresh cache holding a copy of the first's files
    (so that the cached start-up really loads from disk): ``(first result, t_first,
    t_cached)``, or None when ``usable(first result)`` is false (no compiler: nothing to
    measure)."""
    with tempfile.TemporaryDirectory(prefix="rledctl-bench-") as tmp:
        first, cached = Path(tmp, "first"), Path(tmp, "cached")
        with cache_dir(first):
            t0 = time.perf_counter()
            result = build()
            t_first = time.perf_counter() - t0
        if not usable(result):
            return None
        shutil.copytree(first, cached)
        with cache_dir(cached):
            t0 = time.perf_counter()
            build()
            t_cached = time.perf_counter() - t0
    return result, t_first, t_cached
