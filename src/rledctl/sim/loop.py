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

Also here: the substep rule (:func:`substeps_for`) and the loop's numbers
(:func:`loop_parameters`). What a backend records while the loop runs — the logged rows,
the run's metadata, the progress bar — is :mod:`rledctl.sim.run_record`; the classical RK4,
the reference of the integrator's accuracy, is :func:`rledctl.sim.integrator.rk4`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from rledctl.control.law import Inputs, checked_update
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
    "closed_loop_sample",
    "divergence_cause",
    "divergence_code",
    "encoder_quantum",
    "loop_accumulators",
    "loop_parameters",
    "measure",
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
