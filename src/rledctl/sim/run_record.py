"""What a backend records while its loop runs: the logged rows (:class:`RunLog`), the run's
metadata (:func:`run_info`), the progress bar and the sample loop's interrupt block
(:func:`sample_loop`), shared by both backends."""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np

from rledctl.interrupt import keep_partial
from rledctl.sim.integrator import (
    ExponentialRK4,
)
from rledctl.sim.loop import LoopSettings

__all__ = [
    "RunLog",
    "run_info",
    "Progress",
    "SampleLoop",
    "sample_loop",
]


class RunLog:
    """The logged rows of a run, preallocated (both backends log into one of these), and the
    loop's accumulators as of its last row (Σ|Δu| and :data:`~rledctl.sim.loop.PEAKS`).

    Args:
        size: rows; n: joints; p, nd: sizes of α̂ and δ̂; law: the sizes of the law's other
            signals by name (logged into ``law_signals``).
    """

    KEYS = ("q", "q_des", "I", "I_des", "u", "alpha_hat", "delta_hat")

    def __init__(self, size: int, n: int, p: int, nd: int, law: Mapping[str, int] | None = None):
        self.j, self.n = 0, n
        self.t = np.empty(size)
        width = {"alpha_hat": p, "delta_hat": nd}
        self.data = {k: np.empty((size, width.get(k, n))) for k in self.KEYS}
        self.law = {k: np.empty((size, int(m))) for k, m in (law or {}).items()}
        self.last_u_variation = np.zeros(n)
        self.last_peaks = np.zeros(4 * n)

    def add(self, t: np.ndarray, q_des: np.ndarray, rows: Mapping[str, np.ndarray]) -> None:
        """Rows at times t (m,) [s] with q_d (m, n) and signals ``rows[key]`` (m, size):
        ``x`` (q, q̇, I), ``I_des``, ``u``, ``alpha_hat``, ``delta_hat``, ``u_variation``,
        ``peaks`` and ``law.<name>`` for each of the law's other signals."""
        j, m, n = self.j, len(t), self.n
        x = rows["x"]
        self.t[j : j + m] = t
        self.data["q"][j : j + m] = x[:, :n]
        self.data["q_des"][j : j + m] = q_des
        self.data["I"][j : j + m] = x[:, 2 * n :]
        for key in ("I_des", "u", "alpha_hat", "delta_hat"):
            self.data[key][j : j + m] = rows[key]
        for key, data in self.law.items():
            data[j : j + m] = rows["law." + key]
        self.j += m
        self.last_u_variation = np.array(rows["u_variation"][-1], dtype=float)
        self.last_peaks = np.array(rows["peaks"][-1], dtype=float)

    def arrays(self) -> dict[str, Any]:
        """``SimResult``'s arrays: ``t``, the :attr:`KEYS` and ``law_signals``."""
        out: dict[str, Any] = {"t": self.t[: self.j]}
        out.update((k, v[: self.j]) for k, v in self.data.items())
        out["law_signals"] = {k: v[: self.j] for k, v in self.law.items()}
        return out


def run_info(
    backend: str,
    settings: LoopSettings,
    integrator: ExponentialRK4,
    controller: str,
    robot: str,
    status: str,
    divergence: dict | None,
    wall_time_s: float,
    u_total_variation: np.ndarray,
    peaks: np.ndarray | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """``SimResult.info`` of a run (the same keys on both backends, plus ``extra``).

    ``peaks`` (4n,) are the loop's :data:`~rledctl.sim.loop.PEAKS` as of the last logged row: they
    give
    ``peak_abs_I`` [A] and ``peak_abs_u`` [V] over every sample (n,), and
    ``time_over_current_limit`` and ``time_over_effort_limit`` [s] (n,), Ts per sample over
    the limit."""
    info = {
        "backend": backend,
        "Ts": settings.Ts,
        "substeps": integrator.substeps,
        "joint_groups": [list(g) for g in integrator.groups],
        "log_every": settings.log_every,
        "duration": settings.duration,
        "controller": controller,
        "robot": robot,
        "status": status,
        "divergence": divergence,
        "wall_time_s": wall_time_s,
        "steps": int(round(settings.duration / settings.Ts)),
        "u_total_variation": np.asarray(u_total_variation, float).tolist(),
    }
    if peaks is not None:
        peaks = np.asarray(peaks, float)
        n = peaks.size // 4
        info["peak_abs_I"] = peaks[:n].tolist()
        info["peak_abs_u"] = peaks[n : 2 * n].tolist()
        info["time_over_current_limit"] = (peaks[2 * n : 3 * n] * settings.Ts).tolist()
        info["time_over_effort_limit"] = (peaks[3 * n :] * settings.Ts).tolist()
    info.update(extra)
    return info


class Progress:
    """A rich progress bar, shown on a terminal once a run has taken more than 2 s."""

    def __init__(self, total: int, enabled: bool | None):
        self.total, self.enabled = total, enabled
        self.start = time.perf_counter()
        self.bar = None
        self.task = None
        self.every = max(1, total // 200)

    def update(self, k: int) -> None:
        if k % self.every or self.enabled is False:
            return
        if self.bar is None:
            auto = self.enabled is None and sys.stderr.isatty()
            if not (self.enabled or (auto and time.perf_counter() - self.start > 2.0)):
                return
            from rich.progress import Progress as RichProgress

            self.bar = RichProgress(transient=True)
            self.bar.start()
            self.task = self.bar.add_task("simulating", total=self.total)
        self.bar.update(self.task, completed=k)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


@dataclass
class SampleLoop:
    """A backend's sample loop in progress: its progress ``bar``, and whether Ctrl-C /
    SIGTERM ``interrupted`` it (its partial result kept)."""

    bar: Progress
    interrupted: bool = False


@contextmanager
def sample_loop(steps: int, progress: bool | None) -> Iterator[SampleLoop]:
    """The block of a backend's sample loop over ``steps`` samples: a :class:`Progress`
    bar (``progress``: shown, hidden, None automatic), closed however the block ends; Ctrl-C /
    SIGTERM in the block ends it with ``interrupted`` set where the run is to return its
    partial result (:func:`rledctl.interrupt.keep_partial`; otherwise the interrupt goes
    on)."""
    run = SampleLoop(Progress(steps, progress))
    try:
        yield run
    except KeyboardInterrupt:
        if not keep_partial():
            raise
        run.interrupted = True
    finally:
        run.bar.close()
