"""``rledctl excite [SCENARIO | ROBOT ACTUATORS] [--duration S] [--out DIR]``: an excitation.

Designs the finite-Fourier-series trajectory of the scenario's duration (``--duration``) that
minimises the condition number of the identification regressor within the URDF's and the
actuators' limits (:mod:`rledctl.studies.excite`), simulates the scenario with it on its
plant as the check, writes (into ``--out DIR``, default ``out/excite/<scenario name>``)
``DIR/excitation.yaml`` (the scenario with the excitation as its ``trajectory:``),
``DIR/excitation.csv`` (q_d, q̇_d, q̈_d at Ts for a real arm's streamer), ``DIR/report.json``
and ``DIR/report.txt``, and prints the report.
"""

from __future__ import annotations

import argparse
import sys

from rledctl.cli.common import (
    add_options,
    add_renamed_option,
    positive_float,
    positive_int,
    print_json,
    quiet_stdout,
)
from rledctl.cli.output_args import add_output_arguments, output_dir
from rledctl.cli.robot_args import add_target_arguments, scenario_from_target
from rledctl.cli.run_args import add_run_arguments, add_study_arguments, apply_run

#: The options handed to :func:`rledctl.studies.excite.excite` as given: ``(dest, the
#: keyword it fills there)``.
PASSED = (
    ("backend", "backend"),
    ("margin", "position_margin"),
    ("fraction", "fraction"),
    ("max_acceleration", "max_acceleration"),
    ("span", "span"),
    ("harmonics", "harmonics"),
    ("periods", "periods"),
    ("period", "period"),
    ("criterion", "criterion"),
    ("starts", "starts"),
    ("excitation_seed", "seed"),
    ("budget", "time_budget"),
)

#: excite's own options: ``(flag, add_argument keywords)``, declared in this order.
_OPTIONS = (
    ("--harmonics", dict(type=positive_int, default=5, metavar="H", help="harmonics (default 5)")),
    (
        "--excitation-seed",
        dict(type=int, default=0, metavar="N", help="seed of the random starts (default 0)"),
    ),
    ("--starts", dict(type=positive_int, default=4, metavar="N", help="random starts (default 4)")),
    (
        "--criterion",
        dict(
            choices=("cond", "logdet"),
            default="cond",
            help="minimise the condition number (default) or maximise log det(WᵀW/N)",
        ),
    ),
    (
        "--max-acceleration",
        dict(
            type=positive_float,
            metavar="RAD/S2",
            help="|q̈| bound [rad/s²] per joint (default: assumed 5)",
        ),
    ),
    (
        "--span",
        dict(
            type=positive_float,
            metavar="RAD",
            help="keep every joint within its reference posture ± RAD (no collision model here)",
        ),
    ),
    (
        "--fraction",
        dict(
            type=positive_float,
            default=0.8,
            metavar="F",
            help="share of the velocity, voltage, current and effort limits the estimate may "
            "use (default 0.8)",
        ),
    ),
    (
        "--margin",
        dict(
            type=float,
            default=0.05,
            metavar="M",
            help="fraction of each joint's range kept free at both ends (default 0.05)",
        ),
    ),
    (
        "--start",
        dict(
            choices=("free", "reference"),
            default="free",
            help="q_d(0): chosen by the optimisation (free, default) or the robot's reference "
            "posture; the motion starts and ends there at rest",
        ),
    ),
    (
        "--no-electrical",
        dict(
            action="store_true", help="leave the electrical blocks [İ, I, q̇] out of the criterion"
        ),
    ),
    (
        "--csv-period",
        dict(
            type=positive_float,
            metavar="S",
            help="sample period of excitation.csv [s] (default the scenario's Ts)",
        ),
    ),
)


def configure(p: argparse.ArgumentParser) -> None:
    add_target_arguments(p, controller=True)
    add_run_arguments(p, backend=True)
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
        metavar="S",
        help="the period [s]; the duration must be a whole multiple of it",
    )
    add_study_arguments(p, budget=True, no_sim=True)
    add_options(p, _OPTIONS)
    add_renamed_option(p, "--seed", "--excitation-seed N (the optimisation's random starts)")
    add_output_arguments(p, "excite", "creates")


def run(args: argparse.Namespace) -> int:
    from rledctl.studies.excite import excite, write_excitation

    scenario = apply_run(scenario_from_target("excite", args), args)
    out = output_dir(args, "excite", scenario.name)

    def say(msg: str) -> None:
        print(f"rledctl excite: {msg}", file=sys.stderr, flush=True)

    with quiet_stdout(args.json):
        report = excite(
            scenario,
            scenario.spec.simulation.duration,
            simulate=not args.no_sim,
            start=None if args.start == "free" else args.start,
            electrical=not args.no_electrical,
            progress=None if args.json else say,
            **{keyword: getattr(args, dest) for dest, keyword in PASSED},
        )
        paths = write_excitation(report, out, csv_period=args.csv_period)
    if args.json:
        print_json({"out": {k: str(v) for k, v in paths.items()}, **report.to_dict()})
    else:
        print(report.format())
        print(f"wrote {', '.join(str(p) for p in paths.values())}")
    return 0
