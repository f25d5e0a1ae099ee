"""The sampled-data closed loop's semantics, written once for both backends.

One sample k (t_k = k·Ts), :func:`closed_loop_sample`:

1. measurement (:func:`measure`): q_meas = Δ·floor(q/Δ + ½) with an encoder of resolution
   Δ (round half up, on both backends), I_meas = I + σ_I·ν_k with ν_k ~ N(0, 1) from the
   scenario's seeded stream (drawn in Python, sample by sample, an input of the sample);
2. the law (:class:`~rledctl.control.law.Law`): u_k from the measurements it declares;
3. Σ_k |u_k − u_{k−1}|, the chattering measure, and the peaks (max_k |I_k|, max_k |u_k|,
   the samples with |I_k| above the drive's ``current_limit`` and |K_N·I_k| above the URDF's
   effort limit: :data:`PEAKS`) at every sample, not on the logged samples only;
4. the plant, eqs. (1)–(2): ``substeps`` (default 1) exponential RK4 steps
   (:class:`~rledctl.sim.integrator.ExponentialRK4`) of h = Ts/substeps with u held
   (zero-order hold): the linear electromechanics of inertia-coupled joint groups exactly, the
   rest (:func:`~rledctl.sim.plant.rled_residual`, one ABA per stage) to fourth order;
5. divergence of x_{k+1} (:func:`divergence_code`): a sticky code (0 ok, 1 non-finite,
   2 |q̇| > max_velocity, 3 |I| > max_current; the first one stays).

The python backend evaluates it with NumPy (q̈ from Pinocchio's ABA), the compiled backend
traces it with CasADi (q̈ from the symbolic ABA) into C: the only difference between the two
is that independent pair of ABAs, and the summation order of the arithmetic.

Also here: the substep rule (:func:`substeps_for`), the run log, the run's metadata and the
progress bar, shared by both backends (the classical RK4, the reference of the integrator's
accuracy, is :func:`rledctl.sim.integrator.rk4`).
"""

from __future__ import annotations

import functools
import math
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np

from rledctl.control.law import Inputs, checked_update
from rledctl.interrupt import keep_partial
from rledctl.ops import Ops
from rledctl.sim.integrator import (
    COUPLING_THRESHOLD,
    ExponentialRK4,
    choose_joint_groups,
    joint_groups,
)

__all__ = [
    "CAUSES",
    "LAW_SIGNALS",
    "PEAKS",
    "LoopSettings",
    "Measurement",
    "Progress",
    "RunLog",
    "SampleLoop",
    "closed_loop_sample",
    "divergence_cause",
    "divergence_code",
    "encoder_quantum",
    "loop_accumulators",
    "loop_parameters",
    "measure",
    "run_info",
    "sample_loop",
    "integrator_for",
    "substeps_for",
]

_DBL_MAX = float(np.finfo(float).max)

#: Divergence codes of :func:`divergence_code` and their causes.
CAUSES = {
    1: "non-finite state (NaN or inf)",
    2: "|q_dot| exceeds max_velocity",
    3: "|I| exceeds max_current",
}


@dataclass(frozen=True)
class Measurement:
    """What the controller sees: sampled q and I.

    Attributes:
        encoder_counts: counts per revolution of the joint encoders (None: exact q);
            q_meas = Δ·floor(q/Δ + ½), Δ = 2π/counts [rad] (prismatic: ``linear_resolution``).
        linear_resolution: encoder resolution of prismatic joints [m].
        current_noise_std: standard deviation of the additive current noise [A].
        seed: seed of the noise (runs are reproducible bit for bit).
    """

    encoder_counts: int | None = None
    linear_resolution: float = 1e-6
    current_noise_std: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class LoopSettings:
    """Timing, logging and divergence limits of a closed-loop run.

    Attributes:
        Ts: controller sample period [s].
        duration: simulated time [s] (20 s: the paper's simulation).
        substeps: exponential RK4 steps per sample (None: :func:`substeps_for`).
        coupling_threshold: joints whose inertia coupling reaches this are integrated
            together (:func:`~rledctl.sim.integrator.joint_groups`; > 1: each joint alone);
            None (default): the coarsest grouping that meets the plant step's tolerance
            (:func:`~rledctl.sim.integrator.choose_joint_groups`) when every joint has a
            voltage limit, else :data:`~rledctl.sim.integrator.COUPLING_THRESHOLD`.
        log_every: log one sample in this many.
        max_velocity: |q̇| above this [rad/s] is a divergence.
        max_current: |I| above this [A] is a divergence.
        progress: show a progress bar (None: only on a terminal for runs > 2 s of wall time).
    """

    Ts: float = 1e-4
    duration: float = 20.0
    substeps: int | None = None
    coupling_threshold: float | None = None
    log_every: int = 1
    max_velocity: float = 1e3
    max_current: float = 1e5
    progress: bool | None = None


def substeps_for(settings: LoopSettings, plant) -> int:
    """Plant integration steps per sample: ``settings.substeps`` or 1 (the exponential RK4
    integrates the stiff linear electromechanics exactly; see :class:`ExponentialRK4`)."""
    return settings.substeps or 1


def integrator_for(settings: LoopSettings, plant, M: np.ndarray, actuators) -> ExponentialRK4:
    """The plant integrator of a run: :func:`substeps_for` steps per sample, the joints grouped
    by their coupling in the inertia M (n, n): at ``settings.coupling_threshold`` if given
    (:func:`joint_groups`); else, when every joint has a voltage limit, the coarsest grouping
    whose estimated error meets the tolerance (:func:`choose_joint_groups`) for the actuators'
    nominal motors, voltage steps of their limits and Ts; else (an unlimited amplifier: no
    bound on the voltage step the estimate needs) at :data:`COUPLING_THRESHOLD`."""
    M = np.asarray(M, float)
    m = substeps_for(settings, plant)
    U = np.asarray(actuators.voltage_limit, float)
    threshold = settings.coupling_threshold
    if threshold is None and not np.all(np.isfinite(U)):
        threshold = COUPLING_THRESHOLD
    if threshold is not None:
        return ExponentialRK4(plant.n, joint_groups(M, threshold), m)
    a = actuators
    groups = choose_joint_groups(M, a.KN0, a.Ke0, a.R0, a.L0, U, settings.Ts, m)
    return ExponentialRK4(plant.n, groups, m)


def encoder_quantum(measurement: Measurement, joint_types) -> np.ndarray | None:
    """Δ per joint (n,) [rad or m] of the encoders, or None for exact positions."""
    if not measurement.encoder_counts:
        return None
    return np.array(
        [
            measurement.linear_resolution
            if t == "prismatic"
            else 2 * math.pi / measurement.encoder_counts
            for t in joint_types
        ]
    )


def loop_parameters(
    settings: LoopSettings, measurement: Measurement, plant
) -> dict[str, np.ndarray]:
    """The loop's numbers: σ_I [A], the divergence limits, the limits the peaks are counted
    against (``current_limit`` [A], the drives' ratings, and ``effort_limit`` [N·m or N], the
    URDF's, per joint; inf where none is given) and, with an encoder, its resolution Δ per
    joint (``quantum``)."""
    effort = np.asarray(plant.robot.effort_limit, float)
    out = {
        "noise_std": np.array([float(measurement.current_noise_std)]),
        "max_velocity": np.array([float(settings.max_velocity)]),
        "max_current": np.array([float(settings.max_current)]),
        "current_limit": np.asarray(plant.actuators.current_limit, float).copy(),
        "effort_limit": np.where(np.isfinite(effort) & (effort > 0), effort, np.inf),
    }
    quantum = encoder_quantum(measurement, plant.robot.joint_types)
    if quantum is not None:
        out["quantum"] = quantum
    return out


#: The peaks a sample accumulates (``X["peaks"]``, 4n values, joint order within each): max |I|
#: [A], max |u| [V], and the number of samples at which |I| > ``current_limit`` and
#: |K_N·I| > ``effort_limit`` (true K_N). In a sample's signal ``peaks`` the maxima include
#: the sample and the counts do not (samples before t_k: Ts × count is the time over a limit
#: in [0, t_k), the last sample of a run standing for no time).
PEAKS = ("max_abs_I", "max_abs_u", "samples_over_current_limit", "samples_over_effort_limit")


def loop_accumulators(n: int) -> dict[str, np.ndarray]:
    """The loop state's accumulators at sample 0: ``u_prev``, ``u_variation`` (n,) and
    ``peaks`` (4n,), zero (:data:`PEAKS`)."""
    return {"u_prev": np.zeros(n), "u_variation": np.zeros(n), "peaks": np.zeros(4 * n)}


def measure(ops: Ops, q, I, nu, p: Mapping[str, Any]):
    """(q_meas, I_meas): Δ·floor(q/Δ + ½) if ``p`` has ``quantum``, and I + σ_I·ν."""
    q_meas = q
    if "quantum" in p:
        quantum = p["quantum"]
        q_meas = quantum * ops.floor(q / quantum + 0.5)
    return q_meas, I + p["noise_std"] * nu


def divergence_code(ops: Ops, x, n: int, max_velocity, max_current):
    """0 if x = (q, q̇, I) is within the limits, else the code of :data:`CAUSES`."""
    finite = ops.all(ops.fabs(x) <= _DBL_MAX)
    fast = ops.any(ops.fabs(x[n : 2 * n]) > max_velocity)
    high = ops.any(ops.fabs(x[2 * n :]) > max_current)
    return ops.where(finite, ops.where(fast, 2.0, ops.where(high, 3.0, 0.0)), 1.0)


def divergence_cause(x: np.ndarray, n: int, settings: LoopSettings, code: int = 0) -> str:
    """The cause of a divergence at x = (q, q̇, I), with the offending value."""
    if not np.all(np.isfinite(x)):
        return CAUSES[1]
    v_max = float(np.max(np.abs(x[n : 2 * n])))
    if v_max > settings.max_velocity:
        return f"|q_dot| = {v_max:.4g} rad/s exceeds max_velocity = {settings.max_velocity:.4g}"
    i_max = float(np.max(np.abs(x[2 * n :])))
    if i_max > settings.max_current:
        return f"|I| = {i_max:.4g} A exceeds max_current = {settings.max_current:.4g}"
    return CAUSES.get(int(code), "divergence")


def closed_loop_sample(
    ops: Ops,
    law,
    X: Mapping[str, Any],
    r: Mapping[str, Any],
    nu,
    p: Mapping[str, Mapping[str, Any]],
    rhs: Callable,
    integrator: ExponentialRK4,
    checked: bool = False,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One sample of the loop (module docstring): ``(X_next, signals)``.

    Args:
        ops: :data:`~rledctl.ops.NUMPY` or :data:`~rledctl.ops.CASADI`.
        law: the :class:`~rledctl.control.law.Law` (or the python backend's adapter of a
            plain controller).
        X: ``x`` (3n,) = (q, q̇, I) [rad, rad/s, A], ``first`` (1 at sample 0), ``u_prev``,
            ``u_variation`` (n,) [V], ``peaks`` (4n,) (:data:`PEAKS`), ``divergence`` (code),
            ``law`` (the law's state).
        r: the reference at t_k (``t``, ``q_d``, ``qd_dot``, ``qd_ddot``, ``qd_dddot``).
        nu: (n,) standard normal draw of the current noise.
        p: ``loop`` (:func:`loop_parameters`), ``law`` (the law's parameters),
            ``integrator`` (:meth:`ExponentialRK4.parameters`), ``plant``
            (:meth:`~rledctl.sim.plant.RLEDPlant.parameters`: its ``KN`` for the effort; the
            plant step reads its own inside ``rhs``).
        rhs: the q̈ residual N(x) of eqs. (1)–(2) (:func:`~rledctl.sim.plant.rled_residual`).
        integrator: the plant step (:func:`integrator_for`).
        checked: call the law under its contract
            (:func:`~rledctl.control.law.checked_update`: no writes to itself, a user's errors
            with their file and line): the trace, and NumPy's first samples.

    Returns:
        X_next and the signals of sample k: ``x`` (x_k), ``I_des``, ``u``, ``alpha_hat``,
        ``delta_hat`` ((0,) if the law has none), ``u_variation`` (after sample k), ``peaks``
        (:data:`PEAKS`) and ``law`` (the law's other signals, by name: what it returns
        besides ``I_d``, ``alpha_hat``, ``delta_hat``).
    """
    x, first = X["x"], X["first"]
    n = x.shape[0] // 3
    q, q_dot, I = x[:n], x[n : 2 * n], x[2 * n :]
    pl = p["loop"]
    q_meas, I_meas = measure(ops, q, I, nu, pl)
    y = Inputs(law.name, tuple(law.inputs), {"q": q_meas, "I": I_meas, "q_dot": q_dot})
    update = functools.partial(checked_update, law) if checked else law.update
    u, signals, law_next = update(ops, X["law"], y, r, p["law"], first)
    u_variation = X["u_variation"] + ops.where(first, ops.zeros(n), ops.fabs(u - X["u_prev"]))
    peaks, peaks_signal = _accumulate_peaks(ops, X["peaks"], I, u, n, pl, p["plant"]["KN"])
    x_next = integrator.step(ops, rhs, x, u, p["integrator"])
    code = divergence_code(ops, x_next, n, pl["max_velocity"], pl["max_current"])
    div = X["divergence"]
    X_next = {
        "x": x_next,
        "first": 0.0 * first,
        "u_prev": u,
        "u_variation": u_variation,
        "peaks": peaks,
        "divergence": ops.where(div, div, code),
        "law": law_next,
    }
    out = {
        "x": x,
        "I_des": signals["I_d"],
        "u": u,
        "alpha_hat": signals.get("alpha_hat", ops.empty()),
        "delta_hat": signals.get("delta_hat", ops.empty()),
        "u_variation": u_variation,
        "peaks": peaks_signal,
        "law": {k: v for k, v in signals.items() if k not in LAW_SIGNALS},
    }
    return X_next, out


#: The signals of a law the loop logs under their own names (``I_d`` as ``I_des``); the
#: others are logged by name as the law's (``SimResult.law_signals``).
LAW_SIGNALS = ("I_d", "alpha_hat", "delta_hat")


def _accumulate_peaks(ops: Ops, peaks, I, u, n: int, pl, KN):
    """(X_next's peaks, the sample's signal) of :data:`PEAKS` after sample k (x_k's I, u_k)."""
    I_abs, u_abs = ops.fabs(I), ops.fabs(u)
    peak_I, peak_u = peaks[:n], peaks[n : 2 * n]
    peak_I = ops.where(I_abs > peak_I, I_abs, peak_I)
    peak_u = ops.where(u_abs > peak_u, u_abs, peak_u)
    before = peaks[2 * n :]
    over_current = before[:n] + (I_abs > pl["current_limit"])
    over_effort = before[n:] + (KN * I_abs > pl["effort_limit"])
    return (
        ops.concat([peak_I, peak_u, over_current, over_effort]),
        ops.concat([peak_I, peak_u, before]),
    )


class RunLog:
    """The logged rows of a run, preallocated (both backends log into one of these), and the
    loop's accumulators as of its last row (Σ|Δu| and :data:`PEAKS`).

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

    ``peaks`` (4n,) are the loop's :data:`PEAKS` as of the last logged row: they give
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
