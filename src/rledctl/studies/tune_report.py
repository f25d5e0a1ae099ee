"""The records of ``rledctl tune``: :class:`TuneSettings` (what the search tries and demands),
:class:`Knobs` (one candidate's constants) and :class:`TuneReport` (rule vs tuned, the
certificate, the search log), with the number formatting their text shares."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from rledctl.errors import ConfigError
from rledctl.sim.results import jsonable

__all__ = ["Knobs", "TuneReport", "TuneSettings"]


@dataclass(frozen=True)
class TuneSettings:
    """What the search tries and what it demands (see the module docstring).

    Attributes:
        gammas: γ values (capped at 0.01/Ts by the design).
        ratios: κ/γ values, ascending (the scan stops at the first that fails).
        scales: Γ / Γ_rule values, ascending.
        sigma_scales: σ / σ_rule values tried on the best candidate (1 is always kept).
        scan_points, points: static points of q_d linearised while scanning, and for the
            final certificate.
        min_decay: λ_m [1/s], the decay every oscillatory mode must keep.
        chatter: bound on each joint's TV(u)/s relative to the rule's.
        current_slack: each joint's peak |I| may exceed max(its current_limit, or U/R without
            one, the rule's peak) by this
            fraction (a voltage-limited motor exceeds its stall current U/R only by the
            back-EMF of the motion).
        refine: run the short simulations (else: the linear optimum, not simulated).
        refine_duration: their length [s] (at most the scenario's).
        finalists: front candidates simulated.
        backoff: smaller certified κ/γ tried on a finalist's line when its run breaks a
            simulated bound (chattering, current).
        joint_steps, joint_factor: per-joint Γ steps on the worst joint.
        verify: best candidates re-run at the scenario's duration against the rule.
        time_budget: wall seconds after which the search stops adding candidates (the
            certificate and the verification always run).
    """

    gammas: tuple[float, ...] = (20.0, 30.0, 40.0)
    ratios: tuple[float, ...] = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0)
    scales: tuple[float, ...] = (0.5, 0.7, 1.0, 1.4, 2.0)
    sigma_scales: tuple[float, ...] = (1.0, 2.0, 4.0)
    scan_points: int = 3
    points: int = 8
    min_decay: float = 2.0
    chatter: float = 2.0
    current_slack: float = 0.1
    refine: bool = True
    refine_duration: float = 5.0
    finalists: int = 8
    backoff: int = 2
    joint_steps: int = 4
    joint_factor: float = 1.4
    verify: int = 2
    time_budget: float = 90.0

    @classmethod
    def quick(cls, **overrides: Any) -> TuneSettings:
        """A small search (``rledctl tune --quick``): γ, κ/γ and two Γ scales, few runs."""
        values = {
            "gammas": (20.0, 40.0),
            "ratios": (1.0, 2.0, 4.0, 6.0),
            "scales": (0.7, 1.0),
            "sigma_scales": (1.0,),
            "scan_points": 2,
            "points": 3,
            "finalists": 3,
            "backoff": 1,
            "joint_steps": 1,
            "verify": 1,
            "refine_duration": 2.0,
        }
        return cls(**{**values, **overrides})

    def __post_init__(self) -> None:
        for name in ("gammas", "ratios", "scales", "sigma_scales"):
            values = getattr(self, name)
            if not values or not all(
                isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in values
            ):
                raise ConfigError(f"tune: {name} must be positive numbers, got {values!r}")
        if not (isinstance(self.current_slack, (int, float)) and self.current_slack >= 0):
            raise ConfigError(f"tune: current_slack must be ≥ 0, got {self.current_slack!r}")
        for name in ("min_decay", "chatter", "refine_duration", "joint_factor", "time_budget"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"tune: {name} must be a positive number, got {v!r}")
        if int(self.backoff) < 0:
            raise ConfigError("tune: backoff must be ≥ 0")
        for name in ("scan_points", "points", "finalists", "verify"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"tune: {name} must be ≥ 1")
        if int(self.joint_steps) < 0:
            raise ConfigError("tune: joint_steps must be ≥ 0")


@dataclass(frozen=True)
class Knobs:
    """One candidate: γ, κ/γ, Γ/Γ_rule, σ/σ_rule and the per-joint Γ factors."""

    gamma: float
    ratio: float = 1.0
    scale: float = 1.0
    sigma_scale: float = 1.0
    joint: tuple[float, ...] = ()

    def label(self) -> str:
        j = (
            ""
            if not any(f != 1.0 for f in self.joint)
            else (" Γ_i×(" + ", ".join(f"{f:.3g}" for f in self.joint) + ")")
        )
        return (
            f"γ={self.gamma:.3g} κ/γ={self.ratio:.3g} Γ×{self.scale:.3g} "
            f"σ×{self.sigma_scale:.3g}{j}"
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "gamma": self.gamma,
            "kappa_over_gamma": self.ratio,
            "Gamma_scale": self.scale,
            "sigma_scale": self.sigma_scale,
            "Gamma_joint_factors": list(self.joint),
        }


@dataclass
class TuneReport:
    """The result of :func:`tune`.

    Attributes:
        scenario: the scenario's name; robot, joint_names.
        rule, tuned: ``{"knobs", "gains", "linear", "simulation"}`` each; ``linear`` holds
            the certificate's numbers (``rate``, ``max_abs_z``, ``max_abs_z_fast``,
            ``margin``, ``fast_decay``, ``points``), ``simulation`` the full-duration metrics
            (worst-joint and per-joint last-quarter RMS, peak |u|, |I|, TV(u)/s, status).
        improved: whether the tuned gains beat the rule (else ``tuned`` is the rule).
        margin: the certified bound: ``min_decay`` [1/s] used and 1 − e^{−λ_m Ts}.
        search: one row per candidate tried (knobs, stage, linear and simulated numbers).
        timings: wall seconds per stage; settings: the :class:`TuneSettings` used.
        notes: one line each (relaxed margins, fall-backs, skipped stages).
    """

    scenario: str
    robot: str
    joint_names: list[str]
    rule: dict[str, Any]
    tuned: dict[str, Any]
    improved: bool
    margin: dict[str, Any]
    search: list[dict[str, Any]] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def gains(self) -> dict[str, Any]:
        """The tuned gains (a ``controller.gains`` mapping of numbers)."""
        return self.tuned["gains"]

    def to_dict(self) -> dict[str, Any]:
        return jsonable(
            {
                "scenario": self.scenario,
                "robot": self.robot,
                "joint_names": self.joint_names,
                "improved": self.improved,
                "rule": self.rule,
                "tuned": self.tuned,
                "margin": self.margin,
                "search": self.search,
                "timings": self.timings,
                "settings": self.settings,
                "notes": self.notes,
            }
        )

    def table_rows(self) -> list[list[str]]:
        """rule / tuned: knobs, rate, max|z|, fast decay, worst RMS, peaks, TV(u)/s."""
        rows = []
        for name, r in (("rule (gains: auto)", self.rule), ("tuned", self.tuned)):
            lin, sim = r["linear"], r.get("simulation") or {}
            rows.append(
                [
                    name,
                    Knobs(**_knob_args(r["knobs"])).label(),
                    f"{lin['rate']:.3g}",
                    _z(lin["max_abs_z"]),
                    f"{lin['fast_decay']:.3g}",
                    _g(sim.get("worst_rms")),
                    _g(sim.get("max_abs_u")),
                    _g(sim.get("max_abs_I")),
                    _g(sim.get("max_tv_per_s")),
                    str(sim.get("status", "not simulated")),
                ]
            )
        return rows

    TABLE_HEADER = (
        "gains",
        "knobs",
        "rate [1/s]",
        "max|z|",
        "fast decay [1/s]",
        "worst RMS q̃ last ¼ [rad]",
        "peak |u| [V]",
        "peak |I| [A]",
        "TV(u)/s [V/s]",
        "status",
    )

    def format(self) -> str:
        """A short human-readable report: the verdict, the table, per-joint RMS, notes."""
        lines = [f"{self.scenario}: rledctl tune ({self.robot}, {len(self.joint_names)} joints)"]
        sim_r, sim_t = self.rule.get("simulation"), self.tuned.get("simulation")
        if sim_r and sim_t:
            verdict = (
                f"tuned worst-joint last-quarter RMS {_g(sim_t['worst_rms'])} rad vs rule "
                f"{_g(sim_r['worst_rms'])} rad ({sim_r['duration']:g} s); peak |u| "
                f"{_g(sim_t['max_abs_u'])} vs {_g(sim_r['max_abs_u'])} V"
            )
            if not self.improved:
                verdict = "the rule was not beaten: tuned = rule; " + verdict
            lines.append(verdict)
        m = self.margin
        lines.append(
            f"certified at {self.tuned['linear']['points']} static points (models (a), (b)): "
            f"max|z| = {_z(self.tuned['linear']['max_abs_z'])} < 1, oscillatory modes "
            f"|z| ≤ {_z(self.tuned['linear']['max_abs_z_fast'])} ≤ 1 − {m['margin']:.3g} "
            f"(decay ≥ {m['min_decay']:.3g} 1/s); convergence rate "
            f"{self.tuned['linear']['rate']:.3g} 1/s (rule {self.rule['linear']['rate']:.3g})"
        )
        width = [
            max(len(h), *(len(r[i]) for r in self.table_rows()))
            for i, h in enumerate(self.TABLE_HEADER)
        ]
        for row in [list(self.TABLE_HEADER), *self.table_rows()]:
            lines.append("  " + "  ".join(c.ljust(w) for c, w in zip(row, width, strict=True)))
        if sim_r and sim_t:
            lines.append("  per joint, last-quarter RMS q̃ [rad]:")
            for j, name in enumerate(self.joint_names):
                lines.append(
                    f"    {name}: rule {_g(_at(sim_r['rms_last_quarter'], j))}, tuned "
                    f"{_g(_at(sim_t['rms_last_quarter'], j))}"
                )
        t = self.timings
        lines.append(
            f"search: {len(self.search)} candidates, {sum(1 for s in self.search if s.get('sim'))}"
            f" simulations; wall {t.get('total', 0):.1f} s (linear {t.get('linear', 0):.1f} s, "
            f"simulation {t.get('simulation', 0):.1f} s, compile {t.get('compile', 0):.1f} s)"
        )
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def _z(abs_z: float) -> str:
    """|z| near 1 as ``1 − 3.2e-08`` (seven decimals would print 1.0000000)."""
    d = 1.0 - float(abs_z)
    if abs(d) < 1e-3:
        return f"1 − {d:.2g}" if d >= 0 else f"1 + {-d:.2g}"
    return f"{abs_z:.5f}"


def _knob_args(d: dict[str, Any]) -> dict[str, Any]:
    return {
        "gamma": d["gamma"],
        "ratio": d["kappa_over_gamma"],
        "scale": d["Gamma_scale"],
        "sigma_scale": d["sigma_scale"],
        "joint": tuple(d["Gamma_joint_factors"]),
    }


def _at(values, j):
    return None if values is None else values[j]


def _g(x) -> str:
    if x is None:
        return "—"
    x = float(x)
    return "inf" if math.isinf(x) else f"{x:.3g}"
