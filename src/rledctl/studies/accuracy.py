"""How accurately the loop integrates the plant: the error of its integrator against a
fine-step reference under the same voltages, and the tolerance it is held to.

The loop's plant step (:class:`rledctl.sim.integrator.ExponentialRK4`, ``substeps`` steps
per sample, the same scheme on both backends) is replayed with the voltages u_k a run applied
(logged at every sample), and compared with classical RK4 at ``reference_substeps`` steps per
sample from the same initial state. Replaying the voltages (rather than closing the loop
twice) measures the integrator alone: the sgn(Ĩ) relay would amplify any difference — a
one-ulp change of q(0) — into the closed loop's own sensitivity.

:data:`Q_TOLERANCE` and :data:`I_TOLERANCE` (stated in :mod:`rledctl.sim.integrator`, whose
choice of joint groups aims at them) are what the default step is held to on every zoo
scenario (``tests/test_integrator.py``, ``rledctl bench``); ``rledctl check`` measures the
start-up of any scenario against them (:func:`accuracy_probe`) and names the substeps that
would meet them when the default does not (a larger Ts, stiffer motors).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from rledctl.interrupt import partial_runs
from rledctl.ops import NUMPY
from rledctl.sim.integrator import I_TOLERANCE, Q_TOLERANCE, ExponentialRK4, rk4
from rledctl.sim.system import Setup

__all__ = ["IntegrationReplay", "accuracy_probe", "integration_error", "within_tolerance"]


class IntegrationReplay:
    """One logged run of a setup and its fine-step reference, against which any plant
    integrator (substeps, joint groups) is measured without running either again.

    The voltages u_k come from a run of ``setup`` logged at every sample (its own
    integrator: the replayed steps see the same u_k whatever they are); the reference is
    classical RK4 at ``reference_substeps`` steps per sample from the same initial state,
    computed once here. :meth:`error` replays an :class:`ExponentialRK4` under those
    voltages — the only part that changes between the integrators compared.

    Args:
        setup: the run (its plant, Ts, initial state).
        duration: simulated time [s] compared.
        reference_substeps: RK4 steps per sample of the reference; None: enough for
            |λ|·h ≤ 0.005 on the fastest mode of the linear part, at least 16.
        backend: the run that gives the voltages (``"compiled"``, or ``"python"`` — no C
            compiler needed, and plain Python controllers).
    """

    def __init__(
        self,
        setup: Setup,
        duration: float = 1.0,
        reference_substeps: int | None = 32,
        backend: str = "compiled",
    ) -> None:
        from rledctl.sim.run import simulate

        s = setup.settings
        run = setup.with_changes(
            settings=replace(s, duration=duration, log_every=1, progress=False)
        )
        result = simulate(run, backend)
        if result.info["status"] != "ok":
            raise RuntimeError(f"integration_error: the run {result.info['status']}")
        plant, Ts = setup.plant, s.Ts
        if reference_substeps is None:
            A = setup.integrator.plant_linear_part(plant, setup.q0)
            fastest = float(np.max(np.abs(np.linalg.eigvals(A))))
            reference_substeps = max(16, math.ceil(Ts * fastest / 0.005))
        self.setup, self.duration = setup, duration
        self.reference_substeps = int(reference_substeps)
        self.u = result.u[:-1]
        h = Ts / self.reference_substeps
        ref, refs = setup.x0(), []
        for u in self.u:
            ref = rk4(plant.state_derivative, ref, u, h, self.reference_substeps)
            refs.append(ref)
        self.reference = np.array(refs).reshape(len(refs), -1)

    def error(
        self,
        substeps: int | None = None,
        groups: tuple[tuple[int, ...], ...] | None = None,
    ) -> dict[str, Any]:
        """Max |Δq| [rad], |Δq̇| [rad/s] and |ΔI| [A] of the exponential RK4 with ``substeps``
        steps per sample and ``groups`` (defaults: the setup's) against the reference."""
        setup = self.setup
        plant, n, Ts = setup.plant, setup.plant.n, setup.settings.Ts
        base = setup.integrator
        integrator = ExponentialRK4(n, groups or base.groups, substeps or base.substeps)
        if (integrator.groups, integrator.substeps) == (base.groups, base.substeps):
            numbers = setup.integrator_parameters()  # the run's own, derived once
        else:
            numbers = integrator.parameters(plant, setup.q0, Ts)
        coeffs = integrator.matrices(NUMPY, numbers)
        residual = plant.residual_function(coeffs["P"])
        x, worst = setup.x0(), np.zeros(3)
        for u, ref in zip(self.u, self.reference, strict=True):
            x = integrator.step(NUMPY, residual, x, u, coeffs)
            d = np.abs(x - ref)
            worst = np.maximum(worst, [d[:n].max(), d[n : 2 * n].max(), d[2 * n :].max()])
        return {
            "q": float(worst[0]),
            "q_dot": float(worst[1]),
            "I": float(worst[2]),
            "duration": self.duration,
            "substeps": integrator.substeps,
            "joint_groups": [list(g) for g in integrator.groups],
            "reference_substeps": self.reference_substeps,
            "samples": int(self.u.shape[0]),
        }


@partial_runs(False)  # a probe: an interrupt ends the command, it is not a failed run
def integration_error(
    setup: Setup,
    duration: float = 1.0,
    reference_substeps: int | None = 32,
    substeps: int | None = None,
    groups: tuple[tuple[int, ...], ...] | None = None,
    backend: str = "compiled",
) -> dict[str, Any]:
    """Max |Δq| [rad], |Δq̇| [rad/s] and |ΔI| [A] over ``duration`` of the loop's plant
    integration against classical RK4 with ``reference_substeps`` steps per sample.

    One :class:`IntegrationReplay` measured once (to compare several integrators on one
    run, make the replay and call its :meth:`~IntegrationReplay.error` for each).

    Args:
        setup: the run (its plant, Ts, initial state; the voltages come from a run of it
            logged at every sample).
        duration: simulated time [s] compared.
        reference_substeps: RK4 steps per sample of the reference; None: enough for
            |λ|·h ≤ 0.005 on the fastest mode of the linear part, at least 16.
        substeps: the integrator's steps per sample (default: the setup's rule).
        groups: the joints it integrates together (default: the setup's, from its
            ``coupling_threshold``).
        backend: the run that gives the voltages (``"compiled"`` or ``"python"``).
    """
    replay = IntegrationReplay(setup, duration, reference_substeps, backend)
    return replay.error(substeps, groups)


def within_tolerance(err: dict[str, Any]) -> bool:
    """Whether an :func:`integration_error` result is within :data:`Q_TOLERANCE` and
    :data:`I_TOLERANCE`."""
    return err["q"] <= Q_TOLERANCE and err["I"] <= I_TOLERANCE


@partial_runs(False)  # a probe, as integration_error
def accuracy_probe(setup: Setup, max_substeps: int = 8) -> dict[str, Any]:
    """The plant step's error over the start-up (where it peaks: the currents' first
    transient), and the fewest substeps that meet the tolerance if the setup's do not.

    The start-up is the first max(200 samples, 5 × the slowest L/R) of the run (at most its
    duration); the voltages come from the python backend (no compiler, any controller).

    Returns:
        dict: ``{"error": integration_error(...) of the setup's step, "within": bool,
        "suggested_substeps": int | None (None: met already, or not by ``max_substeps``),
        "suggested_error": the error at that many substeps or None, "duration": s}``.
    """
    s, act = setup.settings, setup.actuators
    tau = float(np.max(np.asarray(act.L, float) / np.asarray(act.R, float)))
    T = min(s.duration, max(200 * s.Ts, 5.0 * tau))
    T = s.Ts * max(1, math.floor(T / s.Ts + 1e-9))  # whole samples
    replay = IntegrationReplay(setup, T, reference_substeps=None, backend="python")
    err = replay.error()
    out: dict[str, Any] = {
        "error": err,
        "within": within_tolerance(err),
        "suggested_substeps": None,
        "suggested_error": None,
        "duration": T,
    }
    m = err["substeps"]
    while not out["within"] and m < max_substeps:
        m *= 2
        trial = replay.error(substeps=m)
        if within_tolerance(trial):
            out["suggested_substeps"], out["suggested_error"] = m, trial
            break
    return out
