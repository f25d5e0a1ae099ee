"""``rledctl check [SCENARIO | ROBOT ACTUATORS]``: the theorem's conditions, the sampled-data
stability, the motors' holding torque and the gains ``gains: auto`` would change."""

from __future__ import annotations

import argparse

from rledctl.cli.common import positive_int, print_json, quiet_stdout
from rledctl.cli.output_args import add_output_arguments
from rledctl.cli.robot_args import add_target_arguments, scenario_from_target
from rledctl.cli.sensing_args import add_sensing_arguments, apply_sensing
from rledctl.cli.uncertainty_args import add_uncertainty_arguments, apply_uncertainty


def configure(p: argparse.ArgumentParser) -> None:
    add_target_arguments(p, plant=True)
    p.add_argument("--points", type=positive_int, default=12, help="trajectory points linearised")
    add_sensing_arguments(p)
    add_uncertainty_arguments(p)
    add_output_arguments(p, "the report")


def run(args: argparse.Namespace) -> int:
    from rledctl.studies.check import check_scenario

    with quiet_stdout(args.json):
        target = scenario_from_target("check", args)
        target = apply_sensing(apply_uncertainty(target, args), args)
        if args.no_urdf_friction:
            target = target.without_urdf_friction()
        report = check_scenario(target, points=args.points)
    if args.json:
        print_json(report.to_dict())
    else:
        print(report.format())
    return 0 if report.ok else 1
