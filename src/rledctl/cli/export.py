"""``rledctl export [SCENARIO | ROBOT ACTUATORS] [--out DIR]``: the scenario's controller as
dependency-free C (``<name>_controller.c``/``.h``, CasADi's ``<name>_law.c``, ``main.c``,
``timing.c``, a Makefile and a README) in ``DIR`` (default ``out/export/<scenario name>``),
built and timed with its own Makefile;
``--verify`` then closes the loop between the built library and rledctl's python plant and
compares u with the compiled backend (exit 1 if they disagree beyond round-off).
"""

from __future__ import annotations

import argparse

from rledctl.cli.common import add_deprecated_alias, positive_float, print_json, quiet_stdout
from rledctl.cli.output_args import add_output_arguments, output_dir
from rledctl.cli.robot_args import add_target_arguments, scenario_from_target
from rledctl.cli.run_args import add_run_arguments, apply_run
from rledctl.errors import RledError
from rledctl.formats import format_value as fmt


def configure(p: argparse.ArgumentParser) -> None:
    add_target_arguments(p, controller=True)
    add_run_arguments(p, duration=False)
    p.add_argument(
        "--name", metavar="NAME", help="C prefix of every symbol (default: the scenario's name)"
    )
    p.add_argument("--no-build", action="store_true", help="write the sources only")
    p.add_argument("--verify", action="store_true", help="closed-loop check against the plant")
    p.add_argument(
        "--verify-duration",
        type=positive_float,
        default=1.0,
        metavar="S",
        help="simulated time of --verify [s] (default 1)",
    )
    add_deprecated_alias(
        p, "--duration", "--verify-duration S", "verify_duration", type=positive_float
    )
    p.add_argument(
        "--mode",
        choices=("step", "step_ref"),
        help="--verify through NAME_step (internal reference) or NAME_step_ref",
    )
    add_output_arguments(p, "export", "creates", force=True)


def run(args: argparse.Namespace) -> int:
    from rledctl.export import export_controller, verify
    from rledctl.export.trace import c_identifier

    scenario = apply_run(scenario_from_target("export", args), args)
    name = args.name or c_identifier(scenario.name)
    out = output_dir(args, "export", scenario.name)
    with quiet_stdout(args.json):
        art = export_controller(
            scenario, out, name=name, build=not args.no_build, overwrite=args.force
        )
        report = None
        if args.verify:
            if not art.built:
                raise RledError("export --verify: the artefact was not built (no make or cc)")
            report = verify(scenario, artefact=art, duration=args.verify_duration, mode=args.mode)
            _record(art, report)
    m = art.manifest
    summary = {
        "name": art.name,
        "out": str(art.out_dir),
        "law": m["law"],
        "n": m["n"],
        "Ts": m["Ts"],
        "inputs": m["inputs"],
        "has_reference": m["has_reference"],
        "reference_note": m["reference_note"],
        "built": art.built,
        "timing": art.timing,
        "files": sorted(p.name for p in art.out_dir.iterdir() if p.is_file() and p.suffix != ".o"),
        "verify": None if report is None else report.as_dict(),
    }
    if args.json:
        print_json(summary)
    else:
        _print(summary, report)
    return 0 if report is None or report.ok else 1


def _record(art, report) -> None:
    """Add the verification to the artefact's manifest and README."""
    import json

    art.manifest["verification"] = report.as_dict()
    path = art.out_dir / f"{art.name}_controller.json"
    path.write_text(json.dumps(art.manifest, indent=2, ensure_ascii=False) + "\n")
    readme = art.out_dir / "README.md"
    text = readme.read_text()
    para = (
        f"Verified by `rledctl export --verify`: `lib{art.name}.so` (`{report.mode}`) in closed "
        f"loop with rledctl's python plant over {fmt(report.duration, 6)} s ({report.steps + 1} "
        f"samples): max|Δu| = {fmt(report.max_abs_du)} V ({fmt(report.rel_du, 2)} relative) "
        f"against the {report.reference} backend's log.\n\n"
    )
    readme.write_text(text.replace("## Files\n", para + "## Files\n", 1))


def _print(summary: dict, report) -> None:
    P = summary["name"]
    ts = fmt(summary["Ts"], 6)
    print(f"{P}: the '{summary['law']}' law of {summary['n']} joints at Ts = {ts} s")
    print(f"  written to {summary['out']}: {', '.join(summary['files'])}")
    meas = ", ".join(summary["inputs"])
    if summary["has_reference"]:
        print(f"  {P}_init(s, sizeof s, NULL, {meas}, u0); {P}_step(s, k, {meas}, u)")
    else:
        print(f"  no internal reference: {summary['reference_note']}")
    print(f"  {P}_step_ref(s, {meas}, q_d, qd_dot, qd_ddot, qd_dddot, u)")
    t = summary["timing"]
    if t:
        line = f"  one step: {fmt(t['ns_per_step'] / 1e3)} µs CPU"
        if "ratio_to_pin_aba" in t:
            ratio, pin = fmt(t["ratio_to_pin_aba"]), fmt(t["pin_aba_us"])
            line += f" = {ratio} × one pin.aba call ({pin} µs)"
        print(line)
    elif not summary["built"]:
        print("  not built (--no-build, or no make/cc): run make in the directory")
    if report is not None:
        print("  " + report.format())
