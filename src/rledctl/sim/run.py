"""The sampled-data closed loop: controller at Ts with zero-order-hold voltage, plant in between.

One sample k (t_k = k·Ts):

1. the measurement model samples the plant: q_meas (optionally quantised by an encoder)
   and I_meas (optionally with seeded Gaussian noise); never q̇, unless the controller
   declares ``needs_velocity`` (the baselines), which then gets the true q̇;
2. the controller returns u_k, held over [t_k, t_k+1);
3. the plant (q, q̇, I) is integrated over Ts with ``substeps`` fixed RK4 steps
   (default: enough to resolve the fastest electrical time constant L/R, see
   :meth:`RLEDPlant.suggested_substep`); RK4's global error is O(h⁴);
4. divergence — a non-finite state, |q̇| or |I| beyond the configured limits — stops
   the run with its time and cause; what was logged is kept.

Every ``log_every``-th sample is logged, so a long run stays bounded in memory. The
"python" backend here is the readable reference; the plant and the controller know
nothing of this loop.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from rledctl.model.trajectory import Trajectory
from rledctl.sim.plant import RLEDPlant
from rledctl.sim.results import SimResult

__all__ = ["LoopSettings", "Measurement", "run_closed_loop", "run_setup", "simulate"]


@dataclass(frozen=True)
class Measurement:
    """What the controller sees: sampled q and I.

    Attributes:
        encoder_counts: counts per revolution of the joint encoders (None: exact q);
            q_meas = Δ·round(q/Δ), Δ = 2π/counts [rad] (prismatic: ``linear_resolution``).
        linear_resolution: encoder resolution of prismatic joints [m].
        current_noise_std: standard deviation of the additive current noise [A].
        seed: seed of the noise (runs are reproducible bit for bit).
    """

    encoder_counts: int | None = None
    linear_resolution: float = 1e-6
    current_noise_std: float = 0.0
    seed: int = 0

    def sampler(self, joint_types: tuple[str, ...]) -> Callable:
        """A function (q, I) → (q_meas, I_meas) with its own seeded noise stream."""
        rng = np.random.default_rng(self.seed)
        quantum = None
        if self.encoder_counts:
            quantum = np.array(
                [
                    self.linear_resolution
                    if t == "prismatic"
                    else 2 * math.pi / self.encoder_counts
                    for t in joint_types
                ]
            )
        std = float(self.current_noise_std)

        def sample(q: np.ndarray, I: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            q_meas = q if quantum is None else quantum * np.round(q / quantum)
            I_meas = I if std == 0.0 else I + std * rng.standard_normal(I.shape)
            return q_meas, I_meas

        return sample


@dataclass(frozen=True)
class LoopSettings:
    """Timing, logging and divergence limits of a closed-loop run.

    Attributes:
        Ts: controller sample period [s].
        duration: simulated time [s].
        substeps: RK4 steps per sample (None: ceil(Ts / plant.suggested_substep())).
        log_every: log one sample in this many.
        max_velocity: |q̇| above this [rad/s] is a divergence.
        max_current: |I| above this [A] is a divergence.
        progress: show a progress bar (None: only on a terminal for runs > 2 s of wall time).
    """

    Ts: float = 1e-4
    duration: float = 1.0
    substeps: int | None = None
    log_every: int = 1
    max_velocity: float = 1e3
    max_current: float = 1e5
    progress: bool | None = None


def run_closed_loop(
    plant: RLEDPlant,
    controller,
    trajectory: Trajectory,
    q0: np.ndarray,
    q_dot0: np.ndarray | None = None,
    I0: np.ndarray | None = None,
    settings: LoopSettings | None = None,
    measurement: Measurement | None = None,
    info: dict | None = None,
) -> SimResult:
    """Run the sampled-data loop with the Python plant (Pinocchio ABA + RK4).

    Args:
        plant: the truth (eqs. 1–2).
        controller: anything with ``reset(t0, q0, I0)``, ``step(t, q_meas, I_meas)`` and
            ``log()`` (see :mod:`rledctl.control.base`); ``needs_velocity`` controllers get q̇.
        trajectory: the desired q_d(t) (logged as ``q_des``).
        q0, q_dot0, I0: initial plant state [rad, rad/s, A] (velocity and current default 0).
        settings: :class:`LoopSettings`.
        measurement: :class:`Measurement` (default: exact sampling).
        info: extra entries for ``SimResult.info``.

    Returns:
        :class:`~rledctl.sim.results.SimResult`; ``info["status"]`` is ``"diverged"`` with
        ``info["divergence"] = {"t": ..., "cause": ...}`` if the run left its limits.
    """
    s = settings or LoopSettings()
    n = plant.n
    steps = int(round(s.duration / s.Ts))
    substeps = s.substeps or max(1, math.ceil(s.Ts / plant.suggested_substep()))
    h = s.Ts / substeps
    sample = (measurement or Measurement()).sampler(plant.robot.joint_types)
    x = np.concatenate(
        [
            np.asarray(q0, float),
            np.zeros(n) if q_dot0 is None else np.asarray(q_dot0, float),
            np.zeros(n) if I0 is None else np.asarray(I0, float),
        ]
    )
    needs_velocity = bool(getattr(controller, "needs_velocity", False))
    q_meas, I_meas = sample(x[:n], x[2 * n :])
    controller.reset(0.0, q_meas, I_meas)
    probe = controller.log()
    p, nd = len(probe.get("alpha_hat", ())), len(probe.get("delta_hat", ()))
    n_log = steps // s.log_every + 2
    log = {
        "t": np.empty(n_log),
        "q": np.empty((n_log, n)),
        "q_des": np.empty((n_log, n)),
        "I": np.empty((n_log, n)),
        "I_des": np.empty((n_log, n)),
        "u": np.empty((n_log, n)),
        "alpha_hat": np.empty((n_log, p)),
        "delta_hat": np.empty((n_log, nd)),
    }
    j = 0
    status, divergence = "ok", None
    bar = _Progress(steps, s.progress)
    wall0 = time.perf_counter()
    u = u_prev = np.zeros(n)
    u_variation = np.zeros(n)  # Σ_k |u_k − u_{k−1}| at every sample (chattering), [V]
    for k in range(steps + 1):
        t = k * s.Ts
        if k > 0:
            q_meas, I_meas = sample(x[:n], x[2 * n :])
        if needs_velocity:
            u = controller.step(t, q_meas, I_meas, x[n : 2 * n].copy())
        else:
            u = controller.step(t, q_meas, I_meas)
        if k > 0:
            u_variation += np.abs(u - u_prev)
        u_prev = np.array(u, dtype=float)  # a copy: controllers may reuse their u buffer
        if k % s.log_every == 0 or k == steps:
            j = _log_sample(log, j, t, x, n, trajectory, controller.log(), u)
        if k == steps:
            break
        for _ in range(substeps):
            x = plant.rk4_step(x, u, h)
        cause = _divergence(x, n, s)
        if cause:
            status, divergence = "diverged", {"t": (k + 1) * s.Ts, "cause": cause}
            j = _log_sample(log, j, (k + 1) * s.Ts, x, n, trajectory, controller.log(), u)
            break
        bar.update(k)
    bar.close()
    wall = time.perf_counter() - wall0
    meta = {
        "backend": "python",
        "Ts": s.Ts,
        "substeps": substeps,
        "log_every": s.log_every,
        "duration": s.duration,
        "controller": getattr(controller, "name", type(controller).__name__),
        "robot": plant.robot.name,
        "status": status,
        "divergence": divergence,
        "wall_time_s": wall,
        "steps": steps,
        "u_total_variation": u_variation.tolist(),
    }
    meta.update(info or {})
    return SimResult(
        t=log["t"][:j],
        q=log["q"][:j],
        q_des=log["q_des"][:j],
        I=log["I"][:j],
        I_des=log["I_des"][:j],
        u=log["u"][:j],
        alpha_hat=log["alpha_hat"][:j],
        delta_hat=log["delta_hat"][:j],
        theta_min=np.asarray(getattr(controller, "theta_min", np.zeros(0)), float),
        theta_max=np.asarray(getattr(controller, "theta_max", np.zeros(0)), float),
        joint_names=tuple(plant.robot.joint_names),
        info=meta,
    )


def simulate(
    scenario,
    backend: str = "compiled",
    progress: bool | None = None,
    parametric_plant: bool = False,
) -> SimResult:
    """Run a scenario (a :class:`~rledctl.sim.scenario.Scenario` or a path to its YAML).

    Args:
        scenario: the scenario object or file.
        backend: ``"compiled"`` (default: the whole loop as generated C, compiled once and
            cached, :mod:`rledctl.sim.compiled`; CasADi's VM with one warning if there
            is no C compiler) or ``"python"`` (reference: Pinocchio ABA + NumPy controller,
            and the one for controllers without a compiled form). They run the same loop
            and agree to round-off, which the paper case's sgn(Ĩ) relay amplifies over
            seconds (tests/test_compiled.py gives the numbers).
        progress: progress bar (None: automatic).
        parametric_plant: compiled backend only: the plant's inertial parameters and rotor
            inertias are inputs of the generated code rather than constants, so runs that
            differ only in the plant's inertias or payloads (a sweep) share one library;
            slower per sample (ur5: +40 % ABA instructions).
    """
    from rledctl.sim.scenario import Scenario, load_scenario

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if backend not in ("compiled", "python"):
        from rledctl.errors import ConfigError

        raise ConfigError(f"unknown backend '{backend}' (available: compiled, python)")
    setup = scenario.build()
    settings = setup.settings if progress is None else replace(setup.settings, progress=progress)
    if backend == "compiled":
        from rledctl.sim.compiled import run_compiled

        return run_compiled(
            replace(setup, settings=settings),
            info={"scenario": scenario.name},
            parametric_plant=parametric_plant,
        )
    return run_setup(replace(setup, settings=settings), info={"scenario": scenario.name})


def run_setup(setup, info: dict | None = None) -> SimResult:
    """Run a :class:`~rledctl.sim.scenario.Setup` on the python backend (the counterpart of
    :func:`rledctl.sim.compiled.run_compiled`): :func:`run_closed_loop` with its
    plant, controller, trajectory, initial state, settings and measurement model."""
    return run_closed_loop(
        setup.plant,
        setup.controller,
        setup.trajectory,
        setup.q0,
        setup.q_dot0,
        setup.I0,
        settings=setup.settings,
        measurement=setup.measurement,
        info=info,
    )


# --------------------------------------------------------------------------- helpers


def _log_sample(log, j, t, x, n, trajectory, signals, u) -> int:
    log["t"][j] = t
    log["q"][j] = x[:n]
    log["q_des"][j] = trajectory.evaluate(t)[0]
    log["I"][j] = x[2 * n :]
    log["I_des"][j] = signals.get("I_des", np.full(n, np.nan))
    log["u"][j] = u
    if log["alpha_hat"].shape[1]:
        log["alpha_hat"][j] = signals["alpha_hat"]
    if log["delta_hat"].shape[1]:
        log["delta_hat"][j] = signals["delta_hat"]
    return j + 1


def _divergence(x: np.ndarray, n: int, s: LoopSettings) -> str | None:
    if not np.all(np.isfinite(x)):
        return "non-finite state (NaN or inf)"
    v_max = float(np.max(np.abs(x[n : 2 * n])))
    if v_max > s.max_velocity:
        return f"|q_dot| = {v_max:.4g} rad/s exceeds max_velocity = {s.max_velocity:.4g}"
    i_max = float(np.max(np.abs(x[2 * n :])))
    if i_max > s.max_current:
        return f"|I| = {i_max:.4g} A exceeds max_current = {s.max_current:.4g}"
    return None


class _Progress:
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
            from rich.progress import Progress

            self.bar = Progress(transient=True)
            self.bar.start()
            self.task = self.bar.add_task("simulating", total=self.total)
        self.bar.update(self.task, completed=k)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()
