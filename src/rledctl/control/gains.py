"""Gains of the redesigned controller (the paper's κ, γ, Γ, σ, η, δ̂(0), and the options of
its discrete-time realisation), their validation, and the theorem's checkable condition 1).

Defaults are the paper's simulation (section III): κ = 8, γ² = 30, Γ = 15·I, σ = 0.2,
η = (1e-11, 1e-6, 1e-6), δ̂(0) = (8e-5, 1, 5).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rledctl.errors import ConfigError

__all__ = ["HybridGains", "theorem_conditions", "with_adaptation_off"]

_W_BAR0 = ("zero_w", "zero")


@dataclass(frozen=True, eq=False)
class HybridGains:
    """Gains of the redesigned controller; defaults are the paper's simulation (Section III).

    Attributes:
        kappa: κ > 0 of eqs. (6), (10) (a pure number, like γ: the paper's formulas add
            q̃, w/γ and q̃̇ as if they shared a unit, so γ and κ are used as numbers in SI).
        gamma: γ > 0 of eqs. (6)–(8) (the paper gives γ² = 30: use :meth:`from_gamma_sq`).
        Gamma: diagonal of Γ > 0 (scalar or (n,)) of eq. (6) [A/rad].
        sigma: σ ≥ 0, adaptation rate of α̂, eq. (9) (0: α̂ fixed at α̂(0)).
        adaptation_weights: the diagonal W > 0 (p,) of a per-parameter adaptation gain: (9)
            becomes dα̂/dt = Proj(α̂, −σWΦaᵀz) (a reparameterisation the paper's argument
            allows: V's term (1/2σ)α̃ᵀK_Naα̃ of (26) becomes ½α̃ᵀK_Na(σW)⁻¹α̃, positive
            definite for any positive diagonal W, and the box projection keeps property 3)
            with Λ = K_Na(σW)⁻¹; docs/gain_design.md). None: W = I, the paper's scalar σ.
        eta: (η1, η2, η3) ≥ 0, adaptation rates of δ̂, eqs. (18)–(20).
        delta_hat0: δ̂(0) = (δ̂1 [H], δ̂2 [Ω], δ̂3 [V·s/rad]) ≥ 0.
        boundary_layer: ε [A] > 0: sgn(Ĩ) in (17) becomes sat(Ĩ/ε) (remark 4); None: sgn.
            In discrete time sgn moves I by about ρ·Ts/L per sample; a boundary layer keeps
            the loop stable only for ε ≳ ρ·Ts/(2L).
        saturate_voltage: clip u to ± the actuators' ``voltage_limit`` (not in the paper).
        projection_margin: relative half-width of Π about α̂(0) (default 1.0: ±100 %).
        projection_floor: absolute half-width added to every component; None: 0.1 ×
            max|α̂(0)| of that parameter's row block (so a zero nominal parameter still
            gets a non-empty interval). Π = α̂(0) ± (margin·|α̂(0)| + floor).
        alpha_hat0: explicit α̂_ak(0) (p,); None: α_ak of the nominal model (eq. (5)).
        theta_min, theta_max: explicit bounds of Π (p,); None: from the margin.
        w_bar0: initial filter state. ``"zero_w"`` (default): w̄(0) = −γ²q̃(0), hence
            w(0) = 0 and İ_p(0) = 0. ``"zero"``: w̄(0) = 0 as a literal reading of (8) — then
            w(0) = γ²q̃(0) and (6) kicks I_d(0) by −γ⁴Γq̃(0) (with the paper's γ² = 30,
            Γ = 15: 13 500 A per rad of initial error) and İ_p(0) = 2γ⁵Γq̃(0); the filter
            forgets it with time constant 1/(2γ), but the voltage transient is violent.
    """

    kappa: float = 8.0
    gamma: float = math.sqrt(30.0)
    Gamma: ArrayLike = 15.0
    sigma: float = 0.2
    adaptation_weights: ArrayLike | None = None
    eta: ArrayLike = (1e-11, 1e-6, 1e-6)
    delta_hat0: ArrayLike = (8e-5, 1.0, 5.0)
    boundary_layer: float | None = None
    saturate_voltage: bool = False
    projection_margin: float = 1.0
    projection_floor: float | None = None
    alpha_hat0: ArrayLike | None = None
    theta_min: ArrayLike | None = None
    theta_max: ArrayLike | None = None
    w_bar0: str = "zero_w"

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "kappa", _scalar("kappa", self.kappa, strict=True))
        put(self, "gamma", _scalar("gamma", self.gamma, strict=True))
        put(self, "sigma", _scalar("sigma", self.sigma, strict=False))
        put(self, "projection_margin", _scalar("projection_margin", self.projection_margin))
        if self.projection_floor is not None:
            put(self, "projection_floor", _scalar("projection_floor", self.projection_floor))
        if self.boundary_layer is not None:
            put(self, "boundary_layer", _scalar("boundary_layer", self.boundary_layer, True))
        put(self, "Gamma", _array("Gamma", self.Gamma, None, strict=True))
        put(self, "eta", _array("eta", self.eta, 3, strict=False))
        put(self, "delta_hat0", _array("delta_hat0", self.delta_hat0, 3, strict=False))
        if self.adaptation_weights is not None:
            w = _array("adaptation_weights", self.adaptation_weights, None, strict=True)
            put(self, "adaptation_weights", w)
        for name in ("alpha_hat0", "theta_min", "theta_max"):
            if getattr(self, name) is not None:
                put(self, name, _array(name, getattr(self, name), None, strict=None))
        if not isinstance(self.saturate_voltage, (bool, np.bool_)):
            raise ConfigError(
                f"HybridGains.saturate_voltage: expected true/false, got {self.saturate_voltage!r}"
            )
        put(self, "saturate_voltage", bool(self.saturate_voltage))
        if self.w_bar0 not in _W_BAR0:
            raise ConfigError(
                f"HybridGains.w_bar0: expected one of {', '.join(_W_BAR0)}, got {self.w_bar0!r}"
            )
        if self.theta_min is not None and self.theta_max is not None:
            if self.theta_min.shape != self.theta_max.shape:
                raise ConfigError(
                    f"HybridGains.theta_min: {self.theta_min.size} values but theta_max has "
                    f"{self.theta_max.size}"
                )
            bad = np.flatnonzero(self.theta_min > self.theta_max)
            if bad.size:
                i = int(bad[0])
                raise ConfigError(
                    f"HybridGains.theta_min: theta_min[{i}] = {self.theta_min[i]:g} > "
                    f"theta_max[{i}] = {self.theta_max[i]:g}"
                )

    @property
    def gamma_sq(self) -> float:
        """γ² (the paper states this one: 30)."""
        return self.gamma**2

    @classmethod
    def from_gamma_sq(cls, gamma_sq: float, **kwargs: Any) -> HybridGains:
        """Gains with γ = √(gamma_sq); other fields as keywords."""
        g2 = _scalar("gamma_sq", gamma_sq, strict=True)
        return cls(gamma=math.sqrt(g2), **kwargs)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> HybridGains:
        """From a mapping of the field names (``gamma`` or ``gamma_sq``, not both)."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"HybridGains: expected a mapping, got {type(data).__name__}")
        known = {f.name for f in fields(cls)} | {"gamma_sq"}
        for key in data:
            if key not in known:
                raise ConfigError(
                    f"HybridGains.{key}: unknown gain (known: {', '.join(sorted(known))})"
                )
        kw = dict(data)
        if "gamma_sq" in kw:
            if "gamma" in kw:
                raise ConfigError("HybridGains.gamma_sq: give gamma or gamma_sq, not both")
            return cls.from_gamma_sq(kw.pop("gamma_sq"), **kw)
        return cls(**kw)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able field → value (arrays as lists); :meth:`from_dict` reads it back."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = value.tolist() if isinstance(value, np.ndarray) else value
        return out

    def Gamma_diagonal(self, n: int) -> np.ndarray:
        """Γ's diagonal broadcast to n joints (n,); ConfigError if it has another length."""
        if self.Gamma.size == 1:
            return np.full(n, float(self.Gamma[0]))
        if self.Gamma.size != n:
            raise ConfigError(f"HybridGains.Gamma: {self.Gamma.size} values for {n} joints")
        return self.Gamma.copy()


def theorem_conditions(gains: HybridGains) -> dict[str, Any]:
    """The theorem's checkable gain condition 1) γ ≥ max{1, κ}, as a warning-level report.

    The paper's own example (κ = 8, γ² = 30, γ ≈ 5.48) violates it, and its simulation still
    tracks: the condition is sufficient, not necessary. Condition 2) (P, Q > 0 and eq. (21))
    needs the A matrix of [16] and bounds on the closed loop: reported as not checked.

    Returns:
        dict: ``{"ok": bool, "level": "ok" | "warning", "conditions": [{"name", "holds", "level",
        "lhs", "rhs", "message"}, ...], "messages": [str, ...]}`` (JSON-able).
    """
    g, k = float(gains.gamma), float(gains.kappa)
    bound = max(1.0, k)
    holds = g >= bound
    c1 = {
        "name": "gamma >= max{1, kappa}",
        "equation": "Theorem, condition 1)",
        "holds": holds,
        "level": "ok" if holds else "warning",
        "lhs": g,
        "rhs": bound,
        "message": (
            f"γ = {g:.4g} {'≥' if holds else '<'} max{{1, κ}} = {bound:.4g} (κ = {k:.4g}, "
            f"γ² = {g * g:.4g})"
            + ("" if holds else ": condition 1) of the theorem fails (warning, not an error)")
        ),
    }
    c2 = {
        "name": "P, Q > 0 and eq. (21)",
        "equation": "Theorem, condition 2)",
        "holds": None,
        "level": "info",
        "lhs": None,
        "rhs": None,
        "message": "condition 2) depends on [16]'s A matrix and closed-loop bounds: not checked",
    }
    conditions = [c1, c2]
    return {
        "ok": holds,
        "level": "ok" if holds else "warning",
        "conditions": conditions,
        "messages": [c["message"] for c in conditions],
    }


def with_adaptation_off(gains: HybridGains) -> HybridGains:
    """A copy of ``gains`` with σ = 0 and η = 0: α̂ and δ̂ stay at their initial values."""
    return replace(gains, sigma=0.0, eta=(0.0, 0.0, 0.0))


# --------------------------------------------------------------------------- helpers


def _scalar(name: str, value: Any, strict: bool | None = False) -> float:
    """A finite float; > 0 if strict, ≥ 0 if not strict (None: any sign): :func:`_array`'s
    checks on one value; ConfigError naming the field."""
    if isinstance(value, (bool, str)) or value is None or np.ndim(value) != 0:
        raise ConfigError(f"HybridGains.{name}: expected a number, got {value!r}")
    return float(_array(name, value, 1, strict)[0])


def _array(name: str, value: Any, size: int | None, strict: bool | None) -> np.ndarray:
    """A finite read-only 1-D float array (of ``size`` if given); > 0 if strict, ≥ 0 if not
    strict (None: any sign); ConfigError naming the field."""
    try:
        if isinstance(value, (bool, str)) or value is None:
            raise TypeError
        a = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"HybridGains.{name}: expected numbers, got {value!r}") from None
    if size is not None and a.size != size:
        raise ConfigError(f"HybridGains.{name}: expected {size} values, got {a.size}")
    if a.size == 0:
        raise ConfigError(f"HybridGains.{name}: expected at least one value")
    got = f"{a[0]:g}" if np.ndim(value) == 0 else a.tolist()
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"HybridGains.{name}: must be finite, got {got}")
    if strict and np.any(a <= 0.0):
        raise ConfigError(f"HybridGains.{name}: must be > 0, got {got}")
    if strict is False and np.any(a < 0.0):
        raise ConfigError(f"HybridGains.{name}: must be >= 0, got {got}")
    a.setflags(write=False)
    return a
