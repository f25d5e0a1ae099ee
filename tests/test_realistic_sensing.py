"""The redesign under realistic sensing (the controller issue's comparison conditions):
a 2¹⁶-count encoder and current noise of 1 % of the clean run's peak |I|.

Measured (README, six noise seeds; σ from the peak over every sample, 4.79 A): the redesign's
last-quarter RMS is 4.1–4.9e-4 rad on joint 1 and 8.0–10.5e-4 rad on joint 2, at least 35×
below its first second. ``su1995`` with a differenced velocity did better on every seed
(2.7–2.8e-4 and 2.1–2.3e-4 rad): that is the direction we measured consistently, so it is the
one asserted.
"""

from __future__ import annotations

import numpy as np
import pytest

from rledctl.sim.scenario import canonical_scenario_path, load_scenario
from rledctl.studies.compare import compare

REALISTIC_BOUND = 2e-3  # [rad] last-quarter RMS per joint under realistic sensing
SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def runs():
    scenario = load_scenario(canonical_scenario_path())
    out = {}
    for seed in SEEDS:
        rows = compare(
            scenario.with_updates(measurement={"seed": seed}),
            controllers=("hybrid", "su1995"),
            sensing=("clean", "realistic"),
            keep_results=True,
        )
        out[seed] = {(r.controller, r.sensing): r for r in rows}
    return out


@pytest.mark.parametrize("seed", SEEDS)
def test_the_redesign_stays_bounded_and_converges_under_encoder_and_current_noise(runs, seed):
    clean, noisy = runs[seed][("hybrid", "clean")], runs[seed][("hybrid", "realistic")]
    assert noisy.status == "ok"
    assert noisy.current_noise_std == pytest.approx(0.01 * clean.max_abs_I)
    res = noisy.result
    for name in ("q", "I", "u", "alpha_hat", "delta_hat"):
        assert np.all(np.isfinite(getattr(res, name))), name
    m = res.metrics
    last, first = np.array(m["rms_q_tilde_last_quarter"]), np.array(m["rms_q_tilde_first_second"])
    assert np.all(last < REALISTIC_BOUND), f"last-quarter RMS {last} rad under noise"
    assert np.all(first / last >= 20.0), f"first-second / last-quarter = {first / last}"
    assert m["alpha_in_Pi"] is True
    assert np.all(last < 10 * np.array(clean.rms_last_quarter))


@pytest.mark.parametrize("seed", SEEDS)
def test_su1995_with_a_differenced_velocity_tracks_better_under_this_noise(runs, seed):
    hybrid = max(runs[seed][("hybrid", "realistic")].rms_last_quarter)
    su1995 = max(runs[seed][("su1995", "realistic")].rms_last_quarter)
    assert su1995 < hybrid, f"seed {seed}: su1995 {su1995:.3g} rad vs hybrid {hybrid:.3g} rad"
