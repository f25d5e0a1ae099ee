"""``rledctl bench``: the symbolic pass and the loop timed against Pinocchio (ratios), quick
(under a minute; ``--full``: the long run, ~10 minutes); ``rledctl bench [SCENARIO | ROBOT
ACTUATORS] --law FILE[:NAME]``: a user's law timed against the redesign on the scenario (the
paper case when omitted). ``--out DIR`` also writes ``DIR/bench.json``."""

from __future__ import annotations

import argparse
import sys

from rledctl.cli.common import add_deprecated_alias, print_json, print_table, quiet_stdout
from rledctl.cli.output_args import add_output_arguments, output_file
from rledctl.cli.robot_args import add_target_arguments, scenario_from_target


def configure(p: argparse.ArgumentParser) -> None:
    add_target_arguments(p)
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--full",
        action="store_true",
        help="the long run (~10 min on 2 cores): N = 2000 samples, 5 repeats, the 300-plant "
        "sweep on 2 workers, tune with a fresh compile cache, 1000 s of peak memory, ... "
        "(default: the quick run, under a minute; every row says what it ran)",
    )
    # the quick run is the default: --quick of an earlier release says so
    add_deprecated_alias(mode, "--quick", "the quick run is the default", "quick", nargs=0)
    p.add_argument(
        "--robots",
        nargs="+",
        default=["two_link", "ur5", "panda"],
        metavar="ROBOT",
        help="robots to benchmark (default: two_link ur5 panda)",
    )
    p.add_argument(
        "--law",
        metavar="FILE[:NAME]",
        help="only time this law against the redesign on SCENARIO: a plugin file and the law "
        "it registers (NAME may be left out if it registers one), or a controller YAML "
        "{plugin, name, gains}",
    )
    # (its own dest: argparse sets an omitted optional positional after the options)
    add_deprecated_alias(p, "--scenario", "bench SCENARIO --law FILE[:NAME]", "scenario")
    add_output_arguments(p, "bench", "prints")


def run(args: argparse.Namespace) -> int:
    from rledctl.bench.core import result_lines, result_rows, to_json
    from rledctl.bench.run import run_benchmarks

    def progress(msg: str) -> None:
        print(f"rledctl bench: {msg}", file=sys.stderr, flush=True)

    if args.target is None and getattr(args, "scenario", None) is not None:
        args.target = args.scenario  # the deprecated --scenario S
    with quiet_stdout(args.json):
        if args.law is not None:
            from rledctl.bench.laws import bench_law

            scenario = scenario_from_target("bench", args)
            result = bench_law(args.law, scenario, quick=not args.full, progress=progress)
        elif args.target is not None:
            from rledctl.errors import ConfigError

            raise ConfigError("bench SCENARIO: only with --law FILE[:NAME]")
        else:
            result = run_benchmarks(robots=tuple(args.robots), full=args.full, progress=progress)
    path = output_file(args, "bench", None, "bench.json", (".json",))
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(to_json(result) + "\n")
    if args.json:
        print_json(result)
    else:
        head, foot = result_lines(result)
        print("\n".join(head))
        print_table(*result_rows(result))
        print("\n".join(foot))
    return 0
