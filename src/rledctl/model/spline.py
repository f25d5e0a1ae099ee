"""Spline trajectories: a clamped B-spline through sampled points, read from CSV too.

:class:`SplineTrajectory` interpolates (K, n) points at K times with q̇, q̈ (and q⁽³⁾ for
degree 7) clamped to zero at both ends; :meth:`SplineTrajectory.from_csv` reads the
points from a ``t,<joints>`` CSV whose errors name the file, line and column.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rledctl.errors import ConfigError
from rledctl.model.trajectory_base import Derivatives, Trajectory

__all__ = ["MAX_CSV_BYTES", "SplineTrajectory"]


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
        from scipy.interpolate import make_interp_spline  # 0.5 s of import: only when used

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
