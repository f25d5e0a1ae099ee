"""The robot options: which joints are actuated, and how a robot file is read.

``--actuated-joints`` and ``--locked NAME[=VALUE]`` (which joints of the arm are actuated),
``--balance-inertia`` (inconsistent link inertias projected to the nearest consistent ones),
``--xacro-arg NAME:=VALUE`` and ``--package-path DIR`` (a xacro file's arguments, and where
``$(find PKG)`` / ``package://PKG`` look first). Shared by ``simulate``, ``check``, ``tune``,
``export``, ``init`` and ``regressor``; they map onto ``load_robot(source,
actuated_joints=..., locked=..., balance_inertia=..., xacro_args=..., package_paths=...)``
and a scenario's ``robot: {source, actuated_joints, locked, balance_inertia, xacro_args,
package_paths}``.
:func:`add_target_arguments` declares a command's ``[SCENARIO | ROBOT ACTUATORS]``
positionals (with these options, and ``--controller FILE`` where the command takes one) and
:func:`scenario_from_target` is their one reading; :func:`add_robot_argument` the ``ROBOT``
of the commands that take a robot alone (``regressor``, ``init``; ``animate --robot``).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from rledctl.errors import ConfigError

__all__ = [
    "ROBOT_HELP",
    "add_joint_arguments",
    "add_robot_argument",
    "add_target_arguments",
    "apply_joint_selection",
    "joint_selection",
    "scenario_from_target",
]


def add_target_arguments(
    p: argparse.ArgumentParser, *, controller: bool = False, plant: bool = False
) -> None:
    """Add what :func:`scenario_from_target` reads: the ``[SCENARIO | ROBOT ACTUATORS]``
    positionals (``args.target``, ``args.actuators``; omitted: the paper's canonical case),
    with ``controller`` a ``--controller FILE``, and the robot options of
    :func:`add_joint_arguments` (``plant``: with ``--no-urdf-friction``). The one form of a
    scenario on the command line (docs/cli.md)."""
    p.add_argument(
        "target",
        metavar="SCENARIO|ROBOT",
        nargs="?",
        help="a scenario YAML, or a robot (zoo/bundled name, or a URDF, xacro or MJCF file) "
        "followed by its actuator YAML: the scenario `rledctl simulate ROBOT ACTUATORS` runs; "
        "omitted: the paper's canonical case (configs/two_link_paper.yaml)",
    )
    p.add_argument("actuators", metavar="ACTUATORS", nargs="?", help="actuator YAML (with ROBOT)")
    if controller:
        p.add_argument(
            "--controller",
            metavar="FILE",
            help="the law and its gains instead of the scenario's: a YAML {name: ..., gains: "
            "{...}} (plugin: file.py relative to it)",
        )
    add_joint_arguments(p, plant=plant)


#: What a robot on the command line may be (``ROBOT``, ``--robot ROBOT``).
ROBOT_HELP = "a robot: zoo or bundled name, or a URDF, xacro or MJCF file"


def add_robot_argument(p: argparse.ArgumentParser, *, option: bool = False) -> None:
    """The ``ROBOT`` positional (``option``: ``--robot ROBOT``), dest ``robot``."""
    if option:
        p.add_argument("--robot", metavar="ROBOT", help=ROBOT_HELP)
    else:
        p.add_argument("robot", metavar="ROBOT", help=ROBOT_HELP)


def add_joint_arguments(p: argparse.ArgumentParser, plant: bool = False) -> None:
    """Add ``--actuated-joints J1,J2,...``, ``--locked NAME[=VALUE]`` (repeatable),
    ``--balance-inertia``, ``--xacro-arg`` and ``--package-path``; with ``plant`` (commands
    that build the plant) also ``--no-urdf-friction``."""
    if plant:
        p.add_argument(
            "--no-urdf-friction",
            action="store_true",
            help="the plant without the URDF's <dynamics damping friction> "
            "(plant.friction.from_urdf: false)",
        )
    p.add_argument(
        "--actuated-joints",
        metavar="J1,J2,...",
        help="actuate only these joints (comma-separated); every other movable joint is locked "
        "(default: all but the gripper joints, docs/robot_files.md)",
    )
    p.add_argument(
        "--locked",
        metavar="NAME[=VALUE]",
        action="append",
        help="lock a joint (repeat, or comma-separate), at VALUE [rad or m] if given, else at "
        "the reference posture; give a value for every locked joint or for none",
    )
    p.add_argument(
        "--balance-inertia",
        action="store_true",
        help="project each link inertia that violates the triangle inequality to the nearest "
        "consistent one, and print the change (default: load it as given, with a warning)",
    )
    p.add_argument(
        "--xacro-arg",
        metavar="NAME:=VALUE",
        action="append",
        help="a xacro file's argument (repeat for several); the others take their defaults",
    )
    p.add_argument(
        "--package-path",
        metavar="DIR",
        action="append",
        help="a directory holding ROS packages (repeat for several), searched before the robot "
        "file's ancestors for $(find PKG) and package://PKG",
    )


def joint_selection(args: argparse.Namespace) -> dict[str, Any]:
    """``{"actuated_joints": [...] | None, "locked": [...] | {name: value} | None,
    "xacro_args": {name: value} | None, "package_paths": [absolute dir, ...] | None}``, with
    ``"balance_inertia": True`` when ``--balance-inertia`` is given.

    Raises:
        ConfigError: an empty name, a value that is not a finite number, a joint given
            twice, values for some locked joints but not for others, a ``--xacro-arg``
            that is not ``NAME:=VALUE`` or given twice.
    """
    selection = {**_joints(args), **_source_options(args)}
    if getattr(args, "balance_inertia", False):
        selection["balance_inertia"] = True
    return selection


def _source_options(args: argparse.Namespace) -> dict[str, Any]:
    """``{"xacro_args": {name: value} | None, "package_paths": [dir, ...] | None}`` from
    ``--xacro-arg NAME:=VALUE`` (``NAME=VALUE`` too) and ``--package-path DIR`` (made
    absolute)."""
    xacro_args: dict[str, str] = {}
    for item in getattr(args, "xacro_arg", None) or []:
        sep = ":=" if ":=" in item else "="
        name, found, value = item.partition(sep)
        if not found or not name.strip():
            raise ConfigError(f"--xacro-arg {item}: expected NAME:=VALUE")
        if name.strip() in xacro_args:
            raise ConfigError(f"--xacro-arg: '{name.strip()}' given twice")
        xacro_args[name.strip()] = value
    paths = [str(Path(p).expanduser().resolve()) for p in getattr(args, "package_path", None) or []]
    return {"xacro_args": xacro_args or None, "package_paths": paths or None}


def _joints(args: argparse.Namespace) -> dict[str, Any]:
    actuated = None
    text = getattr(args, "actuated_joints", None)
    if text is not None:
        actuated = [s.strip() for s in text.split(",") if s.strip()]
        if not actuated:
            raise ConfigError("--actuated-joints: give at least one joint name")
        _no_repeats("--actuated-joints", actuated)
    items = [s.strip() for arg in (getattr(args, "locked", None) or []) for s in arg.split(",")]
    items = [s for s in items if s]
    if not items:
        return {"actuated_joints": actuated, "locked": None}
    names, values = [], {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not name:
            raise ConfigError(f"--locked {item}: no joint name")
        names.append(name)
        if sep:
            try:
                v = float(value)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise ConfigError(f"--locked {item}: '{value.strip()}' is not a finite number")
            values[name] = v
    _no_repeats("--locked", names)
    if values and len(values) != len(names):
        missing = [n for n in names if n not in values]
        raise ConfigError(
            f"--locked: give a value for every locked joint or for none ({', '.join(missing)} "
            f"has none; e.g. --locked {names[0]}=0.0)"
        )
    return {"actuated_joints": actuated, "locked": values if values else names}


def apply_joint_selection(scenario, selection: dict[str, Any]):
    """The scenario with its robot's ``actuated_joints`` / ``locked`` / ``xacro_args`` /
    ``package_paths`` replaced by the CLI's (those given; ``balance_inertia`` set when the CLI
    asks for it)."""
    keys = ("actuated_joints", "locked", "xacro_args", "package_paths", "balance_inertia")
    if all(selection.get(key) is None for key in keys):
        return scenario
    robot = scenario.spec.robot
    spec = {"source": robot} if isinstance(robot, str) else robot.model_dump(exclude_none=True)
    for key in keys:
        if selection.get(key) is not None:
            spec[key] = selection[key]
    return scenario.with_updates(robot=spec)


def scenario_from_target(command: str, args: argparse.Namespace):
    """The scenario a command's ``SCENARIO | ROBOT ACTUATORS`` names (``args.target``,
    ``args.actuators``: :func:`add_target_arguments`), with the CLI's joint selection
    (``--actuated-joints``/``--locked``), its ``--xacro-arg``/``--package-path`` and
    ``--controller FILE`` (where the command has it) applied.

    ``target`` None: the paper's canonical case; a ``.yaml`` alone: that scenario; a robot
    (zoo/bundled name, or a URDF, xacro or MJCF file) with ``actuators``: the scenario
    ``rledctl simulate ROBOT ACTUATORS`` runs (:func:`~rledctl.sim.scenario.scenario_for`,
    named ``<robot>_<controller>``). A ``plugin: file.py`` in the controller file is relative
    to that file.

    Raises:
        ConfigError: a robot without its actuator YAML, or a controller file that is not
            ``{name: ..., gains: ...}``.
    """
    from rledctl.sim.scenario import (
        canonical_scenario_path,
        load_scenario,
        read_controller_file,
        scenario_for,
    )

    target, actuators = args.target, args.actuators
    selection = joint_selection(args)
    controller_file = getattr(args, "controller", None)
    controller = read_controller_file(controller_file) if controller_file else None
    if actuators is not None:
        scenario = scenario_for(target, actuators, controller=controller, **selection)
    elif target is None or target.endswith((".yaml", ".yml")):
        path = canonical_scenario_path() if target is None else target
        scenario = apply_joint_selection(load_scenario(path), selection)
        if controller is not None:
            scenario = scenario.with_updates(controller=controller)
    else:
        raise ConfigError(f"{command} {target}: give the actuator YAML too (ROBOT ACTUATORS)")
    return scenario


def _no_repeats(option: str, names: list[str]) -> None:
    seen = set()
    for n in names:
        if n in seen:
            raise ConfigError(f"{option}: joint '{n}' given twice")
        seen.add(n)
