"""``rledctl robots``: the bundled robots and the zoo arms, each loaded (or its error), with
their actuated joint names (the names an actuator file and ``--locked`` use)."""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Sequence

from rledctl.cli.common import print_json, print_table, quiet_stdout
from rledctl.cli.output_args import add_output_arguments
from rledctl.errors import Notice
from rledctl.formats import one_line


def configure(p: argparse.ArgumentParser) -> None:
    add_output_arguments(p, "robots")


def run(args: argparse.Namespace) -> int:
    from rledctl.model.robot import load_robot
    from rledctl.model.sources import bundled_robots, zoo_robots

    entries = []
    sources = [(name, "bundled") for name in bundled_robots()]
    sources += [(name, "zoo") for name in zoo_robots()]
    with quiet_stdout(args.json), warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)  # the table shows the locked joints
        for name, origin in sources:
            entry: dict = {"name": name, "source": origin}
            try:
                robot = load_robot(name)
            except Exception as exc:  # listed with its error, never a crash
                entry["error"] = one_line(f"{type(exc).__name__}: {exc}")
            else:
                entry.update(
                    n=robot.n,
                    joint_names=list(robot.joint_names),
                    joint_types=list(robot.joint_types),
                    locked_joints=list(robot.locked_joints),
                    urdf=str(robot.urdf_path),
                )
            entries.append(entry)
    if args.json:
        print_json({"robots": entries})
        return 0
    rows = [
        (
            e["name"],
            e["source"],
            str(e.get("n", "-")),
            _joint_summary(e["joint_types"]) if "error" not in e else "error: " + e["error"],
            ", ".join(e.get("joint_names", [])) or "-",
            ", ".join(e.get("locked_joints", [])) or "-",
        )
        for e in entries
    ]
    print_table(("robot", "source", "n", "joint types", "actuated joints", "locked joints"), rows)
    return 0


def _joint_summary(types: Sequence[str]) -> str:
    counts: dict[str, int] = {}
    for t in types:
        counts[t] = counts.get(t, 0) + 1
    return ", ".join(f"{c} {t}" for t, c in counts.items())
