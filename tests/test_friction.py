"""Friction (issue 29): the plant's models (viscous, asymmetric Coulomb, Stribeck, offset) on
Pinocchio's ABA by hand, the smoothing the plant step resolves, the law's friction columns
(Φa·α_a = rnea + friction on the desired motion, Φ̇a by differences, velocity-free), the law
compensating a friction it starts wrong about, both backends and the C export with friction
in the law, the declared set's friction, and check's friction finding against a run."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from conftest import regressor_by_name, robot_by_name

from rledctl.control.computed_torque import ComputedTorque
from rledctl.errors import ConfigError
from rledctl.model.actuators import load_actuators
from rledctl.model.friction import (
    STEP_RATE,
    JointFriction,
    friction_columns,
    parse_friction_terms,
    uncompensated_torque,
)
from rledctl.ops import NUMPY
from rledctl.sim.compiled import build_closed_loop
from rledctl.sim.plant import PlantDeviations, RLEDPlant
from rledctl.sim.run import simulate
from rledctl.sim.scenario import load_scenario
from rledctl.sim.uncertainty import DeclaredUncertainty, declared_bounds
from rledctl.studies.check import check_scenario

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
ALL_TERMS = ("viscous", "coulomb", "coulomb_asymmetry", "offset")


def _friction(n, rng):
    return JointFriction.build(
        n,
        viscous=rng.uniform(0.5, 3.0, n),
        coulomb=rng.uniform(0.4, 1.2, n),
        coulomb_negative=rng.uniform(0.2, 0.9, n),
        stribeck=rng.uniform(0.1, 0.5, n),
        stribeck_velocity=rng.uniform(0.01, 0.05, n),
        offset=rng.normal(scale=0.3, size=n),
    )


# --------------------------------------------------------------------------- the plant


def test_the_plants_friction_models_on_pinocchios_aba_by_hand(rng):
    """q̈ = ABA(q, q̇, K_N I − τ_f) with τ_f written out here: b q̇ + c⁺ for q̇ ≫ ε (−c⁻ for
    q̇ ≪ −ε) through c̄ tanh + a tanh², the Stribeck excess Δ e^{−(q̇/v_s)²} tanh, and τ_0."""
    robot = robot_by_name("ur5")
    act = load_actuators(CONFIGS / "ur5_actuators.yaml", robot)
    KN = np.asarray(act.KN, float)
    f = _friction(robot.n, rng)
    dev = PlantDeviations(
        **PlantDeviations.friction_fields(f),
        coulomb_smoothing=0.004,
    )
    plant = RLEDPlant(robot, act, dev)
    model = robot.model.copy()
    model.armature = np.asarray(act.J, float)
    data = model.createData()
    for scale in (0.004, 0.03, 1.0):  # at ε, at v_s, sliding
        q = robot.random_configuration(rng)
        v, I = scale * rng.uniform(-3, 3, robot.n), rng.normal(size=robot.n)
        s = np.tanh(v / 0.004)
        c_bar, a = 0.5 * (f.coulomb + f.coulomb_negative), 0.5 * (f.coulomb - f.coulomb_negative)
        tau_f = (
            f.viscous * v
            + c_bar * s
            + a * s * s
            + f.stribeck * np.exp(-((v / f.stribeck_velocity) ** 2)) * s
            + f.offset
        )
        expected = pin.aba(model, data, robot.to_pin_q(q), v, KN * I - tau_f)
        got = plant.dynamics(q, v, I, np.zeros(robot.n))[0]
        assert np.max(np.abs(got - expected)) <= 1e-12 * np.max(np.abs(expected))
    # sliding: the Coulomb level is c⁺ forwards and c⁻ backwards (asymmetric)
    fast = np.full(robot.n, 1.0)
    np.testing.assert_allclose(
        plant.friction(fast) - f.viscous - f.offset, f.coulomb, rtol=1e-12, atol=1e-12
    )
    np.testing.assert_allclose(
        plant.friction(-fast) + f.viscous - f.offset, -f.coulomb_negative, rtol=1e-12, atol=1e-12
    )
    summary = plant.friction_summary()
    assert "c⁻" in summary["message"] and "Stribeck" in summary["message"], summary["message"]


def test_bad_friction_values_are_one_line():
    with pytest.raises(ConfigError, match=r"plant\.coulomb_negative must be finite and >= 0"):
        JointFriction.build(2, coulomb=1.0, coulomb_negative=[-1.0, 0.0], where="plant")
    with pytest.raises(ConfigError, match="stribeck_velocity must be > 0"):
        JointFriction.build(2, stribeck=0.5, stribeck_velocity=0.0)
    with pytest.raises(ConfigError, match="unknown friction term.*'stiction'.*known: viscous"):
        parse_friction_terms(["coulomb", "stiction"])
    with pytest.raises(ConfigError, match="coulomb_asymmetry needs the coulomb term"):
        parse_friction_terms(["coulomb_asymmetry"])
    sc = load_scenario(CONFIGS / "z1.yaml")
    with pytest.raises(ConfigError, match=r"plant\.friction\.offset: expected 6 values, got 2"):
        sc.with_updates(plant={"friction": {"offset": [0.1, 0.2]}}).build()


@pytest.mark.parametrize(
    ("config", "Ts", "check"),
    [
        ("z1", 1e-4, False),
        ("ur5", 1e-3, False),
        pytest.param("z1", 1e-3, True, marks=pytest.mark.slow),  # check: 7 s (its probe)
    ],
)
def test_auto_smoothing_keeps_the_coulomb_rest_mode_inside_the_plant_step(config, Ts, check):
    """smoothing: auto: at every posture, (c/ε_f)(M⁻¹)_ii h ≤ STEP_RATE, and ε_f is no larger
    than that needs (within 0.6 of the bound on the binding joint) unless it is the 1e-3 rad/s
    floor; and `check` no longer fails rk4_substep for such friction (xarm7, xarm6 and z1
    used to: a rest mode |λ| ≈ 3.3e3 1/s from ε_f = 1e-3 rad/s)."""
    sc = load_scenario(CONFIGS / f"{config}.yaml").with_updates(
        plant={"friction": {"coulomb": 1.5, "viscous": 2.0}}, simulation={"Ts": Ts}
    )
    setup = sc.build()
    eps = np.broadcast_to(
        np.asarray(setup.plant.friction_summary()["coulomb_smoothing"], float), (setup.robot.n,)
    )
    rng = np.random.default_rng(11)
    qs = setup.robot.random_configuration(rng, 200)
    M = setup.robot.inertia(qs, setup.actuators.J)
    m_inv = np.diagonal(np.linalg.inv(M), axis1=-2, axis2=-1)
    rate = 1.5 / eps * m_inv * Ts  # (200, n)
    assert np.max(rate) <= STEP_RATE, np.max(rate)
    binding = eps > 1e-3
    assert np.any(binding)
    assert np.all(np.max(rate[:, binding], axis=0) >= 0.6 * STEP_RATE)  # not needlessly smooth
    if check:
        finding = check_scenario(sc, points=1).finding("rk4_substep")
        assert finding.level != "fail", finding.message


# --------------------------------------------------------------------------- the law's columns


def test_friction_columns_extend_each_rows_block_exactly(rng):
    """Φa·α_a = pin.rnea(q, q̇d, q̈d) (armature J) + τ_f(q̇d) with the columns' own smoothing, and
    the rigid-body entries are the rigid regressor's (block structure of eq. (4) kept)."""
    robot, reg = robot_by_name("ur5"), regressor_by_name("ur5")
    fr = reg.with_friction(ALL_TERMS, 2e-3)
    assert fr.m_total == reg.m_total + 4 * robot.n
    assert fr.with_friction(ALL_TERMS, 2e-3) is fr and fr.with_friction(()) is reg

    class Act:
        J = rng.uniform(0.01, 0.2, robot.n)
        KN = rng.uniform(0.3, 9.0, robot.n)

    f = _friction(robot.n, rng)
    alpha = fr.alpha_a(robot.model, Act, f)
    np.testing.assert_array_equal(alpha[fr.rigid_index()], reg.alpha_a(robot.model, Act))
    model = robot.model.copy()
    model.armature = Act.J
    data = model.createData()
    for _ in range(5):
        q = robot.random_configuration(rng)
        v, a = rng.normal(scale=0.01, size=robot.n), rng.normal(size=robot.n)  # |q̇d| ~ ε_d
        s = np.tanh(v / 2e-3)
        tau = pin.rnea(model, data, robot.to_pin_q(q), v, a)
        tau = tau + f.viscous * v + f.coulomb_mean * s + f.coulomb_asymmetry * s * s + f.offset
        got = fr.phi_a(q, v, a) @ alpha
        assert np.max(np.abs(got - tau)) <= 1e-12 * np.max(np.abs(tau))
        blocks = fr.phi_a_blocks(q, v, a)
        np.testing.assert_allclose(fr.times_alpha(blocks, alpha), got, rtol=1e-13, atol=1e-13)
    # Φ̇a along a motion: central differences of Φa
    q, qd, v, a, j = (rng.normal(size=robot.n) for _ in range(5))
    v *= 0.01
    h = 1e-6
    num = (
        fr.phi_a(q + h * qd, v + h * a, a + h * j) - fr.phi_a(q - h * qd, v - h * a, a - h * j)
    ) / (2 * h)
    np.testing.assert_allclose(fr.phi_a_dot(q, qd, v, a, j), num, atol=1e-6 * np.max(np.abs(num)))
    # α_ak divides each friction entry by its joint's K_N (eq. (5))
    ak = fr.alpha_ak(robot.model, Act, f)
    np.testing.assert_allclose(ak[fr.friction_index("viscous")], f.viscous / Act.KN, rtol=1e-15)
    back = fr.friction_from(ak, Act.KN)
    np.testing.assert_allclose(back.coulomb, f.coulomb, rtol=1e-12)
    np.testing.assert_allclose(back.coulomb_negative, f.coulomb_negative, rtol=1e-12)
    np.testing.assert_allclose(back.offset, f.offset, rtol=1e-12, atol=1e-15)


def test_the_columns_are_numpy_and_casadi_alike():
    v = np.array([-0.3, -1e-3, 0.0, 2e-3, 0.5])
    cols = friction_columns(NUMPY, v, ALL_TERMS, 1 / 1e-3)
    sym = ca.SX.sym("v", 5)
    f = ca.Function("f", [sym], [ca.horzcat(*friction_columns(ca, sym, ALL_TERMS, 1e3))])
    np.testing.assert_allclose(np.array(f(v)), np.column_stack(cols), rtol=1e-15)
    np.testing.assert_allclose(cols[1], np.tanh(v / 1e-3), rtol=1e-15)
    assert np.all(cols[3] == 1.0)


def _two_link_with_friction(tmp_path: Path, damping=(2.0, 1.0), friction=(3.0, 1.5)) -> Path:
    src = ROOT / "robots" / "two_link" / "two_link.urdf"
    root = ET.parse(src).getroot()
    joints = [j for j in root.iter("joint") if j.get("type") in ("revolute", "continuous")]
    for joint, b, c in zip(joints, damping, friction, strict=True):
        ET.SubElement(joint, "dynamics", damping=str(b), friction=str(c))
    path = tmp_path / "two_link_friction.urdf"
    path.write_text(ET.tostring(root, encoding="unicode"))
    return path


@pytest.fixture(scope="module")
def practical(tmp_path_factory):
    """The practical two-link case on a URDF with damping and friction (the plant's by
    default), its law's columns on by default (controller.friction: auto), 3 s."""
    urdf = _two_link_with_friction(tmp_path_factory.mktemp("urdf"))
    sc = load_scenario(CONFIGS / "two_link_practical.yaml")
    return sc.with_updates(robot=str(urdf), simulation={"duration": 3.0})


def test_the_law_compensates_friction_velocity_free(practical):
    """With its friction columns the law tracks as on the frictionless plant (≤ 1.3×), the
    rigid-body law ≥ 3× worse; it declares only q and I, and ∂u_k/∂q̇_k is structurally zero
    in its traced sample (measured: 5.2e-4 / 2.0e-4 rad against 4.4e-4 / 2.2e-4 without
    friction and 2.7e-3 / 7.4e-4 with the rigid law)."""
    setup = practical.build()
    assert setup.regressor.friction_terms == ("viscous", "coulomb")
    assert setup.controller.inputs == ("q", "I")
    loop = build_closed_loop(setup)
    X, r, p = (ca.SX.sym(k, loop.step.size1_in(i)) for i, k in enumerate(("X", "r", "p")))
    u = loop.step(X, r, p)[1][loop.signals.slices["u"]]
    assert ca.jacobian(u, X[loop.n : 2 * loop.n]).nnz() == 0

    def last(sc):
        res = simulate(sc)
        assert res.info["status"] == "ok"
        return np.asarray(res.metrics["rms_q_tilde_last_quarter"])

    on = last(setup)
    rigid = last(practical.with_updates(controller={"friction": "none"}))
    frictionless = last(practical.with_updates(plant={"friction": {"from_urdf": False}}))
    assert np.all(on <= 1.3 * frictionless), (on, frictionless)
    assert np.all(rigid >= 3.0 * on), (on, rigid)


def test_the_law_starts_wrong_about_friction_and_still_compensates(practical):
    """Nominal Coulomb friction half the truth (controller.friction values): α̂(0) holds it,
    Π still holds the truth, α̂ stays in Π and the run is ≥ 2× better than the rigid law's."""
    sc = practical.with_updates(
        controller={"friction": {"terms": ["viscous", "coulomb"], "coulomb": [1.5, 0.75]}}
    )
    setup = sc.build()
    reg, KN0 = setup.regressor, np.asarray(setup.actuators.KN0, float)
    idx = reg.friction_index("coulomb")
    np.testing.assert_allclose(setup.controller.alpha_hat0[idx] * KN0, [1.5, 0.75], rtol=1e-12)
    assert check_scenario(sc, points=1).finding("alpha_true_in_pi").level == "pass"
    res = simulate(setup)
    assert res.metrics["alpha_in_Pi"] and res.info["status"] == "ok"
    rigid = simulate(practical.with_updates(controller={"friction": "none"}))
    a = np.asarray(res.metrics["rms_q_tilde_last_quarter"])
    b = np.asarray(rigid.metrics["rms_q_tilde_last_quarter"])
    assert np.all(b >= 2.0 * a), (a, b)


def test_both_backends_agree_with_friction_in_the_law(practical):
    setup = practical.with_updates(simulation={"duration": 0.3}).build()
    compiled, python = simulate(setup), simulate(setup, backend="python")
    for key in ("q", "u", "alpha_hat"):
        a, b = getattr(compiled, key), getattr(python, key)
        scale = max(1.0, float(np.max(np.abs(b))))
        assert float(np.max(np.abs(a - b))) / scale < 1e-9, key


def test_export_verify_with_friction_in_the_law(practical, tmp_path):
    from rledctl.export.harness import verify

    sc = practical.with_updates(
        controller={"gains": {"auto": True, "boundary_layer": 2.0}}, simulation={"duration": 0.2}
    )
    rep = verify(sc, tmp_path / "c", duration=0.2)
    assert rep.status == "ok", rep.format()
    assert rep.rel_du <= 1e-12 or rep.max_abs_du <= 1.01 * rep.floor_du, rep.format()


def test_computed_torque_compensates_the_plants_friction(practical):
    """The full-knowledge baseline adds the plant's τ_f(q̇) (measured q̇): with it the error is
    the rigid-body case's; the plant's friction alone would leave ≥ 3× more."""
    ct = practical.with_updates(controller={"name": "computed_torque", "gains": {}})
    setup = ct.build()
    assert setup.controller.friction is not None
    with_f = simulate(setup).metrics["rms_q_tilde_last_quarter"]
    law = setup.controller  # the same law blind to friction
    blind = ComputedTorque(law.robot, law.actuators, law.trajectory, law.Ts)
    without = simulate(setup.with_changes(controller=blind)).metrics["rms_q_tilde_last_quarter"]
    assert np.all(np.asarray(without) >= 3.0 * np.asarray(with_f)), (with_f, without)


# --------------------------------------------------------------------------- design and check


def test_declared_friction_is_in_the_set_its_hull_and_pi(practical):
    """uncertainty.friction: the vertices span the friction range, every sampled plant's α_ak
    (friction entries included) lies in the hull, and gains: auto's Π holds the hull."""
    sc = practical.with_updates(
        uncertainty={"friction": {"viscous_scale": [0.5, 1.5], "coulomb": [0.2, 1.4]}}
    )
    setup = sc.build()
    unc = DeclaredUncertainty.of(sc)
    verts = unc.vertices()
    assert len(verts) == 2 and {"friction low", "friction high"} == {v.label[7:] for v in verts}
    reg, act = setup.regressor, setup.actuators
    b = declared_bounds(
        sc.spec.uncertainty,
        reg,
        setup.robot,
        act,
        setup.trajectory,
        3.0,
        base_friction=setup.plant.file_friction(),
    )
    from rledctl.sim.plant import plant_model

    for s in unc.sample(count=24, seed=2):
        dev = unc.deviations(s)
        alpha = reg.alpha_ak(plant_model(setup.robot, dev), act, dev.joint_friction(2))
        assert np.all(alpha >= b.alpha_lo - 1e-12) and np.all(alpha <= b.alpha_hi + 1e-12)
        assert np.all(np.array(s.friction["viscous"]) <= 1.5 * np.array([2.0, 1.0]) + 1e-12)
    lo, hi = setup.controller.theta_min, setup.controller.theta_max
    assert np.all(lo <= b.alpha_lo + 1e-12) and np.all(hi >= b.alpha_hi - 1e-12)
    # the law starts from the declared ranges' middle: c = 0.8 N·m on both joints
    i = reg.friction_index("coulomb")
    np.testing.assert_allclose(setup.controller.alpha_hat0[i] * act.KN0, 0.8, rtol=1e-12)
    assert check_scenario(sc, points=1).finding("alpha_declared_in_pi").level == "pass"


def test_uncompensated_torque_by_hand():
    true = JointFriction.build(2, viscous=[2.0, 1.0], coulomb=[1.0, 0.6], coulomb_negative=0.4)
    est = JointFriction.build(2, viscous=[1.0, 1.0], coulomb=0.5)
    v = np.array([0.5, 0.2])
    # no columns: c̄ + |a| + b v
    np.testing.assert_allclose(
        uncompensated_torque(true, (), None, v), [0.7 + 0.3 + 1.0, 0.5 + 0.1 + 0.2]
    )
    # with columns: |c̄ − ĉ| + |a| + |b − b̂| v
    got = uncompensated_torque(true, ("viscous", "coulomb"), est, v)
    np.testing.assert_allclose(got, [0.2 + 0.3 + 0.5, 0.0 + 0.1 + 0.0])


@pytest.mark.slow
def test_check_predicts_the_friction_limited_error_of_a_rigid_law(tmp_path):
    """The zoo xArm7 (URDF viscous 2–10, Coulomb 1) through init + gains: auto with the law's
    friction columns off: check's friction_error (warn) is within a factor 2 of the run's
    worst last-quarter |q̃|, and no joint's error exceeds its prediction by more than 25 %;
    with the columns on (the default) the finding passes and the run is ≥ 10× better."""
    from rledctl.cli.main import main

    assert main(["init", "xarm7", "--out", str(tmp_path)]) == 0
    sc = load_scenario(tmp_path / "xarm7.yaml").with_updates(simulation={"duration": 10.0})
    rigid = sc.with_updates(controller={"friction": "none"})
    f = check_scenario(rigid, points=2).finding("friction_error")
    assert f.level == "warn" and "columns: none" in f.message, f.message
    res = simulate(rigid)
    n = res.q.shape[1]
    last = res.t >= 0.75 * res.t[-1]
    measured = np.max(np.abs(res.q_tilde[last]), axis=0)
    predicted = np.asarray(f.details["static_error"], float)
    assert 0.5 <= np.max(measured) / f.value <= 2.0, (measured, predicted)
    assert np.all(measured <= 1.25 * predicted), (measured, predicted)
    on = check_scenario(sc, points=2).finding("friction_error")
    assert on.level == "pass", on.message
    good = simulate(sc).metrics
    assert good["status"] == "ok"
    rms_on = np.asarray(good["rms_q_tilde_last_quarter"])
    assert np.max(rms_on) <= 2e-4 and n == 7
    first = np.asarray(good["rms_q_tilde_first_second"])
    assert np.all(first / rms_on >= 20.0)


# --------------------------------------------------------------------------- arms nobody tuned for


def with_friction_tags(src: Path, dst: Path, b=(10.0, 2.0), c=1.0) -> Path:
    """``src`` with ``<dynamics damping friction>`` on every revolute joint: damping from b[0]
    down to b[1] [N·m·s/rad] along the chain, friction c [N·m] (an arm file as real arms'
    come: friction-dominated)."""
    root = ET.parse(src).getroot()
    joints = [j for j in root.iter("joint") if j.get("type") in ("revolute", "continuous")]
    for joint, damping in zip(joints, np.linspace(b[0], b[1], len(joints)), strict=True):
        for old in joint.findall("dynamics"):
            joint.remove(old)
        ET.SubElement(joint, "dynamics", damping=f"{damping:g}", friction=f"{c:g}")
    dst.write_text(ET.tostring(root, encoding="unicode"))
    return dst


def declared_arm(tmp_path: Path, source, frame: str, payload: float, samples: int):
    """``rledctl init`` of ``source`` and its scenario with the issue's declared set: payload
    0.1 kg to the rating at ``frame``, inertia ±30 %, motors ±20 %, friction ×0.5–1.5 of the
    file's, 17-bit encoders, 10 mA; 5 s."""
    import yaml

    from rledctl.studies.sizing import init_robot

    init_robot(str(source), tmp_path)
    path = next(p for p in tmp_path.glob("*.yaml") if not p.name.endswith("_actuators.yaml"))
    data = yaml.safe_load(path.read_text())
    data["simulation"]["duration"] = 5.0
    data["uncertainty"] = {
        "payload": {"mass": [0.1, payload], "frame": frame},
        "inertia_scale": [0.7, 1.3],
        "electrical": {"L_scale": [0.8, 1.2], "R_scale": [0.8, 1.2], "Ke_scale": [0.8, 1.2]},
        "friction": {"viscous_scale": [0.5, 1.5], "coulomb_scale": [0.5, 1.5]},
        "measurement": {"encoder_counts": 131072, "current_noise_std": 0.01},
        "samples": samples,
        "seed": 0,
    }
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return load_scenario(path)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "frame", "payload", "samples"),
    [
        ("xarm7", "link_eef", 3.0, 32),
        ("ur10", "tool0", 10.0, 32),
        ("kuka_iiwa", "lbr_iiwa_link_7", 7.0, 64),
    ],
)
def test_declared_design_converges_on_uncertain_friction_dominated_plants(
    tmp_path, name, frame, payload, samples
):
    """Plants of the declared set (and its 16 vertices) with the gains: auto design for it:
    ≥ 95 % converge (last quarter < 1e-3 rad and ≥ 5× below the first second). The zoo xArm7
    carries its URDF's friction (viscous 2–10, Coulomb 1); the UR10's and the KUKA iiwa's
    (tests/data/corpus) URDFs get viscous 10→2 and Coulomb 1 added. Measured with 64 plants
    (benchmarks/bench_friction.py): 80/80, 80/80 and 76/80; with one σ for every parameter
    (before the adaptation weights, docs/gain_design.md) the iiwa converged 18/80."""
    from rledctl.model.sources import urdf_path
    from rledctl.studies.robust import CONVERGED_RMS, evaluate_gains, plant_set

    source = name
    if name == "ur10":
        source = with_friction_tags(urdf_path("ur10"), tmp_path / "ur10_friction.urdf")
    if name == "kuka_iiwa":
        corpus = Path(__file__).resolve().parent / "data" / "corpus" / "kuka_iiwa.urdf"
        source = with_friction_tags(corpus, tmp_path / "iiwa_friction.urdf")
    sc = declared_arm(tmp_path, source, frame, payload, samples=samples)
    assert sc.build().regressor.friction_terms == ("viscous", "coulomb")
    unc, plants = plant_set(sc)
    summary = evaluate_gains(sc, "auto", plants, unc, label=name)
    assert summary.bounded == summary.runs, summary.line()
    converged = [
        r
        for r in summary.rows
        if r["rms"] < CONVERGED_RMS and 5.0 * r["rms"] <= r["rms_first_second"]
    ]
    assert len(converged) >= 0.95 * summary.runs, (len(converged), summary.line())
