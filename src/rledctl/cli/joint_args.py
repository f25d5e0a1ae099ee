"""``--actuated-joints`` and ``--locked NAME[=VALUE]``: which joints of a URDF are actuated.

Shared by ``simulate``, ``check``, ``tune``, ``init`` and ``regressor``; they map onto
``load_robot(source, actuated_joints=..., locked=...)`` and a scenario's
``robot: {source, actuated_joints, locked}``.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from rledctl.errors import ConfigError

__all__ = ["add_joint_arguments", "apply_joint_selection", "joint_selection"]


def add_joint_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--actuated-joints J1,J2,...`` and ``--locked NAME[=VALUE]`` (repeatable)."""
    p.add_argument(
        "--actuated-joints",
        metavar="J1,J2,...",
        help="actuate only these joints (comma-separated); every other movable joint is locked",
    )
    p.add_argument(
        "--locked",
        metavar="NAME[=VALUE]",
        action="append",
        help="lock a joint (repeat, or comma-separate), at VALUE [rad or m] if given, else at "
        "the reference posture; give a value for every locked joint or for none",
    )


def joint_selection(args: argparse.Namespace) -> dict[str, Any]:
    """``{"actuated_joints": [...] | None, "locked": [...] | {name: value} | None}``.

    Raises:
        ConfigError: an empty name, a value that is not a finite number, a joint given
            twice, or values for some locked joints but not for others.
    """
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
    """The scenario with its robot's ``actuated_joints`` / ``locked`` replaced by the CLI's."""
    if selection.get("actuated_joints") is None and selection.get("locked") is None:
        return scenario
    robot = scenario.spec.robot
    spec = {"source": robot} if isinstance(robot, str) else robot.model_dump(exclude_none=True)
    for key in ("actuated_joints", "locked"):
        if selection.get(key) is not None:
            spec[key] = selection[key]
    return scenario.with_updates(robot=spec)


def _no_repeats(option: str, names: list[str]) -> None:
    seen = set()
    for n in names:
        if n in seen:
            raise ConfigError(f"{option}: joint '{n}' given twice")
        seen.add(n)
