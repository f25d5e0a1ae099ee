"""Real arms' public logs end to end (issue 30): TIAGo's torso and arm and a Staubli TX40,
FIGAROH's example data (tests/data/real/tiago/README.md, tests/data/real/tx40/README.md),
identified from what they log (position, effort and, where there is one, the velocity
channel; ``--position-only``: position + effort alone); rledctl's held-out normalised RMS
beside FIGAROH's and the CAD model's with one scale per joint (and rledctl's physically
consistent estimate, ``--consistent``), all scored on the same samples against the same
noise floor (docs/real_logs.md), and the wall time of read + identify (goal < 10 s). Writes
benchmarks/results/real_log.json (TIAGo) and real_log_tx40.json.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_real_log.py [tiago|tx40]   # both without an argument
    .venv/bin/python benchmarks/bench_real_log.py panda RBT_LOG_DIR  # a Franka Panda (panda_arm)
    .venv/bin/python benchmarks/bench_real_log.py ur10e CLONE_DIR    # a UR10e (ur10e_arm)
    .venv/bin/python benchmarks/bench_real_log.py --position-only …  # the velocity channel dropped

FIGAROH is optional (``pip install 'rledctl[compare]'`` or ``pip install figaroh``): without it
its column says why. The three methods see the same conditioned log (uniform clock, the
velocity channel's lag corrected, dead channels out), the same filters (rledctl's: the
position filter at f_q, the parallel filter at f_q/2, decimated) and the same fitted samples
(the first 80 %, less the guard), and are scored on the same held-out moving samples.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import scipy.signal

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT / "tests" / "data" / "real"
RESULTS = Path(__file__).resolve().parent / "results"
HOLDOUT = 0.2


@dataclass(frozen=True)
class Arm:
    """One real arm's log: its folder, scenario, log file, effort and FIGAROH's options."""

    name: str
    folder: Path
    scenario: str
    log: str
    effort_kind: str
    #: the drives' signs (TIAGo: FIGAROH's kmotor, negative for arm_3 … arm_7)
    signs: tuple[float, ...] | float
    results: str
    #: the coupled wrist: the 0-based joints (j5, j6) whose motor j6 turns with both
    #: (rledctl's IdentifySettings.coupled; FIGAROH's TX40 example's Iam6, fvm6, fsm6 columns)
    coupled_wrist: tuple[int, int] | None = None
    #: whether the logged velocity channel is read (False: ``--position-only``, the issue's
    #: "from position + effort alone": q̇ and q̈ differentiated from q)
    velocity: bool = True


ARMS = {
    "tiago": Arm("TIAGo", REAL / "tiago", "tiago.yaml", "dynamic.csv", "current",
                 (1.0, 1.0, 1.0, -1.0, -1.0, -1.0, -1.0, -1.0), "real_log.json"),
    "tx40": Arm("Staubli TX40", REAL / "tx40", "tx40.yaml", "dynamic.csv", "torque", 1.0,
                "real_log_tx40.json", coupled_wrist=(4, 5)),
}  # fmt: skip


def load(arm: Arm):
    """The arm's scenario's robot, actuators and the conditioned log."""
    from rledctl.logs.joint_log import EffortSpec
    from rledctl.logs.readers import load_log
    from rledctl.model.actuators import load_actuators
    from rledctl.sim.scenario import load_scenario

    scenario = load_scenario(arm.folder / arm.scenario)
    robot = scenario.build_robot()
    actuators = load_actuators(scenario.base_dir / scenario.spec.actuators, robot)
    log = load_log(
        arm.folder / arm.log,
        robot,
        actuators,
        effort=EffortSpec(arm.effort_kind, arm.signs),
        mechanics_only=True,
    )
    return robot, actuators, position_only(log, not arm.velocity)


def position_only(log, drop: bool = True):
    """The log without its velocity channel when ``drop`` (q̇ and q̈ then differentiated from
    the position, as on a log that has none)."""
    return replace(log, v=None) if drop and log.v is not None else log


def filtered_rows(log, f_q: float, trim: float):
    """q, q̇, q̈, I through rledctl's mechanical filter chain (docs/identification.md,
    "Mechanics"): zero-phase 4th-order Butterworth at f_q on q, the logged q̇ and I, q̈ the
    central difference of q̇, decimated to ≈ 10·f_q; then (for the columns a method builds from
    them) the parallel filter at f_q/2 and decimation to ≈ 2.5·f_q, ``trim`` + 3 time
    constants dropped at each end. Returns (t, q, q̇, q̈, I) at the first stage and the
    parallel stage's filter, decimation and kept slice."""
    Ts = log.Ts
    fs = 1.0 / Ts
    sos = scipy.signal.butter(4, f_q / (0.5 * fs), output="sos")

    def ff(x, s=sos):
        return scipy.signal.sosfiltfilt(s, x, axis=0, padtype="odd")

    q = ff(log.q)
    v = np.gradient(q, Ts, axis=0) if log.v is None else ff(log.v)
    a = np.gradient(v, Ts, axis=0)
    current = ff(log.I)
    d1 = max(1, int(fs / (10.0 * f_q)))
    fs1 = fs / d1
    sos2 = scipy.signal.butter(4, 0.5 * f_q / (0.5 * fs1), output="sos")
    d2 = max(1, int(fs1 / (2.5 * f_q)))
    t = log.t[::d1]
    edge = int(math.ceil((trim + 3.0 / (0.5 * f_q)) * fs1))
    keep = slice(edge, t.size - edge, d2)
    stage1 = (t, q[::d1], v[::d1], a[::d1], current[::d1])

    def parallel(x):
        return ff(x, sos2)[keep]

    return stage1, parallel


def noise_floor(log, f_q: float):
    """The model-independent noise floor per joint [A] (docs/real_logs.md): the effort's
    white level above the motion band (:func:`rledctl.logs.conditioning.effort_white_level`
    over [f_q, fs/2]) times the equivalent noise bandwidth of the effort's filter chain."""
    from rledctl.logs.conditioning import effort_white_level

    level = effort_white_level(log, f_q)
    fs = 1.0 / log.Ts
    f = np.linspace(0.0, 0.5 * fs, 20001)

    def gain(cutoff):
        sos = scipy.signal.butter(4, cutoff / (0.5 * fs), output="sos")
        return np.abs(scipy.signal.sosfreqz(sos, worN=f, fs=fs)[1])

    h1, h2 = gain(f_q), gain(0.5 * f_q)
    enbw = float(np.trapezoid((h1 * h2) ** 4, f))  # forward-backward: |H|² each, power |H|⁴
    return np.sqrt(level * enbw), enbw


def score(measured, predicted, floor):
    """Per joint: RMS(measured − predicted) / RMS(measured) and the floor / RMS(measured)."""
    rms = np.sqrt(np.mean((measured - predicted) ** 2, axis=0))
    scale = np.sqrt(np.mean(measured**2, axis=0))
    return rms / scale, floor / scale


def _shown(path: Path) -> str:
    """``path`` relative to the repository when inside it."""
    try:
        return str(path.relative_to(ROOT))
    except ValueError:
        return str(path)


def panda_arm(rbt_log: Path, out: Path) -> Arm:
    """The Franka Panda's published excitation log (Gaz et al. 2019, RA-L; the repository
    ``marcocognetti/FrankaEmikaPandaDynModel``, folder
    ``matlab/data/Exciting_Traj/Trajectory_1/rbt_log``: no license, so not bundled) as an
    :class:`Arm` in ``out``: its four text files (time; positions, velocities, joint torques:
    7 values a sample, one per line) as one CSV on the loop's own stamps, and the zoo's
    ``panda`` with ``rledctl init``'s actuator file (the effort is the joint torque sensors')."""
    from rledctl.studies.sizing import init_robot

    t = np.loadtxt(rbt_log / "exciting_traj_time.txt")
    channels = {
        kind: np.loadtxt(rbt_log / f"exciting_traj_{name}.txt").reshape(t.size, 7)
        for kind, name in (("q", "positions"), ("qd", "velocity"), ("tau", "torques"))
    }
    out.mkdir(parents=True, exist_ok=True)
    joints = [f"panda_joint{k}" for k in range(1, 8)]
    header = ",".join(["t", *(f"{k}_{j}" for k in channels for j in joints)])
    data = np.column_stack([t, *channels.values()])
    np.savetxt(out / "dynamic.csv", data, delimiter=",", header=header, comments="", fmt="%.9g")
    init_robot("panda", out)
    return Arm("Franka Panda", out, "panda.yaml", "dynamic.csv", "torque", 1.0,
               "real_log_panda.json")  # fmt: skip


#: the UR10e's drive gains [N·m/A] (motor torque constant × gear ratio) as the dataset's own
#: identification found them (its UR10E_parameters.txt, drvGains): the K_N0 of the actuators
UR10E_DRIVE_GAINS = (10.0, 10.6956, 8.4566, 9.0029, 9.4800, 10.1232)
UR10E_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                "wrist_2_joint", "wrist_3_joint")  # fmt: skip


def ur10e_csv(source: Path, target: Path) -> Path:
    """One of the UR10e dataset's CSVs (t, q, q̇, the motor currents, the desired currents and
    torques, no header) as rledctl's log: t, q_<joint>, qd_<joint>, I_<joint>."""
    data = np.loadtxt(source, delimiter=",")
    header = ",".join(["t", *(f"{k}_{j}" for k in ("q", "qd", "I") for j in UR10E_JOINTS)])
    np.savetxt(target, data[:, :19], delimiter=",", header=header, comments="", fmt="%.9g")
    return target


#: the UR10e dataset's logs of other trajectories the identification is validated on: another
#: excitation (14 harmonics, 50 s) and a point-to-point motion through ten points
UR10E_VALIDATION = ("identification_data/ur-20_02_19_14harm50sec.csv",
                    "validation_data/ur-20_01_17-ptp_10_points.csv")  # fmt: skip


def ur10e_validation(repo: Path, out: Path, velocity: bool = True) -> dict:
    """The UR10e identified on its whole excitation log (``ur10e_arm``'s, no hold-out) and
    validated on other trajectories (``UR10E_VALIDATION``): per log, the normalised RMS of
    the predicted current on its moving samples in the fit's band (rledctl's validation:
    :func:`rledctl.studies.identify.validate_identification`), rledctl's estimate, its
    physically consistent one and FIGAROH's fitted on the same filtered samples
    (:func:`figaroh_model`), beside the log's own floor (its moving samples refitted on their
    own columns, per row) and the whole-arm fit of that log scored in sample (the same
    model class at its best on that trajectory, fitted samples and all). Writes
    benchmarks/results/real_log_ur10e_validation.json."""
    from rledctl.errors import ConfigError
    from rledctl.logs.joint_log import EffortSpec
    from rledctl.logs.readers import load_log
    from rledctl.studies.identify import IdentifySettings, identify, validate_identification
    from rledctl.symbolic.regressor import derive_regressor

    arm = replace(ur10e_arm(repo, out), velocity=velocity)
    robot, actuators, log = load(arm)
    regressor = derive_regressor(robot)
    settings = IdentifySettings(effort_offset=True)
    fits = {"rledctl": identify(log, robot, actuators, regressor=regressor, settings=settings,
                                mechanics_only=True)}  # fmt: skip
    try:
        fits["rledctl_consistent"] = identify(log, robot, actuators, regressor=regressor,
                                              settings=settings, mechanics_only=True,
                                              consistent=True)  # fmt: skip
    except ConfigError as exc:
        print(f"--consistent skipped: {exc}")
    ident = fits["rledctl"]
    f_q = ident.cutoffs["position"]
    own = validate_identification(ident, log, regressor, actuators)
    stage1, parallel = filtered_rows(log, f_q, ident.settings.trim)
    np.testing.assert_allclose(parallel(stage1[4]), own.current_measured, atol=1e-9)
    live = np.ones(robot.n, bool)
    try:
        predict, _ = figaroh_model(robot, actuators, stage1, parallel, own.current_measured,
                                   np.ones(own.t.size, bool), live)  # fmt: skip
    except ImportError as exc:
        predict = None
        print(f"FIGAROH: {exc}")
    record = {"identified_on": _shown(arm.folder / arm.log), "logs": {}}
    for name in UR10E_VALIDATION:
        path = ur10e_csv(repo / "dataset_ur10e" / name, out / Path(name).name)
        other = load_log(path, robot, actuators, effort=EffortSpec("current"),
                         mechanics_only=True)  # fmt: skip
        other = position_only(other, not velocity)
        checks = {k: validate_identification(f, other, regressor, actuators)
                  for k, f in fits.items()}  # fmt: skip
        v = checks["rledctl"]
        scores = {k: c.normalised_rms for k, c in checks.items()}
        if predict is not None:
            s1, par = filtered_rows(other, f_q, ident.settings.trim)
            np.testing.assert_allclose(par(s1[4]), v.current_measured, atol=1e-9)
            pred = predict(s1, par)[v.moving]
            measured = v.current_measured[v.moving]
            scores["figaroh"] = score(measured, pred, np.zeros(robot.n))[0]
        scores["log floor"] = v.log_floor / np.maximum(v.measured_rms, 1e-300)
        # the whole-arm class's best on that log: identified on it, scored in sample
        best = identify(other, robot, actuators, regressor=regressor, settings=settings,
                        mechanics_only=True)  # fmt: skip
        own_fit = validate_identification(best, other, regressor, actuators)
        scores["own fit"] = own_fit.normalised_rms
        print(f"UR10e validated on {name} ({int(v.moving.sum())} moving samples):")
        print(f"  {'joint':20s}" + "".join(f"{k:>20s}" for k in scores))
        for i, j in enumerate(robot.joint_names):
            print(f"  {j:20s}" + "".join(f"{x[i]:20.3f}" for x in scores.values()))
        record["logs"][name] = {
            "moving_samples": int(v.moving.sum()),
            **{k: dict(zip(robot.joint_names, np.asarray(x, float).tolist(), strict=True))
               for k, x in scores.items()},
        }  # fmt: skip
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / _results_name("real_log_ur10e_validation.json", velocity)
    out.write_text(json.dumps(record, indent=2) + "\n")
    return record


def ur10e_arm(repo: Path, out: Path, log_name: str = "ur-20_02_12-50sec_12harm.csv") -> Arm:
    """A Universal Robots UR10e's published identification log (Mamedov et al., "Practical
    Aspects of Model-Based Collision Detection", Front. Robot. AI 2020; the repository
    ``shamilmamedov/dynamic_calibration``, folder ``dataset_ur10e/identification_data``: no
    license, so not bundled) as an :class:`Arm` in ``out``: its CSV (t, q, q̇, the motor
    currents, then the desired currents and torques, not read) rewritten with rledctl's column
    names, the repository's ``URe/urdf/ur10e.urdf`` and ``rledctl init``'s actuator file with
    K_N0 the dataset's identified drive gains (``UR10E_DRIVE_GAINS``; the effort is the motor
    current in A)."""
    import yaml

    from rledctl.studies.sizing import init_robot

    out.mkdir(parents=True, exist_ok=True)
    ur10e_csv(repo / "dataset_ur10e" / "identification_data" / log_name, out / "dynamic.csv")
    urdf = out / "ur10e.urdf"
    urdf.write_text((repo / "URe" / "urdf" / "ur10e.urdf").read_text())
    init_robot(urdf, out)
    path = out / "ur10e_actuators.yaml"
    spec = yaml.safe_load(path.read_text())
    for name, gain in zip(UR10E_JOINTS, UR10E_DRIVE_GAINS, strict=True):
        motor = spec["joints"][name]["motor"]
        motor["Kt"] = gain / motor["gear_ratio"]
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return Arm("UR10e", out, "ur10e.yaml", "dynamic.csv", "current", 1.0, "real_log_ur10e.json")


#: the UR10e dataset's two logs of one trajectory, without and with a load of known mass at
#: the flange (the repository's estimate_drive_gains.m: m_load = 2.805 kg)
UR10E_PAYLOAD = ("ur-20_02_19_14harm50sec.csv", "ur-20_02_19_14harm50secLoad.csv", 2.805)


def ur10e_payload(repo: Path, out: Path, velocity: bool = True) -> dict:
    """A real arm's payload against its known mass: the UR10e's trajectory logged without and
    with 2.805 kg at the flange (``UR10E_PAYLOAD``), each identified alone (position +
    current, the drives' offsets). A load rigidly fixed to the last link adds its mass m_p,
    first moments and inertia to that link's parameters, so every base parameter β_k whose
    map B[k] touches the last link's mass and none of its first moments or inertias (a
    distal mass carried at a link length: ``mc_z[forearm_link] + 0.571·(m[wrist_1_link] + …
    + m[wrist_3_link])``) must move by B[k, m]·m_p whatever the load's centre of mass and
    inertia. Reported per such β_k: Δβ̂ = β̂_loaded − β̂_unloaded ± σ (the two fits' σ
    combined), the expected B[k, m]·m_p, z; and m̂_p, the σ-weighted least-squares mass from
    all of them. Writes benchmarks/results/real_log_ur10e_payload.json."""
    from rledctl.studies.identify import IdentifySettings, identify
    from rledctl.symbolic.regressor import derive_regressor

    unloaded, loaded, mass = UR10E_PAYLOAD
    fits = []
    t0 = time.perf_counter()
    for name in (unloaded, loaded):
        arm = replace(ur10e_arm(repo, out / Path(name).stem, name), velocity=velocity)
        robot, actuators, log = load(arm)
        regressor = derive_regressor(robot)
        fits.append(identify(log, robot, actuators, regressor=regressor, mechanics_only=True,
                             settings=IdentifySettings(effort_offset=True)))  # fmt: skip
    wall = time.perf_counter() - t0
    full = (regressor.base or regressor).full_names
    last = full[-1 - robot.n].split("[")[1].rstrip("]")  # 10 per link, then J per joint
    own = [j for j, f in enumerate(full) if f.endswith(f"[{last}]")]
    m_index = full.index(f"m[{last}]")
    B = fits[0].base.B
    assert np.array_equal(B, fits[1].base.B)
    others = [j for j in own if j != m_index]
    rows = []
    for k in range(B.shape[0]):
        if B[k, m_index] == 0 or np.any(B[k, others] != 0):
            continue
        a, b = fits[0].base_fit, fits[1].base_fit
        if a.held[k] or b.held[k]:
            continue
        d = float(b.beta[k] - a.beta[k])
        sd = float(np.hypot(a.beta_std[k], b.beta_std[k]))
        expected = float(B[k, m_index] * mass)
        rows.append({"beta": fits[0].base.names[k], "coefficient": float(B[k, m_index]),
                     "delta": d, "sigma": sd, "expected": expected,
                     "z": (d - expected) / sd})  # fmt: skip
    c = np.array([r["coefficient"] for r in rows])
    d = np.array([r["delta"] for r in rows])
    w = 1.0 / np.array([r["sigma"] for r in rows]) ** 2
    m_hat = float(np.sum(w * c * d) / np.sum(w * c * c))
    m_sd = float(1.0 / np.sqrt(np.sum(w * c * c)))
    print(f"UR10e payload: {unloaded} against {loaded} (load {mass} kg at the flange, "
          f"link '{last}'); read + identify both {wall:.1f} s")  # fmt: skip
    print(f"  {'Δβ̂ ± σ':>18s} {'expected':>9s} {'z':>6s}  base parameter")
    for r in rows:
        print(f"  {r['delta']:+9.4f} ± {r['sigma']:.4f} {r['expected']:+9.4f} {r['z']:+6.2f}  "
              f"{r['beta'][:90]}")  # fmt: skip
    print(f"  m̂_p = {m_hat:.3f} ± {m_sd:.3f} kg (known {mass} kg: {100 * (m_hat / mass - 1):+.1f} "
          f"%, {(m_hat - mass) / m_sd:+.2f}σ)")  # fmt: skip
    record = {"logs": [unloaded, loaded], "mass_kg": mass, "link": last, "combinations": rows,
              "mass_estimate_kg": m_hat, "mass_sigma_kg": m_sd, "wall_s": wall}  # fmt: skip
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / _results_name("real_log_ur10e_payload.json", velocity)
    out.write_text(json.dumps(record, indent=2) + "\n")
    return record


def main(argv: list[str]) -> int:
    velocity = "--position-only" not in argv
    argv = [a for a in argv if a != "--position-only"]
    if argv[:1] == ["panda"]:
        if len(argv) != 2 or not (Path(argv[1]) / "exciting_traj_time.txt").is_file():
            print("usage: bench_real_log.py panda RBT_LOG_DIR (panda_arm's docstring)")
            return 2
        run(replace(panda_arm(Path(argv[1]), RESULTS / "panda_log"), velocity=velocity))
        return 0
    if argv[:1] == ["ur10e"]:
        if len(argv) != 2 or not (Path(argv[1]) / "dataset_ur10e").is_dir():
            print("usage: bench_real_log.py ur10e CLONE_DIR (ur10e_arm's docstring)")
            return 2
        run(replace(ur10e_arm(Path(argv[1]), RESULTS / "ur10e_log"), velocity=velocity))
        ur10e_validation(Path(argv[1]), RESULTS / "ur10e_validation", velocity)
        ur10e_payload(Path(argv[1]), RESULTS / "ur10e_payload", velocity)
        return 0
    names = argv or list(ARMS)
    unknown = [a for a in names if a not in ARMS]
    if unknown:
        print(f"unknown arm(s) {', '.join(unknown)}: one of {', '.join(ARMS)}, or panda DIR")
        return 2
    for name in names:
        run(replace(ARMS[name], velocity=velocity))
    return 0


def run(arm: Arm) -> dict:
    """One arm's benchmark: the table printed, the record written and returned."""
    from rledctl.errors import ConfigError
    from rledctl.studies.identify import IdentifySettings, identify, validate_identification
    from rledctl.symbolic.regressor import derive_regressor

    t0 = time.perf_counter()
    robot, actuators, log = load(arm)
    regressor = derive_regressor(robot)
    t_read = time.perf_counter() - t0
    coupled = ()
    if arm.coupled_wrist is not None:
        coupled = (tuple(robot.joint_names[k] for k in arm.coupled_wrist),)
    # a real drive's current offset fitted per row (IdentifySettings.effort_offset)
    settings = IdentifySettings(holdout=HOLDOUT, coupled=coupled, effort_offset=True)
    t1 = time.perf_counter()
    ident = identify(log, robot, actuators, regressor=regressor, settings=settings,
                     mechanics_only=True)  # fmt: skip
    t_ident = time.perf_counter() - t1
    (held,) = ident.holdout
    f_q = ident.cutoffs["position"]
    live = np.array([j not in log.dead for j in robot.joint_names])
    # the scored samples: the held-out end's moving samples, the same for every method
    scored_t = held.t[held.moving]
    full = validate_identification(ident, log, regressor, actuators)
    index = np.searchsorted(full.t, scored_t)
    assert np.array_equal(full.t[index], scored_t)
    measured = full.current_measured[index]
    np.testing.assert_allclose(measured, held.current_measured[held.moving], rtol=0, atol=1e-12)
    # the fitted samples: identify's (IdentifySettings.holdout): before the held-out start less
    # a guard of 3 time constants of the parallel filter
    start = int(np.searchsorted(full.t, held.t[0]))
    guard = math.ceil(3.0 / (0.5 * f_q) / float(np.median(np.diff(full.t))))
    fitted_t = full.t[: max(start - guard, 0)]
    assert fitted_t.size == ident.rows[1].samples
    floor, enbw = noise_floor(log, f_q)
    # at the log's rate: the logged effort itself at the scored samples, the floor the white
    # level over the whole band (0 … fs/2)
    raw = log.I[np.searchsorted(log.t, scored_t)]
    level = noise_floor(log, f_q)[0] ** 2 / enbw
    floor_raw = np.sqrt(level * 0.5 / log.Ts)
    methods = {}

    def both(pred):
        return {
            "normalised_rms": score(measured, pred, floor)[0],
            "normalised_rms_raw": score(raw, pred, floor_raw)[0],
        }

    methods["rledctl"] = {**both(full.current_predicted[index]), "wall_s": t_read + t_ident}
    # the effort channels' lag estimated (--effort-lag auto; off by default): scored on its own
    # conditioned effort (read the lag later), the held-out end's moving samples
    lagged = identify(log, robot, actuators, regressor=regressor, mechanics_only=True,
                      settings=replace(settings, fit_effort_lag=True))  # fmt: skip
    methods["rledctl_lag_auto"] = {
        "normalised_rms": lagged.holdout[0].normalised_rms,
        "effort_lag_s": lagged.cutoffs["effort_lag_s"][0],
    }
    # a column sharp at the reversal beside the smooth Coulomb one (--static-friction; off by
    # default): its held-out end's moving samples
    static = identify(log, robot, actuators, regressor=regressor, mechanics_only=True,
                      settings=replace(settings, static_friction=True))  # fmt: skip
    methods["rledctl_static"] = {"normalised_rms": static.holdout[0].normalised_rms}
    # the physically consistent estimate (--consistent: the SDP; needs cvxpy)
    try:
        t2 = time.perf_counter()
        sdp = identify(log, robot, actuators, regressor=regressor, settings=settings,
                       mechanics_only=True, consistent=True)  # fmt: skip
        wall = time.perf_counter() - t2
        pred = validate_identification(sdp, log, regressor, actuators).current_predicted[index]
        methods["rledctl_consistent"] = {**both(pred), "wall_s": wall}
    except ConfigError as exc:
        methods["rledctl_consistent"] = {"skipped": str(exc), "normalised_rms": None}
    floor_n = score(measured, measured, floor)[1]
    floor_raw_n = score(raw, raw, floor_raw)[1]

    # ---- the CAD model, one scale per joint plus viscous and Coulomb friction (and the
    # coupled drive's columns and the offset where rledctl has them: the same model class)
    nominal = regressor.base or regressor
    alpha_nom = nominal.alpha_ak(robot, actuators.nominal())
    cad = replace(ident, alpha_ak=alpha_nom.copy(), viscous=np.zeros(robot.n),
                  coulomb=np.zeros(robot.n), extra_terms=())  # fmt: skip
    base_check = validate_identification(cad, log, regressor, actuators)
    fit = np.isin(base_check.t, fitted_t)
    stage1, parallel = filtered_rows(log, f_q, ident.settings.trim)
    t1s, q1, v1, a1, _ = stage1
    eps = ident.settings.coulomb_smoothing
    vpar = parallel(v1)
    cpar = parallel(np.tanh(v1 / eps))
    # the chain above is rledctl's: the same filtered effort on the same samples
    np.testing.assert_allclose(parallel(stage1[4]), base_check.current_measured, atol=1e-9)
    alpha_cad, visc, coul = alpha_nom.copy(), np.zeros(robot.n), np.zeros(robot.n)
    extra = [np.zeros(0)] * robot.n if not ident.extra_terms else list(ident.extra_terms)
    others = dict(zip(arm.coupled_wrist or (), (arm.coupled_wrist or ())[::-1], strict=True))
    for i, sl in enumerate(nominal.row_slices):
        if not live[i]:
            continue
        cols = [base_check.current_predicted[:, i], vpar[:, i], cpar[:, i]]
        if i in others:
            o = others[i]
            e = min(ident.cutoffs["coulomb_smoothing"][i], ident.cutoffs["coulomb_smoothing"][o])
            cols += [
                parallel(a1[:, o]),
                parallel(v1[:, o]),
                parallel(np.tanh((v1[:, i] + v1[:, o]) / e)),
            ]
        if len(cols) - 3 < extra[i].size:  # the offset
            cols.append(np.ones(base_check.t.size))
        A = np.column_stack(cols)
        k, b, c, *g = np.linalg.lstsq(A[fit], base_check.current_measured[fit, i], rcond=None)[0]
        alpha_cad[sl] *= k
        visc[i], coul[i] = b, c
        extra[i] = np.asarray(g)
    cad = replace(ident, alpha_ak=alpha_cad, viscous=visc, coulomb=coul,
                  extra_terms=tuple(extra))  # fmt: skip
    pred = validate_identification(cad, log, regressor, actuators).current_predicted[index]
    methods["cad_scaled"] = both(pred)

    # ---- FIGAROH (its regressor with friction, armature, offset; elimination, double QR)
    methods["figaroh"] = figaroh(robot, actuators, regressor, stage1, parallel, base_check,
                                 fit, index, measured, floor, live, raw, floor_raw,
                                 arm.coupled_wrist)  # fmt: skip

    study = residual_study(robot, actuators, log, settings, f_q, full, fit, index, measured,
                           stage1, parallel, live)  # fmt: skip
    joints = [j for j, a in zip(robot.joint_names, live, strict=True) if a]
    dead = ", ".join(log.dead) or "none"
    print(f"{arm.name} log {arm.folder / arm.log}: {log.N} samples, {log.duration:.1f} s, "
          f"fs {1 / log.Ts:.1f} Hz; dead effort channels: {dead}")  # fmt: skip
    clock = log.info["conditioning"].get("clock")
    lags = log.info["conditioning"].get("velocity_lag_s")
    if clock is not None:
        print(f"clock: {clock['method']}, jitter σ {1e3 * clock['jitter_std_s']:.3g} ms")
    if lags:
        print("velocity lag [ms]: " + ", ".join(f"{1e3 * lags[j]:.0f}" for j in robot.joint_names))
    print(
        f"scored: {scored_t.size} held-out moving samples (t {scored_t[0]:.1f}–"
        f"{scored_t[-1]:.1f} s), fitted {fit.sum()}; f_q {f_q:g} Hz, ENBW {enbw:.3g} Hz"
    )
    for key, fl, what in (("normalised_rms_raw", floor_raw_n, "the logged effort (raw)"),
                          ("normalised_rms", floor_n, "in the fit's band (filtered)")):  # fmt: skip
        print(f"held-out normalised RMS, {what}:")
        print(f"  {'joint':18s}" + "".join(f"{m:>20s}" for m in methods) + f"{'floor':>10s}")
        for i, j in enumerate(robot.joint_names):
            if not live[i]:
                continue
            row = "".join(
                f"{m[key][i]:20.3f}" if m.get(key) is not None else f"{'—':>20s}"
                for m in methods.values()
            )
            print(f"  {j:18s}{row}{fl[i]:10.3f}")
    print("what the residual above the floor is made of (item 2): held-out normalised RMS in "
          "the band,\n  each addition fitted per row to rledctl's residual on the fitted "
          "samples (a lower bound\n  on a joint fit's gain); the effort shifted by k samples: "
          "refitted")  # fmt: skip
    print(f"  {'model':34s}" + "".join(f"{j:>14s}" for j in joints))
    for name, row in study.items():
        print(f"  {name:34s}" + "".join(f"{row[j]:14.3f}" for j in joints))
    print(f"  {'noise floor':34s}" + "".join(f"{floor_n[i]:14.3f}" for i in np.flatnonzero(live)))
    paired = None
    if "_prediction" in methods["figaroh"]:
        paired = paired_difference(measured, full.current_predicted[index],
                                   methods["figaroh"].pop("_prediction"))  # fmt: skip
        print("rledctl − FIGAROH, held-out normalised RMS in the band, and its 95 % interval "
              "(moving-block bootstrap over the scored samples):")  # fmt: skip
        for i, j in enumerate(robot.joint_names):
            if live[i]:
                d, lo, hi = paired[i]
                print(f"  {j:18s}{d:+9.4f}  [{lo:+.4f}, {hi:+.4f}]")
    print(f"rledctl read + identify: {t_read + t_ident:.2f} s (goal < 10 s)")
    if "skipped" in methods["figaroh"]:
        print(f"FIGAROH: {methods['figaroh']['skipped']}")
    record = {
        "arm": arm.name,
        "log": _shown(arm.folder / arm.log),
        "joints": joints,
        "holdout": HOLDOUT,
        "scored_samples": int(scored_t.size),
        "noise_floor_normalised": {
            j: float(floor_n[i]) for i, j in enumerate(robot.joint_names) if live[i]
        },  # fmt: skip
        "noise_floor_normalised_raw": {
            j: float(floor_raw_n[i]) for i, j in enumerate(robot.joint_names) if live[i]
        },  # fmt: skip
        "methods": {
            name: {
                **{k: v for k, v in m.items() if not k.startswith("normalised_rms")},
                **{
                    key: None
                    if m.get(key) is None
                    else {j: float(m[key][i]) for i, j in enumerate(robot.joint_names) if live[i]}
                    for key in ("normalised_rms", "normalised_rms_raw")
                },
            }
            for name, m in methods.items()
        },  # fmt: skip
        "wall_s": {"read": t_read, "identify": t_ident},
        "rledctl_minus_figaroh": None
        if paired is None
        else {j: paired[i].tolist() for i, j in enumerate(robot.joint_names) if live[i]},
        "residual_study": study,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / _results_name(arm.results, arm.velocity)
    out.write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {out.relative_to(ROOT)}")
    return record


def _results_name(name: str, velocity: bool) -> str:
    """The results file's name, ``…_position_only.json`` without the velocity channel."""
    return name if velocity else name.replace(".json", "_position_only.json")


def paired_difference(measured, a, b, draws: int = 2000, seed: int = 0) -> np.ndarray:
    """Per joint, the difference of two predictions' normalised RMS over the same samples
    (``a`` − ``b``) and its 95 % interval (n, 3): a moving-block bootstrap over the scored
    samples, blocks of ⌈√N⌉ consecutive samples (the residuals are correlated over several),
    both predictions resampled together (paired), the percentile interval of ``draws``
    resamples. An interval that holds 0 is a difference the held-out end cannot tell."""
    rng = np.random.default_rng(seed)
    N = measured.shape[0]
    L = max(1, math.ceil(math.sqrt(N)))
    starts = np.arange(N - L + 1)

    def nrms(idx, pred):
        m = measured[idx]
        return np.sqrt(np.mean((m - pred[idx]) ** 2, axis=0) / np.mean(m**2, axis=0))

    full = nrms(np.arange(N), a) - nrms(np.arange(N), b)
    stats = np.empty((draws, measured.shape[1]))
    for k in range(draws):
        pick = rng.choice(starts, size=math.ceil(N / L))
        idx = (pick[:, None] + np.arange(L)).ravel()[:N]
        stats[k] = nrms(idx, a) - nrms(idx, b)
    lo, hi = np.percentile(stats, [2.5, 97.5], axis=0)
    return np.column_stack([full, lo, hi])


def residual_study(robot, actuators, log, settings, f_q, full, fit, index, measured, stage1,
                   parallel, live, shifts=(-3, -2, -1, 1, 2, 3)):  # fmt: skip
    """Held-out normalised RMS (in band, per live joint) of rledctl's fit with one change to
    its model class each (docs/real_logs.md, "What the residual is made of"): refitted
    without each of its own additions (the drive offset, the coupled drive); per row, an
    addition's columns (through the same filters) fitted by least squares to rledctl's
    residual on the fitted samples (a lower bound on a joint fit's gain) — a spring (q_i: a
    gravity-compensation spring; its constant is the offset), Stribeck
    (tanh(q̇_i/ε)·exp(−(q̇_i/v_s)²), v_s a tenth of the joint's peak |q̇|), the acceleration's
    filter (q̈_i from q at 2·f_q instead of f_q), all three at once; and the effort shifted by
    k samples against the position (refitted: the effort channel's lag)."""
    from rledctl.studies.identify import identify

    _, q1, v1, _, _ = stage1
    pred0 = full.current_predicted
    res = full.current_measured - pred0
    peak = np.max(np.abs(v1), axis=0)
    # q̈ from the raw q at twice the position filter's band (the fit's q̈: at f_q)
    fs = 1.0 / log.Ts
    sos = scipy.signal.butter(4, min(0.45 * fs, 2.0 * f_q) / (0.5 * fs), output="sos")
    q_wide = scipy.signal.sosfiltfilt(sos, log.q, axis=0, padtype="odd")
    d1 = max(1, int(fs / (10.0 * f_q)))
    q_sharp = np.gradient(np.gradient(q_wide, log.Ts, axis=0), log.Ts, axis=0)[::d1]

    def columns(kind, i):
        if kind == "spring":
            return [q1[:, i] - np.mean(q1[:, i])]
        if kind == "Stribeck":
            vs = 0.1 * max(peak[i], 1e-9)
            return [np.tanh(v1[:, i] / (0.05 * vs)) * np.exp(-((v1[:, i] / vs) ** 2))]
        if kind == "sharper q̈":
            return [q_sharp[:, i]]
        return [c for k in ("spring", "Stribeck", "sharper q̈") for c in columns(k, i)]

    def nrms(pred):
        err = measured - pred[index]
        return np.sqrt(np.mean(err**2, axis=0)) / np.sqrt(np.mean(measured**2, axis=0))

    joints = [j for j, a in zip(robot.joint_names, live, strict=True) if a]
    out = {"rledctl": dict(zip(joints, nrms(pred0)[live].tolist(), strict=True))}
    # what each of rledctl's own additions gives: refitted without it
    without = {"− offset": {"effort_offset": False}}
    if settings.coupled:
        without["− coupled drive"] = {"coupled": ()}
    for name, change in without.items():
        ident = identify(log, robot, actuators, mechanics_only=True,
                         settings=replace(settings, **change))  # fmt: skip
        out[name] = dict(zip(joints, ident.holdout[0].normalised_rms[live].tolist(), strict=True))
    for kind in ("spring", "Stribeck", "sharper q̈", "all three"):
        pred = pred0.copy()
        for i in np.flatnonzero(live):
            C = np.column_stack([parallel(c) for c in columns(kind, i)])
            coef = np.linalg.lstsq(C[fit], res[fit, i], rcond=None)[0]
            pred[:, i] += C @ coef
        out[f"+ {kind}"] = dict(zip(joints, nrms(pred)[live].tolist(), strict=True))
    for k in shifts:  # the effort k samples later than the position: I(t + k·Ts) with q(t)
        N = log.N - abs(k)
        a, b = (slice(0, N), slice(k, k + N)) if k > 0 else (slice(-k, -k + N), slice(0, N))
        moved = replace(log, t=log.t[a], q=log.q[a], I=log.I[b],
                        v=None if log.v is None else log.v[a])  # fmt: skip
        ident = identify(moved, robot, actuators, mechanics_only=True, settings=settings)
        (held,) = ident.holdout
        out[f"effort shifted {k:+d} samples"] = dict(
            zip(joints, held.normalised_rms[live].tolist(), strict=True)
        )
    return out


def figaroh(robot, actuators, regressor, stage1, parallel, base_check, fit, index, measured,
            floor, live, raw, floor_raw, coupled_wrist=None):  # fmt: skip
    """FIGAROH 1.0.2's estimator on the same filtered data (:func:`figaroh_model`), scored by
    the same validation on the held-out samples ``index``. τ = K_N0·I (the log's effort with
    the drives' K_N0)."""
    try:
        t0 = time.perf_counter()
        predict, base_count = figaroh_model(robot, actuators, stage1, parallel,
                                            base_check.current_measured, fit, live,
                                            coupled_wrist)  # fmt: skip
        pred = predict(stage1, parallel)
        wall = time.perf_counter() - t0
    except ImportError as exc:
        return {"skipped": str(exc), "normalised_rms": None}
    return {
        "normalised_rms": score(measured, pred[index], floor)[0],
        "normalised_rms_raw": score(raw, pred[index], floor_raw)[0],
        "base_parameters": base_count,
        "wall_s": wall,
        "_prediction": pred[index],
    }


def figaroh_model(robot, actuators, stage1, parallel, current, fit, live, coupled_wrist=None):
    """FIGAROH 1.0.2's estimate from one log's filtered data and its predictor for any log:
    its joint-torque regressor (Pinocchio's, with viscous, Coulomb sign(q̇), armature and
    offset columns per joint, as its TIAGo example configures), columns through the parallel
    filter, the eliminated (unexcited) columns and its double QR on the ``fit`` samples of
    ``current`` (M, n) [A] (τ = K_N0·I). ``coupled_wrist`` (j5, j6): the three columns its
    TX40 example adds for the motor that turns with both joints (Iam6: q̈_j6 on row j5 and
    q̈_j5 on row j6; fvm6: the same with q̇; fsm6: sign(q̇_j5 + q̇_j6) on both rows). Returns
    (predict, the number of base parameters); predict(stage1, parallel) gives the current
    (M', n) [A] of another log's filtered data (:func:`filtered_rows`). Raises ImportError
    (its message the reason) when FIGAROH is not importable."""
    try:
        import pinocchio as pin
        from figaroh.identification.parameter import get_standard_parameters
        from figaroh.tools.qrdecomposition import QRDecomposer, get_baseIndex
        from figaroh.tools.regressor import (
            build_regressor_basic,
            build_regressor_reduced,
            get_index_eliminate,
        )
    except Exception as exc:  # ImportError, or one of its heavy dependencies failing
        raise ImportError(f"figaroh not importable ({type(exc).__name__}: {exc})") from exc
    model = pin.Model(robot.model)

    class _Robot:  # what FIGAROH's regressor builder reads
        def __init__(self, m):
            self.model, self.data = m, m.createData()

    n = robot.n
    config = {"has_friction": True, "has_actuator_inertia": True, "has_joint_offset": True,
              "act_idxv": list(range(n))}  # fmt: skip

    def columns(stage1, parallel):
        _, q1, v1, a1, _ = stage1
        q_pin = np.array([robot.to_pin_q(x) for x in q1])
        W = build_regressor_basic(_Robot(model), q_pin, v1, a1, config)
        N1 = q1.shape[0]
        if coupled_wrist is not None:
            j5, j6 = coupled_wrist
            extra = np.zeros((W.shape[0], 3))
            sgn = np.sign(v1[:, j5] + v1[:, j6])
            for row, other in ((j5, j6), (j6, j5)):
                block = slice(row * N1, (row + 1) * N1)
                extra[block] = np.column_stack([a1[:, other], v1[:, other], sgn])
            W = np.hstack([W, extra])
        # the parallel filter per joint block of rows (FIGAROH stacks rows joint-major)
        return np.vstack([parallel(W[i * N1 : (i + 1) * N1]) for i in range(n)])

    Wp = columns(stage1, parallel)
    KN0 = np.asarray(actuators.KN0, float)
    tau = np.concatenate([current[:, i] * KN0[i] for i in range(n)])
    M = current.shape[0]
    rows = np.concatenate([i * M + np.flatnonzero(fit) for i in range(n) if live[i]])
    std = get_standard_parameters(model)
    for kind in ("fv", "fs", "ia", "off"):
        for name in model.names[1:]:
            std[f"{kind}_{name}"] = 0.0
    if coupled_wrist is not None:
        std.update({"Iam6": 0.0, "fvm6": 0.0, "fsm6": 0.0})
    idx_e, params_r = get_index_eliminate(Wp[rows], std, 1e-6)
    W_e = build_regressor_reduced(Wp, idx_e)
    _, _, names, phi_b, _ = QRDecomposer().double_decomposition(tau[rows], W_e[rows], params_r,
                                                                 std)  # fmt: skip
    base_idx = sorted(get_baseIndex(W_e[rows], params_r))
    phi_b = np.asarray(phi_b, float)

    def predict(stage1, parallel):
        W_new = build_regressor_reduced(columns(stage1, parallel), idx_e)
        return (W_new[:, base_idx] @ phi_b).reshape(n, -1).T / KN0

    return predict, int(len(base_idx))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
