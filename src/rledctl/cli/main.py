"""The ``rledctl`` command: a thin shell over the Python API.

Every subcommand is one :class:`Command` in :data:`COMMANDS` (its name, help, a
function adding its arguments and a function running it and returning the exit
code), so ``simulate``, ``check``, ``compare`` and ``sweep`` are one entry each.

Exit codes: 0 success; 1 a check failed (``regressor --check``) or an internal error;
2 a user error (bad option, unknown robot, unreadable file: one line
``rledctl: error: ...`` on stderr, no traceback; ``--debug`` re-raises).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
import warnings
from collections.abc import Callable, Sequence
from contextlib import redirect_stdout
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rledctl.errors import RledError
from rledctl.sim.results import jsonable

if TYPE_CHECKING:
    from rledctl.symbolic.regressor import AugmentedRegressor

__all__ = ["COMMANDS", "Command", "build_parser", "main"]

#: Relative (and, outside the row blocks, absolute) tolerance of ``regressor --check``.
CHECK_TOL = 1e-10


@dataclass(frozen=True)
class Command:
    """One subcommand: ``configure`` adds its arguments, ``run`` returns the exit code."""

    name: str
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``rledctl`` with ``argv`` (default ``sys.argv[1:]``); return the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage error (2), --help or --version (0): argparse printed it
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warning
            return args.func(args)
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("rledctl: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if args.debug:
            raise
        if _is_user_error(exc):
            print(f"rledctl: error: {_one_line(_user_message(exc))}", file=sys.stderr)
            return 2
        print(
            f"rledctl: internal error: {type(exc).__name__}: {_one_line(str(exc))} "
            "(run with --debug for the traceback)",
            file=sys.stderr,
        )
        return 1


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with one subparser per entry of :data:`COMMANDS`."""
    from rledctl import __version__

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--debug",
        action="store_true",
        default=argparse.SUPPRESS,  # so that a subcommand does not reset the global flag
        help="show the full traceback of an error",
    )
    parser = argparse.ArgumentParser(
        prog="rledctl",
        description="Hybrid adaptive/robust velocity-free control of RLED robot arms.",
    )
    parser.add_argument("--debug", action="store_true", help="show the full traceback of an error")
    parser.add_argument("--version", action="version", version=f"rledctl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for cmd in COMMANDS:
        p = sub.add_parser(cmd.name, help=cmd.help, description=cmd.help, parents=[common])
        cmd.configure(p)
        p.set_defaults(func=cmd.run)
    return parser


# --------------------------------------------------------------------------- robots


def _robots_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")


def _robots(args: argparse.Namespace) -> int:
    from rledctl.model.robot import bundled_robots, load_robot, zoo_robots

    entries = []
    sources = [(name, "bundled") for name in bundled_robots()]
    sources += [(name, "zoo") for name in zoo_robots()]
    with _quiet_stdout(args.json):
        for name, origin in sources:
            entry: dict = {"name": name, "source": origin}
            try:
                robot = load_robot(name)
            except Exception as exc:  # listed with its error, never a crash
                entry["error"] = _one_line(f"{type(exc).__name__}: {exc}")
            else:
                entry.update(
                    n=robot.n,
                    joint_types=list(robot.joint_types),
                    locked_joints=list(robot.locked_joints),
                    urdf=str(robot.urdf_path),
                )
            entries.append(entry)
    if args.json:
        _print_json({"robots": entries})
        return 0
    rows = [
        (
            e["name"],
            e["source"],
            str(e.get("n", "-")),
            _joint_summary(e["joint_types"]) if "error" not in e else "error: " + e["error"],
            ", ".join(e.get("locked_joints", [])) or "-",
        )
        for e in entries
    ]
    _print_table(("robot", "source", "n", "joint types", "locked joints"), rows)
    return 0


# --------------------------------------------------------------------------- regressor


def _regressor_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("robot", metavar="ROBOT", help="zoo name, bundled name or URDF path")
    p.add_argument(
        "--check",
        action="store_true",
        help=f"check Y, Y·π and Φa·α_a against Pinocchio (tolerance {CHECK_TOL:g})",
    )
    p.add_argument(
        "--samples",
        type=_positive_int,
        default=200,
        metavar="N",
        help="random (q, v, a) of the check (default 200)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the check's samples (default 0)")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")


def _regressor(args: argparse.Namespace) -> int:
    from rledctl.model.robot import load_robot
    from rledctl.symbolic.regressor import derive_regressor

    with _quiet_stdout(args.json):
        robot = load_robot(args.robot)
        reg = derive_regressor(robot)
        check = check_regressor(reg, args.samples, args.seed) if args.check else None
    rows = []
    for i, sl in enumerate(reg.row_slices):
        prefix = f"tau{i + 1}: "
        names = [nm.removeprefix(prefix) for nm in reg.parameter_names[sl]]
        rows.append({"joint": robot.joint_names[i], "m_i": reg.row_sizes[i], "parameters": names})
    out = {
        "robot": robot.name,
        "urdf": str(robot.urdf_path),
        "n": robot.n,
        "joint_names": list(robot.joint_names),
        "joint_types": list(robot.joint_types),
        "locked_joints": list(robot.locked_joints),
        "m_total": reg.m_total,
        "row_sizes": list(reg.row_sizes),
        "rows": rows,
        "derivation_time_s": reg.derivation_time_s,
    }
    if check is not None:
        out["check"] = check
    if args.json:
        _print_json(out)
    else:
        _print_regressor(out)
    if check is not None and not check["ok"]:
        bad = [k for k, e in check["errors"].items() if not e <= CHECK_TOL]
        print(
            f"rledctl: regressor check failed for {robot.name}: {', '.join(bad)} "
            f"exceed {CHECK_TOL:g}",
            file=sys.stderr,
        )
        return 1
    return 0


def check_regressor(reg: AugmentedRegressor, samples: int = 200, seed: int = 0) -> dict:
    """Largest relative errors of a regressor against Pinocchio over random (q, v, a).

    ``Y_vs_regressor``: Y (first 10n columns) vs ``pin.computeJointTorqueRegressor``;
    ``Y_pi_vs_rnea``: Y·[π; 0] vs ``pin.rnea``; ``phi_alpha_vs_rnea``: Φa·α_a vs
    ``pin.rnea`` with ``model.armature = J``, J ~ U[0.01, 0.5] per joint;
    ``phi_outside_blocks``: largest |Φa| entry outside its row block (absolute).
    A relative error of a sample is max|x − ref| / max|ref|.
    """
    import pinocchio as pin

    from rledctl.symbolic.regressor import full_parameters

    robot = reg.robot
    n = robot.n
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng, samples)
    v, a = rng.normal(size=(samples, n)), rng.normal(size=(samples, n))
    J = rng.uniform(0.01, 0.5, n)
    model = robot.model
    data = model.createData()
    model_J = model.copy()
    model_J.armature = J
    data_J = model_J.createData()
    pi = full_parameters(model, np.zeros(n))
    alpha_a = reg.alpha_a(robot, _Actuators(J=J, KN=np.ones(n)))
    Y, phi = reg.Y(q, v, a), reg.phi_a(q, v, a)
    q_pin = robot.to_pin_q(q)
    worst = dict.fromkeys(("Y_vs_regressor", "Y_pi_vs_rnea", "phi_alpha_vs_rnea"), 0.0)
    for k in range(samples):
        Y_pin = pin.computeJointTorqueRegressor(model, data, q_pin[k], v[k], a[k])
        tau = pin.rnea(model, data, q_pin[k], v[k], a[k])
        tau_J = pin.rnea(model_J, data_J, q_pin[k], v[k], a[k])
        for key, x, ref in (
            ("Y_vs_regressor", Y[k][:, : 10 * n], Y_pin[:, : 10 * n]),
            ("Y_pi_vs_rnea", Y[k] @ pi, tau),
            ("phi_alpha_vs_rnea", phi[k] @ alpha_a, tau_J),
        ):
            worst[key] = max(worst[key], _relative_error(x, ref))
    mask = np.ones((n, reg.m_total), dtype=bool)
    for i, sl in enumerate(reg.row_slices):
        mask[i, sl] = False
    worst["phi_outside_blocks"] = float(np.max(np.abs(phi[:, mask]), initial=0.0))
    return {
        "samples": samples,
        "seed": seed,
        "tolerance": CHECK_TOL,
        "errors": worst,
        "ok": all(e <= CHECK_TOL for e in worst.values()),  # NaN fails
    }


_CHECK_LABELS = {
    "Y_vs_regressor": "Y vs pin.computeJointTorqueRegressor (first 10n columns)",
    "Y_pi_vs_rnea": "Y·π vs pin.rnea",
    "phi_alpha_vs_rnea": "Φa·α_a vs pin.rnea with armature J ~ U[0.01, 0.5]",
    "phi_outside_blocks": "largest |Φa| entry outside its row block",
}


def _print_regressor(out: dict) -> None:
    print(f"robot     {out['robot']}  ({out['urdf']})")
    joints = ", ".join(
        f"{j} ({t})" for j, t in zip(out["joint_names"], out["joint_types"], strict=True)
    )
    print(f"joints    n = {out['n']}: {joints}")
    if out["locked_joints"]:
        print(f"locked    {', '.join(out['locked_joints'])}")
    sizes = ", ".join(str(m) for m in out["row_sizes"])
    print(f"Σm_i      {out['m_total']}  (row sizes m_i: {sizes})")
    print(
        f"derived   in {out['derivation_time_s']:.3f} s "
        "(symbolic RNEA + per-row base-parameter reduction)"
    )
    for i, row in enumerate(out["rows"]):
        print(f"\nrow {i + 1} ({row['joint']}, m_{i + 1} = {row['m_i']}):")
        for k, name in enumerate(row["parameters"]):
            print(f"  {k + 1:3d}  {name}")
    check = out.get("check")
    if check is None:
        return
    print(
        f"\ncheck against Pinocchio over {check['samples']} random (q, v, a), "
        f"seed {check['seed']}, tolerance {check['tolerance']:g}:"
    )
    width = max(len(s) for s in _CHECK_LABELS.values())
    for key, err in check["errors"].items():
        verdict = "ok" if err <= check["tolerance"] else "FAILED"
        print(f"  {_CHECK_LABELS[key].ljust(width)}  {err:.3e}  {verdict}")
    print(
        f"all identities hold to {check['tolerance']:g}"
        if check["ok"]
        else f"CHECK FAILED: an error exceeds {check['tolerance']:g}"
    )


# --------------------------------------------------------------------------- bench


def _bench_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--quick", action="store_true", help="fewer samples and repeats")
    p.add_argument(
        "--robots",
        nargs="+",
        default=["two_link", "ur5", "panda"],
        metavar="ROBOT",
        help="robots to benchmark (default: two_link ur5 panda)",
    )
    p.add_argument("--out", type=Path, metavar="FILE", help="also write the JSON result to FILE")


def _bench(args: argparse.Namespace) -> int:
    from rledctl.bench.run import format_table, run_benchmarks, to_json

    def progress(msg: str) -> None:
        print(f"rledctl bench: {msg}", file=sys.stderr, flush=True)

    with _quiet_stdout(args.json):
        result = run_benchmarks(robots=tuple(args.robots), quick=args.quick, progress=progress)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(to_json(result) + "\n")
    if args.json:
        _print_json(result)
    else:
        print(format_table(result))
    return 0


# --------------------------------------------------------------------------- cache


def _cache_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("info", "clear"), help="show or empty the cache")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")


def _cache(args: argparse.Namespace) -> int:
    from rledctl.symbolic.codegen import cache_dir, clear_cache

    root = cache_dir()
    if args.action == "clear":
        removed = clear_cache()
        out: dict = {"cache_dir": str(root), "removed": removed}
        text = f"removed {removed} file(s) from {root}"
    else:
        libs = sorted(root.glob("*.so")) if root.is_dir() else []
        size = sum(p.stat().st_size for p in libs)
        out = {
            "cache_dir": str(root),
            "exists": root.is_dir(),
            "libraries": len(libs),
            "bytes": size,
        }
        text = f"{root}: {len(libs)} compiled libraries, {size / 1e6:.1f} MB"
        if not root.is_dir():
            text = f"{root}: empty (not created yet)"
    if args.json:
        _print_json(out)
    else:
        print(text)
    return 0


#: The subcommands, in ``--help`` order. Add ``simulate``, ``check``... here.
# --------------------------------------------------------------------------- simulate


def _simulate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "robot",
        nargs="?",
        help="robot (zoo/bundled name or URDF), or a scenario .yaml; "
        "omitted: the paper's canonical case (configs/two_link_paper.yaml)",
    )
    p.add_argument("actuators", nargs="?", help="actuator YAML (with ROBOT)")
    p.add_argument("--controller", metavar="FILE", help="YAML {name: ..., gains: {...}}")
    p.add_argument("--trajectory", metavar="FILE|NAME", help="trajectory YAML or waypoint CSV")
    p.add_argument("--duration", type=_positive_float, metavar="S", help="simulated time [s]")
    p.add_argument("--ts", type=_positive_float, metavar="S", help="sample period Ts [s]")
    p.add_argument("--backend", default=None, help="simulation backend (python, compiled)")
    p.add_argument("--out", metavar="DIR", help="output directory (default out/<scenario>)")
    p.add_argument("--no-figures", action="store_true", help="do not write the figures")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON only")


def _simulate(args: argparse.Namespace) -> int:
    from rledctl.sim.plots import write_figures
    from rledctl.sim.run import simulate

    scenario = _scenario_from_args(args)
    sim = {}
    if args.duration:
        sim["duration"] = args.duration
    if args.ts:
        sim["Ts"] = args.ts
    if sim:
        scenario = scenario.with_updates(simulation=sim)
    kwargs = {} if args.backend is None else {"backend": args.backend}
    with _quiet_stdout(args.json):
        result = simulate(scenario, progress=None if not args.json else False, **kwargs)
        out = Path(args.out or Path("out") / scenario.name)
        result.save(out)
        figures = [] if args.no_figures else write_figures(result, out)
    metrics = result.metrics
    if args.json:
        _print_json({"scenario": scenario.name, "out": str(out), **metrics})
    else:
        _print_metrics(scenario.name, result, out, figures)
    return 0 if metrics["status"] == "ok" else 1


def _scenario_from_args(args: argparse.Namespace):
    from rledctl.sim.scenario import (
        NAMED_TRAJECTORIES,
        canonical_scenario_path,
        load_scenario,
        named_trajectory,
        scenario_for,
    )

    if args.robot is None:
        scenario = load_scenario(canonical_scenario_path())
    elif args.robot.endswith((".yaml", ".yml")) and args.actuators is None:
        scenario = load_scenario(args.robot)
    else:
        if args.actuators is None:
            raise RledError(f"simulate {args.robot}: give the actuator YAML too (ROBOT ACTUATORS)")
        scenario = scenario_for(args.robot, args.actuators)
    updates = {}
    if args.controller:
        data = _read_yaml(args.controller)
        if not isinstance(data, dict) or "name" not in data:
            raise RledError(f"{args.controller}: expected a mapping with 'name' and 'gains'")
        updates["controller"] = data
    if args.trajectory:
        path = Path(args.trajectory)
        if args.trajectory in NAMED_TRAJECTORIES:
            updates["trajectory"] = named_trajectory(args.trajectory, scenario.build_robot())
        elif path.suffix == ".csv":
            updates["trajectory"] = {"type": "csv", "path": str(path.resolve())}
        else:
            data = _read_yaml(args.trajectory)
            if isinstance(data, dict) and data.get("type") == "csv" and "path" in data:
                data["path"] = str((path.parent / data["path"]).resolve())
            updates["trajectory"] = data
    return scenario.with_updates(**updates) if updates else scenario


def _read_yaml(path: str):
    from rledctl.sim.scenario import read_yaml

    return read_yaml(path, "file")


def _print_metrics(name: str, result, out: Path, figures) -> None:
    m = result.metrics
    status = m["status"]
    if status != "ok":
        div = result.info.get("divergence") or {}
        print(f"{name}: DIVERGED at t = {div.get('t', float('nan')):.6g} s: {div.get('cause')}")
    rows = []
    for j, joint in enumerate(m["joint_names"]):
        rows.append(
            [
                joint,
                _fmt(m["rms_q_tilde_first_second"][j]),
                _fmt(m["rms_q_tilde_last_quarter"][j]),
                _fmt(m["max_abs_q_tilde_last_quarter"][j]),
                _fmt(m["max_abs_u"][j]),
                _fmt(m["max_abs_I"][j]),
            ]
        )
    print(
        f"{name}: {result.info.get('backend')} backend, Ts = {result.info.get('Ts'):g} s, "
        f"t_end = {m['t_end']:g} s, wall {m['wall_time_s']:.1f} s, status {status}"
    )
    _print_table(
        [
            "joint",
            "RMS q̃ 1st s [rad]",
            "RMS q̃ last ¼",
            "max |q̃| last ¼",
            "max |u| [V]",
            "max |I| [A]",
        ],
        rows,
    )
    print(f"α̂ in Π: {m['alpha_in_Pi']}; δ̂ non-decreasing: {m['delta_hat_nondecreasing']}")
    print(f"results in {out}/ ({len(figures)} figures)")


def _fmt(x) -> str:
    return "—" if x is None else f"{x:.3g}"


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


# --------------------------------------------------------------------------- check


def _check_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", help="scenario YAML (default: the paper case)")
    p.add_argument("--points", type=_positive_int, default=12, help="trajectory points linearised")
    p.add_argument("--json", action="store_true", help="print the report as JSON only")


def _check(args: argparse.Namespace) -> int:
    from rledctl.sim.scenario import canonical_scenario_path
    from rledctl.studies.check import check_scenario

    with _quiet_stdout(args.json):
        report = check_scenario(args.scenario or canonical_scenario_path(), points=args.points)
    if args.json:
        _print_json(report.to_dict())
    else:
        print(report.format())
    return 0 if report.ok else 1


# --------------------------------------------------------------------------- compare


def _compare_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", help="scenario YAML (default: the paper case)")
    p.add_argument("--duration", type=_positive_float, metavar="S", help="simulated time [s]")
    p.add_argument("--backend", default="compiled", help="simulation backend (compiled, python)")
    p.add_argument(
        "--sensing",
        choices=("clean", "realistic", "both"),
        default="both",
        help="clean sampling, realistic (2^16 encoder, 1 %% current noise) or both",
    )
    p.add_argument("--json", action="store_true", help="print the rows as JSON only")


def _compare(args: argparse.Namespace) -> int:
    from rledctl.sim.scenario import canonical_scenario_path, load_scenario
    from rledctl.studies.compare import compare, format_comparison

    scenario = load_scenario(args.scenario or canonical_scenario_path())
    sensing = ("clean", "realistic") if args.sensing == "both" else (args.sensing,)
    with _quiet_stdout(args.json):
        rows = compare(scenario, sensing=sensing, duration=args.duration, backend=args.backend)
    if args.json:
        _print_json({"scenario": scenario.name, "rows": [r.to_dict() for r in rows]})
    else:
        print(f"{scenario.name}: redesign vs baselines")
        print(format_comparison(rows))
    return 0


COMMANDS: tuple[Command, ...] = (
    Command("robots", "list the bundled robots and the zoo arms", _robots_args, _robots),
    Command(
        "regressor",
        "derive the augmented regressor of a robot and optionally check it",
        _regressor_args,
        _regressor,
    ),
    Command(
        "simulate",
        "run a closed-loop simulation (no arguments: the paper's canonical case)",
        _simulate_args,
        _simulate,
    ),
    Command(
        "check",
        "validate a scenario: the theorem's conditions and the sampled-data stability",
        _check_args,
        _check,
    ),
    Command("compare", "the redesign against the baselines on a scenario", _compare_args, _compare),
    Command(
        "sweep",
        "gain / robustness sweep on Dask: SWEEP.yaml → results table, Pareto front",
        lambda p: importlib.import_module("rledctl.studies.sweep").cli_arguments(p),
        lambda args: importlib.import_module("rledctl.studies.sweep").cli_run(args),
    ),
    Command("bench", "benchmark the symbolic pass against Pinocchio", _bench_args, _bench),
    Command("cache", "the code-generation cache: info or clear", _cache_args, _cache),
)


# --------------------------------------------------------------------------- helpers


@dataclass(frozen=True)
class _Actuators:
    """The two actuator fields ``alpha_a`` reads: rotor inertia J, torque constant K_N."""

    J: np.ndarray
    KN: np.ndarray


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def _relative_error(x: np.ndarray, ref: np.ndarray) -> float:
    """max |x − ref| / max |ref|."""
    scale = max(float(np.max(np.abs(ref))), 1e-300)
    return float(np.max(np.abs(np.asarray(x) - np.asarray(ref))) / scale)


def _is_user_error(exc: BaseException) -> bool:
    if isinstance(exc, (RledError, OSError)):
        return True
    try:
        import yaml
    except ImportError:  # pragma: no cover - pyyaml is a dependency
        return False
    return isinstance(exc, yaml.YAMLError)


def _user_message(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return f"{exc.filename}: {exc.strerror}" if exc.filename else exc.strerror
    return str(exc) or type(exc).__name__


def _one_line(text: str) -> str:
    return "; ".join(line.strip() for line in text.splitlines() if line.strip())


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"rledctl: warning: {_one_line(str(message))}", file=sys.stderr)


def _quiet_stdout(json_mode: bool):
    """In JSON mode, send anything printed while computing to stderr (stdout: JSON only)."""
    from contextlib import nullcontext

    return redirect_stdout(sys.stderr) if json_mode else nullcontext()


def _dumps(obj) -> str:
    return json.dumps(jsonable(obj), indent=2, ensure_ascii=False, allow_nan=False)


def _print_json(obj) -> None:
    print(_dumps(obj))


def _joint_summary(types: Sequence[str]) -> str:
    counts: dict[str, int] = {}
    for t in types:
        counts[t] = counts.get(t, 0) + 1
    return ", ".join(f"{c} {t}" for t, c in counts.items())


def _print_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    if sys.stdout.isatty():
        try:
            from rich.console import Console
            from rich.table import Table
        except ImportError:  # pragma: no cover - rich is a dependency
            pass
        else:
            from rich.text import Text

            table = Table()
            for i, name in enumerate(header):
                table.add_column(name, no_wrap=i == 0)
            for row in rows:
                table.add_row(*(Text(c) for c in row))  # names are not markup
            Console().print(table)
            return
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for row in [header, *rows]:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
