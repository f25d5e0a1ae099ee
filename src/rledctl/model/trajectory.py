"""Desired joint trajectories q_d(t) with derivatives up to third order.

The paper's controller needs q_d, q̇_d, q̈_d and q_d⁽³⁾ bounded (the filter of eq. (8)
and the adaptation of eq. (9) use q̈_d; its bound uses q_d⁽³⁾). Every trajectory here
returns all four analytically:

- :class:`Sinusoid`: q_d = offset + A sin(2πft + φ) per joint, smooth for all t;
- :class:`PointToPoint`: rest-to-rest septic segments through waypoints, so q̇_d, q̈_d
  and q_d⁽³⁾ vanish at every waypoint and q_d⁽³⁾ is continuous;
- :class:`FourierSeries`: the finite Fourier series of the identification literature
  (Swevers et al. 1997), periodic, what ``rledctl excite`` optimises;
- :class:`SplineTrajectory` (:mod:`rledctl.model.spline`): a clamped B-spline through
  sampled points (also from CSV).

The interface they share, :class:`Trajectory`, and :func:`check_within_limits` are in
:mod:`rledctl.model.trajectory_base`; :func:`trajectory_from_config` builds any of them
from a scenario's ``trajectory`` section.

Shapes: for a scalar t each returned array is (n,); for t of shape (N,) each is (N, n).
Units: rad, rad/s, rad/s², rad/s³.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rledctl.errors import ConfigError
from rledctl.model.spline import SplineTrajectory
from rledctl.model.trajectory_base import (
    Derivatives,
    Trajectory,
)
from rledctl.ops import NUMPY, Ops

__all__ = ["Sinusoid", "PointToPoint", "FourierSeries", "trajectory_from_config"]


class Sinusoid(Trajectory):
    """q_d,i(t) = offset_i + A_i sin(2π f_i t + φ_i) per joint.

    ``offset`` [rad], ``amplitude`` A [rad], ``frequency`` f [Hz], ``phase`` φ [rad]: arrays
    of n values or scalars (broadcast to the common length, or to ``n`` if given).
    """

    def __init__(
        self,
        offset: ArrayLike,
        amplitude: ArrayLike,
        frequency: ArrayLike,
        phase: ArrayLike = 0.0,
        n: int | None = None,
    ):
        arrays = [
            np.atleast_1d(np.asarray(a, dtype=float)) for a in (offset, amplitude, frequency, phase)
        ]
        sizes = {a.size for a in arrays if a.size != 1}
        if n is not None:
            sizes.add(int(n))
        if len(sizes) > 1:
            raise ConfigError(f"sinusoid: per-joint arrays have different lengths {sorted(sizes)}")
        self.n = sizes.pop() if sizes else 1
        self.offset, self.amplitude, self.frequency, self.phase = (
            np.broadcast_to(a.ravel(), (self.n,)).copy() for a in arrays
        )
        for name, a in zip(
            ("offset", "amplitude", "frequency", "phase"), self._params, strict=True
        ):
            if not np.all(np.isfinite(a)):
                raise ConfigError(f"sinusoid: {name} must be finite, got {a.tolist()}")
        if np.any(self.frequency < 0):
            raise ConfigError(f"sinusoid: frequency must be >= 0 Hz, got {self.frequency.tolist()}")

    @property
    def _params(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        return self.offset, self.amplitude, self.frequency, self.phase

    def describe(self) -> str:
        return "sinusoid q_d = offset + A·sin(2πf·t + φ)"

    def coefficients(self) -> tuple[NDArray[np.float64], ...]:
        """The (n,) numbers of :meth:`formula`, formed in NumPy: ω = 2πf [rad/s], φ [rad],
        offset [rad], A [rad], A ω [rad/s], −A ω² [rad/s²], −A ω³ [rad/s³] (every evaluation —
        :meth:`evaluate`, :meth:`evaluate_into`, the compiled reference of
        :func:`rledctl.sim.compiled.fill_reference`, the C export — uses these)."""
        omega = 2.0 * np.pi * self.frequency
        a = self.amplitude
        return omega, self.phase, self.offset, a, a * omega, -a * omega**2, -a * omega**3

    def formula(self, ops: Ops, t) -> Derivatives:
        """q_d = offset + A sin(ωt + φ), A ω cos, −A ω² sin, −A ω³ cos with ω = 2πf
        (:meth:`Trajectory.formula`; the constants of :meth:`coefficients`)."""
        omega, phase, offset, a, a1, a2, a3 = (ops.constant(v) for v in self.coefficients())
        arg = t * omega + phase
        s, c = ops.sin(arg), ops.cos(arg)
        return offset + a * s, a1 * c, a2 * s, a3 * c

    def _evaluate(self, t: NDArray[np.float64]) -> Derivatives:
        return self.formula(NUMPY, t[:, None])

    def evaluate_into(self, t: NDArray[np.float64], out: Sequence[NDArray[np.float64]]) -> None:
        """:meth:`formula`'s operations in NumPy, joint-major (n, N) so that every loop is N
        long, each result written transposed into ``out`` (:meth:`Trajectory.evaluate_into`):
        one sin and one cos of ωt + φ, then offset + A sin, A ω cos, −A ω² sin, −A ω³ cos —
        each element the same correctly rounded multiply and add as :meth:`evaluate`'s, so
        its bits (about a quarter less time than :meth:`evaluate` and a copy into a chunk's
        rows, whose n-long row pieces make NumPy's loops short)."""
        omega, phase, offset, a, a1, a2, a3 = (v[:, None] for v in self.coefficients())
        arg = np.multiply(omega, np.asarray(t, dtype=float))  # (n, N)
        np.add(arg, phase, out=arg)
        s, c = np.sin(arg), np.cos(arg, out=arg)
        work = np.empty_like(s)
        q, v, acc, jerk = out
        np.multiply(a, s, out=work)
        np.add(offset, work, out=work)
        q[...] = work.T
        for dest, coefficient, trig in ((v, a1, c), (acc, a2, s), (jerk, a3, c)):
            np.multiply(coefficient, trig, out=work)
            dest[...] = work.T


class PointToPoint(Trajectory):
    """Rest-to-rest motion through ``waypoints`` (K, n) [rad] in ``durations`` (K−1,) [s].

    Segment k runs from t_k = t_start + Σ_{j<k} T_j over T_k with normalised time
    τ = (t − t_k)/T_k and the septic blend s(τ) = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷, whose first
    three derivatives vanish at τ = 0 and 1: q_d = p_k + (p_{k+1} − p_k) s(τ). Hence q̇_d,
    q̈_d and q_d⁽³⁾ are zero at every waypoint and q_d⁽³⁾ is continuous. Before ``t_start``
    q_d holds the first waypoint, after ``duration`` the last.
    """

    def __init__(self, waypoints: ArrayLike, durations: ArrayLike, t_start: float = 0.0):
        wp = np.asarray(waypoints, dtype=float)
        if wp.ndim == 1:
            wp = wp[:, None]
        if wp.ndim != 2 or wp.shape[0] < 2:
            raise ConfigError(f"point_to_point: waypoints must be (K >= 2, n), got {wp.shape}")
        T = np.broadcast_to(np.asarray(durations, dtype=float).ravel(), (wp.shape[0] - 1,))
        if not (np.all(np.isfinite(wp)) and np.all(np.isfinite(T)) and math.isfinite(t_start)):
            raise ConfigError("point_to_point: waypoints, durations and t_start must be finite")
        if np.any(T <= 0):
            raise ConfigError(f"point_to_point: durations must be > 0 s, got {T.tolist()}")
        self.waypoints = wp
        self.durations = T.copy()
        self.t_start = float(t_start)
        self.n = wp.shape[1]
        self.knots = self.t_start + np.concatenate(([0.0], np.cumsum(self.durations)))

    @property
    def duration(self) -> float:
        """End time [s] of the last segment (t_start + Σ durations)."""
        return float(self.knots[-1])

    def describe(self) -> str:
        return (
            f"septic point-to-point through {self.waypoints.shape[0]} waypoints "
            f"from t = {self.t_start:g} s to {self.duration:g} s"
        )

    def formula(self, ops: Ops, t) -> Derivatives:
        """The segment's values chosen by ``ops.where`` on the knots (segment k for
        t_k ≤ t < t_{k+1}, the first before it, the last after), τ clipped to [0, 1], then
        p_k + Δp s(τ) and Δp s⁽ⁱ⁾(τ)/T_kⁱ (:meth:`Trajectory.formula`)."""
        knots, T, wp, const = self.knots, self.durations, self.waypoints, ops.constant

        def pick(values: NDArray[np.float64]):
            out = const(values[0])
            for j in range(1, T.size):
                out = ops.where(t >= knots[j], const(values[j]), out)
            return out

        start, end = pick(wp[:-1]), pick(wp[1:])
        Tk, T2, T3 = pick(T), pick(T**2), pick(T**3)
        tau = ops.clip((t - pick(knots[:-1])) / Tk, 0.0, 1.0)
        s = _septic_blend(tau)
        delta = end - start
        return (
            (1.0 - s[0]) * start + s[0] * end,  # exact at both ends of a segment
            delta * s[1] / Tk,
            delta * s[2] / T2,
            delta * s[3] / T3,
        )

    def _evaluate(self, t: NDArray[np.float64]) -> Derivatives:
        return self.formula(NUMPY, t[:, None])


class FourierSeries(Trajectory):
    """The finite Fourier series of Swevers et al. (1997), periodic with period 1/f_f.

    Per joint i, with ω_f = 2π f_f [rad/s] and H harmonics::

        q_d,i(t) = q0_i + Σ_{l=1..H} a_il/(ω_f l) sin(ω_f l t) − b_il/(ω_f l) cos(ω_f l t)
        q̇_d,i(t) =        Σ_l a_il cos(ω_f l t) + b_il sin(ω_f l t)

    ``q0`` (n,) [rad] is the offset (q_d's mean over a period), ``a`` and ``b`` (n, H)
    [rad/s] the velocity amplitudes of harmonic l, ``base_frequency`` f_f [Hz]. The
    derivatives up to order 3 are the series differentiated term by term (exact).
    q_d(0) = q0 − Σ_l b_l/(ω_f l); the motion starts (and, the series being periodic, ends
    after every whole period) at rest when Σ_l a_il = 0 (q̇_d(0) = 0) and Σ_l l b_il = 0
    (q̈_d(0) = 0): :meth:`starts_at_rest`.
    """

    def __init__(self, base_frequency: float, q0: ArrayLike, a: ArrayLike, b: ArrayLike):
        f = float(base_frequency)
        if not (math.isfinite(f) and f > 0):
            raise ConfigError(f"fourier: base_frequency must be a finite number > 0 Hz, got {f}")
        q0_arr = np.atleast_1d(np.asarray(q0, dtype=float)).ravel()
        n = q0_arr.size
        coefficients = []
        for name, x in (("a", a), ("b", b)):
            arr = np.asarray(x, dtype=float)
            if arr.ndim == 1 and n == 1:
                arr = arr[None, :]
            if arr.ndim != 2 or arr.shape[0] != n or arr.shape[1] < 1:
                raise ConfigError(
                    f"fourier: {name} must be (n = {n} joints, H >= 1 harmonics), got {arr.shape}"
                )
            coefficients.append(arr.copy())
        a_arr, b_arr = coefficients
        if a_arr.shape != b_arr.shape:
            raise ConfigError(f"fourier: a {a_arr.shape} and b {b_arr.shape} differ in shape")
        for name, arr in (("q0", q0_arr), ("a", a_arr), ("b", b_arr)):
            if not np.all(np.isfinite(arr)):
                raise ConfigError(f"fourier: {name} must be finite, got {arr.tolist()}")
        self.n = n
        self.base_frequency = f
        self.q0, self.a, self.b = q0_arr, a_arr, b_arr

    @property
    def harmonics(self) -> int:
        """H, the number of harmonics."""
        return self.a.shape[1]

    @property
    def period(self) -> float:
        """T_f = 1/f_f [s]."""
        return 1.0 / self.base_frequency

    def starts_at_rest(self, tol: float = 1e-9) -> bool:
        """Whether q̇_d(0) = q̈_d(0) = 0 (to ``tol`` rad/s, rad/s²), hence at every k·T_f."""
        _, v, acc, _ = self.evaluate(0.0)
        return bool(np.all(np.abs(v) <= tol) and np.all(np.abs(acc) <= tol))

    def to_config(self) -> dict[str, Any]:
        """The scenario ``trajectory:`` section that :func:`trajectory_from_config` reads."""
        return {
            "type": "fourier",
            "base_frequency": self.base_frequency,
            "q0": self.q0.tolist(),
            "a": self.a.tolist(),
            "b": self.b.tolist(),
        }

    def _evaluate(self, t: NDArray[np.float64]) -> Derivatives:
        omega = 2.0 * np.pi * self.base_frequency * np.arange(1, self.harmonics + 1)  # (H,)
        arg = np.outer(t, omega)  # (N, H)
        s, c = np.sin(arg), np.cos(arg)
        a, b = self.a, self.b  # (n, H)
        q = self.q0 + (s / omega) @ a.T - (c / omega) @ b.T
        v = c @ a.T + s @ b.T
        acc = (-s * omega) @ a.T + (c * omega) @ b.T
        jerk = (-c * omega**2) @ a.T + (-s * omega**2) @ b.T
        return q, v, acc, jerk


def trajectory_from_config(
    cfg: Mapping[str, Any], n: int, base_dir: str | Path | None = None
) -> Trajectory:
    """Build a trajectory of ``n`` joints from a scenario mapping.

    ``{"type": "sinusoid", "offset", "amplitude", "frequency" [Hz], "phase"}`` (offset and
    phase default 0); ``{"type": "point_to_point", "waypoints": [[...], ...], "durations",
    "t_start"}``; ``{"type": "csv", "path", "degree"}`` with ``path`` relative to
    ``base_dir``; ``{"type": "fourier", "base_frequency" [Hz], "q0" [rad], "a", "b"
    [rad/s]}`` with ``a`` and ``b`` n lists of H numbers (:class:`FourierSeries`; ``q0``
    defaults to 0). Per-joint scalars broadcast to n. Errors name the offending key.
    """
    if not isinstance(cfg, Mapping):
        raise ConfigError(f"trajectory: expected a mapping, got {type(cfg).__name__}")
    kind = cfg.get("type")
    if kind not in _ALLOWED_KEYS:
        raise ConfigError(
            f"trajectory.type: unknown trajectory type {kind!r}"
            f" (expected one of {', '.join(_ALLOWED_KEYS)})"
        )
    unknown = sorted(set(cfg) - _ALLOWED_KEYS[kind] - {"type"})
    if unknown:
        raise ConfigError(
            f"trajectory.{unknown[0]}: unknown key for type {kind!r}"
            f" (allowed: {', '.join(sorted(_ALLOWED_KEYS[kind]))})"
        )
    if kind == "sinusoid":
        for key in ("amplitude", "frequency"):
            if key not in cfg:
                raise ConfigError(f"trajectory.{key}: required for type 'sinusoid'")
        values = {
            key: _per_joint(cfg.get(key, 0.0), n, f"trajectory.{key}")
            for key in ("offset", "amplitude", "frequency", "phase")
        }
        if np.any(values["frequency"] < 0):
            raise ConfigError("trajectory.frequency: must be >= 0 Hz")
        return Sinusoid(**values)
    if kind == "point_to_point":
        for key in ("waypoints", "durations"):
            if key not in cfg:
                raise ConfigError(f"trajectory.{key}: required for type 'point_to_point'")
        wps = cfg["waypoints"]
        if not isinstance(wps, Sequence) or isinstance(wps, str) or len(wps) < 2:
            raise ConfigError("trajectory.waypoints: expected a list of at least 2 waypoints")
        wp = np.array([_per_joint(w, n, f"trajectory.waypoints[{k}]") for k, w in enumerate(wps)])
        durations = _per_joint(
            cfg["durations"], len(wps) - 1, "trajectory.durations", what="segment"
        )
        if np.any(durations <= 0):
            raise ConfigError(f"trajectory.durations: must be > 0 s, got {durations.tolist()}")
        t_start = _per_joint(cfg.get("t_start", 0.0), 1, "trajectory.t_start", what="value")
        return PointToPoint(wp, durations, t_start=float(t_start[0]))
    if kind == "fourier":
        return _fourier_from_config(cfg, n)
    path = cfg.get("path")
    if not isinstance(path, (str, Path)) or not str(path):
        raise ConfigError("trajectory.path: required for type 'csv' (a file name)")
    full = Path(path)
    if not full.is_absolute() and base_dir is not None:
        full = Path(base_dir) / full
    degree = cfg.get("degree", 7)
    if degree not in (5, 7) or isinstance(degree, bool):
        raise ConfigError(f"trajectory.degree: must be 5 or 7, got {degree!r}")
    return SplineTrajectory.from_csv(full, n=n, degree=int(degree))


# --- helpers -------------------------------------------------------------------------------

_ALLOWED_KEYS: dict[str, set[str]] = {
    "sinusoid": {"offset", "amplitude", "frequency", "phase"},
    "point_to_point": {"waypoints", "durations", "t_start"},
    "csv": {"path", "degree"},
    "fourier": {"base_frequency", "q0", "a", "b"},
}


def _fourier_from_config(cfg: Mapping[str, Any], n: int) -> FourierSeries:
    """A :class:`FourierSeries` from its section; ConfigError naming the key at fault."""
    for key in ("base_frequency", "a", "b"):
        if key not in cfg:
            raise ConfigError(f"trajectory.{key}: required for type 'fourier'")
    f = _per_joint(cfg["base_frequency"], 1, "trajectory.base_frequency", what="value")[0]
    if f <= 0:
        raise ConfigError(f"trajectory.base_frequency: must be > 0 Hz, got {f:g}")
    coefficients = {}
    for key in ("a", "b"):
        rows = cfg[key]
        if not isinstance(rows, Sequence) or isinstance(rows, str) or len(rows) != n:
            raise ConfigError(
                f"trajectory.{key}: expected {n} lists (one per joint) of H numbers (one per"
                " harmonic)"
            )
        first = rows[0]
        H = len(first) if isinstance(first, Sequence) and not isinstance(first, str) else 0
        if H < 1:
            raise ConfigError(f"trajectory.{key}[0]: expected a list of H >= 1 numbers")
        coefficients[key] = np.array(
            [
                _per_joint(r, H, f"trajectory.{key}[{i}]", what="harmonic")
                for i, r in enumerate(rows)
            ]
        )
    if coefficients["a"].shape != coefficients["b"].shape:
        raise ConfigError(
            f"trajectory.b: {coefficients['b'].shape[1]} harmonics, a has"
            f" {coefficients['a'].shape[1]}"
        )
    q0 = _per_joint(cfg.get("q0", 0.0), n, "trajectory.q0")
    return FourierSeries(f, q0, coefficients["a"], coefficients["b"])


def _septic_blend(tau):
    """s(τ) = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷ and its first three τ-derivatives (arrays or SX)."""
    t2 = tau * tau
    t3 = t2 * tau
    t4 = t3 * tau
    s = t4 * (35.0 + tau * (-84.0 + tau * (70.0 - 20.0 * tau)))
    ds = t3 * (140.0 + tau * (-420.0 + tau * (420.0 - 140.0 * tau)))
    dds = t2 * (420.0 + tau * (-1680.0 + tau * (2100.0 - 840.0 * tau)))
    ddds = tau * (840.0 + tau * (-5040.0 + tau * (8400.0 - 4200.0 * tau)))
    return s, ds, dds, ddds


def _per_joint(value: Any, n: int, key: str, what: str = "joint") -> NDArray[np.float64]:
    """A scalar or a list of ``n`` finite numbers → (n,) float array; ConfigError naming key."""
    if isinstance(value, bool) or isinstance(value, (str, bytes)) or value is None:
        raise ConfigError(f"{key}: expected a number or a list of numbers, got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{key}: expected a number or a list of numbers, got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    elif arr.ndim != 1 or arr.size != n:
        raise ConfigError(
            f"{key}: expected a scalar or {n} values (one per {what}), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{key}: values must be finite, got {arr.tolist()}")
    return arr
