"""What ``rledctl identify`` writes: the identified actuators, the controller's start, a report.

:func:`write_identification` writes one output directory atomically (a temporary sibling
renamed into place when complete, so a failure leaves nothing half-written):

- ``identified_actuators.yaml``: the actuator file :func:`~rledctl.model.actuators.load_actuators`
  reads, its nominal L0, R0, Ke0 the estimates and its δ of eq. (16) from their confidence
  (:meth:`~rledctl.studies.identify.Identification.delta`); the true values (the simulated
  plant's), K_N0, J0 and the limits are the input file's;
- ``scenario.yaml``: the scenario with those actuators and the controller started from the
  estimate: ``gains: {auto: true, alpha_hat0, theta_min, theta_max, delta_hat0}``
  (:meth:`~rledctl.studies.identify.Identification.friction_start`, δ̂(0) never below the
  input file's δ) for the law's friction regressor, ``controller.friction: {terms: [viscous,
  coulomb], viscous, coulomb}`` the friction estimate (docs/friction.md);
- ``identification.json`` (every estimate, σ, Π, the flags, the validation),
  ``report.md`` (the same as tables), ``validation_<log>.png`` (measured vs predicted
  current per joint) for each validation log.
"""

from __future__ import annotations

import json
import math
import shutil
import uuid
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rledctl.errors import ConfigError
from rledctl.formats import jsonable
from rledctl.sim.results import check_writable_result_dir, replace_dir

__all__ = ["report_markdown", "write_identification"]


def write_identification(
    ident,
    out: str | Path,
    actuators_nominal,
    scenario=None,
    validations=(),
    force: bool = False,
    figures: bool = True,
) -> dict[str, Path]:
    """Write the outputs of an identification (module docstring) into ``out`` atomically.

    Args:
        ident: the :class:`~rledctl.studies.identify.Identification`.
        out: the output directory (absent, empty, or with ``force`` a previous output).
        actuators_nominal: the input :class:`~rledctl.model.actuators.ActuatorSet`.
        scenario: the :class:`~rledctl.sim.scenario.Scenario` the controller's start is
            written into (None: no ``scenario.yaml``).
        validations: :class:`~rledctl.studies.identify.Validation` of the validation logs.
        force: replace an existing output directory.
        figures: write the validation figures.

    Returns:
        The written files by role (``actuators``, ``scenario``, ``json``, ``report``,
        ``figures`` …), as their final paths.
    """
    out = Path(out)
    if out.is_dir() and not out.is_symlink() and any(out.iterdir()):
        if not (out / "identification.json").is_file():
            raise ConfigError(
                f"{out}: a non-empty directory that is not an identification output; not "
                "replaced (choose another --out)"
            )
        if not force:
            raise ConfigError(f"{out}: exists; not overwritten (pass --force to replace it)")
    else:
        check_writable_result_dir(out)
    tag = uuid.uuid4().hex[:12]
    tmp = out.parent / f".{out.name}.partial-{tag}"
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp.mkdir()
    except OSError as exc:
        raise ConfigError(f"{out}: cannot write: {exc.strerror or exc}") from None
    written: dict[str, Any] = {}
    try:
        identified = ident.actuators(actuators_nominal)
        act_path = tmp / "identified_actuators.yaml"
        header = (
            f"# Actuators identified by rledctl identify from {', '.join(ident.logs)}.\n"
            "# nominal L, R, Ke: the estimates; delta: their bounds (eq. 16) from the\n"
            "# confidence intervals (docs/identification.md). True values, KN, J and limits:\n"
            f"# those of {actuators_nominal.source}.\n"
        )
        act_path.write_text(
            header + yaml.safe_dump(identified.to_dict(), sort_keys=False, allow_unicode=True)
        )
        written["actuators"] = act_path
        if scenario is not None:
            from rledctl.sim.scenario_build import cached_regressor
            from rledctl.sim.scenario_file import write_scenario

            gains = scenario.spec.controller.gains
            regressor = cached_regressor(scenario.build_robot())
            law_friction, start = ident.friction_start(regressor, actuators_nominal.delta)
            KN0 = np.asarray(actuators_nominal.KN0, float)
            law_friction.update(
                viscous=(np.maximum(ident.viscous, 0.0) * KN0).tolist(),
                coulomb=(np.maximum(ident.coulomb, 0.0) * KN0).tolist(),
            )
            if isinstance(gains, str) or gains.get("auto"):
                base = {} if isinstance(gains, str) else dict(gains)
                new_gains = {**base, "auto": True, **start}
            else:
                new_gains = {**gains, **start}
            updated = scenario.with_updates(
                # absolute: a relative one would be read against the scenario's own folder
                actuators=str(Path(out).resolve() / "identified_actuators.yaml"),
                controller={"friction": law_friction},
            )
            written["scenario"] = write_scenario(
                updated,
                tmp / "scenario.yaml",
                gains=new_gains,
                dest_dir=out,
                header=(
                    "The controller started from the identification (rledctl identify):\n"
                    "alpha_hat0, theta_min/theta_max (Π) and delta_hat0 from the estimate,\n"
                    "its friction entries (controller.friction: viscous, coulomb) too."
                ),
            )
        figs = []
        if figures:
            for k, v in enumerate(validations):
                figs.append(_validation_figure(v, tmp / f"validation_{k + 1}.png"))
        record = {**ident.to_dict(), "validation": [v.to_dict() for v in validations]}
        (tmp / "identification.json").write_text(json.dumps(jsonable(record), indent=2) + "\n")
        written["json"] = tmp / "identification.json"
        report = report_markdown(
            ident, validations, [p.name for p in figs], actuators_nominal.delta
        )
        (tmp / "report.md").write_text(report)
        written["report"] = tmp / "report.md"
        written["figures"] = figs
        replace_dir(tmp, out, tag)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    final: dict[str, Any] = {}
    for key, value in written.items():
        final[key] = [out / p.name for p in value] if isinstance(value, list) else out / value.name
    return final


def report_markdown(ident, validations=(), figures=(), declared_delta=None) -> str:
    """The identification as markdown: electrics, friction, α̂_ak with σ and Π, the flags,
    the validation; ``declared_delta`` the input file's δ (δ̂(0) is never below it)."""
    s = ident.settings
    lines = [
        f"# Identification of {ident.robot}",
        "",
        f"Logs: {', '.join(ident.logs)}. Filters (zero-phase Butterworth): electrical "
        f"{ident.cutoffs['electrical']:.4g} Hz, position {ident.cutoffs['position']:.4g} Hz, "
        f"parallel {ident.cutoffs['parallel']:.4g} Hz; {ident.samples['mechanical']} "
        f"decimated samples per joint in the mechanical fit, {ident.samples['electrical']} in "
        "the electrical one.",
        "",
        "## Electrics (eq. 2) and friction",
        "",
        "| joint | L [H] | R [Ω] | Ke [V·s/rad] | b/K_N [A·s/rad] | c/K_N [A] | "
        "ε of tanh(q̇/ε) [rad/s] | σ_I [A] | σ_u [V] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    eps, eps_sd = ident.cutoffs["coulomb_smoothing"], ident.cutoffs["coulomb_smoothing_std"]
    for i, j in enumerate(ident.joint_names):
        sd = ident.electrical_std[i]
        # ε's σ is of ln ε: shown as the factor e^σ (× or ÷), none where ε was not estimated
        spread = f" ×÷ {math.exp(eps_sd[i]):.2f}" if eps_sd[i] > 0 else ""
        lines.append(
            f"| {j} | {ident.L[i]:.5g} ± {sd[0]:.2g} | {ident.R[i]:.5g} ± {sd[1]:.2g} | "
            f"{ident.Ke[i]:.5g} ± {sd[2]:.2g} | {ident.viscous[i]:.4g} ± "
            f"{ident.viscous_std[i]:.2g} | {ident.coulomb[i]:.4g} ± {ident.coulomb_std[i]:.2g} "
            f"| {eps[i]:.3g}{spread} | {ident.current_noise[i]:.3g} | "
            f"{ident.voltage_noise[i]:.3g} |"
        )
    d = ident.delta()
    start = np.asarray(ident.gains(declared_delta)["delta_hat0"])
    lines += [
        "",
        f"δ of eq. (16) about the estimates ({s.delta_sigma:g}σ + {s.delta_margin:.0%} of the "
        f"value, max over the joints): δ1 = {d[0]:.3g} H, δ2 = {d[1]:.3g} Ω, "
        f"δ3 = {d[2]:.3g} V·s/rad. δ̂(0) of the scenario: max(δ, the input file's δ) = "
        f"({start[0]:.3g}, {start[1]:.3g}, {start[2]:.3g}) — the relay must also dominate "
        "what the feed-forward leaves out (docs/identification.md).",
        "",
        "## Augmented base parameters α_ak (eq. 5)",
        "",
        f"± is {s.confidence:g}σ. Π = α̂ ∓ ({ident.box_k():.3g}σ + {s.box_margin:.0%}·|α̂| + "
        f"{s.box_floor:.1%} of the row's max |α̂|).",
        "",
        "| parameter | α̂_ak | ± | rel. σ | θ_min | θ_max | |",
        "|---|---|---|---|---|---|---|",
    ]
    lo, hi = ident.projection_box()
    for k, name in enumerate(ident.parameter_names):
        a, sd = ident.alpha_ak[k], ident.alpha_ak_std[k]
        rel = f"{sd / abs(a):.2%}" if a != 0 else "—"
        flag = "poorly excited" if name in ident.poorly_excited else ""
        if ident.held is not None and ident.held[k]:
            flag = "held at the nominal value"
        lines.append(
            f"| `{name}` | {a:.6g} | {s.confidence * sd:.2g} | {rel} | {lo[k]:.6g} | "
            f"{hi[k]:.6g} | {flag} |"
        )
    lines += _base_section(ident)
    held = [*ident.structurally_zero, *ident.unexcited]
    lines += ["", "## Held at the nominal model (never estimated)", ""]
    if held or ident.dead:
        lines.append(
            "The absolute rank test (pivots ≤ "
            f"{s.zero_tolerance:g} × the row's largest column norm, unscaled) removed these; "
            "α̂ is the nominal value, Π the nominal box:"
        )
        lines += [f"- structurally zero: `{p}`" for p in ident.structurally_zero]
        lines += [f"- not excited by the logs: `{p}`" for p in ident.unexcited]
        lines += [f"- dead effort channel: joint `{j}` (its whole row)" for j in ident.dead]
    else:
        lines.append("none")
    if ident.mechanics_only:
        lines += [
            "",
            "Identified from q and the effort alone (no voltages): L, R, K_e are the actuator "
            "file's nominal values and δ its declared tolerances.",
        ]
    if ident.warnings:
        lines += ["", "## Warnings", "", *(f"- {w}" for w in ident.warnings)]
    if ident.holdout:
        lines += [
            "",
            "## Held-out end (moving samples)",
            "",
            "| log | joint | current RMS [A] | fit's floor [A] | this log's floor [A] | "
            "normalised RMS | normalised floor |",
            "|---|---|---|---|---|---|---|",
        ]
        for v in ident.holdout:
            own = v.log_floor if v.log_floor is not None else np.full(ident.n, np.nan)
            for i, j in enumerate(ident.joint_names):
                lines.append(
                    f"| {v.source} | {j} | {v.current_rms[i]:.3g} | {v.noise_floor[i]:.3g} | "
                    f"{own[i]:.3g} | {v.normalised_rms[i]:.3g} | {v.normalised_floor[i]:.3g} |"
                )
        lines += [
            "",
            "The fit's floor is its residual σ on the samples it fitted (the identification "
            "log's noise); this log's floor is the scored samples' rows refitted on their own "
            "columns (what the true parameters leave on them when the model class holds).",
        ]
    lines += ["", "## Poorly excited", ""]
    if ident.poorly_excited:
        lines.append(
            f"σ above {s.poor_threshold:.0%} of the estimate (and its uncertainty visible in "
            "the current): " + ", ".join(f"`{p}`" for p in ident.poorly_excited)
        )
    else:
        lines.append("none")
    if validations:
        lines += [
            "",
            "## Validation",
            "",
            "| log | joint | current RMS [A] | torque RMS [N·m] | voltage RMS [V] | "
            "fit residual σ [A] |",
            "|---|---|---|---|---|---|",
        ]
        for v in validations:
            for i, j in enumerate(ident.joint_names):
                lines.append(
                    f"| {v.source} | {j} | {v.current_rms[i]:.3g} | {v.torque_rms[i]:.3g} | "
                    f"{v.voltage_rms[i]:.3g} | {v.current_noise[i]:.3g} |"
                )
        lines += ["", *(f"![measured vs predicted]({f})" for f in figures)]
    if ident.consistent:
        c = ident.consistent
        lines += [
            "",
            "## Physically consistent estimate",
            "",
            f"Solver {c.get('solver')}, status {c.get('status')}; regularisation "
            f"{c.get('regularisation'):.3g} toward the CAD values; the scenario uses it.",
        ]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- helpers


def _base_section(ident) -> list[str]:
    """The whole arm's base parameters β̂ (α_ak above is their map), the per-joint torque
    constant ratios and the prior's weight; [] for the per-row fit."""
    base, fit = getattr(ident, "base", None), getattr(ident, "base_fit", None)
    if base is None or fit is None:
        return []
    s = ident.settings
    lines = [
        "",
        "## Base parameters of the arm",
        "",
        f"{base.r} base parameters shared by every row (α_ak's {ident.alpha_ak.size} entries "
        "are their linear map); CAD prior weight λ = "
        f"{fit.prior_weight:.3g} (blocked cross-validation, {s.cv_folds} folds); covariance "
        f"by batch means over {fit.segments['count']} segments of "
        f"{fit.segments['length']} samples. ± is {s.confidence:g}σ.",
        "",
        "| base parameter | β̂ | ± | CAD | |",
        "|---|---|---|---|---|",
    ]
    sd = fit.beta_std
    for k, name in enumerate(base.names):
        flag = "not excited: held at CAD" if fit.held[k] else ""
        lines.append(
            f"| `{name}` | {fit.beta[k]:.6g} | {s.confidence * sd[k]:.2g} | "
            f"{fit.beta_cad[k]:.6g} | {flag} |"
        )
    lines += [
        "",
        "| joint | K_N0/K̂_N | ± |",
        "|---|---|---|",
        *(
            f"| {j} | {g:.4g} | {s.confidence * e * g:.2g} |"
            for j, g, e in zip(ident.joint_names, fit.gain, fit.gain_std, strict=True)
        ),
        "",
        "The common scale of the torque constants is K_N0's geometric mean (the currents "
        "cannot tell it from the inertias).",
    ]
    if fit.shared_names:
        from rledctl.studies.identify import COUPLED_UNITS

        lines += [
            "",
            "Coupled drives' motors, one set shared by the two rows each turns (joint side, "
            "the second joint's):",
            "",
            "| parameter | estimate | ± | unit | |",
            "|---|---|---|---|---|",
            *(
                f"| `{name}` | {v:.5g} | {s.confidence * e:.2g} | "
                f"{COUPLED_UNITS[name.split('[', 1)[0]]} | "
                f"{'the rigid body’s on this log: held at 0' if h else ''} |"
                for name, v, e, h in zip(
                    fit.shared_names, fit.shared, fit.shared_std, fit.shared_held, strict=True
                )
            ),
        ]
    if base.unidentifiable:
        lines += ["", "In no base parameter (no row moves them): "]
        lines.append(", ".join(f"`{p}`" for p in base.unidentifiable))
    return lines


def _validation_figure(v, path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = v.current_measured.shape[1]
    fig = Figure(figsize=(8, 1.8 * n + 0.6))
    FigureCanvasAgg(fig)
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    for i, ax in enumerate(axes):
        ax.plot(v.t, v.current_measured[:, i], lw=1.0, label="measured (filtered)")
        ax.plot(v.t, v.current_predicted[:, i], lw=1.0, ls="--", label="predicted")
        ax.set_ylabel(f"I{i + 1} [A]")
        ax.text(0.01, 0.85, f"RMS {v.current_rms[i]:.3g} A", transform=ax.transAxes, fontsize=8)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"validation: {Path(v.source).name}")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path
