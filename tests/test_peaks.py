"""Peaks from every controller sample, not from the logged ones (sim/loop.py PEAKS).

The paper case's start-up peaks (|I| 412 / 479 A at t = 1.3 ms / 35.6 ms) fall between the
samples a run that logs one in ten keeps: its logged |I| peaks at 397 / 452 A, one in a
hundred at 223 / 380 A. The oracle of every check is a run that logs every sample: its logged
arrays are every sample, so max |I|, max |u| and the time over a limit computed from them
by hand must be what any log_every reports, on both backends.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rledctl import load_scenario, simulate

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
#: A drive rating between the logged (397 A at log_every 10) and the true (412 A) peak of joint1.
RATING = 405.0
#: two_link's URDF effort limit [N·m] (K_N = 1: the torque is the current).
EFFORT = 100.0


def _paper(log_every: int, **simulation):
    return load_scenario(CONFIGS / "two_link_paper.yaml").with_updates(
        plant={"electrical": {"current_limit": RATING}},
        simulation={"duration": 0.05, "log_every": log_every, **simulation},
    )


def _oracle(every) -> dict:
    """What a run's peaks must be, from a log of every sample (the last row standing for no
    time; a diverged run's last row, x_{k+1}, in the peaks only)."""
    Ts = every.info["Ts"]
    held = every.I[:-1]
    return {
        "max_abs_I": np.max(np.abs(every.I), axis=0).tolist(),
        "max_abs_u": np.max(np.abs(every.u), axis=0).tolist(),
        "time_over_current_limit": (np.sum(np.abs(held) > RATING, axis=0) * Ts).tolist(),
        "time_over_effort_limit": (np.sum(np.abs(held) > EFFORT, axis=0) * Ts).tolist(),
    }


def _reported(result) -> dict:
    m, info = result.metrics, result.info
    return {
        "max_abs_I": m["max_abs_I"],
        "max_abs_u": m["max_abs_u"],
        "time_over_current_limit": info.get("time_over_current_limit"),
        "time_over_effort_limit": info.get("time_over_effort_limit"),
    }


@pytest.fixture(scope="module")
def runs():
    """The paper case (0.05 s) at log_every 1, 10, 100 on both backends."""
    return {
        (b, le): simulate(_paper(le), backend=b, progress=False)
        for b in ("python", "compiled")
        for le in (1, 10, 100)
    }


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_peaks_at_log_every_1_10_100_are_the_every_sample_peaks(runs, backend):
    expected = _oracle(runs[backend, 1])
    assert expected["max_abs_I"][0] > RATING  # the rating is crossed, for 2.4 ms or so
    for le in (1, 10, 100):
        result = runs[backend, le]
        assert result.info["log_every"] == le and result.t.size == 500 // le + 1
        assert _reported(result) == expected, le
        peak = result.metrics["max_abs_I"]
        assert result.metrics["max_abs_I_overall"] == max(peak)
        lines = result.info["over_current_limit"]
        assert len(lines) == 2 and f"peak |I| = {peak[0]:.3g} A exceeds" in lines[0]
        effort = {r["joint"]: r for r in result.info["over_effort_limit"]}
        assert effort["joint1"]["peak_torque"] == peak[0]  # K_N = 1
        assert effort["joint2"]["time_over"] == expected["time_over_effort_limit"][1]


def test_the_logged_samples_alone_miss_the_peak_and_the_rating(runs):
    """What the logged rows say (the old metrics): 23 % (log_every 100) and 3.6 % (10) low,
    and joint1's rating not exceeded at log_every 10 although the current crossed it."""
    for backend in ("python", "compiled"):
        true_peak = np.asarray(runs[backend, 1].metrics["max_abs_I"])
        logged = {le: np.max(np.abs(runs[backend, le].I), axis=0) for le in (10, 100)}
        assert logged[10][0] < RATING < true_peak[0]
        assert np.all(logged[10] < 0.97 * true_peak) and np.all(logged[100] < 0.8 * true_peak)
        assert len(runs[backend, 10].info["over_current_limit"]) == 2  # both reported now


def test_the_backends_report_the_same_peaks(runs):
    for le in (1, 10, 100):
        p, c = _reported(runs["python", le]), _reported(runs["compiled", le])
        for key in p:
            np.testing.assert_allclose(c[key], p[key], rtol=1e-9, atol=0, err_msg=key)


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_a_diverged_run_reports_the_peaks_up_to_its_divergence(backend):
    """max_current = 450 A trips on joint2 (479 A at 35.6 ms) between logged samples: the
    peaks and the times over the limits up to t_div at log_every 10 are the every-sample
    run's, whose last row (x_{k+1}, beyond 450 A) counts in the peak and not in the time."""
    every = simulate(_paper(1, max_current=450.0), backend=backend, progress=False)
    coarse = simulate(_paper(10, max_current=450.0), backend=backend, progress=False)
    assert every.info["status"] == coarse.info["status"] == "diverged"
    assert coarse.info["divergence"] == every.info["divergence"]
    assert every.metrics["max_abs_I"][1] > 450.0
    assert _reported(coarse) == _oracle(every)
