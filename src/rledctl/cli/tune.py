"""``rledctl tune [SCENARIO | ROBOT ACTUATORS] [--out DIR]``: gains beyond ``gains: auto``.

The scenario's controller is ``hybrid``. Searches the design's constants (γ, κ/γ, Γ scale,
σ scale, per-joint Γ) for the fastest certified convergence of the linearised sampled-data
loop, refines with short compiled simulations (:mod:`rledctl.studies.tune`), writes the
scenario with the tuned gains (and the certificate and the rule-vs-tuned report as comments)
to ``DIR/<name>_tuned.yaml`` (``--robust``: ``DIR/<name>_robust.yaml``; ``DIR`` by default
``out/tune/<name>``) and prints the report.
"""

from __future__ import annotations

import argparse
import sys

from rledctl.cli.common import add_switches, positive_float, print_json, quiet_stdout
from rledctl.cli.output_args import add_output_arguments, output_dir, output_file
from rledctl.cli.robot_args import add_target_arguments, scenario_from_target
from rledctl.cli.run_args import add_run_arguments, add_study_arguments, apply_run
from rledctl.cli.sensing_args import add_sensing_arguments, apply_sensing
from rledctl.cli.uncertainty_args import add_uncertainty_arguments, apply_uncertainty


def configure(p: argparse.ArgumentParser) -> None:
    add_target_arguments(p)
    add_run_arguments(p)
    add_study_arguments(p, points=True, budget=True, no_sim=True)
    p.add_argument(
        "--min-decay",
        type=positive_float,
        default=2.0,
        metavar="RATE",
        help="certified margin: every oscillatory mode of the linearised loop decays at least "
        "this fast [1/s] (|z| ≤ 1 − margin, margin = 1 − exp(−RATE·Ts); default 2)",
    )
    p.add_argument(
        "--chatter",
        type=positive_float,
        default=2.0,
        metavar="X",
        help="each joint's TV(u)/s at most X × the rule's (default 2)",
    )
    add_switches(
        p,
        (
            ("--quick", "a small search (fewer knobs and simulations)"),
            (
                "--robust",
                "tune over the declared uncertainty (the scenario's uncertainty: section or the "
                "options below): each candidate runs on sampled plants and the set's vertices "
                "in ensembles; the worst case (or --quantile) is minimised, the winner "
                "certified at the vertices",
            ),
        ),
    )
    p.add_argument(
        "--quantile",
        type=float,
        metavar="Q",
        help="with --robust: minimise this quantile of the last-quarter RMS instead of the worst",
    )
    add_sensing_arguments(p)
    add_uncertainty_arguments(p)
    add_output_arguments(p, "tune", "creates")


def run(args: argparse.Namespace) -> int:
    from rledctl.studies.tune import TuneSettings, tune, write_tuned_scenario

    scenario = scenario_from_target("tune", args)
    scenario = apply_run(apply_sensing(apply_uncertainty(scenario, args), args), args)
    if args.robust:
        return _run_robust(scenario, args)
    chosen = {
        "min_decay": args.min_decay,
        "chatter": args.chatter,
        "points": args.points,
        "time_budget": args.budget,
        "refine": not args.no_sim,
    }
    if args.quick:
        chosen["points"] = min(args.points, TuneSettings.quick().points)
        settings = TuneSettings.quick(**chosen)
    else:
        settings = TuneSettings(**chosen)
    return _search(scenario, args, "tune", tune, settings, write_tuned_scenario, "tuned")


def _run_robust(scenario, args: argparse.Namespace) -> int:
    from rledctl.studies.tune import RobustTuneSettings, tune_robust, write_robust_scenario

    chosen: dict = {"time_budget": args.budget}
    if args.quantile is not None:
        chosen["quantile"] = args.quantile
    if args.samples is not None:
        chosen["samples"] = args.samples
    if args.duration:
        chosen["duration"] = args.duration
    if args.quick:
        chosen.update(moves=RobustTuneSettings().moves[:2], hard=2, points=2)
    settings = RobustTuneSettings(**chosen)
    return _search(
        scenario, args, "tune --robust", tune_robust, settings, write_robust_scenario, "robust"
    )


def _search(scenario, args, label: str, search, settings, write, suffix: str) -> int:
    """Run ``search(scenario, settings, progress)``, write its scenario with ``write`` to
    ``<name>_<suffix>.yaml`` in ``--out DIR`` (default ``out/tune/<name>``: the rule of
    :mod:`rledctl.cli.output_args`), and print the report (or ``--json``)."""
    default = output_dir(args, "tune", scenario.name)
    out = output_file(args, "tune", default, f"{scenario.name}_{suffix}.yaml", (".yaml", ".yml"))

    def say(msg: str) -> None:
        print(f"rledctl {label}: {msg}", file=sys.stderr, flush=True)

    with quiet_stdout(args.json):
        report = search(scenario, settings, progress=None if args.json else say)
        out.parent.mkdir(parents=True, exist_ok=True)  # once there is something to write
        path = write(scenario, report, out)
    if args.json:
        print_json({"out": str(path), **report.to_dict()})
    else:
        print(report.format())
        print(f"wrote {path}")
    return 0
