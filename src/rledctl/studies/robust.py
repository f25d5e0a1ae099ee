"""Gains over a declared set of plants: one ensemble of sampled plants and vertices per gain set.

:func:`evaluate_gains` runs a scenario's gains on plants of its declared ``uncertainty``
(:class:`~rledctl.sim.uncertainty.DeclaredUncertainty`: Latin-hypercube samples and the set's
vertices) in ensembles (:func:`~rledctl.sim.ensemble.simulate_many`: every plant of one arm
shares one generated library, the gains are its parameters) and summarises them
(:class:`RobustSummary`): runs bounded (status ok), converged (bounded and the last-quarter RMS
q̃, max over joints, below :data:`CONVERGED_RMS`), worst / median / a quantile of that RMS,
peak |u| against the voltage limit. ``rledctl tune --robust`` (:mod:`rledctl.studies.tune`)
and ``benchmarks/bench_robust.py`` use it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rledctl.errors import ConfigError
from rledctl.formats import jsonable

__all__ = ["CONVERGED_RMS", "RobustSummary", "evaluate_gains", "plant_set", "summarize"]

#: Converged: bounded and the last-quarter RMS q̃ (max over joints) below this [rad].
CONVERGED_RMS = 1e-3


@dataclass
class RobustSummary:
    """One gain set over a set of plants.

    Attributes:
        label: what was run; runs, bounded, converged: counts; converged_share: converged/runs.
        worst_rms, median_rms, quantile_rms: last-quarter RMS q̃ (max over joints) [rad] over
            the bounded runs (worst = inf when a run is not bounded); ``quantile`` its level.
        max_abs_u: the largest peak |u| [V]; u_limit: the smallest voltage limit [V] (inf
            without one); within_voltage: every peak |u| ≤ its joint's limit.
        vertices_converged, vertices: converged vertex runs and vertex runs.
        rows: one dict per plant (label, status, rms, peak |u|, ...).
        wall_s: wall seconds of the ensemble runs.
    """

    label: str
    runs: int
    bounded: int
    converged: int
    converged_share: float
    worst_rms: float
    median_rms: float
    quantile_rms: float
    quantile: float
    max_abs_u: float
    u_limit: float
    within_voltage: bool
    vertices_converged: int = 0
    vertices: int = 0
    rows: list[dict[str, Any]] = field(default_factory=list)
    wall_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return jsonable({k: getattr(self, k) for k in self.__dataclass_fields__})

    def line(self) -> str:
        """One line: converged share, worst / median RMS, peak |u|."""
        return (
            f"{self.label}: {self.converged}/{self.runs} converged "
            f"({100 * self.converged_share:.1f} %), {self.bounded}/{self.runs} bounded; "
            "last-quarter RMS q̃ worst "
            f"{self.worst_rms:.3g}, median {self.median_rms:.3g}, q{100 * self.quantile:g} "
            f"{self.quantile_rms:.3g} rad; peak |u| {self.max_abs_u:.4g} V (limit "
            f"{self.u_limit:.4g} V); vertices {self.vertices_converged}/{self.vertices} converged"
        )


def plant_set(scenario, count: int | None = None, seed: int | None = None, vertices: bool = True):
    """The declared set's plants: ``count`` samples (default the section's ``samples``) and,
    with ``vertices``, its vertices after them. Raises ConfigError without a section."""
    from rledctl.sim.uncertainty import DeclaredUncertainty

    unc = DeclaredUncertainty.of(scenario)
    if unc is None:
        raise ConfigError(
            f"{scenario.where()}: no uncertainty section: declare what is not known "
            "(uncertainty: {payload: ..., inertia_scale: ..., electrical: ...} or the CLI's "
            "--payload-range, --inertia-range, --motor-range)"
        )
    plants = unc.sample(count, seed) + (unc.vertices() if vertices else [])
    return unc, plants


def evaluate_gains(
    scenario,
    gains: dict[str, Any] | str,
    plants,
    unc,
    duration: float | None = None,
    label: str = "",
    quantile: float = 0.9,
) -> RobustSummary:
    """Run ``gains`` (a ``controller.gains`` mapping, or ``"auto"``) on every plant.

    ``scenario`` keeps its trajectory, initial state and timing (``duration`` overrides);
    with ``"auto"`` the gains are designed once, on the scenario as given (with its
    ``uncertainty`` section or without it), and that design runs on every plant.
    """
    from rledctl.sim.ensemble import simulate_many

    base = (
        scenario if duration is None else scenario.with_updates(simulation={"duration": duration})
    )
    if gains == "auto" or (isinstance(gains, dict) and gains.get("auto")):
        setup = base.build()
        g = setup.controller.gains.to_dict()
        g["gamma_sq"] = setup.controller.gains.gamma_sq
        gains = {k: v for k, v in g.items() if v is not None and k != "gamma"}
    base = base.with_updates(controller={"name": scenario.spec.controller.name, "gains": gains})
    members = unc.scenarios(base, plants)
    t0 = time.perf_counter()
    results = simulate_many(members)
    wall = time.perf_counter() - t0
    limit = np.broadcast_to(np.asarray(members[0].build().actuators.voltage_limit, float), (unc.n,))
    return summarize(label or "gains", plants, results, limit, quantile, wall)


def summarize(label, plants, results, limit, quantile: float = 0.9, wall: float = 0.0):
    """:class:`RobustSummary` of the runs ``results`` of ``plants`` (same order)."""
    rows = []
    for p, r in zip(plants, results, strict=True):
        row: dict[str, Any] = {"plant": p.label, "payload_mass": p.payload_mass}
        if isinstance(r, Exception):
            row.update(status="error" if not _diverged(r) else "diverged", cause=str(r))
        else:
            m = r.metrics
            lq = m["rms_q_tilde_last_quarter"]
            row.update(
                status=m["status"],
                rms=float(max(lq)) if m["status"] == "ok" and lq else math.inf,
                rms_joint=list(lq or []),
                rms_first_second=float(max(m.get("rms_q_tilde_first_second") or [math.inf])),
                max_abs_u=float(m["max_abs_u_overall"] or 0.0),
                max_abs_u_joint=list(m["max_abs_u"] or []),
                max_abs_I_joint=list(m["max_abs_I"] or []),
            )
        rows.append(row)
    ok = [r for r in rows if r["status"] == "ok"]
    rms = np.array([r["rms"] for r in ok]) if ok else np.array([math.inf])
    converged = [r for r in ok if r["rms"] < CONVERGED_RMS]
    verts = [r for r in rows if r["plant"].startswith("vertex")]
    peak_u = max((r.get("max_abs_u", 0.0) for r in ok), default=math.inf)
    within = all(
        np.all(np.asarray(r["max_abs_u_joint"], float) <= limit * (1 + 1e-9)) for r in ok
    ) and len(ok) == len(rows)
    return RobustSummary(
        label=label,
        runs=len(rows),
        bounded=len(ok),
        converged=len(converged),
        converged_share=len(converged) / max(1, len(rows)),
        worst_rms=float(np.max(rms)) if len(ok) == len(rows) else math.inf,
        median_rms=float(np.median(rms)),
        quantile_rms=float(np.quantile(rms, quantile)) if len(ok) == len(rows) else math.inf,
        quantile=quantile,
        max_abs_u=float(peak_u),
        u_limit=float(np.min(limit)),
        within_voltage=bool(within),
        vertices_converged=sum(1 for r in verts if r in converged),
        vertices=len(verts),
        rows=rows,
        wall_s=wall,
    )


def _diverged(exc: Exception) -> bool:
    from rledctl.errors import DivergenceError

    return isinstance(exc, DivergenceError)
