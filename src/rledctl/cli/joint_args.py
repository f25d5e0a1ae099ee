"""``--actuated-joints``, ``--locked NAME[=VALUE]`` and ``--balance-inertia``: how a URDF is
loaded (which joints are actuated; inconsistent inertias projected).

Shared by ``simulate``, ``check``, ``tune``, ``export``, ``init`` and ``regressor``; they map
onto ``load_robot(source, actuated_joints=..., locked=..., balance_inertia=...)`` and a
scenario's ``robot: {source, actuated_joints, locked, balance_inertia}``.
:func:`scenario_from_target` is the one reading of a command's ``SCENARIO | ROBOT ACTUATORS``
positionals.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from rledctl.errors import ConfigError

__all__ = [
    "add_joint_arguments",
    "apply_joint_selection",
    "joint_selection",
    "scenario_from_target",
]


def add_joint_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--actuated-joints J1,J2,...``, ``--locked NAME[=VALUE]`` (repeatable) and
    ``--balance-inertia``."""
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


def joint_selection(args: argparse.Namespace) -> dict[str, Any]:
    """``{"actuated_joints": [...] | None, "locked": [...] | {name: value} | None}``, with
    ``"balance_inertia": True`` when ``--balance-inertia`` is given.

    Raises:
        ConfigError: an empty name, a value that is not a finite number, a joint given
            twice, or values for some locked joints but not for others.
    """
    selection = {"actuated_joints": None, "locked": None}
    if getattr(args, "balance_inertia", False):
        selection["balance_inertia"] = True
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
        return {**selection, "actuated_joints": actuated}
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
    return {**selection, "actuated_joints": actuated, "locked": values if values else names}


def apply_joint_selection(scenario, selection: dict[str, Any]):
    """The scenario with its robot's ``actuated_joints`` / ``locked`` replaced by the CLI's
    (and ``balance_inertia`` set when the CLI asks for it)."""
    keys = ("actuated_joints", "locked", "balance_inertia")
    if all(selection.get(key) is None for key in keys):
        return scenario
    robot = scenario.spec.robot
    spec = {"source": robot} if isinstance(robot, str) else robot.model_dump(exclude_none=True)
    for key in keys:
        if selection.get(key) is not None:
            spec[key] = selection[key]
    return scenario.with_updates(robot=spec)


def scenario_from_target(
    command: str,
    target: str | None,
    actuators: str | None,
    args: argparse.Namespace,
    controller_file: str | None = None,
):
    """The scenario a command's ``SCENARIO | ROBOT ACTUATORS`` names, with the CLI's joint
    selection (``--actuated-joints``/``--locked``) and ``--controller FILE`` applied.

    ``target`` None: the paper's canonical case; a ``.yaml`` alone: that scenario; a robot
    (zoo/bundled name or URDF) with ``actuators``: the scenario ``rledctl simulate ROBOT
    ACTUATORS`` runs (:func:`~rledctl.sim.scenario.scenario_for`).

    Raises:
        ConfigError: a robot without its actuator YAML, or a controller file that is not
            ``{name: ..., gains: ...}``.
    """
    from rledctl.sim.scenario import (
        canonical_scenario_path,
        load_scenario,
        read_yaml,
        scenario_for,
    )

    selection = joint_selection(args)
    if actuators is not None:
        scenario = scenario_for(target, actuators, **selection)
    elif target is None or target.endswith((".yaml", ".yml")):
        path = canonical_scenario_path() if target is None else target
        scenario = apply_joint_selection(load_scenario(path), selection)
    else:
        raise ConfigError(f"{command} {target}: give the actuator YAML too (ROBOT ACTUATORS)")
    if controller_file:
        data = read_yaml(controller_file, "file")
        if not isinstance(data, dict) or "name" not in data:
            raise ConfigError(f"{controller_file}: expected a mapping with 'name' and 'gains'")
        scenario = scenario.with_updates(controller=data)
    return scenario


def _no_repeats(option: str, names: list[str]) -> None:
    seen = set()
    for n in names:
        if n in seen:
            raise ConfigError(f"{option}: joint '{n}' given twice")
        seen.add(n)
