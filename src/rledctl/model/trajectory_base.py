"""The desired-trajectory interface: q_d(t) with derivatives up to third order.

:class:`Trajectory` is what every desired trajectory implements (analytic q_d, q̇_d, q̈_d,
q_d⁽³⁾ on scalar or 1-D times, sampled bounds); :func:`check_within_limits` checks any of
them against the joint limits. The trajectories themselves are in
:mod:`rledctl.model.trajectory` and :mod:`rledctl.model.spline`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rledctl.errors import ConfigError

__all__ = ["DERIVATIVE_NAMES", "Trajectory", "check_within_limits"]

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

    def evaluate_into(self, t: NDArray[np.float64], out: Sequence[NDArray[np.float64]]) -> None:
        """Write ``(q_d, qd_dot, qd_ddot, qd_dddot)`` at times ``t`` (N,) [s] into ``out``:
        four float64 arrays (N, n) [rad, rad/s, rad/s², rad/s³], views allowed (a compiled
        chunk's columns of r). The numbers are :meth:`evaluate`'s bit for bit; by default
        they are its arrays copied, a trajectory may write them in place (:class:`Sinusoid`)."""
        for o, d in zip(out, self.evaluate(t), strict=True):
            o[...] = d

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

    def describe(self) -> str:
        """One line saying what the trajectory is (the exported C's comments)."""
        return type(self).__name__

    def formula(self, ops, t) -> Derivatives | None:
        """The closed form of ``(q_d, qd_dot, qd_ddot, qd_dddot)`` written against the
        operations facade :mod:`rledctl.ops`, or None when the trajectory has none (a spline).

        With ``ops = NUMPY`` and ``t`` a column (N, 1) it returns (N, n) arrays — what
        :meth:`evaluate` returns for a trajectory that has a formula; with ``ops = CASADI``
        and ``t`` a scalar ``SX`` it returns the (n, 1) expressions the C export compiles
        (``<name>_ref(t)``). One formula, so the reference in C is the NumPy one operation
        for operation.
        """
        return None

    @abstractmethod
    def _evaluate(self, t: NDArray[np.float64]) -> Derivatives:
        """Four (N, n) arrays for t of shape (N,)."""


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
