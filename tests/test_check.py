"""`rledctl check`: the theorem's conditions, Π, δ, the current loop and sampled-data stability."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from explicit_gains import explicit_gains

from rledctl.errors import ConfigError
from rledctl.sim.scenario import Scenario, load_scenario
from rledctl.studies.check import CheckReport, check_scenario, divergence_findings

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
PAPER = CONFIGS / "two_link_paper.yaml"
PRACTICAL = CONFIGS / "two_link_practical.yaml"


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario(PAPER)


@pytest.fixture(scope="module")
def paper_report(paper) -> CheckReport:
    return check_scenario(paper)


@pytest.fixture(scope="module")
def practical_report() -> CheckReport:
    return check_scenario(PRACTICAL)


def _gains_with(scenario: Scenario, **changes) -> dict:
    """The scenario's controller section with some gains changed (with_updates replaces it)."""
    ctrl = scenario.spec.controller
    return {"name": ctrl.name, "gains": {**ctrl.gains, **changes}}


def test_paper_gains_warn_on_theorem_condition_gamma_ge_kappa(paper_report):
    f = paper_report.finding("theorem_gamma")
    assert f.level == "warn", f.message
    assert "5.477" in f.message, f.message
    assert f.value == pytest.approx(30**0.5) and f.bound == pytest.approx(8.0)
    assert paper_report.ok  # a warning, not a failure


def test_paper_scenario_is_stable_at_ts_1e_4(paper_report):
    for name in ("stability_perfect_current", "stability_electrics"):
        f = paper_report.finding(name)
        assert f.level == "pass", f.message
        assert f.value < 1.0, f"{name}: max|z| = {f.value}"
        points = f.details["points"]
        assert len(points) == 12
        # the fast mode of robots/two_link/README.md: a lightly damped pair near 181 rad/s
        fast = [p["fast_pair_s"] for p in points]
        assert max(abs(s[1]) for s in fast) == pytest.approx(181, rel=0.03), fast
        assert all(s[0] < 0 for s in fast), fast


def test_unexcited_parameter_directions_are_counted_as_unit_eigenvalues(paper, paper_report):
    setup = paper.build()
    p, n = setup.controller.p, setup.robot.n
    f = paper_report.finding("stability_perfect_current")
    counts = {pt["unit_eigenvalues"] for pt in f.details["points"]}
    assert counts == {p - n}, counts  # Φa(q*, 0, 0) excites n of the p directions
    assert f"{p - n} unit eigenvalues excluded" in f.message
    residuals = [pt["equilibrium_residual"] for pt in f.details["points"]]
    assert max(residuals) < 1e-12, residuals  # the static point is an exact equilibrium


def test_robust_term_omitted_is_reported_unstable_for_paper_gains(paper_report):
    f = paper_report.finding("stability_electrics")
    assert "robust term omitted (k = 0): max|z| = 1.0" in f.message, f.message


def test_lowered_rotor_inertia_is_detected_unstable(paper):
    report = check_scenario(paper.with_updates(plant={"electrical": {"J": 0.05}}), points=6)
    for name in ("stability_perfect_current", "stability_electrics"):
        f = report.finding(name)
        assert f.level == "fail", f.message
        assert f.value > 1.0
        assert f.message.startswith("unstable at Ts = 0.0001 s"), f.message
    assert not report.ok


def test_raised_sample_period_is_detected_unstable(paper):
    report = check_scenario(paper.with_updates(simulation={"Ts": 2e-3}), points=6)
    f = report.finding("stability_perfect_current")
    assert f.level == "fail" and f.value > 1.0, f.message
    assert "unstable at Ts = 0.002 s" in f.message
    assert report.finding("electrical_time_constant").level == "warn"
    assert report.finding("current_resolution").level == "warn"
    assert not report.ok


def test_practical_gains_meet_theorem_condition_and_pass(practical_report):
    f = practical_report.finding("theorem_gamma")
    assert f.level == "pass", f.message
    assert f.value >= f.bound
    bl = practical_report.finding("boundary_layer")
    assert bl.level == "pass" and bl.value >= bl.bound, bl.message
    for name in ("stability_perfect_current", "stability_electrics"):
        g = practical_report.finding(name)
        assert g.level == "pass" and g.value < 1.0, g.message
    assert practical_report.counts() == {
        "pass": len(practical_report.findings),
        "warn": 0,
        "fail": 0,
    }


def test_too_thin_boundary_layer_warns_without_predicting_divergence():
    """ε = 0.1 A is below the relay's chatter: the layer's slope ρ/ε is beyond the sampled
    current loop's stable range, but the run (10 s compiled, measured: last quarter 1.7e-4 /
    1.1e-4 rad, as with sgn) converges: the thin layer chatters like sgn, so the electrics
    verdict is a warning that names the relay gain that holds the loop, not a failure."""
    practical = load_scenario(PRACTICAL)
    thin = practical.with_updates(controller=_gains_with(practical, boundary_layer=0.1))
    report = check_scenario(thin, points=4)
    bl = report.finding("boundary_layer")
    assert bl.level == "warn" and bl.value < bl.bound, bl.message
    f = report.finding("stability_electrics")
    assert f.level == "warn" and f.value > 1.0, f.message
    assert f.message.startswith("marginal at Ts = 0.0001 s, not a prediction of divergence")
    assert "·L/Ts max|z| = 0.9" in f.message and report.ok


def test_alpha_hat0_and_true_alpha_in_projection_set(paper_report):
    a0 = paper_report.finding("alpha_hat0_in_pi")
    assert a0.level == "pass" and a0.value >= 0.0, a0.message
    true = paper_report.finding("alpha_true_in_pi")
    assert true.level == "pass" and true.value >= 0.0, true.message
    assert "tau2: Iyy[link2]" in true.message  # the payload moves it most (1.6 × α̂(0))


def test_true_alpha_outside_a_tight_projection_set_warns_naming_it(paper):
    tight = paper.with_updates(
        controller=_gains_with(paper, projection_margin=0.1, projection_floor=0.001)
    )
    report = check_scenario(tight, points=2)
    assert report.finding("alpha_hat0_in_pi").level == "pass"
    f = report.finding("alpha_true_in_pi")
    assert f.level == "warn" and f.value < 0.0, f.message
    assert "∉ Π" in f.message and "'tau" in f.message


def test_delta_bounds_cover_true_deviations(paper_report):
    f = paper_report.finding("delta_bounds")
    assert f.level == "pass", f.message
    assert f.value == pytest.approx(0.75)  # 1.5e-4 / 2e-4 = 0.15 / 0.2


def test_delta_coverage_warns_when_actuator_delta_too_small(paper, tmp_path):
    data = yaml.safe_load((CONFIGS / "two_link_actuators.yaml").read_text())
    data["delta"] = {"L": 1.0e-4, "R": 0.1, "Ke": 0.2}
    path = tmp_path / "small_delta_actuators.yaml"
    path.write_text(yaml.safe_dump(data))
    report = check_scenario(paper.with_updates(actuators=str(path)), points=2)
    f = report.finding("delta_bounds")
    assert f.level == "warn", f.message
    assert f.value == pytest.approx(1.5), f.value  # max|L−L0| = 1.5e-4 H against δ1 = 1e-4 H
    assert "max|L−L0| = 0.00015 > δ1 = 0.0001 H" in f.message


def test_format_lists_every_finding_on_one_line(paper_report):
    lines = paper_report.format().splitlines()
    assert len(lines) == len(paper_report.findings) + 2  # header + findings + summary
    for f in paper_report.findings:
        mine = [ln for ln in lines if f" {f.name} " in ln]
        assert len(mine) == 1, (f.name, mine)
        assert mine[0].split()[0] == f.level.upper()
    assert lines[-1].startswith("ok: ")
    out = json.loads(json.dumps(paper_report.to_dict(), allow_nan=False))
    assert out["ok"] is True
    assert [f["name"] for f in out["findings"]] == [f.name for f in paper_report.findings]


def test_other_controllers_get_the_applicable_subset(paper):
    report = check_scenario(paper.with_updates(controller={"name": "computed_torque", "gains": {}}))
    names = {f.name for f in report.findings}
    assert names == {
        "build",
        "holding",
        "urdf_limits",
        "plant_friction",
        "electrical_time_constant",
        "rk4_substep",
        "integration_accuracy",
        "hybrid_analysis",
        "stability_electrics",
    }
    # the redesign's own conditions are not run: said so, never a pass
    f = report.finding("hybrid_analysis")
    assert f.level == "warn" and f.message.startswith("not analysed:"), f.message
    # the sampled-data stability is analysed from the law's exact trace
    f = report.finding("stability_electrics")
    assert f.level == "pass" and 0.9 < f.value < 1.0, f.message
    assert len(f.details["points"]) == 12


def test_bad_scenario_raises_its_config_error(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        check_scenario(tmp_path / "missing.yaml")


# ---- check against the run (issue 21): what bounds an instability decides the verdict

DATA = Path(__file__).resolve().parent / "data"
XACRO_ARM = DATA / "xacro/ws/src/demo_arm_description/urdf/demo_arm.urdf.xacro"


@pytest.fixture(scope="module")
def gripper_arm(tmp_path_factory) -> Scenario:
    """The xacro arm with its gripper and a 0.8 kg payload, init + gains: auto (10 s)."""
    from rledctl.studies.sizing import init_robot

    res = init_robot(
        XACRO_ARM,
        tmp_path_factory.mktemp("grip"),
        xacro_args={"payload_mass": "0.8", "with_gripper": "true"},
        package_paths=[str(DATA / "xacro/extra")],
    )
    return load_scenario(res["scenario"])


def test_auto_design_of_the_gripper_arm_passes_its_own_check(gripper_arm):
    """Was max|z| = 1.000522 (electrics, deadbeat relay) with the fast pair at 688 rad/s; the
    design now holds the coupled fast mode with the adaptation stiffness inside ω_Ts/√f."""
    report = check_scenario(gripper_arm, points=4)
    assert report.ok and report.counts()["warn"] == 0, report.format()
    f = report.finding("stability_electrics")
    assert f.value < 1.0
    fast = max(abs(p["fast_pair_s"][1]) for p in f.details["points"])
    assert 450 < fast < 520, fast  # ω_Ts/√f = 516 rad/s at Ts = 1e-4 s, γ = 20, f = 0.4


def test_a_relay_marginal_loop_warns_that_the_verdict_is_conservative(gripper_arm):
    """Γ × 2.5 of auto (κ, σW kept): model (b) unstable at the deadbeat gain L/Ts but stable at
    the relay's higher equivalent gains, perfect current stable (with one σ for every
    parameter, the design before the adaptation weights, Γ × 2 did this; its 10 s run
    converged at 1.1e-4 rad, benchmarks/bench_check_agreement.py)."""
    sc = gripper_arm.with_updates(
        controller=explicit_gains(gripper_arm, Gamma=lambda g: [2.5 * x for x in g])
    )
    report = check_scenario(sc, points=3)
    assert report.finding("stability_perfect_current").level == "pass"
    f = report.finding("stability_electrics")
    assert f.level == "warn" and f.value > 1.0, f.message
    assert "not a prediction of divergence" in f.message and "·L/Ts max|z| = 0.9" in f.message
    assert report.ok


def test_an_adaptation_driven_mode_is_marginal_and_an_unbounded_loop_fails(gripper_arm):
    """The design's largest σ on every parameter (its adaptation weights W dropped: the
    adaptation stiffness σ‖Φa,i‖² of the heavily excited columns): unstable only through the
    adaptation's stiffness (stable with σ = 0) → warn (with one σ for every parameter, the
    design before W, σ × 10 did this and its run converged at 7.3e-5 rad). Γ × 20 without
    voltage saturation: unstable with the adaptation frozen and nothing bounds it (the run
    diverges at 0.02 s) → fail; with the saturation auto designs it is held (bounded).
    (``divergence_findings`` without the simulated start-up: the check's own stability
    findings, one function for ``check_scenario`` and the quick check.)"""

    def stability(scenario, points):
        found = divergence_findings(scenario, points=points, start_up=False)
        return next(f for f in found if f.name == "stability_perfect_current")

    sigma = gripper_arm.with_updates(
        controller=explicit_gains(gripper_arm, adaptation_weights=None, saturate_voltage=False)
    )
    f = stability(sigma, 2)
    assert f.level == "warn" and f.value > 1.0, f.message
    assert "adaptation frozen (σ = η = 0) max|z|" in f.message
    for saturate, level in ((False, "fail"), (True, "warn")):
        sc = gripper_arm.with_updates(
            controller=explicit_gains(
                gripper_arm, Gamma=lambda g: [20 * x for x in g], saturate_voltage=saturate
            )
        )
        f = stability(sc, 2)
        assert f.level == level and f.value > 1.004, f.message
    unbounded = gripper_arm.with_updates(
        controller=explicit_gains(
            gripper_arm, Gamma=lambda g: [20 * x for x in g], saturate_voltage=False
        )
    )
    assert "nothing bounds the growth" in stability(unbounded, 1).message


def test_coulomb_friction_is_no_damping_in_the_linearisation(tmp_path):
    """xArm7's URDF friction (c = 1 N·m, ε_f = 1e-3 rad/s) linearised at rest would be a
    1000 N·m·s/rad damping that hid Γ × 20 (max|z| < 1); left out, the instability shows
    (the run without saturation diverges)."""
    from rledctl.studies.sizing import init_robot
    from rledctl.studies.stability import without_coulomb

    res = init_robot("xarm7", tmp_path)
    sc = load_scenario(res["scenario"])
    setup = sc.build()
    assert np.any(setup.plant.deviations.coulomb_friction)
    bare = without_coulomb(setup)
    assert bare.plant.deviations.coulomb_friction is None
    np.testing.assert_array_equal(
        bare.plant.deviations.viscous_friction, setup.plant.deviations.viscous_friction
    )
    bad = sc.with_updates(
        controller=explicit_gains(sc, Gamma=lambda g: [20 * x for x in g], saturate_voltage=False)
    )
    f = check_scenario(bad, points=1).finding("stability_perfect_current")
    assert f.level == "fail" and f.value > 1.003, f.message


def test_a_start_up_current_beyond_max_current_fails_without_saturation(paper):
    """κ × 20 of the paper case: I_d(0) = γ²Γκ|q̃(0)| above max_current; no voltage limit
    holds it, so the run stops at start-up (peak_current fails; quick_check reports it)."""
    from rledctl.studies.check import quick_check

    sc = paper.with_updates(
        controller=_gains_with(paper, kappa=160.0), simulation={"max_current": 50.0}
    )
    report = check_scenario(sc, points=1)
    f = report.finding("peak_current")
    assert f.level == "fail" and f.value > 50.0, f.message
    assert "stops as diverged at start-up" in f.message
    assert any(line.startswith("peak_current") for line in quick_check(sc.build(), points=1))
