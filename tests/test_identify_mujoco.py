"""Identification on an arm simulated by MuJoCo itself (issue 30): a plant rledctl did not write.

The plant is tests/data/mjcf/ur5_motors.xml (a 2.3 kg payload) or dm_control's Kinova Jaco
(mesh inertias, armature 4 / 2 kg·m²; 1.5 kg) compiled and integrated by MuJoCo
(tests/mujoco_plant.py: RK4 at 0.25 ms, constraints off), the payload welded at the flange
off its axis (its own pose, centre of mass and rotated principal inertia), joint
damping (MuJoCo's viscous b·q̇) and a Coulomb friction c·tanh(q̇/0.02) added to MuJoCo's
passive force at every RK4 stage — the form of rledctl's friction columns. A PD +
feed-forward torque law of the helper's own (MuJoCo's ``mj_rne`` on the file without the
payload) drives it at 1 kHz on a multi-sine, torque held over the sample; the log is q
rounded to a 17-bit encoder and the effort as a current τ/K_N0 with 10 mA of white noise,
written by rledctl's CSV writer and read back mechanics-only (no voltage columns; the
electrics from the actuator file ``rledctl init`` writes from the MJCF).

The truth is computed from MuJoCo's compiled model (``body_mass``, ``body_inertia`` and the
poses of ``body_ipos``/``body_iquat``; :func:`mujoco_plant.joint_body_parameters`), not from
rledctl's loader, and mapped to α_ak by rledctl's combination matrix E — which the fast test
holds against MuJoCo's ``mj_inverse`` to round-off.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import DATA

mujoco = pytest.importorskip("mujoco")

import mujoco_plant as mp  # noqa: E402  (needs mujoco)
from independent_plant import MultiSine  # noqa: E402  (the same multi-sine as that plant)

from rledctl import load_robot  # noqa: E402
from rledctl.logs.joint_log import JointLog, write_log_csv  # noqa: E402
from rledctl.logs.readers import load_log  # noqa: E402
from rledctl.model.actuators import load_actuators  # noqa: E402
from rledctl.studies.identify import (  # noqa: E402
    IdentifySettings,
    identify,
    validate_identification,
)
from rledctl.studies.sizing import init_robot  # noqa: E402
from rledctl.symbolic.regressor import derive_regressor, full_parameters  # noqa: E402

ARM = DATA / "mjcf" / "ur5_motors.xml"


def _jaco_path():
    """dm_control's Kinova Jaco (a dev dependency; mesh inertias), without importing it."""
    import importlib.util

    spec = importlib.util.find_spec("dm_control")
    assert spec is not None and spec.origin, "dm_control (the dev extra) is not installed"
    return Path(spec.origin).parent / "third_party" / "kinova" / "jaco_arm.xml"


#: per arm: the file, its joints, the plant's viscous [N·m·s/rad] (MuJoCo's joint damping) and
#: Coulomb [N·m] friction, the multi-sine's peak [rad], and the payload: its frame off the
#: flange's axis and turned, its centre of mass further off, principal inertia about turned
#: axes (the UR5: 2.3 kg on its tool flange; the Jaco: 1.5 kg on b_6, whose own mass is 1e-9)
ARMS = {
    "ur5": {
        "path": ARM,
        "joints": (
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint",
        ),
        "viscous": [1.6, 1.3, 0.9, 0.35, 0.3, 0.2],
        "coulomb": [2.0, 1.8, 1.2, 0.5, 0.45, 0.3],
        "amplitude": 0.6,
        "viscous_rtol": 0.08,
        "payload": {
            "parent": "tool_flange",
            "pos": [0.07, -0.05, 0.06],
            "quat": [0.9, 0.1, -0.3, 0.2],
            "mass": 2.3,
            "com": [0.02, 0.015, -0.01],
            "diaginertia": [0.006, 0.009, 0.013],
            "iquat": [0.8, 0.3, 0.2, -0.1],
        },
    },
    "jaco": {
        "path": None,  # _jaco_path()
        "joints": tuple(f"joint_{k}" for k in range(1, 7)),
        "viscous": [1.2, 1.4, 0.8, 0.3, 0.35, 0.25],
        "coulomb": [1.5, 1.6, 1.0, 0.4, 0.35, 0.3],
        "amplitude": 0.6,
        "viscous_rtol": 0.3,
        "payload": {
            "parent": "b_6",
            "pos": [0.05, -0.06, -0.08],
            "quat": [0.7, -0.2, 0.4, 0.1],
            "mass": 1.5,
            "com": [-0.015, 0.02, 0.01],
            "diaginertia": [0.004, 0.005, 0.007],
            "iquat": [0.6, 0.1, -0.5, 0.3],
        },
    },
}


def _texts(spec, payload=None) -> tuple[str, str]:
    """(the plant's MJCF text: the file with the arm's damping and ``payload`` (default the
    arm's), the nominal text: the file as it is), with the file's mesh directory and includes
    made absolute so that MuJoCo compiles them from a string."""
    path = spec["path"] or _jaco_path()
    text = path.read_text()
    where = str(path.parent)
    text = re.sub(r'meshdir="([^"]*)"', lambda m: f'meshdir="{where}/{m.group(1)}"', text)
    text = re.sub(
        r'<include file="([^"]*)"', lambda m: f'<include file="{where}/{m.group(1)}"', text
    )
    damping = dict(zip(spec["joints"], spec["viscous"], strict=True))
    plant = mp.with_payload(mp.with_joint_damping(text, damping), **(payload or spec["payload"]))
    return plant, text


@pytest.fixture(scope="module", params=list(ARMS))
def arm(request, tmp_path_factory):
    """rledctl's nominal arm (the file without the payload), its actuators from ``init``,
    its regressor, the MuJoCo plant and nominal models, and the plant's α_ak truth."""
    spec = ARMS[request.param]
    path = spec["path"] or _jaco_path()
    out = tmp_path_factory.mktemp(f"mujoco_{request.param}")
    robot = load_robot(path)
    assert robot.joint_names == spec["joints"]
    actuators = load_actuators(init_robot(path, out)["actuators"], robot)
    reg = derive_regressor(robot)
    plant_text, nominal_text = _texts(spec)
    plant, nominal = mp.compile_model(plant_text), mp.compile_model(nominal_text)
    return {
        "name": request.param,
        "spec": spec,
        "robot": robot,
        "actuators": actuators,
        "reg": reg,
        "plant": plant,
        "plant_text": plant_text,
        "nominal": nominal,
        "truth": _truth(plant, reg, actuators),
        "viscous": np.array(spec["viscous"], float),
        "coulomb": np.array(spec["coulomb"], float),
        "dir": out,
    }


def _truth(plant, reg, actuators) -> np.ndarray:
    """α_ak of the MuJoCo plant: E·[π; J] (π from MuJoCo's compiled bodies, J its armature)
    over the torque constants the log's currents are divided by (K_N0)."""
    names, pi = mp.joint_body_parameters(plant)
    assert tuple(names) == tuple(reg.robot.joint_names)
    theta = np.concatenate([pi.ravel(), plant.dof_armature])
    return reg.combination @ theta / reg.expand_rows(actuators.KN0)


def test_mujocos_torque_is_rledctls_regressor_times_the_truth(arm, tmp_path):
    """The model agreement identification relies on: at random states MuJoCo's ``mj_inverse``
    on the payload-carrying plant (armature, damping) is K_N0·Φa(q, q̇, q̈)·α_ak(truth) + b·q̇
    to round-off (measured 5e-15 relative); the truth's last body gains the payload's mass and
    first moment (closed form from its pose); rledctl's loader of the same file gives the
    truth's π (measured 9e-16)."""
    plant, reg, act = arm["plant"], arm["reg"], arm["actuators"]
    alpha_a = arm["truth"] * reg.expand_rows(act.KN0)
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(20):
        q, v, a = (rng.uniform(-2, 2, 6) for _ in range(3))
        tau = mp.inverse_dynamics(plant, q, v, a)
        model = reg.phi_a(q, v, a) @ alpha_a + arm["viscous"] * v
        worst = max(worst, float(np.max(np.abs(model - tau)) / np.max(np.abs(tau))))
    assert worst < 1e-12, worst
    # the truth carries the payload: the last joint body's mass and first moment grow by the
    # payload's m and m·c (its frame's pose, then its centre of mass, closed form)
    _, with_it = mp.joint_body_parameters(plant)
    _, without = mp.joint_body_parameters(arm["nominal"])
    payload = arm["spec"]["payload"]
    assert with_it[-1, 0] - without[-1, 0] == pytest.approx(payload["mass"], rel=1e-12)
    d = mujoco.MjData(plant)
    mujoco.mj_kinematics(plant, d)
    parent = mujoco.mj_name2id(plant, mujoco.mjtObj.mjOBJ_BODY, payload["parent"])
    last = plant.jnt_bodyid[-1]
    w, x, y, z = np.asarray(payload["quat"], float) / np.linalg.norm(payload["quat"])
    R_q = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    R_p, R_l = (d.xmat[b].reshape(3, 3) for b in (parent, last))
    com = R_l.T @ (d.xpos[parent] - d.xpos[last] + R_p @ (payload["pos"] + R_q @ payload["com"]))
    np.testing.assert_allclose(
        with_it[-1, 1:4] - without[-1, 1:4], payload["mass"] * com, rtol=0, atol=1e-12
    )
    # rledctl's own loader of the plant's file: the same [π; J] as MuJoCo's compiled bodies
    path = tmp_path / "payload.xml"
    path.write_text(arm["plant_text"])
    _, pi = mp.joint_body_parameters(plant)
    loaded = full_parameters(load_robot(path).model, plant.dof_armature)
    np.testing.assert_allclose(loaded[:60], pi.ravel(), rtol=0, atol=1e-13)


def _log(arm, seed, trajectory_seed, duration=8.0, trajectory=None) -> JointLog:
    """A MuJoCo log (module docstring) through rledctl's CSV writer and reader, on the
    multi-sine of ``trajectory_seed`` or on ``trajectory`` ((q_d, q̇_d, q̈_d) of t)."""
    robot = arm["robot"]
    amplitude = np.full(robot.n, arm["spec"]["amplitude"])
    traj = trajectory or MultiSine(robot.q_reference, amplitude, f0=0.25, seed=trajectory_seed)
    t, q, current, _, _ = mp.simulate_log(
        arm["plant"],
        arm["nominal"],
        traj,
        arm["actuators"].KN0,
        arm["coulomb"],
        duration=duration,
        seed=seed,
    )
    path = arm["dir"] / f"mujoco_{arm['name']}_{seed}_{trajectory_seed}.csv"
    log = JointLog(t=t, q=q, I=current, u=None, joint_names=robot.joint_names, source=str(path))
    write_log_csv(log, path)
    read = load_log(path, robot, arm["actuators"], mechanics_only=True)
    assert read.u is None and read.uniform and read.N == t.size
    return read


def _payload_carrying(arm) -> tuple[np.ndarray, np.ndarray]:
    """The α_ak entries the payload carries — those it moves by ≥ 10 % (the truth against the
    file without it), of at least 5 % of their row's largest |entry| (the relative error of a
    smaller one says little) — split by their lead: (a mass or first moment m, mc_·: what
    gravity and the payload's lever set, the entries a payload is identified by; a second
    moment I··: what only the accelerations tell)."""
    truth, reg = arm["truth"], arm["reg"]
    nominal = _truth(arm["nominal"], reg, arm["actuators"])
    big = np.zeros(truth.size, bool)
    for sl in reg.row_slices:
        big[sl] = np.abs(truth[sl]) >= 0.05 * np.abs(truth[sl]).max()
    moved = big & (np.abs(truth - nominal) >= 0.1 * np.abs(truth))
    lead = np.array([p.split(": ", 1)[1].startswith(("m[", "mc_")) for p in reg.parameter_names])
    return moved & lead, moved & ~lead


@pytest.mark.slow
def test_identification_on_a_mujoco_plant_finds_the_payload(arm):
    """An 8 s identification log, an 8 s validation log on another multi-sine (3–6 s per arm),
    the effort declared a held command (``IdentifySettings(effort_held=True)``: it is one).

    The payload-carrying entries led by a mass or first moment within max(2 %, 3σ) of the
    truth, their median within 1 %; every payload-carrying entry (second moments too) within
    3σ; the 95 % intervals cover ≥ 90 % of the estimated entries; Π holds the truth; the
    Coulomb within 5 %, the viscous within 4 %; on the validation log the current RMS ≤ 1.2×
    the floor the truth itself leaves there. The same log taken as sampled (the default):
    the viscous low on every joint (the effort's half-sample lead, below; −1 … −6 % on the
    UR5, −3 … −25 % on the Jaco). Measured (whole-arm fit whitened, this log's encoder
    rounding): UR5 coverage 94.3 % of 140 (median |z| 0.72), viscous −1.9 … +0.3 %,
    validation / floor 1.000–1.009; Jaco coverage 90.8 % of 141 (median |z| 0.85), viscous
    −3.4 … +0.8 %, validation / floor 1.001–1.007. Before the whitening, as sampled: UR5
    first-moment max 1.34 % (median 0.23 %), coverage 99.3 %; five other trajectories
    first-moment max 1.0–3.8 % (the 3.8 % a σ-2.4 % entry), coverage 93–100 %."""
    reg, act, truth = arm["reg"], arm["actuators"], arm["truth"]
    log, check = _log(arm, seed=0, trajectory_seed=0), _log(arm, seed=7, trajectory_seed=101)
    # the logged effort is the controller's torque held over each sample: declared so
    held = IdentifySettings(effort_held=True)
    ident = identify(log, arm["robot"], act, regressor=reg, mechanics_only=True, settings=held)
    assert ident.mechanics_only and ident.electrics_from_file.all()
    est = ~ident.held
    carrying, second = (c & est for c in _payload_carrying(arm))
    names = np.array(reg.parameter_names)
    print(f"{arm['name']}: {carrying.sum()} first-moment, {second.sum()} second-moment entries")
    assert carrying.sum() >= 8 and second.sum() >= 1, (carrying.sum(), second.sum())
    z = (ident.alpha_ak - truth) / np.where(est, ident.alpha_ak_std, np.inf)
    for kind, sel in (("first-moment", carrying), ("second-moment", second)):
        error = ident.alpha_ak[sel] / truth[sel] - 1
        sd = ident.alpha_ak_std[sel] / np.abs(truth[sel])
        rows = zip(names[sel], 100 * error, 100 * sd, z[sel], strict=True)
        print(f"payload-carrying, {kind} lead: name, error %, σ %, z")
        print("\n".join(f"  {p:.60s}  {e:+7.3f}  {s:6.3f}  {q:+5.2f}" for p, e, s, q in rows))
    error = ident.alpha_ak[carrying] / truth[carrying] - 1
    sd = ident.alpha_ak_std[carrying] / np.abs(truth[carrying])
    # each within 2 % or, for the few the log tells less well (σ ≥ 0.7 %: tau2's
    # mc_y[forearm_link] group, σ 2.4 %), 3σ; their median within 1 %
    assert np.all(np.abs(error) <= np.maximum(0.02, 3 * sd)), dict(
        zip(names[carrying], error, strict=True)
    )
    assert np.median(np.abs(error)) <= 0.01, error
    # every payload-carrying entry (the second moments too: σ up to ~5 %) within 3σ
    assert np.max(np.abs(z[carrying | second])) <= 3.0, z[carrying | second]
    lo, hi = ident.confidence_interval()
    share = float(np.mean(((lo <= truth) & (truth <= hi))[est]))
    print(f"coverage {share:.3f} of {est.sum()}; median |z| {np.median(np.abs(z[est])):.3f}")
    assert share >= 0.90, share
    box_lo, box_hi = ident.projection_box()
    assert np.all((box_lo <= truth) & (truth <= box_hi))
    KN0 = np.asarray(act.KN0, float)
    np.testing.assert_allclose(ident.coulomb * KN0, arm["coulomb"], rtol=0.05)
    # the viscous estimate is low by the effort's half-sample lead: the logged τ_k is the torque
    # held over [t_k, t_k+1), centred Ts/2 after its stamp, so I_k ≈ I(t_k) + (Ts/2)·İ and the
    # (Ts/2)·J·q⃛ part (−(Ts/2)·J·ω²·q̇ on a sinusoid) reads as −Δb (measured −1 … −5 % on the
    # UR5, −3 … −19 % on the Jaco, whose armature is 2–4 kg·m²); the effort centred on its
    # stamp (the mean of two samples) gives b within 3 % on both
    print("viscous error, held effort declared:", ident.viscous * KN0 / arm["viscous"] - 1)
    np.testing.assert_allclose(ident.viscous * KN0, arm["viscous"], rtol=0.04)
    as_logged = identify(log, arm["robot"], act, regressor=reg, mechanics_only=True)
    print("viscous error, as sampled:", as_logged.viscous * KN0 / arm["viscous"] - 1)
    np.testing.assert_allclose(
        as_logged.viscous * KN0, arm["viscous"], rtol=arm["spec"]["viscous_rtol"]
    )
    assert np.all(as_logged.viscous * KN0 < arm["viscous"] * 1.01)
    v = validate_identification(ident, check, reg, act)
    exact = dataclasses.replace(
        ident, alpha_ak=truth, viscous=arm["viscous"] / KN0, coulomb=arm["coulomb"] / KN0
    )
    floor = validate_identification(exact, check, reg, act).current_rms
    ratio = v.current_rms / floor
    print(f"validation RMS {v.current_rms} A, the truth's floor {floor} A, ratio {ratio}")
    # ≤ 1.02× on the UR5; the Jaco's wrist 6 1.15× through its viscous bias (above)
    assert np.all(ratio <= 1.2), ratio


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["ur5"], indirect=True)
def test_identification_on_rledctls_own_excitation_of_the_mujoco_arm(arm):
    """The UR5 plant driven along rledctl's own excitation (``design_excitation`` of the
    nominal arm, 8 s, one start, 40 iterations: ±1.6 rad/s, ±5 rad/s²; ≈ 7 s in all), the
    validation log the multi-sine. As logged, the payload's first-moment entries within 2 %
    and Π holding the truth (measured: max 1.6 %, median 0.40 %) — but the intervals are too
    narrow: coverage 60 %, median |z| 1.39, max |z| 5.6, validation up to 1.64× the floor,
    all from the effort's half-sample lead (the faster trajectory makes (Ts/2)·İ larger; see
    the viscous check of the multi-sine test). The effort centred on its stamps: max 0.42 %,
    median 0.03 %, max |z| 1.94, coverage 99.3 %, validation 0.96–1.10× the floor — asserted."""
    from rledctl.studies.excite import design_excitation

    reg, act, truth = arm["reg"], arm["actuators"], arm["truth"]
    excitation = design_excitation(
        arm["robot"],
        act,
        8.0,
        regressor=reg,
        starts=1,
        max_iterations=40,
        time_budget=600.0,  # the iterations bound it (≈ 2 s): deterministic
        electrical=False,
        start="reference",
    )
    log = _log(arm, 0, None, trajectory=lambda t: excitation.trajectory.evaluate(t)[:3])
    check = _log(arm, seed=7, trajectory_seed=101)
    KN0 = np.asarray(act.KN0, float)
    exact = {"viscous": arm["viscous"] / KN0, "coulomb": arm["coulomb"] / KN0}
    for centred in (False, True):
        settings = IdentifySettings(effort_held=centred)  # identify centres the held effort
        ident = identify(
            log, arm["robot"], act, regressor=reg, mechanics_only=True, settings=settings
        )
        est = ~ident.held
        carrying, second = (c & est for c in _payload_carrying(arm))
        error = ident.alpha_ak[carrying] / truth[carrying] - 1
        z = (ident.alpha_ak - truth) / np.where(est, ident.alpha_ak_std, np.inf)
        lo, hi = ident.confidence_interval()
        share = float(np.mean(((lo <= truth) & (truth <= hi))[est]))
        box_lo, box_hi = ident.projection_box()
        v = validate_identification(ident, check, reg, act)
        floor = validate_identification(
            dataclasses.replace(ident, alpha_ak=truth, **exact),
            check,
            reg,
            act,
        ).current_rms
        ratio = v.current_rms / floor
        print(
            f"centred {centred}: first-moment max {np.max(np.abs(error)):.4f} median "
            f"{np.median(np.abs(error)):.4f}; max |z| {np.max(np.abs(z[carrying | second])):.2f};"
            f" coverage {share:.3f} (median |z| {np.median(np.abs(z[est])):.3f}); validation "
            f"ratio {np.round(ratio, 3)}"
        )
        assert np.max(np.abs(error)) <= 0.02, error
        assert np.all((box_lo <= truth) & (truth <= box_hi))
    # the effort centred on its stamps: the model class holds, σ is honest
    assert np.max(np.abs(z[carrying | second])) <= 3.0, z[carrying | second]
    assert share >= 0.90, share
    assert np.all(ratio <= 1.15), ratio
    np.testing.assert_allclose(ident.viscous * KN0, arm["viscous"], rtol=0.03)
    np.testing.assert_allclose(ident.coulomb * KN0, arm["coulomb"], rtol=0.03)
