"""``rledctl check [SCENARIO | ROBOT ACTUATORS]``: the theorem's conditions, the sampled-data
stability, the motors' holding torque and the gains ``gains: auto`` would change."""

from __future__ import annotations

import argparse

from rledctl.cli.common import positive_int, print_json, quiet_stdout
from rledctl.cli.joint_args import add_joint_arguments, apply_joint_selection, joint_selection


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario",
        nargs="?",
        help="scenario YAML (default: the paper case), or a robot (zoo/bundled name or URDF) "
        "followed by its actuator YAML: the scenario `rledctl simulate ROBOT ACTUATORS` runs",
    )
    p.add_argument("actuators", nargs="?", help="actuator YAML (with ROBOT)")
    p.add_argument("--points", type=positive_int, default=12, help="trajectory points linearised")
    add_joint_arguments(p)
    p.add_argument("--json", action="store_true", help="print the report as JSON only")


def run(args: argparse.Namespace) -> int:
    from rledctl.sim.scenario import canonical_scenario_path, load_scenario, scenario_for
    from rledctl.studies.check import check_scenario

    with quiet_stdout(args.json):
        sel = joint_selection(args)
        if args.actuators is not None:
            target = scenario_for(args.scenario, args.actuators, **sel)
        else:
            target = args.scenario or canonical_scenario_path()
            if any(v is not None for v in sel.values()):
                target = apply_joint_selection(load_scenario(target), sel)
        report = check_scenario(target, points=args.points)
    if args.json:
        print_json(report.to_dict())
    else:
        print(report.format())
    return 0 if report.ok else 1
