"""The wiring of one closed-loop run: what both backends receive (:class:`Setup`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rledctl.model.actuators import ActuatorSet
from rledctl.model.robot import RobotModel
from rledctl.model.trajectory import Trajectory
from rledctl.sim.loop import LoopSettings, Measurement
from rledctl.sim.plant import RLEDPlant

__all__ = ["Setup"]


@dataclass(eq=False)
class Setup:
    """Everything one run needs, built from a scenario (see ``Scenario.build``).

    Attributes:
        robot: the nominal robot; actuators: true and nominal motor values.
        plant: the truth (eqs. (1)–(2)); trajectory: q_d(t).
        controller: a :class:`~rledctl.control.law.Law` (both backends) or a plain
            :class:`~rledctl.control.base.Controller` (python backend only).
        q0, q_dot0, I0: initial plant state [rad, rad/s, A].
        settings, measurement: timing, limits and what the controller sees.
        regressor: the nominal :class:`~rledctl.symbolic.regressor.AugmentedRegressor`.
    """

    robot: RobotModel
    actuators: ActuatorSet
    plant: RLEDPlant
    trajectory: Trajectory
    controller: Any
    q0: np.ndarray
    q_dot0: np.ndarray | None
    I0: np.ndarray | None
    settings: LoopSettings
    measurement: Measurement
    regressor: Any
