"""``rledctl bench``: the symbolic pass and the loop timed against Pinocchio (ratios), quick
(under a minute; ``--full``: the long run, ~10 minutes); ``rledctl bench --law FILE[:NAME]
[--scenario S]``: a user's law timed against the redesign."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rledctl.cli.common import print_json, quiet_stdout
from rledctl.cli.output_args import add_output_arguments


def configure(p: argparse.ArgumentParser) -> None:
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--full",
        action="store_true",
        help="the long run (~10 min on 2 cores): N = 2000 samples, 5 repeats, the 300-plant "
        "sweep on 2 workers, tune with a fresh compile cache, 1000 s of peak memory, ... "
        "(default: the quick run, under a minute; every row says what it ran)",
    )
    mode.add_argument("--quick", action="store_true", help="the quick run (the default)")
    p.add_argument(
        "--robots",
        nargs="+",
        default=["two_link", "ur5", "panda"],
        metavar="ROBOT",
        help="robots to benchmark (default: two_link ur5 panda)",
    )
    add_output_arguments(
        p, "the result", "also write the JSON result to FILE", type=Path, metavar="FILE"
    )
    p.add_argument(
        "--law",
        metavar="FILE[:NAME]",
        help="only time this law against the redesign: a plugin file and the law it registers "
        "(NAME may be left out if it registers one), or a controller YAML {plugin, name, gains}",
    )
    p.add_argument(
        "--scenario",
        metavar="S",
        help="with --law: the scenario to time it on (default: the paper case)",
    )


def run(args: argparse.Namespace) -> int:
    from rledctl.bench.core import format_table, to_json
    from rledctl.bench.run import run_benchmarks

    def progress(msg: str) -> None:
        print(f"rledctl bench: {msg}", file=sys.stderr, flush=True)

    with quiet_stdout(args.json):
        if args.law is not None:
            from rledctl.bench.laws import bench_law

            result = bench_law(args.law, args.scenario, quick=not args.full, progress=progress)
        elif args.scenario is not None:
            from rledctl.errors import ConfigError

            raise ConfigError("bench --scenario: only with --law FILE[:NAME]")
        else:
            result = run_benchmarks(robots=tuple(args.robots), full=args.full, progress=progress)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(to_json(result) + "\n")
    if args.json:
        print_json(result)
    else:
        print(format_table(result))
    return 0
