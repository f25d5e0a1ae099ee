"""Identification (studies/identify.py) on simulated logs of plants the nominal model does not
know: the estimates against the plant's own numbers (the oracle: the simulated plant's
inertias with payload, its motors' L, R, Ke, its friction), the covariance against the
errors, the validation against the floor the true parameters reach, and bad logs."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from excitation import (
    CONFIGS,
    identification_run,
    multisine_csv,
    scenario_of,
    true_alpha_ak,
)

from rledctl.errors import ConfigError
from rledctl.logs.joint_log import JointLog, write_log_csv
from rledctl.model.actuators import load_actuators
from rledctl.studies.identify import IdentifySettings, identify, validate_identification

#: The issue's plant: link inertia ±30 %, a payload, electrics ±20 %, friction, 17-bit
#: encoders, 10 mA current noise.
PLANT = {
    "inertia_scale": [1.3, 0.7],
    "payload": {"mass": 0.4, "frame": "tool", "offset": [0.02, 0.0, 0.01]},
    "electrical": {"L_scale": [1.2, 0.85], "R_scale": [0.8, 1.15], "Ke_scale": [1.1, 0.9]},
    "friction": {"viscous": [0.05, 0.03], "coulomb": [0.2, 0.1]},
}
SENSING = {"encoder_counts": 131072, "current_noise_std": 0.01}


def two_link_scenario(tmp: Path, seed: int, duration: float = 2.0, traj_seed: int = 0):
    traj = multisine_csv(
        tmp / f"excite_{traj_seed}.csv", [0.5, 0.25], [0.8, 0.7], duration, f0=0.5, seed=traj_seed
    )
    return scenario_of(
        {
            "name": "tl_ident",
            "robot": "two_link",
            "actuators": str(CONFIGS / "two_link_actuators.yaml"),
            "plant": PLANT,
            "trajectory": {"type": "csv", "path": traj.name},
            "initial": {"q_offset": 0.0, "q_dot": "desired"},
            "controller": {"name": "hybrid", "gains": "auto"},
            "simulation": {"Ts": 1e-4, "duration": duration, "log_every": 1},
            "measurement": {**SENSING, "seed": seed},
        },
        tmp,
        f"tl_{seed}_{traj_seed}.yaml",
    )


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ident")
    setup, _, log = identification_run(two_link_scenario(tmp, seed=1))
    _, _, check = identification_run(two_link_scenario(tmp, seed=2, traj_seed=5))
    ident = identify(log, setup.robot, setup.actuators, regressor=setup.regressor)
    return setup, log, check, ident, tmp


def test_R_L_Ke_are_within_2_percent_of_the_plants(identified):
    setup, _, _, ident, _ = identified
    true = setup.plant.actuators
    for name in ("L", "R", "Ke"):
        rel = np.abs(getattr(ident, name) / getattr(true, name) - 1.0)
        assert np.all(rel < 0.02), (name, rel)
        # and the nominal model was 10–40 % off: the fit is not the nominal
        assert np.all(np.abs(getattr(true, name + "0") / getattr(true, name) - 1) > 0.05)


def test_the_payload_carrying_base_parameters_are_within_5_percent(identified):
    setup, _, _, ident, _ = identified
    truth = true_alpha_ak(setup)
    nominal = setup.regressor.alpha_ak(setup.robot, setup.actuators.nominal())
    names = setup.regressor.parameter_names
    carrying = [
        k
        for k, name in enumerate(names)
        if ("m[link2]" in name or "mc_x[link2]" in name or "mc_z[link2]" in name)
        and abs(truth[k]) > 0.05 * np.max(np.abs(truth))
    ]
    assert len(carrying) >= 2, [names[k] for k in carrying]
    for k in carrying:
        rel = abs(ident.alpha_ak[k] / truth[k] - 1)
        assert rel < 0.05, (names[k], ident.alpha_ak[k], truth[k])
        assert abs(nominal[k] / truth[k] - 1) > 0.1  # the nominal model does not have them


def test_every_estimate_is_within_a_few_sigma_of_the_truth(identified):
    setup, _, _, ident, _ = identified
    z = (ident.alpha_ak - true_alpha_ak(setup)) / ident.alpha_ak_std
    assert np.max(np.abs(z)) < 4.0, z
    a = setup.plant.actuators
    KN = a.KN
    for est, sd, true in (
        (ident.viscous, ident.viscous_std, np.array([0.05, 0.03]) / KN),
        (ident.coulomb, ident.coulomb_std, np.array([0.2, 0.1]) / KN),
    ):
        assert np.all(np.abs(est - true) < 4.0 * sd + 0.02 * true), (est, true, sd)


def test_the_current_prediction_of_another_log_is_within_1_5x_the_floor_of_the_truth(identified):
    setup, _, check, ident, _ = identified
    v = validate_identification(ident, check, setup.regressor, setup.actuators)
    truth = dataclasses.replace(
        ident,
        alpha_ak=true_alpha_ak(setup),
        viscous=np.array([0.05, 0.03]) / setup.plant.actuators.KN,
        coulomb=np.array([0.2, 0.1]) / setup.plant.actuators.KN,
    )
    floor = validate_identification(truth, check, setup.regressor, setup.actuators).current_rms
    assert np.all(v.current_rms <= 1.5 * floor), (v.current_rms, floor)
    # the nominal model is far worse on the same log
    nominal = dataclasses.replace(
        ident, alpha_ak=setup.regressor.alpha_ak(setup.robot, setup.actuators.nominal())
    )
    worse = validate_identification(nominal, check, setup.regressor, setup.actuators).current_rms
    assert np.all(worse > 5.0 * v.current_rms), (worse, v.current_rms)


def test_the_box_contains_the_truth_and_delta_covers_the_electrical_errors(identified):
    setup, _, _, ident, _ = identified
    lo, hi = ident.projection_box()
    truth = true_alpha_ak(setup)
    assert np.all((lo <= truth) & (truth <= hi))
    assert np.all((lo <= ident.alpha_ak) & (ident.alpha_ak <= hi))
    a = setup.plant.actuators
    err = [np.max(np.abs(getattr(ident, k) - getattr(a, k))) for k in ("L", "R", "Ke")]
    assert np.all(np.array(err) <= ident.delta())
    identified_set = ident.actuators(setup.actuators)
    np.testing.assert_array_equal(identified_set.R0, ident.R)
    np.testing.assert_array_equal(identified_set.R, setup.actuators.R)  # the plant's truth


def test_a_trajectory_that_leaves_a_joint_still_is_refused_naming_its_parameters(identified):
    setup, log, _, _, _ = identified
    q = log.q.copy()
    q[:, 1] = q[0, 1]  # joint 2 never moves
    still = dataclasses.replace(log, q=q, source="still.csv")
    with pytest.raises(ConfigError) as exc:
        identify(still, setup.robot, setup.actuators, regressor=setup.regressor)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith("still.csv: the log does not excite"), msg
    assert "joint2" in msg, msg


def test_cli_writes_the_outputs_and_the_scenario_starts_from_the_estimate(identified, capsys):
    from rledctl.cli.main import main
    from rledctl.sim.scenario import load_scenario

    setup, log, check, ident, tmp = identified
    train = write_log_csv(log, tmp / "train.csv")
    val = write_log_csv(check, tmp / "val.csv")
    scen = tmp / "tl_1_0.yaml"
    out = tmp / "out"
    assert (
        main(
            ["identify", str(scen), "--log", str(train), "--out", str(out), "--validate", str(val)]
        )
        == 0
    )
    # the summary names a count and at most three of the poorly excited parameters (a
    # 21 s real Panda log has 150; all are in report.md)
    (line,) = [x for x in capsys.readouterr().out.splitlines() if "poorly excited" in x]
    count = len(ident.poorly_excited)
    assert f"poorly excited: {count}" in line and line.count(";") <= 3 + (count > 3), line
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "identification.json",
        "identified_actuators.yaml",
        "report.md",
        "scenario.yaml",
        "validation_1.png",
    ]
    record = json.loads((out / "identification.json").read_text())
    assert record["validation"][0]["current_rms_A"][0] < 0.05
    # the friction table gives each joint's Coulomb ε and, where the log chose it, its
    # factor of uncertainty e^σ(ln ε) (identification.json's cutoffs_Hz.coulomb_smoothing_std)
    report = (out / "report.md").read_text()
    assert "| ε of tanh(q̇/ε) [rad/s] |" in report
    cutoffs = record["cutoffs_Hz"]
    eps_sd = zip(cutoffs["coulomb_smoothing"], cutoffs["coulomb_smoothing_std"], strict=True)
    for j, (eps, sd) in zip(ident.joint_names, eps_sd, strict=True):
        row = next(x for x in report.splitlines() if x.startswith(f"| {j} | "))  # the first
        spread = f" ×÷ {np.exp(sd):.2f}" if sd > 0 else ""
        assert f"| {eps:.3g}{spread} |" in row, row
    scenario = load_scenario(out / "scenario.yaml")
    built = scenario.build()
    law = built.controller
    lo, hi = ident.projection_box()
    # the law starts its rigid-body entries from the estimate and its friction columns
    # (viscous, Coulomb) from the friction estimate b/K_N, c/K_N (docs/friction.md)
    reg = built.regressor
    assert reg.friction_terms == ("viscous", "coulomb")
    rigid = reg.rigid_index()
    np.testing.assert_allclose(law.alpha_hat0[rigid], ident.alpha_ak, rtol=1e-12)
    np.testing.assert_allclose(law.theta_min[rigid], lo, rtol=1e-12)
    for term, estimate in (("viscous", ident.viscous), ("coulomb", ident.coulomb)):
        i = reg.friction_index(term)
        np.testing.assert_allclose(law.alpha_hat0[i], np.maximum(estimate, 0.0), rtol=1e-12)
        assert np.all(law.theta_min[i] >= 0.0) and np.all(law.theta_max[i] >= law.alpha_hat0[i])
    np.testing.assert_allclose(
        law.gains.delta_hat0, np.maximum(ident.delta(), setup.actuators.delta), rtol=1e-12
    )
    np.testing.assert_allclose(built.actuators.R0, ident.R, rtol=1e-12)
    # the same plant as the identification run's
    np.testing.assert_allclose(built.plant.actuators.R, setup.plant.actuators.R, rtol=1e-12)


def test_cli_out_relative_to_the_working_directory_and_the_scenario_elsewhere(
    identified, tmp_path, monkeypatch
):
    """``rledctl identify ../elsewhere/scenario.yaml --out ident``: the written scenario's
    actuator file is the one written beside it (before: read against the original
    scenario's folder, ``../<its folder>/ident/identified_actuators.yaml``: file not found)."""
    from rledctl.cli.main import main
    from rledctl.sim.scenario import load_scenario

    setup, log, check, ident, tmp = identified
    train = write_log_csv(log, tmp_path / "train.csv")
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    scen = tmp / "tl_1_0.yaml"
    assert main(["identify", str(scen), "--log", str(train), "--out", "ident", "--no-figures"]) == 0
    scenario = load_scenario(work / "ident" / "scenario.yaml")
    built = scenario.build()
    np.testing.assert_allclose(built.actuators.R0, ident.R, rtol=1e-12)


@pytest.mark.parametrize("case", ["nan", "missing", "poor", "unknown_dir"])
def test_cli_bad_log_is_one_line_exit_2_and_nothing_written(identified, capsys, case):
    from rledctl.cli.main import main

    setup, log, _, _, tmp = identified
    path = tmp / f"bad_{case}.csv"
    if case == "nan":
        # a whole column (one NaN row is a lost sample, dropped: test_identify_userlogs.py)
        bad = dataclasses.replace(log, I=np.where(np.arange(log.n)[None, :] == 0, np.nan, log.I))
        write_log_csv(bad, path)
        expected = "column I_joint1 has no finite value"
    elif case == "missing":
        write_log_csv(log, path)
        lines = path.read_text().splitlines()
        path.write_text("\n".join(r.rsplit(",", 1)[0] for r in lines[1:]) + "\n")
        expected = "missing column(s) u_joint2"
    elif case == "poor":
        q = log.q.copy()
        q[:, 0] = q[0, 0]
        write_log_csv(dataclasses.replace(log, q=q), path)
        expected = "the log does not excite"
    else:
        path = tmp / "not_a_log"
        path.mkdir(exist_ok=True)
        expected = "neither a saved result"
    out = tmp / f"out_{case}"
    code = main(["identify", str(tmp / "tl_1_0.yaml"), "--log", str(path), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and expected in err, err
    assert not out.exists()
    assert not [p for p in tmp.iterdir() if p.name.startswith(f".out_{case}")]


def test_settings_refuse_nonsense():
    with pytest.raises(ConfigError, match="mechanical_cutoff"):
        IdentifySettings(mechanical_cutoff=-1.0)


def test_a_log_of_other_joints_is_refused(identified):
    setup, log, _, _, _ = identified
    other = JointLog(log.t, log.q, log.I, log.u, ("a", "b"), source="x.csv")
    with pytest.raises(ConfigError, match="x.csv: joints a, b are not two_link's"):
        identify(
            other, setup.robot, load_actuators(CONFIGS / "two_link_actuators.yaml", setup.robot)
        )


def test_the_consistent_estimate_is_a_physical_arm_near_the_free_fit(identified):
    pytest.importorskip("cvxpy")
    import pinocchio as pin

    from rledctl.studies.identify_consistent import pseudo_inertia

    setup, log, _, free, _ = identified
    ident = identify(log, setup.robot, setup.actuators, regressor=setup.regressor, consistent=True)
    c = ident.consistent
    assert c["status"] == "optimal"
    theta = np.array(c["theta"])
    for j in range(setup.robot.n):
        pi = theta[10 * j : 10 * j + 10]
        assert np.linalg.eigvalsh(pseudo_inertia(pi)).min() >= -1e-8 * max(1.0, pi[0])
        if pi[0] > 1e-9:  # an independent check: Pinocchio's inertia of those parameters
            inertia = pin.Inertia.FromDynamicParameters(pi)
            assert np.linalg.eigvalsh(inertia.inertia).min() >= -1e-8
    # α_ak is the regressor's map of those parameters, and stays near the free fit and truth
    KN0 = setup.regressor.expand_rows(setup.actuators.KN0)
    gain = setup.regressor.expand_rows(c["torque_constant_ratio"])  # the whole-arm K_N0/K_N
    np.testing.assert_allclose(ident.alpha_ak, setup.regressor.combination @ theta * gain / KN0)
    z_free = (ident.alpha_ak - free.alpha_ak) / free.alpha_ak_std
    assert np.max(np.abs(z_free)) < 3.0, z_free
    z_true = (ident.alpha_ak - true_alpha_ak(setup)) / free.alpha_ak_std
    assert np.max(np.abs(z_true)) < 4.0, z_true


def test_the_pseudo_inertia_of_a_real_body_is_psd_and_of_a_bad_one_is_not():
    import pinocchio as pin

    from rledctl.studies.identify_consistent import pseudo_inertia

    body = pin.Inertia(2.0, np.array([0.1, -0.05, 0.2]), np.diag([0.02, 0.03, 0.04]))
    pi = np.asarray(body.toDynamicParameters())
    assert np.linalg.eigvalsh(pseudo_inertia(pi)).min() > 0
    bad = pi.copy()
    bad[4] = -bad[4]  # Ixx < 0
    assert np.linalg.eigvalsh(pseudo_inertia(bad)).min() < 0
    thin = pin.Inertia(1.0, np.zeros(3), np.diag([0.01, 0.01, 0.03]))  # Izz > Ixx + Iyy
    assert np.linalg.eigvalsh(pseudo_inertia(np.asarray(thin.toDynamicParameters()))).min() < 0


def test_cli_consistent_json_and_a_second_run_needs_force(identified, capsys):
    pytest.importorskip("cvxpy")
    from rledctl.cli.main import main

    setup, log, _, _, tmp = identified
    train = write_log_csv(log, tmp / "train_c.csv")
    out = tmp / "out_c"
    args = ["identify", str(tmp / "tl_1_0.yaml"), "--log", str(train), "--out", str(out)]
    assert main([*args, "--consistent", "--json", "--no-figures"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["files"]["scenario"].endswith("scenario.yaml")
    record = json.loads((out / "identification.json").read_text())
    assert record["consistent"]["status"] == "optimal"
    assert main(args) == 2  # an existing identification is not replaced without --force
    assert "pass --force" in capsys.readouterr().err
    assert main([*args, "--force"]) == 0
    assert json.loads((out / "identification.json").read_text())["consistent"] is None


def test_two_logs_are_stacked_and_narrow_the_intervals(identified):
    setup, log, check, single, _ = identified
    both = identify([log, check], setup.robot, setup.actuators, regressor=setup.regressor)
    assert both.samples["mechanical"] > 1.8 * single.samples["mechanical"]
    assert np.median(both.alpha_ak_std / single.alpha_ak_std) < 0.85
    z = (both.alpha_ak - true_alpha_ak(setup)) / both.alpha_ak_std
    assert np.max(np.abs(z)) < 4.0, z


def test_projection_box_half_width_is_k_sigma_plus_margin_plus_floor_by_hand():
    """Π of eq. (11) about α̂_ak, numbers by hand (issue 31: dropping the margin term
    box_margin·|α̂| survived the suite, which only checked that the truth is inside and
    compared the CLI against the same function). Two row blocks, k = 3, margin 0.05,
    floor 0.01 × the block's max|α̂| (0.02 in the first block, 0.04 in the second):

        α̂       σ      3σ + 0.05|α̂| + floor        Π
        2.0     0.1    0.3 + 0.1   + 0.02 = 0.42    [1.58, 2.42]
       -0.5     0.02   0.06 + 0.025 + 0.02 = 0.105  [-0.605, -0.395]
        0.1     0      0   + 0.005 + 0.02 = 0.025   [0.075, 0.125]
        4.0     0.3    0.9 + 0.2   + 0.04 = 1.14    [2.86, 5.14]
        0.0     0.01   0.03 + 0    + 0.04 = 0.07    [-0.07, 0.07]
    """
    from rledctl.studies.identify import Identification, IdentifySettings

    names = {f.name for f in dataclasses.fields(Identification)}
    values = {name: None for name in names}
    values.update(
        robot="by_hand",
        joint_names=("a", "b"),
        row_slices=(slice(0, 3), slice(3, 5)),
        alpha_ak=np.array([2.0, -0.5, 0.1, 4.0, 0.0]),
        alpha_ak_std=np.array([0.1, 0.02, 0.0, 0.3, 0.01]),
        settings=IdentifySettings(box_sigma=3.0, box_margin=0.05, box_floor=0.01),
        L=np.ones(2),
        R=np.ones(2),
        Ke=np.ones(2),
        electrical_std=np.zeros((2, 3)),
    )
    ident = Identification(**values)
    lo, hi = ident.projection_box()
    np.testing.assert_allclose(lo, [1.58, -0.605, 0.075, 2.86, -0.07], rtol=0, atol=1e-12)
    np.testing.assert_allclose(hi, [2.42, -0.395, 0.125, 5.14, 0.07], rtol=0, atol=1e-12)
    gains = ident.gains()  # what the identified scenario's controller starts from
    assert gains["theta_min"] == lo.tolist() and gains["theta_max"] == hi.tolist()
