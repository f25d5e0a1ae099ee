"""The raw-gains → parameters map of an export: ``<name>_gain_map(g) -> p``.

For the redesign and su1995, :func:`gain_map` writes the parameters ``law.parameters()``
derives from the raw gains (γ, κ, Γ, σ, η, ε) as one CasADi function, cross-checked
against the law's own values at export time; a :class:`GainMap` holds it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from rledctl.control.law import Law
from rledctl.export.fields import Field, _concat, _fields, _size

__all__ = ["GainMap", "gain_map"]


@dataclass(frozen=True)
class GainMap:
    """The raw gains of an embedded-current law and the parameters they determine.

    Attributes:
        fields: the gains (``gamma``, ``kappa``, ``Gamma`` (n,), ``sigma``, ``eta`` (3,),
            [``boundary_layer``], ``zero_w``), with the law's values as defaults.
        targets: the parameter names ``fn`` computes, in its output order.
        fn: ``<name>_gains(g) -> (params of targets, concatenated)``.
        check: max relative difference to ``law.parameters()`` at the defaults.
    """

    fields: tuple[Field, ...]
    targets: tuple[str, ...]
    fn: ca.Function
    check: float

    @property
    def size(self) -> int:
        return _size(self.fields)


# --------------------------------------------------------------------------- gains


def gain_map(law: Law, name: str) -> tuple[GainMap | None, str]:
    """The raw-gains → parameters map of the redesign and su1995 (module docstring).

    Returns (None, why) for other laws, or when the map does not reproduce
    ``law.parameters()`` (then the parameters are still settable one by one).
    """
    from rledctl.control.hybrid import HybridAdaptiveRobust
    from rledctl.control.su1995 import Su1995

    if type(law) not in (HybridAdaptiveRobust, Su1995):
        return None, f"law '{law.name}' has no gains map: set its parameters directly"
    g, Ts = law.gains, float(law.Ts)
    values: dict[str, np.ndarray] = {
        "gamma": np.array([g.gamma]),
        "kappa": np.array([g.kappa]),
        "Gamma": np.asarray(law.Gamma, float),
        "sigma": np.array([g.sigma]),
        "eta": np.asarray(g.eta, float),
    }
    if g.boundary_layer is not None:
        values["boundary_layer"] = np.array([g.boundary_layer])
    values["zero_w"] = np.array([1.0 if g.w_bar0 == "zero_w" else 0.0])
    fields = _fields(values, "gain", law.name)
    sym = {f.name: ca.SX.sym(f"g_{f.name}", f.size) for f in fields}
    gamma, kappa, Gamma = sym["gamma"], sym["kappa"], sym["Gamma"]
    a, b = 2.0 * gamma, -2.0 * gamma**3
    g2_Gamma = gamma * gamma * Gamma
    derived: dict[str, Any] = {
        "e_aTs": ca.exp(-a * Ts),
        "c_hold": b * (-ca.expm1(-a * Ts)) / a,
        "c_ramp": b * (a * Ts + ca.expm1(-a * Ts)) / (a * a * Ts),
        "gamma_sq": gamma * gamma,
        "w_bar0": ca.if_else(sym["zero_w"], -gamma * gamma, 0.0),
        "Ts_over_gamma": Ts / gamma,
        "kappa": kappa,
        "sigma": sym["sigma"],
        "minus_g2_Gamma": -g2_Gamma,
        "g2_Gamma_g2_kappa": g2_Gamma * (gamma * gamma + kappa),
        "eta_Ts": sym["eta"] * Ts,
        "two_g3_Gamma": 2.0 * gamma**3 * Gamma,
        "two_gamma": 2.0 * gamma,
        "gamma": gamma,
        "g2_Gamma": g2_Gamma,
    }
    if "boundary_layer" in sym:
        derived["inv_eps"] = 1.0 / sym["boundary_layer"]
    params = law.parameters()
    targets = tuple(k for k in params if k in derived)
    fn = ca.Function(
        f"{name}_gain_map",
        [ca.vertcat(*sym.values())],
        [ca.densify(ca.vertcat(*[ca.reshape(ca.SX(derived[k]), -1, 1) for k in targets]))],
        ["g"],
        ["p"],
    )
    got = np.asarray(fn(_concat(fields))).ravel()
    want = np.concatenate([np.atleast_1d(np.asarray(params[k], float)) for k in targets])
    if got.size != want.size:
        return None, "the gains map does not match the law's parameter sizes"
    scale = np.maximum(np.abs(want), 1e-300)
    err = float(np.max(np.abs(got - want) / scale, initial=0.0))
    if not err <= 1e-13:
        return None, (
            f"the gains map differs from law.parameters() by {err:.1e} relative: "
            "set the parameters directly"
        )
    return GainMap(fields, targets, fn, err), "ok"
