"""Benchmark rledctl identify (a 7-dof, 20 s, 1 kHz log; FIGAROH beside it where installed)
and write benchmarks/results/identify.json; with ``--independent``, the whole-arm
identification on logs of the independently written plant (tests/independent_plant.py)
against FIGAROH and the per-row fit, written to benchmarks/results/identify_independent.json.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_identify.py --robots panda  # the 7-dof arms only
    .venv/bin/python benchmarks/bench_identify.py --independent [--seeds 20] [--arms ur5,panda,iiwa]
        [--duration 24] [--trajectory multisine|excite]

(``--quick`` only says that the quick run does not run it.) The same function as the identify
row of ``rledctl bench --full`` (:mod:`rledctl.bench.identify`);
FIGAROH is optional (``pip install 'rledctl[compare]'`` or ``pip install figaroh``): without
it the second row (and the independent study's FIGAROH columns) say why.

The independent study, per arm and seed: the plant is Pinocchio's model of the URDF (its
own build, the non-arm joints locked by ``buildReducedModel``) with every link's inertia
× U(0.7, 1.3), the rated payload off the flange axis (lever U(0.05, 0.12), U(−0.05, 0.05),
U(0.05, 0.12) m), motors L, R, J ±20 %, K_e, K_N ±10 %, viscous U(0.5, 2) N·m·s/rad and
Coulomb U(0.2, 0.8) N·m friction, 17-bit encoders, 10 mA current noise, its own 1 kHz PD +
feed-forward voltage law with a ±2 V dither (RK4 at 4 substeps), a multi-sine about the
reference posture (24 s: ``--duration``; 8 s in the studies before, where the payload
entries' σ was 1.3–2.5 %); a second log of the same plant on another multi-sine (8 s) for
validation. ``--trajectory excite``: the identification log on rledctl's own excitation of
the nominal arm instead (``excitation_of`` of tests/independent_plant.py:
``design_excitation``, one period of ``--duration``, one start, 40 iterations; one per arm,
every seed's plant on it), the validation log the multi-sine still. Measured at 8 s, 20 seeds
(tests/test_identify_base.py's study on it): payload-carrying median / worst 0.11 / 0.59 %
(ur5), 0.35 / 1.47 % (panda), 0.08 / 0.28 % (iiwa), 0.17 / 1.43 % (xArm7) — the 8 s
multi-sine's 0.84 / 3.55, 0.61 / 3.51, 0.41 / 0.89, 0.71 / 1.80 % — Π on every seed, but the
coverage 80.5 / 79.6 / 90.4 / 79.9 % (the multi-sine's 93.5 / 93.2 / 91.1 / 93.0 %).
Measured: the whole-arm fit's α_ak (the current log, mechanics only: its voltages say only
that the current is sampled under a held voltage) against α_a/K_N of the
plant — payload-carrying entries (the worst one's σ and each one's error/σ: bias or
variance), all significant entries, the 95 % intervals' coverage, Π;
the base parameters β from the torque log τ = K_N·I_measured, rledctl's and FIGAROH's
(its ``build_regressor_basic`` with friction and armature, column elimination, double QR,
least squares) on the same filtered data, each against the plant's own base parameters; the
validation RMS of the second log over three floors: the fit's residual σ on its own log
(``validation_ratio_to_floor``: the identification log's noise), the floor ``identify``
reports for the validated log (``validation_ratio_to_log_floor``: ``Validation.log_floor``,
that log's rows refitted on their own columns) and the noise the validation log really
carries, computed without the fit (``truth_floor`` of tests/independent_plant.py: what the
plant's own parameters leave on that log through the same filters;
``validation_ratio_to_truth_floor``; ``log_floor_over_truth_floor`` how well the second
predicts it) — the trajectories differ, so their noise does (up to 1.6× on the iiwa's
wrist); the per-joint
gains k̂_i = K_N0,i/K̂_N,i against the plant's, with their σ.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rledctl.bench.run import script_main

RESULTS = Path(__file__).resolve().parent / "results" / "identify.json"
INDEPENDENT = Path(__file__).resolve().parent / "results" / "identify_independent.json"
TESTS = Path(__file__).resolve().parent.parent / "tests"

#: arm → (robot source, payload [kg] ≈ its rating)
ARMS = {
    "ur5": ("ur5", 5.0),
    "panda": ("panda", 3.0),
    "iiwa": (str(TESTS / "data" / "corpus" / "kuka_iiwa.urdf"), 7.0),
    # not tuned for (the check on an arm the study was not developed on)
    "xarm7": ("xarm7", 3.5),
    "ur10": ("ur10", 10.0),
}


def independent_study(
    arms, seeds: int, duration: float = 24.0, first_seed: int = 0, trajectory: str = "multisine"
) -> dict:
    """The study of the module docstring; returns the JSON-able record. ``trajectory``:
    ``"multisine"`` (each seed its own) or ``"excite"`` (rledctl's own excitation of the
    nominal arm, ``excitation_of`` of tests/independent_plant.py, one per arm, every seed's
    plant on it)."""
    sys.path.insert(0, str(TESTS))
    from independent_plant import excitation_of, independent_logs, truth_floor

    from rledctl.logs.joint_log import JointLog
    from rledctl.model.actuators import load_actuators
    from rledctl.model.robot import load_robot
    from rledctl.studies.identify import IdentifySettings, identify, validate_identification
    from rledctl.studies.sizing import init_robot
    from rledctl.symbolic.regressor import derive_regressor, full_parameters

    record = {"arms": {}, "seeds": seeds, "duration_s": duration, "trajectory": trajectory}
    for arm in arms:
        source, mass = ARMS[arm]
        robot = load_robot(source)
        with tempfile.TemporaryDirectory() as tmp:
            info = init_robot(source, Path(tmp))
            actuators = load_actuators(info["actuators"], robot)
        reg = derive_regressor(robot)
        last = _last_body(reg)
        rows = []
        desired, design = None, {}
        if trajectory == "excite":
            t0 = time.perf_counter()
            excitation = excitation_of(robot, actuators, reg, duration)
            desired = excitation.trajectory.evaluate
            design = {
                "design_s": time.perf_counter() - t0,
                "condition_number": excitation.criterion.condition_number,
                "peak_velocity": excitation.peaks["qd_dot"].tolist(),
                "peak_acceleration": excitation.peaks["qd_ddot"].tolist(),
            }
        for seed in range(first_seed, first_seed + seeds):
            t0 = time.perf_counter()
            model, true, (b, c), logs = independent_logs(
                robot,
                actuators,
                mass,
                seed,
                duration,
                validation_seed=10_000 + seed,
                validation_duration=8.0,
                trajectory=desired,
            )
            sim_s = time.perf_counter() - t0
            true_act = dataclasses.replace(actuators, J=true.J)
            alpha_a = reg.alpha_a(model, true_act)
            truth = alpha_a / reg.expand_rows(true.KN)
            (t, q, I, u), (t2, q2, I2, u2) = logs
            names = robot.joint_names
            # the voltages only say the current is sampled under a held voltage (identify's
            # held_voltage_current); the electrics come from the actuator file (mechanics only)
            log = JointLog(t=t, q=q, I=I, u=u, joint_names=names, source=f"<{arm} {seed}>")
            check = JointLog(t=t2, q=q2, I=I2, u=u2, joint_names=names, source="<check>")
            out = {"seed": seed, "simulation_s": sim_s}
            for mode, whole in (("whole_arm", True), ("per_row", False)):
                t1 = time.perf_counter()
                ident = identify(
                    log,
                    robot,
                    actuators,
                    regressor=reg,
                    mechanics_only=True,
                    settings=IdentifySettings(whole_arm=whole),
                )
                wall = time.perf_counter() - t1
                out[mode] = _alpha_scores(ident, truth, reg, last, wall)
                v = validate_identification(ident, check, reg, actuators)
                out[mode]["validation_ratio_to_floor"] = (v.current_rms / v.noise_floor).tolist()
                floor = truth_floor(ident, check, reg, actuators, truth, (b, c), true)
                out[mode]["validation_ratio_to_truth_floor"] = (v.current_rms / floor).tolist()
                out[mode]["validation_ratio_to_log_floor"] = (v.current_rms / v.log_floor).tolist()
                out[mode]["log_floor_over_truth_floor"] = (v.log_floor / floor).tolist()
                if whole:
                    out[mode].update(_gain_scores(ident, actuators, true, reg))
                out[mode]["parameters"] = (
                    int(ident.base.r) if ident.base is not None else int(ident.alpha_ak.size)
                )
            # the torque log: both tools from τ = K_N·I (the same data)
            KN0 = np.asarray(actuators.KN0, float)
            tau = I * true.KN
            tlog = JointLog(t=t, q=q, I=tau / KN0, u=None, joint_names=names, source="<torque>")
            ident = identify(tlog, robot, actuators, regressor=reg, mechanics_only=True)
            beta_true = ident.base.of(full_parameters(model, true.J))
            friction_true = np.column_stack([b, c])
            out["base_rledctl"] = _relative(ident.base_fit.beta, beta_true)
            out["base_rledctl"]["count"] = int(ident.base.r)
            out["friction_rledctl_rel_error_max"] = float(
                np.max(np.abs(ident.base_fit.friction * KN0[:, None] / friction_true - 1))
            )
            out["base_figaroh"] = _figaroh(robot, model, true, (b, c), tlog, tau, ident, check)
            rows.append(out)
            print(_line(arm, out), flush=True)
        record["arms"][arm] = {"seeds": rows, "summary": _summary(rows), "excitation": design}
        print(arm, json.dumps(record["arms"][arm]["summary"]), flush=True)
    return record


def _gain_scores(ident, actuators, true, reg):
    """The whole-arm fit's per-joint gains k̂_i = K_N0,i/K̂_N,i against the plant's (both
    with the gauge Σ ln k = 0), their σ, and the rotor-inertia entries J[·] of α_ak."""
    KN0 = np.asarray(actuators.KN0, float)
    k_true = KN0 / true.KN
    k_true = k_true / np.exp(np.mean(np.log(k_true)))
    fit = ident.base_fit
    err = np.log(fit.gain / k_true)
    rotor = [k for k, p in enumerate(reg.parameter_names) if p.split(": ", 1)[1].startswith("J[")]
    return {
        "gain_log_error": err.tolist(),
        "gain_std": fit.gain_std.tolist(),
        "rotor": {reg.parameter_names[k]: float(ident.alpha_ak[k]) for k in rotor},
        "prior_weight": float(fit.prior_weight),
    }


def _last_body(reg):
    return reg.full_names[10 * (reg.n - 1)].split("[", 1)[1].rstrip("]")


def _alpha_scores(ident, truth, reg, last, wall):
    est = ~ident.held
    sig = np.zeros(truth.size, bool)
    for sl in reg.row_slices:
        sig[sl] = np.abs(truth[sl]) > 0.05 * np.abs(truth[sl]).max()
    carrying = np.array(
        [
            p.split(": ", 1)[1].startswith(
                tuple(f"{c}[{last}]" for c in ("m", "mc_x", "mc_y", "mc_z"))
            )
            for p in reg.parameter_names
        ]
    )
    rel = np.abs(ident.alpha_ak / np.where(truth != 0, truth, np.nan) - 1)
    lo, hi = ident.confidence_interval()
    plo, phi = ident.projection_box()
    inside = ((lo <= truth) & (truth <= hi))[est]
    # the payload-carrying entries' error over their σ: bias (|z| ≫ 1) or variance
    pay = np.flatnonzero(carrying & sig & est)
    z_pay = (ident.alpha_ak[pay] - truth[pay]) / np.maximum(ident.alpha_ak_std[pay], 1e-300)
    worst = int(pay[np.nanargmax(rel[pay])])
    return {
        "wall_s": wall,
        "payload_rel_error_max": float(np.nanmax(rel[carrying & sig & est])),
        "payload_worst": {
            "name": reg.parameter_names[worst],
            "rel_error": float(ident.alpha_ak[worst] / truth[worst] - 1),
            "rel_std": float(ident.alpha_ak_std[worst] / abs(truth[worst])),
        },
        "payload_z": z_pay.tolist(),
        "significant_rel_error_median": float(np.nanmedian(rel[sig & est])),
        "significant_rel_error_max": float(np.nanmax(rel[sig & est])),
        "covered": int(inside.sum()),
        "intervals": int(inside.size),
        "in_Pi": bool(np.all((plo <= truth) & (truth <= phi))),
        "z_max": float(
            np.max(np.abs((ident.alpha_ak - truth) / np.maximum(ident.alpha_ak_std, 1e-300))[est])
        ),
    }


def _relative(estimate, truth):
    big = np.abs(truth) > 0.05 * np.max(np.abs(truth))
    rel = np.abs(estimate[big] / truth[big] - 1.0)
    return {"rel_error_median": float(np.median(rel)), "rel_error_max": float(np.max(rel))}


def _figaroh(robot, model, true, friction, tlog, tau, ident, check):
    """FIGAROH's base parameters from the same filtered q, q̇, q̈ and τ (module docstring)."""
    try:
        import pinocchio as pin
        from figaroh.identification.parameter import get_standard_parameters
        from figaroh.tools.qrdecomposition import QRDecomposer
        from figaroh.tools.regressor import (
            build_regressor_basic,
            build_regressor_reduced,
            get_index_eliminate,
        )
    except Exception as exc:  # not installed, or a heavy dependency failing
        return {"skipped": f"figaroh not importable ({type(exc).__name__}: {exc})"}
    import scipy.signal

    class _Robot:
        def __init__(self, m):
            self.model, self.data = m, m.createData()

    n = robot.n
    cutoff = ident.cutoffs["position"]
    Ts = float(tlog.t[1] - tlog.t[0])
    sos = scipy.signal.butter(4, cutoff / (0.5 / Ts), output="sos")
    q = scipy.signal.sosfiltfilt(sos, tlog.q, axis=0)
    v = np.gradient(q, Ts, axis=0)
    a = np.gradient(v, Ts, axis=0)
    tau_f = scipy.signal.sosfiltfilt(sos, tau, axis=0)
    step = max(1, int(1.0 / (Ts * 2.5 * cutoff)))
    edge = int(0.5 / Ts)
    sel = slice(edge, tlog.N - edge, step)
    q, v, a, tau_f = q[sel], v[sel], a[sel], tau_f[sel]
    config = {"has_friction": True, "has_actuator_inertia": True, "act_idxv": list(range(n))}
    t0 = time.perf_counter()
    q_pin = np.array([robot.to_pin_q(x) for x in q])
    W = build_regressor_basic(_Robot(pin.Model(robot.model)), q_pin, v, a, config)
    std = get_standard_parameters(model)
    b, c = friction
    # in the order of FIGAROH's extra columns: every fv, then every fs, then every ia
    for j, name in enumerate(model.names[1:]):
        std[f"fv_{name}"] = float(b[j])
    for j, name in enumerate(model.names[1:]):
        std[f"fs_{name}"] = float(c[j])
    for j, name in enumerate(model.names[1:]):
        std[f"ia_{name}"] = float(true.J[j])
    idx_e, params_r = get_index_eliminate(W, std, 1e-6)
    W_e = build_regressor_reduced(W, idx_e)
    _, _, _, phi_b, phi_true = QRDecomposer().double_decomposition(
        tau_f.T.reshape(-1), W_e, params_r, std
    )
    wall = time.perf_counter() - t0
    out = _relative(np.asarray(phi_b, float), np.asarray(phi_true, float))
    out.update(count=int(np.size(phi_b)), wall_s=wall)
    return out


def _line(arm, out):
    w, p = out["whole_arm"], out["per_row"]
    f = out["base_figaroh"]
    fig = (
        f"figaroh {f['rel_error_median']:.4f}/{f['rel_error_max']:.3f} ({f['count']})"
        if "count" in f
        else f.get("skipped", "")
    )
    return (
        f"{arm} s{out['seed']}: payload whole {w['payload_rel_error_max']:.4f} (σ "
        f"{w['payload_worst']['rel_std']:.4f}, z "
        f"{w['payload_worst']['rel_error'] / w['payload_worst']['rel_std']:+.1f}) per-row "
        f"{p['payload_rel_error_max']:.4f}; cover {w['covered']}/{w['intervals']} "
        f"(per-row {p['covered']}/{p['intervals']}); Π {w['in_Pi']}; z_max {w['z_max']:.1f}; "
        f"base rledctl {out['base_rledctl']['rel_error_median']:.4f}/"
        f"{out['base_rledctl']['rel_error_max']:.3f} ({out['base_rledctl']['count']}) {fig}; "
        f"validation/floor max {max(w['validation_ratio_to_floor']):.2f} "
        f"(/truth's floor {max(w['validation_ratio_to_truth_floor']):.2f}; per-row "
        f"{max(p['validation_ratio_to_truth_floor']):.2f}); gain σ max "
        f"{100 * max(w['gain_std']):.2f} %"
    )


def _summary(rows):
    def agg(key, mode):
        return [r[mode][key] for r in rows]

    out = {}
    for mode in ("whole_arm", "per_row"):
        cov = sum(agg("covered", mode)) / max(sum(agg("intervals", mode)), 1)
        out[mode] = {
            "payload_rel_error_max": float(np.max(agg("payload_rel_error_max", mode))),
            "payload_rel_error_median_over_seeds": float(
                np.median(agg("payload_rel_error_max", mode))
            ),
            "significant_rel_error_median": float(
                np.median(agg("significant_rel_error_median", mode))
            ),
            "coverage_95": cov,
            "all_in_Pi": bool(all(agg("in_Pi", mode))),
            "validation_ratio_to_floor_max": float(
                np.max([max(r[mode]["validation_ratio_to_floor"]) for r in rows])
            ),
            "validation_ratio_to_truth_floor_median": float(
                np.median([max(r[mode]["validation_ratio_to_truth_floor"]) for r in rows])
            ),
            "validation_ratio_to_truth_floor_max": float(
                np.max([max(r[mode]["validation_ratio_to_truth_floor"]) for r in rows])
            ),
            "validation_ratio_to_log_floor_max": float(
                np.max([max(r[mode]["validation_ratio_to_log_floor"]) for r in rows])
            ),
            "log_floor_over_truth_floor_range": [
                float(np.min([min(r[mode]["log_floor_over_truth_floor"]) for r in rows])),
                float(np.max([max(r[mode]["log_floor_over_truth_floor"]) for r in rows])),
            ],
            "wall_s_median": float(np.median(agg("wall_s", mode))),
            "parameters": rows[0][mode]["parameters"],
        }
    whole = [r["whole_arm"] for r in rows]
    out["whole_arm"]["gain_std_max"] = float(np.max([max(w["gain_std"]) for w in whole]))
    out["whole_arm"]["gain_log_error_max"] = float(
        np.max([np.max(np.abs(w["gain_log_error"])) for w in whole])
    )
    for tool in ("base_rledctl", "base_figaroh"):
        ok = [r[tool] for r in rows if "rel_error_median" in r[tool]]
        if ok:
            out[tool] = {
                "rel_error_median": float(np.median([x["rel_error_median"] for x in ok])),
                "rel_error_max": float(np.max([x["rel_error_max"] for x in ok])),
                "count": ok[0].get("count"),
            }
        else:
            out[tool] = {"skipped": rows[0][tool].get("skipped", "")}
    return out


def main_independent(argv) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--independent", action="store_true")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--arms", default="ur5,panda,iiwa")
    parser.add_argument("--duration", type=float, default=24.0)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--trajectory", choices=("multisine", "excite"), default="multisine")
    parser.add_argument("--out", default=str(INDEPENDENT))
    args = parser.parse_args(argv)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        record = independent_study(
            args.arms.split(","), args.seeds, args.duration, args.first_seed, args.trajectory
        )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=1, default=float) + "\n")
    print(f"written {out}")
    return 0


if __name__ == "__main__":
    if "--independent" in sys.argv[1:]:
        sys.exit(main_independent(sys.argv[1:]))
    sys.exit(script_main(__doc__.splitlines()[0], RESULTS, benchmarks=["identify"]))
