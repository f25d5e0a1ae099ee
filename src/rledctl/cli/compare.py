"""``rledctl compare [SCENARIO]``: the redesign against the baselines, clean and realistic."""

from __future__ import annotations

import argparse

from rledctl.cli.common import positive_float, print_json, quiet_stdout
from rledctl.cli.output_args import add_output_arguments


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", help="scenario YAML (default: the paper case)")
    p.add_argument("--duration", type=positive_float, metavar="S", help="simulated time [s]")
    p.add_argument("--backend", default="compiled", help="simulation backend (compiled, python)")
    p.add_argument(
        "--sensing",
        choices=("clean", "realistic", "both"),
        default="both",
        help="clean sampling, realistic (2^16 encoder, 1 %% current noise) or both",
    )
    add_output_arguments(p, "the rows")


def run(args: argparse.Namespace) -> int:
    from rledctl.sim.scenario import canonical_scenario_path, load_scenario
    from rledctl.studies.compare import compare, format_comparison

    scenario = load_scenario(args.scenario or canonical_scenario_path())
    sensing = ("clean", "realistic") if args.sensing == "both" else (args.sensing,)
    with quiet_stdout(args.json):
        rows = compare(scenario, sensing=sensing, duration=args.duration, backend=args.backend)
    if args.json:
        print_json({"scenario": scenario.name, "rows": [r.to_dict() for r in rows]})
    else:
        print(f"{scenario.name}: redesign vs baselines")
        print(format_comparison(rows))
    return 0
