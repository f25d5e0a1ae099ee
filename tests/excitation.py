"""Test helpers for identification: a multi-sine excitation through the trajectory CSV, and
simulated identification logs of plants the nominal model does not know."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from rledctl.logs.joint_log import log_from_result
from rledctl.sim.run import simulate
from rledctl.sim.scenario import Scenario, load_scenario

CONFIGS = Path(__file__).parent.parent / "configs"


def multisine_csv(
    path: Path,
    offset,
    amplitude,
    duration: float,
    f0: float = 0.2,
    harmonics: int = 5,
    seed: int = 0,
    rate: float = 100.0,
    ramp: float = 0.4,
) -> Path:
    """q_i(t) = offset_i + A_i·w(t)·Σ_k a_k sin(2π k f0 (1 + 0.13 i) t + φ_k) / max, sampled at
    ``rate`` into a ``t,q1..qn`` CSV (a clamped spline trajectory); w ramps in and out over
    ``ramp`` s so the spline starts and ends at rest. Returns the path."""
    rng = np.random.default_rng(seed)
    offset, amplitude = np.asarray(offset, float), np.asarray(amplitude, float)
    n = offset.size
    t = np.arange(0.0, duration + 1e-9, 1.0 / rate)
    q = np.empty((t.size, n))
    ks = np.arange(1, harmonics + 1)
    for i in range(n):
        a = rng.uniform(0.5, 1.0, ks.size) / ks
        phase = rng.uniform(0.0, 2.0 * np.pi, ks.size)
        x = (a * np.sin(2 * np.pi * f0 * (1 + 0.13 * i) * np.outer(t, ks) + phase)).sum(axis=1)
        q[:, i] = x / np.max(np.abs(x))
    w = np.clip(np.minimum(t, duration - t) / ramp, 0.0, 1.0)
    w = w * w * (3.0 - 2.0 * w)
    q = offset + amplitude * w[:, None] * q
    header = "t," + ",".join(f"q{i + 1}" for i in range(n))
    np.savetxt(path, np.column_stack([t, q]), delimiter=",", header=header, comments="")
    return path


def scenario_of(data: dict, where: Path, name: str = "scenario.yaml") -> Scenario:
    """The mapping written to ``where/name`` and loaded (relative paths from ``where``)."""
    path = Path(where) / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return load_scenario(path)


def identification_run(scenario: Scenario, backend: str = "compiled"):
    """Simulate ``scenario`` (logging every sample) and return (setup, result, log)."""
    scenario = scenario.with_updates(simulation={"log_every": 1})
    setup = scenario.build()
    result = simulate(scenario, backend=backend, progress=False)
    log = log_from_result(result, setup.measurement, setup.robot.joint_types)
    return setup, result, log


def true_alpha_ak(setup) -> np.ndarray:
    """α_ak of eq. (5) of the simulated plant (its inertias, payload, J and K_N) over the
    rigid-body regressor (the one identify fits; a law's friction columns are not in it)."""
    reg = setup.regressor.base or setup.regressor
    return reg.alpha_ak(setup.plant.model, setup.plant.actuators)
