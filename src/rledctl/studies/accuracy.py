"""How accurately the loop integrates the plant: the error of its integrator against a
fine-step reference under the same voltages.

The loop's plant step (:class:`rledctl.sim.integrator.ExponentialRK4`, ``substeps`` steps
per sample, the same scheme on both backends) is replayed with the voltages u_k a compiled run
applied (logged at every sample), and compared with classical RK4 at ``reference_substeps``
steps per sample from the same initial state. Replaying the voltages (rather than closing
the loop twice) measures the integrator alone: the sgn(Ĩ) relay would amplify any difference
— a one-ulp change of q(0) — into the closed loop's own sensitivity.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from rledctl.control.ops import NUMPY
from rledctl.sim.integrator import ExponentialRK4
from rledctl.sim.loop import rk4
from rledctl.sim.system import Setup

__all__ = ["integration_error"]


def integration_error(
    setup: Setup,
    duration: float = 1.0,
    reference_substeps: int = 32,
    substeps: int | None = None,
    groups: tuple[tuple[int, ...], ...] | None = None,
) -> dict[str, Any]:
    """Max |Δq| [rad], |Δq̇| [rad/s] and |ΔI| [A] over ``duration`` of the loop's plant
    integration against classical RK4 with ``reference_substeps`` steps per sample.

    Args:
        setup: the run (its plant, Ts, initial state; the voltages come from a compiled run
            of it logged at every sample).
        duration: simulated time [s] compared.
        reference_substeps: RK4 steps per sample of the reference.
        substeps: the integrator's steps per sample (default: the setup's rule).
        groups: the joints it integrates together (default: the setup's, from its
            ``coupling_threshold``).
    """
    from rledctl.sim.compiled import run_compiled

    s = setup.settings
    run = replace(setup, settings=replace(s, duration=duration, log_every=1, progress=False))
    result = run_compiled(run)
    if result.info["status"] != "ok":
        raise RuntimeError(f"integration_error: the run {result.info['status']}")
    plant, n, Ts = setup.plant, setup.plant.n, s.Ts
    base = setup.integrator
    integrator = ExponentialRK4(n, groups or base.groups, substeps or base.substeps)
    x0 = setup.x0()
    coeffs = integrator.parameters(plant, setup.q0, Ts)
    residual = plant.residual_function(integrator.matrix(NUMPY, coeffs["P"], "P"))

    x, ref = x0.copy(), x0.copy()
    worst = np.zeros(3)
    for u in result.u[:-1]:
        x = integrator.step(NUMPY, residual, x, u, coeffs)
        ref = rk4(plant.state_derivative, ref, u, Ts / reference_substeps, reference_substeps)
        d = np.abs(x - ref)
        worst = np.maximum(worst, [d[:n].max(), d[n : 2 * n].max(), d[2 * n :].max()])
    return {
        "q": float(worst[0]),
        "q_dot": float(worst[1]),
        "I": float(worst[2]),
        "duration": duration,
        "substeps": integrator.substeps,
        "joint_groups": [list(g) for g in integrator.groups],
        "reference_substeps": reference_substeps,
        "samples": int(result.u.shape[0] - 1),
    }
