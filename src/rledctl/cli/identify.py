"""``rledctl identify LOG... (SCENARIO | ROBOT ACTUATORS) --out DIR [--validate LOG]``.

Reads the logs (CSV, a saved result directory, or a ROS 2 bag:
:func:`rledctl.logs.readers.load_log`), identifies the electrics, α_ak and friction
(:func:`rledctl.studies.identify.identify`), predicts the validation logs, and writes the
identified actuators, the scenario whose controller starts from the estimate and the
report into DIR atomically (:func:`rledctl.studies.identify_report.write_identification`).
A log that cannot be used is one line and exit 2, with nothing written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rledctl.cli.common import positive_float, print_json
from rledctl.cli.output_args import add_output_arguments

_LOG_SUFFIXES = (".csv", ".db3", ".mcap")


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "paths",
        nargs="+",
        metavar="PATH",
        help="LOG... SCENARIO.yaml, or LOG... ROBOT ACTUATORS.yaml: logs (CSV, result "
        "directories, ROS 2 bags), then a scenario or a robot and its actuator file",
    )
    p.add_argument(
        "--validate", action="append", default=[], metavar="LOG", help="a validation log"
    )
    p.add_argument(
        "--consistent",
        action="store_true",
        help="physically consistent estimate (pseudo-inertia ⪰ 0 per link, regularised toward "
        "the CAD values; needs the 'identify' extra: cvxpy, clarabel)",
    )
    add_output_arguments(
        p,
        "the summary",
        "output directory",
        required=True,
        force="replace an existing output",
        figures=True,
    )
    p.add_argument(
        "--mechanics-only",
        action="store_true",
        help="identify from q (q̇ where logged) and the effort alone, no voltages: the "
        "electrics are the actuator file's with its declared δ",
    )
    p.add_argument(
        "--effort",
        metavar="KIND[*SCALE[,SCALE...]]",
        help="what the logs' effort holds: current [A] (I_<joint>) or torque [N·m] "
        "(tau_<joint>), or effort_<joint> either way, times one factor or one per joint "
        "(the sign included), e.g. current*0.001 or torque*1,-1,1",
    )
    p.add_argument(
        "--holdout",
        type=float,
        metavar="F",
        help="share of each log's end held out of the fit and predicted (moving samples, "
        "beside the noise floor)",
    )
    p.add_argument("--trim", type=float, metavar="S", help="seconds dropped at each log end")
    p.add_argument(
        "--electrical-cutoff", type=positive_float, metavar="HZ", help="electrical filter"
    )
    p.add_argument("--mechanical-cutoff", type=positive_float, metavar="HZ", help="position filter")
    p.add_argument("--joint-states", metavar="TOPIC", help="bag: sensor_msgs/JointState topic")
    p.add_argument(
        "--current-field",
        metavar="FIELD[*SCALE]",
        help="bag: the JointState field holding the currents (effort or velocity) and the "
        "factor to A, e.g. effort*0.001",
    )
    p.add_argument(
        "--voltage-topic",
        metavar="TOPIC",
        help="bag: voltage commands (JointState effort, or Float64MultiArray in joint order)",
    )


def run(args: argparse.Namespace) -> int:
    from rledctl.errors import ConfigError
    from rledctl.logs.readers import load_log
    from rledctl.model.actuators import load_actuators
    from rledctl.sim.scenario import load_scenario, read_yaml, scenario_for
    from rledctl.studies.identify import IdentifySettings, identify, validate_identification
    from rledctl.studies.identify_report import write_identification

    paths = list(args.paths)
    last = Path(paths[-1])
    scenario = None
    if last.suffix in (".yaml", ".yml") and last.is_file():
        data = read_yaml(last, "file")
        if isinstance(data, dict) and "robot" in data:
            scenario = load_scenario(last)
            logs = paths[:-1]
    if scenario is None:
        if len(paths) < 3:
            raise ConfigError(
                "identify: give LOG... then a scenario .yaml, or LOG... ROBOT ACTUATORS.yaml"
            )
        scenario = scenario_for(paths[-2], paths[-1])
        logs = paths[:-2]
    if not logs:
        raise ConfigError("identify: no log given (LOG... before the scenario or robot)")
    for p in logs:
        if not Path(p).exists():
            raise ConfigError(f"{p}: log not found")
    robot = scenario.build_robot()
    actuators = load_actuators((scenario.base_dir / scenario.spec.actuators).resolve(), robot)
    bag = _bag_topics(args)
    settings = {}
    for key in ("trim", "electrical_cutoff", "mechanical_cutoff", "holdout"):
        if getattr(args, key) is not None:
            settings[key] = getattr(args, key)
    # everything is read and computed before anything is written
    read = {"effort": _effort(args.effort), "mechanics_only": args.mechanics_only}
    train = [load_log(p, robot, actuators, bag, **read) for p in logs]
    checks = [load_log(p, robot, actuators, bag, **read) for p in args.validate]
    from rledctl.symbolic.regressor import derive_regressor

    regressor = derive_regressor(robot)
    ident = identify(
        train,
        robot,
        actuators,
        regressor=regressor,
        settings=IdentifySettings(**settings),
        consistent=args.consistent,
        mechanics_only=args.mechanics_only,
    )
    for line in ident.warnings:
        print(f"warning: {line}", file=sys.stderr)
    validations = [validate_identification(ident, log, regressor, actuators) for log in checks]
    files = write_identification(
        ident,
        args.out,
        actuators,
        scenario=scenario,
        validations=validations,
        force=args.force,
        figures=not args.no_figures,
    )
    if args.json:
        print_json(
            {
                "out": str(args.out),
                "files": {
                    k: [str(x) for x in v] if isinstance(v, list) else str(v)
                    for k, v in files.items()
                },
                "poorly_excited": list(ident.poorly_excited),
                "structurally_zero": list(ident.structurally_zero),
                "unexcited": list(ident.unexcited),
                "warnings": list(ident.warnings),
                "holdout": [v.to_dict() for v in ident.holdout or []],
                "delta": ident.delta().tolist(),
                "validation": [v.to_dict() for v in validations],
            }
        )
        return 0
    _print_summary(ident, validations, files)
    return 0


def _effort(text):
    """``KIND[*SCALE[,SCALE...]]`` → an EffortSpec (None when not given)."""
    if not text:
        return None
    from rledctl.errors import ConfigError
    from rledctl.logs.joint_log import EffortSpec

    kind, _, scale = text.partition("*")
    try:
        factors = tuple(float(x) for x in scale.split(",")) if scale else (1.0,)
    except ValueError:
        raise ConfigError(f"--effort: {scale!r} is not a factor or a list of them") from None
    return EffortSpec(kind.strip(), factors if len(factors) > 1 else factors[0])


def _bag_topics(args):
    if not (args.joint_states or args.current_field or args.voltage_topic):
        return None
    from rledctl.logs.bags import BagTopics

    kw = {}
    if args.joint_states:
        kw["joint_states"] = args.joint_states
    if args.voltage_topic:
        kw["voltage_topic"] = args.voltage_topic
    if args.current_field:
        field, _, scale = args.current_field.partition("*")
        kw["current_field"] = field.strip()
        if scale:
            kw["current_scale"] = positive_float(scale)
    return BagTopics(**kw)


def _print_summary(ident, validations, files) -> None:
    from rledctl.cli.common import print_table
    from rledctl.formats import format_value as fmt

    rows = []
    for i, j in enumerate(ident.joint_names):
        sd = ident.electrical_std[i]
        rows.append(
            [
                j,
                f"{fmt(ident.L[i])} ± {sd[0]:.1g}",
                f"{fmt(ident.R[i])} ± {sd[1]:.1g}",
                f"{fmt(ident.Ke[i])} ± {sd[2]:.1g}",
                fmt(ident.current_noise[i]),
            ]
        )
    print(f"{ident.robot}: identified from {len(ident.logs)} log(s)")
    print_table(["joint", "L [H]", "R [Ω]", "Ke [V·s/rad]", "σ_I [A]"], rows)
    m = ident.alpha_ak.size
    print(
        f"α_ak: {m} parameters; poorly excited: "
        + (", ".join(ident.poorly_excited) if ident.poorly_excited else "none")
    )
    for word in ("structurally_zero", "unexcited"):
        held = getattr(ident, word)
        if held:
            print(f"{word.replace('_', ' ')} (held at the nominal model): {len(held)}")
    for v in [*validations, *(ident.holdout or [])]:
        ratio = ", ".join(fmt(x) for x in v.current_rms)
        floor = ", ".join(fmt(x) for x in v.noise_floor)
        print(f"validation {v.source}: current RMS per joint [A]: {ratio} (noise floor {floor})")
    print(f"written: {files['actuators'].parent}/ ({', '.join(p.name for p in _flat(files))})")


def _flat(files):
    for v in files.values():
        yield from (v if isinstance(v, list) else [v])
