"""Gains of eqs. (6)–(20) from the nominal model, the actuators and Ts (``gains: auto``).

:func:`design_gains` computes every field of :class:`~rledctl.control.gains.HybridGains` and
explains each one (value, formula, the numbers it came from). The reasoning and the
formulas are in docs/gain_design.md; in short, with M_i(t) = D_ii(q_d(t)) + J0_i sampled
over the run:

- κ = γ (the theorem's condition 1) γ ≥ max{1, κ} at its boundary: it maximises the slow
  root 2γκ/(γ²+κ) and the low-frequency stiffness γ²Γκ·K_N, both capped by γ ≥ κ);
- the fast pair: with I = I_d each joint closes M s²(s+2γ) + K_N γ²Γ((γ²+κ)s + 2γκ) = 0,
  a fast pair of frequency ω = √(K_N Γ γ²(γ²+κ)/M) decaying at ≈ γ. A loop delay τ costs it
  ω²τ/2 of decay; the zero-order hold (Ts/2) and the one-sample current loop of the
  sgn relay (Ts) give τ = 3Ts/2, so ω_Ts = √(4 f γ/(3 Ts)) keeps (1 − f) of the decay
  (f = ``decay_fraction``). ω_i = min(ω_Ts, R0_i/L0_i) (below the electrical corner);
- Γ_i = s_i · ω_i² · M_min,i / (K_N0,i γ²(γ²+κ)): every joint gets the same loop at its
  lightest posture on the run (ω never above ω_i). The inertia coupling and the adaptation's
  stiffness K_NΣ_j(σW)_jΦa,ij² lift the coupled fast modes above ω: every mode of
  M(q) q̈ = −K(q) q along q_d is held inside the sampled-data limit ω_Ts/√f by scales s_i ≤ 1
  of Γ_i and σ_i on the joints that carry it (Newton steps on the mode's stiffness shares);
- σW (eq. (9) with per-parameter weights W, :func:`adaptation_directions`): row i adapts along
  its parameters' uncertainties squared at a row scale σ_i, λ_a,i = σ_iψ_i/(γ³Γ_i),
  ψ_i = mean Σ_j v_jΦa,ij²; σ_i gives λ_a = ``adaptation_rate`` (default the slow root),
  capped so that the row's adaptation stiffness σ_iK_Nψ_i stays below ``adaptation_stiffness``
  × its fast-pair stiffness; σ is σW's largest entry, W = σW/σ;
- δ̂(0) = δ of the actuator file (eq. (16)); η_k such that under the relay's steady chatter
  δ̂_k grows by ``delta_growth`` × δ_k over the run (eqs. (18)–(20));
- Π: ``projection_margin`` = 2 × ``uncertainty`` (the declared relative model uncertainty),
  the per-block floor of :func:`~rledctl.control.hybrid.projection_set`;
- with a declared set of plants (``declared``, :class:`UncertaintyBounds` from a scenario's
  ``uncertainty`` section): M_min and the coupling over its vertices, W from its hull, σ_i
  sized so that the worst vertex's parameter error is learnt within the run (on the run's
  own excitation), Π joined with the hull of its α_ak;
- ``saturate_voltage`` whenever the actuator file gives a voltage limit on every joint;
  ``w_bar0: zero_w`` (no filter kick at t = 0); plain sgn(Ĩ).

Cost: one CRBA and one Φa evaluation per sample (200 samples), one generalised eigenproblem per
sample and step of the coupled-mode scaling: 30–90 ms for a 6–7-dof arm.
The module holds the returned record (:class:`GainDesign`, :class:`GainExplanation`) and the
design.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from rledctl.control.gains import HybridGains
from rledctl.errors import ConfigError
from rledctl.formats import format_value as fmt
from rledctl.formats import jsonable
from rledctl.model.friction import JointFriction, uncompensated_torque

__all__ = [
    "DESIGNED",
    "KNOWN_SHARE",
    "adaptation_directions",
    "GainDesign",
    "GainExplanation",
    "UncertaintyBounds",
    "design_gains",
    "joint_inertia_range",
    "HORIZON",
]


#: The fields of the design (those of HybridGains it sets).
DESIGNED = (
    "kappa",
    "gamma_sq",
    "Gamma",
    "sigma",
    "adaptation_weights",
    "eta",
    "delta_hat0",
    "projection_margin",
    "saturate_voltage",
    "w_bar0",
)


@dataclass(frozen=True)
class GainExplanation:
    """One designed gain: its value, the formula and the numbers it came from."""

    name: str
    value: Any
    formula: str
    inputs: dict[str, Any] = field(default_factory=dict)
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-able fields."""
        return jsonable(
            {
                "name": self.name,
                "value": self.value,
                "formula": self.formula,
                "inputs": self.inputs,
                "reason": self.reason,
            }
        )


@dataclass(frozen=True)
class GainDesign:
    """The result of :func:`design_gains`.

    Attributes:
        gains: mapping for :meth:`HybridGains.from_dict` (``gamma_sq``, ``kappa``, ``Gamma``
            per joint, ``sigma``, ``eta``, ``delta_hat0``, ...), overrides applied.
        explanations: name → :class:`GainExplanation`, one per designed field.
        joints: per-joint numbers (names, M range, ω, stiffness, λ_a, ...), lists (n,).
        overridden: the names the caller overrode (their value is the caller's).
        warnings: one line each: what the design could not meet.
    """

    gains: dict[str, Any]
    explanations: dict[str, GainExplanation]
    joints: dict[str, Any]
    overridden: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()

    def hybrid_gains(self) -> HybridGains:
        """The designed :class:`HybridGains`."""
        return HybridGains.from_dict(self.gains)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: gains, explanations, joints, overridden, warnings."""
        return jsonable(
            {
                "gains": self.gains,
                "explanations": {k: e.to_dict() for k, e in self.explanations.items()},
                "joints": self.joints,
                "overridden": list(self.overridden),
                "warnings": list(self.warnings),
            }
        )

    def format(self) -> str:
        """Human-readable: one line per gain (value = formula, inputs), then warnings."""
        lines = ["gains: auto (docs/gain_design.md)"]
        for name, e in self.explanations.items():
            tag = " (overridden)" if name in self.overridden else ""
            value = self.gains.get(name, e.value)
            if name == "adaptation_weights" and value is not None:  # p numbers: their range
                w = np.asarray(value, float)
                text = f"{w.size} weights in [{w.min():.3g}, {w.max():.3g}]"
            else:
                text = fmt(value, 4)
            lines.append(f"  {name} = {text}{tag}: {e.formula}")
            if e.reason:
                lines.append(f"      {e.reason}")
        lines += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def _explanations(gains, **k) -> dict[str, GainExplanation]:
    g = k["gamma"]
    E = GainExplanation
    out = {
        "gamma_sq": E(
            "gamma_sq",
            gains["gamma_sq"],
            f"γ = {g:.4g}: fast-pair decay ≈ γ − γκ/(γ²+κ) = {g - k['slow'] / 2:.3g} 1/s, "
            f"≥ 10× the slow root {k['slow']:.3g} 1/s",
            {"gamma": g},
            "γ sets the damping of the fast pair (the filter pole 2γ of (8)); the slow root "
            "2γκ/(γ²+κ) stays below 2 1/s whenever γ ≥ κ",
        ),
        "kappa": E(
            "kappa",
            gains["kappa"],
            "κ = γ (Theorem 1): γ ≥ max{1, κ} at its boundary",
            {"gamma": g},
            "the largest κ the theorem allows: maximises the slow root 2γκ/(γ²+κ) and the "
            "low-frequency stiffness K_N γ²Γκ",
        ),
        "Gamma": E(
            "Gamma",
            gains["Gamma"],
            "Γ_i = s_i ω_i² M_min,i / (K_N0,i γ²(γ²+κ)), ω_i = min(√(4fγ/(3Ts)), R0_i/L0_i), "
            "s_i ≤ 1 on the joints that carry a coupled fast mode above ω_Ts/√f along q_d "
            "(stiffness K_N(γ²Γ(γ²+κ) + σ_iψ_i), inertia M(q)), by their share of it",
            {
                "Ts": k["Ts"],
                "f": k["f"],
                "omega_Ts": k["omega_Ts"],
                "omega_electrical": k["omega_e"],
                "M_min": k["M_min"],
                "coupling": k["coupling"],
                "KN0": k["KN0"],
                "scale": k["scale"],
                "omega_max": k["omega_max"],
            },
            f"every joint the same fast pair ω = {k['omega_Ts']:.4g} rad/s at its lightest "
            "posture on the run; the zero-order hold and the one-sample current loop "
            f"(delay 3Ts/2) cost ω²·3Ts/4 = f·γ = {k['f'] * g:.3g} 1/s of its decay",
        ),
        "sigma": E(
            "sigma",
            gains["sigma"],
            (
                f"σ = max_j (σW)_j, σW = σ_i v on row i, σ_i = min(λ_a γ³Γ_i/ψ_i "
                "[, the declared set's need], c_a γ²(γ²+κ)Γ_i/ψ_i), ψ_i = mean Σ_j v_j Φa,ij², "
                f"λ_a = {k['lam_target']:.3g} 1/s, c_a = {k['c_a']:g}"
                if k["weighting"] == "parameters"
                else f"σ = min(max_i λ_a γ³Γ_i/‖Φa,i‖², min_i c_a γ²(γ²+κ)Γ_i/‖Φa,i‖²), "
                f"λ_a = {k['lam_target']:.3g} 1/s, c_a = {k['c_a']:g}"
            ),
            {
                "phi_sq": k["phi_sq"],
                "weighted_phi_sq": k["psi"],
                "sigma_row": k["sigma_row"],
                "adaptation_rate": k["lam_a"],
            },
            "α̂ learns a constant parameter error along row i's dominant (weighted) Φa "
            "direction at λ_a,i = σ_iψ_i/(γ³Γ_i) (averaged over q_d); each row's adaptation "
            "stiffness σ_iK_Nψ_i is capped by its fast pair's",
        ),
        "adaptation_weights": E(
            "adaptation_weights",
            gains.get("adaptation_weights"),
            "W = σ_i v / σ on row i's block, v_j = r_j² + floor (r_j: the parameter's declared "
            "range's half-width, or u|α̂(0)_j|; the floor keeps 5 % of the row's stiffness for "
            "the parameters it leaves fixed)"
            if k["weighting"] == "parameters"
            else "W = I (uniform)",
            {"weighting": k["weighting"]},
            "the adaptation stiffness is spent on the columns that carry uncertain parameters; "
            "any positive diagonal W keeps the paper's Lyapunov argument (V of (26) with "
            "K_Na(σW)⁻¹)",
        ),
        "eta": E(
            "eta",
            gains["eta"],
            "η_k = g·δ_k / (T·x_k·‖Ĩ‖), x = (‖İ_p‖, ‖I_d‖, ‖q̇_d‖), ‖Ĩ‖ = ‖ρTs/(2L0)‖",
            {
                "growth": k["growth"],
                "T": k["T"],
                "x_ref": k["x_ref"],
                "I_tilde_chatter": k["I_tilde_ref"],
            },
            "under the relay's steady chatter δ̂ grows by g·δ over the run: δ̂ stays near the "
            "known bound instead of drifting (eqs. (18)–(20))",
        ),
        "delta_hat0": E(
            "delta_hat0",
            gains["delta_hat0"],
            f"δ̂(0) = δ of {k['source']} (eq. (16))",
            {"delta": k["delta"], "declared_motor_deviation": k["declared_dev"]},
            "the known bound: the robust term of (17) covers the electrical mismatch from t = 0"
            + (
                "; kept for a declared set whose motor deviations exceed it (a larger relay "
                "amplitude costs more chatter than it buys; η lets δ̂ grow)"
                if k["declared_dev"] is not None
                else ""
            ),
        ),
        "projection_margin": E(
            "projection_margin",
            gains["projection_margin"],
            f"2 × uncertainty = 2 × {k['uncertainty']:g}: Π = α̂(0) ± (2u|α̂(0)| + floor)"
            + (
                ", joined with the declared set's α_ak hull ± (¼ width + floor) (theta_min, "
                "theta_max)"
                if k["declared_dev"] is not None
                else ""
            ),
            {"uncertainty": k["uncertainty"]},
            "the true α_ak inside Π with a factor 2 on the declared relative uncertainty",
        ),
        "saturate_voltage": E(
            "saturate_voltage",
            gains["saturate_voltage"],
            "on when the actuator file gives a voltage limit on every joint",
            {"voltage_limit": k["u_lim"]},
        ),
        "w_bar0": E(
            "w_bar0",
            gains["w_bar0"],
            "zero_w: w(0) = 0, I_d(0) = −γ²Γκ q̃(0) (no filter kick)",
        ),
    }
    return {name: out[name] for name in DESIGNED if name != "adaptation_weights" or name in gains}


@dataclass(frozen=True)
class UncertaintyBounds:
    """What a declared set of plants (a scenario's ``uncertainty``: :mod:`rledctl.sim.
    uncertainty`) tells the design, as numbers.

    Attributes:
        alpha_lo, alpha_hi: (p,) per-component hull of every declared plant's α_ak (eq. (5)).
        alpha_vertices: (V, p) α_ak of the set's vertices; vertex_labels: their names.
        M_min: (n,) the lightest D_ii + J over the vertices along q_d [kg·m²].
        coupling: the largest λ_max(M_min^½ M(q)⁻¹ M_min^½) over the vertices along q_d.
        motor_deviation: (max|L−L0|, max|R−R0|, max|Ke−Ke0|) over the set (eq. (16)).
    """

    alpha_lo: np.ndarray
    alpha_hi: np.ndarray
    alpha_vertices: np.ndarray
    vertex_labels: tuple[str, ...]
    M_min: np.ndarray
    coupling: float
    motor_deviation: np.ndarray


#: Shortest horizon [s] over which q_d is sampled and δ̂'s growth is stated.
HORIZON = 10.0


def joint_inertia_range(robot, J, q_samples: np.ndarray) -> dict[str, np.ndarray]:
    """M(q) = D(q) + diag(J) of eq. (1) at the samples q (N, n): its diagonal's range.

    Args:
        robot: a :class:`~rledctl.model.robot.RobotModel` (the nominal model).
        J: rotor inertias J (n,) [kg·m²] (the controller's J0 for the design).
        q_samples: (N, n) joint coordinates [rad, m].

    Returns:
        ``{"M_min", "M_max"}`` (n,) [kg·m²], ``"coupling"``: max over the samples of
        λ_max(M_min^½ M(q)⁻¹ M_min^½) (≥ 1; 1 for a diagonal M), and ``"M"``: M(q) at the
        samples (N, n, n).
    """
    Ms = robot.inertia(np.atleast_2d(q_samples), J)
    diag = np.diagonal(Ms, axis1=1, axis2=2)
    M_min, M_max = diag.min(axis=0), diag.max(axis=0)
    s = np.sqrt(M_min)
    coupling = max(
        float(np.max(np.linalg.eigvalsh(s[:, None] * np.linalg.inv(M) * s[None, :]))) for M in Ms
    )
    return {"M_min": M_min, "M_max": M_max, "coupling": max(1.0, coupling), "M": Ms}


def design_gains(
    regressor,
    robot,
    actuators,
    trajectory,
    Ts: float,
    *,
    duration: float | None = None,
    uncertainty: float = 0.5,
    gamma: float = 20.0,
    decay_fraction: float = 0.4,
    adaptation_rate: float | None = None,
    adaptation_stiffness: float = 1.0,
    adaptation_weighting: str = "parameters",
    delta_growth: float = 0.1,
    tracking_error: float = 1e-3,
    samples: int = 200,
    overrides: Mapping[str, Any] | None = None,
    declared: UncertaintyBounds | None = None,
) -> GainDesign:
    """Every gain of eqs. (6)–(20) from the nominal model, the actuators and Ts.

    Args:
        regressor: the arm's :class:`~rledctl.symbolic.regressor.AugmentedRegressor` (Φa of
            eq. (4), α_ak of eq. (5)).
        robot: the nominal :class:`~rledctl.model.robot.RobotModel` (D(q) of eq. (1)).
        actuators: the :class:`~rledctl.model.actuators.ActuatorSet`; only the controller's
            nominal L0, R0, KN0, J0, the δ of eq. (16) and ``voltage_limit`` are used.
        trajectory: q_d(t) (its range over the run sets M_i's range and Φa's size).
        Ts: sample period [s].
        duration: the run's length [s] (default: the trajectory's, or 10 s if periodic).
        uncertainty: declared relative model uncertainty u (Π's half-width is 2u·|α̂(0)|).
        gamma: γ of eqs. (6)–(8) (a pure number); fast-pair decay ≈ γ [1/s]. Lowered to
            0.01/Ts if the filter pole 2γ would not be resolved (2γTs > 0.02).
        decay_fraction: f, the share of the fast pair's decay γ the loop delay may use.
        adaptation_rate: target λ_a [1/s] of the α̂ learning (default: the slow root
            2γκ/(γ²+κ): α̂ learns as fast as the slow loop settles).
        adaptation_stiffness: cap of the α̂ stiffness K_N Σ_j (σW)_j Φa,ij² over the fast-pair
            stiffness K_N γ²Γ(γ²+κ).
        adaptation_weighting: ``"parameters"`` (default): σW of (9) per parameter, each row
            at its own scale along its parameters' uncertainties squared
            (:func:`adaptation_directions`); ``"uniform"``: W = I, one σ for every row (the
            paper's; the rule before issue 29's iiwa).
        delta_growth: relative growth of δ̂ over the run under the relay's steady chatter.
        tracking_error: e [rad], the scale of |q̃| at which the relay chatter and ‖İ_p‖ are
            estimated for η, and against which the expected static error is reported.
        samples: points of q_d(t) sampled over [0, duration].
        overrides: HybridGains fields that replace the designed ones (``gamma`` or
            ``gamma_sq`` also re-derive what depends on γ).
        declared: the declared set of plants (:class:`UncertaintyBounds`): the design then
            holds for every plant of it — M_min and λ_c over its vertices, σ sized so that the
            worst vertex's parameter error is learnt within the run (docs/gain_design.md,
            "Designing for a declared set"), Π holding the hull of its α_ak; δ̂(0) stays the
            actuator file's δ (a larger relay amplitude costs more chatter than it buys).

    Returns:
        The :class:`GainDesign` (gains, explanations, per-joint numbers, warnings).

    Raises:
        ConfigError: bad arguments or an unknown override.
    """
    overrides = dict(overrides or {})
    _check_overrides(overrides)
    if "gamma_sq" in overrides:
        gamma = math.sqrt(float(overrides["gamma_sq"]))
    elif "gamma" in overrides:
        gamma = float(overrides["gamma"])
    for name, value in (
        ("Ts", Ts),
        ("gamma", gamma),
        ("uncertainty", uncertainty),
        ("decay_fraction", decay_fraction),
        ("tracking_error", tracking_error),
    ):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(f"design_gains: {name} must be a positive number, got {value!r}")
    if not decay_fraction < 1.0:
        raise ConfigError(f"design_gains: decay_fraction must be < 1, got {decay_fraction}")
    n = robot.n
    warnings: list[str] = []
    names = list(robot.joint_names)
    KN0 = np.asarray(actuators.KN0, float)
    L0, R0 = np.asarray(actuators.L0, float), np.asarray(actuators.R0, float)
    J0 = np.asarray(actuators.J0, float)
    delta = np.asarray(actuators.delta, float)
    u_lim = np.asarray(actuators.voltage_limit, float)

    # ---- the run: q_d(t) sampled over [0, T]
    T = duration if duration is not None else trajectory.duration
    if not (T is not None and math.isfinite(T) and T > 0):
        T = HORIZON
    T_run = float(T)  # the run's own length: the declared set's errors are learnt within it
    T = max(float(T), HORIZON)  # the design is the trajectory's, not the run's length
    t = np.linspace(0.0, float(T), max(int(samples), 2))
    q_d, qd_dot, qd_ddot, _ = trajectory.evaluate(t)
    inertia = joint_inertia_range(robot, J0, q_d)
    M_min, M_max, coupling = inertia["M_min"], inertia["M_max"], inertia["coupling"]
    if declared is not None:  # the lightest declared plant sets the fast pair's limit
        M_min = np.minimum(M_min, np.asarray(declared.M_min, float))
        coupling = max(coupling, float(declared.coupling))
    phi = np.asarray(regressor.phi_a(q_d, qd_dot, qd_ddot))  # (N, n, p)
    alpha0 = np.asarray(regressor.alpha_ak(robot, actuators.nominal()), float)
    I_ff = phi @ alpha0  # (N, n) [A]: the nominal current along q_d (eqs. (4), (5))
    tau_ff = I_ff * KN0  # [N·m]
    phi_sq = np.mean(np.sum(phi**2, axis=2), axis=0)  # (n,) mean ‖Φa,i‖² over the run

    # ---- γ, κ
    gamma_in = gamma
    if 2.0 * gamma * Ts > 0.02:
        gamma = 0.01 / Ts
        warnings.append(
            f"γ lowered from {gamma_in:g} to 0.01/Ts = {gamma:g}: the filter pole 2γ of (8) "
            f"must be resolved by Ts = {Ts:g} s (2γTs ≤ 0.02)"
        )
    kappa = float(overrides.get("kappa", gamma))
    g2 = gamma * gamma
    slow = 2.0 * gamma * kappa / (g2 + kappa)  # the slow real root [1/s]

    # ---- fast pair: ω_i = min(ω_Ts, R0/L0); Γ_i = ω_i² M_min,i / (K_N γ²(γ²+κ) λ_c)
    tau_loop = 1.5 * Ts
    omega_Ts = math.sqrt(2.0 * decay_fraction * gamma / tau_loop)
    omega_e = R0 / L0
    omega = np.minimum(omega_Ts, omega_e)
    hf = g2 * (g2 + kappa)  # γ²(γ²+κ)
    # the coupled fast mode (up to √λ_c above ω) is held inside the limit below, with σ
    coupled_scale = 1.0
    Gamma = omega**2 * M_min / (KN0 * hf)
    if "Gamma" in overrides:
        Gamma = np.broadcast_to(np.asarray(overrides["Gamma"], float), (n,)).copy()
    # ---- σW: the adaptation σW of (9), W = diag(w) per parameter. Row i's parameters adapt
    # along v (the squares of their uncertainties, `adaptation_directions`) at a row scale σ_i:
    # σW = σ_i v on row i's block. Its weighted excitation ψ_i = mean Σ_j v_j Φa,ij² sets
    # λ_a,i = σ_iψ_i/(γ³Γ_i) and the α̂ stiffness σ_iK_Nψ_i ≤ c_a K_N γ²Γ_i(γ²+κ).
    lam_target = slow if adaptation_rate is None else float(adaptation_rate)
    if adaptation_weighting not in ("parameters", "uniform"):
        raise ConfigError(
            "design_gains: adaptation_weighting must be 'parameters' or 'uniform', got "
            f"{adaptation_weighting!r}"
        )
    if adaptation_weighting == "parameters":
        v = adaptation_directions(regressor, phi, alpha0, uncertainty, declared)
    else:
        v = np.ones(regressor.m_total)
    if "adaptation_weights" in overrides:
        v = np.broadcast_to(np.asarray(overrides["adaptation_weights"], float), v.shape).copy()
    psi_t = phi**2 @ v  # (N, n) ψ_i(t) = Σ_j v_j Φa,ij(q_d(t))² (row i's block only)
    psi = np.mean(psi_t, axis=0)  # (n,)
    safe_psi = np.where(psi > 0, psi, np.inf)
    excited = psi > 0
    uniform = adaptation_weighting == "uniform" and "adaptation_weights" not in overrides

    def adaptation(Gamma):
        """σ_i per row at Γ: the rate λ_a (or the declared set's need), capped by c_a."""
        need = lam_target * gamma**3 * Gamma / safe_psi
        cap = adaptation_stiffness * Gamma * hf / safe_psi
        learn = None
        if declared is not None and np.any(excited):
            learn = _learning_need(
                regressor, phi, t, alpha0, declared, gamma, kappa, Gamma, T_run, tracking_error, v
            )
            need = np.maximum(need, learn["k_need"] * gamma**3 * Gamma)
        if not np.any(excited):
            row = np.zeros(n)
        elif uniform:  # one σ for every row (the paper's scalar): the largest need, smallest cap
            row = np.full(n, float(min(np.max(need[excited]), np.min(cap[excited]))))
        else:  # per row: each row its own need, capped by its own stiffness
            row = np.where(excited, np.minimum(need, cap), 0.0)
            if learn is not None:
                row = _short_rows(row, need, cap, learn, lam_target, Gamma, gamma, hf, psi)
        if "sigma" in overrides:  # σ is the scale of σW: W keeps the design's shape
            top = float(np.max(regressor.expand_rows(row) * v, initial=0.0))
            row = row * (float(overrides["sigma"]) / top if top > 0 else 0.0)
        return row, need, cap, learn

    sigma_row, sigma_need, sigma_cap, learn = adaptation(Gamma)

    # ---- the coupled fast modes with the adaptation stiffness: along q_d the fast pairs are
    # the modes of M(q) q̈ = −K(q) q, K = diag(K_N0,i (γ²Γ_i(γ²+κ) + σ_iψ_i(q))) (Φa's rows
    # have disjoint parameters, so the adaptation's stiffness K_NΦaσWΦaᵀ is diagonal); every
    # mode must stay inside the sampled-data limit ω_Ts²/f (the delay 3Ts/2 takes the whole
    # decay γ there). A mode above it is lowered on the joints that carry it: Γ_i and σ_i of
    # joint i scale together (λ_a kept) by (limit/ω²)^{p_i/Σp²}, p_i = x_i²K_i/Σ_j x_j²K_j its
    # share of the mode's stiffness (∂ln ω²/∂ln K_i = p_i: a Newton step), until no mode is
    # above the limit; joints no such mode moves keep their Γ (a mode every joint carries
    # equally gets the former uniform scale).
    light = float(np.max(inertia["M_min"] / M_min))  # ≥ 1 when a declared plant is lighter
    limit_sq = omega_Ts**2 / decay_fraction
    adjust = not ({"Gamma", "sigma"} & set(overrides))

    def top_mode(scale):
        """The highest ω² over q_d at the joint scales, its mode and stiffness."""
        K_t = KN0 * scale * (Gamma * hf + psi_t * sigma_row)  # (N, n)
        best = (0.0, None, None)
        for M, K in zip(inertia["M"], K_t, strict=True):
            lam, vec = scipy.linalg.eigh(np.diag(K), M)
            if light * lam[-1] > best[0]:
                best = (light * float(lam[-1]), vec[:, -1], K)
        return best

    joint_scale = np.ones(n)
    omega_max_sq, mode, K_top = top_mode(joint_scale)
    first_omega_max_sq = omega_max_sq
    for _ in range(100):
        if not adjust or omega_max_sq <= limit_sq * (1.0 + 1e-6) or mode is None:
            break
        share = mode**2 * K_top / float(np.sum(mode**2 * K_top))
        # Newton on ln ω²: Σ_i p_i ln s_i = ln(limit/ω²) along s_i ∝ p_i; a step that lands
        # below the limit is shortened (bisection on its fraction) to land on it
        step = (limit_sq / omega_max_sq) ** (share / float(share @ share))
        trial = top_mode(joint_scale * step)
        if trial[0] < limit_sq * (1.0 - 1e-4):
            lo, hi = 0.0, 1.0
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                trial = top_mode(joint_scale * step**mid)
                lo, hi = (mid, hi) if trial[0] > limit_sq else (lo, mid)
                if hi - lo < 1e-6:
                    break
            step = step**hi
            trial = top_mode(joint_scale * step)
        joint_scale = joint_scale * step
        omega_max_sq, mode, K_top = trial
    if adjust and np.any(joint_scale < 1.0):
        Gamma = Gamma * joint_scale
        sigma_row = sigma_row * joint_scale
        coupled_scale = joint_scale
        low = np.flatnonzero(joint_scale < 0.999)
        warnings.append(
            f"Γ and σ scaled on {', '.join(names[i] for i in low)} by "
            f"{fmt(joint_scale[low], 3)}: the coupled fast modes with the adaptation stiffness "
            f"reach ω_max = {math.sqrt(first_omega_max_sq):.4g} rad/s > the sampled-data limit "
            f"ω_Ts/√f = {math.sqrt(limit_sq):.4g} rad/s on those joints (λ_a kept)"
        )
    k_row = sigma_row / (gamma**3 * Gamma)  # the learning rate k_i of every row, kept
    if learn is not None and "sigma" not in overrides:
        short = np.flatnonzero(excited & (k_row < 0.999 * learn["k_need"]))
        if short.size:
            warnings.append(
                "σ capped by the adaptation stiffness below what the declared set needs on "
                f"{', '.join(names[i] for i in short)}: its worst parameter error may not be "
                "learnt within the run"
            )
    sigma_vec = regressor.expand_rows(sigma_row) * v  # σW (p,)
    sigma = float(np.max(sigma_vec, initial=0.0))
    lam_a = sigma_row * psi / (gamma**3 * Gamma)
    slow_learners = [names[i] for i in np.flatnonzero(excited & (lam_a < 0.999 * lam_target))]
    if slow_learners and "sigma" not in overrides:
        warnings.append(
            f"σ capped by the adaptation stiffness: {', '.join(slow_learners)} learn α̂ at "
            f"λ_a = {fmt(lam_a[excited & (lam_a < lam_target)], 4)} 1/s < {lam_target:.3g} 1/s"
        )
    omega_at_min = np.sqrt(KN0 * Gamma * hf / M_min)
    omega_at_max = np.sqrt(KN0 * Gamma * hf / M_max)
    stiffness = KN0 * Gamma * g2 * kappa  # low-frequency stiffness K_N γ²Γκ [N·m/rad]
    torque_unc = uncertainty * np.max(np.abs(tau_ff), axis=0)  # [N·m]
    static_error = torque_unc / stiffness  # [rad] before α̂ has learnt
    # the friction the law's columns leave (docs/friction.md): its columns' share known to
    # the declared relative uncertainty, the rest whole; over the static stiffness
    nominal_f = regressor.friction_from(alpha0, KN0) if regressor.friction_terms else None
    file_f = JointFriction.build(n, viscous=robot.joint_damping, coulomb=robot.joint_friction)
    believed = nominal_f or file_f
    friction_torque = uncompensated_torque(
        believed.scaled(1.0 + uncertainty, 1.0 + uncertainty),
        regressor.friction_terms,
        believed,
        np.max(np.abs(qd_dot), axis=0),
    )
    friction_error = friction_torque / stiffness
    for i in np.flatnonzero(friction_error > tracking_error):
        what = (
            f"friction its columns leave until α̂ learns it (±{uncertainty:g} of the nominal)"
            if regressor.friction_terms
            else "friction the law does not compensate"
        )
        advice = (
            "α̂ must learn it within the run (σ) or the loop be stiffer"
            if regressor.friction_terms
            else "controller.friction: [viscous, coulomb] compensates it"
        )
        warnings.append(
            f"joint '{names[i]}': {what}, {friction_torque[i]:.3g} N·m, leaves ≈ "
            f"{friction_error[i]:.3g} rad of static error > {tracking_error:g} rad ({advice})"
        )
    for i in np.flatnonzero(omega_e < omega_Ts):
        warnings.append(
            f"joint '{names[i]}': fast pair held at the electrical corner R0/L0 = "
            f"{omega_e[i]:.4g} rad/s (below the sampled-data limit {omega_Ts:.4g} rad/s)"
        )

    # ---- δ̂(0), η: δ̂_k grows by delta_growth·δ_k over T under the steady chatter
    w_ref = g2 * tracking_error  # |w| for |q̃| = e at the fast pair's frequencies
    x_ref = np.array(
        [
            float(np.linalg.norm(2.0 * gamma**3 * Gamma * w_ref)),  # ‖İ_p‖ (15) [A/s]
            float(np.max(np.linalg.norm(I_ff, axis=1))),  # ‖I_d‖ [A]
            float(np.max(np.linalg.norm(qd_dot, axis=1))),  # ‖q̇_d‖ [rad/s]
        ]
    )
    rho_ref = float(delta @ x_ref)  # [V] of (17) at δ̂ = δ
    chatter = rho_ref * Ts / (2.0 * L0)  # [A] per joint
    I_tilde_ref = float(np.linalg.norm(chatter))
    denom = T * x_ref * I_tilde_ref
    eta = np.where(
        (denom > 0) & (delta > 0), delta_growth * delta / np.where(denom > 0, denom, 1), 0
    )

    # ---- Π, saturation
    margin = 2.0 * uncertainty
    saturate = bool(np.all(np.isfinite(u_lim)))
    theta = None
    if declared is not None:
        theta = _declared_box(regressor, alpha0, margin, declared)

    gains: dict[str, Any] = {
        "kappa": kappa,
        "gamma_sq": g2,
        "Gamma": [float(x) for x in Gamma],
        "sigma": sigma,
        "eta": [float(x) for x in eta],
        "delta_hat0": [float(x) for x in delta],
        "projection_margin": margin,
        "saturate_voltage": saturate,
        "w_bar0": "zero_w",
    }
    if sigma > 0 and not np.allclose(sigma_vec, sigma, rtol=0.0, atol=0.0):
        gains["adaptation_weights"] = [float(x) for x in sigma_vec / sigma]
    if theta is not None:
        gains["theta_min"], gains["theta_max"] = (list(map(float, t)) for t in theta)
    for key, value in overrides.items():
        if key != "gamma":
            gains[key] = value
    gains.pop("gamma", None)

    # ---- peak current at t = 0 per unit error, holding current against the voltage limit
    stall = u_lim / R0
    peak_per_rad = g2 * Gamma * kappa  # I_d(0) = γ²Γκ q̃(0) with w(0) = 0 [A/rad]
    hold = np.max(np.abs(I_ff), axis=0)
    for i in np.flatnonzero(np.isfinite(u_lim) & (R0 * hold > u_lim)):
        warnings.append(
            f"joint '{names[i]}': holding the arm along q_d needs R0·|I| = "
            f"{R0[i] * hold[i]:.3g} V > voltage limit {u_lim[i]:.3g} V (|I| = {hold[i]:.3g} A "
            f"for {np.max(np.abs(tau_ff[:, i])):.3g} N·m)"
        )
    joints = {
        "names": names,
        "M_min": M_min,
        "M_max": M_max,
        "coupling": coupling,
        "omega_limit_Ts": omega_Ts,
        "omega_electrical": omega_e,
        "omega": omega_at_min,
        "omega_at_M_max": omega_at_max,
        "stiffness": stiffness,
        "torque_uncertainty": torque_unc,
        "static_error": static_error,
        "friction_torque": friction_torque,
        "friction_static_error": friction_error,
        "phi_sq": phi_sq,
        "weighted_phi_sq": psi,
        "sigma_row": sigma_row,
        "sigma_row_need": sigma_need,
        "sigma_row_cap": sigma_cap,
        "adaptation_rate": lam_a,
        "chatter_current": chatter,
        "peak_current_per_rad": peak_per_rad,
        "stall_current": stall,
        "holding_current": hold,
        "slow_root": -slow,
        "fast_pair_decay": -(gamma - slow / 2.0),
    }
    if learn is not None:  # the declared set: its worst error and the rate that learns it
        joints["declared_static_error"] = learn["initial_error"] * (
            learn_scale := np.asarray(learn["Gamma"], float) / Gamma
        )
        joints["declared_worst_vertex"] = learn["worst_vertex"]
        joints["declared_adaptation_need"] = learn["k_need"]
        joints["declared_adaptation_rate"] = sigma_row / (gamma**3 * Gamma)
        del learn_scale
    expl = _explanations(
        gains,
        gamma=gamma,
        kappa=kappa,
        slow=slow,
        Ts=Ts,
        f=decay_fraction,
        omega_Ts=omega_Ts,
        omega_e=omega_e,
        M_min=M_min,
        coupling=coupling,
        KN0=KN0,
        scale=coupled_scale,
        omega_max=math.sqrt(omega_max_sq),
        lam_target=lam_target,
        lam_a=lam_a,
        phi_sq=phi_sq,
        psi=psi,
        sigma_row=sigma_row,
        weighting=adaptation_weighting,
        c_a=adaptation_stiffness,
        x_ref=x_ref,
        I_tilde_ref=I_tilde_ref,
        T=T,
        delta=delta,
        growth=delta_growth,
        uncertainty=uncertainty,
        declared_dev=None if declared is None else np.asarray(declared.motor_deviation, float),
        u_lim=u_lim,
        source=getattr(actuators, "source", "<actuators>"),
    )
    return GainDesign(
        gains=gains,
        explanations=expl,
        joints=jsonable(joints),
        overridden=tuple(k for k in overrides if k in gains or k == "gamma"),
        warnings=tuple(warnings),
    )


def _short_rows(row, need, cap, learn, lam_target, Gamma, gamma, hf, psi) -> np.ndarray:
    """σ_i of the rows whose declared need exceeds their cap: the share a = σ_iψ_i/(Γ_i γ²(γ²+κ))
    of the fast-pair stiffness spent on the adaptation, between the rate target's and the cap
    c_a, that minimises the predicted last-quarter error (1 + a)·rms_i(k(a)), k = a γ²(γ²+κ)/
    (γ³ψ_i): the sampled-data limit bounds the joint's whole stiffness K_N Γ_i γ²(γ²+κ)(1 + a),
    so the static stiffness Γ_i it leaves is ∝ 1/(1 + a) while the learning rate grows with a
    (docs/gain_design.md). A need the cap cannot meet buys less learning than the stiffness it
    costs: on the iiwa's elbow (need 33× the cap) the minimum is well below the cap."""
    out = row.copy()
    for i in np.flatnonzero((need > cap) & (psi > 0)):
        a_cap = cap[i] * psi[i] / (Gamma[i] * hf)
        a_min = min(a_cap, lam_target * gamma**3 / hf)
        grid = np.geomspace(max(a_min, 1e-6), a_cap, 41) if a_cap > 0 else np.array([0.0])
        cost = [(1.0 + a) * learn["rms"][i](a * hf / (gamma**3 * psi[i])) for a in grid]
        out[i] = float(grid[int(np.argmin(cost))]) * Gamma[i] * hf / psi[i]
    return out


#: Share of a row's adaptation stiffness kept by the parameters its uncertainty leaves
#: (nearly) fixed: the floor of :func:`adaptation_directions`.
KNOWN_SHARE = 0.05


def adaptation_directions(regressor, phi, alpha0, uncertainty: float, declared=None) -> np.ndarray:
    """v (p,): the shape of the adaptation weights W of (9) within each row's block.

    v_j = r_j² + f_i: r_j the parameter's uncertainty — the declared set's hull half-width
    ½(α_hi − α_lo)_j (:class:`UncertaintyBounds`), or u·|α̂(0)_j| (u = ``uncertainty``)
    without one — and f_i a per-row floor such that f_i Σ_j g_ij = ``KNOWN_SHARE`` ×
    Σ_j r_j² g_ij, g_ij = mean over q_d of Φa,ij² (``phi`` (N, n, p)): the parameters a row's
    uncertainty leaves fixed keep 5 % of its adaptation stiffness (W > 0: the argument of
    (25)–(30) holds; an error outside the declared set is still learnt, slowly). With
    σW = σ_i v on row i, a parameter error d leaves q̃_i ∝ Φa,i d and is learnt along
    V^½Φa,iᵀΦa,iV^½ in units of its uncertainty (β = V^{−½}α̃): the stiffness budget
    σ_iK_NΣ_j v_jΦa,ij² is spent on the columns that carry the uncertain parameters, not on
    the ones that carry known ones (a 7-dof arm's gravity columns of zero-mass-moment
    parameters, g² ≈ 96 each, dominate ‖Φa,i‖² on the iiwa: docs/gain_design.md). A row
    whose parameters are all known gets v = 1. Units: [A²·(α_ak units)²] (σ absorbs them).
    """
    if declared is not None:
        r = 0.5 * (np.asarray(declared.alpha_hi, float) - np.asarray(declared.alpha_lo, float))
    else:
        r = float(uncertainty) * np.abs(np.asarray(alpha0, float))
    g = np.mean(np.asarray(phi, float) ** 2, axis=0)  # (n, p)
    v = r**2
    for i, sl in enumerate(regressor.row_slices):
        gi, vi = g[i, sl], v[sl]
        total, excitation = float(vi @ gi), float(np.sum(gi))
        if not (total > 0 and excitation > 0):
            v[sl] = 1.0
            continue
        v[sl] = vi + KNOWN_SHARE * total / excitation
    return v


#: The declared set's worst parameter error must leave at most this share of
#: ``tracking_error`` (RMS q̃ over the run's last quarter) when the last quarter starts.
LEARNT_SHARE = 0.25


def _learning_need(regressor, phi, t, alpha0, declared, gamma, kappa, Gamma, T_run, e, v) -> dict:
    """The adaptation rate k_i = σ_i/(γ³Γ_i) each joint needs to learn the declared set's
    worst parameter error within the run (docs/gain_design.md, "Designing for a declared set").

    With the adaptation slow against the q̃ loop, a parameter error α̃ leaves the static error
    q̃_i = Φa,i α̃ / (γ²Γ_iκ) (I_d's deficit over the low-frequency current stiffness) and
    (9) with σW = σ_i V on row i (V = diag(v) of the block) learns it as
    dα̃/dt = −k_i V Φa,iᵀΦa,i α̃. In β = V^{−½}α̃ that is dβ/dt = −k_i V^½Φa,iᵀΦa,iV^½ β.
    Over the run's first ¾ (τ = ¾·T_run; ``phi`` (N, n, p) at the times ``t`` (N,)) the mean
    G₁ = E Λ Eᵀ gives β(τ) = E e^{−k_iτΛ} Eᵀ V^{−½}d from the error d of a vertex; over the
    last quarter (the mean G₂ of the same product on [τ, T_run]) the RMS of q̃_i is
    √(β(τ)ᵀ G₂ β(τ)) / (γ²Γ_iκ): the run's own excitation — a 5 s run of a slow trajectory
    sees less of Φa than the design's 10 s horizon. k_i is the smallest rate that brings the
    worst vertex below ``LEARNT_SHARE`` × e (bisection on log k).
    """
    n = phi.shape[1]
    tau = 0.75 * T_run
    early = t <= tau
    late = (t >= tau) & (t <= T_run)
    if not (np.count_nonzero(early) >= 2 and np.count_nonzero(late) >= 2):
        early = late = np.ones(t.shape, bool)
    target = LEARNT_SHARE * e
    k_need = np.zeros(n)
    initial = np.zeros(n)
    worst = [""] * n
    worst_rms: list[list] = [[] for _ in range(n)]  # per row: each vertex's rms(k)
    for i, sl in enumerate(regressor.row_slices):
        root = np.sqrt(v[sl])
        rows = phi[:, i, sl] * root  # (N, m_i) Φa,i V^½
        G1 = rows[early].T @ rows[early] / np.count_nonzero(early)
        G2 = rows[late].T @ rows[late] / np.count_nonzero(late)
        lam, vec = np.linalg.eigh(G1)
        lam = np.maximum(lam, 0.0)
        H = vec.T @ G2 @ vec
        scale = gamma * gamma * Gamma[i] * kappa  # [A/rad]
        for label, alpha_v in zip(declared.vertex_labels, declared.alpha_vertices, strict=True):
            c = vec.T @ ((np.asarray(alpha_v, float)[sl] - alpha0[sl]) / root)

            def rms(k: float, c=c, lam=lam, H=H, scale=scale) -> float:
                x = c * np.exp(-k * lam * tau)
                return math.sqrt(max(float(x @ H @ x), 0.0)) / scale

            worst_rms[i].append(rms)
            r0 = rms(0.0)
            if r0 > initial[i]:
                initial[i], worst[i] = r0, label
            if r0 <= target:
                continue
            lo, hi = 0.0, 1.0
            while rms(hi) > target and hi < 1e12:
                lo, hi = hi, hi * 10.0
            for _ in range(60):
                mid = math.sqrt(lo * hi) if lo > 0 else hi / 10.0
                lo, hi = (mid, hi) if rms(mid) > target else (lo, mid)
                if hi / max(lo, 1e-300) < 1.01:
                    break
            k_need[i] = max(k_need[i], hi)
    return {
        "k_need": k_need,
        "rms": [lambda k, fs=fs: max((f(k) for f in fs), default=0.0) for fs in worst_rms],
        "initial_error": initial,
        "worst_vertex": worst,
        "tau": tau,
        "Gamma": Gamma.copy(),
    }


def _declared_box(regressor, alpha0, margin, declared) -> tuple[np.ndarray, np.ndarray]:
    """Π = the design's box α̂(0) ± (margin·|α̂(0)| + floor) (floor: 0.1 × the row block's
    max|α̂(0)|, :func:`~rledctl.control.hybrid.projection_set`) joined with the declared
    hull widened by a quarter of its width and the floor on each side."""
    floor = np.zeros_like(alpha0)
    fallback = 0.1 * float(np.max(np.abs(alpha0), initial=0.0)) or 1.0
    for sl in regressor.row_slices:
        floor[sl] = 0.1 * float(np.max(np.abs(alpha0[sl]), initial=0.0)) or fallback
    half = margin * np.abs(alpha0) + floor
    lo, hi = np.asarray(declared.alpha_lo, float), np.asarray(declared.alpha_hi, float)
    pad = 0.25 * (hi - lo) + floor
    return np.minimum(alpha0 - half, lo - pad), np.maximum(alpha0 + half, hi + pad)


def _check_overrides(overrides: Mapping[str, Any]) -> None:
    known = set(HybridGains.__dataclass_fields__) | {"gamma_sq"}
    for key in overrides:
        if key not in known:
            raise ConfigError(
                f"gains.{key}: unknown gain (known: auto, {', '.join(sorted(known))})"
            )
    if "gamma" in overrides and "gamma_sq" in overrides:
        raise ConfigError("gains: give gamma or gamma_sq, not both")
