"""``rledctl excite``: an optimised periodic excitation trajectory for identification.

The trajectory is a finite Fourier series per joint (:class:`~rledctl.model.trajectory.
FourierSeries`, Swevers et al. 1997), period T_f = duration / ``periods``, H harmonics, at
rest at t = 0 and after every whole period (Σ_l a_il = 0, Σ_l l b_il = 0 imposed by
eliminating a_i1 and b_i1). Its coefficients minimise the condition number of the stacked
**identification regressor** W over one period's samples, subject to the limits.

**The identification regressor** (what ``rledctl identify`` estimates, per joint i):

- the mechanics, τ_i = Φa,i(q, q̇, q̈) α_a,i + f_v,i q̇_i + f_c,i sgn(q̇_i): row i of the
  augmented regressor Φa of eq. (4) (its own block of m_i base parameters, the rotor inertia
  J_i among them) with viscous and Coulomb friction columns — block W_m,i = [Φa,i, q̇_i,
  sgn q̇_i] (N × (m_i + 2));
- the electrics of eq. (2), u_i = L_i İ_i + R_i I_i + K_e,i q̇_i — block W_e,i = [İ_i, I_i,
  q̇_i] (N × 3), with the current the trajectory will draw estimated from the nominal inverse
  dynamics, I = K_N⁻¹ Φa α_a = Φa α_ak (eq. (5)), and İ its time derivative.

W is block diagonal: each block is its own least-squares problem (``identify`` solves
them joint by joint, each weighted by its own noise), so the criterion is the **largest
condition number of the 2n blocks**, κ(W) = max_b cond(W_b) — the worst-conditioned of the
problems, unchanged by any per-joint weighting. The columns are in SI units (rad, rad/s,
rad/s², m/s², A, A/s) as in the literature's raw condition number (Gautier & Khalil 1992);
Φa's entries are kinematic (the masses are in α_a). The report also gives the condition
number of W as one matrix (max σ / min σ over all blocks, which does depend on how the
joints are weighted against each other) and log det(WᵀW/N). ``criterion="logdet"``
maximises log det(WᵀW/N) instead (D-optimality, invariant to the parameters' units).

**The optimisation.** SLSQP (scipy) on the n·(2H − 1) free coefficients, from ``starts``
seeded random starts within a wall-time budget; the smooth objective: per block
c_b = (1/p)·log(Σσᵖ · Σσ⁻ᵖ) (≈ log cond(W_b)), then (1/p)·log Σ_b exp(p c_b) (≈ max_b,
p = 10), with its analytic gradient — σ's derivative from the SVD, Φa's through a compiled
reverse-mode CasADi function, the trajectory's linear in its coefficients. İ on the
period's uniform grid of N samples is the spectral derivative of I (exact for a periodic
signal up to aliasing). Constraints at the samples: the position range (URDF limits, a
margin inside), |q̇| (URDF velocity limits) and |q̈| (a bound), tightened by cos(πH/N) on
the grid, which bounds these trigonometric polynomials of degree H between the samples too
(Ehlich & Zeller 1964); and, estimated from the nominal inverse dynamics and the motor
equation u = L0 İ + R0 I + Ke0 q̇, |u| ≤ voltage_limit, |I| ≤ current_limit and the link
torque |K_N0 I − J0 q̈| ≤ the URDF effort limit, each at ``fraction`` of the limit (room
for the controller's corrections and the model's error; between samples these are
checked, not guaranteed). SLSQP sees the constraints at 64 samples first; samples of the
full grid that the result violates are added and SLSQP resumes (an exchange method), and a
result still violating the full grid is scaled back onto it.

:func:`design_excitation` is the design (robot + actuators → :class:`Excitation`);
:func:`identification_criterion` evaluates W's condition number for any trajectory (with
İ exact, from Pinocchio's RNEA derivatives) and :func:`excitation_peaks` its estimated
peaks. :func:`excite` runs the whole command on a scenario: the design, the criterion
against a plain sinusoid of the same amplitude per joint and against the scenario's own
trajectory, and the check by simulating the scenario with the excitation on its plant
(:func:`simulate_excitation`); :func:`write_excitation` writes excitation.yaml,
excitation.csv and the report.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize

from rledctl.cache import WeakMemo, weak_memo_table
from rledctl.errors import ConfigError
from rledctl.formats import format_value
from rledctl.interrupt import partial_runs
from rledctl.model.actuators import ActuatorSet
from rledctl.model.robot import RobotModel
from rledctl.model.trajectory import FourierSeries, Sinusoid
from rledctl.model.trajectory_base import Trajectory
from rledctl.symbolic.codegen import BatchFunction, compile_batched
from rledctl.symbolic.regressor import AugmentedRegressor, derive_regressor

__all__ = [
    "ASSUMED_ACCELERATION",
    "ASSUMED_SPAN",
    "ASSUMED_VELOCITY",
    "CRITERIA",
    "Criterion",
    "Excitation",
    "ExcitationLimits",
    "ExcitationProblem",
    "ExcitationReport",
    "design_excitation",
    "excitation_limits",
    "excitation_peaks",
    "coulomb_column",
    "excite",
    "excitation_scenario",
    "identification_criterion",
    "plain_sinusoid",
    "simulate_excitation",
    "write_excitation",
]

#: Acceleration bound [rad/s²] assumed when none is given (URDFs carry none).
ASSUMED_ACCELERATION = 5.0
#: Velocity bound [rad/s] assumed for a joint whose URDF gives no velocity limit.
ASSUMED_VELOCITY = 2.0
#: Half range [rad] about the reference posture assumed for a joint without position limits.
ASSUMED_SPAN = math.pi
#: The criteria :func:`design_excitation` minimises.
CRITERIA = ("cond", "logdet")
#: The largest max_b cond(W_b) of an excitation :func:`excite` accepts: above it the least
#: squares of identification amplify the measurements' relative noise by more than 10⁸ (an
#: optimised excitation of the zoo's arms is 10–100; a plain sinusoid ~10³), i.e. the limits
#: (a tiny ``max_acceleration``, ``span`` or duration) leave the arm all but unmoved.
UNIDENTIFIABLE_CONDITION = 1e8
#: Above this max_b cond(W_b) (ten times a plain sinusoid's) :func:`excite` warns that the
#: excitation is poor, with the number.
POOR_CONDITION = 1e4

_SOFTNESS = 10.0  # p of the soft condition number (1/p)·log(Σσᵖ·Σσ⁻ᵖ)
_FEASIBLE = 1e-6  # largest normalised constraint violation of an accepted optimum
_CONSTRAINT_SAMPLES = 64  # samples per period constrained at first (exchange method)
_EXCHANGE_ROUNDS = 4  # SLSQP runs per start, each adding the violated samples


# --------------------------------------------------------------------------- limits


@dataclass(frozen=True)
class ExcitationLimits:
    """The bounds the excitation is designed within (applied) and the limits they come from.

    Applied bounds, (n,) each (``np.inf`` where there is none): ``q_lower``, ``q_upper``
    [rad] (the range shrunk by the position margin), ``velocity`` [rad/s], ``acceleration``
    [rad/s²], ``voltage`` [V], ``current`` [A], ``effort`` [N·m] (link side). ``physical``:
    the limits themselves (URDF and actuator file, or the assumed values), the same keys.
    ``assumed``: one line per limit that was not given and was assumed or left open.
    """

    joint_names: tuple[str, ...]
    q_lower: NDArray[np.float64]
    q_upper: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    voltage: NDArray[np.float64]
    current: NDArray[np.float64]
    effort: NDArray[np.float64]
    physical: dict[str, NDArray[np.float64]]
    assumed: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: the applied bounds, the physical limits and the assumptions."""
        keys = ("q_lower", "q_upper", "velocity", "acceleration", "voltage", "current", "effort")
        return {
            "joint_names": list(self.joint_names),
            "applied": {k: _finite_or_none(getattr(self, k)) for k in keys},
            "physical": {k: _finite_or_none(v) for k, v in self.physical.items()},
            "assumed": list(self.assumed),
        }


def excitation_limits(
    robot: RobotModel,
    actuators: ActuatorSet,
    *,
    position_margin: float = 0.05,
    fraction: float = 0.8,
    max_acceleration: ArrayLike | None = None,
    span: ArrayLike | None = None,
) -> ExcitationLimits:
    """The bounds an excitation of ``robot`` driven by ``actuators`` is designed within.

    Args:
        robot: the arm; its URDF position, velocity and effort limits are used.
        actuators: the motors; ``voltage_limit`` and ``current_limit`` are used.
        position_margin: fraction of each joint's range kept free at both ends.
        fraction: the share of the velocity, voltage, current and effort limits the
            estimate may use (the rest is room for the controller and the model's error).
        max_acceleration: |q̈| bound [rad/s²], scalar or (n,); default
            :data:`ASSUMED_ACCELERATION` (assumed: a URDF has none).
        span: restrict each joint to the reference posture ± span [rad] (scalar or (n,)),
            e.g. to stay clear of the table or the arm itself (no collision model here).

    A joint without position limits (continuous) gets q_reference ± :data:`ASSUMED_SPAN`,
    without a velocity limit :data:`ASSUMED_VELOCITY`; a missing voltage, current or effort
    limit leaves that quantity unconstrained. Each is one line of ``assumed``.

    Raises:
        ConfigError: a margin or fraction out of (0, 1), a non-positive bound, or a joint
            whose range is empty after the margin.
    """
    n, names = robot.n, robot.joint_names
    if not 0.0 <= position_margin < 0.5:
        raise ConfigError(f"position margin must be in [0, 0.5), got {position_margin:g}")
    if not 0.0 < fraction <= 1.0:
        raise ConfigError(f"limit fraction must be in (0, 1], got {fraction:g}")
    assumed: list[str] = []
    lo, hi = np.array(robot.q_lower, float), np.array(robot.q_upper, float)
    q_ref = np.asarray(robot.q_reference, float)
    for i in np.flatnonzero(~(np.isfinite(lo) & np.isfinite(hi))):
        lo[i] = q_ref[i] - ASSUMED_SPAN if not np.isfinite(lo[i]) else lo[i]
        hi[i] = q_ref[i] + ASSUMED_SPAN if not np.isfinite(hi[i]) else hi[i]
        assumed.append(
            f"joint '{names[i]}': no position limits in the URDF: assumed"
            f" [{lo[i]:.4g}, {hi[i]:.4g}] rad (the reference posture ± {ASSUMED_SPAN:.4g})"
        )
    physical_lo, physical_hi = lo.copy(), hi.copy()
    if span is None:
        assumed.append(
            "no collision model: each joint may use its whole range (restrict it with --span)"
        )
    else:
        s = _per_joint(span, n, "span")
        lo, hi = np.maximum(lo, q_ref - s), np.minimum(hi, q_ref + s)
    room = hi - lo
    q_lower, q_upper = lo + position_margin * room, hi - position_margin * room
    for i in np.flatnonzero(~(q_upper > q_lower)):
        raise ConfigError(
            f"joint '{names[i]}': no room to move: range [{lo[i]:.4g}, {hi[i]:.4g}] rad"
            f" after the span and a {position_margin:.0%} margin"
        )
    v_lim = np.array(robot.velocity_limit, float)
    for i in np.flatnonzero(~(np.isfinite(v_lim) & (v_lim > 0))):
        v_lim[i] = ASSUMED_VELOCITY
        assumed.append(
            f"joint '{names[i]}': no velocity limit in the URDF: assumed {ASSUMED_VELOCITY:g} rad/s"
        )
    if max_acceleration is None:
        acc = np.full(n, ASSUMED_ACCELERATION)
        assumed.append(
            f"no acceleration bound given: assumed {ASSUMED_ACCELERATION:g} rad/s² per joint"
            " (--max-acceleration)"
        )
    else:
        acc = _per_joint(max_acceleration, n, "max_acceleration")
    physical = {
        "q_lower": physical_lo,
        "q_upper": physical_hi,
        "velocity": v_lim,
        "acceleration": acc,
        "voltage": np.array(actuators.voltage_limit, float),
        "current": np.array(actuators.current_limit, float),
        "effort": np.array(robot.effort_limit, float),
    }
    for key, what, where in (
        ("voltage", "voltage_limit", "the actuator file"),
        ("current", "current_limit", "the actuator file"),
        ("effort", "effort limit", "the URDF"),
    ):
        missing = [names[i] for i in np.flatnonzero(~np.isfinite(physical[key]))]
        if missing:
            assumed.append(f"no {what} in {where} for {', '.join(missing)}: not constrained")
    return ExcitationLimits(
        joint_names=tuple(names),
        q_lower=q_lower,
        q_upper=q_upper,
        velocity=fraction * v_lim,
        acceleration=acc,
        voltage=fraction * physical["voltage"],
        current=fraction * physical["current"],
        effort=fraction * physical["effort"],
        physical=physical,
        assumed=tuple(assumed),
    )


# --------------------------------------------------------------------------- criterion


@dataclass(frozen=True)
class Criterion:
    """How well a trajectory excites the identification regressor W (module docstring).

    ``condition_number``: the criterion, max over W's blocks of cond(W_b) (inf if one is
    rank deficient); ``weakest``: that block (``"mechanics <joint>"`` or ``"electrics
    <joint>"``); ``blocks``: cond(W_b) per block name; ``stacked_condition_number``: max σ /
    min σ of W as one matrix; ``log_det``: log det(WᵀW / N) (−inf if singular); ``samples``
    N and ``columns`` (W's column count).
    """

    condition_number: float
    weakest: str
    blocks: dict[str, float]
    stacked_condition_number: float
    log_det: float
    samples: int
    columns: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-able (infinities as None)."""
        return {
            "condition_number": _finite_or_none(self.condition_number),
            "weakest": self.weakest,
            "blocks": {k: _finite_or_none(v) for k, v in self.blocks.items()},
            "stacked_condition_number": _finite_or_none(self.stacked_condition_number),
            "log_det": _finite_or_none(self.log_det),
            "samples": self.samples,
            "columns": self.columns,
        }


def coulomb_column(q_dot: ArrayLike) -> NDArray[np.float64]:
    """sgn(q̇) [1], the Coulomb friction column, 0 where |q̇| < 1e-9 rad/s (at rest: the
    excitation's q̇(0) = 0 evaluates to ±1e-16, which must not count as motion)."""
    v = np.asarray(q_dot, float)
    return np.sign(v) * (np.abs(v) >= 1e-9)


def identification_criterion(
    regressor: AugmentedRegressor,
    actuators: ActuatorSet,
    trajectory: Trajectory,
    t: ArrayLike,
    *,
    friction: bool = True,
    electrical: bool = True,
) -> Criterion:
    """The :class:`Criterion` (max_b cond(W_b), log det(WᵀW/N)) along ``trajectory``.

    W stacks, at the times ``t`` (N,) [s], the per-joint blocks [Φa,i, q̇_i, sgn q̇_i]
    (eq. (4)'s row i with friction; without the two friction columns if not ``friction``)
    and, if ``electrical``, [İ_i, I_i, q̇_i] of eq. (2) with I = K_N0⁻¹ τ, τ the nominal
    RNEA with armature J0 (= Φa α_a) and İ = K_N0⁻¹ τ̇ exact (τ̇ = ∂τ/∂q q̇ + ∂τ/∂q̇ q̈ +
    (D + J0) q⁽³⁾ from Pinocchio's RNEA derivatives).
    """
    t = np.asarray(t, float).ravel()
    q, v, a, j = trajectory.evaluate(t)
    blocks = regressor.phi_a_blocks(q, v, a)
    if blocks.ndim == 1:
        blocks = blocks[None, :]
    I, I_dot = None, None
    if electrical:
        tau, tau_dot = _inverse_dynamics(regressor.robot, actuators, q, v, a, j)
        KN = np.asarray(actuators.KN0, float)
        I, I_dot = tau / KN, tau_dot / KN
    kept = _identifiable_columns(regressor)
    parts = _regressor_blocks(regressor, blocks, v, I, I_dot, friction, kept)
    sigmas = [np.linalg.svd(W, compute_uv=False) for _, W in parts]
    return _criterion_from_sigmas([name for name, _ in parts], sigmas, t.size)


def excitation_peaks(
    robot: RobotModel, actuators: ActuatorSet, trajectory: Trajectory, t: ArrayLike
) -> dict[str, NDArray[np.float64]]:
    """The estimated extremes of a trajectory on the nominal model, (n,) each.

    ``q_min``, ``q_max`` [rad]; ``qd_dot``, ``qd_ddot`` max |q̇_d| [rad/s], |q̈_d| [rad/s²];
    ``current`` max |I| [A] with I = K_N0⁻¹ τ (nominal RNEA with armature J0); ``voltage``
    max |u| [V] with u = L0 İ + R0 I + Ke0 q̇ (eq. (2), İ exact); ``effort`` max |K_N0 I −
    J0 q̈| [N·m] (the link-side torque). Over the times ``t`` [s].
    """
    q, v, a, j = trajectory.evaluate(np.asarray(t, float).ravel())
    tau, tau_dot = _inverse_dynamics(robot, actuators, q, v, a, j)
    KN = np.asarray(actuators.KN0, float)
    I, I_dot = tau / KN, tau_dot / KN
    u = np.asarray(actuators.L0) * I_dot + np.asarray(actuators.R0) * I + actuators.Ke0 * v
    link = tau - np.asarray(actuators.J0, float) * a
    return {
        "q_min": q.min(axis=0),
        "q_max": q.max(axis=0),
        "qd_dot": np.abs(v).max(axis=0),
        "qd_ddot": np.abs(a).max(axis=0),
        "current": np.abs(I).max(axis=0),
        "voltage": np.abs(u).max(axis=0),
        "effort": np.abs(link).max(axis=0),
    }


def plain_sinusoid(
    excitation_trajectory: Trajectory, t: ArrayLike, limits: ExcitationLimits
) -> Sinusoid:
    """The plain sinusoid of the same amplitude per joint the report compares against.

    q_i = c_i + A_i sin(2π f_i t): c_i and A_i the centre and half range of
    ``excitation_trajectory`` over ``t`` [s]; the frequencies spread evenly over
    [0.57 f_max, f_max] across the joints (the ratio of the project's default sinusoid,
    0.2–0.35 Hz), f_max [Hz] the highest at which every joint's sinusoid keeps within its
    velocity and acceleration bounds (A ω ≤ q̇_max, A ω² ≤ q̈_max).
    """
    q = excitation_trajectory.evaluate(np.asarray(t, float).ravel())[0]
    lo, hi = q.min(axis=0), q.max(axis=0)
    amplitude = np.maximum((hi - lo) / 2, 1e-12)
    omega = np.minimum(limits.velocity / amplitude, np.sqrt(limits.acceleration / amplitude))
    f_max = float(np.min(omega)) / (2 * np.pi)
    n = q.shape[1]
    freqs = np.linspace(0.2 / 0.35 * f_max, f_max, n) if n > 1 else np.array([f_max])
    return Sinusoid(offset=(lo + hi) / 2, amplitude=(hi - lo) / 2, frequency=freqs)


# --------------------------------------------------------------------------- the design


@dataclass(frozen=True)
class Excitation:
    """An optimised excitation: the trajectory, what it was designed for and how well.

    ``trajectory``: the :class:`FourierSeries`; ``duration`` [s] = ``periods`` · T_f;
    ``limits``: the :class:`ExcitationLimits`; ``criterion``: its :class:`Criterion` over
    ``samples`` per period (İ exact); ``peaks``: :func:`excitation_peaks` on a grid of
    ``4·samples`` per period; ``criterion_name``; ``optimisation``: the starts (each
    start's criterion, iterations, status), the wall time [s] and the budget.
    """

    trajectory: FourierSeries
    duration: float
    periods: int
    limits: ExcitationLimits
    criterion: Criterion
    peaks: dict[str, NDArray[np.float64]]
    criterion_name: str
    samples: int
    optimisation: dict[str, Any] = field(default_factory=dict)

    def trajectory_section(self) -> dict[str, Any]:
        """The scenario ``trajectory:`` section (``type: fourier``)."""
        return self.trajectory.to_config()

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary."""
        return {
            "trajectory": self.trajectory_section(),
            "duration": self.duration,
            "periods": self.periods,
            "period": self.trajectory.period,
            "harmonics": self.trajectory.harmonics,
            "criterion_name": self.criterion_name,
            "criterion": self.criterion.to_dict(),
            "peaks": {k: v.tolist() for k, v in self.peaks.items()},
            "limits": self.limits.to_dict(),
            "optimisation": self.optimisation,
        }


def design_excitation(
    robot: RobotModel,
    actuators: ActuatorSet,
    duration: float,
    *,
    harmonics: int = 5,
    periods: int | None = None,
    period: float | None = None,
    limits: ExcitationLimits | None = None,
    regressor: AugmentedRegressor | None = None,
    criterion: str = "cond",
    friction: bool = True,
    electrical: bool = True,
    start: ArrayLike | str | None = None,
    samples: int = 256,
    starts: int = 4,
    seed: int = 0,
    time_budget: float = 60.0,
    max_iterations: int = 150,
) -> Excitation:
    """The Fourier-series excitation that minimises max_b cond(W_b) within the limits.

    Args:
        robot: the arm (its nominal inertias: the URDF's).
        actuators: the motors; the nominal L0, R0, Ke0, K_N0, J0 estimate u and I, the
            ``voltage_limit`` and ``current_limit`` bound them.
        duration: total time [s], a whole number of periods.
        harmonics: H ≥ 2 (two are used by the rest conditions at t = 0).
        periods: whole periods in ``duration`` (repeating a period averages noise).
        period: or T_f [s] itself (``duration`` must be a whole multiple of it); neither:
            one period.
        limits: the bounds (default :func:`excitation_limits` with its defaults).
        regressor: the robot's :class:`AugmentedRegressor` (derived if not given).
        criterion: ``"cond"`` (minimise the condition number) or ``"logdet"`` (maximise
            log det(WᵀW/N)).
        friction, electrical: include W's friction columns and electrical blocks.
        start: q_d(0) [rad] (n,), ``"reference"`` (the robot's reference posture) or None
            (chosen by the optimisation); the motion starts and ends there at rest.
        samples: grid points per period for the criterion and the constraints.
        starts: random starts (seeded by ``seed``); the best feasible optimum is kept.
        time_budget: wall seconds after which no start is begun and a running one stops.
        max_iterations: SLSQP iterations per start.

    Returns:
        The :class:`Excitation`.

    Raises:
        ConfigError: a bad argument (one line), or limits no trajectory meets (the motors
            cannot hold the arm at rest at the start posture). Every start begins feasible
            and each keeps its best feasible point, so the answer meets the bounds.
    """
    duration, harmonics = float(duration), int(harmonics)
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"duration must be a finite number > 0 s, got {duration:g}")
    periods = _whole_periods(duration, periods, period)
    if harmonics < 2:
        raise ConfigError(
            f"harmonics must be >= 2 (the rest conditions at t = 0 use two), got {harmonics}"
        )
    if criterion not in CRITERIA:
        raise ConfigError(
            f"unknown criterion '{criterion}' (expected one of {', '.join(CRITERIA)})"
        )
    if actuators.joint_names != robot.joint_names:
        raise ConfigError("actuators: joints differ from the robot's actuated joints")
    regressor = regressor or derive_regressor(robot)
    limits = limits or excitation_limits(robot, actuators)
    widest = max(regressor.row_sizes) + 2
    if samples < 2 * widest:
        raise ConfigError(f"samples per period must be >= {2 * widest} for this arm, got {samples}")
    if starts < 1 or time_budget <= 0 or max_iterations < 1:
        raise ConfigError("starts, time_budget and max_iterations must be positive")
    q_start = _start_posture(start, robot, limits)
    problem = ExcitationProblem(
        regressor,
        actuators,
        limits,
        duration / periods,
        harmonics,
        samples,
        criterion,
        friction,
        electrical,
        start=q_start,
    )
    from threadpoolctl import threadpool_limits

    t0 = time.perf_counter()
    deadline = t0 + time_budget
    rng = np.random.default_rng(seed)
    runs: list[dict[str, Any]] = []
    best: tuple[float, NDArray] | None = None
    # small SVDs and products: BLAS threads only add contention (and jitter) here
    with threadpool_limits(limits=1):
        for k in range(starts):
            if k > 0 and time.perf_counter() > deadline:
                break
            y0 = problem.initial_point(rng, first=k == 0)
            run = problem.solve(y0, max_iterations, deadline)
            runs.append({key: value for key, value in run.items() if key != "y"})
            if best is None or run["objective"] < best[0]:
                best = (run["objective"], run["y"])
    wall = time.perf_counter() - t0
    assert best is not None  # every start is feasible (initial_point raises otherwise)
    traj = problem.trajectory(best[1])
    t_period = np.arange(samples) * (traj.period / samples)
    exact = identification_criterion(
        regressor, actuators, traj, t_period, friction=friction, electrical=electrical
    )
    dense = np.linspace(0.0, traj.period, 4 * samples + 1)
    return Excitation(
        trajectory=traj,
        duration=duration,
        periods=periods,
        limits=limits,
        criterion=exact,
        peaks=excitation_peaks(robot, actuators, traj, dense),
        criterion_name=criterion,
        samples=samples,
        optimisation={
            "starts": runs,
            "wall_time_s": wall,
            "time_budget_s": time_budget,
            "variables": problem.n_variables,
            "constraints": problem.n_constraints,
        },
    )


# --------------------------------------------------------------------------- the command


@dataclass(frozen=True)
class ExcitationReport:
    """What ``rledctl excite`` found: the excitation, the comparisons and the simulated check.

    ``excitation``: the :class:`Excitation`; ``scenario``: the input scenario with the
    excitation as its trajectory (duration, start on q_d(0) with the holding current);
    ``baselines``: name → :class:`Criterion` over the same times (``"sinusoid"``: the plain
    sinusoid of the same amplitude per joint, :func:`plain_sinusoid`; ``"scenario"``: the
    scenario's own trajectory); ``simulated``: :func:`simulate_excitation`'s peaks or None.
    """

    excitation: Excitation
    scenario: Any
    baselines: dict[str, Criterion]
    simulated: dict[str, Any] | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: everything above."""
        opt = self.excitation.criterion.condition_number
        return {
            **self.excitation.to_dict(),
            "baselines": {k: v.to_dict() for k, v in self.baselines.items()},
            "improvement": {
                k: _finite_or_none(v.condition_number / opt) for k, v in self.baselines.items()
            },
            "simulated": self.simulated,
        }

    def format(self) -> str:
        """The printed report: criterion against the baselines, peaks against limits."""
        ex, lim = self.excitation, self.excitation.limits
        traj, opt = ex.trajectory, ex.optimisation
        start = ", ".join(f"{x:.3f}" for x in traj.evaluate(0.0)[0])
        lines = [
            f"excitation: Fourier series, {traj.harmonics} harmonics, period {traj.period:.4g} s"
            f" × {ex.periods} = {ex.duration:.4g} s, at rest at t = 0 and at the end,"
            f" q_d(0) = [{start}] rad",
            f"optimised ({ex.criterion_name}) in {opt['wall_time_s']:.1f} s: {len(opt['starts'])}"
            f" start(s), {opt['variables']} variables, {opt['constraints']} constraints on"
            f" {ex.samples} samples (SLSQP saw those of at most"
            f" {max(s['active_samples'] for s in opt['starts'])})",
            "",
            f"criterion: the identification regressor W ({ex.criterion.columns} columns, blocks"
            " per joint: mechanics [Φa,i, q̇, sgn q̇], electrics [İ, I, q̇])",
        ]
        rows = [
            [
                name,
                format_value(c.condition_number, 4),
                c.weakest,
                format_value(c.stacked_condition_number, 4),
                format_value(c.log_det, 4),
            ]
            for name, c in [("excitation", ex.criterion), *self.baselines.items()]
        ]
        lines += _table(
            ["trajectory", "max cond(W_b)", "weakest block", "cond(W)", "log det(WᵀW/N)"], rows
        )
        for name, c in self.baselines.items():
            ratio = c.condition_number / ex.criterion.condition_number
            lines.append(f"  {name}: {format_value(ratio, 4)}× the excitation's max cond(W_b)")
        lines += ["", "peaks: estimate (nominal model) / simulated closed loop / limit"]
        sim = self.simulated or {}
        p, phys = ex.peaks, lim.physical
        rows = []
        for i, name in enumerate(lim.joint_names):
            q_sim = "—" if not sim else f"{sim['q_min'][i]:.2f}…{sim['q_max'][i]:.2f}"
            rows.append(
                [
                    name,
                    f"{p['q_min'][i]:.2f}…{p['q_max'][i]:.2f} / {q_sim} /"
                    f" {phys['q_lower'][i]:.2f}…{phys['q_upper'][i]:.2f}",
                    _trio(p["qd_dot"][i], sim.get("qd_dot"), i, phys["velocity"][i]),
                    _trio(p["qd_ddot"][i], None, i, phys["acceleration"][i]),
                    _trio(p["voltage"][i], sim.get("voltage"), i, phys["voltage"][i]),
                    _trio(p["current"][i], sim.get("current"), i, phys["current"][i]),
                ]
            )
        lines += _table(
            ["joint", "q [rad]", "|q̇| [rad/s]", "|q̈| [rad/s²]", "|u| [V]", "|I| [A]"], rows
        )
        if self.simulated is None:
            lines.append("  not simulated (--no-sim)")
        else:
            lines.append(
                f"  simulated: {sim['scenario']} on its plant ({sim['backend']} backend), status"
                f" {sim['status']}, max |q̃| = {max(sim['max_abs_q_tilde']):.3g} rad:"
                f" {sim['verdict']}"
            )
        lines += [f"  {note}" for note in sim.get("notes", [])]
        lines += [f"note: {a}" for a in lim.assumed]
        return "\n".join(lines)


def excite(
    scenario,
    duration: float,
    *,
    simulate: bool = True,
    backend: str = "compiled",
    position_margin: float = 0.05,
    fraction: float = 0.8,
    max_acceleration: ArrayLike | None = None,
    span: ArrayLike | None = None,
    progress: Any = None,
    **design: Any,
) -> ExcitationReport:
    """``rledctl excite`` on a :class:`~rledctl.sim.scenario.Scenario`.

    Designs the excitation for the scenario's robot and actuators
    (:func:`design_excitation`, ``design`` its keyword arguments; the limits from
    :func:`excitation_limits` with ``position_margin``, ``fraction``, ``max_acceleration``,
    ``span``), evaluates the criterion of a plain sinusoid of the same amplitude per joint and
    of the scenario's own trajectory over the same duration, and (``simulate``) runs the
    scenario with the excitation on its plant (:func:`simulate_excitation`). ``progress``:
    a callable given one line per stage, or None.
    """
    say = progress or (lambda _msg: None)
    setup = scenario.build()
    robot, actuators = setup.robot, setup.actuators
    # identification fits the rigid body and friction on its own columns: the base regressor
    regressor = setup.regressor.base or setup.regressor
    limits = excitation_limits(
        robot,
        actuators,
        position_margin=position_margin,
        fraction=fraction,
        max_acceleration=max_acceleration,
        span=span,
    )
    say(f"optimising the excitation of {robot.name} ({robot.n} joints)")
    excitation = design_excitation(
        robot, actuators, duration, limits=limits, regressor=regressor, **design
    )
    _refuse_unidentifiable(excitation, max_acceleration)
    traj = excitation.trajectory
    t = np.arange(excitation.samples * excitation.periods) * (
        excitation.duration / (excitation.samples * excitation.periods)
    )
    options = {
        "friction": design.get("friction", True),
        "electrical": design.get("electrical", True),
    }
    baselines = {
        "sinusoid": identification_criterion(
            regressor, actuators, plain_sinusoid(traj, t, limits), t, **options
        ),
        "scenario": identification_criterion(regressor, actuators, setup.trajectory, t, **options),
    }
    excited = excitation_scenario(scenario, excitation, robot, actuators)
    simulated = None
    if simulate:
        say(f"simulating {excitation.duration:g} s of the excitation ({backend} backend)")
        simulated = simulate_excitation(excited, excitation, backend)
    return ExcitationReport(excitation, excited, baselines, simulated)


def _refuse_unidentifiable(excitation: Excitation, max_acceleration) -> None:
    """One line when the best excitation within the limits identifies nothing (a
    ConfigError: max_b cond(W_b) above :data:`UNIDENTIFIABLE_CONDITION` or infinite) or
    identifies poorly (a warning: above :data:`POOR_CONDITION`), with how far it moves the
    least moved joint and the acceleration bound it was held to."""
    crit = excitation.criterion
    if crit.condition_number <= POOR_CONDITION:
        return
    peaks, names = excitation.peaks, excitation.limits.joint_names
    moves = np.asarray(peaks["q_max"], float) - np.asarray(peaks["q_min"], float)
    j = int(np.argmin(moves))
    acc = format_value(float(np.min(excitation.limits.acceleration)), 3)
    given = " (--max-acceleration)" if max_acceleration is not None else ""
    what = (
        f"max cond(W_b) = {format_value(crit.condition_number, 3)} ({crit.weakest}): with "
        f"|q̈| ≤ {acc} rad/s²{given} over {excitation.duration:g} s the trajectory moves joint "
        f"'{names[j]}' {format_value(float(moves[j]), 3)} rad"
    )
    advice = "raise the acceleration bound, the span or the duration"
    if not crit.condition_number <= UNIDENTIFIABLE_CONDITION:
        raise ConfigError(
            f"excite: no identifiable excitation within the limits: {what} (above "
            f"{UNIDENTIFIABLE_CONDITION:.0e}); {advice}"
        )
    warnings.warn(
        f"excite: a poor excitation: {what} (above {POOR_CONDITION:.0e}, ten times a plain "
        f"sinusoid's); {advice}",
        UserWarning,
        stacklevel=3,
    )


def excitation_scenario(
    scenario, excitation: Excitation, robot: RobotModel, actuators: ActuatorSet
):
    """``scenario`` with the excitation as its trajectory over its duration, started on
    q_d(0) at rest with the nominal holding current I(0) = K_N0⁻¹ G(q_d(0))."""
    traj = excitation.trajectory
    q_start = traj.evaluate(0.0)[0]
    zero = np.zeros(robot.n)
    tau0, _ = _inverse_dynamics(robot, actuators, q_start[None], zero[None], zero[None], zero[None])
    I0 = tau0[0] / np.asarray(actuators.KN0, float)
    return scenario.with_updates(
        trajectory=excitation.trajectory_section(),
        simulation={"duration": excitation.duration},
        initial={"q": None, "q_offset": 0.0, "q_dot": "desired", "I": I0.tolist()},
    )


@partial_runs(False)  # an interrupt ends the check (not a run that did not complete)
def simulate_excitation(scenario, excitation: Excitation, backend: str = "compiled") -> dict:
    """Run ``scenario`` (the excitation as its trajectory) and compare its peaks with the limits.

    Returns a JSON-able mapping: ``voltage`` and ``current`` max |u| [V], |I| [A] per joint
    over the logged samples, ``qd_dot`` max |q̇| [rad/s] (the logged q differentiated),
    ``q_min``/``q_max`` [rad], ``max_abs_q_tilde`` [rad], ``status``, ``backend``,
    ``scenario``, ``violations`` (one line per limit exceeded), ``voltage_saturated_share``
    (per joint, the share of logged samples with |u| at the voltage limit: the law clips
    there with ``gains: auto``), ``notes`` (one line per saturating joint) and ``verdict``.
    """
    from rledctl.sim.run import simulate

    result = simulate(scenario, backend=backend, progress=False)
    lim = excitation.limits.physical
    names = excitation.limits.joint_names
    q = result.q
    qd_dot = (
        np.abs(np.gradient(q, result.t, axis=0)).max(axis=0)
        if q.shape[0] > 2
        else np.zeros(q.shape[1])
    )
    peaks = {
        "voltage": result.peak_abs("u"),  # every controller sample, not the logged ones
        "current": result.peak_abs("I"),
        "qd_dot": qd_dot,
        "q_min": q.min(axis=0),
        "q_max": q.max(axis=0),
    }
    violations = []
    for key, unit in (("voltage", "V"), ("current", "A"), ("qd_dot", "rad/s")):
        limit = lim["velocity" if key == "qd_dot" else key]
        for i in np.flatnonzero(np.isfinite(limit) & (peaks[key] > limit)):
            violations.append(
                f"joint '{names[i]}': simulated peak {key} {peaks[key][i]:.3g} {unit} > limit"
                f" {limit[i]:.3g} {unit}"
            )
    for i in range(len(names)):
        if peaks["q_min"][i] < lim["q_lower"][i] or peaks["q_max"][i] > lim["q_upper"][i]:
            violations.append(
                f"joint '{names[i]}': simulated q leaves [{lim['q_lower'][i]:.4g},"
                f" {lim['q_upper'][i]:.4g}] rad"
            )
    status = result.info.get("status", "ok")
    if status != "ok":
        violations.append(f"the simulated run {status}")
    u_limit = lim["voltage"]
    saturated = np.mean(np.abs(result.u) >= u_limit * (1 - 1e-9), axis=0) if q.size else 0 * u_limit
    notes = [
        f"joint '{names[i]}': |u| at its voltage_limit in {100 * saturated[i]:.2g} % of the logged"
        " samples (the controller saturates; a lower --fraction leaves it more room)"
        for i in np.flatnonzero(np.isfinite(u_limit) & (saturated > 0))
    ]
    verdict = "; ".join(violations) if violations else "every simulated peak within the limits"
    if notes:
        verdict += f" ({len(notes)} joint(s) reach the voltage limit: see notes)"
    return {
        "scenario": scenario.name,
        "backend": backend,
        "status": status,
        **{k: v.tolist() for k, v in peaks.items()},
        "max_abs_q_tilde": np.abs(result.q_tilde).max(axis=0).tolist(),
        "voltage_saturated_share": saturated.tolist(),
        "violations": violations,
        "notes": notes,
        "verdict": verdict,
        "log_every": result.info.get("log_every"),
    }


def write_excitation(
    report: ExcitationReport, out_dir: str | Path, csv_period: float | None = None
) -> dict[str, Path]:
    """Write ``excitation.yaml``, ``excitation.csv``, ``report.json`` and ``report.txt``.

    excitation.yaml: the scenario with the excitation as its ``trajectory:`` (``type:
    fourier``; that section alone pastes into any scenario of the same arm).
    excitation.csv: q_d, q̇_d, q̈_d sampled every ``csv_period`` [s] (default the
    scenario's Ts) over the duration, end included; header ``t,q_<joint>...,qd_<joint>...,
    qdd_<joint>...`` (s, rad, rad/s, rad/s²; all positions, then all velocities, then all
    accelerations, joints in the robot's order). Each file is written to a temporary sibling
    and renamed into place. Returns name → path.
    """
    import json

    from rledctl.formats import jsonable
    from rledctl.sim.scenario_file import scenario_document, scenario_yaml

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    ex = report.excitation
    Ts = float(csv_period or report.scenario.spec.simulation.Ts)
    count = int(round(ex.duration / Ts))
    if count > 2_000_000:
        raise ConfigError(
            f"excitation.csv would have {count + 1} rows at {Ts:g} s: give a longer --csv-period"
        )
    t = np.arange(count + 1) * Ts
    q, v, a, _ = ex.trajectory.evaluate(t)
    names = ex.limits.joint_names
    header = ",".join(["t"] + [f"{p}_{j}" for p in ("q", "qd", "qdd") for j in names])
    paths = {
        "excitation.yaml": out / "excitation.yaml",
        "excitation.csv": out / "excitation.csv",
        "report.json": out / "report.json",
        "report.txt": out / "report.txt",
    }
    doc = scenario_document(report.scenario, out)
    header_text = (
        f"rledctl excite: an optimised excitation ({ex.criterion_name}, cond(W) ="
        f" {ex.criterion.condition_number:.4g}) of {ex.duration:g} s for {report.scenario.name}.\n"
        "Its trajectory: section (type: fourier) pastes into any scenario of this arm."
    )
    _atomic_write(paths["excitation.yaml"], scenario_yaml(doc, header_text))
    table = np.column_stack([t, q, v, a])
    _atomic_write_csv(paths["excitation.csv"], header, table)
    _atomic_write(
        paths["report.json"],
        json.dumps(jsonable(report.to_dict()), indent=2, ensure_ascii=False, allow_nan=False)
        + "\n",
    )
    _atomic_write(paths["report.txt"], report.format() + "\n")
    return paths


# --------------------------------------------------------------------------- internals


class ExcitationProblem:
    """The optimisation :func:`design_excitation` solves, over one period's grid of N samples.

    Variables y (n·r,): per joint the free coefficients of the Fourier series after the
    rest conditions (:meth:`trajectory` maps y to the :class:`FourierSeries`). The
    objective (:meth:`objective`, :meth:`gradient`) is the smooth max_b log cond(W_b) (or
    −log det(WᵀW/N)/P) of the module docstring; :meth:`exact_objective` the criterion
    itself. The constraints g(y) ≥ 0 (:meth:`constraints`, :meth:`jacobian`) are every bound
    at the active samples, normalised by the bound; :meth:`max_violation` checks all N.
    Built once per design; evaluations of the last y are cached.
    """

    def __init__(
        self,
        regressor: AugmentedRegressor,
        actuators: ActuatorSet,
        limits: ExcitationLimits,
        period: float,
        harmonics: int,
        samples: int,
        criterion: str,
        friction: bool,
        electrical: bool,
        start: NDArray | None = None,
    ):
        self.reg, self.limits = regressor, limits
        self.n, self.H, self.N = regressor.n, harmonics, samples
        self.period, self.criterion = period, criterion
        self.friction, self.electrical = friction, electrical
        self.alpha_ak = regressor.alpha_ak(regressor.robot, actuators.nominal())
        self.L, self.R = np.asarray(actuators.L0, float), np.asarray(actuators.R0, float)
        self.Ke, self.KN = np.asarray(actuators.Ke0, float), np.asarray(actuators.KN0, float)
        self.J = np.asarray(actuators.J0, float)
        self.vjp = _vjp_evaluator(regressor)
        self.kept = _identifiable_columns(regressor)
        omega = 2 * np.pi / period * np.arange(1, harmonics + 1)
        t = np.arange(samples) * (period / samples)
        arg = np.outer(t, omega)
        s, c, one, zero = np.sin(arg), np.cos(arg), np.ones((samples, 1)), np.zeros((samples, 1))
        # per joint coefficients [q0, a_1..a_H, b_1..b_H]; rest at t = 0 eliminates a_1, b_1
        Sq = np.hstack([one, s / omega, -c / omega])
        Sv = np.hstack([zero, c, s])
        Sa = np.hstack([zero, -s * omega, c * omega])
        # free start: y_i = [q0, a_2..a_H, b_2..b_H]; fixed start: [a_2..a_H, b_2..b_H]
        self.start = None if start is None else np.asarray(start, float)
        self.Z = _rest_basis(harmonics, omega[0], fixed_start=self.start is not None)
        self.c_p = np.zeros((self.n, 2 * harmonics + 1))  # coefficients = c_p + Z·y_i
        if self.start is not None:
            self.c_p[:, 0] = self.start
        self.Bq, self.Bv, self.Ba = Sq @ self.Z, Sv @ self.Z, Sa @ self.Z
        self.r = self.Z.shape[1]
        self.first_harmonic = 0 if self.start is not None else 1  # y's first harmonic column
        self.D = _spectral_derivative(samples, period)
        self.grid_factor = math.cos(math.pi * harmonics / samples)
        # constraints on a coarse grid first, samples added where the full grid is violated
        self.coarse = np.arange(0, samples, max(1, samples // _CONSTRAINT_SAMPLES))
        self.active = self.coarse
        self._cache: dict[str, Any] = {}

    @property
    def n_variables(self) -> int:
        return self.n * self.r

    @property
    def n_constraints(self) -> int:
        """Constraints per sample × samples on the full grid."""
        lim = self.limits
        bounds = (lim.velocity, lim.acceleration, lim.voltage, lim.current, lim.effort)
        per_sample = 2 * self.n + sum(2 * int(np.sum(np.isfinite(b))) for b in bounds)
        return per_sample * self.N

    def trajectory(self, y: NDArray) -> FourierSeries:
        C = self.c_p + y.reshape(self.n, self.r) @ self.Z.T  # (n, 2H+1)
        H = self.H
        return FourierSeries(1.0 / self.period, C[:, 0], C[:, 1 : H + 1], C[:, H + 1 :])

    # ----- starts

    def initial_point(self, rng: np.random.Generator, first: bool) -> NDArray:
        """A random feasible start: rest at q0 — the fixed start, else the reference
        posture (first start; at least 5 % of the range inside its bounds) or a point of the
        range's middle half — plus random harmonics
        ∝ 1/l scaled to half the room the position, velocity and acceleration bounds leave,
        halved until the estimated voltage, current and effort fit (about the reference
        posture if q0 cannot)."""
        lim = self.limits
        lo, hi = lim.q_lower, lim.q_upper
        # the reference posture, moved inside the range where it is outside or on a bound (the
        # xArm7's joint 4 at 0 rad, its range from +0.014 after the margin): a start on the
        # bound leaves no room, and its round-off fails the bound (refused as infeasible)
        inner = 0.05 * (hi - lo)
        centre = np.clip(self.reg.robot.q_reference, lo + inner, hi - inner)
        if self.start is not None:
            candidates = [self.start]
        elif first:
            candidates = [centre]
        else:
            q0 = centre + rng.uniform(-0.25, 0.25, self.n) * (hi - lo)
            candidates = [np.clip(q0, lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo)), centre]
        l = np.arange(2, self.H + 1)
        dev = np.zeros((self.n, self.r))  # the harmonics only
        dev[:, self.first_harmonic :] = rng.normal(
            size=(self.n, 2 * (self.H - 1))
        ) / np.concatenate([l, l])
        q_dev, v_dev, a_dev = (np.abs(B @ dev.T).max(axis=0) for B in (self.Bq, self.Bv, self.Ba))
        for candidate in candidates:
            room = np.minimum(candidate - lo, hi - candidate)
            ratios = np.concatenate([room / q_dev, lim.velocity / v_dev, lim.acceleration / a_dev])
            scale = 0.5 * float(np.min(ratios))
            base = np.zeros((self.n, self.r))
            if self.start is None:
                base[:, 0] = candidate
            for _ in range(30):
                y = (base + scale * dev).ravel()
                if self.max_violation(y) <= 0.0:
                    return y
                scale *= 0.5
        where = "the start posture" if self.start is not None else "the reference posture"
        raise ConfigError(
            f"infeasible limits: at rest at {where} {self.violated(base.ravel())}; the motors"
            " cannot hold the arm within the bounds (check voltage_limit, current_limit,"
            " --fraction)"
        )

    def solve(self, y0: NDArray, max_iterations: int, deadline: float) -> dict[str, Any]:
        """SLSQP from ``y0`` on the active samples; where the full grid is violated, those
        samples join the active set and SLSQP resumes (at most ``_EXCHANGE_ROUNDS`` runs,
        ``max_iterations`` in all). Each run's result, :meth:`repair`-ed onto the full
        grid's bounds, competes with the (feasible) start: the best is returned."""
        iterations = [0]
        stopped = [False]

        def stop(_):
            iterations[0] += 1
            if time.perf_counter() > deadline:
                stopped[0] = True
                raise StopIteration

        self.active = self.coarse
        y, message = y0, ""
        best = (self.exact_objective(y0), y0)  # the start is feasible
        for _ in range(_EXCHANGE_ROUNDS):
            remaining = max_iterations - iterations[0]
            if remaining < 1:
                break
            res = minimize(
                self.objective,
                y,
                jac=self.gradient,
                method="SLSQP",
                constraints=[{"type": "ineq", "fun": self.constraints, "jac": self.jacobian}],
                options={"maxiter": remaining, "ftol": 1e-7},
                callback=stop,
            )
            y, message = np.asarray(res.x, float), str(res.message)
            margins = self.sample_margins(y)
            candidate = self.repair(y)
            if candidate is not None and self.exact_objective(candidate) < best[0]:
                best = (self.exact_objective(candidate), candidate)
            missing = np.setdiff1d(np.flatnonzero(margins < -_FEASIBLE), self.active)
            if stopped[0] or missing.size == 0:
                break
            self.active = np.union1d(self.active, missing)
        return {
            "y": best[1],
            "objective": float(best[0]),
            "start_objective": float(self.exact_objective(y0)),
            "iterations": iterations[0],
            "status": ("stopped by the time budget" if stopped[0] else message),
            "active_samples": int(self.active.size),
            "improved": bool(best[1] is not y0),
        }

    def repair(self, y: NDArray) -> NDArray | None:
        """``y`` if it meets every bound on the full grid, else its harmonics scaled down
        (about q0 clipped into the range, or about the fixed start) by the largest factor
        that does (bisection); None if even rest there does not."""
        if self.max_violation(y) <= _FEASIBLE:
            return y
        Y = y.reshape(self.n, self.r)
        base = np.zeros_like(Y)
        if self.start is None:
            base[:, 0] = np.clip(Y[:, 0], self.limits.q_lower, self.limits.q_upper)
        dev = Y - base
        dev[:, : self.first_harmonic] = 0.0
        if self.max_violation(base.ravel()) > _FEASIBLE:
            return None
        lo, hi = 0.0, 1.0
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            if self.max_violation((base + mid * dev).ravel()) <= _FEASIBLE:
                lo = mid
            else:
                hi = mid
        return (base + lo * dev).ravel()

    # ----- evaluation

    def _state(self, y: NDArray) -> dict[str, Any]:
        key = y.tobytes()
        if self._cache.get("key") == key:
            return self._cache
        Y = y.reshape(self.n, self.r)
        q, v, a = self.Bq @ Y.T + self.c_p[:, 0], self.Bv @ Y.T, self.Ba @ Y.T
        blocks = self.reg.phi_a_blocks(q, v, a)
        I = self.reg.times_alpha(blocks, self.alpha_ak)
        I_dot = self.D @ I
        self._cache = {"key": key, "q": q, "v": v, "a": a, "blocks": blocks, "I": I, "I_dot": I_dot}
        return self._cache

    def _parts(self, st) -> list[tuple[str, NDArray]]:
        I = st["I"] if self.electrical else None
        I_dot = st["I_dot"] if self.electrical else None
        return _regressor_blocks(
            self.reg, st["blocks"], st["v"], I, I_dot, self.friction, self.kept
        )

    def _svds(self, st):
        if "svd" not in st:
            st["svd"] = [np.linalg.svd(W, full_matrices=False) for _, W in self._parts(st)]
        return st["svd"]

    def objective(self, y: NDArray) -> float:
        sigmas = [s for _, s, _ in self._svds(self._state(y))]
        return float(_soft_objective(sigmas, self.criterion)[0])

    def exact_objective(self, y: NDArray) -> float:
        """max_b cond(W_b) (or −log det(WᵀW/N)) on the grid, İ spectral."""
        sigmas = [s for _, s, _ in self._svds(self._state(y))]
        if self.criterion == "cond":
            return max(float(s.max() / max(s.min(), 1e-300)) for s in sigmas)
        s_all = np.maximum(np.concatenate(sigmas), 1e-300)
        return float(-np.sum(np.log(s_all**2 / self.N)))

    def gradient(self, y: NDArray) -> NDArray:
        st = self._state(y)
        svds = self._svds(st)
        _, d_sigma = _soft_objective([s for _, s, _ in svds], self.criterion)
        n, N = self.n, self.N
        G_blocks = np.zeros_like(st["blocks"])
        G_v, G_I, G_Idot = np.zeros((N, n)), np.zeros((N, n)), np.zeros((N, n))
        for i, ((U, _, Vt), d) in enumerate(zip(svds, d_sigma, strict=True)):
            G = (U * d) @ Vt  # ∂f/∂W_b = U diag(∂f/∂σ) Vᵀ
            joint = i % n
            if i < n:  # mechanics block [Φa,i, (q̇_i, sgn q̇_i)]
                sl = self.reg.row_slices[joint]
                kept = self.kept[joint]
                m = kept.size
                G_blocks[:, sl.start + kept] = G[:, :m]
                if self.friction:
                    G_v[:, joint] += G[:, m]  # sgn has zero derivative almost everywhere
            else:  # electrics block [İ_i, I_i, q̇_i]
                G_Idot[:, joint] += G[:, 0]
                G_I[:, joint] += G[:, 1]
                G_v[:, joint] += G[:, 2]
        G_I = G_I + self.D.T @ G_Idot
        weights = G_blocks + self.alpha_ak * np.repeat(G_I, self.reg.row_sizes, axis=1)
        g = self.vjp(st["q"], st["v"], st["a"], weights)  # (N, 3n)
        g_q, g_v, g_a = g[:, :n], g[:, n : 2 * n] + G_v, g[:, 2 * n :]
        return (g_q.T @ self.Bq + g_v.T @ self.Bv + g_a.T @ self.Ba).ravel()

    def _current_jacobian(self, st) -> NDArray:
        """dI_i(t_k)/dy: (N, n, n·r) from n reverse passes of Φa α_ak, one per joint."""
        if "dI" in st:
            return st["dI"]
        n, N, r = self.n, self.N, self.r
        reps = np.zeros((n, self.reg.m_total))
        for i, sl in enumerate(self.reg.row_slices):
            reps[i, sl] = self.alpha_ak[sl]
        w = np.repeat(reps[:, None, :], N, axis=1).reshape(n * N, -1)
        tile = lambda x: np.tile(x, (n, 1))  # noqa: E731
        g = self.vjp(tile(st["q"]), tile(st["v"]), tile(st["a"]), w).reshape(n, N, 3 * n)
        gq, gv, ga = g[..., :n], g[..., n : 2 * n], g[..., 2 * n :]  # (n_i, N, n_j)
        dI = (
            gq[..., None] * self.Bq[None, :, None, :]
            + gv[..., None] * self.Bv[None, :, None, :]
            + ga[..., None] * self.Ba[None, :, None, :]
        )  # (n_i, N, n_j, r)
        st["dI"] = dI.transpose(1, 0, 2, 3).reshape(N, n, n * r)
        return st["dI"]

    def _quantities(self, st, samples: NDArray, jac: bool):
        """[(name, unit, x (S, n), dx/dy (S, n, n·r) or None, centre (n,), half (n,))]:
        q, q̇, q̈ (linear in y) and the estimated u, I and link torque, at ``samples``;
        each bounded by |x − centre| ≤ half (inf where unbounded)."""
        n, r, lim = self.n, self.r, self.limits
        S = samples.size
        eye = np.eye(n)

        def linear(B):
            return np.einsum("ij,kr->kijr", eye, B[samples]).reshape(S, n, n * r) if jac else None

        zero = np.zeros(n)
        mid, half = (lim.q_upper + lim.q_lower) / 2, (lim.q_upper - lim.q_lower) / 2
        # q − mid, q̇, q̈ are trigonometric polynomials of degree H: bounded by b·cos(πH/N) at
        # N equispaced samples, they are bounded by b everywhere (Ehlich & Zeller 1964)
        c = self.grid_factor
        out = [
            ("q", "rad from the range's centre", st["q"][samples], linear(self.Bq), mid, c * half),
            ("q̇", "rad/s", st["v"][samples], linear(self.Bv), zero, c * lim.velocity),
            ("q̈", "rad/s²", st["a"][samples], linear(self.Ba), zero, c * lim.acceleration),
        ]
        if not any(np.any(np.isfinite(b)) for b in (lim.voltage, lim.current, lim.effort)):
            return out
        I = st["I"][samples]
        dI = self._current_jacobian(st) if jac else None
        if np.any(np.isfinite(lim.voltage)):
            u = self.L * st["I_dot"][samples] + self.R * I + self.Ke * st["v"][samples]
            du = None
            if jac:
                dI_dot = np.einsum("kl,lim->kim", self.D[samples], dI)
                du = (
                    self.L[:, None] * dI_dot
                    + self.R[:, None] * dI[samples]
                    + self.Ke[:, None] * linear(self.Bv)
                )
            out.append(("|u|", "V", u, du, zero, lim.voltage))
        if np.any(np.isfinite(lim.current)):
            out.append(("|I|", "A", I, dI[samples] if jac else None, zero, lim.current))
        if np.any(np.isfinite(lim.effort)):
            tau = self.KN * I - self.J * st["a"][samples]
            dtau = None
            if jac:
                dtau = self.KN[:, None] * dI[samples] - self.J[:, None] * linear(self.Ba)
            out.append(("|τ|", "N·m", tau, dtau, zero, lim.effort))
        return out

    def _margins(self, y: NDArray, samples: NDArray, jac: bool):
        """g (S, C) ≥ 0 per sample, 1 ∓ (x − centre)/half over the bounded joints, and its
        Jacobian (S, C, n·r) if ``jac``."""
        values, jacobians = [], []
        for _, _, x, dx, centre, half in self._quantities(self._state(y), samples, jac):
            keep = np.isfinite(half)
            z = (x[:, keep] - centre[keep]) / half[keep]
            values += [1.0 - z, 1.0 + z]
            if jac:
                dz = dx[:, keep, :] / half[keep][None, :, None]
                jacobians += [-dz, dz]
        g = np.concatenate(values, axis=1)
        return (g, np.concatenate(jacobians, axis=1)) if jac else (g, None)

    def constraints(self, y: NDArray) -> NDArray:
        """Every bound at the active samples as g(y) ≥ 0, normalised by the bound."""
        return self._margins(y, self.active, jac=False)[0].ravel()

    def jacobian(self, y: NDArray) -> NDArray:
        _, d = self._margins(y, self.active, jac=True)
        return d.reshape(-1, self.n * self.r)

    def sample_margins(self, y: NDArray) -> NDArray:
        """The smallest normalised margin at every sample of the full grid (N,)."""
        return self._margins(y, np.arange(self.N), jac=False)[0].min(axis=1)

    def max_violation(self, y: NDArray) -> float:
        """The largest normalised violation on the full grid (≤ 0: feasible)."""
        return float(-np.min(self.sample_margins(y)))

    def violated(self, y: NDArray) -> str:
        """The bound nearest to (or furthest beyond) its limit, in words."""
        names = self.limits.joint_names
        worst, text = -np.inf, "every bound met"
        quantities = self._quantities(self._state(y), np.arange(self.N), jac=False)
        for what, unit, x, _, centre, half in quantities:
            ratio = np.abs(x - centre) / half
            k, i = np.unravel_index(np.argmax(ratio), ratio.shape)
            if ratio[k, i] > worst:
                worst = ratio[k, i]
                text = (
                    f"joint '{names[i]}' needs {what} = {abs(x[k, i] - centre[i]):.3g} {unit}"
                    f" (bound {half[i]:.3g})"
                )
        return text


def _whole_periods(duration: float, periods: int | None, period: float | None) -> int:
    """The number of whole periods in ``duration``; ConfigError naming the mismatch."""
    if periods is not None and period is not None:
        raise ConfigError("give the number of periods or the period, not both")
    if period is None:
        k = 1 if periods is None else int(periods)
        if k < 1:
            raise ConfigError(f"periods must be >= 1, got {periods}")
        return k
    period = float(period)
    if not (math.isfinite(period) and period > 0):
        raise ConfigError(f"period must be a finite number > 0 s, got {period:g}")
    if duration < period * (1 - 1e-9):
        raise ConfigError(
            f"duration {duration:g} s is too short for one period of {period:g} s"
            " (give a duration of at least one period)"
        )
    k = round(duration / period)
    if abs(k * period - duration) > 1e-9 * duration:
        raise ConfigError(
            f"duration {duration:g} s is not a whole number of periods of {period:g} s"
            f" (e.g. {k * period:g} s or {(k + 1) * period:g} s)"
        )
    return k


def _start_posture(start, robot: RobotModel, limits: ExcitationLimits) -> NDArray | None:
    """The fixed q_d(0) (n,) [rad] or None; ConfigError if outside the applied range."""
    if start is None:
        return None
    if isinstance(start, str):
        if start != "reference":
            raise ConfigError(f"start: expected 'reference' or {robot.n} angles, got {start!r}")
        q = np.asarray(robot.q_reference, float)
    else:
        q = np.asarray(start, float).ravel()
        if q.size != robot.n or not np.all(np.isfinite(q)):
            raise ConfigError(f"start: expected {robot.n} finite angles [rad], got {q.tolist()}")
    for i in np.flatnonzero((q < limits.q_lower) | (q > limits.q_upper)):
        raise ConfigError(
            f"start: joint '{robot.joint_names[i]}' at {q[i]:.4g} rad is outside the range"
            f" [{limits.q_lower[i]:.4g}, {limits.q_upper[i]:.4g}] rad left by the margin"
        )
    return q


def _rest_basis(H: int, omega_f: float, fixed_start: bool) -> NDArray:
    """Z: coefficients [q0, a_1..a_H, b_1..b_H] = c_p + Z·y with a_1 = −Σ_{l≥2} a_l
    (q̇(0) = 0) and b_1 = −Σ_{l≥2} l b_l (q̈(0) = 0).

    Free start: y = [q0, a_2..a_H, b_2..b_H], Z (2H+1, 2H−1), c_p = 0. Fixed start q_s:
    y = [a_2..a_H, b_2..b_H], Z (2H+1, 2H−2) with q0 = q_s + Σ_{l≥2} b_l (1/(ω_f l) − l/ω_f)
    (so q(0) = q0 − Σ_l b_l/(ω_f l) = q_s), c_p's q0 entry = q_s.
    """
    offset = 0 if fixed_start else 1
    Z = np.zeros((2 * H + 1, 2 * H - 2 + offset))
    if not fixed_start:
        Z[0, 0] = 1.0
    for l in range(2, H + 1):
        ja, jb = offset + l - 2, offset + H - 1 + l - 2  # free-variable columns of a_l and b_l
        Z[l, ja] = 1.0
        Z[1, ja] = -1.0
        Z[H + l, jb] = 1.0
        Z[H + 1, jb] = -float(l)
        if fixed_start:
            Z[0, jb] = 1.0 / (omega_f * l) - l / omega_f
    return Z


def _spectral_derivative(N: int, period: float) -> NDArray:
    """D (N, N): the derivative of the trigonometric interpolant on t_k = k·T/N (Nyquist
    term dropped), so D·x is ẋ at the samples for a periodic x."""
    k = np.fft.fftfreq(N, d=1.0 / N)
    if N % 2 == 0:
        k[N // 2] = 0.0
    omega = 2 * np.pi / period * k
    return np.real(np.fft.ifft(1j * omega[:, None] * np.fft.fft(np.eye(N), axis=0), axis=0))


def _identifiable_columns(reg) -> tuple[NDArray, ...]:
    """Per row, the columns of Φa,i's block the criterion keeps: all but the structurally
    zero ones (:func:`~rledctl.studies.identify.structurally_zero_columns`, the absolute rank
    test on random states), which ``identify`` never estimates and no trajectory excites."""
    from rledctl.studies.identify import structurally_zero_columns

    zero = structurally_zero_columns(reg)
    return tuple(
        np.setdiff1d(np.arange(sl.stop - sl.start), z)
        for sl, z in zip(reg.row_slices, zero, strict=True)
    )


def _regressor_blocks(reg, blocks, v, I, I_dot, friction, kept) -> list[tuple[str, NDArray]]:
    """W's blocks: n mechanics [Φa,i (its ``kept`` columns), q̇_i, sgn q̇_i], then n
    electrics [İ_i, I_i, q̇_i]."""
    names = reg.robot.joint_names
    parts = []
    for i, sl in enumerate(reg.row_slices):
        cols = [blocks[:, sl][:, kept[i]]]
        if friction:
            cols += [v[:, i : i + 1], coulomb_column(v[:, i : i + 1])]
        parts.append((f"mechanics {names[i]}", np.hstack(cols)))
    if I is not None:
        for i in range(reg.n):
            W = np.column_stack([I_dot[:, i], I[:, i], v[:, i]])
            parts.append((f"electrics {names[i]}", W))
    return parts


def _soft_objective(sigmas: list[NDArray], criterion: str) -> tuple[float, list[NDArray]]:
    """The smooth objective of the blocks' singular values and its derivative per block.

    ``"cond"``: c_b = (1/p)·log(Σσᵖ·Σσ⁻ᵖ) per block (≈ log cond(W_b)), then
    (1/p)·log Σ_b exp(p·c_b) (≈ max_b c_b); ``"logdet"``: −(2/P)·Σ log σ over all P
    singular values (−log det(WᵀW)/P).
    """
    floored = [np.maximum(s, 1e-300) for s in sigmas]
    if criterion == "logdet":
        P = sum(s.size for s in floored)
        value = -2.0 * sum(float(np.sum(np.log(s))) for s in floored) / P
        return value, [-2.0 / (P * s) for s in floored]
    p = _SOFTNESS
    c, dc = [], []
    for s in floored:
        hi = p * np.log(s)
        w_hi, w_lo = np.exp(hi - hi.max()), np.exp(hi.min() - hi)
        c.append((hi.max() + np.log(w_hi.sum()) - hi.min() + np.log(w_lo.sum())) / p)
        dc.append((w_hi / w_hi.sum() - w_lo / w_lo.sum()) / s)
    c_arr = p * np.array(c)
    weights = np.exp(c_arr - c_arr.max())
    value = (c_arr.max() + np.log(weights.sum())) / p
    weights /= weights.sum()
    return float(value), [w * d for w, d in zip(weights, dc, strict=True)]


def _criterion_from_sigmas(names: list[str], sigmas: list[NDArray], N: int) -> Criterion:
    conds = [float(s.max() / s.min()) if s.min() > 0 else math.inf for s in sigmas]
    k = int(np.argmax(conds))
    s_all = np.concatenate(sigmas)
    s_min = float(s_all.min())
    stacked = float(s_all.max() / s_min) if s_min > 0 else math.inf
    log_det = float(np.sum(np.log(s_all**2 / N))) if s_min > 0 else -math.inf
    return Criterion(
        conds[k], names[k], dict(zip(names, conds, strict=True)), stacked, log_det, N, s_all.size
    )


def _inverse_dynamics(robot, actuators, q, v, a, j) -> tuple[NDArray, NDArray]:
    """τ (N, n) and τ̇ (N, n) of the nominal model with armature J0 [N·m, N·m/s]."""
    model = robot.model.copy()
    model.armature = np.asarray(actuators.J0, float)
    data = model.createData()
    q_pin = robot.to_pin_q(np.asarray(q, float))
    tau, tau_dot = np.empty_like(v), np.empty_like(v)
    for k in range(v.shape[0]):
        pin.computeRNEADerivatives(model, data, q_pin[k], v[k], a[k])
        M = np.triu(data.M) + np.triu(data.M, 1).T
        tau[k] = pin.rnea(model, data, q_pin[k], v[k], a[k])
        tau_dot[k] = data.dtau_dq @ v[k] + data.dtau_dv @ a[k] + M @ j[k]
    return tau, tau_dot


_VJP: WeakMemo = weak_memo_table("studies.excite.vjp")


def _vjp_evaluator(reg: AugmentedRegressor):
    """(q, v, a, w) (N, ·) each → ∇_{q,v,a} wᵀ Φa-blocks (N, 3n): a reverse pass through
    Φa, compiled with a C loop over samples (cached per regressor; CasADi's VM without a
    compiler)."""
    hit = _VJP.get(reg)
    if hit is not None:
        return hit
    n, m = reg.n, reg.m_total
    q, v, a = (ca.SX.sym(s, n) for s in ("q", "v", "a"))
    w = ca.SX.sym("w", m)
    blocks = reg.functions["phi_a_blocks"](q, v, a)
    grad = ca.gradient(ca.dot(w, blocks), ca.vertcat(q, v, a))
    fn = ca.Function("rledctl_excite_vjp", [q, v, a, w], [ca.densify(grad)])
    batch = compile_batched(fn) if reg.compiled else None

    def evaluate(q_, v_, a_, w_):
        if isinstance(batch, BatchFunction):
            return batch(q_, v_, a_, w_)[0][:, :, 0]
        out = fn.map(q_.shape[0], "serial")(q_.T, v_.T, a_.T, w_.T)
        return np.array(out).T

    _VJP.put(reg, evaluate)
    return evaluate


def _per_joint(value: ArrayLike, n: int, key: str) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float)
    arr = np.full(n, float(arr)) if arr.ndim == 0 else arr.ravel()
    if arr.size != n or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigError(
            f"{key}: expected one or {n} finite values > 0, got {np.ravel(value).tolist()}"
        )
    return arr


def _finite_or_none(x):
    arr = np.asarray(x, float)
    if arr.ndim == 0:
        return float(arr) if np.isfinite(arr) else None
    return [float(v) if np.isfinite(v) else None for v in arr]


def _trio(estimate: float, simulated, i: int, limit: float) -> str:
    sim = "—" if simulated is None else f"{simulated[i]:.3g}"
    lim = "—" if not np.isfinite(limit) else f"{limit:.3g}"
    return f"{estimate:.3g} / {sim} / {lim}"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    """Plain columns, two spaces apart, indented by two."""
    widths = [max(len(r[k]) for r in [header, *rows]) for k in range(len(header))]
    return [
        "  " + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
        for r in [header, *rows]
    ]


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def _atomic_write_csv(path: Path, header: str, table: NDArray) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    np.savetxt(tmp, table, delimiter=",", header=header, comments="", fmt="%.10g")
    os.replace(tmp, path)
