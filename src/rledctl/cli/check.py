"""``rledctl check [SCENARIO]``: the theorem's conditions and the sampled-data stability."""

from __future__ import annotations

import argparse

from rledctl.cli.common import positive_int, print_json, quiet_stdout


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", help="scenario YAML (default: the paper case)")
    p.add_argument("--points", type=positive_int, default=12, help="trajectory points linearised")
    p.add_argument("--json", action="store_true", help="print the report as JSON only")


def run(args: argparse.Namespace) -> int:
    from rledctl.sim.scenario import canonical_scenario_path
    from rledctl.studies.check import check_scenario

    with quiet_stdout(args.json):
        report = check_scenario(args.scenario or canonical_scenario_path(), points=args.points)
    if args.json:
        print_json(report.to_dict())
    else:
        print(report.format())
    return 0 if report.ok else 1
