"""``rledctl compare [SCENARIO | ROBOT ACTUATORS]``: the redesign against the baselines, clean
and realistic, as one table (:func:`rledctl.studies.compare.comparison_rows`)."""

from __future__ import annotations

import argparse

from rledctl.cli.common import print_json, print_table, quiet_stdout
from rledctl.cli.output_args import add_output_arguments
from rledctl.cli.robot_args import add_target_arguments, scenario_from_target
from rledctl.cli.run_args import add_run_arguments, apply_run


def configure(p: argparse.ArgumentParser) -> None:
    add_target_arguments(p, plant=True)
    add_run_arguments(p, backend=True)
    p.add_argument(
        "--sensing",
        choices=("clean", "realistic", "both"),
        default="both",
        help="clean sampling, realistic (2^16 encoder, 1 %% current noise) or both (default)",
    )
    add_output_arguments(p, "compare")


def run(args: argparse.Namespace) -> int:
    from rledctl.studies.compare import compare, comparison_rows

    scenario = apply_run(scenario_from_target("compare", args), args)
    if args.no_urdf_friction:
        scenario = scenario.without_urdf_friction()
    sensing = ("clean", "realistic") if args.sensing == "both" else (args.sensing,)
    with quiet_stdout(args.json):
        rows = compare(scenario, sensing=sensing, backend=args.backend)
    if args.json:
        print_json({"scenario": scenario.name, "rows": [r.to_dict() for r in rows]})
    else:
        print(f"{scenario.name}: redesign vs baselines")
        print_table(*comparison_rows(rows, scenario.build_robot().joint_names))
    return 0
