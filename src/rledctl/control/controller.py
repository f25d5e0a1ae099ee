"""The plain-Python controller protocol: what an object that is not a law implements to run.

A :class:`~rledctl.control.law.Law` is a pure map and runs everywhere (both backends, sweeps,
C export). An arbitrary Python object — one that holds any Python state, calls SciPy or
another process — runs on the python backend only, through this protocol: the simulator
calls ``reset(t0, q0, I0)`` once, then ``step(t_k, q_k, I_k)`` at every sample
t_k = t0 + k·Ts (k = 0, 1, 2, ...) and holds the returned voltage u_k (n,) [V] over
[t_k, t_k + Ts) (zero-order hold); a controller whose ``needs_velocity`` is True is called as
``step(t_k, q_k, I_k, q_dot_k)``. ``sim/python_backend.py`` (``ProtocolLaw``) adapts it to the
law-shaped loop.

The same protocol is how a law is run sample by sample from Python:
:class:`~rledctl.control.law.LawStepper` wraps a law in it (the one adapter; the law itself
keeps no state).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Controller"]


@runtime_checkable
class Controller(Protocol):
    """What the python backend needs from a plain controller.

    Attributes:
        name: a name for the run's info.
        needs_velocity: True if ``step`` takes a fourth argument q̇ (n,) [rad/s].
        Ts: sample period [s]; ``step`` is called at t0 + k·Ts.
        n: number of joints.
        theta_min, theta_max: (p,) bounds of the projection set Π of eq. (11) (empty (0,)
            for controllers without adaptation of α̂).
        state: the controller's evolving quantities (None before ``reset``).
    """

    name: str
    needs_velocity: bool
    Ts: float
    n: int
    theta_min: np.ndarray
    theta_max: np.ndarray
    state: Any

    def reset(self, t0: float, q0: np.ndarray, I0: np.ndarray) -> None:
        """Create the state from the first sample: time t0 [s], q0 (n,) [rad], I0 (n,) [A]."""

    def step(self, t: float, q_meas: np.ndarray, I_meas: np.ndarray) -> np.ndarray:
        """Advance to sample t [s] with measured q (n,) [rad], I (n,) [A]; return u (n,) [V]."""

    def log(self) -> dict[str, np.ndarray]:
        """Copies of ``"I_des"`` (n,) [A], ``"alpha_hat"`` (p,), ``"delta_hat"`` (3,) or (0,)."""
