"""``rledctl excite SCENARIO | ROBOT ACTUATORS --duration T --out DIR``: an excitation trajectory.

Designs the finite-Fourier-series trajectory that minimises the condition number of the
identification regressor within the URDF's and the actuators' limits
(:mod:`rledctl.studies.excite`), simulates the scenario with it on its plant as the check,
writes ``DIR/excitation.yaml`` (the scenario with the excitation as its ``trajectory:``),
``DIR/excitation.csv`` (q_d, q̇_d, q̈_d at Ts for a real arm's streamer), ``DIR/report.json``
and ``DIR/report.txt``, and prints the report.
"""

from __future__ import annotations

import argparse
import sys

from rledctl.cli.common import (
    add_renamed_option,
    positive_float,
    positive_int,
    print_json,
    quiet_stdout,
)
from rledctl.cli.output_args import add_output_arguments
from rledctl.cli.robot_args import add_target_arguments, scenario_from_target

#: The options handed to :func:`rledctl.studies.excite.excite` as given: each one's ``dest``
#: is the keyword it fills there (``--margin`` → ``position_margin``, ``--budget`` →
#: ``time_budget``).
PASSED = (
    "backend",
    "position_margin",
    "fraction",
    "max_acceleration",
    "span",
    "harmonics",
    "periods",
    "period",
    "criterion",
    "starts",
    "seed",
    "time_budget",
)


def configure(p: argparse.ArgumentParser) -> None:
    add_target_arguments(p, required=True)
    p.add_argument(
        "--duration", type=positive_float, required=True, metavar="T", help="total time [s]"
    )
    periods = p.add_mutually_exclusive_group()
    periods.add_argument(
        "--periods",
        type=positive_int,
        metavar="K",
        help="whole periods in the duration: period T/K (default 1)",
    )
    periods.add_argument(
        "--period",
        type=positive_float,
        metavar="P",
        help="the period [s]; the duration must be a whole multiple of it",
    )
    p.add_argument(
        "--harmonics", type=positive_int, default=5, metavar="H", help="harmonics (default 5)"
    )
    p.add_argument(
        "--excitation-seed",
        dest="seed",
        type=int,
        default=0,
        metavar="S",
        help="seed of the optimisation's random starts (default 0)",
    )
    add_renamed_option(p, "--seed", "--excitation-seed S (the optimisation's random starts)")
    p.add_argument(
        "--starts", type=positive_int, default=4, metavar="N", help="random starts (default 4)"
    )
    p.add_argument(
        "--budget",
        dest="time_budget",
        type=positive_float,
        default=60.0,
        metavar="S",
        help="wall seconds of optimisation after which no start begins (default 60)",
    )
    p.add_argument(
        "--criterion",
        choices=("cond", "logdet"),
        default="cond",
        help="minimise the condition number (default) or maximise log det(WᵀW/N)",
    )
    p.add_argument(
        "--max-acceleration",
        type=positive_float,
        metavar="A",
        help="|q̈| bound [rad/s²] per joint (default: assumed 5)",
    )
    p.add_argument(
        "--span",
        type=positive_float,
        metavar="RAD",
        help="keep every joint within its reference posture ± RAD (no collision model here)",
    )
    p.add_argument(
        "--fraction",
        type=positive_float,
        default=0.8,
        metavar="F",
        help="share of the velocity, voltage, current and effort limits the estimate may use "
        "(default 0.8)",
    )
    p.add_argument(
        "--margin",
        dest="position_margin",
        type=float,
        default=0.05,
        metavar="M",
        help="fraction of each joint's range kept free at both ends (default 0.05)",
    )
    p.add_argument(
        "--start",
        choices=("free", "reference"),
        default="free",
        help="q_d(0): chosen by the optimisation (free, default) or the robot's reference "
        "posture; the motion starts and ends there at rest",
    )
    p.add_argument(
        "--no-electrical",
        action="store_true",
        help="leave the electrical blocks [İ, I, q̇] out of the criterion",
    )
    p.add_argument("--no-sim", action="store_true", help="skip the check by closed-loop simulation")
    p.add_argument(
        "--backend",
        choices=("compiled", "python"),
        default="compiled",
        help="backend of the simulated check (default compiled)",
    )
    p.add_argument(
        "--csv-period",
        type=positive_float,
        metavar="S",
        help="sample period of excitation.csv [s] (default the scenario's Ts)",
    )
    add_output_arguments(p, "the report", "directory for the files", required=True)


def run(args: argparse.Namespace) -> int:
    from rledctl.studies.excite import excite, write_excitation

    scenario = scenario_from_target("excite", args)

    def say(msg: str) -> None:
        print(f"rledctl excite: {msg}", file=sys.stderr, flush=True)

    with quiet_stdout(args.json):
        report = excite(
            scenario,
            args.duration,
            simulate=not args.no_sim,
            start=None if args.start == "free" else args.start,
            electrical=not args.no_electrical,
            progress=None if args.json else say,
            **{name: getattr(args, name) for name in PASSED},
        )
        paths = write_excitation(report, args.out, csv_period=args.csv_period)
    if args.json:
        print_json({"out": {k: str(v) for k, v in paths.items()}, **report.to_dict()})
    else:
        print(report.format())
        print(f"wrote {', '.join(str(p) for p in paths.values())}")
    return 0
