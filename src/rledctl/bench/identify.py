"""Benchmark of ``rledctl identify`` (part of ``rledctl bench``): a 7-dof, 20 s, 1 kHz log
identified in under 10 s, and FIGAROH on the same data where it is installed.

On each 7-dof robot of the run (panda by default; the others are skipped): ``rledctl init``'s
48 V motors; a plant off the nominal model (link inertia ±30 % alternating, 3 kg off the
flange axis, L and R ±20 %, Ke ±10 %); a 20 s five-harmonic multi-sine excitation about the
reference posture run by the redesign (``gains: auto``) with its sample at 1 kHz (Ts =
1 ms, so u is held over each logged interval), 17-bit encoders and 10 mA current noise;
the log written as CSV. Timed (median of ``repeats``): reading the CSV and
:func:`~rledctl.studies.identify.identify` (the regressor derived and compiled beforehand, as
``rledctl identify`` finds it cached), and ``consistent=True`` once. Context: the estimate's
errors against the plant, and the prediction of a second log.

FIGAROH (``pip install figaroh``; optional — it brings pandas, picos, cvxopt, ndcurves,
meshcat, rospkg) gets the same filtered, decimated positions, velocities and accelerations
and the torques τ = K_N0·I, and identifies its own base parameters (its
``build_regressor_basic`` with friction and rotor inertia, elimination of unexcited
columns, double QR and least squares): its base-parameter errors and torque prediction
RMS sit beside rledctl's in the same row. If it cannot be imported the row says why.
"""

from __future__ import annotations

import math
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from rledctl.bench.core import BenchRow, RobotContext, Settings, full_run_only

#: Wall-time goal of identifying a 7-dof, 20 s, 1 kHz log [s].
GOAL_S = 10.0


def bench_identify(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """The identification benchmark of the module docstring; [] for arms other than 7-dof."""
    what = "wall time of read_log_csv + identify, 20 s log at 1 kHz (and FIGAROH)"
    if (skipped := full_run_only(ctx, settings, "identify", what, dof=7)) is not None:
        return skipped
    from rledctl.logs.joint_log import log_from_result, read_log_csv, write_log_csv
    from rledctl.model.actuators import load_actuators
    from rledctl.sim.run import simulate
    from rledctl.studies.identify import identify, validate_identification
    from rledctl.studies.sizing import init_robot

    duration = 20.0
    repeats = max(3, settings.repeats)
    rows: list[BenchRow] = []
    with tempfile.TemporaryDirectory(prefix="rledctl-bench-identify-") as tmp:
        tmp = Path(tmp)
        res = init_robot(ctx.name, tmp)
        act_file = Path(res["actuators"])
        logs, setups = [], []
        for k, seed in enumerate((1, 2)):
            scenario = _excitation_scenario(ctx, act_file, tmp, duration, seed)
            setup = scenario.build()
            result = simulate(scenario, progress=False)
            log = log_from_result(result, setup.measurement, ctx.robot.joint_types)
            path = write_log_csv(log, tmp / f"log_{k}.csv")
            logs.append(path)
            setups.append(setup)
        setup = setups[0]
        actuators = load_actuators(act_file, ctx.robot)
        ctx.regressor.phi_a_blocks(np.zeros((2, 7)), np.zeros((2, 7)), np.zeros((2, 7)))
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            log = read_log_csv(logs[0], ctx.robot, actuators)
            ident = identify(log, ctx.robot, actuators, regressor=ctx.regressor)
            times.append(time.perf_counter() - t0)
        check = read_log_csv(logs[1], ctx.robot, actuators)
        t0 = time.perf_counter()
        try:
            consistent = identify(
                log, ctx.robot, actuators, regressor=ctx.regressor, consistent=True
            )
            consistent_s = time.perf_counter() - t0
            consistent_note = consistent.consistent["status"]
        except Exception as exc:  # cvxpy absent: say so in the row
            consistent_s, consistent_note = math.nan, f"not run: {exc}"
        plant = setup.plant
        truth = ctx.regressor.alpha_ak(plant.model, plant.actuators)
        significant = _significant(ctx.regressor, truth)
        rel = np.abs(ident.alpha_ak[significant] / truth[significant] - 1.0)
        v = validate_identification(ident, check, ctx.regressor, actuators)
        ours = {
            "alpha_ak_rel_error_median": float(np.median(rel)),
            "alpha_ak_rel_error_max": float(np.max(rel)),
            "significant_parameters": int(significant.sum()),
            "electrical_rel_error_max": {
                k: float(np.max(np.abs(getattr(ident, k) / getattr(plant.actuators, k) - 1)))
                for k in ("L", "R", "Ke")
            },
            "validation_torque_rms_Nm": v.torque_rms.tolist(),
            "coverage_95": float(
                np.mean(np.abs(ident.alpha_ak - truth) <= 1.96 * ident.alpha_ak_std)
            ),
        }
        rows.append(
            BenchRow(
                benchmark="identify",
                robot=ctx.name,
                quantity=f"wall time of read_log_csv + identify, {duration:g} s log at 1 kHz",
                value=statistics.median(times),
                unit="s",
                goal=GOAL_S,
                details={
                    "times_s": times,
                    "samples": int(log.N),
                    "parameters": int(ident.alpha_ak.size),
                    "base_parameters": None if ident.base is None else int(ident.base.r),
                    "consistent_s": consistent_s,
                    "consistent": consistent_note,
                    "rledctl": ours,
                },
            )
        )
        rows.append(_figaroh_row(ctx, log, check, ident, setup, actuators, ours))
    return rows


# --------------------------------------------------------------------------- helpers


def _excitation_scenario(ctx, act_file: Path, tmp: Path, duration: float, seed: int):
    import yaml

    from rledctl.sim.scenario import load_scenario

    robot = ctx.robot
    n = robot.n
    q_ref = robot.q_reference
    lo = np.where(np.isfinite(robot.q_lower), robot.q_lower, -1e9)
    hi = np.where(np.isfinite(robot.q_upper), robot.q_upper, 1e9)
    amp = np.minimum(0.5, 0.8 * np.minimum(q_ref - lo, hi - q_ref))
    traj = tmp / f"excite_{seed}.csv"
    _multisine(traj, q_ref, amp, duration, seed)
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    last = [f.name for f in robot.model.frames if f.parentJoint == robot.model.njoints - 1]
    doc = {
        "name": f"{ctx.name}_excite_{seed}",
        "robot": ctx.name,
        "actuators": str(act_file),
        "plant": {
            "inertia_scale": (1.0 + 0.3 * sign).tolist(),
            "payload": {"mass": 3.0, "frame": last[-1], "offset": [0.1, 0.0, 0.1]},
            "electrical": {
                "L_scale": (1 + 0.2 * sign).tolist(),
                "R_scale": (1 - 0.2 * sign).tolist(),
                "Ke_scale": (1 + 0.1 * sign).tolist(),
                "voltage_limit": 48.0,
            },
        },
        "trajectory": {"type": "csv", "path": traj.name},
        "initial": {"q_offset": 0.0, "q_dot": "desired"},
        "controller": {"name": "hybrid", "gains": "auto"},
        "simulation": {"Ts": 1e-3, "duration": duration, "log_every": 1, "max_current": 1e4},
        "measurement": {"encoder_counts": 131072, "current_noise_std": 0.01, "seed": seed},
    }
    path = tmp / f"excite_{seed}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return load_scenario(path)


def _multisine(path: Path, offset, amplitude, duration: float, seed: int) -> None:
    """A five-harmonic multi-sine (0.2 Hz fundamental) per joint, ramped in and out, as a
    ``t,q1..qn`` trajectory CSV sampled at 100 Hz."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration + 1e-9, 0.01)
    ks = np.arange(1, 6)
    q = np.empty((t.size, len(offset)))
    for i in range(len(offset)):
        a = rng.uniform(0.5, 1.0, ks.size) / ks
        phase = rng.uniform(0.0, 2.0 * np.pi, ks.size)
        x = (a * np.sin(2 * np.pi * 0.2 * (1 + 0.13 * i) * np.outer(t, ks) + phase)).sum(1)
        q[:, i] = x / np.max(np.abs(x))
    w = np.clip(np.minimum(t, duration - t) / 0.4, 0.0, 1.0)
    q = offset + amplitude * (w * w * (3 - 2 * w))[:, None] * q
    header = "t," + ",".join(f"q{i + 1}" for i in range(len(offset)))
    np.savetxt(path, np.column_stack([t, q]), delimiter=",", header=header, comments="")


def _significant(regressor, alpha: np.ndarray) -> np.ndarray:
    """Parameters above 5 % of their row block's largest |α| (the ones a relative error means
    something for)."""
    mask = np.zeros(alpha.size, bool)
    for sl in regressor.row_slices:
        block = np.abs(alpha[sl])
        mask[sl] = block > 0.05 * block.max(initial=0.0)
    return mask


def _filtered(log, cutoff: float):
    """q, q̇, q̈ and I through one zero-phase Butterworth at ``cutoff``, decimated to
    2.5·cutoff and trimmed (0.5 s per end): what both tools are given."""
    import scipy.signal

    sos = scipy.signal.butter(4, cutoff / (0.5 / log.Ts), output="sos")
    q = scipy.signal.sosfiltfilt(sos, log.q, axis=0)
    v = np.gradient(q, log.Ts, axis=0)
    a = np.gradient(v, log.Ts, axis=0)
    current = scipy.signal.sosfiltfilt(sos, log.I, axis=0)
    step = max(1, int(1.0 / (log.Ts * 2.5 * cutoff)))
    edge = int(0.5 / log.Ts)
    sel = slice(edge, log.N - edge, step)
    return q[sel], v[sel], a[sel], current[sel]


def _figaroh_row(ctx, log, check, ident, setup, actuators, ours) -> BenchRow:
    row = BenchRow(
        benchmark="identify_vs_figaroh",
        robot=ctx.name,
        quantity="FIGAROH on the same filtered data: median relative base-parameter error",
        value=math.nan,
        unit="ratio",
        details={"rledctl": ours},
    )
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
        row.details["skipped"] = (
            f"figaroh not importable ({type(exc).__name__}: {exc}); pip install figaroh "
            "(it needs pandas, picos, cvxopt, ndcurves, meshcat and rospkg)"
        )
        row.quantity = f"FIGAROH: {row.details['skipped']}: not measured"
        return row
    model = setup.plant.model  # the plant's true inertias: FIGAROH's truth for its base set

    class _Robot:  # what FIGAROH's regressor builder reads
        def __init__(self, m):
            self.model, self.data = m, m.createData()

    config = {"has_friction": True, "has_actuator_inertia": True, "act_idxv": list(range(7))}
    n = ctx.robot.n
    KN0 = np.asarray(actuators.KN0, float)
    cutoff = ident.cutoffs["position"]

    def regressor_and_torque(lg):
        q, v, a, current = _filtered(lg, cutoff)
        q_pin = np.array([ctx.robot.to_pin_q(x) for x in q])
        W = build_regressor_basic(_Robot(pin.Model(ctx.robot.model)), q_pin, v, a, config)
        tau = (current * KN0).T.reshape(-1)  # joint-major rows, as FIGAROH stacks them
        return W, tau

    t0 = time.perf_counter()
    W, tau = regressor_and_torque(log)
    true_std = get_standard_parameters(model)
    plant = setup.plant
    b = np.zeros(n) if plant.parameters().get("viscous") is None else plant.parameters()["viscous"]
    c = np.zeros(n) if "coulomb" not in plant.parameters() else plant.parameters()["coulomb"]
    for j, name in enumerate(model.names[1:]):
        true_std[f"fv_{name}"] = float(b[j])
    for j, name in enumerate(model.names[1:]):
        true_std[f"fs_{name}"] = float(c[j])
    for j, name in enumerate(model.names[1:]):
        true_std[f"ia_{name}"] = float(plant.actuators.J[j])
    idx_e, params_r = get_index_eliminate(W, true_std, 1e-6)
    W_e = build_regressor_reduced(W, idx_e)
    decomposer = QRDecomposer()
    W_b, base, names, phi_b, phi_true = decomposer.double_decomposition(
        tau, W_e, params_r, true_std
    )
    wall = time.perf_counter() - t0
    phi_b, phi_true = np.asarray(phi_b, float), np.asarray(phi_true, float)
    big = np.abs(phi_true) > 0.05 * np.max(np.abs(phi_true))
    rel = np.abs(phi_b[big] / phi_true[big] - 1.0)
    # its prediction of the second log: τ = W_base φ_b with the same base columns (the
    # regrouped columns are combinations of those: W_regroup = W_base β)
    base_idx = sorted(get_baseIndex(W_e, params_r))
    W2, tau2 = regressor_and_torque(check)
    W2e = build_regressor_reduced(W2, idx_e)
    tau2_hat = W2e[:, base_idx] @ phi_b
    err = (tau2 - tau2_hat).reshape(n, -1)
    row.value = float(np.median(rel))
    fig_rms = float(np.max(np.sqrt(np.mean(err**2, axis=1))))
    row.quantity = (
        f"FIGAROH on the same data: median relative base-parameter error (rledctl "
        f"{ours['alpha_ak_rel_error_median']:.3g}); worst-joint validation torque RMS "
        f"{fig_rms:.3g} N·m (rledctl {max(ours['validation_torque_rms_Nm']):.3g}); "
        f"{wall:.2g} s"
    )
    row.details.update(
        {
            "figaroh_wall_s": wall,
            "figaroh_base_parameters": int(phi_b.size),
            "figaroh_rel_error_median": float(np.median(rel)),
            "figaroh_rel_error_max": float(np.max(rel)),
            "figaroh_validation_torque_rms_Nm": np.sqrt(np.mean(err**2, axis=1)).tolist(),
            "note": "FIGAROH identifies torques (τ = K_N0·I) with global base parameters and "
            "no electrics; rledctl the arm's base parameters (shared by the rows, per-joint "
            "K_N0/K_N gains) whose map is the controller's α_ak, the electrics and the "
            "covariance",
        }
    )
    return row


#: Benchmarks of this module, by name (``rledctl bench``).
IDENTIFY_BENCHMARKS = {"identify": bench_identify}
