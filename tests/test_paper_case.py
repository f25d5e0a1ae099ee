"""The paper's canonical case: the redesign with the paper's gains on the two-link arm.

The bounds are those stated in robots/two_link/README.md: over 20 s the last-quarter RMS of
|q̃| per joint is below 1e-3 rad and at least 20× below its first-second RMS; all signals
stay bounded; α̂(t) ∈ Π at every sample; δ̂ never decreases.
"""

from __future__ import annotations

import numpy as np
import pytest

from rledctl.sim.run import simulate
from rledctl.sim.scenario import canonical_scenario_path, load_scenario

LAST_QUARTER_BOUND = 1e-3  # [rad], README: measured 3.2e-4 / 2.7e-4


@pytest.fixture(scope="module", params=["compiled", pytest.param("python", marks=pytest.mark.slow)])
def paper_run(request):
    """The full 20 s, logged at every sample, on the default backend (and, in the slow set,
    on the python reference backend: the claims hold on both)."""
    scenario = load_scenario(canonical_scenario_path()).with_updates(simulation={"log_every": 1})
    return simulate(scenario, backend=request.param, progress=False)


def test_paper_case_converges_twenty_fold_below_its_first_second(paper_run):
    m = paper_run.metrics
    assert m["status"] == "ok"
    first, last = np.array(m["rms_q_tilde_first_second"]), np.array(m["rms_q_tilde_last_quarter"])
    assert np.all(last < LAST_QUARTER_BOUND), f"last-quarter RMS {last} rad"
    assert np.all(first / last >= 20.0), f"first-second / last-quarter RMS = {first / last}"


def test_paper_case_signals_stay_bounded(paper_run):
    for name in ("q", "I", "u", "I_des", "alpha_hat", "delta_hat"):
        assert np.all(np.isfinite(getattr(paper_run, name))), name
    # after the initial transient the paper's gains run within tens of amperes and volts
    late = paper_run.t >= 2.0
    assert np.max(np.abs(paper_run.I[late])) < 50.0
    assert np.max(np.abs(paper_run.u[late])) < 100.0
    assert np.max(np.abs(paper_run.q - paper_run.q_des)) <= 0.1 + 1e-12


def test_alpha_hat_stays_in_Pi_at_every_sample_and_delta_hat_never_decreases(paper_run):
    assert paper_run.info["log_every"] == 1
    a = paper_run.alpha_hat
    assert np.all(a >= paper_run.theta_min) and np.all(a <= paper_run.theta_max)
    assert np.all(np.diff(paper_run.delta_hat, axis=0) >= 0.0)
    assert paper_run.metrics["alpha_in_Pi"] is True
    assert paper_run.metrics["delta_hat_nondecreasing"] is True
