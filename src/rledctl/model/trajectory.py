"""Desired joint trajectories q_d(t) with derivatives up to third order.

The paper's controller needs q_d, q̇_d, q̈_d and q_d⁽³⁾ bounded (the filter of eq. (8)
and the adaptation of eq. (9) use q̈_d; its bound uses q_d⁽³⁾). Every trajectory here
returns all four analytically:

- :class:`Sinusoid`: q_d = offset + A sin(2πft + φ) per joint, smooth for all t;
- :class:`PointToPoint`: rest-to-rest septic segments through waypoints, so q̇_d, q̈_d
  and q_d⁽³⁾ vanish at every waypoint and q_d⁽³⁾ is continuous;
- :class:`SplineTrajectory`: a clamped B-spline through sampled points (also from CSV).

Shapes: for a scalar t each returned array is (n,); for t of shape (N,) each is (N, n).
Units: rad, rad/s, rad/s², rad/s³.
"""

from __future__ import annotations

import csv
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import make_interp_spline

from rledctl.errors import ConfigError

__all__ = [
    "DERIVATIVE_NAMES",
    "Trajectory",
    "Sinusoid",
    "PointToPoint",
    "SplineTrajectory",
    "trajectory_from_config",
    "check_within_limits",
]

#: Names of the four returned quantities, in order (units rad, rad/s, rad/s², rad/s³).
DERIVATIVE_NAMES: tuple[str, str, str, str] = ("q_d", "qd_dot", "qd_ddot", "qd_dddot")

Derivatives = tuple[NDArray[np.float64], ...]


class Trajectory(ABC):
    """A desired joint trajectory of ``n`` joints with analytic derivatives up to order 3.

    Subclasses implement :meth:`_evaluate` on a 1-D time array; :meth:`evaluate` handles
    scalars. ``duration`` is the time after which q_d is constant (``inf`` if never).
    """

    n: int

    @property
    def duration(self) -> float:
        """Time [s] after which q_d stays constant; ``math.inf`` for periodic motion."""
        return math.inf

    def evaluate(self, t: ArrayLike) -> Derivatives:
        """Return ``(q_d, qd_dot, qd_ddot, qd_dddot)`` at time(s) ``t`` [s].

        Scalar ``t``: four (n,) arrays. ``t`` of shape (N,): four (N, n) arrays.
        Units rad, rad/s, rad/s², rad/s³.
        """
        t_arr = np.asarray(t, dtype=float)
        if t_arr.ndim > 1:
            raise ValueError(f"t must be a scalar or a 1-D array, got shape {t_arr.shape}")
        out = self._evaluate(np.atleast_1d(t_arr))
        if t_arr.ndim == 0:
            return tuple(o[0] for o in out)  # type: ignore[return-value]
        return out

    def __call__(self, t: ArrayLike) -> Derivatives:
        """Same as :meth:`evaluate`."""
        return self.evaluate(t)

    def bounds(self, t_end: float, samples: int = 2000, t0: float = 0.0) -> dict[str, NDArray]:
        """Sampled max |·| of each derivative over [t0, t_end].

        Returns ``{"q_d": (n,), "qd_dot": (n,), "qd_ddot": (n,), "qd_dddot": (n,)}``
        (rad, rad/s, rad/s², rad/s³); ``np.vstack(list(b.values()))`` is the (4, n) table.
        """
        t = np.linspace(t0, t_end, max(int(samples), 2))
        return {
            name: np.max(np.abs(d), axis=0)
            for name, d in zip(DERIVATIVE_NAMES, self.evaluate(t), strict=True)
        }

    @abstractmethod
    def _evaluate(self, t: NDArray[np.float64]) -> Derivatives:
        """Four (N, n) arrays for t of shape (N,)."""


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

    def _evaluate(self, t: NDArray[np.float64]) -> Derivatives:
        omega = 2.0 * np.pi * self.frequency  # rad/s, (n,)
        arg = np.outer(t, omega) + self.phase
        s, c = np.sin(arg), np.cos(arg)
        a = self.amplitude
        return (self.offset + a * s, a * omega * c, -a * omega**2 * s, -a * omega**3 * c)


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

    def _evaluate(self, t: NDArray[np.float64]) -> Derivatives:
        seg = np.clip(np.searchsorted(self.knots, t, side="right") - 1, 0, len(self.durations) - 1)
        T = self.durations[seg][:, None]
        tau = np.clip((t - self.knots[seg])[:, None] / T, 0.0, 1.0)
        delta = self.waypoints[seg + 1] - self.waypoints[seg]
        s = _septic_blend(tau)
        return (
            (1.0 - s[0]) * self.waypoints[seg] + s[0] * self.waypoints[seg + 1],  # exact at ends
            delta * s[1] / T,
            delta * s[2] / T**2,
            delta * s[3] / T**3,
        )


class SplineTrajectory(Trajectory):
    """Clamped B-spline through ``points`` (K, n) [rad] at ``times`` (K,) [s].

    Default ``degree=7``: scipy ``make_interp_spline(k=7)`` with q̇, q̈ and q⁽³⁾ clamped to
    zero at both ends, so q_d is C⁶ across the knots and q̇_d, q̈_d, q_d⁽³⁾ stay continuous
    when q_d holds the first point before ``times[0]`` and the last after ``times[-1]``.
    ``degree=5`` (k=5, q̇ and q̈ clamped to zero) gives a C⁴ spline, but q_d⁽³⁾ then jumps
    (boundedly) at the two ends. Both need at least 2 points.
    """

    MIN_POINTS = 2

    def __init__(
        self,
        times: ArrayLike,
        points: ArrayLike,
        degree: int = 7,
        joint_names: Sequence[str] | None = None,
    ):
        t = np.asarray(times, dtype=float).ravel()
        y = np.asarray(points, dtype=float)
        if y.ndim == 1:
            y = y[:, None]
        if degree not in (5, 7):
            raise ConfigError(f"spline: degree must be 5 or 7, got {degree}")
        if y.ndim != 2 or y.shape[0] != t.size:
            raise ConfigError(f"spline: points must be ({t.size}, n), got {y.shape}")
        if t.size < self.MIN_POINTS:
            raise ConfigError(
                f"spline: a degree-{degree} spline needs at least {self.MIN_POINTS} points,"
                f" got {t.size}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
            raise ConfigError("spline: times and points must be finite")
        if np.any(np.diff(t) <= 0):
            k = int(np.argmax(np.diff(t) <= 0)) + 1
            raise ConfigError(f"spline: times must be strictly increasing (sample {k}: {t[k]})")
        self.times, self.points, self.degree = t, y, degree
        self.n = y.shape[1]
        self.joint_names = tuple(joint_names) if joint_names is not None else None
        zero = np.zeros(self.n)
        clamp = [(order, zero) for order in range(1, (degree - 1) // 2 + 1)]
        self._spline = make_interp_spline(t, y, k=degree, bc_type=(clamp, clamp), axis=0)

    @classmethod
    def from_csv(cls, path: str | Path, n: int | None = None, degree: int = 7) -> SplineTrajectory:
        """Read a CSV with header ``t,<joint names or q1..qn>`` and one row per sample.

        ``t`` in s, joint columns in rad. Blank lines and lines starting with ``#`` are
        skipped. ``n``, if given, is the expected number of joint columns. Errors name the
        file and the line (and column) at fault.
        """
        times, rows, names = _read_csv(Path(path), n)
        if len(rows) < cls.MIN_POINTS:
            raise ConfigError(
                f"{path}: a degree-{degree} spline needs at least {cls.MIN_POINTS} data rows,"
                f" got {len(rows)}"
            )
        return cls(np.array(times), np.array(rows), degree=degree, joint_names=names)

    @property
    def duration(self) -> float:
        """Last sample time [s]; q_d holds the last point afterwards."""
        return float(self.times[-1])

    def _evaluate(self, t: NDArray[np.float64]) -> Derivatives:
        tc = np.clip(t, self.times[0], self.times[-1])
        outside = ((t < self.times[0]) | (t > self.times[-1]))[:, None]
        q = self._spline(tc)
        derivs = tuple(np.where(outside, 0.0, self._spline(tc, nu=k)) for k in (1, 2, 3))
        return (q, *derivs)


def trajectory_from_config(
    cfg: Mapping[str, Any], n: int, base_dir: str | Path | None = None
) -> Trajectory:
    """Build a trajectory of ``n`` joints from a scenario mapping.

    ``{"type": "sinusoid", "offset", "amplitude", "frequency" [Hz], "phase"}`` (offset and
    phase default 0); ``{"type": "point_to_point", "waypoints": [[...], ...], "durations",
    "t_start"}``; ``{"type": "csv", "path", "degree"}`` with ``path`` relative to
    ``base_dir``. Per-joint scalars broadcast to n. Errors name the offending key.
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


def check_within_limits(
    traj: Trajectory,
    q_lower: ArrayLike,
    q_upper: ArrayLike,
    t_end: float,
    samples: int = 2000,
    t0: float = 0.0,
    joint_names: Sequence[str] | None = None,
) -> None:
    """Raise ConfigError if q_d leaves [q_lower, q_upper] (n,) [rad] on [t0, t_end].

    Checked on ``samples`` evenly spaced times plus t_end; infinite bounds are ignored.
    The message names the joint index (0-based), the first time of violation and q_d.
    """
    lower = np.broadcast_to(np.asarray(q_lower, dtype=float), (traj.n,))
    upper = np.broadcast_to(np.asarray(q_upper, dtype=float), (traj.n,))
    t = np.linspace(t0, t_end, max(int(samples), 2))
    q = traj.evaluate(t)[0]
    bad = (q < lower) | (q > upper)  # comparisons with ±inf are never True
    if not bad.any():
        return
    k, j = min(zip(*np.nonzero(bad), strict=True), key=lambda kj: (kj[0], kj[1]))
    side, limit = ("lower", lower[j]) if q[k, j] < lower[j] else ("upper", upper[j])
    name = f" ({joint_names[j]})" if joint_names is not None else ""
    raise ConfigError(
        f"desired trajectory leaves the joint limits: joint index {j}{name} has"
        f" q_d = {q[k, j]:.6g} rad at t = {t[k]:.6g} s, {side} limit {limit:.6g} rad"
    )


# --- helpers -------------------------------------------------------------------------------

_ALLOWED_KEYS: dict[str, set[str]] = {
    "sinusoid": {"offset", "amplitude", "frequency", "phase"},
    "point_to_point": {"waypoints", "durations", "t_start"},
    "csv": {"path", "degree"},
}


def _septic_blend(tau: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """s(τ) = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷ and its first three τ-derivatives."""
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


#: Largest trajectory CSV read [bytes] (≈ 2 million rows of a 7-joint arm).
MAX_CSV_BYTES = 200_000_000


def _read_csv(path: Path, n: int | None) -> tuple[list[float], list[list[float]], tuple[str, ...]]:
    """Parse a trajectory CSV: times (K,), rows (K, n), joint names; errors name file:line."""
    if not path.is_file():
        raise ConfigError(f"trajectory file not found: {path}")
    if path.stat().st_size > MAX_CSV_BYTES:
        raise ConfigError(
            f"{path}: {path.stat().st_size / 1e6:.3g} MB is too large for a trajectory CSV "
            f"(limit {MAX_CSV_BYTES / 1e6:g} MB)"
        )
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            lines = [
                (lineno, row)
                for lineno, row in enumerate(csv.reader(fh), start=1)
                if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
            ]
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not UTF-8 text (a byte 0x{exc.object[exc.start : exc.start + 1].hex()}); "
            "save it as UTF-8"
        ) from None
    except (OSError, csv.Error) as exc:
        raise ConfigError(f"{path}: cannot read the CSV: {exc}") from None
    if not lines:
        raise ConfigError(f"{path}: empty file, expected a header 't,q1,...,qn'")
    header_line, header = lines[0]
    header = [h.strip() for h in header]
    if header[0].lower() not in ("t", "time"):
        raise ConfigError(
            f"{path}:{header_line}: first header column must be 't' (time in s), got {header[0]!r}"
        )
    names = tuple(header[1:])
    if not names:
        raise ConfigError(f"{path}:{header_line}: header has no joint columns after 't'")
    if n is not None and len(names) != n:
        raise ConfigError(
            f"{path}:{header_line}: header has {len(names)} joint columns, the robot has {n} joints"
        )
    times: list[float] = []
    rows: list[list[float]] = []
    for lineno, row in lines[1:]:
        if len(row) != len(header):
            raise ConfigError(f"{path}:{lineno}: {len(row)} columns, the header has {len(header)}")
        values = []
        for col, (cell, name) in enumerate(zip(row, header, strict=True), start=1):
            try:
                v = float(cell)
            except ValueError:
                raise ConfigError(
                    f"{path}:{lineno}: column {col} ({name}): {cell.strip()!r} is not a number"
                ) from None
            if not math.isfinite(v):
                raise ConfigError(
                    f"{path}:{lineno}: column {col} ({name}): {cell.strip()!r} is not finite"
                )
            values.append(v)
        if times and values[0] <= times[-1]:
            raise ConfigError(
                f"{path}:{lineno}: times must be strictly increasing,"
                f" t = {values[0]:g} follows t = {times[-1]:g}"
            )
        times.append(values[0])
        rows.append(values[1:])
    return times, rows, names
