"""``rledctl tune``: a systematic search for the hybrid gains beyond ``gains: auto``'s rule.

The rule (:func:`~rledctl.control.gain_design.design_gains`, docs/gain_design.md) places every
joint's loop by formulas with fixed constants: κ = γ (the theorem's boundary), γ = 20, the
fast pair at a fraction f of the sampled-data limit, σ from one adaptation rate. The tune
searches those constants — the *knobs* — keeping the rule's normalisation (every gain is
still the design's formula, only its constants move):

- γ (``gammas``): the filter pole and the fast pair's damping; Γ follows the normalisation;
- κ/γ (``ratios``): the slow root 2γκ/(γ²+κ) ≈ 2κ/γ, the convergence rate of q̃ (the
  theorem's γ ≥ κ is sufficient, not necessary; the linearisation certifies instead);
- Γ / Γ_rule (``scales``): the stiffness at the same normalisation (σ and η follow Γ by the
  design's own formulas, so the adaptation rate λ_a is kept);
- σ / σ_rule (``sigma_scales``): the adaptation rate;
- Γ_i per joint (``joint_steps``): the worst joint's Γ_i × ``joint_factor`` while it helps.

**Certificate** (:mod:`rledctl.studies.stability`, the linearised sampled loop of
``rledctl check`` at static points of q_d, models (a) perfect current and (b) motor
electrics with the relay's deadbeat gain, adaptation on): max|z| < 1 at every point, and
every oscillatory mode (Im z ≠ 0, or z < 0) has |z| ≤ 1 − margin, margin = 1 − e^{−λ_m Ts}
(``min_decay`` λ_m [1/s], relaxed to the rule's own fast decay when the rule has less).
The real modes near z = 1 are the slow root and the adaptation directions (slow by
design): they only need |z| < 1.

**Objective.** The convergence rate λ = −ln max|z| / Ts of the same loop with the
adaptation frozen (σ = η = 0): the slowest decay of q̃ for a given α̂, i.e. the slow root
or the fast pair, whichever is slower. The linear scan keeps, for each (γ, Γ scale), the
largest κ/γ the certificate allows (κ/γ ascending until it fails): the front of rate
against stiffness.

**Refinement** (``refine``): short compiled simulations (``refine_duration``) of the rule and
of the front (backing off to a smaller certified κ/γ on a line whose run breaks a bound
below), then σ scales and per-joint Γ steps on the best, then the scenario's own
duration for the rule and the best ``verify`` candidates. A candidate must run (status ok),
keep the peak |u| at or below the rule's (and the voltage limit), every joint's peak |I| at
most ``current_slack`` above its ``current_limit`` (its stall current U/R without one; the
rule's peak if higher) and every joint's
chattering TV(u)/s (Σ|Δu| per second) at or below ``chatter`` × the rule's. The best by
worst-joint last-quarter RMS q̃ wins; if none beats the rule at full duration, the rule is
kept and the report says so. One compiled library serves every candidate: the gains are
parameters p of the generated code (:func:`rledctl.sim.compiled.compile_loop` once, p
swapped per run).

:func:`tune` returns a :class:`TuneReport` (rule vs tuned, the certified margins, the
search log, timings); :func:`write_tuned_scenario` writes the scenario with the tuned gains
as numbers and the certificate and report as comments. With an ``uncertainty`` section the
rule is ``gains: auto`` designed for the declared set.

**Robust** (:func:`tune_robust`, ``rledctl tune --robust``, at the end of the module): the same
knobs, each candidate certified on the nominal plant and run in one ensemble on the declared
set's vertices and the rule's worst sampled plants (:mod:`rledctl.studies.robust`), greedy
moves on the worst case (or a quantile) under the voltage and current limits; the winner runs
on every sampled plant and is certified at every vertex (:class:`RobustTuneReport`,
:func:`write_robust_scenario`).

The module reads top to bottom: the records, a candidate's gains, certificate and run, the
search's stages and :func:`tune`, then the robust search.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from rledctl.errors import ConfigError
from rledctl.formats import format_value as fmt
from rledctl.formats import jsonable
from rledctl.interrupt import partial_runs

__all__ = [
    "Knobs",
    "RobustTuneReport",
    "RobustTuneSettings",
    "TuneReport",
    "TuneSettings",
    "tune",
    "tune_robust",
    "write_robust_scenario",
    "write_tuned_scenario",
]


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
                    fmt(sim.get("worst_rms")),
                    fmt(sim.get("max_abs_u")),
                    fmt(sim.get("max_abs_I")),
                    fmt(sim.get("max_tv_per_s")),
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
                f"tuned worst-joint last-quarter RMS {fmt(sim_t['worst_rms'])} rad vs rule "
                f"{fmt(sim_r['worst_rms'])} rad ({sim_r['duration']:g} s); peak |u| "
                f"{fmt(sim_t['max_abs_u'])} vs {fmt(sim_r['max_abs_u'])} V"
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
                    f"    {name}: rule {fmt(_at(sim_r['rms_last_quarter'], j))}, tuned "
                    f"{fmt(_at(sim_t['rms_last_quarter'], j))}"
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


#: Gains the tune sets; a scenario's own ``{auto: true, <these>}`` overrides are replaced.
_KNOB_GAINS = ("gamma", "gamma_sq", "kappa", "Gamma", "sigma", "eta")


class _Candidates:
    """Candidates evaluated (gains, certificate, runs); :class:`_Tuner` runs the stages."""

    def __init__(self, scenario, settings: TuneSettings, progress):
        self.t_start = time.perf_counter()
        self.S = settings
        self.say = progress or (lambda _m: None)
        self.timings = {"linear": 0.0, "simulation": 0.0, "compile": 0.0}
        self.notes: list[str] = []
        self.search: list[dict[str, Any]] = []
        ctrl = scenario.spec.controller
        if ctrl.name != "hybrid":
            raise ConfigError(
                f"{scenario.where()}: rledctl tune designs the gains of the 'hybrid' controller; "
                f"this scenario's controller is '{ctrl.name}'"
            )
        from rledctl.sim.scenario_file import is_auto

        given = ctrl.gains if isinstance(ctrl.gains, dict) else {}
        self.overrides = (
            {k: v for k, v in given.items() if k != "auto" and k not in _KNOB_GAINS}
            if is_auto(ctrl.gains)
            else {}
        )
        self.scenario0 = scenario
        base = scenario.build()  # the robot, actuators, regressor and trajectory (cached)
        self.regressor, self.robot, self.act = base.regressor, base.robot, base.actuators
        from rledctl.sim.uncertainty import declared_bounds

        # the rule is what gains: auto designs for this scenario: for its declared set if any
        self.declared = declared_bounds(
            scenario.spec.uncertainty,
            base.regressor,
            base.robot,
            base.actuators,
            base.trajectory,
            base.settings.duration,
            base_friction=base.plant.file_friction(),
        )
        self.traj, self.Ts, self.T = base.trajectory, base.settings.Ts, base.settings.duration
        self.n = base.robot.n
        self._bases: dict[tuple[float, float], dict] = {}
        rule_design = self._design(overrides=self.overrides)
        self.rule_gains = rule_design.gains
        self.rule_knobs = Knobs(
            gamma=math.sqrt(rule_design.gains["gamma_sq"]), joint=(1.0,) * self.n
        )
        # the rule as explicit numbers: every candidate shares its structure (saturation, sgn)
        self.scenario = scenario.with_updates(
            controller={"name": "hybrid", "gains": self.rule_gains, "plugin": ctrl.plugin}
        )
        self.setup = self.scenario.build()
        self.alpha_true = np.asarray(
            self.regressor.alpha_ak(
                self.setup.plant.model, self.setup.actuators, self.setup.plant.friction_model
            ),
            float,
        )
        self.runner = None
        self._sims: dict[tuple, dict[str, Any]] = {}
        self._lins: dict[tuple, dict[str, Any]] = {}

    # ------------------------------------------------------------------ gains

    def _design(self, gamma: float | None = None, overrides: dict | None = None):
        from rledctl.control.gain_design import design_gains

        kw = {} if gamma is None else {"gamma": gamma}
        return design_gains(
            self.regressor,
            self.robot,
            self.act,
            self.traj,
            self.Ts,
            duration=self.T,
            overrides={**self.overrides, **(overrides or {})},
            declared=self.declared,
            **kw,
        )

    def gains(self, k: Knobs) -> dict[str, Any]:
        """The design's gains with the knobs' constants."""
        if k == self.rule_knobs:
            return dict(self.rule_gains)
        key = (k.gamma, k.ratio)
        if key not in self._bases:
            self._bases[key] = self._design(k.gamma, {"kappa": k.ratio * k.gamma}).gains
        base = self._bases[key]
        gamma = math.sqrt(base["gamma_sq"])
        joint = np.asarray(k.joint if k.joint else (1.0,) * self.n, float)
        Gamma = k.scale * joint * np.asarray(base["Gamma"], float)
        d = self._design(k.gamma, {"kappa": k.ratio * gamma, "Gamma": Gamma.tolist()})
        g = dict(d.gains)
        g["sigma"] = float(g["sigma"]) * k.sigma_scale
        return g

    def law(self, gains: dict[str, Any]):
        from rledctl.control.registry import build_law

        return build_law("hybrid", gains, self.setup.law_context(self.Ts))

    # ------------------------------------------------------------------ linear

    def linear(self, gains: dict[str, Any], points: int) -> dict[str, Any]:
        """The certificate's numbers for ``gains`` at ``points`` static points (memoised)."""
        key = (_gains_key(gains), int(points))
        if key not in self._lins:
            self._lins[key] = self._linear(gains, points)
        return self._lins[key]

    def _linear(self, gains: dict[str, Any], points: int) -> dict[str, Any]:
        from rledctl.studies.stability import sampled_data_eigenvalues

        t0 = time.perf_counter()
        models = ("perfect_current", "electrics")
        t_pts = np.linspace(0.0, self.T, max(1, int(points)))
        rho = self._rho(gains, t_pts)
        full = sampled_data_eigenvalues(
            self.setup, self.law(gains), self.alpha_true, t_pts, rho, models
        )
        frozen_gains = {**gains, "sigma": 0.0, "eta": [0.0, 0.0, 0.0]}
        # the frozen loop's rate from model (b) alone: its slow root is (a)'s, its fast pair
        # the electrics' (the one that binds)
        frozen = sampled_data_eigenvalues(
            self.setup, self.law(frozen_gains), self.alpha_true, t_pts, rho, ("electrics",)
        )
        z = np.concatenate([r["z"] for m in models for r in full[m]] or [np.zeros(0)])
        zf = np.concatenate([r["z"] for r in frozen["electrics"]] or [np.zeros(0)])
        fast = z[(np.abs(z.imag) > 1e-12) | (z.real < 0.0)]
        az, afast = np.abs(z), np.abs(fast)
        max_z = float(az.max()) if az.size else 0.0
        max_fast = float(afast.max()) if afast.size else 0.0
        max_frozen = float(np.abs(zf).max()) if zf.size else 0.0
        self.timings["linear"] += time.perf_counter() - t0
        return {
            "points": int(t_pts.size),
            "max_abs_z": max_z,
            "max_abs_z_fast": max_fast,
            "fast_decay": _decay(max_fast, self.Ts),
            "slowest_decay": _decay(max_z, self.Ts),
            "rate": _decay(max_frozen, self.Ts),
        }

    def _rho(self, gains: dict[str, Any], t_pts: np.ndarray) -> np.ndarray:
        from rledctl.studies.stability import relay_amplitude

        d = gains.get("delta_hat0", (0.0, 0.0, 0.0))
        return relay_amplitude(self.setup, d, t_pts)[0]

    def feasible(self, lin: dict[str, Any]) -> tuple[bool, str]:
        if not lin["max_abs_z"] < 1.0:
            return False, f"unstable: max|z| = {_z(lin['max_abs_z'])}"
        if lin["fast_decay"] < self.min_decay:
            return False, (
                f"margin: an oscillatory mode decays at {lin['fast_decay']:.3g} < "
                f"{self.min_decay:.3g} 1/s"
            )
        return True, ""

    # ------------------------------------------------------------------ simulation

    def simulate(self, gains: dict[str, Any], duration: float) -> dict[str, Any]:
        """A compiled run of ``gains`` for ``duration`` s (one library, p swapped; memoised)."""
        key = (_gains_key(gains), float(duration))
        if key not in self._sims:
            self._sims[key] = self._simulate(gains, duration)
        return self._sims[key]

    def _simulate(self, gains: dict[str, Any], duration: float) -> dict[str, Any]:
        from rledctl.sim.compiled import compile_loop
        from rledctl.sim.run import simulate

        if self.runner is None:
            t0 = time.perf_counter()
            self.say("compiling the closed loop (once; cached)")
            self.runner = compile_loop(self.setup)
            self.timings["compile"] += time.perf_counter() - t0
            if not self.runner.compiled:
                self.notes.append("no C compiler: CasADi's VM ran the simulations (slow)")
        t0 = time.perf_counter()
        law = self.law(gains)
        loop = self.runner.loop
        p = np.array(loop.p_value, dtype=float)
        slices = loop.params.slices
        params = law.parameters()
        expected = {k[4:] for k in slices if k.startswith("law.")}
        if set(params) != expected:
            raise RuntimeError(f"tune: law parameters {sorted(params)} ≠ loop's {sorted(expected)}")
        for key, value in params.items():
            sl = slices["law." + key]
            v = np.asarray(value, float).ravel()
            if v.size != sl.stop - sl.start:
                raise RuntimeError(f"tune: law parameter {key} changed size")
            p[sl] = v
        runner = replace(self.runner, loop=replace(loop, p_value=p))
        settings = replace(self.setup.settings, duration=float(duration), progress=False)
        setup = self.setup.with_changes(controller=law, settings=settings)
        result = simulate(setup, compiled=runner, progress=False)
        self.timings["simulation"] += time.perf_counter() - t0
        return _sim_summary(result, float(duration))

    def sim_ok(self, sim: dict[str, Any], ref: dict[str, Any] | None) -> tuple[bool, str]:
        """Status ok, peak |u| ≤ the rule's and the limit, |I| ≤ the current rating (or U/R
        without one), TV(u)/s ≤ chatter × rule's."""
        if sim["status"] != "ok":
            return False, f"status {sim['status']}"
        u_lim = np.asarray(self.act.voltage_limit, float)
        u_cap = float(np.min(u_lim)) if np.all(np.isfinite(u_lim)) else math.inf
        if ref is not None and ref["status"] == "ok":
            u_cap = min(u_cap, ref["max_abs_u"]) if math.isfinite(u_cap) else ref["max_abs_u"]
        if sim["max_abs_u"] > u_cap * (1 + 1e-9):
            return False, f"peak |u| {sim['max_abs_u']:.4g} V > {u_cap:.4g} V"
        I_cap = np.where(np.isfinite(u_lim), u_lim / np.asarray(self.act.R, float), np.inf)
        rating = np.asarray(self.act.current_limit, float)
        I_cap = np.where(np.isfinite(rating), rating, I_cap)
        if ref is not None and ref["status"] == "ok":
            I_cap = np.maximum(I_cap, np.asarray(ref["max_abs_I_joint"], float))
        I_cap = I_cap * (1.0 + self.S.current_slack)
        over = np.flatnonzero(np.asarray(sim["max_abs_I_joint"], float) > I_cap * (1 + 1e-9))
        if over.size:
            j = int(over[0])
            return (
                False,
                f"peak |I| {sim['max_abs_I_joint'][j]:.4g} A > {I_cap[j]:.4g} A (joint {j})",
            )
        if ref is not None and ref["status"] == "ok":
            tv_cap = self.S.chatter * np.asarray(ref["tv_per_s"], float)
            over = np.flatnonzero(np.asarray(sim["tv_per_s"], float) > tv_cap * (1 + 1e-9))
            if over.size:
                j = int(over[0])
                return False, (
                    f"chattering TV(u)/s {sim['tv_per_s'][j]:.3g} > {self.S.chatter:g} × the "
                    f"rule's (joint {j})"
                )
        return True, ""


def _gains_key(gains: dict[str, Any]) -> str:
    return repr(sorted((k, repr(v)) for k, v in gains.items()))


def _sim_summary(result, duration: float) -> dict[str, Any]:
    m = result.metrics
    status = m["status"]
    rms = m["rms_q_tilde_last_quarter"]
    t_end = max(float(m["t_end"]), 1e-12)
    ok = status == "ok" and rms is not None and all(x is not None for x in rms)
    div = result.info.get("divergence") or {}
    return {
        "status": status,
        "cause": div.get("cause") if div else None,
        "duration": duration,
        "worst_rms": float(max(rms)) if ok else math.inf,
        "rms_last_quarter": rms,
        "rms_first_second": m["rms_q_tilde_first_second"],
        "max_abs_u": m["max_abs_u_overall"] if m["max_abs_u_overall"] is not None else math.inf,
        "max_abs_I": m["max_abs_I_overall"] if m["max_abs_I_overall"] is not None else math.inf,
        "max_abs_I_joint": [math.inf if x is None else x for x in m["max_abs_I"]],
        "tv_per_s": [math.inf if x is None else x / t_end for x in m["total_variation_u"]],
        "max_tv_per_s": max(
            (math.inf if x is None else x / t_end for x in m["total_variation_u"]), default=0.0
        ),
        "wall_time_s": m["wall_time_s"],
    }


def _decay(abs_z: float, Ts: float) -> float:
    return math.inf if abs_z <= 0.0 else -math.log(abs_z) / Ts


class _Tuner(_Candidates):
    """The search of :func:`rledctl.studies.tune.tune`: :meth:`run` the stages, :meth:`finish`."""

    # ------------------------------------------------------------------ the stages

    def elapsed(self) -> float:
        return time.perf_counter() - self.t_start

    def over_budget(self) -> bool:
        return self.elapsed() > self.S.time_budget

    def record(
        self, k: Knobs, stage: str, lin=None, ok=None, why="", sim=None, sim_ok=None, sim_why=""
    ) -> dict[str, Any]:
        row = {"stage": stage, "knobs": k.to_dict(), "label": k.label()}
        if lin is not None:
            row.update(linear=lin, certified=ok, reason=why)
        if sim is not None:
            row.update(sim=sim, sim_ok=sim_ok, sim_reason=sim_why)
        self.search.append(row)
        return row

    def run(self) -> TuneReport:
        S = self.S
        rule = self.rule_knobs
        self.say("linearising the rule")
        rule_lin = self.linear(self.rule_gains, S.scan_points)
        self.rule_lin = self.linear(self.rule_gains, S.points)
        self.min_decay = S.min_decay
        rule_fast = min(rule_lin["fast_decay"], self.rule_lin["fast_decay"])
        if rule_lin["max_abs_z"] < 1.0 and rule_fast < S.min_decay:
            self.min_decay = max(rule_fast * (1 - 1e-6), 0.1 * S.min_decay)
            self.notes.append(
                f"margin relaxed to the rule's own: its oscillatory modes decay at "
                f"{rule_fast:.3g} < min_decay = {S.min_decay:g} 1/s"
            )
        elif rule_lin["max_abs_z"] >= 1.0:
            self.notes.append(
                f"the rule's linearised loop is unstable (max|z| = {_z(rule_lin['max_abs_z'])})"
            )
        self.record(rule, "rule", rule_lin, *self.feasible(rule_lin))

        # ---- linear scan: for each (γ, Γ scale) the largest certified κ/γ. The boundary is
        # tracked: Γ scales ascending, κ/γ descending from the previous scale's boundary (a
        # stiffer loop does not allow a larger κ/γ), so each scale costs one or two points
        self.say("linear scan: γ × Γ scale × κ/γ")
        front: list[tuple[Knobs, dict]] = []
        ratios = sorted(S.ratios)
        seen_gamma = set()
        for gamma in S.gammas:
            g_eff = math.sqrt(self.gains(Knobs(gamma, joint=rule.joint))["gamma_sq"])
            if g_eff in seen_gamma:
                continue
            seen_gamma.add(g_eff)
            top = len(ratios) - 1
            for scale in sorted(S.scales):
                best = None
                for i in range(top, -1, -1):
                    if self.over_budget():
                        break
                    k = Knobs(gamma, ratios[i], scale, 1.0, rule.joint)
                    lin = self.linear(self.gains(k), S.scan_points)
                    ok, why = self.feasible(lin)
                    self.record(k, "scan", lin, ok, why)
                    if ok:
                        best, top = (k, lin), i
                        break
                if best is None:
                    break  # a larger Γ scale fails too at this γ
                front.append(best)
        front.sort(key=lambda kl: (-kl[1]["rate"], -kl[0].scale))
        if not front:
            self.notes.append("no candidate met the certificate: the rule is kept")

        if not S.refine or not front:
            return self.finish(rule, [k for k, _ in front], simulate=S.refine)

        # ---- refinement by short simulations
        dur = min(S.refine_duration, self.T)
        self.say(f"simulating the rule and {min(len(front), S.finalists)} candidates ({dur:g} s)")
        ref = self.simulate(self.rule_gains, dur)
        self.record(rule, "refine", sim=ref, sim_ok=ref["status"] == "ok")
        if ref["status"] != "ok":
            self.notes.append(f"the rule's {dur:g} s run did not finish: {ref['cause']}")
        scored: list[tuple[float, Knobs]] = []
        if ref["status"] == "ok":
            scored.append((ref["worst_rms"], rule))
        for k, lin0 in front[: S.finalists]:
            # the line's largest certified κ/γ first; if its run breaks a simulated bound
            # (chattering, current), back off along the line to a smaller certified κ/γ
            below = [r for r in ratios if r < k.ratio][::-1][: int(S.backoff)]
            for r in [k.ratio, *below]:
                if self.over_budget():
                    break
                kk = replace(k, ratio=r)
                lin = lin0 if r == k.ratio else self.linear(self.gains(kk), S.scan_points)
                if r != k.ratio and not self.feasible(lin)[0]:
                    self.record(kk, "refine", lin, *self.feasible(lin))
                    continue
                sim = self.simulate(self.gains(kk), dur)
                ok, why = self.sim_ok(sim, ref)
                self.record(kk, "refine", lin, True, "", sim, ok, why)
                if ok:
                    scored.append((sim["worst_rms"], kk))
                    break
            if self.over_budget():
                self.notes.append("time budget reached: finalists left out")
                break
        scored.sort(key=lambda sk: sk[0])
        if not scored:
            self.notes.append("no candidate passed the simulated bounds: the rule is kept")
            return self.finish(rule, rule, simulate=True)
        best_rms, best = scored[0]

        # σ scales on the best
        for ss in S.sigma_scales:
            if ss == 1.0 or self.over_budget():
                continue
            k = replace(best, sigma_scale=best.sigma_scale * ss)
            lin = self.linear(self.gains(k), S.scan_points)
            ok, why = self.feasible(lin)
            if not ok:
                self.record(k, "sigma", lin, ok, why)
                continue
            sim = self.simulate(self.gains(k), dur)
            sok, swhy = self.sim_ok(sim, ref)
            self.record(k, "sigma", lin, ok, why, sim, sok, swhy)
            if sok:
                scored.append((sim["worst_rms"], k))
                if sim["worst_rms"] < best_rms:
                    best_rms, best = sim["worst_rms"], k

        # per-joint Γ steps on the worst joint
        last = {row["label"]: row for row in self.search if row.get("sim")}
        for _ in range(int(S.joint_steps)):
            if self.over_budget():
                break
            rms = np.asarray(last[best.label()]["sim"]["rms_last_quarter"], float)
            j = int(np.nanargmax(rms))
            improved = False
            for factor in (S.joint_factor, 1.0 / S.joint_factor):
                joint = list(best.joint)
                joint[j] *= factor
                k = replace(best, joint=tuple(joint))
                lin = self.linear(self.gains(k), S.scan_points)
                ok, why = self.feasible(lin)
                if not ok:
                    self.record(k, "joint", lin, ok, why)
                    continue
                sim = self.simulate(self.gains(k), dur)
                sok, swhy = self.sim_ok(sim, ref)
                row = self.record(k, "joint", lin, ok, why, sim, sok, swhy)
                last[k.label()] = row
                if sok:
                    scored.append((sim["worst_rms"], k))
                    if sim["worst_rms"] < best_rms:
                        best_rms, best, improved = sim["worst_rms"], k, True
                        break
            if not improved:
                break
        scored.sort(key=lambda sk: sk[0])
        ranked: list[Knobs] = []
        for _, k in scored:
            if k not in ranked:
                ranked.append(k)
        return self.finish(rule, ranked, simulate=True)

    def finish(self, rule: Knobs, ranked, simulate: bool) -> TuneReport:
        """Certify the best at ``points``, verify at full duration against the rule, report."""
        S = self.S
        ranked = [ranked] if isinstance(ranked, Knobs) else list(ranked)
        self.say(f"certifying at {S.points} points" + (" and verifying" if simulate else ""))
        rule_lin = self.rule_lin
        rule_sim = self.simulate(self.rule_gains, self.T) if simulate else None
        chosen, chosen_lin, chosen_sim = rule, rule_lin, rule_sim
        tried = 0
        for k in ranked:
            if k == rule:
                continue
            if tried >= S.verify:
                break
            lin = self.linear(self.gains(k), S.points)
            ok, why = self.feasible(lin)
            if not ok:
                self.record(k, "certify", lin, ok, why)
                self.notes.append(f"{k.label()} failed the {S.points}-point certificate: {why}")
                continue
            tried += 1
            if not simulate:
                chosen, chosen_lin = k, lin
                self.record(k, "certify", lin, ok, why)
                break
            sim = self.simulate(self.gains(k), self.T)
            sok, swhy = self.sim_ok(sim, rule_sim)
            self.record(k, "verify", lin, ok, why, sim, sok, swhy)
            if sok and (chosen_sim["status"] != "ok" or sim["worst_rms"] < chosen_sim["worst_rms"]):
                chosen, chosen_lin, chosen_sim = k, lin, sim
        improved = chosen != rule
        if simulate and not improved and tried:
            self.notes.append(
                f"the best short-run candidates did not beat the rule over {self.T:g} s"
            )
        self.timings["total"] = self.elapsed()
        return TuneReport(
            scenario=self.scenario0.name,
            robot=self.robot.name,
            joint_names=list(self.robot.joint_names),
            rule={
                "knobs": rule.to_dict(),
                "gains": self.rule_gains,
                "linear": rule_lin,
                "simulation": rule_sim,
            },
            tuned={
                "knobs": chosen.to_dict(),
                "gains": self.gains(chosen),
                "linear": chosen_lin,
                "simulation": chosen_sim,
            },
            improved=improved,
            margin={
                "min_decay": self.min_decay,
                "margin": 1.0 - math.exp(-self.min_decay * self.Ts),
                "Ts": self.Ts,
                "points": S.points,
            },
            search=self.search,
            timings=dict(self.timings),
            settings={k: getattr(S, k) for k in S.__dataclass_fields__},
            notes=self.notes,
        )


@partial_runs(False)  # an interrupt ends the search (not a candidate's failed run)
def tune(scenario, settings: TuneSettings | None = None, progress=None) -> TuneReport:
    """Search the gains of a hybrid scenario beyond ``gains: auto`` (module docstring).

    Args:
        scenario: a :class:`~rledctl.sim.scenario.Scenario` or a path to its YAML; its
            controller must be ``hybrid``. Its gains (auto or explicit) are not used: the
            search starts from the rule with the scenario's non-knob ``{auto: true, ...}``
            overrides.
        settings: :class:`TuneSettings` (default: the defaults).
        progress: called with a short message at each stage (e.g. print to stderr).

    Returns:
        The :class:`TuneReport`.

    Raises:
        ConfigError: not a hybrid scenario, or bad settings.
    """
    from rledctl.sim.scenario import Scenario, load_scenario

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    return _Tuner(scenario, settings or TuneSettings(), progress).run()


def write_tuned_scenario(scenario, report: TuneReport, path: str | Path) -> Path:
    """Write ``scenario`` with the tuned gains as numbers; certificate and report as comments."""
    from rledctl import __version__
    from rledctl.sim.scenario_file import write_scenario

    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    rule = report.rule
    header = "\n".join(
        [
            f"{report.scenario}: gains tuned by `rledctl tune` (rledctl {__version__}; "
            "src/rledctl/studies/tune.py).",
            f"tuned knobs: {Knobs(**_knob_args(report.tuned['knobs'])).label()}"
            + ("" if report.improved else " (the rule: the search did not beat it)"),
            "certified, linearised sampled-data loop (rledctl check's), adaptation on, models",
            f"(a) perfect current and (b) motor electrics at {report.tuned['linear']['points']} "
            "static points of q_d:",
            f"  max|z| = {_z(report.tuned['linear']['max_abs_z'])} < 1; oscillatory modes "
            f"|z| ≤ {_z(report.tuned['linear']['max_abs_z_fast'])} ≤ 1 − margin, margin = "
            f"{report.margin['margin']:.3g} (decay ≥ {report.margin['min_decay']:.3g} 1/s at "
            f"Ts = {report.margin['Ts']:g} s)",
            f"  convergence rate (adaptation frozen) {report.tuned['linear']['rate']:.3g} 1/s; "
            f"rule {rule['linear']['rate']:.3g} 1/s",
        ]
        + _sim_comment(report)
        + ["", "the rule's gains (gains: auto) for reference:"]
        + [f"  {k}: {_short(v)}" for k, v in rule["gains"].items()]
        + [""]
    )
    return write_scenario(scenario, path, gains=report.gains, header=header, resolve_auto=False)


def _sim_comment(report: TuneReport) -> list[str]:
    r, t = report.rule.get("simulation"), report.tuned.get("simulation")
    if not (r and t):
        return ["not simulated (--no-sim)"]
    return [
        f"simulated (compiled backend, {t['duration']:g} s), rule → tuned:",
        f"  worst-joint last-quarter RMS q̃ {fmt(r['worst_rms'])} → {fmt(t['worst_rms'])} rad; "
        f"peak |u| {fmt(r['max_abs_u'])} → {fmt(t['max_abs_u'])} V; peak |I| "
        f"{fmt(r['max_abs_I'])} → {fmt(t['max_abs_I'])} A; max TV(u)/s "
        f"{fmt(r['max_tv_per_s'])} → {fmt(t['max_tv_per_s'])} V/s",
    ]


def _short(v) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(f"{float(x):.4g}" for x in v) + "]"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


# ---------------------------------------------------------------------------------------------
# tune --robust: the search over a declared set of plants (ensembles of sampled plants)


@dataclass(frozen=True)
class RobustTuneSettings:
    """What ``rledctl tune --robust`` tries and demands (:func:`tune_robust`).

    Attributes:
        samples: plants sampled from the declared set (Latin hypercube, the section's seed),
            run with its vertices.
        hard: screening set: the vertices and this many of the rule's worst sampled plants.
        quantile: None: maximise the worst case; a level q: minimise the q-quantile of the
            last-quarter RMS q̃ (the worst case still reported).
        duration: each run's length [s] (at most the scenario's).
        moves: knob moves tried from the current best, in order (greedy, coordinate-wise):
            ``(knob, factor)`` with knob ``ratio`` (κ/γ), ``sigma`` (σ scale) or ``scale``
            (Γ scale).
        points: static points of the certificates (nominal plant while screening, every
            vertex for the winner).
        current_slack: peak |I| per joint at most max(U/R, the rule's) × (1 + this).
        time_budget: wall seconds after which no move is tried (the final full run and the
            vertex certificate always run).
    """

    samples: int = 32
    hard: int = 4
    quantile: float | None = None
    duration: float = 5.0
    moves: tuple[tuple[str, float], ...] = (
        ("ratio", 2.0),
        ("sigma", 2.0),
        ("ratio", 1.5),
        ("sigma", 1.5),
        ("scale", 1.25),
        ("scale", 0.8),
    )
    points: int = 3
    current_slack: float = 0.1
    time_budget: float = 120.0

    def __post_init__(self) -> None:
        if int(self.samples) < 1 or int(self.hard) < 0 or int(self.points) < 1:
            raise ConfigError("tune --robust: samples, points ≥ 1 and hard ≥ 0")
        if self.quantile is not None and not 0.0 < float(self.quantile) <= 1.0:
            raise ConfigError(f"tune --robust: quantile must be in (0, 1], got {self.quantile}")
        for name in ("duration", "time_budget"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"tune --robust: {name} must be a positive number, got {v!r}")
        for knob, factor in self.moves:
            if knob not in ("ratio", "sigma", "scale") or not factor > 0:
                raise ConfigError(f"tune --robust: unknown move ({knob!r}, {factor!r})")


@dataclass
class RobustTuneReport:
    """The result of :func:`tune_robust`: the rule (``gains: auto`` for the declared set) and
    the tuned gains on the same plants, each a :class:`~rledctl.studies.robust.RobustSummary`
    as dict (``summary``) with its knobs, gains and certificate (``vertices``: max|z| of
    models (a) and (b) at each vertex); ``improved``; the search log; timings; notes."""

    scenario: str
    robot: str
    rule: dict[str, Any]
    tuned: dict[str, Any]
    improved: bool
    objective: str
    search: list[dict[str, Any]] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def gains(self) -> dict[str, Any]:
        return self.tuned["gains"]

    def to_dict(self) -> dict[str, Any]:
        return jsonable({k: getattr(self, k) for k in self.__dataclass_fields__})

    def format(self) -> str:
        """The verdict, rule vs tuned over the plants, the vertex certificate, notes."""
        r = self.rule["summary"]
        lines = [
            f"{self.scenario}: rledctl tune --robust ({self.robot}, {r['runs']} plants: "
            f"{r['runs'] - r['vertices']} sampled + {r['vertices']} vertices; objective "
            f"{self.objective})"
        ]
        for name, x in (("rule (gains: auto for the set)", self.rule), ("tuned", self.tuned)):
            s = x["summary"]
            lines.append(
                f"  {name}: {Knobs(**_knob_args(x['knobs'])).label()}: {s['converged']}/"
                f"{s['runs']} converged ({100 * s['converged_share']:.1f} %), {s['bounded']} "
                f"bounded; last-quarter RMS q̃ worst {fmt(s['worst_rms'])}, median "
                f"{fmt(s['median_rms'])} rad; peak |u| {fmt(s['max_abs_u'])} V (limit "
                f"{fmt(s['u_limit'])} V)"
            )
        cert = self.tuned.get("vertices") or []
        if cert:
            worst = max(c["max_abs_z"] for c in cert)
            lines.append(
                f"  certified at the {len(cert)} vertices ({cert[0]['points']} static points, "
                f"models (a), (b)): max|z| = {_z(worst)} "
                + ("< 1" if worst < 1.0 else "≥ 1: NOT certified")
            )
        if not self.improved:
            lines.append("  the rule was not beaten: tuned = rule")
        tm = self.timings
        lines.append(
            f"search: {len(self.search)} candidates; wall {tm.get('total', 0):.1f} s "
            f"(ensembles {tm.get('simulation', 0):.1f} s, linear {tm.get('linear', 0):.1f} s)"
        )
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def tune_robust(
    scenario, settings: RobustTuneSettings | None = None, progress=None
) -> RobustTuneReport:
    """Search the hybrid gains for the worst case (or a quantile) over the declared set.

    The scenario's ``uncertainty`` section (:mod:`rledctl.sim.uncertainty`) is the set; the
    rule is ``gains: auto`` designed for it. Every candidate is the rule's formulas with other
    constants (:class:`Knobs`), certified on the nominal plant (the linearised loop of
    ``rledctl check``, models (a) and (b): max|z| < 1 and the oscillatory modes decaying at
    ≥ min(2 1/s, the rule's own rate), as ``rledctl tune``), then run in one ensemble on the
    screening plants (the vertices and the rule's worst samples): bounded, peak |u| within
    the voltage limit, peak |I| within max(U/R, the rule's) × (1 + slack). Moves are greedy
    (:attr:`RobustTuneSettings.moves`, repeated while one improves the objective). The best is
    run on every plant and certified at every vertex; it replaces the rule only if its
    objective over all plants is better.

    Raises:
        ConfigError: not a hybrid scenario, no ``uncertainty`` section, bad settings.
    """
    from rledctl.sim.scenario import Scenario, load_scenario

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    return _RobustTuner(scenario, settings or RobustTuneSettings(), progress).run()


class _RobustTuner(_Tuner):
    """:func:`tune_robust`'s search: the rule's design for the declared set, ensembles."""

    def __init__(self, scenario, settings: RobustTuneSettings, progress):
        from rledctl.studies.robust import plant_set

        self.R = settings
        duration = min(float(settings.duration), float(scenario.spec.simulation.duration))
        scenario = scenario.with_updates(simulation={"duration": duration})
        self.unc, self.plants = plant_set(scenario, count=settings.samples)
        super().__init__(scenario, TuneSettings(points=settings.points), progress)
        self.timings["ensembles"] = 0.0

    def objective(self, summary) -> float:
        q = self.R.quantile
        return summary.worst_rms if q is None else summary.quantile_rms

    def evaluate(self, gains: dict[str, Any], plants, label: str):
        from rledctl.studies.robust import evaluate_gains

        t0 = time.perf_counter()
        s = evaluate_gains(
            self.scenario,
            gains,
            plants,
            self.unc,
            label=label,
            quantile=self.R.quantile or 0.9,
        )
        self.timings["simulation"] += time.perf_counter() - t0
        return s

    def limits_ok(self, summary, ref) -> tuple[bool, str]:
        if summary.bounded < summary.runs:
            return False, f"{summary.runs - summary.bounded} run(s) not bounded"
        if not summary.within_voltage:
            return False, f"peak |u| {summary.max_abs_u:.4g} V beyond the voltage limit"
        u_lim = np.asarray(self.act.voltage_limit, float)
        stall = np.where(np.isfinite(u_lim), u_lim / np.asarray(self.act.R, float), np.inf)
        peak = {r["plant"]: np.asarray(r["max_abs_I_joint"], float) for r in summary.rows}
        for r in ref.rows:
            cap = np.maximum(stall, np.asarray(r["max_abs_I_joint"], float)) * (
                1.0 + self.R.current_slack
            )
            got = peak.get(r["plant"])
            if got is not None and np.any(got > cap * (1 + 1e-9)):
                j = int(np.argmax(got - cap))
                return False, f"peak |I| {got[j]:.4g} A > {cap[j]:.4g} A (joint {j}, {r['plant']})"
        return True, ""

    def certify_vertices(self, gains: dict[str, Any]) -> list[dict[str, Any]]:
        """max|z| of models (a) and (b) at ``points`` static points, at every vertex."""
        from rledctl.studies.stability import relay_amplitude, sampled_data_eigenvalues

        t0 = time.perf_counter()
        out = []
        verts = [p for p in self.plants if p.label.startswith("vertex")]
        t_pts = np.linspace(0.0, self.T, self.R.points)
        for v, sc in zip(verts, self.unc.scenarios(self.scenario, verts), strict=True):
            setup = sc.build()
            law = self.law(gains)
            alpha = np.asarray(
                setup.regressor.alpha_ak(
                    setup.plant.model, setup.actuators, setup.plant.friction_model
                )
            )
            rho = relay_amplitude(setup, gains.get("delta_hat0", (0.0, 0.0, 0.0)), t_pts)[0]
            res = sampled_data_eigenvalues(
                setup, law, alpha, t_pts, rho, ("perfect_current", "electrics")
            )
            z = max(r["max_abs_z"] for m in res.values() for r in m)
            out.append({"vertex": v.label, "max_abs_z": z, "points": int(t_pts.size)})
        self.timings["linear"] += time.perf_counter() - t0
        return out

    def run(self) -> RobustTuneReport:
        S = self.R
        rule = self.rule_knobs
        self.say(f"running the rule on {len(self.plants)} plants ({self.T:g} s each)")
        rule_all = self.evaluate(self.rule_gains, self.plants, "rule")
        worst_samples = sorted(
            (r for r in rule_all.rows if not r["plant"].startswith("vertex")),
            key=lambda r: -r.get("rms", math.inf),
        )[: int(S.hard)]
        names = {r["plant"] for r in worst_samples}
        hard = [p for p in self.plants if p.label.startswith("vertex") or p.label in names]
        rule_hard = self.evaluate(self.rule_gains, hard, "rule (screening)")
        rule_lin = self.linear(self.rule_gains, 2)
        self.min_decay = min(TuneSettings().min_decay, rule_lin["fast_decay"] * (1 - 1e-6))
        best, best_obj, best_gains = rule, self.objective(rule_hard), self.rule_gains
        self.search.append({"knobs": rule.to_dict(), "stage": "rule", "objective": best_obj})
        tried: set[Knobs] = {rule}
        improved = True
        while improved and self.elapsed() < S.time_budget:
            improved = False
            for knob, factor in S.moves:
                if self.elapsed() > S.time_budget:
                    self.notes.append("time budget reached: moves left out")
                    break
                k = _moved(best, knob, factor)
                if k in tried:
                    continue
                tried.add(k)
                gains = self.gains(k)
                lin = self.linear(gains, 2)
                row = {"knobs": k.to_dict(), "label": k.label(), "linear": lin}
                self.search.append(row)
                cert_ok, cert_why = self.feasible(lin)
                if not cert_ok:
                    row.update(stage="certificate", reason=cert_why)
                    continue
                self.say(f"screening {k.label()} on {len(hard)} plants")
                s = self.evaluate(gains, hard, k.label())
                ok, why = self.limits_ok(s, rule_hard)
                obj = self.objective(s)
                row.update(stage="screen", objective=obj, ok=ok, reason=why, summary=s.line())
                if ok and obj < best_obj * (1 - 1e-3):
                    best, best_obj, best_gains, improved = k, obj, gains, True
                    break
        tuned_all, cert = rule_all, []
        chosen, chosen_gains = rule, self.rule_gains
        if best != rule:
            self.say(f"running {best.label()} on {len(self.plants)} plants")
            cand = self.evaluate(best_gains, self.plants, "tuned")
            ok, why = self.limits_ok(cand, rule_all)
            if ok and self.objective(cand) < self.objective(rule_all):
                tuned_all, chosen, chosen_gains = cand, best, best_gains
            else:
                self.notes.append(
                    f"{best.label()} did not beat the rule over all plants "
                    f"({why or fmt(self.objective(cand))})"
                )
        self.say(f"certifying at the vertices ({self.R.points} points each)")
        cert = self.certify_vertices(chosen_gains)
        if any(c["max_abs_z"] >= 1.0 for c in cert) and chosen != rule:
            self.notes.append("the tuned gains fail the vertex certificate: the rule is kept")
            tuned_all, chosen, chosen_gains = rule_all, rule, self.rule_gains
            cert = self.certify_vertices(chosen_gains)
        self.timings["total"] = self.elapsed()
        objective = "worst case" if S.quantile is None else f"q{100 * S.quantile:g}"
        return RobustTuneReport(
            scenario=self.scenario0.name,
            robot=self.robot.name,
            rule={
                "knobs": rule.to_dict(),
                "gains": self.rule_gains,
                "summary": rule_all.to_dict(),
            },
            tuned={
                "knobs": chosen.to_dict(),
                "gains": chosen_gains,
                "summary": tuned_all.to_dict(),
                "vertices": cert,
            },
            improved=chosen != rule,
            objective=objective,
            search=self.search,
            timings=dict(self.timings),
            notes=self.notes,
        )


def _moved(k: Knobs, knob: str, factor: float) -> Knobs:
    if knob == "ratio":
        return replace(k, ratio=k.ratio * factor)
    if knob == "sigma":
        return replace(k, sigma_scale=k.sigma_scale * factor)
    return replace(k, scale=k.scale * factor)


def write_robust_scenario(scenario, report: RobustTuneReport, path: str | Path) -> Path:
    """Write ``scenario`` with the robust-tuned gains as numbers, the report as a comment."""
    from rledctl import __version__
    from rledctl.sim.scenario_file import write_scenario

    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    header = "\n".join(
        [
            f"{report.scenario}: gains tuned by `rledctl tune --robust` (rledctl {__version__}) "
            "over the declared uncertainty (src/rledctl/studies/tune.py).",
            *report.format().splitlines()[1:],
        ]
    )
    return write_scenario(scenario, path, gains=report.gains, header=header, resolve_auto=False)
