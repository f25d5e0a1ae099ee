"""The independent-plant identification study (tests/independent_plant.py) on zoo arms that no
test uses: coverage of the 95 % intervals, Π holding the truth, the payload-carrying error,
validation RMS / truth floor, per arm, over ``--seeds`` seeds.

    .venv/bin/python benchmarks/bench_identify_unseen.py ur3 z1 --seeds 8
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from continuous_plant import continuous_as_revolute  # noqa: E402
from independent_plant import independent_logs, payload_entries, truth_floor  # noqa: E402

from rledctl.logs.joint_log import JointLog, read_log_csv, write_log_csv  # noqa: E402
from rledctl.model.actuators import load_actuators  # noqa: E402
from rledctl.model.robot import load_robot  # noqa: E402
from rledctl.studies.identify import identify, validate_identification  # noqa: E402
from rledctl.studies.sizing import init_robot  # noqa: E402
from rledctl.symbolic.regressor import derive_regressor  # noqa: E402

#: payload [kg] near each arm's rating (UR3 3 kg, UR10 10 kg, Unitree Z1 1 kg nominal,
#: Kinova Gen3 lite-ish / Jaco 2 kg, Reach Bravo 7 ≈ 2 kg at full reach)
RATING = {"ur3": 3.0, "ur10": 10.0, "z1": 1.0, "kinova": 2.0, "bravo7_no_ee": 2.0}


def study(arm, mass, seeds, log_s=8.0, verbose=True, q_reference=None, wrapped=False):
    """Per-arm numbers of the study over ``seeds`` (dict); ``q_reference`` (n,) [rad]: the
    posture the multi-sines swing about instead of the robot file's; ``wrapped``: both logs
    with the continuous joints' angles wrapped to (−π, π] (as many drivers report them),
    written to CSV and read back by read_log_csv (which validates them) before identify."""
    robot = load_robot(arm)
    if q_reference is not None:
        robot = dataclasses.replace(robot, q_reference=np.asarray(q_reference, float))
    with tempfile.TemporaryDirectory() as tmp:
        actuators = load_actuators(init_robot(arm, Path(tmp))["actuators"], robot)
    reg = derive_regressor(robot)
    inside = total = box_misses = 0
    payload, ratio, own_ratio, zmax, errors = [], [], [], [], []
    names = robot.joint_names
    for seed in seeds:
        t0 = time.perf_counter()
        try:
            with continuous_as_revolute():
                model, true, (b, c), logs = independent_logs(
                    robot,
                    actuators,
                    mass,
                    seed,
                    log_s,
                    validation_seed=10_000 + seed,
                    validation_duration=8.0,
                )
            (t, q, I, u), (t2, q2, I2, u2) = logs
            log = JointLog(t=t, q=q, I=I, u=u, joint_names=names, source=f"<{arm} {seed}>")
            check = JointLog(t=t2, q=q2, I=I2, u=u2, joint_names=names, source="<check>")
            if wrapped:
                log, check = (through_wrapped_csv(x, robot) for x in (log, check))
            ident = identify(log, robot, actuators, regressor=reg, mechanics_only=True)
            truth = reg.alpha_a(model, dataclasses.replace(actuators, J=true.J))
            truth = truth / reg.expand_rows(true.KN)
            est = ~ident.held
            lo, hi = ident.confidence_interval()
            ok = (lo <= truth) & (truth <= hi)
            inside += int(np.sum(ok[est]))
            total += int(est.sum())
            z = np.abs(ident.alpha_ak - truth) / np.where(
                ident.alpha_ak_std > 0, ident.alpha_ak_std, np.inf
            )
            zmax.append(float(np.max(z[est])))
            plo, phi = ident.projection_box()
            miss = ~((plo <= truth) & (truth <= phi))
            box_misses += int(miss.any())
            sel = payload_entries(ident, truth, reg)
            pe = np.abs(ident.alpha_ak[sel] / truth[sel] - 1)
            payload.append(float(np.max(pe)) if pe.size else np.nan)
            v = validate_identification(ident, check, reg, actuators)
            floor = truth_floor(ident, check, reg, actuators, truth, (b, c), true)
            ratio.append(float(np.max(v.current_rms / floor)))
            own_ratio.append(float(np.max(v.current_rms / v.log_floor)))
            if verbose:
                worst = np.array(reg.parameter_names)[sel][np.argmax(pe)] if pe.size else "-"
                wz = z[sel][np.argmax(pe)] if pe.size else np.nan
                wsd = (
                    (ident.alpha_ak_std[sel] / np.abs(truth[sel]))[np.argmax(pe)]
                    if pe.size
                    else np.nan
                )
                worst = f"{worst}; z {wz:.1f}, σ/|truth| {wsd:.4f}"
                missed = np.array(reg.parameter_names)[miss][:3]
                box = f"MISS {missed}" if miss.any() else "ok"
                print(
                    f"  {arm} seed {seed}: cover {np.mean(ok[est]):.3f} ({est.sum()} est) "
                    f"max|z| {zmax[-1]:.1f} Π {box} "
                    f"payload {payload[-1]:.4f} ({worst}) val/floor {ratio[-1]:.2f} "
                    f"val/logfloor {own_ratio[-1]:.2f} "
                    f"per-joint {np.round(v.current_rms / floor, 2)} "
                    f"[{time.perf_counter() - t0:.0f} s]",
                    flush=True,
                )
        except Exception as exc:  # noqa: BLE001 - a study reports what fails
            errors.append((seed, f"{type(exc).__name__}: {exc}"))
            print(f"  {arm} seed {seed}: ERROR {type(exc).__name__}: {exc}", flush=True)
            if verbose:
                traceback.print_exc()
    return {
        "arm": arm,
        "mass": mass,
        "seeds": len(seeds),
        "coverage": inside / total if total else np.nan,
        "inside": inside,
        "total": total,
        "box_misses": box_misses,
        "payload_median": float(np.nanmedian(payload)) if payload else np.nan,
        "payload_max": float(np.nanmax(payload)) if payload else np.nan,
        "val_ratio_max": float(np.max(ratio)) if ratio else np.nan,
        "own_ratio_max": float(np.max(own_ratio)) if own_ratio else np.nan,
        "errors": errors,
    }


def through_wrapped_csv(log, robot):
    """``log`` with its continuous joints wrapped to (−π, π], through a CSV and read_log_csv."""
    cont = [i for i, k in enumerate(robot.joint_types) if k == "continuous"]
    q = log.q.copy()
    q[:, cont] = np.angle(np.exp(1j * q[:, cont]))
    with tempfile.TemporaryDirectory() as tmp:
        path = write_log_csv(dataclasses.replace(log, q=q), Path(tmp) / "log.csv")
        back = read_log_csv(path, robot)
    print(f"    {log.source}: wraps unwrapped {back.info.get('unwrapped', {})}", flush=True)
    return back


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("arms", nargs="*", default=list(RATING))
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--first", type=int, default=0)
    p.add_argument("--mass", type=float, default=None)
    p.add_argument("--duration", type=float, default=8.0, help="identification log [s]")
    p.add_argument("--wrapped", action="store_true", help="continuous joints logged wrapped")
    p.add_argument("--q-reference", type=float, nargs="+", default=None)
    a = p.parse_args(argv)
    for arm in a.arms:
        seeds = range(a.first, a.first + a.seeds)
        mass = a.mass or RATING[arm]
        r = study(arm, mass, seeds, a.duration, q_reference=a.q_reference, wrapped=a.wrapped)
        print(
            f"{arm} ({r['mass']} kg, {r['seeds']} seeds): coverage {r['coverage']:.3f} "
            f"({r['inside']}/{r['total']}); Π misses {r['box_misses']}; payload median "
            f"{r['payload_median']:.4f} max {r['payload_max']:.4f}; validation/floor max "
            f"{r['val_ratio_max']:.2f}, /log floor max {r['own_ratio_max']:.2f}; "
            f"errors {r['errors']}",
            flush=True,
        )


if __name__ == "__main__":
    main()
