"""Which points of a sweep run together as ensembles, and in how many Dask tasks.

Points of a compiled sweep that differ only in numbers — plant inertias, payloads, motor
values, gains, the initial state, the noise, the divergence limits — run in the same loop
structure and can share one generated function (:mod:`rledctl.sim.ensemble`). Here they are
pre-grouped cheaply, from their scenarios alone: :func:`group_key` is the resolved scenario
with those numbers masked (robot, actuator file, trajectory, controller name and plugin,
Ts, duration, substeps, log_every and every string, boolean and None kept). The exact
check is done on the worker (:func:`rledctl.sim.ensemble.structure_key`: a structural option
that is a number, such as a zero friction or ``boundary_layer``, splits a group there,
and a member that does not fit runs alone), so a coarse group is only a good guess.

Each group is split evenly into tasks (:func:`plan_tasks`) of at most
:data:`~rledctl.sim.ensemble.MAX_MEMBERS` and at least :data:`MIN_MEMBERS` points, aiming at
:data:`TASKS_PER_WORKER` tasks per worker, so two workers stay busy to the end (the last
task of a 300-point sweep of the paper case takes ~0.5 s) while every task pays the
loop's build once.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

__all__ = ["MIN_MEMBERS", "TASKS_PER_WORKER", "group_key", "members_per_task", "plan_tasks"]

#: Tasks per worker a group is split into (when its size allows).
TASKS_PER_WORKER = 4
#: Fewest points in one ensemble task (below it the build is not amortised).
MIN_MEMBERS = 8
#: Laws whose compiled code holds the true plant's inertias (never grouped across plants).
TRUE_PLANT_LAWS = frozenset({"computed_torque"})
#: Simulation settings that are numbers of p (the others fix the loop's structure).
_NUMERIC_SIMULATION = ("max_velocity", "max_current")
_NUMERIC_MEASUREMENT = ("current_noise_std", "seed", "linear_resolution")


def group_key(scenario: Any) -> str:
    """The scenario's structure as far as the file tells (module docstring), as JSON."""
    data = scenario.spec.model_dump(mode="json")
    data.pop("name", None)
    ctrl = data["controller"]
    if ctrl.get("name") not in TRUE_PLANT_LAWS:
        data["plant"] = _masked(data["plant"])
    if isinstance(ctrl.get("gains"), dict):
        ctrl["gains"] = _masked(ctrl["gains"])
    data["initial"] = _masked(data["initial"])
    for section, names in (
        ("simulation", _NUMERIC_SIMULATION),
        ("measurement", _NUMERIC_MEASUREMENT),
    ):
        for name in names:
            if name in data[section]:
                data[section][name] = _masked(data[section][name])
    return json.dumps(data, sort_keys=True)


def members_per_task(count: int, workers: int) -> int:
    """Points per ensemble task for a group of ``count`` on ``workers`` workers."""
    from rledctl.sim.ensemble import MAX_MEMBERS

    target = math.ceil(count / max(1, workers * TASKS_PER_WORKER))
    return max(1, min(MAX_MEMBERS, max(MIN_MEMBERS, target), count))


def plan_tasks(
    scenarios: Mapping[str, Any], workers: int, backend: str = "compiled"
) -> list[list[str]]:
    """The Dask tasks of a sweep: lists of point keys, largest first.

    Args:
        scenarios: key → the point's :class:`~rledctl.sim.scenario.Scenario` (or an
            exception if it could not be resolved: that point runs alone and fails there).
        workers: workers the tasks are spread over.
        backend: only ``"compiled"`` points are grouped.

    A group (same :func:`group_key`) of two or more is split evenly into tasks of
    :func:`members_per_task` points; every other point is a task of its own.
    """
    if backend != "compiled":
        return [[k] for k in scenarios]
    groups: dict[str, list[str]] = {}
    tasks: list[list[str]] = []
    for key, sc in scenarios.items():
        try:
            g = group_key(sc)
        except Exception:
            tasks.append([key])
            continue
        groups.setdefault(g, []).append(key)
    for keys in groups.values():
        per = members_per_task(len(keys), workers)
        count = math.ceil(len(keys) / per)
        size, extra = divmod(len(keys), count)
        start = 0
        for i in range(count):
            stop = start + size + (i < extra)
            tasks.append(keys[start:stop])
            start = stop
    return sorted(tasks, key=len, reverse=True)


def _masked(value: Any) -> Any:
    """Every int or float (not bool) of a nested value replaced by ``"#"``."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        return "#"
    if isinstance(value, dict):
        return {k: _masked(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_masked(v) for v in value]
    return value
