"""Identification of an RLED arm from its logs: what the controller needs, with confidence.

From logs of (t, q, I, u) (:mod:`rledctl.logs.joint_log`), :func:`identify` estimates

- **the electrics** of eq. (2) per joint, L İ + R I + K_e q̇ = u, from the relation that is
  exact over a sample with u held (zero-order hold) and the current on its exponential path,
  u_k = L ΔI_k/Ts + R Ī_k + K_e Δq_k/Ts + g(R·Ts/L)·(R ΔI_k + K_e Δq̇_k)
  (:func:`electrical_prediction`, :func:`zoh_lag`): R and K_e from it filtered to the band
  of the motion (zero phase; a linear filter commutes with the relation) by Gauss–Newton, L
  from the whole band as the minimiser of the simulated current's output error (consistent
  in closed loop, the encoder's rounding path through the back-EMF corrected for), the two
  alternated;
- **the mechanics** of eq. (1) in the current domain, row by row:

      Φa,i(q, q̇, q̈) α_ak,i + (b_i/K_N,i) q̇_i + (c_i/K_N,i) tanh(q̇_i/ε) = I_i,

  i.e. eq. (1) divided by K_N,i with Φa's per-row base parameters (symbolic/regressor.py),
  so the estimate is exactly the controller's α_ak of eq. (5) (the rotor inertias J are in
  it as armature), plus viscous and Coulomb friction. q is low-pass filtered (zero phase)
  and differentiated for q̇, q̈; the regressor columns and I are then filtered again by one
  parallel filter and decimated (the classic decimation procedure of robot identification);
- the covariance of every estimate (Newey–West, so the residual's colour left by the
  filters is accounted for), relative standard deviations, the parameters the log excites
  poorly (named), and the log's unidentifiable combinations (an error naming them).

Only the ratios α_a/K_N are identifiable from currents: scaling every inertia and the
torque constants K_N together leaves I unchanged (and the rotor inertia J enters only
combined with the link parameters of its row). The controller needs no more — it adapts
α_ak. Under the ideal-motor assumption K_N = K_e (SI units), K̂_e gives a torque scale
(:attr:`Identification.KN_ideal`), reported but not used.

:meth:`Identification.projection_box` gives Π = α̂ ∓ (k·σ + margin·|α̂| + floor) and
:meth:`Identification.delta` the bounds δ of eq. (16) around the electrical estimate;
:func:`validate_identification` predicts a second log;
:func:`~rledctl.studies.identify_report.write_identification` writes the outputs
(docs/identification.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from types import SimpleNamespace
from typing import Any

import numpy as np
import scipy.interpolate
import scipy.linalg
import scipy.signal

from rledctl.errors import ConfigError
from rledctl.studies.base_parameters import dependent_columns

__all__ = [
    "COUPLED_UNITS",
    "EFFORT_LAG_SIGNIFICANCE",
    "ELECTRICAL",
    "ENCODER_CORRECTION_UNCERTAINTY",
    "UNIT_SCALE",
    "IdentifySettings",
    "Identification",
    "Validation",
    "coupled_names",
    "electrical_prediction",
    "encoder_quantum",
    "WHITEN_ROUNDING_SHARE",
    "identify",
    "velocity_noise",
    "structurally_zero_columns",
    "held_effort",
    "held_voltage_current",
    "validate_identification",
    "zoh_lag",
]

#: The share of its own effect by which the encoder correction of L̂ (the expected energy of the
#: rounding error's path through the back-EMF, :func:`encoder_quantum`) is taken as uncertain:
#: σ(ln L̂) includes this fraction of how far the correction moved ln L̂.
ENCODER_CORRECTION_UNCERTAINTY = 0.2

#: The effort scale k (logged effort over the nominal model's prediction, about 1) beyond
#: which, below 1/UNIT_SCALE or above UNIT_SCALE on every revolute joint, a unit is wrong.
UNIT_SCALE = 10.0

#: The least decrease of a row's residual sum of squares, in units of its variance σ² times
#: the residual's correlation length κ (the samples per independent one), for which an effort
#: channel's lag is corrected (``IdentifySettings.fit_effort_lag``): a χ² of one degree of
#: freedom at 5σ.
EFFORT_LAG_SIGNIFICANCE = 25.0

#: The electrical parameters of eq. (2), in column order, and their units.
ELECTRICAL = {"L": "H", "R": "Ω", "Ke": "V·s/rad"}

#: A coupled drive's motor coefficients (:func:`coupled_names`) and their units (joint side).
COUPLED_UNITS = {
    "coupled_inertia": "kg·m²",
    "coupled_viscous": "N·m·s/rad",
    "coupled_coulomb": "N·m",
}


@dataclass(frozen=True)
class IdentifySettings:
    """How :func:`identify` filters, fits and bounds (defaults in docs/identification.md).

    Attributes:
        electrical_cutoff: cut-off f_e [Hz] of the electrical fit's filter; None:
            min(fs/20, 50 Hz). Not higher: in closed loop the controller reacts to the
            current noise within the sample it is measured (the relay switches on the
            measured Ĩ), so the noise in ΔI correlates with u and biases L̂ upward as the
            band widens (+3–5 % at 200 Hz, < 0.6 % at 50 Hz on a 7-dof arm with 10 mA).
        mechanical_cutoff: cut-off f_q [Hz] of the position filter; None: clip(20·f_m,
            10 Hz, fs/20) with f_m the frequency below which 99.9 % of the variance of q
            lies. The parallel filter of the columns and I is at f_q/2.
        coulomb_smoothing: the least ε [rad/s] of the Coulomb column tanh(q̇/ε); per joint
            it is raised to ``coulomb_noise_factor`` × the σ of the filtered velocity's
            noise (:func:`velocity_noise`: the encoder's rounding through the position
            filter and the difference), so that the noise does not flip the column's sign
            near reversals (errors in the variables: on a 17-bit, 1 kHz log with ε = 1e-3
            the Coulomb estimate fell 15 %, the viscous rose 21 % and a wrist row's
            payload parameters 13 %). 1e-4 rad/s: below the logged velocity of a joint
            that stands still while others move (a real UR10e's wrists in a point-to-point
            motion: there the current is the static friction that holds the joint, of the
            last motion's sign, which a column at ε = 1e-3 rad/s predicted as none — wrist 2
            validated at 0.261 against FIGAROH's 0.117 with its sign(q̇), at 0.095 with
            1e-4; the four real logs' held-out ends within ±2 %).
        coulomb_noise_factor: that factor (0: ε is ``coulomb_smoothing``).
        fit_coulomb_smoothing: then choose each joint's ε from the data: the minimiser of
            its row's residual over ε ≥ that floor (a grid over ×1.5 steps up to a fifth of
            the joint's peak |q̇|, then Brent): the shape of the friction's reversal is a
            model error otherwise (the independent plant's tanh(q̇/0.01) fitted with
            ε = 1e-3, 7e-3, 1e-2, 2.8e-2: a wrist row's payload parameters −13, −3.5, +0.2,
            +10 %).
        coulomb_smoothing_se: > 0: move each ε searched up to the smoothest that the fitted
            samples do not tell from the minimiser: the largest ε above it (contiguously) whose
            residual sum of squares exceeds the minimum's by at most this many standard
            errors of that difference (the one-standard-error rule; the paired difference
            Σ(r_ε² − r_min²), its standard error by batch means over contiguous segments of 4×
            the residual's correlation length, at least 20). 0 (the default): the minimiser.
            Not the default: on simulated logs whose friction is sharp (tanh(q̇/0.001)) it
            moves ε 3–90× from the truth and widens the intervals (two stacked logs no longer
            narrow them: σ ratio 0.98 against 0.76); on the TX40 it brings joint 5 under
            FIGAROH's (ε5 0.026 → 0.071, 0.2927 → 0.2867) with other joints ±5 % either way
            (docs/real_logs.md).
        coulomb_separation: the search is made only for a Coulomb column that the log tells
            apart from its row's other friction columns (the viscous q̇_i, a coupled drive's
            q̈_o, q̇_o, tanh((q̇_i + q̇_o)/ε), the offset): at the floor ε, the part of it
            independent of them at least this share of its norm; below it ε stays at the
            floor (the two Coulomb columns of the TX40's joint 6, q̇_6 and q̇_5 + q̇_6 of
            one sign on 98.6 % of the samples, leave 10 % of its own independent: the
            search made it tanh(q̇_6/1.1 rad/s), a saturating viscous fitting the drive's
            friction split, and the held-out score 0.208 instead of 0.158; every other
            joint of the TX40 and TIAGo logs keeps ≥ 42 %).
        static_friction: where the search moved a joint's ε above
            ``static_friction_ratio`` × its floor, add the column tanh(q̇_i/ε_floor) −
            tanh(q̇_i/ε) to its row (an extra column, as the offset: the controller does not
            use it) and search ε again beside it: a friction sharp at a reversal (static)
            beside the smooth (pre-sliding) part. The column is zero at speed, so the Coulomb
            coefficient stays the friction's level at speed, which the controller is handed.
            Off by default. On the real logs it helps more joints than it hurts (held-out ends,
            docs/real_logs.md: the TX40's joint 2 0.059 → 0.036 and joint 5 0.293 → 0.285,
            under FIGAROH's 0.290; the UR10e's still wrist 2 in a point-to-point motion, q̇
            differentiated, 0.261 → 0.193; TIAGo's arm_3 0.075 → 0.092). But on the
            independent plant, whose friction is one tanh, the two columns are not told
            apart (the second search's ε 0.024 or 0.20 rad/s on one log at two effort lags),
            and its 20-seed whole-arm study misses two bounds with it (the iiwa's validation
            1.54× the floor, bound 1.5; the panda's log floor 31 % off, bound 15 %).
        static_friction_ratio: that ratio (≥ 1): closer, the two columns are one.
        static_friction_significance: and only where the two columns (each ε searched) lower
            the row's residual sum of squares on the fitted samples by more than this many
            standard errors of that difference (batch means, as ``coulomb_smoothing_se``'s)
            below the one Coulomb column's.
        trim: seconds dropped at each end of every log (filter edges, start-up transient).
        confidence: k of the reported confidence intervals ±k·σ (1.96: 95 %).
        box_sigma: k of Π's statistical half-width k·σ; None (the default): the
            simultaneous one, k = Φ⁻¹(1 − 0.025/p) for the p estimated entries (Šidák–
            Bonferroni: Π holds every entry at once with 95 %; 3.6 for the UR5's 140, where
            a per-parameter 3σ leaves one of 140 out in a third of the logs).
        box_margin: relative model-error margin of Π, added to k·σ (margin·|α̂|).
        box_floor: absolute floor of Π's half-width per parameter as a fraction of the
            largest |α̂| in its row block.
        delta_sigma: k of δ's statistical part (δ = max_i k·σ_i + margin·|θ̂_i|).
        delta_margin: relative model-error margin of δ.
        poor_threshold: a parameter whose σ exceeds this fraction of max(|θ̂|, its
            significance floor) is flagged poorly excited; the floor is the value that
            would carry 0.1 % of its row's RMS current.
        rank_tolerance: a column-normalised row regressor with a singular value below this
            × its largest is rank-deficient: the log cannot identify that combination —
            an error naming it, unless Φa barely moves along it on random states too
            (below ``structural_tolerance`` × its largest: a near-structural degeneracy of
            the URDF, no trajectory would do better), where the combination is held at
            the prior (the nominal model's α_ak) with a σ of ``prior_uncertainty`` × its
            value and the parameters are reported as ``structurally_weak``.
        newey_west_lags: lags of the covariance's Newey–West (Bartlett) estimate.
        zero_tolerance: the ABSOLUTE rank tolerance of a row's columns (not normalised
            column by column): a column whose part independent of the others (the pivot of a
            QR with column pivoting on the unscaled columns) is below this × the row's
            largest column norm is removed, never estimated — on random states
            (``structurally_zero``: the regressor's own round-off, e.g. a 1e-11 column of a
            symbolic identity) or on the log (``unexcited``: a joint that does not move, a
            dead channel) — and held at the nominal model's value with the nominal Π.
        held_margin, held_floor: Π of a held parameter, the box ``gains: auto`` gives the
            nominal model: α_nom ∓ (held_margin·|α_nom| + held_floor × the row's max|α̂|).
        zero_floor: held_floor for a structurally zero entry: its column moves no torque, so
            neither a log nor the loop ever tells or feels its value, which is whatever the arm
            carries (the iiwa's ``tau1: Izz[lbr_iiwa_link_2] + … + 0.336·m[lbr_iiwa_link_7]``
            is 2.4× its CAD value with a 7 kg payload): its box spans the row's scale.
        holdout: the share of each log (its end) held out of the mechanical fit and
            predicted instead (:attr:`Identification.holdout`, on its moving samples, beside
            the noise floor); 0: none.
        whole_arm: estimate the arm's base parameters once, shared by every row
            (:mod:`rledctl.studies.base_parameters`), α_ak their linear map; False: each row
            on its own (the per-row fit, which is always the first stage).
        gain_prior: σ of ln(K_N0,i/K_N,i), the torque constants' tolerance about the nominal
            ones (the whole-arm fit's per-joint gain; it fixes the common scale).
        cv_folds: contiguous blocks of the cross-validation choosing the CAD prior's weight.
        whiten: the order of the AR model of each row's residual by which the whole-arm fit
            whitens its rows (feasible GLS: the fit repeated on the rows filtered by their
            residual's prediction-error filter, so a band where the residual is large — the
            encoder's rounding through q̈, rising as f⁴ to the filter's edge — weighs less
            than the band where the motion is); 0: the rows as filtered (WLS, one σ per row).
            The order is the AIC's, up to this (per row, per log).
            None (the default): 32 where an encoder's rounding is a noticeable part of the
            residual (its share ≥ :data:`WHITEN_ROUNDING_SHARE` on a row: the noise the
            whitening is for), 0 on the others, where the residual's colour is the
            model's error, not noise, and a fit that weighs its band less predicts worse
            (FIGAROH's TX40 log, q not quantised: held-out joint 4 0.085 → 0.096 whitened,
            above FIGAROH's 0.089; a Franka Panda's log, q printed to 6 digits but q̇ logged:
            joint 1 0.143 → 0.187).
        coupled: pairs (a, b) of joint names whose drives are coupled, or triples (a, b, c):
            one motor turns with both joints at the joint-side speed s = c·q̇_a + q̇_b (c = 1
            by default: the Stäubli TX40's motor 6 at q̇_5 + q̇_6; c = R_ma/R_mb, the
            motor's row of the reduction matrix, τ = Rᵀτ_m). Its rotor inertia I_m, viscous
            f_v and Coulomb f_s (referred to joint b: torque I_m·s̈ + f_v·s + f_s·sgn s)
            act on both rows through the transmission, row b with that torque and row a
            with c times it; their parts at q̈_a on row a and q̈_b on row b are in those
            joints' own armature and friction, the rest are the columns c·q̈_b, c·q̇_b,
            c·tanh(s/ε) on row a and c·q̈_a, c·q̇_a, tanh(s/ε) on row b. The whole-arm fit
            (``whole_arm``) estimates the motor's three coefficients once, shared by the
            two rows (``BaseFit.coupled``; FIGAROH's Iam6, fvm6, fsm6); the per-row fit
            (the first stage, and ``whole_arm=False``) gives each row its own. The
            controller does not use them (:attr:`Identification.extra_terms`).
        effort_offset: fit a constant per row (the drive's current offset: a current
            sensor's zero, an asymmetric Coulomb level, a cable's or a spring's mean force;
            FIGAROH's joint offset), handled as the coupled columns are; not for a row whose
            Φa already has a constant column (a prismatic joint along gravity: its mass
            column). Off by default (simulated logs have no offset); real drives have one.
        held_voltage_current: on a log with voltages (a voltage held over each sample, the
            current sampled as it steps), fit the current's local mean
            (:func:`held_voltage_current`) rather than its samples, which sit at the same
            point of every sample's ripple: (T²/12L)·u̇ low, i.e. a rotor inertia (T²/12)·K_e/L
            low (3 % on the iiwa's joints 3–4 at 1 kHz); False: the samples as logged.
        effort_held: the logged effort is a command held over each sample (a controller's
            torque or current reference, logged at the start of the sample it acts over): fit
            its mean over the sample-long window centred on each stamp (:func:`held_effort`)
            instead of the stamped value, which acts T/2 later — taken as sampled it makes
            the viscous friction low (1–5 % on a UR5, 3–19 % on a Jaco with 2–4 kg·m²
            armature, simulated by MuJoCo) and the intervals too narrow (60 % coverage on
            rledctl's own excitation; 99 % centred). False (the default): a sampled effort
            (a measured current or torque at its stamp).
        effort_lag: the lag [s] of the log's effort channels behind its positions, when it
            is known (the logger's documented delay): the mechanical rows' effort is read that
            much later, on the validation logs too. 0 (the default): none.
        fit_effort_lag: estimate that lag instead (:func:`_effort_lags`: one for all the
            channels, the logger's timing; within ±``max_effort_lag``), corrected when it
            lowers the rows' residual significantly (:data:`EFFORT_LAG_SIGNIFICANCE`) and is
            at least half a sample. Off by default: on a UR10e's
            log it finds 14.6 ms and improves four joints' held-out prediction (wrist 3 by
            24 %) and none is worse, but on TIAGo's it finds 56 ms that the fitted samples
            prefer (in sample and in a blocked cross-validation alike) and the held-out end
            does not (torso +15 %, arm 3 +15 %): model error at the band's low end looks like
            a lag to every criterion on the fitted samples (docs/real_logs.md).
        max_effort_lag: the largest lag [s] ``fit_effort_lag`` looks for.
    """

    electrical_cutoff: float | None = None
    mechanical_cutoff: float | None = None
    coulomb_smoothing: float = 1e-4
    coulomb_noise_factor: float = 3.0
    fit_coulomb_smoothing: bool = True
    coulomb_smoothing_se: float = 0.0
    coulomb_separation: float = 0.25
    static_friction: bool = False
    static_friction_ratio: float = 3.0
    static_friction_significance: float = 0.0
    trim: float = 0.25
    confidence: float = 1.96
    box_sigma: float | None = None
    box_margin: float = 0.05
    box_floor: float = 0.005
    delta_sigma: float = 3.0
    delta_margin: float = 0.02
    poor_threshold: float = 0.1
    rank_tolerance: float = 1e-7
    structural_tolerance: float = 1e-4
    prior_uncertainty: float = 1.0
    newey_west_lags: int = 8
    zero_tolerance: float = 1e-8
    held_margin: float = 1.0
    held_floor: float = 0.1
    zero_floor: float = 1.0
    holdout: float = 0.0
    whole_arm: bool = True
    gain_prior: float = 0.2
    cv_folds: int = 5
    whiten: int | None = None
    coupled: tuple[tuple[str, str], ...] = ()
    effort_offset: bool = False
    held_voltage_current: bool = True
    effort_held: bool = False
    effort_lag: float = 0.0
    fit_effort_lag: bool = False
    max_effort_lag: float = 0.1

    def __post_init__(self) -> None:
        for name in ("trim", "confidence", "box_sigma", "box_margin", "box_floor"):
            value = getattr(self, name)
            if name == "box_sigma" and value is None:
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ConfigError(f"identify: {name} must be a number >= 0, got {value!r}")
        if not (
            isinstance(self.coulomb_smoothing_se, (int, float))
            and math.isfinite(self.coulomb_smoothing_se)
            and self.coulomb_smoothing_se >= 0
        ):
            raise ConfigError(
                "identify: coulomb_smoothing_se must be a number >= 0, got "
                f"{self.coulomb_smoothing_se!r}"
            )
        if not (
            isinstance(self.coulomb_separation, (int, float)) and 0 <= self.coulomb_separation < 1
        ):
            raise ConfigError(
                f"identify: coulomb_separation must be in [0, 1), got {self.coulomb_separation!r}"
            )
        ratio = self.static_friction_ratio
        if not (isinstance(ratio, (int, float)) and math.isfinite(ratio) and ratio >= 1):
            raise ConfigError(
                f"identify: static_friction_ratio must be a number >= 1, got {ratio!r}"
            )
        k = self.static_friction_significance
        if not (isinstance(k, (int, float)) and math.isfinite(k) and k >= 0):
            raise ConfigError(
                f"identify: static_friction_significance must be a number >= 0, got {k!r}"
            )
        if self.whiten is not None and not (
            isinstance(self.whiten, int) and not isinstance(self.whiten, bool) and self.whiten >= 0
        ):
            raise ConfigError(
                f"identify: whiten must be None or an integer >= 0, got {self.whiten!r}"
            )
        if not (isinstance(self.holdout, (int, float)) and 0 <= self.holdout < 0.9):
            raise ConfigError(f"identify: holdout must be in [0, 0.9), got {self.holdout!r}")
        for name in ("electrical_cutoff", "mechanical_cutoff"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ConfigError(f"identify: {name} must be > 0 Hz, got {value!r}")
        pairs = tuple(tuple(p) for p in self.coupled)
        if any(len(p) not in (2, 3) or p[0] == p[1] for p in pairs):
            raise ConfigError(f"identify: coupled must be pairs of joints, got {self.coupled!r}")
        for p in pairs:
            if len(p) == 3 and not (
                isinstance(p[2], (int, float)) and math.isfinite(p[2]) and p[2] != 0
            ):
                raise ConfigError(
                    f"identify: coupled {p[0]!r}, {p[1]!r}: the ratio must be a number ≠ 0, "
                    f"got {p[2]!r}"
                )
        object.__setattr__(self, "coupled", pairs)

    def coupled_drives(self, joint_names) -> tuple[tuple[int, int, float], ...]:
        """Per coupled drive (``coupled``): (row a, row b, the ratio c), s = c·q̇_a + q̇_b."""
        index = {j: k for k, j in enumerate(joint_names)}
        self.coupling_columns(joint_names)  # the names checked
        return tuple(
            (index[p[0]], index[p[1]], float(p[2]) if len(p) == 3 else 1.0) for p in self.coupled
        )

    def coupling_columns(self, joint_names) -> dict[int, int]:
        """Row index → the index of the joint its drive is coupled with (``coupled``)."""
        index = {j: k for k, j in enumerate(joint_names)}
        out: dict[int, int] = {}
        for a, b, *_ in self.coupled:
            for j in (a, b):
                if j not in index:
                    raise ConfigError(
                        f"identify: coupled joint {j!r} is not one of {', '.join(joint_names)}"
                    )
            ia, ib = index[a], index[b]
            if ia in out or ib in out:
                raise ConfigError(f"identify: joint {a!r} or {b!r} is in two coupled pairs")
            out[ia], out[ib] = ib, ia
        return out


@dataclass(eq=False)
class RowFit:
    """One joint's fit: the estimate θ̂, its covariance, the residual's noise model, and the
    filtered regression itself (``design`` X, ``target`` y) for the consistent estimate; a
    coupled drive's row also ``shared`` = (X, S, y): its regression with the offset alone
    projected out and S (N, 3·drives) the columns of the coefficients the drives' rows share
    (torque domain, :func:`coupled_names`), for the fits that share them."""

    names: tuple[str, ...]
    estimate: np.ndarray
    covariance: np.ndarray
    residual_std: float
    column_rms: np.ndarray
    target_rms: float
    samples: int
    design: np.ndarray = field(repr=False, default=None)
    target: np.ndarray = field(repr=False, default=None)
    structural: tuple[str, ...] = ()
    zero: tuple[str, ...] = ()
    unexcited: tuple[str, ...] = ()
    held: np.ndarray = field(repr=False, default=None)
    shared: tuple[np.ndarray, np.ndarray, np.ndarray] | None = field(repr=False, default=None)

    @property
    def std(self) -> np.ndarray:
        """σ of every estimate (the covariance's diagonal, square-rooted)."""
        return np.sqrt(np.maximum(np.diag(self.covariance), 0.0))


@dataclass(eq=False)
class Identification:
    """The result of :func:`identify` (describes; never changes).

    Attributes:
        robot: the robot's name; ``joint_names`` its n joints.
        parameter_names: Σm_i names of α_ak's entries (``AugmentedRegressor.parameter_names``).
        alpha_ak: (Σm_i,) estimate of α_ak of eq. (5) [A per unit of Φa], ``alpha_ak_std`` σ.
        alpha_ak_covariance: (Σm_i, Σm_i) block-diagonal covariance (rows are independent).
        viscous, coulomb: (n,) friction in the current domain, b/K_N [A·s/rad] and c/K_N [A].
        viscous_std, coulomb_std: their σ.
        L, R, Ke: (n,) electrical estimates [H, Ω, V·s/rad]; ``electrical_std`` (n, 3) σ.
        electrical_covariance: (n, 3, 3).
        current_noise: (n,) residual σ of the mechanical fit [A] (the noise model).
        voltage_noise: (n,) residual σ of the electrical fit [V].
        poorly_excited: names of the parameters flagged poorly excited.
        structurally_weak: parameters in combinations Φa itself barely distinguishes (below
            ``structural_tolerance`` on random states too, as near-degenerate URDF numbers
            make them): held at the prior there, with the prior's uncertainty.
        structurally_zero: parameters whose columns Φa does not move at all (the absolute
            rank test on random states, :func:`structurally_zero_columns`): never estimated,
            α̂ their nominal value with the nominal Π.
        unexcited: parameters whose columns the logs do not move (the absolute rank test on
            the log: a joint at rest, a dead effort channel): held the same way.
        held: (Σm_i,) bool, the α_ak entries held at the nominal value (the two lists above,
            and every entry of a dead channel's row).
        mechanics_only: identified from q and effort alone (no voltages).
        electrics_from_file: (n,) bool, joints whose L, R, K_e are the actuator file's nominal
            values with δ its declared tolerances (``declared_delta``): every joint without
            voltages, a joint whose current channel is dead.
        dead: joints whose effort channel is dead in every log: their rows are held at the
            nominal model and left out of the score.
        effort_scale: (n,) the logged effort over the nominal model's prediction (about 1;
            far from it: a warning; negative: refused).
        warnings: one line each (implausible effort scales, dead channels).
        holdout: :class:`Validation` of each log's held-out end (``settings.holdout``).
        base: the arm's :class:`~rledctl.studies.base_parameters.BaseParameters` (None for
            the per-row fit); ``base_fit`` the whole-arm estimate
            (:class:`~rledctl.studies.base_parameters.BaseFit`: β̂, the per-joint gains
            K_N0/K̂_N, their covariance, the CAD prior's weight) that α_ak is the map of.
        extra_terms: per row, the coefficients of its extra columns in the current domain:
            its coupled drive's [c·q̈_o, c·q̇_o, tanh(s/ε)] (``IdentifySettings.coupled``;
            with the whole-arm fit k̂_i·e/K_N0,i of the motor's shared coefficients e,
            ``base_fit.shared``, on both rows), then its offset [A] (``effort_offset``), then
            its static friction's [A] (``static_friction``); empty for a row without; () when
            no row has any.
        settings: the :class:`IdentifySettings`; ``cutoffs``: the filters used [Hz]
            (``electrical``, ``position``, ``parallel``), the Coulomb columns' ε per joint
            (``coulomb_smoothing`` [rad/s]; ``coulomb_smoothing_std`` the σ of ln ε where the
            log chose it, 0 where not) and of the static-friction columns
            (``static_friction_smoothing`` [rad/s], 0 where a row has none), the whitening's
            AR order (``whitening_order``) and the effort channels' lag per joint
            (``effort_lag_s`` [s]).
        samples: decimated samples of the fits; ``logs``: the logs' sources.
        consistent: details of the physically consistent estimate (None if not asked).
    """

    robot: str
    joint_names: tuple[str, ...]
    parameter_names: tuple[str, ...]
    row_slices: tuple[slice, ...]
    alpha_ak: np.ndarray
    alpha_ak_std: np.ndarray
    alpha_ak_covariance: np.ndarray
    viscous: np.ndarray
    viscous_std: np.ndarray
    coulomb: np.ndarray
    coulomb_std: np.ndarray
    L: np.ndarray
    R: np.ndarray
    Ke: np.ndarray
    electrical_std: np.ndarray
    electrical_covariance: np.ndarray
    current_noise: np.ndarray
    voltage_noise: np.ndarray
    poorly_excited: tuple[str, ...]
    structurally_weak: tuple[str, ...]
    settings: IdentifySettings
    cutoffs: dict[str, float]
    samples: dict[str, int]
    logs: tuple[str, ...]
    consistent: dict[str, Any] | None = None
    rows: tuple[RowFit, ...] = field(default=(), repr=False)
    structurally_zero: tuple[str, ...] = ()
    unexcited: tuple[str, ...] = ()
    held: np.ndarray | None = None
    mechanics_only: bool = False
    electrics_from_file: np.ndarray | None = None
    declared_delta: np.ndarray | None = None
    dead: tuple[str, ...] = ()
    effort_scale: np.ndarray | None = None
    warnings: tuple[str, ...] = ()
    holdout: list | None = None
    base: Any = field(default=None, repr=False)
    base_fit: Any = field(default=None, repr=False)
    extra_terms: tuple[np.ndarray, ...] = ()

    @property
    def n(self) -> int:
        return len(self.joint_names)

    @property
    def KN_ideal(self) -> np.ndarray:
        """K_N ≈ K̂_e (n,) [N·m/A]: the ideal motor's torque constant in SI units (losses make
        the real one smaller): the only torque scale the logs hold."""
        return self.Ke.copy()

    def confidence_interval(self, k: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """α̂_ak ∓ k·σ (default k = ``settings.confidence``), each (Σm_i,)."""
        k = self.settings.confidence if k is None else float(k)
        half = k * self.alpha_ak_std
        return self.alpha_ak - half, self.alpha_ak + half

    def box_k(self) -> float:
        """k of Π's statistical half-width: ``settings.box_sigma``, or when None the
        simultaneous 95 % one, Φ⁻¹(1 − 0.025/p) over the p entries not held."""
        if self.settings.box_sigma is not None:
            return float(self.settings.box_sigma)
        from scipy.stats import norm

        p = int(self.alpha_ak.size if self.held is None else np.sum(~self.held))
        return float(norm.ppf(1.0 - 0.025 / max(p, 1)))

    def projection_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Π = [θ_min, θ_max] of eq. (11) about α̂_ak: half-width k·σ (:meth:`box_k`:
        simultaneous 95 %) + box_margin·|α̂| (model error) + box_floor × the row block's max|α̂|; a
        held entry (:attr:`held`: structurally zero or unexcited, α̂ its nominal value) has
        the nominal model's box, held_margin·|α̂| + held_floor × the row block's max|α̂|
        (zero_floor for a structurally zero one)."""
        s = self.settings
        floor = np.zeros_like(self.alpha_ak)
        row_max = np.zeros_like(self.alpha_ak)
        for sl in self.row_slices:
            row_max[sl] = float(np.max(np.abs(self.alpha_ak[sl]), initial=0.0))
        floor = s.box_floor * row_max
        half = self.box_k() * self.alpha_ak_std + s.box_margin * np.abs(self.alpha_ak) + floor
        if self.held is not None and self.held.any():
            zero = np.isin(np.asarray(self.parameter_names), list(self.structurally_zero))
            nominal = (
                s.held_margin * np.abs(self.alpha_ak)
                + np.where(zero, s.zero_floor, s.held_floor) * row_max
            )
            half = np.where(self.held, nominal, half)
        return self.alpha_ak - half, self.alpha_ak + half

    def delta(self) -> np.ndarray:
        """(δ1 [H], δ2 [Ω], δ3 [V·s/rad]) of eq. (16) about the estimates L̂, R̂, K̂_e:
        max over joints of delta_sigma·σ + delta_margin·|θ̂|; a joint whose electrics are the
        actuator file's (:attr:`electrics_from_file`) counts with the file's declared δ."""
        s = self.settings
        values = np.column_stack([self.L, self.R, self.Ke])
        bound = s.delta_sigma * self.electrical_std + s.delta_margin * np.abs(values)
        if self.electrics_from_file is not None and self.declared_delta is not None:
            bound[self.electrics_from_file] = self.declared_delta
        return bound.max(axis=0)

    def actuators(self, nominal):
        """An :class:`~rledctl.model.actuators.ActuatorSet` whose nominal L0, R0, Ke0 are the
        estimates and whose δ is :meth:`delta`; K_N0, J0, limits and the true values (the
        plant's, for simulation) are those of ``nominal``."""
        return replace(nominal, L0=self.L, R0=self.R, Ke0=self.Ke, delta=self.delta())

    def gains(self, declared_delta=None) -> dict[str, Any]:
        """The controller's start from the estimate as HybridGains fields: ``alpha_hat0``,
        ``theta_min``, ``theta_max`` (:meth:`projection_box`) and ``delta_hat0``.

        δ̂(0) = max(δ, ``declared_delta``) per component: δ̂ of eqs. (18)–(20) estimates
        δ̌ = (δ1, δ2, δ3 + ζ) (the proof's eq. (33)), i.e. the relay must also dominate
        what the law's feed-forward leaves out (L·dI_d/dt beyond L0·İ_p, K_e·q̃̇, the
        sampled relay's own error, the noise) — which the electrical estimate does not
        bound. So identification raises δ̂(0) where the estimate's error bound exceeds the
        declared δ (the input actuator file's) and never lowers it below that.
        """
        lo, hi = self.projection_box()
        delta = self.delta()
        if declared_delta is not None:
            delta = np.maximum(delta, np.asarray(declared_delta, float))
        return {
            "alpha_hat0": self.alpha_ak.tolist(),
            "theta_min": lo.tolist(),
            "theta_max": hi.tolist(),
            "delta_hat0": delta.tolist(),
        }

    def friction_start(self, regressor, declared_delta=None) -> tuple[dict, dict]:
        """The controller's start with the friction estimate: (``controller.friction``,
        the HybridGains fields) for ``regressor``'s friction regressor with viscous and
        Coulomb columns (:meth:`~rledctl.symbolic.regressor.AugmentedRegressor.with_friction`):
        α̂(0)'s rigid-body entries and Π as :meth:`gains`, its friction entries b/K_N and c/K_N
        as estimated, with Π = estimate ∓ (box_sigma·σ + box_margin·|estimate| + box_floor ×
        the row block's max|α̂|), never below 0; ``controller.friction``'s nominal values are
        the estimates × K_N0 [N·m·s/rad, N·m] (what ``gains: auto`` believes)."""
        terms = ("viscous", "coulomb")
        reg = (regressor.base or regressor).with_friction(terms)
        base = self.gains(declared_delta)
        s = self.settings
        p = reg.m_total
        alpha, lo, hi = np.zeros(p), np.zeros(p), np.zeros(p)
        rigid = reg.rigid_index()
        alpha[rigid] = base["alpha_hat0"]
        lo[rigid], hi[rigid] = base["theta_min"], base["theta_max"]
        for term, est, std in (
            ("viscous", self.viscous, self.viscous_std),
            ("coulomb", self.coulomb, self.coulomb_std),
        ):
            idx = reg.friction_index(term)
            floor = np.array(
                [
                    s.box_floor * float(np.max(np.abs(self.alpha_ak[sl]), initial=0.0))
                    for sl in self.row_slices
                ]
            )
            half = self.box_k() * std + s.box_margin * np.abs(est) + floor
            alpha[idx] = np.maximum(est, 0.0)
            lo[idx] = np.maximum(est - half, 0.0)
            hi[idx] = np.maximum(est + half, alpha[idx])
        gains = {
            **base,
            "alpha_hat0": alpha.tolist(),
            "theta_min": lo.tolist(),
            "theta_max": hi.tolist(),
        }
        return {"terms": list(terms)}, gains

    def to_dict(self) -> dict[str, Any]:
        """JSON-able record (every estimate with its σ; the settings and cutoffs)."""
        from dataclasses import asdict

        lo, hi = self.projection_box()
        ci_lo, ci_hi = self.confidence_interval()
        params = [
            {
                "name": name,
                "estimate": float(self.alpha_ak[j]),
                "std": float(self.alpha_ak_std[j]),
                "relative_std": _relative(self.alpha_ak_std[j], self.alpha_ak[j]),
                "ci": [float(ci_lo[j]), float(ci_hi[j])],
                "theta_min": float(lo[j]),
                "theta_max": float(hi[j]),
                "poorly_excited": name in self.poorly_excited,
                "held_at_nominal": bool(self.held is not None and self.held[j]),
            }
            for j, name in enumerate(self.parameter_names)
        ]
        joints = []
        for i, name in enumerate(self.joint_names):
            joints.append(
                {
                    "joint": name,
                    **{
                        k: {
                            "estimate": float(getattr(self, k)[i]),
                            "std": float(self.electrical_std[i, c]),
                            "unit": ELECTRICAL[k],
                        }
                        for c, k in enumerate(ELECTRICAL)
                    },
                    "viscous_over_KN": {
                        "estimate": float(self.viscous[i]),
                        "std": float(self.viscous_std[i]),
                        "unit": "A·s/rad",
                    },
                    "coulomb_over_KN": {
                        "estimate": float(self.coulomb[i]),
                        "std": float(self.coulomb_std[i]),
                        "unit": "A",
                    },
                    "KN_ideal": float(self.KN_ideal[i]),
                    "current_noise_A": float(self.current_noise[i]),
                    "voltage_noise_V": float(self.voltage_noise[i]),
                }
            )
        return {
            "robot": self.robot,
            "logs": list(self.logs),
            "settings": asdict(self.settings),
            "cutoffs_Hz": self.cutoffs,
            "samples": self.samples,
            "delta": dict(zip(ELECTRICAL, self.delta().tolist(), strict=True)),
            "joints": joints,
            "alpha_ak": params,
            "poorly_excited": list(self.poorly_excited),
            "structurally_weak": list(self.structurally_weak),
            "structurally_zero": list(self.structurally_zero),
            "unexcited": list(self.unexcited),
            "mechanics_only": self.mechanics_only,
            "electrics_from_file": [
                j for j, f in zip(self.joint_names, self.electrics_from_file, strict=True) if f
            ]
            if self.electrics_from_file is not None
            else [],
            "dead_effort_channels": list(self.dead),
            "effort_scale": None if self.effort_scale is None else self.effort_scale.tolist(),
            "warnings": list(self.warnings),
            "holdout": None if self.holdout is None else [v.to_dict() for v in self.holdout],
            "consistent": self.consistent,
            "base_parameters": self._base_record(),
            # per joint, its extra columns' coefficients [current domain] (coupled drive,
            # offset, static friction)
            "extra_terms": {
                j: t.tolist() for j, t in zip(self.joint_names, self.extra_terms, strict=True)
            }
            if self.extra_terms
            else None,
        }

    def _base_record(self) -> dict[str, Any] | None:
        if self.base is None or self.base_fit is None:
            return None
        fit = self.base_fit
        sd = fit.beta_std
        return {
            "count": int(self.base.r),
            "per_row_count": int(self.alpha_ak.size),
            "unidentifiable": list(self.base.unidentifiable),
            "unexcited": list(fit.unexcited),
            "prior_weight": fit.prior_weight,
            "cross_validation": fit.cv,
            "covariance_segments": fit.segments,
            "parameters": [
                {
                    "name": name,
                    "estimate": float(fit.beta[k]),
                    "std": float(sd[k]),
                    "cad": float(fit.beta_cad[k]),
                    "held_at_cad": bool(fit.held[k]),
                }
                for k, name in enumerate(self.base.names)
            ],
            "torque_constant_ratio": [
                {"joint": j, "KN0_over_KN": float(g), "std_log": float(e)}
                for j, g, e in zip(self.joint_names, fit.gain, fit.gain_std, strict=True)
            ],
            # a coupled drive's motor, one set for its two rows (torque domain, joint b's side)
            "shared_parameters": [
                {
                    "name": name,
                    "estimate": float(v),
                    "std": float(e),
                    "unit": COUPLED_UNITS[name.split("[", 1)[0]],
                    "held_at_zero": bool(h),
                }
                for name, v, e, h in zip(
                    fit.shared_names,
                    () if fit.shared is None else fit.shared,
                    () if fit.shared is None else fit.shared_std,
                    () if fit.shared is None else fit.shared_held,
                    strict=True,
                )
            ],
        }


def identify(
    logs,
    robot,
    actuators_nominal,
    *,
    regressor=None,
    settings: IdentifySettings | None = None,
    consistent: bool = False,
    prior_robot=None,
    mechanics_only: bool = False,
) -> Identification:
    """Identify the electrics, α_ak and friction of an RLED arm from logs (module docstring).

    Args:
        logs: one or more :class:`~rledctl.logs.joint_log.JointLog` (validated, uniform stamps).
        robot: the :class:`~rledctl.model.robot.RobotModel` (its kinematics are trusted).
        actuators_nominal: the :class:`~rledctl.model.actuators.ActuatorSet` of the nominal
            motors: R0/L0 set the electrical filter, K_N0 scales the reported friction.
        regressor: the robot's :class:`~rledctl.symbolic.regressor.AugmentedRegressor`
            (derived if None; a law's friction regressor stands for its rigid-body base).
        settings: :class:`IdentifySettings` (defaults if None).
        mechanics_only: identify from q (q̇ where logged) and the effort alone, no voltages:
            L, R, K_e are then the actuator file's nominal values with δ its declared
            tolerances (a log without voltages is refused otherwise).
        consistent: also compute the physically consistent estimate (per-link
            pseudo-inertia ⪰ 0, regularised toward ``prior_robot``'s CAD values; needs cvxpy):
            α̂ is then that estimate's α_ak.
        prior_robot: the CAD model of the consistent estimate's regularisation (default
            ``robot``).

    Returns:
        The :class:`Identification`.

    Raises:
        ConfigError: a log of other joints, too short after trimming, or one that does not
            excite some parameter combination (naming them).
    """
    from threadpoolctl import threadpool_limits

    # small dense problems: BLAS threads on a shared machine only add contention
    with threadpool_limits(limits=1):
        return _identify(
            logs,
            robot,
            actuators_nominal,
            regressor,
            settings,
            consistent,
            prior_robot,
            mechanics_only,
        )


def _identify(
    logs, robot, actuators_nominal, regressor, settings, consistent, prior_robot, mechanics_only
):
    from rledctl.symbolic.regressor import derive_regressor

    settings = settings or IdentifySettings()
    logs = [logs] if not isinstance(logs, (list, tuple)) else list(logs)
    if not logs:
        raise ConfigError("identify: no log given")
    for log in logs:
        if tuple(log.joint_names) != tuple(robot.joint_names):
            raise ConfigError(
                f"{log.source}: joints {', '.join(log.joint_names)} are not {robot.name}'s "
                f"({', '.join(robot.joint_names)})"
            )
        if not log.uniform:
            raise ConfigError(f"{log.source}: irregular stamps: resample it first")
        if not mechanics_only and log.u is None:
            raise ConfigError(
                f"{log.source}: no voltages in the log: the electrics of eq. (2) need them "
                "(identify the mechanics alone: mechanics_only=True, --mechanics-only)"
            )
    if regressor is None:
        regressor = derive_regressor(robot)
    regressor = regressor.base or regressor  # the rigid body: friction has its own columns here
    n = robot.n
    joints = robot.joint_names
    fs = min(1.0 / log.Ts for log in logs)
    f_e = settings.electrical_cutoff
    if f_e is None:
        f_e = float(min(fs / 20.0, 50.0))
    f_q = settings.mechanical_cutoff
    if f_q is None:
        f_m = max(_motion_band(log) for log in logs)
        f_q = float(np.clip(20.0 * f_m, 10.0, fs / 20.0))
    for name, f in (("electrical", f_e), ("mechanical", f_q)):
        if f >= 0.5 * fs:
            raise ConfigError(
                f"identify: {name} cut-off {f:g} Hz is not below the log's Nyquist {fs / 2:g} Hz"
            )
    # a joint's effort channel counts in the logs where it is alive (logs/conditioning.py)
    alive = [[j not in log.dead for log in logs] for j in joints]
    dead = tuple(j for j, a in zip(joints, alive, strict=True) if not any(a))
    names = regressor.parameter_names
    where = ", ".join(log.source for log in logs)
    eps = np.full(n, float(settings.coulomb_smoothing))
    for log in logs:
        if log.v is None and settings.coulomb_noise_factor > 0:
            eps = np.maximum(eps, settings.coulomb_noise_factor * velocity_noise(log, f_q))
    motors = (actuators_nominal.L0, actuators_nominal.R0)
    mech = [
        _mechanical_rows(log, regressor, f_q, settings, True, eps=eps, motors=motors)
        for log in logs
    ]
    warnings: list[str] = []
    # on the fitted samples only: the held-out end (settings.holdout) is not looked at
    fitted = [_holdout_split(m[2], settings, f_q)[0] for m in mech]
    lags = np.full(n, float(settings.effort_lag))
    search = settings.fit_effort_lag and settings.max_effort_lag > 0
    if search or np.any(lags):  # the effort at any shift (_effort_series), once per log
        series = [_effort_series(log, f_q, settings, motors) for log in logs]
    if search:
        lags = _effort_lags(series, mech, fitted, alive, settings, [log.Ts for log in logs],
                            warnings)  # fmt: skip
    if np.any(lags) and settings.fit_coulomb_smoothing:  # the ε search sees the lag's effort
        mech = [(m[0], ser(lags), m[2]) for m, ser in zip(mech, series, strict=True)]
    static = np.zeros(n)  # each joint's static-friction column's ε (0: none)
    floor = eps
    if settings.fit_coulomb_smoothing:
        single: dict[int, np.ndarray] = {}
        eps = _coulomb_smoothing_fit(
            logs, mech, regressor, f_q, settings, eps, fitted, residuals=single
        )
        if settings.static_friction:
            static = np.where(eps > settings.static_friction_ratio * floor, floor, 0.0)
        if np.any(static):  # the smooth part's ε again, beside the sharp part
            both: dict[int, np.ndarray] = {}
            again = _coulomb_smoothing_fit(
                logs, mech, regressor, f_q, settings, floor, fitted, static=static, residuals=both
            )
            keep = (again > settings.static_friction_ratio * floor) & np.array(
                [
                    i in both
                    and _significance(single[i], both[i]) > settings.static_friction_significance
                    for i in range(n)
                ]
            )
            eps = np.where(keep, again, eps)
            static = np.where(keep, static, 0.0)
    if settings.fit_coulomb_smoothing or np.any(lags):
        mech = [
            _mechanical_rows(
                log,
                regressor,
                f_q,
                settings,
                True,
                eps=eps,
                motors=motors,
                lag=lags,
                static=static,
            )  # fmt: skip
            for log in logs
        ]
    cutoffs_eps = eps.tolist()
    holdout = [_holdout_split(m[2], settings, f_q) for m in mech]
    # the joints whose Coulomb ε the search chose (off its floor; no static column beside it):
    # ε is then a parameter of the fit like the others, and the columns' sensitivity to it,
    # ∂/∂ln ε of the filtered tanh(q̇/ε), carries its uncertainty into the whole-arm
    # covariance (with ε taken as known, the lift_arm's friction spread 1.4× its σ)
    searched = (eps > floor * math.exp(2e-3)) & ~(static > 0)
    chains = [_velocity_chain(log, f_q, settings) for log in logs] if searched.any() else []
    eps_columns: dict[int, tuple[np.ndarray, float]] = {}
    # what ln ε is known to before the log: the search's interval (_coulomb_smoothing_fit),
    # uniform, σ = its width/√12. Without it a Coulomb coefficient near 0 left ε free to take
    # its column's direction out of the others' information (the σ of the two-link arm's
    # entries up to 8 % larger where the plant has no Coulomb friction)
    eps_prior_sd = np.zeros(n)
    for i in np.flatnonzero(searched):
        top = _eps_search_top(chains, i, floor[i])
        eps_prior_sd[i] = math.log(top / floor[i]) / math.sqrt(12.0)

    # ---- electrics per joint: R, K_e from the band of the motion, L from the whole band;
    # from the actuator file (δ its declared tolerances) without voltages or current
    L0 = np.asarray(actuators_nominal.L0, float)
    from_file = np.array([mechanics_only or not any(a) for a in alive])
    el_est = np.column_stack([actuators_nominal.L0, actuators_nominal.R0, actuators_nominal.Ke0])
    el_est = np.asarray(el_est, float).copy()
    declared = np.asarray(actuators_nominal.delta, float)
    el_cov = np.zeros((n, 3, 3))
    for i in range(n):
        el_cov[i] = np.diag((declared / settings.delta_sigma) ** 2)
    el_noise = np.full(n, np.nan)
    if not from_file.all():
        electrical = [_electrical_rows(log, f_e, settings) for log in logs]
    for i in np.flatnonzero(~from_file):
        use = [k for k, a in enumerate(alive[i]) if a]
        col_names = tuple(f"{k}[{joints[i]}]" for k in ELECTRICAL)
        el_est[i], el_cov[i], el_noise[i] = _electrics(
            [electrical[k][0][i] for k in use],
            [electrical[k][1][i] for k in use],
            [_current_series(logs[k], i) for k in use],
            float(L0[i]),
            col_names,
            settings,
            where,
        )

    # ---- mechanics: one WLS per row of Φa, its effort checked against the nominal model
    prior = regressor.alpha_ak(prior_robot or robot, actuators_nominal.nominal())
    reference = _random_state_columns(regressor, robot, settings)
    rows = []
    effort_scale = np.full(n, np.nan)
    extra_data: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    # a coupled drive's rows for the fits that share the motor's coefficients (RowFit.shared)
    drives = settings.coupled_drives(joints)
    drive_of = {i: d for d, (a, b, _) in enumerate(drives) for i in (a, b)}
    for i, sl in enumerate(regressor.row_slices):
        j = joints[i]
        col_names = (*names[sl], f"viscous[{j}]", f"coulomb[{j}]")
        row_prior = np.concatenate([prior[sl], [0.0, 0.0]])
        use = [k for k, a in enumerate(alive[i]) if a]
        if not use:  # a dead channel everywhere: the row is not fitted, held at the prior
            rows.append(_held_row(col_names, row_prior, settings))
            continue
        X = np.vstack([mech[k][0][i][holdout[k][0]] for k in use])
        y = np.concatenate([mech[k][1][i][holdout[k][0]] for k in use])
        p = len(col_names)
        if searched[i]:
            # its derivative in ln ε, with the columns the row's fit projects out (the
            # offset alone for a coupled drive's row, whose motor columns are shared)
            d_eps = np.concatenate(
                [chains[k][1](i, float(eps[i]), derivative=True)[holdout[k][0]] for k in use]
            )
            taken_out = X[:, p + 3 * (i in drive_of) :]
            if taken_out.shape[1]:
                d_eps = d_eps - taken_out @ np.linalg.lstsq(taken_out, d_eps, rcond=None)[0]
            eps_columns[i] = (d_eps, eps_prior_sd[i])
        if X.shape[1] > p:  # the extra columns (coupled drive, offset): projected out (FWL)
            extra_data[i] = (X, y)
            shared = None
            if i in drive_of:  # (X, the shared columns, y), the offset alone projected out
                O = X[:, p + 3 :]
                W = np.column_stack([X[:, : p + 3], y])
                if O.shape[1]:
                    W = W - O @ np.linalg.lstsq(O, W, rcond=None)[0]
                S = np.zeros((W.shape[0], 3 * len(drives)))
                S[:, 3 * drive_of[i] : 3 * drive_of[i] + 3] = W[:, p : p + 3]
                shared = (W[:, :p], S, W[:, -1])
            E = X[:, p:]
            X, y = X[:, :p], y
            X = X - E @ np.linalg.lstsq(E, X, rcond=None)[0]
            y = y - E @ np.linalg.lstsq(E, y, rcond=None)[0]
        effort_scale[i] = _effort_scale(X, y, row_prior, j, where, warnings)
        fit = _fit(
            X,
            y,
            col_names,
            settings,
            where,
            "the mechanics (1)",
            prior=row_prior,
            reference=reference[i],
        )
        rows.append(fit if i not in drive_of else replace(fit, shared=shared))
    _refuse_wrong_units(effort_scale, robot.joint_types, joints, where)
    structural = tuple(name for fit in rows for name in fit.structural)
    base = base_fit = None
    whiten_used = 0
    if settings.whole_arm:
        whiten = settings.whiten
        if whiten is None:
            rounding = _rounding_share(
                logs, regressor, f_q, settings, eps, motors, prior,
                np.array([r.residual_std for r in rows]), mech,
            )  # fmt: skip
            whiten = 32 if np.max(rounding) >= WHITEN_ROUNDING_SHARE else 0
        whiten_used = whiten
        base, base_fit = _whole_arm(
            rows,
            regressor,
            prior_robot or robot,
            actuators_nominal,
            mech,
            holdout,
            alive,
            settings,
            whiten,
            eps_columns,
        )
    m_total = regressor.m_total
    alpha, cov = np.zeros(m_total), np.zeros((m_total, m_total))
    held = np.zeros(m_total, bool)
    visc, visc_sd, coul, coul_sd = (np.zeros(n) for _ in range(4))
    poor: list[str] = []
    unexcited = [name for fit in rows for name in fit.unexcited]
    mapped = np.zeros(m_total, bool)  # the entries the whole-arm map gives
    if base_fit is not None:
        # whole arm: an entry is unexcited when it is a map of held β's alone
        unexcited = []
    for i, (sl, fit) in enumerate(zip(regressor.row_slices, rows, strict=True)):
        m = sl.stop - sl.start
        alpha[sl] = fit.estimate[:m]
        cov[sl, sl] = fit.covariance[:m, :m]
        if fit.held is not None:
            held[sl] = fit.held[:m]
        sd = fit.std
        visc[i], coul[i] = fit.estimate[m], fit.estimate[m + 1]
        visc_sd[i], coul_sd[i] = sd[m], sd[m + 1]
        if base_fit is not None and joints[i] not in dead:
            # the whole-arm set: α_ak the map of β̂, friction from the same fit; the
            # structurally zero entries stay at the nominal value, and so do those that only
            # held β's make up (the log excites none of them)
            zero = _zero_mask(fit)[:m]
            T = np.abs(base.T[sl]) > 0
            only_held = ~zero & ~np.any(T[:, ~base_fit.held], axis=1)
            held[sl] = zero | only_held
            mapped[sl] = ~zero
            unexcited += [fit.names[k] for k in np.flatnonzero(only_held)]
            fit = replace(fit, held=np.concatenate([held[sl], [False, False]]))
            keep = ~zero
            idx = np.arange(sl.start, sl.stop)[keep]
            alpha[idx] = base_fit.alpha_ak[idx]
            visc[i], coul[i] = base_fit.friction[i]
            visc_sd[i], coul_sd[i] = base_fit.friction_std[i]
            sd = np.concatenate([np.zeros(m), [visc_sd[i], coul_sd[i]]])
            sd[:m][keep] = np.sqrt(np.maximum(np.diag(base_fit.alpha_ak_covariance)[idx], 0.0))
            sd[:m][~keep] = fit.std[:m][~keep]
            fit_est = np.concatenate([alpha[sl], [visc[i], coul[i]]])
        else:
            fit_est = fit.estimate
        if joints[i] in dead:
            continue
        floor = 1e-3 * fit.target_rms / np.maximum(fit.column_rms, 1e-300)
        rel = sd / np.maximum(np.abs(fit_est), floor)
        if fit.held is not None:
            rel = np.where(fit.held, 0.0, rel)  # named as held, not as poorly excited
        poor += [fit.names[k] for k in np.flatnonzero(rel > settings.poor_threshold)]
    if base_fit is not None and base_fit.shared_held is not None:
        for name in np.asarray(base_fit.shared_names)[base_fit.shared_held]:
            warnings.append(
                f"{name}: its columns are the rigid body's on this log (a coupled motor's cross "
                "inertia beside a link inertia of the same shape, as two parallel axes give): "
                "held at 0, its effect in the base parameters"
            )
    for j in dead:
        warnings.append(
            f"joint '{j}': its effort channel is dead (mostly exact zeros): its row is not "
            "identified, α̂ and Π are the nominal model's"
        )
    current_noise = np.array([r.residual_std for r in rows])
    if base_fit is not None:
        est = mapped  # not structurally zero, not a dead channel's row
        whole = np.diag(np.diag(cov))
        whole[np.ix_(est, est)] = base_fit.alpha_ak_covariance[np.ix_(est, est)]
        cov = whole
        current_noise = np.where([j in dead for j in joints], current_noise, base_fit.residual_std)
    ident = Identification(
        robot=robot.name,
        joint_names=tuple(joints),
        parameter_names=tuple(names),
        row_slices=tuple(regressor.row_slices),
        alpha_ak=alpha,
        alpha_ak_std=np.sqrt(np.maximum(np.diag(cov), 0.0)),
        alpha_ak_covariance=cov,
        viscous=visc,
        viscous_std=visc_sd,
        coulomb=coul,
        coulomb_std=coul_sd,
        L=el_est[:, 0].copy(),
        R=el_est[:, 1].copy(),
        Ke=el_est[:, 2].copy(),
        electrical_std=np.sqrt(np.maximum(np.diagonal(el_cov, axis1=1, axis2=2), 0.0)),
        electrical_covariance=el_cov,
        current_noise=current_noise,
        voltage_noise=el_noise,
        poorly_excited=tuple(poor),
        structurally_weak=structural,
        settings=settings,
        cutoffs={
            "electrical": f_e,
            "position": f_q,
            "parallel": f_q / 2.0,
            "coulomb_smoothing": cutoffs_eps,
            "coulomb_smoothing_std": (
                base_fit.coulomb_smoothing_std.tolist() if base_fit is not None else [0.0] * n
            ),
            "static_friction_smoothing": static.tolist(),
            "whitening_order": int(whiten_used),
            "effort_lag_s": lags.tolist(),
        },
        samples={
            "electrical": int(sum(e[1][0].size for e in electrical) if not from_file.all() else 0),
            "mechanical": int(max(r.samples for r in rows)),
        },
        logs=tuple(log.source for log in logs),
        rows=tuple(rows),
        structurally_zero=tuple(name for fit in rows for name in fit.zero),
        unexcited=tuple(unexcited),
        held=held,
        mechanics_only=bool(mechanics_only),
        electrics_from_file=from_file,
        declared_delta=declared.copy(),
        dead=dead,
        effort_scale=effort_scale,
        warnings=tuple(warnings),
        base=base,
        base_fit=base_fit,
    )
    for k, name in enumerate(ELECTRICAL):
        bad = np.flatnonzero(el_est[:, k] <= 0)
        if bad.size:
            j = joints[int(bad[0])]
            raise ConfigError(
                f"{where}: joint '{j}': the electrical fit gives {name} = "
                f"{el_est[bad[0], k]:.3g} {ELECTRICAL[name]} ≤ 0 (the log does not excite "
                "the electrics, or its u, I or q are not the same motor's)"
            )
    if consistent:
        from rledctl.studies.identify_consistent import consistent_estimate

        ident = consistent_estimate(ident, regressor, prior_robot or robot, actuators_nominal)
    if extra_data:
        # the extra columns' coefficients on the final estimate's residual (FWL: the fit's)
        # a row not fitted (a dead channel): its extra columns' coefficients are zero
        terms = [
            np.zeros(mech[0][0][i].shape[1] - (sl.stop - sl.start) - 2)
            for i, sl in enumerate(regressor.row_slices)
        ]
        motor = _coupled_terms(ident, drives, actuators_nominal)
        for i, (X, y) in extra_data.items():
            sl = regressor.row_slices[i]
            p = sl.stop - sl.start + 2
            est = np.concatenate([ident.alpha_ak[sl], [ident.viscous[i], ident.coulomb[i]]])
            if i in motor:  # the shared motor's, then the offset on what is left
                rest = y - X[:, :p] @ est - X[:, p : p + 3] @ motor[i]
                offset = np.linalg.lstsq(X[:, p + 3 :], rest, rcond=None)[0]
                terms[i] = np.concatenate([motor[i], offset])
                continue
            terms[i] = np.linalg.lstsq(X[:, p:], y - X[:, :p] @ est, rcond=None)[0]
        ident = replace(ident, extra_terms=tuple(terms))
    if settings.holdout > 0:
        checks = [
            _validation_of(ident, logs[k], regressor, actuators_nominal, (*mech[k], holdout[k][1]))
            for k in range(len(logs))
        ]
        held_out = [replace(v, source=f"{v.source} (held-out end)") for v in checks]
        ident = replace(ident, holdout=held_out)
    return ident


def _whole_arm(
    rows,
    regressor,
    prior_robot,
    actuators_nominal,
    mech,
    holdout,
    alive,
    settings,
    whiten=0,
    eps_columns=None,
):
    """The arm's base parameters and their whole-arm fit
    (:func:`~rledctl.studies.base_parameters.fit_base_parameters`) from the per-row fits'
    filtered regressions: each row weighted by its own residual σ (and whitened by an AR model
    of order ``whiten`` of its residual, when > 0), the entries the per-row absolute rank test
    held taken out at their nominal value, a dead channel's row left out; each coupled
    drive's motor (``settings.coupled``) one inertia, viscous and Coulomb shared by its two
    rows (``RowFit.shared``: those rows' regressions with the motor's columns);
    ``eps_columns`` {row: (its Coulomb column's derivative in ln ε on the row's samples, the
    σ of ln ε before the log)} for the joints whose ε was searched (their ε's uncertainty in
    the covariance)."""
    from rledctl.studies.base_parameters import base_parameters, fit_base_parameters
    from rledctl.symbolic.regressor import full_parameters

    base = base_parameters(regressor, settings.zero_tolerance)
    shared = any(fit.shared is not None for fit in rows)
    drives = settings.coupled_drives(regressor.robot.joint_names) if shared else ()
    nominal = actuators_nominal.nominal()
    beta_cad = base.of(full_parameters(prior_robot.model, np.asarray(nominal.J, float)))
    # each fitted sample's slot on its log's decimated clock (a run the lost samples' windows
    # cut out leaves its slots empty: not contiguous for the whitening's filters), one free
    # slot between logs: their samples are not contiguous in time
    slots = [_slots(m[2]) for m in mech]
    offsets = np.concatenate([[0], np.cumsum([s[-1] + 2 if s.size else 1 for s in slots])])
    offsets = offsets.astype(int)
    data = []
    for i, (sl, fit) in enumerate(zip(regressor.row_slices, rows, strict=True)):
        use = [k for k, a in enumerate(alive[i]) if a]
        if not use or fit.samples == 0:
            data.append(None)
            continue
        m = sl.stop - sl.start
        # only the structurally zero entries are taken out: an entry this row's log does not
        # tell from another (the xArm7's Izz[link2] group beside J[joint2], columns equal to
        # 3e-9) is a map of β's that the other rows and the prior tell; the whole-arm fit's
        # own excitation test holds what the stacked log does not excite
        free = ~_zero_mask(fit)[:m]
        row = {
            "X": fit.design,
            "y": fit.target,
            "key": np.concatenate([offsets[k] + slots[k][holdout[k][0]] for k in use]),
            "sigma": fit.residual_std,
            "free": free,
            "held_value": fit.estimate[:m][~free],
        }
        if fit.shared is not None:
            X, S, y = fit.shared
            row.update(X=X, y=y, shared=S)
        if eps_columns and i in eps_columns:
            row["eps_column"], row["eps_prior_sd"] = eps_columns[i]
        data.append(row)
    result = fit_base_parameters(
        data,
        base,
        regressor.row_slices,
        nominal.KN,
        beta_cad,
        tolerance=settings.zero_tolerance,
        gain_prior=settings.gain_prior,
        folds=settings.cv_folds,
        whiten=whiten,
        shared_names=coupled_names(regressor.robot.joint_names, drives),
    )
    return base, result


def coupled_names(joint_names, drives) -> tuple[str, ...]:
    """The names of the coupled drives' motor coefficients, three per drive (a, b, c) of
    :meth:`IdentifySettings.coupled_drives` (referred to joint b, s = c·q̇_a + q̇_b):
    ``coupled_inertia[a,b]`` [kg·m²], ``coupled_viscous[a,b]`` [N·m·s/rad],
    ``coupled_coulomb[a,b]`` [N·m]."""
    return tuple(
        f"coupled_{kind}[{joint_names[a]},{joint_names[b]}]"
        for a, b, _ in drives
        for kind in ("inertia", "viscous", "coulomb")
    )


def _coupled_terms(ident, drives, actuators_nominal) -> dict[int, np.ndarray]:
    """Row → the current-domain coefficients (3,) of its coupled drive's columns from the
    shared motor coefficients e of the whole-arm fit (or of the consistent estimate, when
    there is one): k̂_i e / K_N0,i on both rows; {} without a fit of them."""
    fit = ident.base_fit
    if fit is None or fit.shared is None or not fit.shared.size:
        return {}
    shared = fit.shared
    if ident.consistent is not None and ident.consistent.get("shared"):
        shared = np.asarray(ident.consistent["shared"], float)
    KN0 = np.asarray(actuators_nominal.KN0, float)
    out = {}
    for d, (a, b, _) in enumerate(drives):
        e = shared[3 * d : 3 * d + 3]
        for i in (a, b):
            if ident.joint_names[i] not in ident.dead:
                out[i] = fit.gain[i] * e / KN0[i]
    return out


def _zero_mask(fit: RowFit) -> np.ndarray:
    """(p,) bool: the row's columns removed as structurally zero (on random states)."""
    zero = set(fit.zero)
    return np.array([name in zero for name in fit.names], bool)


def _held_row(names, prior, settings) -> RowFit:
    """A row that is not fitted (its effort channel is dead): the prior, σ its uncertainty."""
    p = len(names)
    return RowFit(
        names=tuple(names),
        estimate=np.asarray(prior, float).copy(),
        covariance=np.diag((settings.prior_uncertainty * np.abs(prior)) ** 2),
        residual_std=math.nan,
        column_rms=np.zeros(p),
        target_rms=0.0,
        samples=0,
        design=np.zeros((0, p)),
        target=np.zeros(0),
        held=np.ones(p, bool),
    )


def _refuse_wrong_units(effort_scale: np.ndarray, joint_types, joints, where: str) -> None:
    """The effort scale k (:func:`_effort_scale`) of every revolute joint an order of magnitude
    off 1 (below 1/:data:`UNIT_SCALE` or above it): a unit is wrong, not the model — positions
    in degrees whose motion stays inside the limits (so the reader's checks pass: the
    nominal model then predicts 57× the inertial and 57²× the centripetal effort; k = 0.006 /
    0.002 on the two-link arm, and before this an estimate and Π far from the truth were
    written behind two warnings), a motor-side effort (k ≈ 1/gear ratio), a torque declared
    as a current or the reverse (k ≈ K_N0^±1). One ConfigError; one joint alone off stays a
    warning (a prismatic lift whose effort is a force offset has k = 0.005)."""
    revolute = [
        (j, k)
        for j, k, kind in zip(joints, effort_scale, joint_types, strict=True)
        if kind != "prismatic" and np.isfinite(k)
    ]
    k = np.array([x for _, x in revolute])
    if not k.size or not (np.all(np.abs(k) < 1 / UNIT_SCALE) or np.all(k > UNIT_SCALE)):
        return
    named = ", ".join(f"{j} {x:.3g}" for j, x in revolute)
    raise ConfigError(
        f"{where}: the logged effort is {'under 1/' if k[0] < 1 else 'over '}{UNIT_SCALE:g}× "
        f"what the nominal model predicts on every revolute joint ({named}): a wrong unit — "
        "positions in degrees (q must be in rad)? a motor-side effort (× the gear ratio)? a "
        "torque declared as a current or the reverse (--effort)?"
    )


def _effort_scale(X, y, prior, joint: str, where: str, warnings: list[str]) -> float:
    """The logged effort of one row against the nominal model's: k of y ≈ k·(Φa,i α_nom) +
    b q̇ + c tanh(q̇/ε) (least squares on the filtered row). A k clearly negative (k/σ_k < −5)
    where the nominal model's shape explains at least half of the effort beyond friction is
    a sign flipped: ConfigError; outside [0.5, 2]: a warning (a wrong scale or unit)."""
    m = X.shape[1] - 2
    nominal = X[:, :m] @ prior[:m]
    A = np.column_stack([nominal, X[:, m:]])
    if not np.any(nominal):
        return math.nan
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = y - A @ coef
    dof = max(y.size - A.shape[1], 1)
    G = np.linalg.pinv(A.T @ A)
    sd = math.sqrt(max(float(r @ r) / dof * G[0, 0], 0.0))
    k = float(coef[0])
    # how much of the effort (beyond friction) the nominal model's shape explains: a flipped
    # sign is a clear negative copy of it; a payload the model does not know can make the
    # fitted k negative on a joint it barely loads (the panda's wrist with 3 kg off its axis:
    # k = −0.69 explaining little), which is a warning, not a refusal
    fr = np.linalg.lstsq(A[:, 1:], y, rcond=None)[0]
    rss_friction = float(np.sum((y - A[:, 1:] @ fr) ** 2))
    explained = 1.0 - float(r @ r) / max(rss_friction, 1e-300)
    if k < 0 and k < -5.0 * sd and explained >= 0.5:
        raise ConfigError(
            f"{where}: joint '{joint}': the logged effort is {k:.3g}× what the nominal model "
            "predicts (negative: its sign is flipped? declare it in the effort's scale, "
            "--effort KIND*s1,s2,... with -1 for that joint)"
        )
    if not 0.5 <= k <= 2.0:
        warnings.append(
            f"joint '{joint}': the logged effort is {k:.3g}× what the nominal model predicts "
            "(a wrong scale or unit? expected about 1)"
        )
    return k


def _holdout_split(t: np.ndarray, settings, f_q: float) -> tuple[np.ndarray, np.ndarray]:
    """The decimated samples (indices) of one log that are fitted, and those held out for
    validation: the last ``holdout`` share of the log, less a guard of 3 time constants of
    the parallel filter between the two."""
    N = t.size
    if settings.holdout <= 0:
        return np.arange(N), np.zeros(0, int)
    dt = float(np.median(np.diff(t))) if N > 1 else 1.0
    start = int(round((1.0 - settings.holdout) * N))
    guard = int(math.ceil(3.0 / (0.5 * f_q) / dt))
    return np.arange(max(start - guard, 0)), np.arange(min(start, N), N)


@dataclass(eq=False)
class Validation:
    """Prediction of a log by an identification (:func:`validate_identification`).

    Attributes:
        source: the log; ``t`` (N,) [s] the decimated times compared.
        current_measured, current_predicted: (N, n) filtered I and Φa α̂_ak + friction [A].
        voltage_measured, voltage_predicted: (M, n) filtered u and L̂İ + R̂I + K̂_e q̇ [V]
            (empty without voltages).
        current_rms, voltage_rms: (n,) RMS of the prediction errors [A], [V] over the
            samples where the arm moves (``moving``); NaN for a dead channel (not scored)
            or without voltages.
        current_noise: (n,) the identification's residual σ (the noise floor it reached).
        KN: (n,) the K_N0 the torques are shown with [N·m/A].
        moving: (N,) bool, the samples scored: some joint faster than 5 % of its peak |q̇|.
        noise_floor: (n,) [A] the identification's floor: the fit's own residual σ on the
            samples it fitted (RSS/(N − p): the effort's noise in that band when the model
            class holds) — the floor of the *identification* log. On another trajectory the
            noise differs (the encoder's rounding through q̈ grows with the speed): the truth
            itself leaves up to 1.6× that on a validation log. (The effort's own
            high-frequency level is no estimate in closed loop: the current a dither or a relay
            drives moves the arm, and the fit explains it.)
        measured_rms: (n,) RMS of the measured (filtered) effort over the moving samples [A].
        log_floor: (n,) [A] the floor of *this* log: its moving samples' rows refitted by least
            squares on their own columns (the per-row class, RSS/(N − rank),
            :func:`_refit_floor`) — what the true parameters leave on this log when the model
            class holds, estimated without them; a prediction at ≈ 1× it is at the noise.
            NaN for a dead channel or too few samples.
    """

    source: str
    t: np.ndarray
    current_measured: np.ndarray
    current_predicted: np.ndarray
    voltage_measured: np.ndarray
    voltage_predicted: np.ndarray
    current_rms: np.ndarray
    voltage_rms: np.ndarray
    current_noise: np.ndarray
    KN: np.ndarray
    moving: np.ndarray | None = None
    noise_floor: np.ndarray | None = None
    measured_rms: np.ndarray | None = None
    log_floor: np.ndarray | None = None

    @property
    def torque_rms(self) -> np.ndarray:
        """RMS of the torque prediction error K_N0·(I − Î) (n,) [N·m]."""
        return self.current_rms * self.KN

    @property
    def normalised_rms(self) -> np.ndarray:
        """RMS of the error over the RMS of the measured effort (n,) (moving samples)."""
        return self.current_rms / np.maximum(self.measured_rms, 1e-300)

    @property
    def normalised_floor(self) -> np.ndarray:
        """The noise floor over the RMS of the measured effort (n,)."""
        return self.noise_floor / np.maximum(self.measured_rms, 1e-300)

    def to_dict(self) -> dict[str, Any]:
        return {
            "log": self.source,
            "current_rms_A": self.current_rms.tolist(),
            "torque_rms_Nm": self.torque_rms.tolist(),
            "voltage_rms_V": self.voltage_rms.tolist(),
            "identification_noise_A": self.current_noise.tolist(),
            "ratio_to_noise": (self.current_rms / np.maximum(self.current_noise, 1e-300)).tolist(),
            "moving_samples": int(np.sum(self.moving)) if self.moving is not None else None,
            "noise_floor_A": None if self.noise_floor is None else self.noise_floor.tolist(),
            "normalised_rms": self.normalised_rms.tolist(),
            "normalised_noise_floor": self.normalised_floor.tolist(),
            "ratio_to_floor": (self.current_rms / np.maximum(self.noise_floor, 1e-300)).tolist(),
            "log_floor_A": None if self.log_floor is None else self.log_floor.tolist(),
            "ratio_to_log_floor": None
            if self.log_floor is None
            else (self.current_rms / np.maximum(self.log_floor, 1e-300)).tolist(),
        }


def validate_identification(ident: Identification, log, regressor, actuators_nominal) -> Validation:
    """Predict ``log``'s current (eq. (1) in the current domain with α̂_ak and the friction)
    and voltage (eq. (2) with L̂, R̂, K̂_e, when the log has voltages), through the same
    filters as the fit; the RMS of the errors per joint over the samples where the arm moves,
    against the identification's residual σ and the log's noise floor. A dead effort channel
    (``log.dead``) is not scored (NaN)."""
    regressor = regressor.base or regressor  # the rigid body, as identify fitted it
    eps = ident.cutoffs.get("coulomb_smoothing")
    motors = (actuators_nominal.L0, actuators_nominal.R0)
    lag = ident.cutoffs.get("effort_lag_s")  # the channels' lags: the same logger's
    rows = _mechanical_rows(
        log, regressor, ident.cutoffs["position"], ident.settings, True, eps=eps, motors=motors,
        lag=lag, static=ident.cutoffs.get("static_friction_smoothing"),
    )  # fmt: skip
    return _validation_of(ident, log, regressor, actuators_nominal, rows)


def _validation_of(ident, log, regressor, actuators_nominal, rows) -> Validation:
    """:func:`validate_identification` on the filtered rows (cols, target, t[, samples]) of
    ``log`` (``samples``: the indices scored, e.g. a held-out end)."""
    cols, target, t = rows[:3]
    sel = rows[3] if len(rows) > 3 else np.arange(t.size)
    s = ident.settings
    f_e = ident.cutoffs["electrical"]
    n = ident.n
    I_meas = np.column_stack(target)[sel]
    # the coupled drives' terms (none given: zero, e.g. a CAD model scored on the same columns)
    terms = ident.extra_terms or tuple(
        np.zeros(c.shape[1] - (sl.stop - sl.start) - 2)
        for c, sl in zip(cols, regressor.row_slices, strict=True)
    )
    I_hat = np.column_stack(
        [
            cols[i]
            @ np.concatenate([ident.alpha_ak[sl], [ident.viscous[i], ident.coulomb[i]], terms[i]])
            for i, sl in enumerate(regressor.row_slices)
        ]
    )[sel]
    speed = np.column_stack(
        [np.abs(cols[i][:, sl.stop - sl.start]) for i, sl in enumerate(regressor.row_slices)]
    )[sel]
    peak = np.maximum(speed.max(axis=0, initial=0.0), 1e-300)
    moving = np.any(speed > 0.05 * peak, axis=1)
    if not moving.any():
        raise ConfigError(f"{log.source}: the arm does not move in the samples validated")
    err = (I_meas - I_hat)[moving]
    rms = np.sqrt(np.mean(err**2, axis=0))
    measured = np.sqrt(np.mean(I_meas[moving] ** 2, axis=0))
    floor = ident.current_noise.copy()
    dead = np.array([j in log.dead or j in ident.dead for j in ident.joint_names])
    rms[dead] = np.nan
    own = np.array([_refit_floor(cols[i][sel][moving], I_meas[moving, i]) for i in range(n)])
    own[dead] = np.nan
    u_meas = u_hat = np.zeros((0, n))
    u_rms = np.full(n, np.nan)
    if log.u is not None and not (ident.electrics_from_file is not None and ident.mechanics_only):
        ecols, etarget = _electrical_rows(log, f_e, s)
        u_hat = np.column_stack(
            [
                electrical_prediction((ident.L[i], ident.R[i], ident.Ke[i]), ecols[i], log.Ts)[0]
                for i in range(n)
            ]
        )
        u_meas = np.column_stack(etarget)
        u_rms = np.sqrt(np.mean((u_meas - u_hat) ** 2, axis=0))
    return Validation(
        source=log.source,
        t=t[sel],
        current_measured=I_meas,
        current_predicted=I_hat,
        voltage_measured=u_meas,
        voltage_predicted=u_hat,
        current_rms=rms,
        voltage_rms=u_rms,
        current_noise=ident.current_noise.copy(),
        KN=np.asarray(actuators_nominal.KN0, float).copy(),
        moving=moving,
        noise_floor=floor,
        measured_rms=measured,
        log_floor=own,
    )


def _refit_floor(X: np.ndarray, y: np.ndarray) -> float:
    """The residual σ [A] that the model class at its best leaves on these samples: the row's
    columns X (N, p) refitted to y (N,) by least squares, RSS/(N − κ·rank) — what the true
    parameters leave on that log when the class holds (the sensor's noise through the
    filters), without knowing them. The filtered residual is coloured, so the fit takes out
    more than rank/N of its variance: κ = 1 + 2 Σ ρ_l, its autocorrelation summed up to the
    first lag where it falls below zero (the samples per independent one). NaN when there are
    not three times κ·rank samples."""
    N, p = X.shape
    if N < 2 * p or N == 0:
        return math.nan
    scale = np.sqrt(np.mean(X * X, axis=0))
    Xs = X[:, scale > 0] / scale[scale > 0]
    U, sv, _ = np.linalg.svd(Xs, full_matrices=False)
    rank = int(np.sum(sv > 1e-9 * sv[0])) if sv.size else 0
    r = y - U[:, :rank] @ (U[:, :rank].T @ y)
    kappa = _correlation_length(r)
    if N < 3 * kappa * rank:
        return math.nan
    return math.sqrt(float(r @ r) / (N - kappa * rank))


# --------------------------------------------------------------------------- helpers


def zoh_lag(x):
    """g(x) = ½ + 1/(eˣ − 1) − 1/x and its derivative g'(x) (dimensionless), x = R·Ts/L ≥ 0.

    With u held over a sample of length Ts and q̇ linear in it, the current's exact path
    (L İ + R I = u − K_e q̇) makes the sample's mean current ∫I dt/Ts differ from the trapezoid
    Ī = (I_k + I_{k+1})/2 by g(x)·(ΔI + K_e Δq̇/R) (docs/identification.md, "Electrics"):
    x/12 − x³/720 + … for a slow motor, 0.082 at x = 1, → ½ for x → ∞ (I then settles inside
    the sample and its end value is its mean)."""
    x = np.asarray(x, float)
    small = x < 1e-2
    xs = np.where(small, 1.0, x)
    em1 = np.expm1(xs)
    g = np.where(small, x / 12.0 - x**3 / 720.0 + x**5 / 30240.0, 0.5 + 1.0 / em1 - 1.0 / xs)
    dg = np.where(
        small,
        1.0 / 12.0 - x**2 / 240.0 + x**4 / 6048.0,
        1.0 / xs**2 - (em1 + 1.0) / em1**2,
    )
    return g, dg


def electrical_prediction(theta, columns: np.ndarray, Ts) -> tuple[np.ndarray, np.ndarray]:
    """The voltage of the exact zero-order-hold relation of eq. (2) over each sample and its
    Jacobian in θ = (L, R, K_e).

    ``columns`` (M, 4) are [ΔI/Ts [A/s], Ī [A], Δq/Ts [rad/s], Δq̇/Ts [rad/s²]] per sample
    (the trapezoid mean Ī, the mean velocity over the sample, its change over the sample),
    ``Ts`` the sample period [s] (scalar or (M,)). Integrating L İ + R I + K_e q̇ = u_k over
    the sample with u_k held and I on its exact (exponential) path,

        u_k = L ΔI/Ts + R Ī + K_e Δq/Ts + g(R·Ts/L)·(R ΔI + K_e Δq̇)        [V],

    exact for q̇ linear inside the sample (:func:`zoh_lag`). Returns (û (M,) [V], ∂û/∂θ (M, 3)).
    """
    L, R, Ke = (float(v) for v in theta)
    dI, Ib, v, a = columns.T
    Ts = np.asarray(Ts, float)
    x = R * Ts / L
    g, dg = zoh_lag(x)
    lag = Ts * (R * dI + Ke * a)  # R ΔI + K_e Δq̇ [V]
    u = L * dI + R * Ib + Ke * v + g * lag
    jac = np.column_stack(
        [dI - lag * dg * x / L, Ib + g * Ts * dI + lag * dg * x / R, v + g * Ts * a]
    )
    return u, jac


def _relative(std: float, value: float) -> float | None:
    return float(std / abs(value)) if value != 0 else None


def _butter(cutoff: float, fs: float):
    """A 4th-order Butterworth low-pass as second-order sections (applied forward-backward:
    zero phase, 8th-order magnitude)."""
    return scipy.signal.butter(4, cutoff / (0.5 * fs), output="sos")


def _filtfilt(sos, x: np.ndarray) -> np.ndarray:
    return scipy.signal.sosfiltfilt(sos, x, axis=0, padtype="odd")


def _motion_band(log) -> float:
    """The frequency [Hz] below which 99.9 % of the variance of q (mean removed) lies."""
    x = log.q - log.q.mean(axis=0)
    spec = np.sum(np.abs(np.fft.rfft(x, axis=0)) ** 2, axis=1)
    spec[0] = 0.0
    freqs = np.fft.rfftfreq(log.N, log.Ts)
    total = spec.sum()
    if total <= 0:
        return 0.0
    k = int(np.searchsorted(np.cumsum(spec) / total, 0.999))
    return float(freqs[min(k, freqs.size - 1)])


def _random_state_columns(regressor, robot, settings: IdentifySettings) -> list[np.ndarray]:
    """Per row, the fit's columns [Φa,i, q̇_i, tanh(q̇_i/ε)] at random states (seeded):
    what Φa can distinguish at all, whatever the trajectory."""
    rng = np.random.default_rng(0)
    K = max(200, 4 * max(regressor.row_sizes) + 8)
    q = robot.random_configuration(rng, K)
    v, a = rng.normal(size=(K, robot.n)), rng.normal(size=(K, robot.n))
    blocks = regressor.phi_a_blocks(q, v, a)
    eps = settings.coulomb_smoothing
    return [
        np.column_stack([blocks[:, sl], v[:, i], np.tanh(v[:, i] / eps)])
        for i, sl in enumerate(regressor.row_slices)
    ]


def _trimmed(N: int, Ts: float, settings: IdentifySettings, where: str, fc: float) -> slice:
    edge = int(math.ceil((settings.trim + 3.0 / fc) / Ts))
    if N - 2 * edge < 20:
        raise ConfigError(
            f"{where}: {N * Ts:.3g} s of log: too short once {edge * Ts:.3g} s are trimmed at "
            "each end (filter settling and start-up; lower trim or log longer)"
        )
    return slice(edge, N - edge)


def _electrical_rows(log, f_e: float, settings: IdentifySettings):
    """Per joint: the filtered, decimated columns [ΔI/Δt, Ī, Δq/Δt, Δq̇/Δt] (M, 4) of
    :func:`electrical_prediction` and u (M,). Δq̇ over sample k is the central difference of
    the mean velocities Δq/Δt of the samples around it (the velocity at its ends is not
    logged; the term it enters is a correction of a few 1e-4 of K_e q̇)."""
    Ts = log.Ts
    fs = 1.0 / Ts
    sos = _butter(f_e, fs)
    dI = np.diff(log.I, axis=0) / Ts
    I_mean = 0.5 * (log.I[1:] + log.I[:-1])
    dq = np.diff(log.q, axis=0) / Ts
    ddq = np.gradient(dq, Ts, axis=0)
    u = log.u[:-1]
    F = [_filtfilt(sos, a) for a in (dI, I_mean, dq, ddq, u)]
    step = max(1, int(fs / (5.0 * f_e)))
    keep = _trimmed(u.shape[0], Ts, settings, log.source, f_e)
    sel = slice(keep.start, keep.stop, step)
    measured = _measured(log, log.t[:-1][sel], 3.0 / f_e)
    cols = [np.column_stack([F[c][sel, i] for c in range(4)])[measured] for i in range(log.n)]
    return cols, [F[4][sel, i][measured] for i in range(log.n)]


def _electrical_fit(C, y, Ts, names, settings: IdentifySettings, where: str, L=None) -> RowFit:
    """L, R, K_e (or R, K_e with ``L`` given) of one joint from the filtered exact ZOH
    relation (:func:`electrical_prediction`), nonlinear in L/R only through the small lag
    term: Gauss–Newton from the trapezoid fit (the lag term dropped), each step one linear
    least squares of the Jacobian, to 1e-12 relative (3–5 steps); the covariance is the last
    step's (Newey–West). With ``L`` given, ``estimate`` is (R, K_e) and ``design`` the
    Jacobian's L column (for the sensitivity of (R̂, K̂_e) to L)."""
    what = "the electrical equation (2)"
    free = slice(0, 3) if L is None else slice(1, 3)
    names = names[free]
    if L is None:
        fit = _fit(C[:, :3], y, names, settings, where, what)
    else:
        fit = _fit(C[:, 1:3], y - L * C[:, 0], names, settings, where, what)
    theta = fit.estimate
    full = (lambda th: th) if L is None else (lambda th: np.concatenate([[L], th]))  # noqa: E731
    for _ in range(30):
        th = full(theta)
        if th[0] <= 0 or th[1] <= 0:
            break  # reported by the caller's sign check
        u_hat, jac = electrical_prediction(th, C, Ts)
        fit = _fit(jac[:, free], y - u_hat + jac[:, free] @ theta, names, settings, where, what)
        step = fit.estimate - theta
        theta = fit.estimate
        if np.all(np.abs(step) <= 1e-12 * np.maximum(np.abs(theta), 1e-300)):
            break
    th = full(theta)
    if th[0] > 0 and th[1] > 0:  # the residual of the model itself, not of the last step
        u_hat, jac = electrical_prediction(th, C, Ts)
        r = y - u_hat
        fit.residual_std = float(np.sqrt(r @ r / max(y.size - theta.size, 1)))
        fit.design, fit.target = jac, y
    return fit


def _current_series(log, i: int) -> dict[str, np.ndarray]:
    """Joint i's unfiltered samples for the current simulation of :func:`_inductance_fit`:
    u_k, the mean velocity Δq_k/Ts and its change Δq̇_k over each sample, I_{k+1}, Ts, and
    the variance [rad²] of the encoder's error in each Δq_k (:func:`encoder_quantum`)."""
    Ts = log.Ts
    q = log.q[:, i]
    v = np.diff(q) / Ts
    quantum = _quantum(log, i)
    if quantum > 0:
        # the rounding error of Δq_k: with the true increment d = |Δq| and its fraction
        # f = d mod Δ (the phase uniform), f·(Δ − f); d from the smoothed motion
        smooth = _filtfilt(_butter(min(0.05 / Ts, 50.0), 1.0 / Ts), v) if v.size > 30 else v
        f = np.mod(np.abs(smooth) * Ts, quantum)
        error_variance = f * (quantum - f)
    else:
        error_variance = np.zeros_like(v)
    return {
        "u": log.u[:-1, i],
        "v": v,
        "dv": np.gradient(v),
        "I_next": log.I[1:, i],
        "Ts": Ts,
        "dq_variance": error_variance,
    }


def _rounding_share(logs, regressor, f_q, settings, eps, motors, prior, sigma, mech):
    """Per row, the σ of what the encoders' rounding puts into the filtered current [A] over
    the row's residual σ [A], the largest over the logs (0 where no position is quantised:
    :func:`encoder_quantum`). The rounding's part is the nominal model's prediction ``prior``
    (α_ak) from the log's rows ``mech`` against the same rows from q plus one more rounding
    error of the same size (±Δ_j/2 uniform per joint j, a fixed seed): it is the blue noise
    of a differentiated q (q̈ ∝ f² of it), none where q̇ is logged (q̈ from the velocity)."""
    n = len(regressor.row_slices)
    share = np.zeros(n)
    for k, log in enumerate(logs):
        quanta = np.array([_quantum(log, i) for i in range(log.n)])
        if not np.any(quanta > 0):
            continue
        rng = np.random.default_rng(0)
        perturbed = replace(log, q=log.q + (rng.random(log.q.shape) - 0.5) * quanta)
        other = _mechanical_rows(perturbed, regressor, f_q, settings, True, eps=eps, motors=motors)
        for i, sl in enumerate(regressor.row_slices):
            m = sl.stop - sl.start
            d = (other[0][i][:, :m] - mech[k][0][i][:, :m]) @ prior[sl]
            if np.isfinite(sigma[i]) and sigma[i] > 0:
                share[i] = max(share[i], float(np.std(d)) / sigma[i])
    return share


#: The encoders' rounding's share of a row's residual — the σ of what one more rounding error
#: (±Δ/2 per joint) moves in the nominal model's filtered current, over the row's residual σ —
#: from which the whole-arm fit whitens its rows by default (``IdentifySettings.whiten``;
#: 0 where no q is quantised or q̇ is logged, q̈ then from the velocity). Measured: 0.28–0.82
#: on the independent plant's 17-bit logs at 1 kHz without velocity (the largest row; the
#: multi-sine 0.65–0.82, rledctl's excitation 0.28–0.44); 0 on the real arms' logs (TX40 and
#: TIAGo: q not quantised; a Franka Panda's 1 kHz log: q quantised by its 6 printed digits,
#: q̇ logged), where whitening moved joint 1's held-out score from 0.143 to 0.187.
WHITEN_ROUNDING_SHARE = 0.1


def _quantum(log, i: int) -> float:
    """:func:`encoder_quantum` of joint i's measured positions: the samples interpolated onto
    lost slots (``log.filled``) left out — one off the lattice hid the rounding of the other
    thousands (a two-link log's whitening off for three lost samples: 2.7σ)."""
    q = log.q[:, i]
    if log.filled:
        k = np.rint((np.asarray(log.filled, float) - log.t[0]) / log.Ts).astype(int)
        q = np.delete(q, k[(k >= 0) & (k < q.size)])
    return encoder_quantum(q)


def encoder_quantum(q: np.ndarray) -> float:
    """The resolution Δ [rad or m] of a logged position channel (N,) when its values are
    whole multiples of one step (an encoder's counts, up to an offset): the smallest step
    between its distinct values if every logged increment is a whole number of it (to 1e-6);
    0.0 when the values are not quantised (or move less than two steps). Values within
    1e-9 × max(1, max|q|) of each other are one value (a count put back on a clock by float
    arithmetic is off by round-off: a step of 5.6e-17 had hidden a 17-bit encoder)."""
    q = np.asarray(q, float)
    values = np.unique(q)
    if values.size < 3:
        return 0.0
    steps = np.diff(values)
    steps = steps[steps > 1e-9 * max(1.0, float(np.max(np.abs(values))))]
    if steps.size < 2:
        return 0.0
    step = float(np.min(steps))
    dq = np.diff(q) / step
    if np.max(np.abs(dq - np.rint(dq))) > 1e-6 * max(1.0, float(np.max(np.abs(dq)))):
        return 0.0
    return step


def _one_sided(v: np.ndarray, side: str) -> np.ndarray:
    """Δq̇_k from the mean velocities v (M,) by the forward (v_{k+1} − v_k) or backward
    (v_k − v_{k−1}) difference, the end repeated."""
    d = np.diff(v)
    if side == "forward":
        return np.concatenate([d, d[-1:]])
    return np.concatenate([d[:1], d])


def _simulated_current_residual(series, L: float, R: float, Ke: float) -> np.ndarray:
    """I_{k+1} − Î_{k+1} of one log, Î from the exact ZOH solution of eq. (2) over each
    sample, Î_{k+1} = a Î_k + (1 − a)/R·(u_k − K_e (Δq_k/Ts + g(x) Δq̇_k)), a = e^{−x},
    x = R·Ts/L (:func:`zoh_lag`), the initial current Î_0 fitted (least squares)."""
    x = R * series["Ts"] / L
    a = math.exp(-x)
    g, _ = zoh_lag(x)
    drive = series["u"] - Ke * (series["v"] + g * series["dv"])
    r = series["I_next"] - (-math.expm1(-x) / R) * scipy.signal.lfilter([1.0], [1.0, -a], drive)
    # the initial current's response a^k, k ≥ 1, to where it is below e⁻⁷⁰ (a^k by powers ran
    # into subnormal numbers: 1.6 ms of a 1.8 ms call on a 20 s, 1 kHz log)
    K = r.size if x <= 0 else min(r.size, int(math.ceil(70.0 / x)))
    decay = np.exp(-x * np.arange(1, K + 1))
    r[:K] -= decay * (decay @ r[:K]) / max(decay @ decay, 1e-300)
    return r


def _inductance_fit(series, R: float, Ke: float, L0: float, settings, where: str, name: str):
    """L of one joint, given R and K_e: the minimiser of the simulated current's squared
    error Σ(I_{k+1} − Î_{k+1})² over every sample of every log (the output error of
    :func:`_simulated_current_residual`), a 1-D search over ln L (a grid over L0/50 … 50·L0,
    then Brent's method about its best point).

    Unfiltered and simulated, not regressed on the measured current: the current noise ε_k
    is in the target only, and Î_{k+1} depends on the noise only through u_{≤k} (the
    controller reacts to ε_{≤k}), which is independent of ε_{k+1} — the estimate is
    consistent in closed loop, where a regression on the measured ΔI (whose noise the relay
    turns into u) is not. Returns (L̂, var(ln L̂), ∂ln L̂/∂(R, K_e), σ of the residual [A]).
    """
    from scipy.optimize import minimize_scalar

    def rss(lnL: float, corrected: bool = True) -> float:
        L = math.exp(lnL)
        total = 0.0
        for s in series:
            total += float(np.sum(_simulated_current_residual(s, L, R, Ke) ** 2))
            if corrected:
                # less the encoder's share: its rounding error in Δq_k enters Î through the
                # back-EMF, −β·K_e·F_a(δq/Ts); its expected energy, which shrinks as L grows
                # and would pull L̂ up, is Σ_k (β K_e/Ts)² var(δq_k)/(1 + a) (white errors)
                a = math.exp(-R * s["Ts"] / L)
                beta = -math.expm1(-R * s["Ts"] / L) / R
                total -= (beta * Ke / s["Ts"]) ** 2 * float(np.sum(s["dq_variance"])) / (1 + a)
        return total

    lo, hi = math.log(L0 / 50.0), math.log(L0 * 50.0)
    grid = np.linspace(lo, hi, 41)
    optimum = {}
    for corrected in (True, False):
        values = [rss(v, corrected) for v in grid]
        k = int(np.argmin(values))
        if k in (0, grid.size - 1):
            if not corrected:
                optimum[corrected] = grid[k]
                continue
            raise ConfigError(
                f"{where}: {name}: the current's response to the voltage puts L at the end of "
                f"the search range ({math.exp(grid[k]):.3g} H; nominal {L0:.3g} H): the log's "
                "u and I do not determine L (is u the voltage held over each logged interval?)"
            )
        res = minimize_scalar(
            lambda v, c=corrected: rss(v, c),
            bounds=(grid[k - 1], grid[k + 1]),
            method="bounded",
            options={"xatol": 1e-10},
        )
        optimum[corrected] = float(res.x)
        if not any(s["dq_variance"].any() for s in series):
            optimum[False] = optimum[True]
            break
    res_x = optimum[True]
    # how far the encoder's correction moved ln L̂: its model (white rounding errors of a
    # known variance) is taken as good to ENCODER_CORRECTION_UNCERTAINTY of that shift
    shift = abs(optimum[True] - optimum[False])
    lnL = float(res_x)
    L = math.exp(lnL)
    # sensitivities of the residual (central differences) for the covariance and ∂ln L̂/∂(R, Ke)
    r = np.concatenate([_simulated_current_residual(s, L, R, Ke) for s in series])

    def d(f, h):
        return (f(h) - f(-h)) / (2.0 * h)

    def res_at(lnL_, R_, Ke_):
        return np.concatenate(
            [_simulated_current_residual(s, math.exp(lnL_), R_, Ke_) for s in series]
        )

    hL, hR, hK = 1e-5, 1e-6 * R, 1e-7 * abs(Ke)
    J_L = d(lambda h: res_at(lnL + h, R, Ke), hL)
    J_R = d(lambda h: res_at(lnL, R + h, Ke), hR)
    J_K = d(lambda h: res_at(lnL, R, Ke + h), hK)
    curvature = float(J_L @ J_L)
    sens = -np.array([J_L @ J_R, J_L @ J_K]) / max(curvature, 1e-300)
    step = _fit(-J_L[:, None], r, (f"ln {name}",), settings, where, "the current's response")
    sigma = float(np.sqrt(r @ r / max(r.size - 1, 1)))
    # the velocity's change inside each sample is not logged: ln L̂ with it taken from the
    # forward and from the backward difference (instead of the central one) bounds what that
    # costs; half their spread is counted as a σ
    bracket = []
    for shifted in ("forward", "backward"):
        alt = [{**s, "dv": _one_sided(s["v"], shifted)} for s in series]
        bracket.append(
            minimize_scalar(
                lambda v, alt=alt: (
                    sum(
                        float(np.sum(_simulated_current_residual(a, math.exp(v), R, Ke) ** 2))
                        for a in alt
                    )
                    - (rss(v, False) - rss(v, True))
                ),
                bounds=(lnL - 0.2, lnL + 0.2),
                method="bounded",
                options={"xatol": 1e-8},
            ).x
        )
    spread = 0.5 * abs(bracket[0] - bracket[1])
    var = float(step.covariance[0, 0]) + (ENCODER_CORRECTION_UNCERTAINTY * shift) ** 2 + spread**2
    return L, var, sens, sigma


def _electrics(cols, targets, series, L0: float, names, settings, where: str):
    """(L, R, K_e) (3,), their covariance (3, 3) and the voltage residual σ [V] of one joint.

    R and K_e from the band of the motion: the filtered exact ZOH relation
    (:func:`_electrical_fit`; its L̂ there is weak — in that band L İ is a small part of u —
    and biased by the current noise the relay feeds into u); L from the whole band, where the
    relay's switching drives the current hardest: the output-error fit of the simulated
    current (:func:`_inductance_fit`) with R̂, K̂_e held. The two alternate (L held in the
    band fit) until L̂ moves less than 1e-9 (2–3 rounds). The covariance propagates both fits'
    (the simulated current's ln L̂ noise n₁, the band fit's (R̂, K̂_e) noise n₂) through their
    coupling: dL = L(n₁ + s·dRK), dRK = n₂ − b·dL, with s = ∂ln L̂/∂(R, K_e) and
    b = ∂(R̂, K̂_e)/∂L.
    """
    C = np.vstack(cols)
    y = np.concatenate(targets)
    Ts = np.concatenate([np.full(t.size, s["Ts"]) for t, s in zip(targets, series, strict=True)])
    fit = _electrical_fit(C, y, Ts, names, settings, where)
    L, R, Ke = (float(v) for v in fit.estimate)
    if R <= 0 or Ke <= 0:  # nothing to simulate the current with: the caller's sign check
        return fit.estimate, fit.covariance, fit.residual_std
    for _ in range(6):
        L_new, var_ln, sens, _ = _inductance_fit(series, R, Ke, L0, settings, where, names[0])
        band = _electrical_fit(C, y, Ts, names, settings, where, L=L_new)
        moved = abs(L_new / L - 1.0)
        L = L_new
        R, Ke = (float(v) for v in band.estimate)
        if R <= 0 or moved < 1e-9:
            break
    # dRK/dL of the band fit: −(JᵀJ)⁻¹Jᵀ ∂û/∂L over the free columns of its Jacobian
    jac = band.design
    b = -np.linalg.lstsq(jac[:, 1:], jac[:, 0], rcond=None)[0]
    c = L / (1.0 + L * float(sens @ b))
    T = np.zeros((3, 3))
    T[0] = [c, c * sens[0], c * sens[1]]
    T[1:, 0] = -b * c
    T[1:, 1:] = np.eye(2) - np.outer(b, c * sens)
    noise = np.zeros((3, 3))
    noise[0, 0] = var_ln
    noise[1:, 1:] = band.covariance
    cov = T @ noise @ T.T
    return np.array([L, R, Ke]), 0.5 * (cov + cov.T), band.residual_std


def _coulomb_smoothing_fit(
    logs, mech, regressor, f_q, settings, eps_floor, fitted, static=None, residuals=None
) -> np.ndarray:
    """Per joint, the ε ≥ ``eps_floor`` of the Coulomb column tanh(q̇/ε) that minimises its
    row's least-squares residual (the other columns as they are), over every log's
    ``fitted`` samples (indices into its rows: the held-out end left out), beside a static
    friction's column sharp at ``static`` [rad/s] where given (> 0: the joints searched;
    the others keep ``eps_floor``), then moved up to
    the smoothest ε within ``settings.coulomb_smoothing_se`` standard errors of that minimum
    (:func:`_one_standard_error`); a column less than ``settings.coulomb_separation``
    independent of the row's other friction columns at the floor is left at the floor (the
    search would choose its shape from the model error)."""
    from scipy.optimize import minimize_scalar

    n = regressor.n
    out = np.asarray(eps_floor, float).copy()
    chains = [_velocity_chain(log, f_q, settings) for log in logs]
    for i in range(n):
        if static is not None and not static[i] > 0:
            continue
        X = np.vstack([m[0][i][k] for m, k in zip(mech, fitted, strict=True)])
        y = np.concatenate([m[1][i][k] for m, k in zip(mech, fitted, strict=True)])
        c = regressor.row_slices[i].stop - regressor.row_slices[i].start + 1  # tanh(q̇_i/ε)
        if not np.any(X[:, c]):
            continue
        # the column at the floor, apart from the row's other friction columns (viscous, a
        # coupled drive's, the offset): too little of it left, and its shape is not the data's
        others = X[:, [c - 1, *range(c + 1, X.shape[1])]]
        col = X[:, c] - others @ np.linalg.lstsq(others, X[:, c], rcond=None)[0]
        if np.linalg.norm(col) < settings.coulomb_separation * np.linalg.norm(X[:, c]):
            continue
        if static is not None:  # the sharp column (the span of tanh(q̇/ε_s) − tanh(q̇/ε))
            sharp = [ch[1](i, float(static[i]))[k] for ch, k in zip(chains, fitted, strict=True)]
            X = np.column_stack([X, np.concatenate(sharp)])
        hi = _eps_search_top(chains, i, out[i])

        def residual(log_eps, i=i, X=X, y=y, c=c):
            col = np.concatenate(
                [ch[1](i, math.exp(log_eps))[k] for ch, k in zip(chains, fitted, strict=True)]
            )
            A = X.copy()
            A[:, c] = col
            scale = np.sqrt(np.mean(A * A, axis=0))
            scale = np.where(scale > 0, scale, 1.0)
            coef = np.linalg.lstsq(A / scale, y, rcond=None)[0]
            return y - (A / scale) @ coef

        def rss(log_eps, residual=residual):
            r = residual(log_eps)
            return float(r @ r)

        grid = np.arange(math.log(out[i]), math.log(hi) + 1e-12, math.log(1.5))
        if grid.size < 2:
            continue
        values = [rss(g) for g in grid]
        k = int(np.argmin(values))
        lo_, hi_ = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
        res = minimize_scalar(rss, bounds=(lo_, hi_), method="bounded", options={"xatol": 1e-3})
        best = float(res.x) if res.fun <= values[k] else float(grid[k])
        if settings.coulomb_smoothing_se > 0:
            best = _one_standard_error(residual, best, grid, settings.coulomb_smoothing_se)
        out[i] = math.exp(best)
        if residuals is not None:
            residuals[i] = residual(best)
    return out


def _eps_search_top(chains, i: int, floor: float) -> float:
    """The largest Coulomb ε [rad/s] the search tries for joint i (:func:`_velocity_chain`'s
    of each log in ``chains``): a fifth of its peak filtered |q̇|, at least 1.5 × ``floor``."""
    peak = max(float(np.max(np.abs(ch[0][:, i]), initial=0.0)) for ch in chains)
    return max(0.2 * peak, 1.5 * floor)


def _significance(r_without: np.ndarray, r_with: np.ndarray) -> float:
    """How many standard errors a column lowered a row's residual sum of squares by (the
    paired difference Σ(r_without² − r_with²) over the same samples, its standard error by
    batch means over contiguous segments of 4× the residual's correlation length, at least
    20: :func:`~rledctl.studies.base_parameters.batch_edges`, as the whole-arm covariance)."""
    from rledctl.studies.base_parameters import batch_edges

    d = r_without**2 - r_with**2
    se = _batch_means_se(d, batch_edges(r_with, 4.0, 20)[0])
    return float(d.sum()) / se if se > 0 else math.inf


def _batch_means_se(d: np.ndarray, edges: np.ndarray) -> float:
    """The standard error of Σd by batch means over the segments ``edges`` (count + 1,)."""
    sums = np.add.reduceat(d, edges[:-1])
    count = sums.size
    return math.sqrt(float(np.sum((sums - sums.mean()) ** 2)) * count / max(count - 1, 1))


def _one_standard_error(residual, best: float, grid: np.ndarray, k_se: float) -> float:
    """The largest ln ε ≥ ``best`` (the minimiser of Σr²) such that every ε from ``best`` to
    it leaves Σ(r_ε² − r_best²) ≤ ``k_se`` × that difference's standard error: the batch
    means of the paired difference over contiguous segments of the fitted samples (4× the
    residual's correlation length: the first lag where its autocorrelation falls below 0.1;
    at least 20 segments), as the whole-arm covariance (:mod:`rledctl.studies.base_parameters`).
    Walked up ``grid`` (ln ε), the crossing refined by Brent's method to 1e-3 in ln ε."""
    from scipy.optimize import brentq

    from rledctl.studies.base_parameters import batch_edges

    r0 = residual(best)
    edges = batch_edges(r0, 4.0, 20)[0]

    def excess(log_eps):
        d = residual(log_eps) ** 2 - r0**2
        return float(d.sum()) - k_se * _batch_means_se(d, edges)

    ok = best
    for g in grid[grid > best]:
        if excess(g) > 0:
            return float(brentq(excess, ok, g, xtol=1e-3)) if excess(ok) <= 0 else ok
        ok = float(g)
    return ok


def _chain(log, f_q: float, settings: IdentifySettings):
    """The mechanical filter chain's stages on ``log`` (:func:`_mechanical_rows`): the full
    rate's position filter ``sos`` at f_q, the decimation ``d1`` to ≈ 10·f_q and its times
    ``t1``, the parallel filter ``sos2`` at f_q/2 at that rate, and the fit's samples of it,
    ``sel`` (trimmed, decimated to ≈ 2.5·f_q) less those near a lost sample (``measured``)."""
    fs = 1.0 / log.Ts
    d1 = max(1, int(fs / (10.0 * f_q)))
    fs1 = fs / d1
    t1 = log.t[::d1]
    keep = _trimmed(t1.size, 1.0 / fs1, settings, log.source, 0.5 * f_q)
    sel = slice(keep.start, keep.stop, max(1, int(fs1 / (2.5 * f_q))))
    return SimpleNamespace(
        sos=_butter(f_q, fs),
        d1=d1,
        t1=t1,
        sos2=_butter(0.5 * f_q, fs1),
        sel=sel,
        measured=_measured(log, t1[sel], 3.0 / (0.5 * f_q)),
    )


def _velocity_chain(log, f_q, settings):
    """The decimated filtered velocity of :func:`_mechanical_rows` (N1, n) and a function
    (i, ε, derivative=False) → joint i's filtered, decimated Coulomb column tanh(q̇_i/ε) (or
    its derivative in ln ε), on the samples of the fit."""
    c = _chain(log, f_q, settings)
    q_f = _filtfilt(c.sos, log.q)
    q_dot = np.gradient(q_f, log.Ts, axis=0) if log.v is None else _filtfilt(c.sos, log.v)
    q_dot = q_dot[:: c.d1]

    def column(i, eps, derivative=False):
        x = q_dot[:, i] / eps
        # ∂tanh(q̇/ε)/∂ln ε = −(q̇/ε)·sech²(q̇/ε): the column's sensitivity to its ε
        raw = -x / np.cosh(x) ** 2 if derivative else np.tanh(x)
        return _filtfilt(c.sos2, raw)[c.sel][c.measured]

    return q_dot, column


def velocity_noise(log, f_q: float) -> np.ndarray:
    """(n,) σ [rad/s] of the noise the encoder's rounding leaves in the filtered velocity of
    the mechanical fit: σ_q = Δ/√12 per joint (Δ the channel's quantum,
    :func:`encoder_quantum`; 0 when the channel is not quantised) through the zero-phase
    position filter at ``f_q`` and the central difference, σ_v = σ_q·‖h‖ with h that chain's
    impulse response (white rounding errors)."""
    Ts = log.Ts
    N = 4 * int(math.ceil(1.0 / (f_q * Ts))) + 64
    impulse = np.zeros(N)
    impulse[N // 2] = 1.0
    h = np.gradient(_filtfilt(_butter(f_q, 1.0 / Ts), impulse), Ts)
    gain = float(np.linalg.norm(h))
    quanta = np.array([_quantum(log, i) for i in range(log.n)])
    return quanta / math.sqrt(12.0) * gain


def held_effort(I: np.ndarray) -> np.ndarray:
    """(N, n) [A or N·m]: an effort held over each sample — I_k acting over [t_k, t_k+1) —
    as the motion sees it at the stamps: its mean over [t_k − T/2, t_k + T/2),
    (I_{k−1} + I_k)/2 (the first sample as logged). The filter (1 + z⁻¹)/2 is a half-sample
    delay with gain cos(πfT), 1 − 1e-4 at f = fs/300: only the delay matters in the band."""
    I = np.asarray(I, float)
    if I.shape[0] < 2:
        return I
    return np.vstack([I[:1], 0.5 * (I[1:] + I[:-1])])


def held_voltage_current(log, L, R) -> np.ndarray:
    """(N, n) [A] the local mean of the current (what the motion sees) from its samples, on a
    log whose voltage u is held over each sample and whose current is sampled as u steps.

    Over a sample of length T the held voltage leaves a ripple in the current, periodic with
    zero mean, that the samples always catch at the same point: with x = RT/L and u̇ the
    voltage's rate, the sample is below the local mean by (u̇T/R)·h(x),
    h(x) = 1/(1 − e⁻ˣ) − 1/x − 1/2 (→ x/12: (T²/12L)·u̇), the solution of L ė + R e = −u̇(s − T/2)
    periodic on the sample. Since u̇ ⊃ K_e q̈, the samples fitted as they are make each rotor
    inertia (T²/12)·K_e/L·K_N lower, a bias ∝ T² (measured on the independent plant's iiwa:
    −2.9 / −0.74 / −0.18 % at T = 1 / 0.5 / 0.25 ms, joints 3–4 with K_e/L ≈ 1.6e4 s⁻¹).
    Returns ``log.I`` + that offset (``log.I`` itself without voltages)."""
    if log.u is None:
        return log.I
    T = log.Ts
    L = np.asarray(L, float)
    R = np.asarray(R, float)
    x = R * T / L
    h = np.where(
        x > 1e-4, 1.0 / -np.expm1(-np.maximum(x, 1e-4)) - 1.0 / np.maximum(x, 1e-4) - 0.5, x / 12.0
    )
    return log.I + np.gradient(np.asarray(log.u, float), T, axis=0) * (T * h / R)


def _mechanical_rows(
    log,
    regressor,
    f_q: float,
    settings: IdentifySettings,
    keep_time=False,
    eps=None,
    motors=None,
    lag=None,
    static=None,
):
    """Per row i: the filtered, decimated columns [Φa,i, q̇_i, tanh(q̇_i/ε)] and I_i (a row
    of a coupled drive, ``settings.coupled``, then the motor's [c·q̈_o, c·q̇_o, tanh(s/ε)] of
    the joint o it is coupled with, s = c·q̇_a + q̇_b, the tanh × c on row a, ε the smaller
    of the two joints'; then a constant with ``settings.effort_offset``; then, where
    ``static`` (n,) [rad/s] is > 0, the static friction's tanh(q̇_i/static_i) −
    tanh(q̇_i/ε), ``IdentifySettings.static_friction``). ``lag`` (n,) [s]:
    the effort channels' lags behind the position (:func:`_effort_lags`), I_i read that much
    later (:func:`_effort_series`).

    Stage 1 (full rate): q and I through the zero-phase position filter at f_q; q̇, q̈ by
    central differences of the filtered q. Decimated to ≈ 10·f_q, where the columns are
    evaluated (compiled Φa blocks), then columns and I go through the parallel filter at
    f_q/2 and are decimated to ≈ 2.5·f_q (the Nyquist rate of the parallel filter's band).
    """
    Ts = log.Ts
    chain = _chain(log, f_q, settings)
    sos, d1, sos2, sel, measured = chain.sos, chain.d1, chain.sos2, chain.sel, chain.measured
    q_f = _filtfilt(sos, log.q)
    # the logged velocity where there is one (its lag corrected: logs/conditioning.py)
    q_dot = np.gradient(q_f, Ts, axis=0) if log.v is None else _filtfilt(sos, log.v)
    q_ddot = np.gradient(q_dot, Ts, axis=0)
    q_f, q_dot, q_ddot = q_f[::d1], q_dot[::d1], q_ddot[::d1]
    t = chain.t1
    blocks = regressor.phi_a_blocks(q_f, q_dot, q_ddot)
    eps = np.broadcast_to(
        np.asarray(settings.coulomb_smoothing if eps is None else eps, float), (log.n,)
    )
    target = _effort_series(log, f_q, settings, motors, chain)(lag)
    cols = []
    coupled = {}  # row → (the other joint, the factor of its columns, of the tanh, s)
    for a, b, c in settings.coupled_drives(log.joint_names):
        s = c * q_dot[:, a] + q_dot[:, b]
        coupled[a], coupled[b] = (b, c, c, s), (a, c, 1.0, s)
    for i, sl in enumerate(regressor.row_slices):
        X = np.column_stack([blocks[:, sl], q_dot[:, i], np.tanh(q_dot[:, i] / eps[i])])
        if i in coupled:
            o, c, c_s, s = coupled[i]
            w = c_s * np.tanh(s / (min(eps[i], eps[o])))
            X = np.column_stack([X, c * q_ddot[:, o], c * q_dot[:, o], w])
        if settings.effort_offset and not _has_constant_column(blocks[:, sl]):
            X = np.column_stack([X, np.ones(X.shape[0])])
        if static is not None and static[i] > 0:
            sharp = np.tanh(q_dot[:, i] / static[i]) - np.tanh(q_dot[:, i] / eps[i])
            X = np.column_stack([X, sharp])
        cols.append(_filtfilt(sos2, X)[sel][measured])
    if keep_time:
        return cols, target, t[sel][measured]
    return cols, target


def _effort_series(log, f_q: float, settings: IdentifySettings, motors=None, chain=None):
    """The effort side of :func:`_mechanical_rows`: a function lag → the rows' targets (n
    arrays on the fit's samples), each I_i through the position filter at f_q and the
    parallel filter at f_q/2 at the decimated rate ≈ 10·f_q, read at the fit's times plus
    lag_i [s] (a cubic spline of that band-limited series, ≥ 20 samples per period of its
    band; lag None or 0: the samples themselves). The effort's model is the measured current
    (or its held-voltage mean, :func:`held_voltage_current`; its held command's mean,
    :func:`held_effort`). ``chain``: the log's :func:`_chain` (computed if None)."""
    c = chain or _chain(log, f_q, settings)
    I = log.I
    if motors is not None and settings.held_voltage_current:
        I = held_voltage_current(log, *motors)
    if settings.effort_held:
        I = held_effort(I)
    t = c.t1
    Y = _filtfilt(c.sos2, _filtfilt(c.sos, I)[:: c.d1])
    times = t[c.sel][c.measured]
    at = Y[c.sel][c.measured]
    splines: dict[int, Any] = {}

    def targets(lag=None) -> list[np.ndarray]:
        out = []
        for i in range(log.n):
            d = 0.0 if lag is None else float(lag[i])
            if d == 0.0:
                out.append(at[:, i].copy())
                continue
            if i not in splines:
                splines[i] = scipy.interpolate.CubicSpline(t, Y[:, i])
            out.append(splines[i](times + d))
        return out

    return targets


def _effort_lags(series, mech, fitted, alive, settings, periods, warnings) -> np.ndarray:
    """The lag [s] of the logger's effort channels behind its positions, one for every joint
    (n,), corrected where significant (0 otherwise; ``settings.fit_effort_lag``), from each
    log's :func:`_effort_series` (``series``), its rows ``mech``, fitted samples ``fitted``,
    the channels ``alive`` per joint and log, and the logs' sample periods [s] ``periods``.

    The lag is the shift d of every live row's effort (y_i(t + d)) that minimises
    Σ_i RSS_i(d)/σ_i²: each row's least-squares fit on its own columns over its fitted samples
    of every log where its channel is alive, σ_i² its residual variance at d = 0; a grid,
    refined by a bounded scalar search about its best point. It is corrected when

    - the decrease Σ_i (RSS_i(0) − RSS_i(d))/(σ_i² κ_i) reaches
      :data:`EFFORT_LAG_SIGNIFICANCE` (κ_i the residual's correlation length,
      :func:`_correlation_length`);
    - d is at least half a sample: a logger's delay is samples, a shift within one is the
      sampling's own phase (``effort_held``'s T/2, a current's sampling instant; an
      independent plant's clean 1 kHz log shows 0.05 ms at 32 σ²κ);
    - d is inside the search (a significant one at its edge is not corrected).

    One lag for the channels, not one per row: it is the logger's timing (the effort sampled
    or stamped later than the encoders), and a row's own shift would take up the model's error
    instead (a UR10e's log: wrist 2 alone prefers 37 ms on the fitted samples and predicts
    its held-out end worse than at 10 ms). The row's model cannot take a lag up (its columns
    hold q, q̇, q̈, not the effort's derivative). The lag found and its significance (or the
    edge's) is a line of ``warnings``."""
    import scipy.optimize

    max_lag = float(settings.max_effort_lag)
    n = len(alive)
    rows = []  # per live row: its fit's basis U, the logs it uses, σ²κ at d = 0, σ²
    for i in range(n):
        use = [k for k, a in enumerate(alive[i]) if a]
        if not use:
            continue
        X = np.vstack([mech[k][0][i][fitted[k]] for k in use])
        scale = np.sqrt(np.mean(X * X, axis=0))
        U, sv, _ = np.linalg.svd(X[:, scale > 0] / scale[scale > 0], full_matrices=False)
        U = U[:, : int(np.sum(sv > 1e-9 * sv[0])) if sv.size else 0]
        if X.shape[0] <= 2 * U.shape[1] + 2:
            continue
        y = np.concatenate([mech[k][1][i][fitted[k]] for k in use])
        e = y - U @ (U.T @ y)
        sigma2 = max(float(e @ e) / (X.shape[0] - U.shape[1]), 1e-300)
        rows.append((i, U, use, sigma2, _correlation_length(e), float(e @ e)))
    if not rows:
        return np.zeros(n)

    def rss(d: float) -> np.ndarray:  # per live row
        shifted = [ser(np.full(n, d)) for ser in series]
        out = []
        for i, U, use, *_ in rows:
            y = np.concatenate([shifted[k][i][fitted[k]] for k in use])
            out.append(float(y @ y - np.sum((U.T @ y) ** 2)))
        return np.array(out)

    sigma2 = np.array([r[3] for r in rows])

    def cost(d: float) -> float:
        return float(np.sum(rss(d) / sigma2))

    step = max_lag / 40.0
    grid = np.arange(-max_lag, max_lag + 0.5 * step, step)
    values = np.array([cost(float(d)) for d in grid])
    k = int(np.argmin(values))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    best = scipy.optimize.minimize_scalar(
        cost, bounds=(lo, hi), method="bounded", options={"xatol": 1e-3 * step}
    )
    d = float(best.x) if best.fun < values[k] else float(grid[k])
    r0 = np.array([r[5] for r in rows])
    kappa = np.array([r[4] for r in rows])
    significance = float(np.sum((r0 - rss(d)) / (sigma2 * kappa)))
    if significance < EFFORT_LAG_SIGNIFICANCE or abs(d) < 0.5 * max(periods):
        return np.zeros(n)
    if k in (0, grid.size - 1):
        warnings.append(
            f"the effort channels' lag behind the position is beyond the ±{1e3 * max_lag:.3g} "
            f"ms searched (the rows' residual falls {significance:.0f} σ²κ toward the edge): "
            "not corrected"
        )
        return np.zeros(n)
    warnings.append(
        f"the effort channels lag the position by {1e3 * d:.3g} ms (the rows' residual falls "
        f"{significance:.0f} σ²κ): read that much later"
    )
    return np.full(n, d)


def _correlation_length(e: np.ndarray) -> float:
    """κ = 1 + 2 Σ ρ_l of a residual ``e``, its autocorrelation summed up to the first lag
    where it falls below zero (at most 50, N/4): the samples per independent one."""
    e = e - e.mean()
    denom = float(e @ e) or 1.0
    kappa = 1.0
    for lag in range(1, min(50, e.size // 4)):
        rho = float(e[lag:] @ e[:-lag]) / denom
        if rho <= 0:
            break
        kappa += 2.0 * rho
    return kappa


def _slots(t: np.ndarray) -> np.ndarray:
    """(N,) int: each of a log's fitted, decimated times ``t`` [s] as its slot on that
    decimated clock (consecutive samples one apart, the samples the lost samples' windows
    left out (:func:`_measured`) a gap)."""
    if t.size < 2:
        return np.zeros(t.size, int)
    dt = float(np.min(np.diff(t)))
    return np.rint((t - t[0]) / dt).astype(int)


def _measured(log, times: np.ndarray, window: float) -> np.ndarray:
    """(len(times),) bool: the fit's samples at ``times`` [s] with no sample the log did not
    measure (``log.filled``: a lost sample's slot, interpolated onto the clock) within
    ±``window`` [s] — three time constants of the fit's filter, which spreads the
    interpolation's error that far (on the independent two-link log with its ±2 V dither,
    three lost samples interpolated moved the estimate by 7σ, one by 1.4σ)."""
    if not log.filled:
        return np.ones(times.size, bool)
    f = np.sort(np.asarray(log.filled, float))
    k = np.searchsorted(f, times)
    gap = np.minimum(
        np.abs(times - f[np.clip(k - 1, 0, f.size - 1)]),
        np.abs(f[np.clip(k, 0, f.size - 1)] - times),
    )
    ok = gap > window
    if np.count_nonzero(ok) < 20:
        raise ConfigError(
            f"{log.source}: {len(log.filled)} lost samples (interpolated onto the clock) leave "
            f"{np.count_nonzero(ok)} of {times.size} fit samples {window:.3g} s clear of them"
        )
    return ok


def _fit(
    X, y, names, settings: IdentifySettings, where: str, what: str, prior=None, reference=None
) -> RowFit:
    """Least squares y ≈ Xθ (:func:`_fit_columns`) after the absolute rank check: with a
    ``prior``, the columns that are zero or dependent to ``zero_tolerance`` × the largest
    column norm (:func:`dependent_columns`, unscaled) on ``reference`` (random states:
    structurally zero) or on X itself (the log: unexcited) are held at the prior and never
    estimated; their σ is ``prior_uncertainty`` × |prior|, carried into the covariance of the
    free estimates that take up what the held columns would explain."""
    p = X.shape[1]
    if prior is None:
        return _fit_columns(X, y, names, settings, where, what)
    prior = np.asarray(prior, float)
    tol = settings.zero_tolerance
    zero = dependent_columns(reference, tol) if reference is not None else np.zeros(0, int)
    rest = np.setdiff1d(np.arange(p), zero)
    unexcited = rest[dependent_columns(X[:, rest], tol)]
    held = np.union1d(zero, unexcited)
    if not held.size:
        return _fit_columns(X, y, names, settings, where, what, prior, reference)
    free = np.setdiff1d(np.arange(p), held)
    sub = _fit_columns(
        X[:, free],
        y - X[:, held] @ prior[held],
        tuple(names[k] for k in free),
        settings,
        where,
        what,
        prior[free],
        None if reference is None else reference[:, free],
    )
    estimate = prior.copy()
    estimate[free] = sub.estimate
    # a held column's prior is not known: its uncertainty reaches the estimates that take up
    # what it would explain, ∂θ̂_free/∂θ_held = −X_free⁺ X_held
    held_var = (settings.prior_uncertainty * np.abs(prior[held])) ** 2
    ext = np.zeros((p, held.size))
    ext[free] = -np.linalg.lstsq(X[:, free], X[:, held], rcond=None)[0]
    ext[held, np.arange(held.size)] = 1.0
    cov = (ext * held_var) @ ext.T
    cov[np.ix_(free, free)] += sub.covariance
    col_rms = np.sqrt(np.mean(X * X, axis=0))
    mask = np.zeros(p, bool)
    mask[held] = True
    return replace(
        sub,
        names=tuple(names),
        estimate=estimate,
        covariance=cov,
        column_rms=col_rms,
        target_rms=float(np.sqrt(np.mean(y * y))),
        design=X,
        target=y,
        zero=tuple(names[k] for k in zero),
        unexcited=tuple(names[k] for k in unexcited),
        held=mask,
    )


def _has_constant_column(block: np.ndarray) -> bool:
    """Whether some column of a row's Φa block (N, m) is a non-zero constant on these
    samples (a prismatic joint's gravity column)."""
    size = np.max(np.abs(block), axis=0, initial=0.0)
    return bool(np.any((size > 0) & (np.ptp(block, axis=0) <= 1e-9 * size)))


def structurally_zero_columns(regressor, tolerance: float = 1e-8) -> tuple[np.ndarray, ...]:
    """Per row i, the indices (within row i's block of Φa) of the columns removed by the
    absolute rank test (:func:`dependent_columns`) on seeded random states (q from the
    robot's random configurations, q̇, q̈ ~ N(0, 1)): combinations Φa does not move at all
    (e.g. a column of 1e-11 left by a symbolic identity), which no trajectory excites and
    :func:`identify` and :mod:`rledctl.studies.excite` ignore."""
    rng = np.random.default_rng(0)
    K = max(200, 4 * max(regressor.row_sizes) + 8)
    robot = regressor.robot
    q = robot.random_configuration(rng, K)
    v, a = rng.normal(size=(K, robot.n)), rng.normal(size=(K, robot.n))
    blocks = regressor.phi_a_blocks(q, v, a)
    return tuple(dependent_columns(blocks[:, sl], tolerance) for sl in regressor.row_slices)


def _fit_columns(
    X, y, names, settings: IdentifySettings, where: str, what: str, prior=None, reference=None
) -> RowFit:
    """Least squares y ≈ Xθ with a rank check, the residual σ and a Newey–West covariance.

    Directions the log does not excite are an error, except those ``reference`` (the same
    columns on random states) does not excite either: those are held at ``prior``."""
    N, p = X.shape
    if N <= p:
        raise ConfigError(
            f"{where}: {N} samples after filtering and decimation for {p} parameters of {what}: "
            "log longer"
        )
    col_rms = np.sqrt(np.mean(X * X, axis=0))
    scale = np.where(col_rms > 0, col_rms, 1.0)
    Xs = X / scale
    U, sv, Vt = np.linalg.svd(Xs, full_matrices=False)
    tol = settings.rank_tolerance * sv[0] if sv.size and sv[0] > 0 else 0.0
    dead = np.flatnonzero(col_rms <= 1e-12 * max(col_rms.max(initial=0.0), 1e-300))
    weak = np.flatnonzero(sv <= tol)
    held = np.zeros(0, int)
    if weak.size and not dead.size and reference is not None and prior is not None:
        R = reference / scale
        s_ref = np.linalg.norm(R, 2)
        along = np.linalg.norm(R @ Vt[weak].T, axis=0)
        held = weak[along <= settings.structural_tolerance * s_ref]
    missing = np.setdiff1d(weak, held)
    if dead.size or missing.size:
        if dead.size:
            bad = [names[k] for k in dead]
        else:
            v = Vt[missing[-1]]
            bad = [names[k] for k in np.flatnonzero(np.abs(v) > 0.1 * np.abs(v).max())]
        raise ConfigError(
            f"{where}: the log does not excite {what} enough to identify "
            f"{', '.join(bad)} (a richer or longer excitation is needed; rledctl excite)"
        )
    keep = np.setdiff1d(np.arange(sv.size), held)
    Vk = Vt[keep]
    theta_s = Vk.T @ ((U[:, keep].T @ y) / sv[keep])
    structural: list[str] = []
    if held.size:  # the prior along the directions neither the log nor Φa distinguish
        prior_s = np.asarray(prior, float) * scale
        theta_s = theta_s + Vt[held].T @ (Vt[held] @ prior_s)
        for k in held:
            v = Vt[k]
            structural += [names[j] for j in np.flatnonzero(np.abs(v) > 1e-3 * np.abs(v).max())]
    r = y - Xs @ theta_s
    dof = max(N - keep.size, 1)
    sigma2 = float(r @ r) / dof
    G_inv = (Vk.T / sv[keep] ** 2) @ Vk
    # Newey–West (Bartlett) estimate of the residual's long-run covariance along X
    Z = Xs * r[:, None]
    S = Z.T @ Z
    L = max(0, int(settings.newey_west_lags))
    for lag in range(1, min(L, N - 1) + 1):
        w = 1.0 - lag / (L + 1.0)
        G = Z[lag:].T @ Z[:-lag]
        S += w * (G + G.T)
    S *= N / dof
    cov_s = G_inv @ S @ G_inv
    for k in held:  # the prior's uncertainty along the held directions
        spread = settings.prior_uncertainty * abs(float(Vt[k] @ (np.asarray(prior) * scale)))
        cov_s += spread**2 * np.outer(Vt[k], Vt[k])
    cov_s = 0.5 * (cov_s + cov_s.T)
    theta = theta_s / scale
    cov = cov_s / np.outer(scale, scale)
    return RowFit(
        names=tuple(names),
        estimate=theta,
        covariance=cov,
        residual_std=math.sqrt(sigma2),
        column_rms=col_rms,
        target_rms=float(np.sqrt(np.mean(y * y))),
        samples=N,
        design=X,
        target=y,
        structural=tuple(dict.fromkeys(structural)),
    )
