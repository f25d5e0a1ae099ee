"""The plant integrator (exponential RK4 with the per-joint electromechanics exact): accurate
against a fine-step reference under the same voltages, and of fourth order."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rledctl.sim.loop import exponential_coefficients, exponential_rk4
from rledctl.sim.scenario import load_scenario
from rledctl.studies.accuracy import integration_error

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


@pytest.mark.parametrize(
    "name", ["two_link_paper", "ur5", "panda", "z1", "kinova", "double_pendulum"]
)
def test_one_step_per_sample_meets_the_accuracy_bound(name):
    """Max error over the first 0.1 s (the transient, where it peaks), vs RK4 at Ts/16.

    Measured (one step per sample): 1.1e-11 … 1.8e-10 rad and 2.7e-8 … 2.8e-7 A (z1; ur5
    2.5e-7 A); with two steps 7e-13 … 1.1e-11 rad and 2.4e-9 … 1.8e-8 A. The former default,
    two classical RK4 steps, gave 6.7e-12 … 3.8e-11 rad and 1.8e-7 … 1.6e-5 A (paper case).
    """
    setup = load_scenario(CONFIGS / f"{name}.yaml").build()
    err = integration_error(setup, duration=0.1, reference_substeps=16)
    assert err["substeps"] == 1
    assert err["q"] < 1e-9, f"{name}: max|Δq| = {err['q']:.3e} rad"
    assert err["I"] < 5e-7, f"{name}: max|ΔI| = {err['I']:.3e} A"


def test_the_integrator_is_fourth_order():
    setup = load_scenario(CONFIGS / "ur5.yaml").build()
    one = integration_error(setup, duration=0.02, reference_substeps=32, substeps=1)
    two = integration_error(setup, duration=0.02, reference_substeps=32, substeps=2)
    for key in ("q", "I"):
        assert one[key] / two[key] > 10.0, f"{key}: {one[key]:.3e} → {two[key]:.3e} (h halved)"


def test_a_linear_plant_is_integrated_exactly():
    """N = 0 (no residual): one step of the scheme is the matrix exponential, to round-off."""
    from scipy.linalg import expm

    n, h = 2, 1e-3
    A = np.zeros((3, 3, n))
    A[0, 1], A[1, 2] = 1.0, [30.0, 12.0]
    A[2, 1], A[2, 2] = [-40.0, -25.0], [-800.0, -1200.0]
    c = exponential_coefficients(A.reshape(-1), h)
    from rledctl.control.ops import NUMPY

    x0 = np.array([0.1, -0.2, 1.0, 0.5, 3.0, -2.0])
    x1 = exponential_rk4(NUMPY, lambda x, u: 0.0 * x, x0, None, c, 1)
    for i in range(n):
        idx = [i, n + i, 2 * n + i]
        np.testing.assert_allclose(x1[idx], expm(h * A[:, :, i]) @ x0[idx], rtol=1e-13, atol=1e-15)
