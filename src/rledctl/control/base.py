"""The Controller protocol every rledctl controller implements, and its small base class.

A controller is sampled-data: the simulator calls ``reset(t0, q0, I0)`` once, then
``step(t_k, q_k, I_k)`` at every sample t_k = t0 + k·Ts (k = 0, 1, 2, ...) and holds the
returned voltage u_k (n,) [V] over [t_k, t_k + Ts) (zero-order hold). A controller whose
``needs_velocity`` is True is called as ``step(t_k, q_k, I_k, q_dot_k)`` instead.

The redesigned controller's ``step`` has no velocity parameter at all: its signature is the
proof of "position and current only" (paper, remark 1 after eq. (20)).

Following Pinocchio's model/data split, a controller object describes (gains,
nominal model, precomputed constants) and never changes after construction; everything that
evolves lives in one explicit :attr:`ControllerBase.state` dataclass that ``reset`` creates
and ``step`` advances.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from rledctl.errors import ConfigError

__all__ = ["Controller", "ControllerBase", "ControllerState"]


@runtime_checkable
class Controller(Protocol):
    """What the simulator needs from a controller.

    Attributes:
        name: registry name (``"hybrid"``, ``"su1995"``, ...).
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


@dataclass(eq=False)
class ControllerState:
    """The signals every controller logs (subclasses add their own evolving quantities).

    Attributes:
        t: time of the last sample processed [s].
        k: index of that sample (0 for the sample given to ``reset``).
        I_d: desired armature current I_d (n,) [A] (eq. (6) for the adaptive designs).
        u: voltage u (n,) [V] returned for that sample.
        alpha_hat: estimate α̂_ak (p,) of eq. (9); (0,) for non-adaptive controllers.
        delta_hat: robust gains (δ̂1, δ̂2, δ̂3) of eqs. (18)–(20); (0,) if none.
    """

    t: float
    k: int
    I_d: np.ndarray
    u: np.ndarray
    alpha_hat: np.ndarray
    delta_hat: np.ndarray


class ControllerBase(ABC):
    """Shared bits of every rledctl controller: attributes, ``log``, argument checks.

    Subclasses set ``name`` and ``needs_velocity`` as class attributes, call
    ``super().__init__(n, Ts)``, and implement :meth:`reset` and :meth:`step`.
    """

    name: str = "controller"
    needs_velocity: bool = False

    def __init__(self, n: int, Ts: float):
        Ts = float(Ts)
        if not np.isfinite(Ts) or Ts <= 0.0:
            raise ConfigError(f"{self.name}: sample period Ts must be finite and > 0 s, got {Ts}")
        self.n = int(n)
        self.Ts = Ts
        self.theta_min = np.zeros(0)
        self.theta_max = np.zeros(0)
        self.state: ControllerState | None = None

    @abstractmethod
    def reset(self, t0: float, q0: np.ndarray, I0: np.ndarray) -> None:
        """Create :attr:`state` from the sample at t0 [s]: q0 (n,) [rad], I0 (n,) [A]."""

    @abstractmethod
    def step(self, t: float, q_meas: np.ndarray, I_meas: np.ndarray, *args: Any) -> np.ndarray:
        """Return the voltage u (n,) [V] to hold over [t, t + Ts)."""

    def log(self) -> dict[str, np.ndarray]:
        """Copies of the loggable signals of the last sample.

        Returns:
            ``{"I_des": (n,) [A], "alpha_hat": (p,), "delta_hat": (3,) or (0,)}``.
        """
        s = self._require_state()
        return {
            "I_des": s.I_d.copy(),
            "alpha_hat": s.alpha_hat.copy(),
            "delta_hat": s.delta_hat.copy(),
        }

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, n={self.n}, Ts={self.Ts:g})"

    # ------------------------------------------------------------------ helpers

    def _require_state(self) -> ControllerState:
        if self.state is None:
            raise RuntimeError(f"{self.name}: call reset(t0, q0, I0) before step() or log()")
        return self.state

    def _vector(self, value: Any, what: str) -> np.ndarray:
        """A float (n,) copy of a measurement; ValueError naming it if the shape is wrong."""
        a = np.array(value, dtype=float).reshape(-1)
        if a.shape != (self.n,):
            raise ValueError(f"{self.name}: {what} has {a.size} values, expected n = {self.n}")
        return a
