"""``rledctl init ROBOT|FILE [--voltage V] [--out DIR]``: a sized actuator template and a scenario.

Writes ``DIR/<robot>_actuators.yaml`` (commented: actuated joints, worst gravity torque,
D_ii range, URDF limits, the sizing) and ``DIR/<robot>.yaml`` (``gains: auto``), and prints
the per-joint table (:mod:`rledctl.studies.sizing`) and, for an MJCF arm, what its motors
gave (gear, armature, torque limit, damping). Exit 1 if the written motors could not
hold the arm (one line per joint on stderr).
"""

from __future__ import annotations

import argparse
import sys

from rledctl.cli.common import positive_float, print_json, print_table, quiet_stdout
from rledctl.cli.output_args import add_output_arguments
from rledctl.cli.robot_args import add_joint_arguments, joint_selection


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "robot", metavar="ROBOT", help="zoo or bundled name, or a URDF, xacro or MJCF file"
    )
    p.add_argument(
        "--voltage",
        type=positive_float,
        default=48.0,
        metavar="V",
        help="supply voltage, every joint's voltage_limit (default 48)",
    )
    add_joint_arguments(p)
    add_output_arguments(p, "what was written", "output directory (default .)", default=".")


def run(args: argparse.Namespace) -> int:
    from rledctl.studies.sizing import init_robot

    with quiet_stdout(args.json):
        res = init_robot(args.robot, args.out, voltage=args.voltage, **joint_selection(args))
    rep, sug = res["report"], res["suggestion"]
    if args.json:
        print_json(res)
    else:
        rows = [
            [
                name,
                _cell(f"{rep['gravity_max'][i]:.3g}", rep["types"][i], "effort"),
                _cell(f"{rep['D_min'][i]:.3g} … {rep['D_max'][i]:.3g}", rep["types"][i], "inertia"),
                _cell(f"{rep['effort_limit'][i]:.3g}", rep["types"][i], "effort"),
                _cell(f"{rep['velocity_limit'][i]:.3g}", rep["types"][i], "q_dot"),
                _cell(f"{sug['KN'][i]:.3g}", rep["types"][i], "K_N"),
                _cell(f"{sug['J'][i]:.3g}", rep["types"][i], "inertia"),
                f"{sug['R'][i]:.3g}",
                f"{sug['hold_voltage'][i]:.3g}",
            ]
            for i, name in enumerate(rep["names"])
        ]
        print(f"{res['robot']}: motors sized for {args.voltage:g} V")
        print_table(
            [
                "joint",
                "max|G| [N·m]",
                "D_ii [kg·m²]",
                "effort [N·m]",
                "q̇ lim [rad/s]",
                "K_N [N·m/A]",
                "J [kg·m²]",
                "R [Ω]",
                "hold [V]",
            ],
            rows,
        )
        for line in res["notes"]:
            print(line)
        print(f"wrote {res['actuators']}")
        print(f"wrote {res['scenario']} (gains: auto)")
    for line in res["problems"]:
        print(f"rledctl: {line}", file=sys.stderr)
    return 1 if res["problems"] else 0


def _cell(text: str, joint_type: str, quantity: str) -> str:
    """A table cell: the headers give a revolute joint's units; a prismatic joint's cell
    says its own (N, kg, m/s, N/A)."""
    from rledctl.model.robot import joint_unit

    return f"{text} {joint_unit(joint_type, quantity)}" if joint_type == "prismatic" else text
