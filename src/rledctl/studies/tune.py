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
as numbers and the certificate and report as comments.

The records live in :mod:`rledctl.studies.tune_report`, a candidate's evaluation in
:mod:`rledctl.studies.tune_candidates` and the search's stages in
:mod:`rledctl.studies.tune_search`; :class:`TuneSettings` and :class:`TuneReport` are
re-exported here.
"""

from __future__ import annotations

from pathlib import Path

from rledctl.studies.tune_report import Knobs, TuneReport, TuneSettings, _g, _knob_args, _z
from rledctl.studies.tune_search import _Tuner

__all__ = ["TuneReport", "TuneSettings", "tune", "write_tuned_scenario"]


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
    from rledctl.studies.scenario_file import write_scenario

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


# --------------------------------------------------------------------------- helpers


def _sim_comment(report: TuneReport) -> list[str]:
    r, t = report.rule.get("simulation"), report.tuned.get("simulation")
    if not (r and t):
        return ["not simulated (--no-sim)"]
    return [
        f"simulated (compiled backend, {t['duration']:g} s), rule → tuned:",
        f"  worst-joint last-quarter RMS q̃ {_g(r['worst_rms'])} → {_g(t['worst_rms'])} rad; "
        f"peak |u| {_g(r['max_abs_u'])} → {_g(t['max_abs_u'])} V; peak |I| "
        f"{_g(r['max_abs_I'])} → {_g(t['max_abs_I'])} A; max TV(u)/s "
        f"{_g(r['max_tv_per_s'])} → {_g(t['max_tv_per_s'])} V/s",
    ]


def _short(v) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(f"{float(x):.4g}" for x in v) + "]"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)
