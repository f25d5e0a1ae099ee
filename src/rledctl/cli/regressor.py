"""``rledctl regressor ROBOT``: the augmented regressor's rows; ``--check`` against Pinocchio."""

from __future__ import annotations

import argparse
import sys

from rledctl.cli.common import (
    add_deprecated_alias,
    add_renamed_option,
    positive_int,
    print_json,
    print_table,
    quiet_stdout,
)
from rledctl.cli.output_args import add_output_arguments
from rledctl.cli.robot_args import add_joint_arguments, add_robot_argument, joint_selection
from rledctl.formats import format_value as fmt

_CHECK_LABELS = {
    "Y_vs_regressor": "Y vs pin.computeJointTorqueRegressor (first 10n columns)",
    "Y_pi_vs_rnea": "Y·π vs pin.rnea",
    "phi_alpha_vs_rnea": "Φa·α_a vs pin.rnea with armature J ~ U[0.01, 0.5]",
    "phi_outside_blocks": "largest |Φa| entry outside its row block",
}


def configure(p: argparse.ArgumentParser) -> None:
    add_robot_argument(p)
    p.add_argument(
        "--check",
        action="store_true",
        # the number is rledctl.symbolic.validation.CHECK_TOL (not imported here: `rledctl
        # --help` loads no numerics; tests/test_docs.py holds the two equal)
        help="check Y, Y·π and Φa·α_a against Pinocchio (tolerance 1e-10)",
    )
    p.add_argument(
        "--check-samples",
        type=positive_int,
        default=200,
        metavar="N",
        help="random (q, v, a) of the check (default 200)",
    )
    add_deprecated_alias(p, "--samples", "--check-samples N", "check_samples", type=positive_int)
    p.add_argument(
        "--check-seed",
        type=int,
        default=0,
        metavar="N",
        help="seed of the check's random states (default 0)",
    )
    add_renamed_option(p, "--seed", "--check-seed N (the check's random states)")
    add_joint_arguments(p)
    add_output_arguments(p, "regressor")


def run(args: argparse.Namespace) -> int:
    from rledctl.model.robot import load_robot
    from rledctl.symbolic.regressor import derive_regressor
    from rledctl.symbolic.validation import CHECK_TOL, check_regressor

    with quiet_stdout(args.json):
        robot = load_robot(args.robot, **joint_selection(args))
        reg = derive_regressor(robot)
        check = check_regressor(reg, args.check_samples, args.check_seed) if args.check else None
    rows = []
    for i, sl in enumerate(reg.row_slices):
        prefix = f"tau{i + 1}: "
        names = [nm.removeprefix(prefix) for nm in reg.parameter_names[sl]]
        rows.append({"joint": robot.joint_names[i], "m_i": reg.row_sizes[i], "parameters": names})
    out = {
        "robot": robot.name,
        "urdf": str(robot.urdf_path),
        "format": robot.file_format,
        "n": robot.n,
        "joint_names": list(robot.joint_names),
        "joint_types": list(robot.joint_types),
        "locked_joints": list(robot.locked_joints),
        "m_total": reg.m_total,
        "row_sizes": list(reg.row_sizes),
        "rows": rows,
        "derivation_time_s": reg.derivation_time_s,
    }
    if check is not None:
        out["check"] = check
    if args.json:
        print_json(out)
    else:
        _print_regressor(out)
    if check is not None and not check["ok"]:
        bad = [k for k, e in check["errors"].items() if not e <= CHECK_TOL]
        print(
            f"rledctl: regressor check failed for {robot.name}: {', '.join(bad)} "
            f"exceed {fmt(CHECK_TOL, 6)}",
            file=sys.stderr,
        )
        return 1
    return 0


def _print_regressor(out: dict) -> None:
    print(f"robot     {out['robot']}  ({out['urdf']})")
    joints = ", ".join(
        f"{j} ({t})" for j, t in zip(out["joint_names"], out["joint_types"], strict=True)
    )
    print(f"joints    n = {out['n']}: {joints}")
    if out["locked_joints"]:
        print(f"locked    {', '.join(out['locked_joints'])}")
    sizes = ", ".join(str(m) for m in out["row_sizes"])
    print(f"Σm_i      {out['m_total']}  (row sizes m_i: {sizes})")
    print(
        f"derived   in {fmt(out['derivation_time_s'])} s "
        "(symbolic RNEA + per-row base-parameter reduction)"
    )
    for i, row in enumerate(out["rows"]):
        print(f"\nrow {i + 1} ({row['joint']}, m_{i + 1} = {row['m_i']}):")
        print_table(["k", "parameter"], [[str(k + 1), n] for k, n in enumerate(row["parameters"])])
    check = out.get("check")
    if check is None:
        return
    tol = fmt(check["tolerance"], 6)
    print(
        f"\ncheck against Pinocchio over {check['samples']} random (q, v, a), "
        f"seed {check['seed']}, tolerance {tol}:"
    )
    print_table(
        ["identity", "error", ""],
        [
            [_CHECK_LABELS[key], fmt(err, 4), "ok" if err <= check["tolerance"] else "FAILED"]
            for key, err in check["errors"].items()
        ],
    )
    print(
        f"all identities hold to {tol}" if check["ok"] else f"CHECK FAILED: an error exceeds {tol}"
    )
