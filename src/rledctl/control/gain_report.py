"""The record of a gain design: what :func:`~rledctl.control.gain_design.design_gains` returns.

:class:`GainDesign` holds the gains, one :class:`GainExplanation` per designed field (value,
formula, the numbers it came from, why), the per-joint numbers and the warnings;
:func:`_explanations` writes the explanations of :data:`DESIGNED`, and :meth:`GainDesign.format`
and :meth:`GainDesign.to_dict` present them (docs/gain_design.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rledctl.control.gains import HybridGains

__all__ = ["DESIGNED", "GainDesign", "GainExplanation", "jsonable"]

#: The fields of the design (those of HybridGains it sets).
DESIGNED = (
    "kappa",
    "gamma_sq",
    "Gamma",
    "sigma",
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
            lines.append(f"  {name} = {_fmt(self.gains.get(name, e.value))}{tag}: {e.formula}")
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
            "Γ_i = s_c ω_i² M_min,i / (K_N0,i γ²(γ²+κ)), ω_i = min(√(4fγ/(3Ts)), R0_i/L0_i), "
            "s_c = min(1, 1/(f λ_c))",
            {
                "Ts": k["Ts"],
                "f": k["f"],
                "omega_Ts": k["omega_Ts"],
                "omega_electrical": k["omega_e"],
                "M_min": k["M_min"],
                "coupling": k["coupling"],
                "KN0": k["KN0"],
            },
            f"every joint the same fast pair ω = {k['omega_Ts']:.4g} rad/s at its lightest "
            "posture on the run; the zero-order hold and the one-sample current loop "
            f"(delay 3Ts/2) cost ω²·3Ts/4 = f·γ = {k['f'] * g:.3g} 1/s of its decay",
        ),
        "sigma": E(
            "sigma",
            gains["sigma"],
            f"σ = min(max_i λ_a γ³Γ_i/‖Φa,i‖², min_i c_a γ²(γ²+κ)Γ_i/‖Φa,i‖²), "
            f"λ_a = {k['lam_target']:.3g} 1/s, c_a = {k['c_a']:g}",
            {"phi_sq": k["phi_sq"], "adaptation_rate": k["lam_a"]},
            "α̂ learns a constant parameter error along row i's dominant Φa direction at "
            "λ_a,i = σ‖Φa,i‖²/(γ³Γ_i) (‖Φa,i‖² averaged over q_d)",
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
            {"delta": k["delta"]},
            "the known bound: the robust term of (17) covers the electrical mismatch from t = 0",
        ),
        "projection_margin": E(
            "projection_margin",
            gains["projection_margin"],
            f"2 × uncertainty = 2 × {k['uncertainty']:g}: Π = α̂(0) ± (2u|α̂(0)| + floor)",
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
    return {name: out[name] for name in DESIGNED}


def jsonable(obj: Any) -> Any:
    """Plain Python data: arrays as lists, NumPy scalars as floats/bools (for JSON/YAML)."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _fmt(value: Any) -> str:
    if isinstance(value, (list, tuple, np.ndarray)):
        arr = np.asarray(value, float).reshape(-1)
        return "(" + ", ".join(f"{x:.4g}" for x in arr) + ")" if arr.size > 1 else f"{arr[0]:.4g}"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
