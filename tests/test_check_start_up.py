"""`rledctl check`'s start-up criterion (issue 31): the run's own start-up simulated exactly
when no voltage saturation holds the current (studies/check.py ``start_up_finding``).

Before: the linearisation about q_d (δ̂ held: neutral at Ĩ = 0) could not see the relay's
chatter feeding its own adaptation (18)–(20); the double pendulum with Γ × 3 and no voltage
saturation checked stable (max|z| = 0.99994, no failing finding) and its run diverged at
0.045 s. The oracle of the runaway is the python backend (NumPy + Pinocchio's ABA), not the
compiled loop the criterion simulates.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from explicit_gains import explicit_gains, times

from rledctl.sim.scenario import Scenario, load_scenario
from rledctl.studies.check import divergence_findings, quick_check


def _init(name: str, out: Path) -> Scenario:
    from rledctl.studies.sizing import init_robot

    res = init_robot(name, out)
    return load_scenario(res["scenario"]).with_updates(simulation={"duration": 2.0})


def test_a_start_up_runaway_the_linearisation_misses_is_predicted(tmp_path):
    """Double pendulum, init's motors, Γ × 3 of auto, no voltage saturation: every
    linearised finding passes (what the check said before: no prediction), ``start_up`` fails
    with the divergence at t ≈ 0.045 s, and the python backend's run diverges there too."""
    from rledctl.sim.run import simulate

    base = _init("double_pendulum", tmp_path / "dp")
    sc = base.with_updates(
        controller=explicit_gains(base, Gamma=times(3.0), saturate_voltage=False)
    )
    setup = sc.build()
    findings = {f.name: f for f in divergence_findings(setup, points=2)}
    linear = [f for name, f in findings.items() if name != "start_up"]
    assert all(f.level != "fail" for f in linear), [(f.name, f.level, f.value) for f in linear]
    f = findings["start_up"]
    assert f.level == "fail" and 0.01 < f.details["t_divergence"] < 0.1, f.message
    # simulate's quick check leaves the simulated start-up to the run itself
    assert quick_check(setup, points=2) == []
    short = sc.with_updates(simulation={"duration": 0.1})
    result = simulate(short, backend="python", progress=False)
    assert result.info["status"] == "diverged", result.metrics
    t_div = result.info["divergence"]["t"]
    assert abs(t_div - f.details["t_divergence"]) < 5e-3, (t_div, f.details)


def test_a_surviving_design_at_the_margin_is_not_called_diverging(tmp_path):
    """Two-link, init's motors, κ × 3.5 of auto, no voltage saturation: the linearised loop
    is at its margin (max|z| = 0.9998 with the relay, not stable without it: held only by the
    relay), so the whole 2 s run is simulated, and it survives: no prediction; the compiled
    run agrees. (κ × 4 runs away at this design: the margin is real. Before the adaptation
    weights of the gain design, κ × 10 was the margin: max|z| = 1.0001.)"""
    from rledctl.sim.run import simulate

    base = _init("two_link", tmp_path / "tl")
    sc = base.with_updates(
        controller=explicit_gains(base, kappa=times(3.5), saturate_voltage=False)
    )
    setup = sc.build()
    findings = {f.name: f for f in divergence_findings(setup, points=2)}
    z = findings["stability_electrics"].value
    assert abs(z - 1.0) < 1e-3, findings["stability_electrics"].message
    f = findings["start_up"]
    assert f.level == "pass" and "held only by the relay" in f.message, f.message
    assert f.details["window_s"] == pytest.approx(setup.settings.duration)
    assert quick_check(setup, points=2) == []
    result = simulate(sc, backend="compiled", progress=False)
    assert result.info["status"] == "ok", result.metrics


def test_a_saturated_design_is_not_simulated():
    """With the law's voltage saturation the supply caps |I| near U/R < max_current: no
    start-up runaway is possible, nothing is simulated (the paper's practical case)."""
    sc = load_scenario(Path(__file__).resolve().parents[1] / "configs" / "two_link_practical.yaml")
    setup = sc.build()
    if not setup.controller.gains.saturate_voltage:
        sc = sc.with_updates(controller=explicit_gains(sc, saturate_voltage=True))
        setup = sc.build()
    (f,) = [f for f in divergence_findings(setup, points=1) if f.name == "start_up"]
    assert f.level == "pass" and f.message.startswith("not simulated"), f.message


@pytest.mark.slow
def test_check_predicts_the_runaways_of_held_out_arms(tmp_path):
    """Issue 31's corpus on arms the criterion was not derived on (``HELD_OUT_ARMS``: a zoo
    arm outside ``LAW_ARMS`` and a synthetic random URDF), the hybrid law's variants: every
    diverging run predicted (measured: all of them on the full held-out corpus,
    docs/check.md) and no run predicted to diverge that does not."""
    from rledctl.bench.check_agreement import law_corpus, run_agreement

    cases = law_corpus(tmp_path, ("asr_twodof", "random_1_3"), laws=False)
    c = run_agreement(cases)["confusion"]
    assert c["false_diverges"] == [], c
    assert c["diverged"] >= 4 and c["missed"] == [], c
    assert c["quick_check_disagrees"] == [], c
