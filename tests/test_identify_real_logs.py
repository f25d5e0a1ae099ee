"""Identification from what real arms log (issue 30 items 1, 2 and 5), on logs of a plant
written independently of rledctl (tests/independent_plant.py: Pinocchio ABA + RK4, its own
1 kHz PD + feed-forward voltage law): no voltage, effort as torque or as current with a
per-joint sign flip, jittered stamps, a late velocity channel, a dead effort channel, a
held-out end; and the KUKA iiwa's structurally zero column (never estimated, ignored by
excite's criterion)."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from independent_plant import Motors, MultiSine, plant_model, simulate_log
from test_identify_rates import two_link_independent_log

from rledctl.errors import ConfigError
from rledctl.logs.conditioning import condition_log, uniform_clock, velocity_lag
from rledctl.logs.joint_log import JointLog
from rledctl.model.actuators import load_actuators
from rledctl.model.robot import load_robot
from rledctl.studies.identify import IdentifySettings, identify
from rledctl.symbolic.regressor import derive_regressor

IIWA = Path(__file__).parent / "data" / "corpus" / "kuka_iiwa.urdf"


@pytest.fixture(scope="module")
def plant(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("real")
    case = two_link_independent_log(tmp, duration=4.0)
    robot, actuators, nominal, true = (case[k] for k in ("robot", "actuators", "nominal", "true"))
    model, t, q, I, state = (case[k] for k in ("model", "t", "q", "I", "state"))
    reg = derive_regressor(robot)
    # the truth in the current domain of each kind of log: α_a/K_N (current), α_a/K_N0 (torque)
    alpha_a = reg.alpha_a(model, dataclasses.replace(actuators, J=true.J))
    return {
        "tmp": tmp,
        "robot": robot,
        "actuators": actuators,
        "regressor": reg,
        "true": true,
        "t": t,
        "q": q,
        "I": I,
        "v": state["v"],
        "alpha_current": alpha_a / reg.expand_rows(true.KN),
        "alpha_torque": alpha_a / reg.expand_rows(nominal.KN),
    }


def _log(p, **kw):
    fields = {"t": p["t"], "q": p["q"], "I": p["I"], "u": None, "source": "<independent>"}
    fields.update(kw)
    return JointLog(joint_names=p["robot"].joint_names, **fields)


def _carrying(p):
    """Indices of α's entries led by link 2's mass or first moments (what the payload moves)."""
    names = p["regressor"].parameter_names
    truth = p["alpha_current"]
    return [
        k
        for k, name in enumerate(names)
        if name.split(": ", 1)[1].startswith(("m[link2]", "mc_x[link2]", "mc_z[link2]"))
        and abs(truth[k]) > 0.05 * np.max(np.abs(truth))
    ]


def _csv(path, p, effort_name, effort, velocity=None):
    joints = p["robot"].joint_names
    cols = [p["t"], p["q"], effort] + ([velocity] if velocity is not None else [])
    header = ["t", *(f"q_{j}" for j in joints), *(f"{effort_name}_{j}" for j in joints)]
    if velocity is not None:
        header += [f"qd_{j}" for j in joints]
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=",".join(header), comments="")
    return path


# ------------------------------------------------------------------ mechanics only (item 1)


def test_mechanics_only_from_a_torque_log_and_the_controller_from_it_runs(plant, capsys):
    """q and the motor torque K_N·I only (no voltage): α̂ = α_a/K_N0 within 3 % on the
    payload-carrying entries, the electrics the file's with its declared δ; the written
    scenario's controller runs and tracks."""
    from rledctl.cli.main import main
    from rledctl.sim.run import simulate
    from rledctl.sim.scenario import load_scenario

    p, tmp = plant, plant["tmp"]
    torque = p["I"] * p["true"].KN
    log = _csv(tmp / "torque.csv", p, "tau", torque)
    out = tmp / "ident_torque"
    args = ["identify", "two_link", str(tmp / "motors.yaml"), "--log", str(log), "--out", str(out)]
    # the default mode needs the voltages: one line, exit 2, nothing written
    assert main([*args, "--effort", "torque"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "missing column(s) u_joint1" in err, err
    assert "--mechanics-only" in err and not out.exists()
    assert main([*args, "--effort", "torque", "--mechanics-only", "--json", "--no-figures"]) == 0
    capsys.readouterr()
    record = json.loads((out / "identification.json").read_text())
    assert record["mechanics_only"] and record["electrics_from_file"] == ["joint1", "joint2"]
    estimate = np.array([a["estimate"] for a in record["alpha_ak"]])
    carrying = _carrying(p)
    assert len(carrying) >= 2
    rel = np.abs(estimate[carrying] / p["alpha_torque"][carrying] - 1)
    assert np.all(rel < 0.03), rel
    np.testing.assert_allclose(list(record["delta"].values()), p["actuators"].delta)
    scenario = load_scenario(out / "scenario.yaml").with_updates(
        simulation={"duration": 1.0, "log_every": 10}
    )
    metrics = simulate(scenario, progress=False).metrics
    assert metrics["status"] == "ok" and metrics["alpha_in_Pi"] is True
    assert max(metrics["rms_q_tilde_last_quarter"]) < 1e-2, metrics["rms_q_tilde_last_quarter"]


def test_a_current_log_with_a_sign_flipped_joint_is_refused_then_declared(plant, capsys):
    """Joint 2's drive counts the other way: undeclared, the effort is −1.4× the nominal
    model's (one line naming the joint); declared (current*1,-1), α̂ = α_a/K_N within 3 %."""
    from rledctl.cli.main import main

    p, tmp = plant, plant["tmp"]
    flipped = p["I"] * [1.0, -1.0]
    log = _csv(tmp / "flipped.csv", p, "I", flipped)
    base = ["identify", "two_link", str(tmp / "motors.yaml"), "--log", str(log), "--mechanics-only"]
    assert main([*base, "--out", str(tmp / "bad")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "joint 'joint2'" in err and "sign" in err, err
    assert not (tmp / "bad").exists()
    out = tmp / "ident_flip"
    assert main([*base, "--out", str(out), "--effort", "current*1,-1", "--no-figures"]) == 0
    record = json.loads((out / "identification.json").read_text())
    scale = np.array(record["effort_scale"])
    assert np.all((scale > 0.8) & (scale < 1.6)), scale  # the nominal model's within 60 %
    estimate = np.array([a["estimate"] for a in record["alpha_ak"]])
    carrying = _carrying(p)
    rel = np.abs(estimate[carrying] / p["alpha_current"][carrying] - 1)
    assert np.all(rel < 0.03), rel


# ------------------------------------------------------------------ conditioning (item 5)


def test_jittered_stamps_are_put_back_on_the_uniform_clock(plant):
    """Stamps of a 1 kHz log jittering σ = 5 % of the period (a receive time): the samples
    go back on their slots (the smoother reading), the clock within 1e-6 s of the true one,
    and the estimate equals the clean log's; σ = 30 % is refused with the number."""
    p = plant
    rng = np.random.default_rng(4)
    stamps = p["t"] + 0.05e-3 * rng.standard_normal(p["t"].size)
    clean = identify(_log(p), p["robot"], p["actuators"], mechanics_only=True)
    log = uniform_clock(_log(p, t=stamps))
    clock = log.info["conditioning"]["clock"]
    assert clock["method"] == "samples on the clock's slots", clock
    assert clock["jitter_std_s"] == pytest.approx(0.05e-3, rel=0.1)
    assert np.max(np.abs((log.t - log.t[0]) - (p["t"] - p["t"][0]))) < 1e-6
    ident = identify(log, p["robot"], p["actuators"], mechanics_only=True)
    z = (ident.alpha_ak - clean.alpha_ak) / clean.alpha_ak_std
    assert np.max(np.abs(z)) < 0.1, z  # the clean log's estimate to a tenth of its σ
    wild = p["t"] + 0.3e-3 * rng.standard_normal(p["t"].size)
    wild = np.sort(wild)
    with pytest.raises(ConfigError, match=r"jitter σ = 0\.\d+ ms .*, [23]\d% of the period"):
        uniform_clock(_log(p, t=wild))


def test_the_rows_are_whitened_only_where_the_encoders_rounding_is_in_the_residual(plant):
    """The whole-arm fit's whitening (IdentifySettings.whiten = None) is for the blue noise a
    quantised q puts into q̈: on the 17-bit log with q alone the rows are whitened (order 32);
    with the velocity logged q̈ comes from it, the rounding reaches no column, and the rows are
    fitted as filtered (order 0) — a real Franka Panda's log (q printed to 6 digits, q̇ logged)
    predicted its held-out joint 1 at 0.187 whitened, 0.143 not (FIGAROH 0.142). Before, any
    quantised q whitened."""
    p = plant
    alone = identify(_log(p), p["robot"], p["actuators"], mechanics_only=True)
    assert alone.cutoffs["whitening_order"] == 32
    with_velocity = identify(_log(p, v=p["v"]), p["robot"], p["actuators"], mechanics_only=True)
    assert with_velocity.cutoffs["whitening_order"] == 0


def test_an_encoders_counts_put_back_on_a_clock_by_float_arithmetic_keep_their_quantum():
    """A 17-bit channel whose counts went through a clock's interpolation (values off their
    lattice by round-off, 1e-16 rad) still reads as Δ = 2π/2¹⁷: its step was taken as the
    round-off's 5.6e-17 rad, and then (steps no whole multiple of it) as no rounding at all —
    the whitening the rounding needs switched off. A value truly off the lattice is not."""
    from rledctl.studies.identify import encoder_quantum

    delta = 2 * np.pi / 2**17
    counts = np.rint(np.cumsum(np.random.default_rng(3).normal(0, 8, 3000)))
    q = 0.3 + delta * counts
    assert encoder_quantum(q) == pytest.approx(delta, rel=1e-9)
    jittered = q.copy()
    jittered[[100, 1500, 2200]] += np.array([1.0, -2.0, 1.0]) * 5.6e-17
    assert encoder_quantum(jittered) == pytest.approx(delta, rel=1e-9)
    off = q.copy()
    off[1500] += 0.37 * delta
    assert encoder_quantum(off) == 0.0


def test_a_loop_whose_period_varies_is_read_at_its_stamps():
    """A 1 kHz loop whose period itself varies (each interval 1 ms ± 25 %, uniform: the stamps
    random-walk away from any uniform clock, as a real Franka Panda's log does — σ 0.19 ms on
    1 ms, 1074 of its 1 ms slots doubled and 456 empty): no clock fits the slots (the line's σ
    is many periods), q read at the stamps is smoother than one per equal period, and the log
    is interpolated at its stamps on the mean period's grid — q and the effort the true
    signals' at the grid times to linear interpolation's error. Read one per equal period
    they would be off by the stamps' drift (× q̇). Before: refused ("the stamps jitter σ =
    ... beyond 20 %")."""
    rng = np.random.default_rng(7)
    N = 4000
    stamps = 3.0 + np.concatenate([[0.0], np.cumsum(1e-3 * (1 + 0.25 * rng.uniform(-1, 1, N - 1)))])

    def signal(t):
        return np.column_stack([np.sin(4.4 * t), 0.5 * np.cos(2.9 * t + 1)])

    log = JointLog(t=stamps, q=signal(stamps), I=3 * signal(stamps), u=None,
                   joint_names=("a", "b"), source="<loop>")  # fmt: skip
    out = uniform_clock(log)
    clock = out.info["conditioning"]["clock"]
    assert clock["method"].startswith("interpolated at the stamps (no uniform clock fits"), clock
    assert out.uniform and out.N == N and out.t[0] == stamps[0]
    assert out.Ts == pytest.approx((stamps[-1] - stamps[0]) / (N - 1), rel=1e-12)
    assert clock["jitter_std_s"] == pytest.approx(0.25e-3 / math.sqrt(3), rel=0.05)
    # linear interpolation's error over ≤ 1.25 ms: ≤ ω²·h²/8 = 19.4 × 1.6e-6 / 8
    np.testing.assert_allclose(out.q, signal(out.t), rtol=0, atol=5e-6)
    np.testing.assert_allclose(out.I, 3 * signal(out.t), rtol=0, atol=1.5e-5)
    # what one sample per equal period would have been: off by the drift
    equal = signal(out.t) - log.q
    assert np.max(np.abs(equal)) > 100 * 5e-6


def test_a_late_velocity_channel_is_detected_and_corrected(plant):
    """The logged q̇ 150 ms behind q (and noisy): the cross-correlation finds 150 ± 1 ms on
    both joints, the corrected channel matches q̇ to its noise; a channel of the other joint
    is refused with its correlation."""
    p = plant
    rng = np.random.default_rng(5)
    lag = 0.150
    late = np.column_stack(
        [np.interp(p["t"] - lag, p["t"], p["v"][:, i]) for i in range(2)]
    ) + 0.002 * rng.standard_normal(p["v"].shape)
    lags, corr = velocity_lag(_log(p, v=late))
    np.testing.assert_allclose(lags, lag, atol=1e-3)
    assert np.all(corr > 0.95)
    fixed = condition_log(_log(p, v=late))
    inner = slice(200, -200)
    assert np.sqrt(np.mean((fixed.v - p["v"])[inner] ** 2)) < 0.005
    swapped = p["v"][:, ::-1].copy()
    with pytest.raises(ConfigError, match=r"joint 'joint\d': the velocity channel does not"):
        velocity_lag(_log(p, v=swapped))


def test_a_dead_effort_channel_is_left_out_and_its_motion_kept(plant):
    """Joint 2's effort 90 % exact zeros: its row is held at the nominal model (named, not
    scored), joint 1's row — whose columns carry joint 2's motion — matches the clean fit."""
    p = plant
    dead = p["I"].copy()
    dead[np.random.default_rng(6).random(dead.shape[0]) < 0.9, 1] = 0.0
    log = condition_log(_log(p, I=dead))
    assert log.dead == ("joint2",)
    ident = identify(log, p["robot"], p["actuators"], mechanics_only=True)
    clean = identify(_log(p), p["robot"], p["actuators"], mechanics_only=True)
    reg = p["regressor"]
    row1, row2 = reg.row_slices
    # the whole-arm fit shares parameters between the rows, so the clean fit's row 1 also
    # has joint 2's data: the dead log's row 1 agrees with it within its own σ
    z = (ident.alpha_ak[row1] - clean.alpha_ak[row1]) / ident.alpha_ak_std[row1]
    assert np.max(np.abs(z)) < 3.0, z
    nominal = reg.alpha_ak(p["robot"], p["actuators"].nominal())
    np.testing.assert_array_equal(ident.alpha_ak[row2], nominal[row2])
    assert ident.dead == ("joint2",) and any("joint2" in w for w in ident.warnings)
    check = identify(
        log,
        p["robot"],
        p["actuators"],
        mechanics_only=True,
        settings=IdentifySettings(holdout=0.25),
    ).holdout[0]
    assert np.isnan(check.current_rms[1]) and np.isfinite(check.current_rms[0])


def test_the_held_out_moving_end_is_predicted_at_the_noise_floor(plant):
    """The last 25 % held out of the fit: its moving samples predicted within 1.3× the
    noise floor (the fit's residual σ), reported in the JSON; the nominal model is far
    above it."""
    p = plant
    settings = IdentifySettings(holdout=0.25)
    ident = identify(_log(p), p["robot"], p["actuators"], mechanics_only=True, settings=settings)
    (check,) = ident.holdout
    assert check.moving.mean() > 0.5
    ratio = check.current_rms / check.noise_floor
    assert np.all(ratio < 1.3), ratio
    record = ident.to_dict()["holdout"][0]
    assert record["noise_floor_A"] == pytest.approx(check.noise_floor.tolist())
    nominal = dataclasses.replace(
        ident, alpha_ak=p["regressor"].alpha_ak(p["robot"], p["actuators"].nominal())
    )
    from rledctl.studies.identify import validate_identification

    worse = validate_identification(nominal, _log(p), p["regressor"], p["actuators"])
    assert np.all(worse.current_rms > 5 * check.noise_floor), worse.current_rms


# ------------------------------------------------------------------ structural zeros (item 2)


@pytest.fixture(scope="module")
def iiwa(tmp_path_factory):
    from rledctl.studies.sizing import init_robot

    tmp = tmp_path_factory.mktemp("iiwa")
    info = init_robot(IIWA, tmp)
    robot = load_robot(str(IIWA))
    return robot, load_actuators(info["actuators"], robot), derive_regressor(robot), tmp


def test_excites_criterion_ignores_the_iiwas_structurally_zero_column(iiwa):
    """tau1's `Izz[lbr_iiwa_link_2] + …` column is 1e-12 of the row's largest: found by the
    absolute rank test, and the criterion of a sinusoid is that of the arm's real blocks
    (1.8e5), not 3e13."""
    from rledctl.model.trajectory import Sinusoid
    from rledctl.studies.excite import identification_criterion
    from rledctl.studies.identify import structurally_zero_columns

    robot, actuators, reg, _ = iiwa
    zero = structurally_zero_columns(reg)
    assert [z.size for z in zero] == [1, 0, 0, 0, 0, 0, 0]
    name = reg.parameter_names[reg.row_slices[0]][zero[0][0]]
    assert name.startswith("tau1: Izz[lbr_iiwa_link_2]"), name
    n = robot.n
    traj = Sinusoid(
        offset=robot.q_reference, amplitude=np.full(n, 0.8), frequency=np.linspace(0.2, 0.5, n)
    )
    c = identification_criterion(reg, actuators, traj, np.linspace(0, 10, 512))
    assert c.condition_number < 1e7, (c.condition_number, c.weakest)
    assert c.blocks["mechanics lbr_iiwa_joint_1"] < 1e5, c.blocks


@pytest.mark.slow
def test_the_iiwas_structurally_zero_column_is_never_estimated(iiwa):
    """An independent 7-dof log (payload 3 kg off the flange axis, inertia ±30 %, motors
    ±20 %, friction, 17-bit, 10 mA, 1 kHz): the old code refused the log (or, where the
    column's RMS was 1.4e-11, wrote α̂ = −2.3e7); now the column is named structurally zero,
    α̂ is its nominal value, Π the nominal value ∓ (its size + the row's largest |α̂|: whatever
    the arm carries, since no torque tells it), and every other α̂ a number of the arm."""
    from rledctl.sim.scenario import scenario_for
    from rledctl.studies.identify_report import write_identification

    robot, actuators, reg, tmp = iiwa
    nom = Motors(
        *(np.asarray(getattr(actuators, k), float) for k in ("L0", "R0", "Ke0", "KN0", "J0"))
    )
    n = robot.n
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    true = Motors(
        nom.L * (1 + 0.2 * sign), nom.R * (1 - 0.2 * sign), nom.Ke * (1 + 0.1 * sign),
        nom.KN * (1 + 0.1 * sign), nom.J,
    )  # fmt: skip
    model = plant_model(str(IIWA), 1 + 0.3 * sign, (3.0, [0.1, 0.0, 0.1]))
    t, q, I, u, _ = simulate_log(
        model,
        true,
        plant_model(str(IIWA)),
        nom,
        MultiSine(robot.q_reference, np.full(n, 0.6), f0=0.25, seed=1),
        Ts=1e-3,
        duration=6.0,
        substeps=4,
        viscous=np.linspace(2.0, 0.5, n),
        coulomb=0.5,
        dither=2.0,
    )
    log = JointLog(t=t, q=q, I=I, u=u, joint_names=robot.joint_names, source="<iiwa>")
    ident = identify(log, robot, actuators, regressor=reg)
    (zero,) = ident.structurally_zero
    assert zero.startswith("tau1: Izz[lbr_iiwa_link_2]")
    k = reg.parameter_names.index(zero)
    nominal = reg.alpha_ak(robot, actuators.nominal())
    assert ident.alpha_ak[k] == nominal[k]
    lo, hi = ident.projection_box()
    row = reg.row_slices[0]
    half = 1.0 * abs(nominal[k]) + 1.0 * np.max(np.abs(ident.alpha_ak[row]))  # the row's scale
    assert lo[k] == pytest.approx(nominal[k] - half) and hi[k] == pytest.approx(nominal[k] + half)
    truth = reg.alpha_a(model, dataclasses.replace(actuators, J=true.J)) / reg.expand_rows(true.KN)
    assert np.max(np.abs(ident.alpha_ak)) < 10 * np.max(np.abs(truth))
    for name, what in (("L", true.L), ("R", true.R), ("Ke", true.Ke)):
        assert np.all(np.abs(getattr(ident, name) / what - 1) < 0.02), name
    scenario = scenario_for(str(IIWA), str(tmp / "kuka_iiwa_actuators.yaml"))
    write_identification(ident, tmp / "out", actuators, scenario=scenario, figures=False)
    record = json.loads((tmp / "out" / "identification.json").read_text())
    assert record["structurally_zero"] == [zero]
    assert [a["held_at_nominal"] for a in record["alpha_ak"]].count(True) == 1


# ------------------------------------------------------------------ a real arm's public log


TIAGO = Path(__file__).parent / "data" / "real" / "tiago"
#: the drives' signs (FIGAROH's TIAGo example: kmotor < 0 for arm_3 … arm_7)
TIAGO_SIGNS = (1.0, 1.0, 1.0, -1.0, -1.0, -1.0, -1.0, -1.0)
TIAGO_LIVE = ("torso_lift_joint", "arm_1_joint", "arm_2_joint", "arm_3_joint", "arm_4_joint")
#: FIGAROH 1.0.2 on this log (benchmarks/bench_real_log.py, docs/real_logs.md): held-out
#: normalised RMS in the fit's band on the held-out end's moving samples, per live joint
FIGAROH_NRMS = (0.237, 0.178, 0.091, 0.121, 0.129)


@pytest.fixture(scope="module")
def tiago():
    from rledctl.logs.joint_log import EffortSpec
    from rledctl.logs.readers import load_log
    from rledctl.sim.scenario import load_scenario

    scenario = load_scenario(TIAGO / "tiago.yaml")
    robot = scenario.build_robot()
    actuators = load_actuators(scenario.base_dir / scenario.spec.actuators, robot)
    effort = EffortSpec("current", TIAGO_SIGNS)
    log = load_log(TIAGO / "dynamic.csv", robot, actuators, effort=effort, mechanics_only=True)
    return robot, actuators, log


def test_the_tiago_log_loads_and_its_defects_are_measured(tiago):
    """FIGAROH's TIAGo log (tests/data/real/tiago): 6800 samples at 100 Hz, the robot's eight
    joints by name, the torso prismatic; the conditioning finds the stamps' jitter (σ 0.41 ms
    on 10 ms, back on the clock's slots), the velocity channel 157–193 ms late, the three dead
    wrist channels (88–90 % zeros)."""
    robot, actuators, log = tiago
    assert log.N == 6800 and log.uniform and log.Ts == pytest.approx(0.01, rel=1e-3)
    assert robot.joint_names == ("torso_lift_joint", *(f"arm_{k}_joint" for k in range(1, 8)))
    assert robot.joint_types[0] == "prismatic"
    record = log.info["conditioning"]
    clock = record["clock"]
    assert clock["method"] == "samples on the clock's slots", clock
    assert 0.3e-3 < clock["jitter_std_s"] < 0.5e-3 and 1.5e-3 < clock["jitter_max_s"] < 2.5e-3
    assert clock["period_s"] == pytest.approx(0.01, rel=1e-3) and clock["missing_slots"] == 0
    lags = np.array(list(record["velocity_lag_s"].values()))
    assert np.all((lags > 0.15) & (lags < 0.20)), lags
    assert min(record["velocity_correlation"].values()) > 0.95
    assert log.dead == ("arm_5_joint", "arm_6_joint", "arm_7_joint")
    share = np.mean(log.I == 0.0, axis=0)
    assert np.all((share[5:] > 0.85) & (share[5:] < 0.92)) and np.all(share[:5] < 0.01), share


def test_the_effort_white_level_is_a_noise_floor(tiago):
    """effort_white_level: on a slow signal plus white noise of known density the median
    Welch level above the band is the density (±10 %); on the TIAGo log the live channels'
    white part carries 2–15 % of the filtered effort's RMS into a 2.24 Hz band (the floor of
    docs/real_logs.md), the dead ones NaN."""
    from rledctl.logs.conditioning import effort_white_level

    robot, _, log = tiago
    rng = np.random.default_rng(0)
    fs, N, density = 100.0, 20000, 3e-4  # A²/Hz one-sided: σ² = density · fs/2
    t = np.arange(N) / fs
    slow = np.column_stack([np.sin(2 * np.pi * 0.3 * t), 2 * np.cos(2 * np.pi * 0.7 * t)])
    noisy = slow + math.sqrt(density * fs / 2) * rng.standard_normal((N, 2))
    synth = JointLog(t=t, q=slow, I=noisy, u=None, joint_names=("a", "b"))
    np.testing.assert_allclose(effort_white_level(synth, 5.0), density, rtol=0.1)
    level = effort_white_level(log, 5.0)
    assert np.all(np.isnan(level[5:])) and np.all(level[:5] > 0)
    floor = np.sqrt(level[:5] * 2.24)
    ratio = floor / np.std(log.I[:, :5], axis=0)
    assert np.all((ratio > 0.02) & (ratio < 0.15)), ratio
    with pytest.raises(ConfigError, match="no band above 60 Hz"):
        effort_white_level(log, 60.0)


def test_identify_on_the_tiago_log_predicts_its_held_out_end_as_well_as_figaroh(tiago):
    """From the log's position, velocity and effort (no voltage), the last 20 % held out, the
    drives' current offsets fitted (effort_offset): rledctl's held-out normalised RMS on the
    moving samples is at most FIGAROH's on every live joint (FIGAROH 1.0.2, with its offset
    columns, on the same conditioned, filtered data and samples: bench_real_log.py; from
    position + effort alone: docs/real_logs.md). Measured with the
    whole-arm base-parameter fit: 0.121 / 0.171 / 0.084 / 0.075 / 0.111 against FIGAROH's
    0.237 / 0.178 / 0.091 / 0.121 / 0.129. Without the offset 0.164 / 0.194 / 0.083 / 0.077
    / 0.107 (arm_1 above FIGAROH's; 0.174 while the Coulomb smoothing's search looked at the
    held-out end: test_the_held_out_end_is_not_looked_at_by_the_fit); the per-row fit: 0.32 /
    0.36 / 0.33 / 0.43 / 0.42."""
    robot, actuators, log = tiago
    settings = IdentifySettings(holdout=0.2, effort_offset=True)
    ident = identify(log, robot, actuators, mechanics_only=True, settings=settings)
    (held,) = ident.holdout
    assert held.moving.sum() > 100
    nrms = held.normalised_rms[:5]
    assert np.all(np.isnan(held.current_rms[5:]))
    assert np.all(nrms <= np.array(FIGAROH_NRMS)), nrms
    # an offset per row (the torso's too: its mass column is q̈ + g, not a constant, so the
    # lift's counterbalance is now the offset's), zero on the dead rows
    assert [t.size for t in ident.extra_terms] == [1] * 8
    assert all(t[0] == 0.0 for t in ident.extra_terms[5:])


def test_the_tiago_log_end_to_end_and_its_refusals(tiago, tmp_path, capsys):
    """`rledctl identify LOG tiago.yaml --mechanics-only --effort current*signs --holdout 0.2`
    writes the identification (the dead wrist rows held at the nominal model, named; the
    held-out end scored on the five live joints); the same log with a defect is refused in one
    line with nothing written: the drives' signs undeclared (arm_3 at −0.85× the nominal
    model), a velocity channel of another joint, stamps jittering 30 % of the period,
    positions in degrees."""
    from rledctl.cli.main import main

    scenario = str(TIAGO / "tiago.yaml")
    signs = "current*" + ",".join(f"{s:g}" for s in TIAGO_SIGNS)
    out = tmp_path / "ident"
    base = ["identify", "--mechanics-only", "--holdout", "0.2", "--no-figures"]
    assert main([*base, scenario, "--log", str(TIAGO / "dynamic.csv"), "--effort", signs,
                 "--out", str(out), "--json"]) == 0  # fmt: skip
    printed = json.loads(capsys.readouterr().out)
    (held,) = printed["holdout"]
    assert [x is not None and np.isfinite(x) for x in held["normalised_rms"]] == [True] * 5 + [
        False
    ] * 3
    assert sum("dead" in w for w in printed["warnings"]) == 3
    record = json.loads((out / "identification.json").read_text())
    assert record["mechanics_only"] and record["dead_effort_channels"] == list(tiago[2].dead)

    header, *rows = (TIAGO / "dynamic.csv").read_text().splitlines()
    names = header.split(",")
    data = np.array([[float(x) for x in r.split(",")] for r in rows])
    col = {c: k for k, c in enumerate(names)}

    def variant(name, edit):
        d = data.copy()
        edit(d)
        path = tmp_path / f"{name}.csv"
        np.savetxt(path, d, delimiter=",", header=header, comments="", fmt="%.9g")
        return path

    rng = np.random.default_rng(3)
    cases = {
        "unsigned": (TIAGO / "dynamic.csv", "current", r"joint 'arm_3_joint': .*-0\.8\d+× .*sign"),
        "swapped": (
            variant("swapped", lambda d: d.__setitem__(
                (slice(None), col["qd_arm_2_joint"]), data[:, col["qd_arm_4_joint"]])),
            signs,
            r"joint 'arm_2_joint': the velocity channel does not follow",
        ),
        "jitter": (
            variant("jitter", lambda d: d.__setitem__(
                (slice(None), 0), np.sort(d[:, 0] + 3e-3 * rng.standard_normal(len(d))))),
            signs,
            r"the stamps jitter σ = \d\.\d+ ms .*beyond 20%",
        ),
        "degrees": (
            variant("degrees", lambda d: d.__setitem__(
                (slice(None), col["q_arm_2_joint"]), np.degrees(data[:, col["q_arm_2_joint"]]))),
            signs,
            r"joint 'arm_2_joint': q spans .*degrees\?",
        ),
    }  # fmt: skip
    for name, (path, effort, message) in cases.items():
        bad = tmp_path / f"out_{name}"
        assert (
            main([*base, scenario, "--log", str(path), "--effort", effort, "--out", str(bad)]) == 2
        )
        err = capsys.readouterr().err.strip().splitlines()
        err = [e for e in err if not e.startswith("rledctl: note:")]
        assert len(err) == 1 and re.search(message, err[0]), (name, err)
        assert not bad.exists(), name


# ------------------------------------------------------------------ a second real arm: TX40


TX40 = Path(__file__).parent / "data" / "real" / "tx40"
TX40_WRIST = (("joint_5", "joint_6"),)  # motor 6 turns with joints 5 and 6 (make_log.py)
#: FIGAROH 1.0.2 on this log with its TX40 example's coupled-wrist columns (Iam6, fvm6, fsm6;
#: benchmarks/bench_real_log.py tx40): held-out normalised RMS in the fit's band, per joint
FIGAROH_TX40_NRMS = (0.0687, 0.0633, 0.0978, 0.0891, 0.2896, 0.1690)


@pytest.fixture(scope="module")
def tx40():
    from rledctl.logs.joint_log import EffortSpec
    from rledctl.logs.readers import load_log
    from rledctl.sim.scenario import load_scenario

    scenario = load_scenario(TX40 / "tx40.yaml")
    robot = scenario.build_robot()
    actuators = load_actuators(scenario.base_dir / scenario.spec.actuators, robot)
    log = load_log(
        TX40 / "dynamic.csv", robot, actuators, effort=EffortSpec("torque"), mechanics_only=True
    )
    return robot, actuators, log


def test_the_tx40_log_loads_as_a_1khz_torque_log(tx40):
    """FIGAROH's Stäubli TX40 log (tests/data/real/tx40): 7801 samples on a uniform 1 kHz
    clock, the URDF's six revolute joints by name, no velocity channel (q̇ from q), no dead
    channel; the joint torques [N·m] in the current domain of K_N0 = the gear ratios (Kt 1),
    the wrist's coupled motor already resolved into joint torques (τ = Rᵀτ_m)."""
    robot, actuators, log = tx40
    assert log.N == 7801 and log.uniform and log.Ts == pytest.approx(1e-3, rel=1e-9)
    assert robot.joint_names == tuple(f"joint_{k}" for k in range(1, 7))
    assert set(robot.joint_types) == {"revolute"} and log.v is None and log.dead == ()
    np.testing.assert_allclose(actuators.KN0, [32, 32, 45, 48, 45, 32])
    raw = np.loadtxt(TX40 / "dynamic.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(log.I * actuators.KN0, raw[:, 7:], rtol=0, atol=1e-9)
    # the joints move over the first 7.5 s, then rest: peak |q̇| 5 rad/s (joint 1's limit)
    v = np.gradient(log.q, log.Ts, axis=0)
    assert 4.5 < np.max(np.abs(v[:, 0])) < 5.5 and np.max(np.abs(v[log.t > 7.6])) < 0.05


def test_coupled_drives_name_joints_of_the_robot():
    """IdentifySettings.coupled: pairs of the robot's joints, each joint in one pair."""
    names = ("a", "b", "c")
    assert IdentifySettings(coupled=(("a", "c"),)).coupling_columns(names) == {0: 2, 2: 0}
    with pytest.raises(ConfigError, match="coupled joint 'd' is not one of a, b, c"):
        IdentifySettings(coupled=(("a", "d"),)).coupling_columns(names)
    with pytest.raises(ConfigError, match="in two coupled pairs"):
        IdentifySettings(coupled=(("a", "b"), ("b", "c"))).coupling_columns(names)
    with pytest.raises(ConfigError, match="pairs of joints"):
        IdentifySettings(coupled=(("a", "a"),))
    # the transmission's ratio: s = c·q̇_a + q̇_b (1 when not given)
    assert IdentifySettings(coupled=(("c", "a", -2.0),)).coupled_drives(names) == ((2, 0, -2.0),)
    assert IdentifySettings(coupled=(("a", "b"),)).coupled_drives(names) == ((0, 1, 1.0),)
    with pytest.raises(ConfigError, match="the ratio must be a number ≠ 0"):
        IdentifySettings(coupled=(("a", "b", 0.0),))
    with pytest.raises(ConfigError, match=r"coulomb_separation must be in \[0, 1\)"):
        IdentifySettings(coulomb_separation=1.0)
    with pytest.raises(ConfigError, match="static_friction_ratio must be a number >= 1"):
        IdentifySettings(static_friction=True, static_friction_ratio=0.5)
    with pytest.raises(ConfigError, match="static_friction_significance must be a number >= 0"):
        IdentifySettings(static_friction_significance=float("nan"))


def test_identify_on_the_tx40_log_predicts_its_arm_as_well_as_figaroh(tx40):
    """From position + joint torque alone, the last 20 % held out, the drives' offsets fitted
    and the wrist declared coupled (motor 6 turns with joints 5 and 6, its coefficients one
    set shared by both rows), as on the TIAGo log: rledctl's held-out normalised RMS on the
    moving samples is at most FIGAROH's on joints 1–4 and 6 (measured 0.065 / 0.059 / 0.078 /
    0.082 / 0.163 against 0.069 / 0.063 / 0.098 / 0.089 / 0.169) and within 1.5 % on joint 5
    (0.2927 against 0.2896; 0.2935 with a coefficient set per row), a documented miss
    (docs/real_logs.md: its Coulomb smoothing ε5, chosen on the fitted samples, holds it).
    Joint 6's Coulomb column, of one sign with the coupled motor's on 98.6 % of the samples,
    keeps its floor ε (IdentifySettings.coulomb_separation): the search had made it
    tanh(q̇_6/1.1 rad/s) and joint 6 0.208, 23 % above FIGAROH's."""
    robot, actuators, log = tx40
    settings = IdentifySettings(holdout=0.2, coupled=TX40_WRIST, effort_offset=True)
    ident = identify(log, robot, actuators, mechanics_only=True, settings=settings)
    (held,) = ident.holdout
    assert held.moving.sum() > 100
    nrms = held.normalised_rms
    figaroh = np.array(FIGAROH_TX40_NRMS)
    assert np.all(nrms[[0, 1, 2, 3, 5]] <= figaroh[[0, 1, 2, 3, 5]]), nrms
    assert nrms[4] <= 1.015 * figaroh[4], nrms
    eps = ident.cutoffs["coulomb_smoothing"]
    assert eps[5] == settings.coulomb_smoothing and eps[4] > 10 * settings.coulomb_smoothing
    assert [t.size for t in ident.extra_terms] == [1, 1, 1, 1, 4, 4]
    record = ident.to_dict()["extra_terms"]
    assert list(record) == list(robot.joint_names) and len(record["joint_5"]) == 4
    # a column sharp at the reversal beside the smooth one (static_friction, off by default):
    # at most FIGAROH's on every joint, joint 5 too (measured 0.060 / 0.036 / 0.083 / 0.071 /
    # 0.285 / 0.160), the sharp column on joints 1–5 (joint 6 keeps its floor ε)
    sharp = identify(log, robot, actuators, mechanics_only=True,
                     settings=dataclasses.replace(settings, static_friction=True))  # fmt: skip
    assert np.all(sharp.holdout[0].normalised_rms <= figaroh), sharp.holdout[0].normalised_rms
    assert np.flatnonzero(sharp.cutoffs["static_friction_smoothing"]).tolist() == [0, 1, 2, 3, 4]
    assert [t.size for t in sharp.extra_terms] == [2, 2, 2, 2, 5, 4]


def test_the_static_friction_column_from_the_command_line(tx40, tmp_path, capsys):
    """`rledctl identify … --static-friction` is the Python API's static_friction: the same
    held-out scores to round-off, the sharp columns' ε recorded in identification.json."""
    from rledctl.cli.main import main

    robot, actuators, log = tx40
    settings = IdentifySettings(holdout=0.2, coupled=TX40_WRIST, effort_offset=True,
                                static_friction=True)  # fmt: skip
    ident = identify(log, robot, actuators, mechanics_only=True, settings=settings)
    out = tmp_path / "ident"
    assert main(["identify", str(TX40 / "tx40.yaml"), "--log", str(TX40 / "dynamic.csv"),
                 "--mechanics-only", "--effort", "torque", "--holdout", "0.2", "--effort-offset",
                 "--coupled", "joint_5,joint_6", "--static-friction", "--no-figures",
                 "--out", str(out), "--json"]) == 0  # fmt: skip
    (held,) = json.loads(capsys.readouterr().out)["holdout"]
    np.testing.assert_allclose(held["normalised_rms"], ident.holdout[0].normalised_rms,
                               rtol=1e-9)  # fmt: skip
    record = json.loads((out / "identification.json").read_text())
    static = record["cutoffs_Hz"]["static_friction_smoothing"]
    assert static == ident.cutoffs["static_friction_smoothing"] and static[0] > 0 == static[5]


def test_the_tx40_coupled_motor_is_one_set_of_coefficients_shared_by_both_rows(tx40):
    """Motor 6 turns at q̇_5 + q̇_6 and τ = Rᵀτ_m puts its torque on rows 5 and 6 alike (the
    ratio R_65/R_66 = 1): the whole-arm fit estimates its inertia, viscous and Coulomb once
    (FIGAROH's Iam6, fvm6, fsm6), named in the record with their σ, in the fit's covariance,
    and both rows' extra columns carry exactly k̂_i·e/K_N0,i of those three numbers; the per-row
    fit gives each row its own (two viscous differing by > 1 %). The shared viscous and
    Coulomb (k̂_i·e) are within 2σ of each row's own in the per-row fit, and all three, in the
    log's torque (k̂_6·e: joint 6 is the motor's own), within 2σ of what FIGAROH's TX40
    example declares for the coupled motor (Iam6 0.0096 kg·m², fvm6 0.62 N·m·s/rad, fsm6
    1.95 N·m; measured 0.0094, 0.59, 1.86, σ 0.0023, 0.12, 0.43)."""
    robot, actuators, log = tx40
    settings = IdentifySettings(holdout=0.2, coupled=TX40_WRIST, effort_offset=True)
    ident = identify(log, robot, actuators, mechanics_only=True, settings=settings)
    fit = ident.base_fit
    names = (
        "coupled_inertia[joint_5,joint_6]",
        "coupled_viscous[joint_5,joint_6]",
        "coupled_coulomb[joint_5,joint_6]",
    )
    assert fit.shared_names == names and fit.shared.shape == (3,)
    r, n = fit.beta.size, robot.n
    assert fit.covariance.shape == (r + 3 * n + 3, r + 3 * n + 3)
    e, sd = fit.shared, fit.shared_std
    assert np.all(e > 0) and np.all((sd > 0) & (sd < 0.5 * e)), (e, sd)
    KN0 = np.asarray(actuators.KN0, float)
    for i in (4, 5):
        np.testing.assert_allclose(ident.extra_terms[i][:3], fit.gain[i] * e / KN0[i], rtol=1e-12)
    record = ident.to_dict()["base_parameters"]["shared_parameters"]
    assert [p["name"] for p in record] == list(names)
    assert [p["unit"] for p in record] == ["kg·m²", "N·m·s/rad", "N·m"]
    # the per-row fit: each row its own coefficients of the same motor, in the torque domain
    per_row = identify(
        log,
        robot,
        actuators,
        mechanics_only=True,
        settings=dataclasses.replace(settings, whole_arm=False),
    )
    five, six = (per_row.extra_terms[i][:3] * KN0[i] for i in (4, 5))
    assert abs(five[1] / six[1] - 1) > 0.01, (five, six)
    for i, own in ((4, five), (5, six)):  # in the log's torque: k̂_i·e
        assert np.all(np.abs(fit.gain[i] * e[1:] - own[1:]) < 2 * fit.gain[i] * sd[1:]), (e, own)
    logged = fit.gain[5] * e
    assert np.all(np.abs(logged - [0.0096, 0.62, 1.95]) < 2 * fit.gain[5] * sd), (logged, sd)


@pytest.mark.slow  # two whole identifications of the log (~2–4 s)
def test_the_one_standard_error_rule_smooths_the_coulomb_columns_the_data_cannot_tell(tx40):
    """IdentifySettings.coulomb_smoothing_se = 1 (not the default): each searched ε moves up
    from the fitted samples' minimiser to the smoothest within one standard error of its
    residual, never down, the unsearched joint 6 at its floor; on the TX40 ε5 goes from 0.026
    to 0.071 rad/s and joint 5's held-out score under FIGAROH's (0.2867 against 0.2896, every
    joint then at most FIGAROH's), measured so the choice of the default can be judged
    (docs/real_logs.md: it widens the intervals on simulated logs with a sharp friction)."""
    robot, actuators, log = tx40
    settings = IdentifySettings(holdout=0.2, coupled=TX40_WRIST, effort_offset=True)
    plain = identify(log, robot, actuators, mechanics_only=True, settings=settings)
    rule = identify(
        log,
        robot,
        actuators,
        mechanics_only=True,
        settings=dataclasses.replace(settings, coulomb_smoothing_se=1.0),
    )
    eps0 = np.array(plain.cutoffs["coulomb_smoothing"])
    eps1 = np.array(rule.cutoffs["coulomb_smoothing"])
    assert np.all(eps1 >= eps0 * (1 - 1e-9)), (eps0, eps1)
    assert eps1[5] == eps0[5] == settings.coulomb_smoothing
    assert 2 * eps0[4] < eps1[4] < 0.2, (eps0, eps1)
    assert plain.holdout[0].normalised_rms[4] > FIGAROH_TX40_NRMS[4]
    assert np.all(rule.holdout[0].normalised_rms <= np.array(FIGAROH_TX40_NRMS)), rule.holdout


@pytest.mark.slow  # two identifications with the SDP (~4–6 s)
def test_the_consistent_estimate_predicts_both_real_logs_as_well_as_figaroh(tiago, tx40):
    """The physically consistent estimate (pseudo-inertia ⪰ 0, the SDP of
    identify_consistent) on both real logs, the TX40's coupled motor one set of variables of
    rows 5 and 6 there too: held-out normalised RMS at most FIGAROH's on every live joint —
    joint 5 included, where the free whole-arm fit misses by 1.07 % (measured TIAGo 0.126 /
    0.154 / 0.088 / 0.073 / 0.107, TX40 0.060 / 0.062 / 0.074 / 0.078 / 0.285 / 0.155) —
    and both wrist rows' motor terms k̂_i·e/K_N0,i of the solve's one e."""
    for (robot, actuators, log), settings, figaroh, live in (
        (tiago, IdentifySettings(holdout=0.2, effort_offset=True), FIGAROH_NRMS, slice(0, 5)),
        (
            tx40,
            IdentifySettings(holdout=0.2, coupled=TX40_WRIST, effort_offset=True),
            FIGAROH_TX40_NRMS,
            slice(0, 6),
        ),
    ):
        ident = identify(
            log, robot, actuators, mechanics_only=True, settings=settings, consistent=True
        )
        assert ident.consistent["status"] == "optimal"
        nrms = ident.holdout[0].normalised_rms[live]
        assert np.all(nrms <= np.array(figaroh)), (robot.name, nrms)
    e = np.asarray(ident.consistent["shared"])
    assert e.shape == (3,) and np.all(e > 0), e
    KN0 = np.asarray(actuators.KN0, float)
    gain = np.asarray(ident.consistent["torque_constant_ratio"])
    for i in (4, 5):
        np.testing.assert_allclose(ident.extra_terms[i][:3], gain[i] * e / KN0[i], rtol=1e-12)


@pytest.mark.slow  # a second whole identification of the log (~2 s)
def test_the_tx40_wrist_needs_its_coupled_motor(tx40):
    """Without the coupled drive the wrist rows cannot be predicted: held-out normalised RMS
    above 1 on joint 5 (2.3: motor 6's friction, up to 7 N·m at q̇_5 + q̇_6, is missing from
    row 5) and above 3× FIGAROH's on joint 6, while joints 1–4 stay within 10 % of the
    coupled fit's (the coupling is the wrist's, not the arm's)."""
    robot, actuators, log = tx40
    plain = identify(
        log, robot, actuators, mechanics_only=True, settings=IdentifySettings(holdout=0.2)
    ).holdout[0]
    coupled = identify(
        log,
        robot,
        actuators,
        mechanics_only=True,
        settings=IdentifySettings(holdout=0.2, coupled=TX40_WRIST),
    ).holdout[0]
    assert plain.normalised_rms[4] > 1.0 and plain.normalised_rms[5] > 3 * FIGAROH_TX40_NRMS[5]
    assert np.all(coupled.normalised_rms[4:] < 0.5 * plain.normalised_rms[4:])
    np.testing.assert_allclose(coupled.normalised_rms[:4], plain.normalised_rms[:4], rtol=0.1)


@pytest.mark.slow  # two whole identifications of the log (~2–4 s)
def test_the_held_out_end_is_not_looked_at_by_the_fit(tx40):
    """identify with a held-out end: changing the logged effort there (× 1.5, as a different
    load would) leaves what is fitted unchanged — the Coulomb smoothing chosen per joint and
    α̂ (to the zero-phase filters' tails across the guard) — while its score changes. (The
    Coulomb smoothing's search once minimised the residual over the whole log, the held-out
    end included: on the TIAGo log it chose ε = 0.0115 rad/s for arm_1 instead of 0.0026,
    and the held-out score of 0.174 became 0.194 once it no longer looked.)"""
    robot, actuators, log = tx40
    settings = IdentifySettings(holdout=0.2, coupled=TX40_WRIST)
    ident = identify(log, robot, actuators, mechanics_only=True, settings=settings)
    start = ident.holdout[0].t[0]
    other = dataclasses.replace(log, I=np.where((log.t >= start)[:, None], 1.5 * log.I, log.I))
    changed = identify(other, robot, actuators, mechanics_only=True, settings=settings)
    np.testing.assert_allclose(
        changed.cutoffs["coulomb_smoothing"], ident.cutoffs["coulomb_smoothing"], rtol=1e-3
    )
    scale = np.max(np.abs(ident.alpha_ak))
    assert np.max(np.abs(changed.alpha_ak - ident.alpha_ak)) < 1e-3 * scale
    assert np.all(changed.holdout[0].current_rms > 1.5 * ident.holdout[0].current_rms)
