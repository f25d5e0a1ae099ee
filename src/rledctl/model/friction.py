"""Joint friction, linear in its parameters: what a plant's joints lose, and the regressor
columns a law compensates it with.

**The plant's friction** (``sim/plant.py``; written once with :mod:`rledctl.ops`, so both
backends integrate the same expression), per joint i, with s = tanh(q̇_i/ε_f,i):

    τ_f,i = b_i q̇_i + c̄_i s + a_i s² + Δ_i e^{−(q̇_i/v_s,i)²} s + τ_0,i          [N·m]

- viscous b [N·m·s/rad]; Coulomb c⁺ (for q̇ > 0) and c⁻ (for q̇ < 0) [N·m]: c̄ = ½(c⁺ + c⁻),
  the asymmetry a = ½(c⁺ − c⁻) (so τ → c⁺ for q̇ ≫ ε_f and −c⁻ for q̇ ≪ −ε_f);
- Stribeck: a static excess Δ = c_s − c⁺ ≥ 0 that decays over the velocity v_s [rad/s];
- a constant offset τ_0 [N·m] (a cable, a balancing spring, a bias of the torque sensor).

The Coulomb sign is regularised by tanh(q̇/ε_f): the joint cannot stick, it creeps at
q̇ = ε_f·atanh(τ/c) under a static load τ < c, and the force's error against the
discontinuous model is c(1 − tanh(|q̇|/ε_f)) ≤ 0.07 c for |q̇| ≥ 2ε_f. At rest its slope
c/ε_f is a stiff damping mode of rate λ = (c/ε_f)(M⁻¹)_ii that the plant step must resolve:
:func:`coulomb_smoothing_for` picks the smallest ε_f with λ·h ≤ ``STEP_RATE`` for the step h
(so the default plant step needs no substeps), never below ``MIN_SMOOTHING``.

**The law's friction columns** (:meth:`AugmentedRegressor.with_friction
<rledctl.symbolic.regressor.AugmentedRegressor.with_friction>`), evaluated on the *desired*
motion so that the law stays velocity-free, with s_d = tanh(q̇_d,i/ε_d):

===================== ============== ==================================
term                  column         parameter (α_ak entry, [A] scale)
===================== ============== ==================================
``viscous``           q̇_d,i          b_i / K_N,i
``coulomb``           s_d            c̄_i / K_N,i
``coulomb_asymmetry`` s_d²           a_i / K_N,i
``offset``            1              τ_0,i / K_N,i
===================== ============== ==================================

Friction of joint i enters row i only, so the columns extend row i's block of Φa and the
block structure of eq. (4) is kept. What the columns leave, b(q̇ − q̇_d) and the Coulomb
sign's mismatch where q̇ and q̇_d differ in sign, is left to the feedback and the robust part
(docs/friction.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rledctl.errors import ConfigError
from rledctl.formats import per_joint
from rledctl.ops import Ops

__all__ = [
    "FRICTION_TERMS",
    "MIN_SMOOTHING",
    "STEP_RATE",
    "JointFriction",
    "coulomb_smoothing_for",
    "friction_column_rates",
    "friction_columns",
    "friction_parameters",
    "friction_torque",
    "parse_friction_terms",
    "uncompensated_torque",
]

#: The law's friction terms, in the order their columns follow a row's rigid-body block.
FRICTION_TERMS = ("viscous", "coulomb", "coulomb_asymmetry", "offset")

#: The smallest plant smoothing ε_f [rad/s] (the value every plant used before it was chosen).
MIN_SMOOTHING = 1e-3

#: λ·h bound of the Coulomb smoothing's rest mode for the plant step h (RK4 is stable to 2.78
#: on the negative real axis; 0.5 keeps the stage error of that mode below 0.3 %).
STEP_RATE = 0.5


@dataclass(frozen=True)
class JointFriction:
    """A plant's joint friction parameters, each (n,) (see the module docstring).

    Attributes:
        viscous: b [N·m·s/rad].
        coulomb: c⁺, the Coulomb level for q̇ > 0 [N·m] (both directions when
            ``coulomb_negative`` equals it).
        coulomb_negative: c⁻, the level for q̇ < 0 (a magnitude, ≥ 0) [N·m].
        stribeck: Δ = c_s − c⁺, the static excess [N·m] (≥ 0).
        stribeck_velocity: v_s [rad/s] (> 0 where ``stribeck`` is non-zero).
        offset: τ_0 [N·m] (either sign).
    """

    viscous: np.ndarray
    coulomb: np.ndarray
    coulomb_negative: np.ndarray
    stribeck: np.ndarray
    stribeck_velocity: np.ndarray
    offset: np.ndarray

    @classmethod
    def build(
        cls,
        n: int,
        viscous=None,
        coulomb=None,
        coulomb_negative=None,
        stribeck=None,
        stribeck_velocity=None,
        offset=None,
        where: str = "friction",
    ) -> JointFriction:
        """Per-joint arrays from scalars, sequences or None (zero); ``coulomb_negative``
        defaults to ``coulomb`` (symmetric) and ``stribeck_velocity`` to 0.01 rad/s.

        Raises:
            ConfigError: a value is not finite, a magnitude is negative, or the length is
                neither 1 nor n (one line naming ``where`` and the field).
        """

        def vec(name, value, default=0.0, sign=True):
            if value is None:
                return np.full(n, default)
            return per_joint(value, n, f"{where}.{name}", "nonnegative" if sign else "any")

        c = vec("coulomb", coulomb)
        out = cls(
            viscous=vec("viscous", viscous),
            coulomb=c,
            coulomb_negative=c.copy()
            if coulomb_negative is None
            else vec("coulomb_negative", coulomb_negative),
            stribeck=vec("stribeck", stribeck),
            stribeck_velocity=vec("stribeck_velocity", stribeck_velocity, 0.01),
            offset=vec("offset", offset, sign=False),
        )
        bad = np.flatnonzero((out.stribeck > 0) & (out.stribeck_velocity <= 0))
        if bad.size:
            raise ConfigError(f"{where}.stribeck_velocity must be > 0 where stribeck is given")
        return out

    @property
    def n(self) -> int:
        return int(self.viscous.size)

    @property
    def coulomb_mean(self) -> np.ndarray:
        """c̄ = ½(c⁺ + c⁻) [N·m]."""
        return 0.5 * (self.coulomb + self.coulomb_negative)

    @property
    def coulomb_asymmetry(self) -> np.ndarray:
        """a = ½(c⁺ − c⁻) [N·m]."""
        return 0.5 * (self.coulomb - self.coulomb_negative)

    def any(self) -> bool:
        """Whether any term is non-zero."""
        return bool(
            np.any(self.viscous)
            or np.any(self.coulomb)
            or np.any(self.coulomb_negative)
            or np.any(self.stribeck)
            or np.any(self.offset)
        )

    def scaled(self, viscous: float = 1.0, coulomb: float = 1.0) -> JointFriction:
        """A copy with b scaled by ``viscous`` and c⁺, c⁻, Δ by ``coulomb``."""
        return JointFriction(
            viscous=self.viscous * viscous,
            coulomb=self.coulomb * coulomb,
            coulomb_negative=self.coulomb_negative * coulomb,
            stribeck=self.stribeck * coulomb,
            stribeck_velocity=self.stribeck_velocity,
            offset=self.offset,
        )

    def plant_parameters(self, smoothing) -> dict[str, np.ndarray]:
        """The plant's friction numbers for :func:`friction_torque`: ``viscous``,
        ``coulomb`` (c̄), ``coulomb_smoothing`` (ε_f, (1,) or (n,)), and only when non-zero
        ``coulomb_asymmetry``, ``stribeck`` with ``stribeck_inv_velocity``, ``offset`` (which
        terms are present is structure of the generated step, their values its inputs)."""
        out = {
            "viscous": self.viscous.copy(),
            "coulomb": self.coulomb_mean,
            "coulomb_smoothing": np.atleast_1d(np.asarray(smoothing, float)).copy(),
        }
        if np.any(self.coulomb_asymmetry):
            out["coulomb_asymmetry"] = self.coulomb_asymmetry
        if np.any(self.stribeck):
            out["stribeck"] = self.stribeck.copy()
            v = np.where(self.stribeck_velocity > 0, self.stribeck_velocity, 1.0)
            out["stribeck_inv_velocity"] = 1.0 / v
        if np.any(self.offset):
            out["offset"] = self.offset.copy()
        return out


def friction_torque(ops: Ops, q_dot, p: Mapping[str, Any]):
    """τ_f(q̇) (n,) [N·m] of the module docstring from the plant's friction numbers ``p``
    (:meth:`JointFriction.plant_parameters`); viscous and symmetric Coulomb alone give
    b·q̇ + c·tanh(q̇/ε_f)."""
    s = ops.tanh(q_dot / p["coulomb_smoothing"])
    tau = p["viscous"] * q_dot + p["coulomb"] * s
    if "coulomb_asymmetry" in p:
        tau = tau + p["coulomb_asymmetry"] * (s * s)
    if "stribeck" in p:
        v = q_dot * p["stribeck_inv_velocity"]
        tau = tau + p["stribeck"] * ops.exp(-(v * v)) * s
    if "offset" in p:
        tau = tau + p["offset"]
    return tau


def coulomb_smoothing_for(coulomb, inverse_inertia_diagonal, step: float) -> np.ndarray:
    """The plant's smoothing ε_f (n,) [rad/s] for a plant step h = ``step`` [s]:
    max(MIN_SMOOTHING, c_i (M⁻¹)_ii h / STEP_RATE), so that the Coulomb term's rest mode
    λ_i = (c_i/ε_f,i)(M⁻¹)_ii satisfies λ_i h ≤ STEP_RATE.

    Args:
        coulomb: (n,) the Coulomb levels (c⁺ + Δ, the largest slope at rest) [N·m].
        inverse_inertia_diagonal: (n,) the largest (M(q) + J)⁻¹_ii over the postures the run
            visits [1/(kg·m²)].
        step: the plant step h [s].
    """
    c = np.asarray(coulomb, float)
    m_inv = np.asarray(inverse_inertia_diagonal, float)
    return np.maximum(MIN_SMOOTHING, c * m_inv * float(step) / STEP_RATE)


def parse_friction_terms(terms: Sequence[str] | str | None, where: str = "friction") -> tuple:
    """A validated tuple of the law's friction terms, in :data:`FRICTION_TERMS` order
    (``coulomb_asymmetry`` needs ``coulomb``).

    Raises:
        ConfigError: an unknown term, naming the known ones.
    """
    if terms is None:
        return ()
    if isinstance(terms, str):
        terms = [t.strip() for t in terms.split(",") if t.strip()]
    unknown = [t for t in terms if t not in FRICTION_TERMS]
    if unknown:
        raise ConfigError(
            f"{where}: unknown friction term(s) {', '.join(map(repr, unknown))} "
            f"(known: {', '.join(FRICTION_TERMS)})"
        )
    out = tuple(t for t in FRICTION_TERMS if t in terms)
    if "coulomb_asymmetry" in out and "coulomb" not in out:
        raise ConfigError(f"{where}: coulomb_asymmetry needs the coulomb term too")
    return out


def friction_columns(ops: Ops, qd_dot, terms: Sequence[str], inv_smoothing: float) -> list:
    """The law's friction columns on the desired velocity q̇_d (n,): one (n,) vector per
    term of ``terms`` (module docstring's table), entry i belonging to row i of Φa."""
    return [c for c, _ in _columns_and_rates(ops, qd_dot, None, terms, inv_smoothing)]


def friction_column_rates(
    ops: Ops, qd_dot, qd_ddot, terms: Sequence[str], inv_smoothing: float
) -> list:
    """d/dt of :func:`friction_columns` along q_d(t) (each (n,)): q̈_d, (1 − s²)q̈_d/ε_d,
    2s(1 − s²)q̈_d/ε_d, 0 (the friction part of Φ̇a, for the [16] baseline)."""
    return [r for _, r in _columns_and_rates(ops, qd_dot, qd_ddot, terms, inv_smoothing)]


def _columns_and_rates(ops: Ops, qd_dot, qd_ddot, terms: Sequence[str], inv_smoothing: float):
    """(column, its rate along q_d(t)) per term; the rates only with ``qd_ddot`` (else None):
    s = tanh(q̇_d/ε_d) and ṡ = (1 − s²) q̈_d/ε_d, once for every Coulomb term."""
    coulombic = bool({"coulomb", "coulomb_asymmetry"} & set(terms))
    rates = qd_ddot is not None
    s = ops.tanh(qd_dot * inv_smoothing) if coulombic or rates else 0
    ds = (1.0 - s * s) * qd_ddot * inv_smoothing if rates else None
    out = []
    for t in terms:
        if t == "viscous":
            out.append((qd_dot, qd_ddot))
        elif t == "coulomb":
            out.append((s, ds))
        elif t == "coulomb_asymmetry":
            out.append((s * s, 2.0 * s * ds if rates else None))
        else:  # offset
            out.append((qd_dot * 0.0 + 1.0, qd_dot * 0.0 if rates else None))
    return out


def friction_parameters(terms: Sequence[str], friction: JointFriction | None, n: int) -> dict:
    """The true parameter of each term (n,) [N·m or N·m·s/rad], before division by K_N:
    b, c̄, a, τ_0 (zero without ``friction``). Stribeck's excess has no column."""
    if friction is None:
        return {t: np.zeros(n) for t in terms}
    values = {
        "viscous": friction.viscous,
        "coulomb": friction.coulomb_mean,
        "coulomb_asymmetry": friction.coulomb_asymmetry,
        "offset": friction.offset,
    }
    return {t: np.asarray(values[t], float) for t in terms}


def uncompensated_torque(
    true: JointFriction,
    terms: Sequence[str],
    estimate: JointFriction | None,
    velocity_peak,
) -> np.ndarray:
    """The friction torque (n,) [N·m] the law's columns leave to the feedback, at worst along
    the run, before α̂ has learnt anything: per joint the Coulomb level c̄ + |a| + Δ without a
    ``coulomb`` column, else |c̄ − ĉ| (+ |a − â| or |a|) + Δ (Stribeck's excess has no
    column); the viscous b·|q̇_d|max without a ``viscous`` column, else |b − b̂|·|q̇_d|max; the
    offset |τ_0| (|τ_0 − τ̂_0| with its column). Divided by the loop's static stiffness it is
    the static error friction leaves (``rledctl check``'s ``friction_error``, docs/friction.md).

    Args:
        true: the plant's friction. terms: the law's friction terms.
        estimate: the friction the law starts from (α̂(0)'s entries × K_N0; None: zero).
        velocity_peak: (n,) max |q̇_d| over the run [rad/s].
    """
    est = estimate or JointFriction.build(true.n)
    v = np.asarray(velocity_peak, float)
    if "coulomb" in terms:
        coulomb = np.abs(true.coulomb_mean - est.coulomb_mean)
        asym = true.coulomb_asymmetry - (
            est.coulomb_asymmetry if "coulomb_asymmetry" in terms else 0.0
        )
        coulomb = coulomb + np.abs(asym)
    else:
        coulomb = true.coulomb_mean + np.abs(true.coulomb_asymmetry)
    viscous = np.abs(true.viscous - est.viscous) if "viscous" in terms else true.viscous
    offset = np.abs(true.offset - est.offset) if "offset" in terms else np.abs(true.offset)
    return coulomb + true.stribeck + viscous * v + offset
