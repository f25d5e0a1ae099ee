"""``rledctl identify [SCENARIO | ROBOT ACTUATORS] --log LOG... [--validate LOG] [--out DIR]``.

Reads the logs (``--log``, repeated: CSV, a saved result directory, a ROS 2 bag or a ROS 1
``.bag``: :func:`rledctl.logs.readers.load_logs`, a log with gaps split into its stretches),
identifies the electrics, α_ak and friction (:func:`rledctl.studies.identify.identify`),
predicts the validation logs, and writes the
identified actuators, the scenario whose controller starts from the estimate and the
report into DIR (default ``out/identify/<scenario name>``) atomically
(:func:`rledctl.studies.identify_report.write_identification`).
A log that cannot be used is one line and exit 2, with nothing written.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from rledctl.cli.common import add_options, deprecated, positive_float, print_json, print_table
from rledctl.cli.output_args import add_output_arguments, output_dir
from rledctl.cli.robot_args import add_target_arguments, scenario_from_target
from rledctl.formats import format_value as fmt

_LOG_SUFFIXES = (".csv", ".db3", ".mcap")


#: identify's own options: ``(flag, add_argument keywords)``, declared in this order.
def _effort_lag(text: str) -> str | float:
    """``--effort-lag``: ``auto`` or a lag in milliseconds (finite)."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give a lag in milliseconds (e.g. 12.5) or auto"
        ) from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}: the lag must be finite")
    return value


_OPTIONS = (
    (
        "--log",
        dict(
            action="append",
            default=[],
            metavar="LOG",
            help="a log to identify from: a CSV, a result directory, a ROS 2 bag or a ROS 1 "
            ".bag (repeat for several)",
        ),
    ),
    ("--validate", dict(action="append", default=[], metavar="LOG", help="a validation log")),
    (
        "--consistent",
        dict(
            action="store_true",
            help="physically consistent estimate (pseudo-inertia ⪰ 0 per link, regularised "
            "toward the CAD values; needs the 'identify' extra: cvxpy, clarabel)",
        ),
    ),
    (
        "--mechanics-only",
        dict(
            action="store_true",
            help="identify from q (q̇ where logged) and the effort alone, no voltages: the "
            "electrics are the actuator file's with its declared δ",
        ),
    ),
    (
        "--effort",
        dict(
            metavar="KIND[*SCALE[,SCALE...]]",
            help="what the logs' effort holds: current in amperes (I_<joint>) or torque in N·m "
            "(tau_<joint>), or effort_<joint> either way, times one factor or one per joint "
            "(the sign included), e.g. current*0.001 or torque*1,-1,1",
        ),
    ),
    (
        "--holdout",
        dict(
            type=float,
            metavar="F",
            help="share of each log's end held out of the fit and predicted (moving samples, "
            "beside the noise floor)",
        ),
    ),
    ("--trim", dict(type=float, metavar="S", help="time dropped at each end of a log [s]")),
    (
        "--time-unit",
        dict(
            choices=("s", "ms", "us", "ns"),
            default="s",
            help="the unit of a CSV log's t column (default s; ns for the integer nanoseconds "
            "ROS tools write)",
        ),
    ),
    (
        "--coupled",
        dict(
            action="append",
            default=[],
            metavar="JOINT_A,JOINT_B[,RATIO]",
            help="two joints whose drives are coupled (one motor turns with both, a coupled "
            "wrist, at RATIO·q̇_A + q̇_B, RATIO 1 by default): its inertia and friction one set "
            "shared by both rows (repeat for several pairs)",
        ),
    ),
    (
        "--effort-offset",
        dict(
            action="store_true",
            help="fit a constant per joint (a real drive's current offset, an asymmetric "
            "Coulomb level)",
        ),
    ),
    (
        "--static-friction",
        dict(
            action="store_true",
            help="where a joint's Coulomb column came out smooth, add a column sharp at its "
            "reversal (static friction beside the smooth part; off by default)",
        ),
    ),
    (
        "--effort-held",
        dict(
            action="store_true",
            help="the logged effort is a command held over each sample (a controller's torque "
            "or current reference logged where its sample starts): fit its mean about each "
            "stamp (default: a measured effort, sampled at its stamp)",
        ),
    ),
    (
        "--effort-lag",
        dict(
            metavar="auto|MS",
            type=_effort_lag,
            help="the effort channels' lag behind the position [ms], the mechanical rows' "
            "effort read that much later (a logger's delay); auto: estimated, one for all "
            "channels, corrected where significant (check it with --validate: model error "
            "can look like a lag; docs/real_logs.md)",
        ),
    ),
    *(
        (
            f"--{signal}-cutoff",
            dict(
                type=positive_float,
                metavar="HZ",
                help=f"cutoff of the {signal} signals' filter [Hz]",
            ),
        )
        for signal in ("electrical", "mechanical")
    ),
    ("--joint-states", dict(metavar="TOPIC", help="bag: sensor_msgs/JointState topic")),
    (
        "--current-field",
        dict(
            metavar="FIELD[*SCALE]",
            help="bag: the JointState field holding the currents (effort or velocity) and the "
            "factor to amperes, e.g. effort*0.001",
        ),
    ),
    (
        "--voltage-topic",
        dict(
            metavar="TOPIC",
            help="bag: voltage commands (JointState effort, or Float64MultiArray in joint order)",
        ),
    ),
)


def configure(p: argparse.ArgumentParser) -> None:
    add_target_arguments(p)
    # the form of an earlier release, LOG... SCENARIO | LOG... ROBOT ACTUATORS: kept, said
    # deprecated (_read_targets); not in --help
    p.add_argument("earlier_form", nargs="*", help=argparse.SUPPRESS)
    add_options(p, _OPTIONS)
    add_output_arguments(p, "identify", "creates", force=True, figures=True)


def run(args: argparse.Namespace) -> int:
    from rledctl.errors import ConfigError
    from rledctl.logs.readers import load_logs
    from rledctl.model.actuators import load_actuators
    from rledctl.studies.identify import IdentifySettings, identify, validate_identification
    from rledctl.studies.identify_report import write_identification

    scenario, logs = _read_targets(args)
    if not logs:
        raise ConfigError("identify: no log given (--log LOG)")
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
    if args.coupled:
        settings["coupled"] = tuple(_coupled_pair(p) for p in args.coupled)
    if args.effort_offset:
        settings["effort_offset"] = True
    if args.effort_held:
        settings["effort_held"] = True
    if args.static_friction:
        settings["static_friction"] = True
    if args.effort_lag == "auto":
        settings["fit_effort_lag"] = True
    elif args.effort_lag is not None:
        settings["effort_lag"] = 1e-3 * args.effort_lag
    # everything is read and computed before anything is written
    read = {
        "effort": _effort(args.effort),
        "mechanics_only": args.mechanics_only,
        "time_unit": args.time_unit,
    }
    # a log with gaps (dropped packets) is its stretches between them, each a log
    train = [seg for p in logs for seg in load_logs(p, robot, actuators, bag, **read)]
    checks = [seg for p in args.validate for seg in load_logs(p, robot, actuators, bag, **read)]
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
    out = output_dir(args, "identify", scenario.name)
    files = write_identification(
        ident,
        out,
        actuators,
        scenario=scenario,
        validations=validations,
        force=args.force,
        figures=not args.no_figures,
    )
    if args.json:
        print_json(
            {
                "out": str(out),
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


def _read_targets(args: argparse.Namespace):
    """``(scenario, logs)``: the scenario of ``[SCENARIO | ROBOT ACTUATORS]`` and the
    ``--log`` files; or, in an earlier release's form ``LOG... SCENARIO`` / ``LOG... ROBOT
    ACTUATORS`` (the first positional a log), those, with one line saying it is
    deprecated."""
    from rledctl.errors import ConfigError
    from rledctl.sim.scenario import load_scenario, read_yaml, scenario_for

    words = [w for w in (args.target, args.actuators, *args.earlier_form) if w is not None]
    if not words or not _is_log(words[0]):
        if args.earlier_form:
            raise ConfigError(
                f"identify: unexpected {' '.join(args.earlier_form)} (give logs with --log LOG)"
            )
        return scenario_from_target("identify", args), list(args.log)
    deprecated("identify LOG... SCENARIO", "identify SCENARIO --log LOG ...")
    last = Path(words[-1])
    if last.suffix in (".yaml", ".yml") and last.is_file():
        data = read_yaml(last, "file")
        if isinstance(data, dict) and "robot" in data:
            return load_scenario(last), [*words[:-1], *args.log]
    if len(words) < 3:
        raise ConfigError("identify: give a scenario .yaml, or ROBOT ACTUATORS.yaml, and --log LOG")
    return scenario_for(words[-2], words[-1]), [*words[:-2], *args.log]


def _is_log(word: str) -> bool:
    """A log (CSV, bag, result directory), not a scenario or a robot."""
    path = Path(word)
    return path.suffix in _LOG_SUFFIXES or path.is_dir()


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


def _coupled_pair(text):
    """``JOINT_A,JOINT_B[,RATIO]`` → (a, b) or (a, b, ratio) of ``IdentifySettings.coupled``."""
    from rledctl.errors import ConfigError

    parts = [p.strip() for p in text.split(",")]
    if len(parts) == 3:
        try:
            return (parts[0], parts[1], float(parts[2]))
        except ValueError:
            raise ConfigError(f"--coupled {text}: {parts[2]!r} is not a ratio") from None
    return tuple(parts)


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
    import numpy as np

    rows = []
    for i, j in enumerate(ident.joint_names):
        sd = ident.electrical_std[i]
        rows.append(
            [
                j,
                f"{fmt(ident.L[i])} ± {fmt(sd[0], 1)}",
                f"{fmt(ident.R[i])} ± {fmt(sd[1], 1)}",
                f"{fmt(ident.Ke[i])} ± {fmt(sd[2], 1)}",
                fmt(ident.current_noise[i]),
            ]
        )
    print(f"{ident.robot}: identified from {len(ident.logs)} log(s)")
    print_table(["joint", "L [H]", "R [Ω]", "Ke [V·s/rad]", "σ_I [A]"], rows)
    m = ident.alpha_ak.size
    poor = ident.poorly_excited
    listed = "; ".join(poor[:3]) + (f"; … (all {len(poor)} in report.md)" if len(poor) > 3 else "")
    print(f"α_ak: {m} parameters; poorly excited: {len(poor)}" + (f": {listed}" if poor else ""))
    for word in ("structurally_zero", "unexcited"):
        held = getattr(ident, word)
        if held:
            print(f"{word.replace('_', ' ')} (held at the nominal model): {len(held)}")
    for v in [*validations, *(ident.holdout or [])]:
        ratio = ", ".join(fmt(x) for x in v.current_rms)
        floor = ", ".join(fmt(x) for x in v.noise_floor)
        own = "—"
        if v.log_floor is not None:
            # NaN: a dead channel, or too few samples for the row's columns (_refit_floor)
            own = ", ".join("—" if not np.isfinite(x) else fmt(x) for x in v.log_floor)
        note = ""
        if v.log_floor is not None and not np.all(np.isfinite(v.log_floor)):
            note = " (—: too few moving samples to refit that row on its own, or a dead channel)"
        print(
            f"validation {v.source}: current RMS per joint [A]: {ratio} (floor of this log "
            f"{own}; the fit's own residual {floor}){note}"
        )
    print(f"written: {files['actuators'].parent}/ ({', '.join(p.name for p in _flat(files))})")


def _flat(files):
    for v in files.values():
        yield from (v if isinstance(v, list) else [v])
