"""Gains over a declared set of plants (studies/robust.py, tune --robust) and check against
the run (bench/check_agreement.py): issue 21."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from rledctl.errors import DivergenceError
from rledctl.sim.scenario import load_scenario
from rledctl.sim.uncertainty import PlantSample
from rledctl.studies.robust import CONVERGED_RMS, summarize

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _run(rms: float, u: list[float], status: str = "ok"):
    return SimpleNamespace(
        metrics={
            "status": status,
            "rms_q_tilde_last_quarter": [rms / 3, rms],
            "max_abs_u_overall": max(u),
            "max_abs_u": u,
            "max_abs_I": [1.0, 2.0],
        }
    )


def _plant(label: str) -> PlantSample:
    return PlantSample(label, 0.5, (0.0, 0.0, 0.0), (1.0, 1.0), {})


def test_summary_counts_bounded_converged_and_the_worst_case():
    plants = [_plant(f"sample {i}") for i in range(4)] + [_plant("vertex a"), _plant("vertex b")]
    results = [
        _run(2e-4, [3.0, 4.0]),
        _run(9.9e-4, [3.0, 11.9]),
        _run(1.0e-3, [3.0, 4.0]),  # not below the bound: not converged
        _run(5e-4, [12.5, 4.0]),  # beyond its joint's 12 V
        _run(3e-4, [1.0, 1.0]),
        DivergenceError("|I| = 1e5 A exceeds max_current"),
    ]
    s = summarize("x", plants, results, np.array([12.0, 12.0]), quantile=0.5)
    assert (s.runs, s.bounded, s.converged) == (6, 5, 4)  # the voltage is judged apart
    assert s.converged_share == pytest.approx(4 / 6)
    assert math.isinf(s.worst_rms) and math.isinf(s.quantile_rms)  # a run diverged
    assert s.median_rms == pytest.approx(5e-4)  # over the bounded runs
    assert s.max_abs_u == pytest.approx(12.5) and not s.within_voltage
    assert (s.vertices_converged, s.vertices) == (1, 2)
    assert s.rows[-1]["status"] == "diverged"
    ok = summarize("y", plants[:3], results[:3], np.array([12.0, 12.0]), quantile=0.5)
    assert ok.worst_rms == pytest.approx(1.0e-3) and ok.within_voltage
    assert ok.quantile_rms == pytest.approx(9.9e-4) and CONVERGED_RMS == 1e-3


@pytest.mark.slow
def test_tune_robust_improves_the_worst_case_and_certifies_the_vertices():
    """The double pendulum over payload 0.05–0.9 kg, inertia ×0.7–1.3, L ×0.8–1.2 (8 samples +
    8 vertices, 3 s): measured worst last-quarter RMS 8.5e-4 (rule) → 2.2e-4 rad (κ/γ = 3,
    σ × 2), 16/16 converged, max|z| at the vertices 1 − 1.8e-4."""
    from rledctl.studies.tune import RobustTuneSettings, tune_robust

    sc = load_scenario(CONFIGS / "double_pendulum.yaml").with_updates(
        uncertainty={
            "payload": {"mass": [0.05, 0.9], "frame": "link2"},
            "inertia_scale": [0.7, 1.3],
            "electrical": {"L_scale": [0.8, 1.2]},
        }
    )
    report = tune_robust(sc, RobustTuneSettings(samples=8, duration=3.0))
    rule, tuned = report.rule["summary"], report.tuned["summary"]
    assert report.improved
    assert tuned["worst_rms"] < 0.5 * rule["worst_rms"], (rule["worst_rms"], tuned["worst_rms"])
    assert tuned["bounded"] == tuned["runs"] == 16 and tuned["within_voltage"]
    assert tuned["converged"] >= rule["converged"]
    cert = report.tuned["vertices"]
    assert len(cert) == 8 and max(c["max_abs_z"] for c in cert) < 1.0
    assert "certified at the 8 vertices" in report.format()


@pytest.mark.slow
def test_auto_for_the_declared_set_beats_nominal_auto_on_the_ur10(tmp_path):
    """UR10 with init's motors, payload 0.1–10 kg at tool0, inertia ×0.7–1.3, motors ±20 %,
    17-bit encoders, 10 mA noise; 8 samples + 8 vertices, 5 s. benchmarks/bench_robust.py
    (48 + 8 plants) measured: nominal auto 27/56 converged, worst 4.8e-3 rad; auto for the
    set 53/56, worst 1.3e-3 rad."""
    from rledctl.studies.robust import evaluate_gains, plant_set
    from rledctl.studies.sizing import init_robot

    res = init_robot("ur10", tmp_path)
    nominal = load_scenario(res["scenario"]).with_updates(simulation={"duration": 5.0})
    robust = nominal.with_updates(
        uncertainty={
            "payload": {"mass": [0.1, 10.0], "frame": "tool0"},
            "inertia_scale": [0.7, 1.3],
            "electrical": {"L_scale": [0.8, 1.2], "R_scale": [0.8, 1.2], "Ke_scale": [0.8, 1.2]},
            "measurement": {"encoder_counts": 131072, "current_noise_std": 0.01},
            "samples": 8,
        }
    )
    unc, plants = plant_set(robust)
    a = evaluate_gains(nominal, "auto", plants, unc)
    b = evaluate_gains(robust, "auto", plants, unc)
    assert a.bounded == b.bounded == 16 and b.within_voltage
    assert b.worst_rms < 0.5 * a.worst_rms, (a.line(), b.line())
    assert b.converged >= a.converged + 3, (a.line(), b.line())


@pytest.mark.slow
def test_check_agrees_with_the_run_on_the_quick_corpus(tmp_path):
    """No divergence predicted for a run that converges, every diverged run predicted, no auto
    design failing its own check (the quick corpus of bench/check_agreement.py, 10 s runs)."""
    from rledctl.bench.check_agreement import corpus, run_agreement

    out = run_agreement(corpus(tmp_path, quick=True))
    c = out["confusion"]
    rows = {r["case"]: r for r in out["rows"]}
    assert c["false_divergence_on_converged"] == [], c
    assert c["missed"] == [] and c["diverged"] >= 2, c
    assert c["auto_designs_failing_check"] == [], c
    assert rows["demo_arm+gripper σ×10, no saturation"]["outcome"] == "converged"
    assert rows["demo_arm+gripper Γ×20, no saturation"]["outcome"] == "diverged"
    assert rows["practical ε=0.1 A"]["electrics_level"] == "warn"
