"""The redesign against its baselines on one scenario, clean and with realistic sensing.

``compare(scenario)`` runs the scenario's plant, trajectory and timing with each controller:

- ``hybrid`` — the redesign (the scenario's gains);
- ``su1995`` — the design of [16] the paper improves on: same I_d and gains, but u uses
  the exact İ_d from q̇ and Φ̇a (clean: the true q̇; realistic: the backward difference of
  the measured position, as a real drive would);
- ``computed_torque`` — perfect-model computed torque with a high-gain current loop (the
  best case, full knowledge; it measures q̇ like ``su1995``);
- ``hybrid_fixed`` — the redesign with adaptation off (σ = 0, η = 0).

"Realistic" sensing: encoder quantisation of 2¹⁶ counts per revolution and Gaussian
current noise of 1 % of the peak |I| of that controller's clean run. Each row reports the
last-quarter RMS tracking error per joint, the peaks of |u| and |I|, and the total
variation of u per second (a chattering measure, from the log at its sampling).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rledctl.formats import format_value
from rledctl.interrupt import partial_runs
from rledctl.sim.results import SimResult
from rledctl.sim.scenario import Scenario, load_scenario

__all__ = [
    "CONTROLLERS_COMPARED",
    "ComparisonRow",
    "compare",
    "comparison_rows",
    "format_comparison",
]

CONTROLLERS_COMPARED = ("hybrid", "su1995", "computed_torque", "hybrid_fixed")
ENCODER_COUNTS = 2**16
NOISE_FRACTION = 0.01


@dataclass
class ComparisonRow:
    """One controller under one sensing condition."""

    controller: str
    sensing: str
    status: str
    rms_last_quarter: list[float]
    max_abs_u: float
    max_abs_I: float
    u_variation_per_s: float
    current_noise_std: float
    result: SimResult | None = None

    def to_dict(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k != "result"}
        return d


@partial_runs(False)  # an interrupt ends the comparison (no row of a partial run)
def compare(
    scenario: Scenario | str,
    controllers: tuple[str, ...] = CONTROLLERS_COMPARED,
    sensing: tuple[str, ...] = ("clean", "realistic"),
    duration: float | None = None,
    backend: str = "compiled",
    keep_results: bool = False,
) -> list[ComparisonRow]:
    """Run every controller under every sensing condition; return the rows.

    Args:
        scenario: a scenario (its controller section gives the gains of the adaptive ones).
        controllers: names from :data:`CONTROLLERS_COMPARED`.
        sensing: ``"clean"`` and/or ``"realistic"``.
        duration: override of the scenario's duration [s].
        backend: simulation backend.
        keep_results: keep each run's :class:`SimResult` in its row.
    """
    from rledctl.sim.run import simulate

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if duration is not None:
        scenario = scenario.with_updates(simulation={"duration": float(duration)})
    gains = dict(scenario.spec.controller.gains)
    rows = []
    for name in controllers:
        peak_clean = None
        for mode in ("clean", "realistic"):
            if mode not in sensing and not (mode == "clean" and "realistic" in sensing):
                continue
            ctrl_gains = {} if name == "computed_torque" else dict(gains)
            measurement = {"encoder_counts": None, "current_noise_std": 0.0}
            noise = 0.0
            if mode == "realistic":
                noise = NOISE_FRACTION * (peak_clean or 0.0)
                measurement = {"encoder_counts": ENCODER_COUNTS, "current_noise_std": noise}
                if name == "su1995":
                    ctrl_gains["velocity"] = "difference"
            sc = scenario.with_updates(
                controller={"name": name, "gains": ctrl_gains}, measurement=measurement
            )
            result = simulate(sc, backend=backend, progress=False)
            m = result.metrics
            if mode == "clean":
                peak_clean = float(m["max_abs_I_overall"] or 0.0)
            if mode not in sensing:
                continue
            duration_run = max(float(result.t[-1] - result.t[0]), 1e-12)
            rows.append(
                ComparisonRow(
                    controller=name,
                    sensing=mode,
                    status=m["status"],
                    rms_last_quarter=m["rms_q_tilde_last_quarter"],
                    max_abs_u=float(m["max_abs_u_overall"] or np.nan),
                    max_abs_I=float(m["max_abs_I_overall"] or np.nan),
                    u_variation_per_s=float(np.sum(m["total_variation_u"])) / duration_run,
                    current_noise_std=noise,
                    result=result if keep_results else None,
                )
            )
    return rows


def comparison_rows(
    rows: list[ComparisonRow], joint_names: tuple[str, ...] | None = None
) -> tuple[list[str], list[list[str]]]:
    """``(header, cells)`` of the rows' table: controller, sensing, status, the last-quarter
    RMS q̃ per joint [rad], peak |u| [V], peak |I| [A] and TV(u)/s [V/s], the numbers by
    :func:`~rledctl.formats.format_value` (``rledctl compare`` prints it)."""
    n = len(rows[0].rms_last_quarter) if rows else len(joint_names or ())
    names = joint_names or tuple(f"q{i + 1}" for i in range(n))
    header = [
        "controller",
        "sensing",
        "status",
        *(f"RMS q̃ {j} last ¼ [rad]" for j in names),
        "peak |u| [V]",
        "peak |I| [A]",
        "TV(u)/s [V/s]",
    ]
    cells = [
        [
            r.controller,
            r.sensing,
            r.status,
            *(format_value(x) for x in r.rms_last_quarter),
            format_value(r.max_abs_u, 4),
            format_value(r.max_abs_I, 4),
            format_value(r.u_variation_per_s, 4),
        ]
        for r in rows
    ]
    return header, cells


def format_comparison(rows: list[ComparisonRow], joint_names: tuple[str, ...] | None = None) -> str:
    """A Markdown table of the rows (the README's comparison table): :func:`comparison_rows`."""
    if not rows:
        return ""
    header, cells = comparison_rows(rows, joint_names)
    lines = [
        "| " + " | ".join(h.replace("|", "\\|") for h in header) + " |",
        "|" + "---|" * len(header),
    ]
    lines += ["| " + " | ".join(row) + " |" for row in cells]
    return "\n".join(lines)
