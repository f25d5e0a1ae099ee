"""Controllers of RLED arms: the redesign (eqs. (6)–(20)) and the baselines it is compared with.

Every controller implements :class:`Controller` (``reset``, ``step``, ``log``) and is
registered in :data:`CONTROLLERS` under its ``name``:

- ``"hybrid"``: :class:`HybridAdaptiveRobust`, position and current feedback only;
- ``"su1995"``: :class:`Su1995`, the design of [16] (needs q̇ and Φ̇a);
- ``"computed_torque"``: :class:`ComputedTorque`, perfect-model best case (needs q̇);
- ``"hybrid_fixed"``: :func:`hybrid_fixed`, the redesign with adaptation off.
"""

from dataclasses import replace
from typing import Any

from rledctl.control.base import Controller, ControllerBase, ControllerState
from rledctl.control.baselines import (
    ComputedTorque,
    ComputedTorqueState,
    Su1995,
    Su1995State,
    hybrid_fixed,
)
from rledctl.control.hybrid import (
    EmbeddedCurrentController,
    EmbeddedState,
    HybridAdaptiveRobust,
    HybridGains,
    HybridState,
    projection_set,
    theorem_conditions,
    with_adaptation_off,
)
from rledctl.control.projection import box_project, project

#: Registry name → constructor (class or factory).
CONTROLLERS = {
    "hybrid": HybridAdaptiveRobust,
    "su1995": Su1995,
    "computed_torque": ComputedTorque,
    "hybrid_fixed": hybrid_fixed,
}


def build_controller(
    name: str,
    gains: dict[str, Any],
    *,
    regressor,
    actuators,
    trajectory,
    Ts: float,
    robot,
    plant=None,
):
    """Build a registered controller from its name and a gains mapping (a scenario's).

    Args:
        name: a key of :data:`CONTROLLERS`.
        gains: for ``hybrid``, ``hybrid_fixed`` and ``su1995`` the fields of
            :class:`HybridGains` (``su1995`` also takes ``velocity``); for
            ``computed_torque`` ``Kp``, ``Kd``, ``current_bandwidth``, ``saturate_voltage``.
        regressor, actuators, trajectory, Ts, robot: the nominal model the controller is
            designed on (the adaptive controllers only use the actuators' nominal values).
        plant: the true plant; ``computed_torque`` is given its model (perfect knowledge).
    """
    from rledctl.errors import ConfigError

    opts = dict(gains or {})
    if name in ("hybrid", "hybrid_fixed", "su1995"):
        extra = (
            {"velocity": opts.pop("velocity")} if name == "su1995" and "velocity" in opts else {}
        )
        return CONTROLLERS[name](
            regressor, actuators, HybridGains.from_dict(opts), trajectory, Ts, robot, **extra
        )
    if name == "computed_torque":
        robot_true = robot if plant is None else replace(robot, model=plant.model)
        known = {"Kp", "Kd", "current_bandwidth", "saturate_voltage"}
        for key in opts:
            if key not in known:
                raise ConfigError(
                    f"computed_torque.{key}: unknown gain (known: {', '.join(sorted(known))})"
                )
        return ComputedTorque(robot_true, actuators, trajectory, Ts, **opts)
    raise ConfigError(f"unknown controller '{name}' (available: {', '.join(CONTROLLERS)})")


__all__ = [
    "CONTROLLERS",
    "build_controller",
    "ComputedTorque",
    "ComputedTorqueState",
    "Controller",
    "ControllerBase",
    "ControllerState",
    "EmbeddedCurrentController",
    "EmbeddedState",
    "HybridAdaptiveRobust",
    "HybridGains",
    "HybridState",
    "Su1995",
    "Su1995State",
    "box_project",
    "hybrid_fixed",
    "project",
    "projection_set",
    "theorem_conditions",
    "with_adaptation_off",
]
