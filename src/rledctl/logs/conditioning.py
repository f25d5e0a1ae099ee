"""Data conditioning of real logs: a uniform clock, the velocity channel's lag, dead channels.

What a real arm's log needs before identification (docs/identification.md, "Conditioning"),
each step measured and recorded in ``log.info["conditioning"]``, each refusal one
:class:`~rledctl.errors.ConfigError` line with the number:

- :func:`uniform_clock`: stamps that jitter are put on a uniform clock. The clock is the
  least-squares line t ≈ a + b·k through the stamps, k each stamp's slot (rounded); the
  jitter σ is the stamps' RMS deviation from it. Two readings of a jittered log: the samples
  were taken on the uniform clock and their *stamps* jitter (a receive time), or the samples
  were taken at their stamps (a loop that jitters). The first puts every sample on its slot
  (missing slots interpolated), the second interpolates linearly at the exact stamps; the one
  whose positions are smoother (the smaller Σ(Δ²q)²/Σ(Δq)² over the joints: the wrong
  reading adds q̇·δt of white roughness) is taken. A jitter σ above :data:`MAX_JITTER` of
  the period (no uniform clock fits: a loop whose period itself varies) is read at the
  stamps, on the mean period's grid, if q is smoother so than one per equal period; else
  refused.
- :func:`velocity_lag`: a logged velocity channel against the derivative of the position
  (both through one zero-phase low-pass): the lag of the peak of their cross-correlation
  per joint, refined to the sub-sample shift of the velocity that best matches the
  derivative (least squares). A lag is corrected by shifting the velocity
  (linear interpolation); a peak correlation below :data:`MIN_VELOCITY_CORRELATION`, a lag
  beyond :data:`MAX_LAG` seconds, or a gain on the derivative off 1 by more than
  :data:`MAX_VELOCITY_GAIN_ERROR` (deg/s, another scale) is refused. A channel that stays
  constant on a moving joint (:func:`silent_velocity`: a driver's zeros) is not read.
- :func:`dead_channels`: an effort channel with at least :data:`DEAD_ZERO_SHARE` exact zeros
  is dead: its joint's row is left out of the fit and the score, its motion kept.
- :func:`effort_white_level`: the effort's white-noise density above the motion's band, from
  which a model-independent noise floor of any filtered band follows (docs/real_logs.md).

:func:`condition_log` runs the three.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
import scipy.signal
from scipy.optimize import minimize_scalar

from rledctl.errors import ConfigError, Notice

if TYPE_CHECKING:  # annotations only: logs/joint_log.py calls this module (no import cycle)
    from rledctl.logs.joint_log import JointLog

__all__ = [
    "DEAD_ZERO_SHARE",
    "MAX_JITTER",
    "MAX_LAG",
    "MAX_VELOCITY_GAIN_ERROR",
    "MIN_VELOCITY_CORRELATION",
    "condition_log",
    "dead_channels",
    "effort_white_level",
    "silent_velocity",
    "uniform_clock",
    "unmeasured_times",
    "velocity_lag",
]

#: Largest stamp jitter σ, as a fraction of the sample period, put on a uniform clock.
MAX_JITTER = 0.2
#: Largest velocity-channel lag [s] corrected.
MAX_LAG = 1.0
#: Smallest peak correlation of the velocity channel with the position's derivative.
MIN_VELOCITY_CORRELATION = 0.9
#: Largest |gain − 1| of the velocity channel on the position's derivative (its unit).
MAX_VELOCITY_GAIN_ERROR = 0.2
#: Share of exact zeros from which an effort channel is dead.
DEAD_ZERO_SHARE = 0.8


def condition_log(log: JointLog) -> JointLog:
    """:func:`uniform_clock`, then a velocity channel that moving joints leave constant
    dropped (:func:`silent_velocity`, a :class:`~rledctl.errors.Notice`), then the velocity
    channel's lag corrected and its scale checked (:func:`velocity_lag`), then the dead effort
    channels marked (:func:`dead_channels`, ``log.dead``); what was done is in
    ``info["conditioning"]``."""
    log = uniform_clock(log)
    record = dict(log.info.get("conditioning", {}))
    silent = silent_velocity(log)
    if silent:
        warnings.warn(
            f"{log.source}: the velocity channel of moving joint(s) {', '.join(silent)} is "
            "constant (not measured): the velocities are not read, q is differentiated",
            Notice,
            stacklevel=2,
        )
        record["velocity_not_measured"] = list(silent)
        log = replace(log, v=None)
    if log.v is not None:
        lags, corr = velocity_lag(log)
        record["velocity_lag_s"] = dict(zip(log.joint_names, lags.tolist(), strict=True))
        record["velocity_correlation"] = dict(zip(log.joint_names, corr.tolist(), strict=True))
        v = log.v.copy()
        for i, lag in enumerate(lags):
            if abs(lag) > 0.5 * log.Ts:  # v(t) logs q̇(t − lag): shift it back by lag
                v[:, i] = np.interp(log.t + lag, log.t, log.v[:, i])
        log = replace(log, v=v)
    dead = dead_channels(log)
    record["dead_effort"] = list(dead)
    return replace(log, dead=dead, info={**log.info, "conditioning": record})


def uniform_clock(log: JointLog, max_jitter: float = MAX_JITTER) -> JointLog:
    """The log on a uniform clock (module docstring): its own if the stamps are uniform
    (``log.uniform``), else the least-squares clock with the samples on their slots or
    interpolated at their stamps, whichever leaves q smoother; ``info["conditioning"]["clock"]``
    says which, with the jitter σ and max [s].

    Raises:
        ConfigError: a jitter σ above ``max_jitter`` × the period (the number in the line).
    """
    if log.uniform:
        return log
    t = log.t
    Ts = log.Ts
    # slots: one per sample (no gap), or each interval's whole number of periods (gaps),
    # whichever leaves the stamps closer to their least-squares line t ≈ a + b·k
    best = None
    for counted in (False, True):
        b = Ts
        for _ in range(3 if counted else 1):
            steps = np.maximum(1.0, np.rint(np.diff(t) / b)) if counted else np.ones(t.size - 1)
            k = np.concatenate([[0.0], np.cumsum(steps)])
            A = np.column_stack([np.ones_like(k), k])
            (a, b), *_ = np.linalg.lstsq(A, t, rcond=None)
        spread = float(np.sqrt(np.mean((t - a - b * k) ** 2)))
        if best is None or spread < best[0]:
            best = (spread, a, b, k)
    _, a, b, k = best
    r = t - (a + b * k)
    sigma, worst = float(np.sqrt(np.mean(r * r))), float(np.max(np.abs(r)))

    def roughness(Q):
        d1, d2 = np.diff(Q, axis=0), np.diff(Q, 2, axis=0)
        moving = np.sum(d1 * d1, axis=0) > 0
        return float(np.sum(np.sum(d2 * d2, axis=0)[moving] / np.sum(d1 * d1, axis=0)[moving]))

    # no uniform clock fits the stamps (σ beyond max_jitter): a loop whose period itself
    # varies (the stamps random-walk away from any line), read at its stamps on the mean
    # period's grid if that leaves q smoother than one sample per equal period (a real
    # Panda's 1 kHz log: 2.3× smoother; stamps that are noise about equal periods read
    # rougher), else refused
    varying = sigma > max_jitter * b
    if varying:
        b = float((t[-1] - t[0]) / (t.size - 1))
        M = t.size
        grid = grid_t = t[0] + b * np.arange(M)
        slots = False
    else:
        slots = np.unique(k).size == k.size and np.all(np.diff(k) > 0)
        M = int(k[-1] - k[0]) + 1
        grid = a + b * (k[0] + np.arange(M))
        grid_t = grid - grid[0] + t[0]
    slot = k - k[0]

    def on_slots(x):
        return np.column_stack([np.interp(np.arange(M), slot, x[:, i]) for i in range(log.n)])

    def at_stamps(x):
        return np.column_stack([np.interp(grid, t, x[:, i]) for i in range(log.n)])

    snapped = on_slots(log.q) if slots else None
    interpolated = at_stamps(log.q)
    if varying and not roughness(interpolated) < roughness(log.q):
        raise ConfigError(
            f"{log.source}: the stamps jitter σ = {1e3 * sigma:.3g} ms (max {1e3 * worst:.3g} "
            f"ms) about a uniform {1e3 * best[2]:.4g} ms clock, {sigma / best[2]:.0%} of the "
            f"period, and q is no smoother read at them: beyond {max_jitter:.0%} the samples "
            "cannot be placed on a uniform clock"
        )
    use_slots = snapped is not None and roughness(snapped) <= roughness(interpolated)
    resample = on_slots if use_slots else at_stamps
    if log.u is not None:  # held: the last command at or before each clock time
        ref = slot if use_slots else (t - grid[0]) / b
        held = np.clip(np.searchsorted(ref, np.arange(M) + 1e-9, side="right") - 1, 0, log.N - 1)
        u = log.u[held]
    else:
        u = None
    if varying:
        intervals = np.diff(t)
        clock = {
            "method": "interpolated at the stamps (no uniform clock fits: a varying period)",
            "period_s": b,
            "jitter_std_s": float(np.std(intervals)),  # of the intervals, not about a line
            "jitter_max_s": float(np.max(np.abs(intervals - b))),
            "missing_slots": 0,
            "from_samples": log.N,
        }
    else:
        clock = {
            "method": "samples on the clock's slots" if use_slots else "interpolated at the stamps",
            "period_s": float(b),
            "jitter_std_s": sigma,
            "jitter_max_s": worst,
            "missing_slots": int(M - log.N),
            "from_samples": log.N,
        }
    info = {**log.info, "conditioning": {**log.info.get("conditioning", {}), "clock": clock}}
    if use_slots:
        lost = np.setdiff1d(np.arange(M), slot.astype(int))
        filled = tuple(float(x) for x in grid_t[lost])
    elif varying:
        # no slot is lost: every interval is the loop's own (the Panda's 500 of > 1.5 mean
        # periods, as unmeasured_times would mark them, would leave no fit sample clear)
        filled = ()
    else:
        filled = unmeasured_times(grid, t, b)
        filled = tuple(float(x - grid[0] + t[0]) for x in filled)
    return replace(
        log,
        filled=(*log.filled, *filled),
        t=grid_t,
        q=snapped if use_slots else interpolated,
        I=resample(log.I),
        u=u,
        v=None if log.v is None else resample(log.v),
        info=info,
    )


def unmeasured_times(grid: np.ndarray, stamps: np.ndarray, Ts: float) -> tuple[float, ...]:
    """The times of ``grid`` [s] that fall inside an interval between two ``stamps`` longer
    than 1.5·``Ts`` (a lost sample's slot: what is there is interpolated across the missing
    sample, not measured); a stamp's own time is never one of them."""
    stamps = np.asarray(stamps, float)
    k = np.clip(np.searchsorted(stamps, grid, side="right") - 1, 0, max(stamps.size - 2, 0))
    long = np.diff(stamps)[k] > 1.5 * Ts if stamps.size > 1 else np.zeros(grid.size, bool)
    off = np.abs(grid - stamps[k]) > 1e-9 * Ts
    return tuple(float(x) for x in grid[long & off])


def velocity_lag(log: JointLog, max_lag: float = MAX_LAG) -> tuple[np.ndarray, np.ndarray]:
    """Per joint, the lag [s] of the logged velocity behind the derivative of the logged
    position (the logged q̇(t) is q̇(t − lag)) and the peak correlation of the two (n,) each:
    both through one zero-phase 4th-order Butterworth at min(fs/10, 20 Hz), the
    cross-correlation's peak within ±``max_lag`` s, refined by the sub-sample shift (±2
    samples, linear interpolation) that best matches the derivative in least squares. A joint that
    does not move gets lag 0 and correlation 1.

    Raises:
        ConfigError: a moving joint whose peak correlation is below
            :data:`MIN_VELOCITY_CORRELATION` (not that joint's velocity), or whose lag is at
            the ±``max_lag`` edge.
    """
    Ts = log.Ts
    fs = 1.0 / Ts
    sos = scipy.signal.butter(4, min(fs / 10.0, 20.0) / (0.5 * fs), output="sos")
    dq = np.gradient(scipy.signal.sosfiltfilt(sos, log.q, axis=0), Ts, axis=0)
    v = scipy.signal.sosfiltfilt(sos, log.v, axis=0)
    K = int(min(round(max_lag / Ts), log.N // 4))
    lags, corr = np.zeros(log.n), np.ones(log.n)
    for i, joint in enumerate(log.joint_names):
        x, y = dq[:, i] - dq[:, i].mean(), v[:, i] - v[:, i].mean()
        norm = math.sqrt(float(x @ x) * float(y @ y))
        if not norm > 0 or float(x @ x) < 1e-12 * log.N:
            continue
        c = scipy.signal.correlate(y, x, mode="full", method="fft") / norm
        mid = x.size - 1
        window = c[mid - K : mid + K + 1]
        j = int(np.argmax(window))
        corr[i] = float(window[j])
        if corr[i] < MIN_VELOCITY_CORRELATION:
            raise ConfigError(
                f"{log.source}: joint '{joint}': the velocity channel does not follow the "
                f"derivative of the position (peak correlation {corr[i]:.2f} at "
                f"{1e3 * (j - K) * Ts:.4g} ms; at least {MIN_VELOCITY_CORRELATION:g}): not "
                "this joint's velocity, or another unit?"
            )
        if j in (0, window.size - 1):
            raise ConfigError(
                f"{log.source}: joint '{joint}': the velocity channel lags the position by "
                f"{1e3 * (j - K) * Ts:.4g} ms or more (at least {max_lag:g} s: not corrected)"
            )
        # refined: the shift of v that best matches dq (least squares over the interior)
        coarse = (j - K) * Ts
        edge = int(abs(j - K)) + int(0.1 * log.N)
        inner = slice(edge, log.N - edge)

        def mismatch(lag, i=i, inner=inner):
            shifted = np.interp(log.t + lag, log.t, v[:, i])
            return float(np.mean((shifted - dq[:, i])[inner] ** 2))

        best = minimize_scalar(
            mismatch, bounds=(coarse - 2 * Ts, coarse + 2 * Ts), method="bounded"
        )
        lags[i] = float(best.x)
        # its scale: the least-squares gain of the shifted channel on the derivative
        shifted = np.interp(log.t + lags[i], log.t, v[:, i])[inner]
        gain = float(shifted @ dq[inner, i]) / float(dq[inner, i] @ dq[inner, i])
        if abs(gain - 1.0) > MAX_VELOCITY_GAIN_ERROR:
            unit = (
                " (deg/s? velocities must be in rad/s)"
                if abs(gain * math.pi / 180 - 1) < 0.1
                else ""
            )
            raise ConfigError(
                f"{log.source}: joint '{joint}': the velocity channel is {gain:.4g}× the "
                f"derivative of the position (correlation {corr[i]:.2f}){unit}: another unit "
                "or scale than q's per second"
            )
    return lags, corr


def silent_velocity(log: JointLog, zero_share: float = DEAD_ZERO_SHARE) -> tuple[str, ...]:
    """The joints that move (their position changes) whose logged velocity channel does not:
    constant, or at least ``zero_share`` exact zeros (a driver that fills JointState's
    ``velocity`` with zeros when it measures none)."""
    if log.v is None:
        return ()
    moves = np.ptp(log.q, axis=0) > 0
    flat = (np.ptp(log.v, axis=0) == 0) | (np.mean(log.v == 0.0, axis=0) >= zero_share)
    return tuple(j for j, m, f in zip(log.joint_names, moves, flat, strict=True) if m and f)


def dead_channels(log: JointLog, zero_share: float = DEAD_ZERO_SHARE) -> tuple[str, ...]:
    """The joints whose effort channel holds at least ``zero_share`` exact zeros (a channel
    that is not published or not wired)."""
    share = np.mean(log.I == 0.0, axis=0)
    return tuple(j for j, s in zip(log.joint_names, share, strict=True) if s >= zero_share)


def effort_white_level(log: JointLog, above: float, nperseg: int = 512) -> np.ndarray:
    """Per joint, the one-sided power spectral density [A²/Hz] of the effort's white part:
    the median of the Welch periodogram (Hann, ``nperseg`` samples, mean removed) over the
    frequencies from ``above`` [Hz] (the top of the motion's band) to 0.9 × the Nyquist
    frequency. A white noise of this density passed through a filter of equivalent noise
    bandwidth B [Hz] has the standard deviation √(S·B): the noise floor of an effort filtered
    to that band, whatever model predicts it. NaN for a dead channel (``log.dead``).

    Raises:
        ConfigError: ``above`` not below 0.9 × the Nyquist frequency (no band to measure).
    """
    fs = 1.0 / log.Ts
    top = 0.45 * fs
    if not 0 <= above < top:
        raise ConfigError(
            f"{log.source}: no band above {above:g} Hz to measure the effort's white level "
            f"(the log's Nyquist frequency is {0.5 * fs:g} Hz)"
        )
    f, P = scipy.signal.welch(
        log.I - log.I.mean(axis=0), fs=fs, nperseg=min(nperseg, log.N), axis=0
    )
    band = (f >= above) & (f <= top)
    level = np.median(P[band], axis=0)
    level[[j in log.dead for j in log.joint_names]] = np.nan
    return level
