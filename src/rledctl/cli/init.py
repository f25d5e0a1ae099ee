"""``rledctl init ROBOT [--voltage V] [--out DIR]``: a sized actuator template and a scenario.

Writes (into ``--out DIR``, default ``out/init/<robot>``: :func:`robot_name`)
``DIR/<robot>_actuators.yaml`` (commented: actuated joints, worst gravity torque,
D_ii range, URDF limits, the sizing) and ``DIR/<robot>.yaml`` (``gains: auto``), and prints
the per-joint table (:mod:`rledctl.studies.sizing`) and, for an MJCF arm, what its motors
gave (gear, armature, torque limit, damping). Exit 1 if the written motors could not
hold the arm (one line per joint on stderr).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rledctl.cli.common import positive_float, print_json, print_table, quiet_stdout
from rledctl.cli.output_args import add_output_arguments, output_dir
from rledctl.cli.robot_args import add_joint_arguments, add_robot_argument, joint_selection
from rledctl.formats import format_value as fmt


def configure(p: argparse.ArgumentParser) -> None:
    add_robot_argument(p)
    p.add_argument(
        "--voltage",
        type=positive_float,
        default=48.0,
        metavar="V",
        help="supply voltage [V], every joint's voltage_limit (default 48)",
    )
    add_joint_arguments(p)
    add_output_arguments(p, "init", "creates", name="robot")


def run(args: argparse.Namespace) -> int:
    from rledctl.studies.sizing import init_robot

    with quiet_stdout(args.json):
        out = output_dir(args, "init", robot_name(args.robot))
        res = init_robot(args.robot, out, voltage=args.voltage, **joint_selection(args))
    rep, sug = res["report"], res["suggestion"]
    if args.json:
        print_json(res)
    else:
        types = rep["types"]
        # |x| below 1e-9 of its column's largest is round-off (a joint gravity does not load)
        g_tiny = 1e-9 * max((abs(g) for g in rep["gravity_max"]), default=0.0)
        rows = [
            [
                name,
                _cell(fmt(rep["gravity_max"][i], zero_below=g_tiny), types[i], "effort"),
                _cell(f"{fmt(rep['D_min'][i])} … {fmt(rep['D_max'][i])}", types[i], "inertia"),
                _cell(fmt(rep["effort_limit"][i]), types[i], "effort"),
                _cell(fmt(rep["velocity_limit"][i]), types[i], "q_dot"),
                _cell(fmt(sug["KN"][i]), types[i], "K_N"),
                _cell(fmt(sug["J"][i]), types[i], "inertia"),
                fmt(sug["R"][i]),
                fmt(sug["hold_voltage"][i]),
            ]
            for i, name in enumerate(rep["names"])
        ]
        print(f"{res['robot']}: motors sized for {fmt(args.voltage, 6)} V")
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


def robot_name(source: str) -> str:
    """The ``<robot>`` of ``out/init/<robot>``: a zoo or bundled name as given, a file's name
    without its suffixes (``arm.urdf.xacro`` → ``arm``)."""
    return Path(source).name.split(".")[0] or source
