"""The sampled-data closed loop's semantics, written once for both backends.

One sample k (t_k = k·Ts), :func:`closed_loop_sample`:

1. measurement (:func:`measure`): q_meas = Δ·floor(q/Δ + ½) with an encoder of resolution
   Δ (round half up, on both backends), I_meas = I + σ_I·ν_k with ν_k ~ N(0, 1) from the
   scenario's seeded stream (drawn in Python, sample by sample, an input of the sample);
2. the law (:class:`~rledctl.control.law.Law`): u_k from the measurements it declares;
3. Σ_k |u_k − u_{k−1}|, the chattering measure, at every sample;
4. the plant, eqs. (1)–(2): ``substeps`` (default 1) exponential RK4 steps
   (:func:`exponential_rk4`) of h = Ts/substeps with u held (zero-order hold): the per-joint
   linear electromechanics exactly, the rest (:func:`~rledctl.sim.plant.rled_residual`, one
   ABA per stage) to fourth order;
5. divergence of x_{k+1} (:func:`divergence_code`): a sticky code (0 ok, 1 non-finite,
   2 |q̇| > max_velocity, 3 |I| > max_current; the first one stays).

The python backend evaluates it with NumPy (q̈ from Pinocchio's ABA), the compiled backend
traces it with CasADi (q̈ from the symbolic ABA) into C: the only difference between the two
is that independent pair of ABAs, and the summation order of the arithmetic.

Also here: the substep rule (:func:`substeps_for`), the classical :func:`rk4` (the
reference of the integrator's accuracy), the run log, the run's metadata and the progress
bar, shared by both backends.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from rledctl.control.law import Inputs
from rledctl.control.ops import Ops

__all__ = [
    "CAUSES",
    "LoopSettings",
    "Measurement",
    "Progress",
    "RunLog",
    "closed_loop_sample",
    "divergence_cause",
    "divergence_code",
    "encoder_quantum",
    "exponential_coefficients",
    "exponential_rk4",
    "integrator_parameters",
    "loop_parameters",
    "measure",
    "rk4",
    "run_info",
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
        substeps: RK4 steps per sample (None: :func:`substeps_for`).
        log_every: log one sample in this many.
        max_velocity: |q̇| above this [rad/s] is a divergence.
        max_current: |I| above this [A] is a divergence.
        progress: show a progress bar (None: only on a terminal for runs > 2 s of wall time).
    """

    Ts: float = 1e-4
    duration: float = 20.0
    substeps: int | None = None
    log_every: int = 1
    max_velocity: float = 1e3
    max_current: float = 1e5
    progress: bool | None = None


def substeps_for(settings: LoopSettings, plant) -> int:
    """Plant integration steps per sample: ``settings.substeps`` or 1 (the exponential RK4
    integrates the stiff linear electromechanics exactly; see :func:`exponential_rk4`)."""
    return settings.substeps or 1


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
    settings: LoopSettings, measurement: Measurement, joint_types, substeps: int
) -> dict[str, np.ndarray]:
    """The loop's numbers: h = Ts/substeps [s], σ_I [A], the divergence limits and, with an
    encoder, its resolution Δ per joint (``quantum``)."""
    out = {
        "h": np.array([settings.Ts / substeps]),
        "noise_std": np.array([float(measurement.current_noise_std)]),
        "max_velocity": np.array([float(settings.max_velocity)]),
        "max_current": np.array([float(settings.max_current)]),
    }
    quantum = encoder_quantum(measurement, joint_types)
    if quantum is not None:
        out["quantum"] = quantum
    return out


def measure(ops: Ops, q, I, nu, p: Mapping[str, Any]):
    """(q_meas, I_meas): Δ·floor(q/Δ + ½) if ``p`` has ``quantum``, and I + σ_I·ν."""
    q_meas = q
    if "quantum" in p:
        quantum = p["quantum"]
        q_meas = quantum * ops.floor(q / quantum + 0.5)
    return q_meas, I + p["noise_std"] * nu


def exponential_coefficients(A: np.ndarray, h: float) -> dict[str, np.ndarray]:
    """The matrices of ETDRK4 for a per-joint linear part A (9n,) and step h [s], each (9n,):

    E1 = e^{hA}, E2 = e^{hA/2}, Q = (h/2)·φ1(hA/2), F1 = h(φ1 − 3φ2 + 4φ3)(hA),
    F2 = h(2φ2 − 4φ3)(hA), F3 = h(4φ3 − φ2)(hA) (Cox & Matthews' weights), with
    φ_k(Z) = Σ_j Z^j/(j + k)!, from one matrix exponential of an augmented block matrix per
    joint (exact to round-off at any hA, no cancellation).
    """
    from scipy.linalg import expm

    n = A.size // 9
    blocks = np.asarray(A, float).reshape(3, 3, n)
    out = {k: np.zeros((3, 3, n)) for k in ("E1", "E2", "Q", "F1", "F2", "F3")}

    def phis(Z):
        m = Z.shape[0]
        big = np.zeros((4 * m, 4 * m))
        big[:m, :m] = Z
        for j in range(3):
            big[j * m : (j + 1) * m, (j + 1) * m : (j + 2) * m] = np.eye(m)
        X = expm(big)
        return X[:m, :m], X[:m, m : 2 * m], X[:m, 2 * m : 3 * m], X[:m, 3 * m :]

    for i in range(n):
        Z = blocks[:, :, i]
        E1, p1, p2, p3 = phis(h * Z)
        E2, q1, _, _ = phis(0.5 * h * Z)
        for key, value in (
            ("E1", E1),
            ("E2", E2),
            ("Q", 0.5 * h * q1),
            ("F1", h * (p1 - 3.0 * p2 + 4.0 * p3)),
            ("F2", h * (2.0 * p2 - 4.0 * p3)),
            ("F3", h * (4.0 * p3 - p2)),
        ):
            out[key][:, :, i] = value
    return {k: v.reshape(9 * n) for k, v in out.items()}


def _block_times(B, x, n: int, ops: Ops):
    """(B x) for per-joint 3×3 blocks B (9n,) and x = (x0, x1, x2) of three (n,) parts."""
    if not ops.symbolic:  # the same sums, in the same order, on (3, n) arrays at once
        Bm, X = B.reshape(3, 3, n), x.reshape(3, n)
        return (Bm[:, 0] * X[0] + Bm[:, 1] * X[1] + Bm[:, 2] * X[2]).reshape(3 * n)
    parts = [x[:n], x[n : 2 * n], x[2 * n :]]
    rows = []
    for r in range(3):
        acc = B[(3 * r) * n : (3 * r + 1) * n] * parts[0]
        for c in (1, 2):
            k = 3 * r + c
            acc = acc + B[k * n : (k + 1) * n] * parts[c]
        rows.append(acc)
    return ops.concat(rows)


def exponential_rk4(ops: Ops, N: Callable, x, u, c: Mapping[str, Any], substeps: int):
    """``substeps`` steps of the exponential RK4 of Cox & Matthews (ETDRK4) of ẋ = A x + N(x, u).

    A is the per-joint linear electromechanics (:meth:`~rledctl.sim.plant.RLEDPlant.
    electromechanics`), integrated exactly by the coefficients ``c``
    (:func:`exponential_coefficients`); N (:func:`~rledctl.sim.plant.rled_residual`) is
    evaluated 4 times per step (one ABA each), u held. Fourth order; with A = 0 it is the
    classical RK4. The stiff electrics (L/R) and the motor–link coupling K_N K_e/(L M̂) no
    longer limit the step, so one step per sample is as accurate as two classical RK4 steps
    (rledctl bench reports the error against a fine-step reference).
    """
    n = x.shape[0] // 3
    E1, E2, Q, F1, F2, F3 = (c[k] for k in ("E1", "E2", "Q", "F1", "F2", "F3"))
    for _ in range(substeps):
        Nx = N(x, u)
        E2x = _block_times(E2, x, n, ops)
        a = E2x + _block_times(Q, Nx, n, ops)
        Na = N(a, u)
        b = E2x + _block_times(Q, Na, n, ops)
        Nb = N(b, u)
        cc = _block_times(E2, a, n, ops) + _block_times(Q, 2.0 * Nb - Nx, n, ops)
        Nc = N(cc, u)
        x = (
            _block_times(E1, x, n, ops)
            + _block_times(F1, Nx, n, ops)
            + _block_times(F2, Na + Nb, n, ops)
            + _block_times(F3, Nc, n, ops)
        )
    return x


def integrator_parameters(plant, q_ref: np.ndarray, h: float) -> dict[str, np.ndarray]:
    """The exponential integrator's numbers for a plant: its coefficients at step h [s]
    about the posture q_ref [rad], and K_N/M̂ for the residual (:func:`rled_residual`)."""
    A = plant.electromechanics(q_ref)
    n = plant.n
    out = exponential_coefficients(A, h)
    out["KN_over_M"] = A[5 * n : 6 * n].copy()  # block entry (1, 2): K_N,i / M̂_i
    return out


def rk4(f: Callable, x, u, h, substeps: int):
    """``substeps`` classical Runge–Kutta steps of length h [s] of ẋ = f(x, u), u held."""
    for _ in range(substeps):
        k1 = f(x, u)
        k2 = f(x + 0.5 * h * k1, u)
        k3 = f(x + 0.5 * h * k2, u)
        k4 = f(x + h * k3, u)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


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
    substeps: int,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One sample of the loop (module docstring): ``(X_next, signals)``.

    Args:
        ops: :data:`~rledctl.control.ops.NUMPY` or :data:`~rledctl.control.ops.CASADI`.
        law: the :class:`~rledctl.control.law.Law` (or the python backend's adapter of a
            plain controller).
        X: ``x`` (3n,) = (q, q̇, I) [rad, rad/s, A], ``first`` (1 at sample 0), ``u_prev``,
            ``u_variation`` (n,) [V], ``divergence`` (code), ``law`` (the law's state).
        r: the reference at t_k (``t``, ``q_d``, ``qd_dot``, ``qd_ddot``, ``qd_dddot``).
        nu: (n,) standard normal draw of the current noise.
        p: ``loop`` (``h``, ``noise_std``, ``max_velocity``, ``max_current``, [``quantum``]),
            ``law`` (the law's parameters), ``integrator`` (:func:`integrator_parameters`);
            the plant's own are inside ``rhs``.
        rhs: the residual N(x, u) of eqs. (1)–(2) (:func:`~rledctl.sim.plant.rled_residual`).
        substeps: exponential RK4 steps per sample.

    Returns:
        X_next and the signals of sample k: ``x`` (x_k), ``I_des``, ``u``, ``alpha_hat``,
        ``delta_hat`` ((0,) if the law has none) and ``u_variation`` (after sample k).
    """
    x, first = X["x"], X["first"]
    n = x.shape[0] // 3
    q, q_dot, I = x[:n], x[n : 2 * n], x[2 * n :]
    pl = p["loop"]
    q_meas, I_meas = measure(ops, q, I, nu, pl)
    y = Inputs(law.name, tuple(law.inputs), {"q": q_meas, "I": I_meas, "q_dot": q_dot})
    u, signals, law_next = law.update(ops, X["law"], y, r, p["law"], first)
    u_variation = X["u_variation"] + ops.where(first, ops.zeros(n), ops.fabs(u - X["u_prev"]))
    x_next = exponential_rk4(ops, rhs, x, u, p["integrator"], substeps)
    code = divergence_code(ops, x_next, n, pl["max_velocity"], pl["max_current"])
    div = X["divergence"]
    X_next = {
        "x": x_next,
        "first": 0.0 * first,
        "u_prev": u,
        "u_variation": u_variation,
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
    }
    return X_next, out


class RunLog:
    """The logged rows of a run, preallocated (both backends log into one of these)."""

    KEYS = ("q", "q_des", "I", "I_des", "u", "alpha_hat", "delta_hat")

    def __init__(self, size: int, n: int, p: int, nd: int):
        self.j, self.n = 0, n
        self.t = np.empty(size)
        width = {"alpha_hat": p, "delta_hat": nd}
        self.data = {k: np.empty((size, width.get(k, n))) for k in self.KEYS}
        self.last_u_variation = np.zeros(n)

    def add(self, t: np.ndarray, q_des: np.ndarray, rows: Mapping[str, np.ndarray]) -> None:
        """Rows at times t (m,) [s] with q_d (m, n) and signals ``rows[key]`` (m, size):
        ``x`` (q, q̇, I), ``I_des``, ``u``, ``alpha_hat``, ``delta_hat``, ``u_variation``."""
        j, m, n = self.j, len(t), self.n
        x = rows["x"]
        self.t[j : j + m] = t
        self.data["q"][j : j + m] = x[:, :n]
        self.data["q_des"][j : j + m] = q_des
        self.data["I"][j : j + m] = x[:, 2 * n :]
        for key in ("I_des", "u", "alpha_hat", "delta_hat"):
            self.data[key][j : j + m] = rows[key]
        self.j += m
        self.last_u_variation = np.array(rows["u_variation"][-1], dtype=float)

    def arrays(self) -> dict[str, np.ndarray]:
        return {"t": self.t[: self.j], **{k: v[: self.j] for k, v in self.data.items()}}


def run_info(
    backend: str,
    settings: LoopSettings,
    substeps: int,
    controller: str,
    robot: str,
    status: str,
    divergence: dict | None,
    wall_time_s: float,
    u_total_variation: np.ndarray,
    **extra: Any,
) -> dict[str, Any]:
    """``SimResult.info`` of a run (the same keys on both backends, plus ``extra``)."""
    info = {
        "backend": backend,
        "Ts": settings.Ts,
        "substeps": substeps,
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
