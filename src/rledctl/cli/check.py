"""``rledctl check [SCENARIO | ROBOT ACTUATORS]``: the theorem's conditions, the sampled-data
stability, the motors' holding torque and the gains ``gains: auto`` would change; ``--ts``,
``--duration`` and ``--controller`` check the scenario as they would make it run."""

from __future__ import annotations

import argparse

from rledctl.cli.common import print_json, quiet_stdout
from rledctl.cli.output_args import add_output_arguments
from rledctl.cli.robot_args import add_target_arguments, scenario_from_target
from rledctl.cli.run_args import add_run_arguments, add_study_arguments, apply_run
from rledctl.cli.sensing_args import add_sensing_arguments, apply_sensing
from rledctl.cli.uncertainty_args import add_uncertainty_arguments, apply_uncertainty


def configure(p: argparse.ArgumentParser) -> None:
    add_target_arguments(p, controller=True, plant=True)
    add_run_arguments(p)
    add_study_arguments(p, points=True)
    add_sensing_arguments(p)
    add_uncertainty_arguments(p)
    add_output_arguments(p, "check")


def run(args: argparse.Namespace) -> int:
    from rledctl.studies.check import check_scenario

    with quiet_stdout(args.json):
        target = scenario_from_target("check", args)
        target = apply_run(apply_sensing(apply_uncertainty(target, args), args), args)
        if args.no_urdf_friction:
            target = target.without_urdf_friction()
        report = check_scenario(target, points=args.points)
    if args.json:
        print_json(report.to_dict())
    else:
        print(report.format())
    return 0 if report.ok else 1
