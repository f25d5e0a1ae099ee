"""rledctl: hybrid adaptive/robust velocity-free control of RLED robot arms.

The public API (see README.md and docs/architecture.md): ``load_robot``,
``load_actuators``, ``derive_regressor``, ``HybridAdaptiveRobust`` and ``HybridGains``,
``RLEDPlant``, ``load_scenario``, ``simulate``, ``SimResult``, and the errors.
"""

from rledctl.actuators import ActuatorSet, load_actuators
from rledctl.config import Scenario, load_scenario
from rledctl.control import Controller, HybridAdaptiveRobust, HybridGains
from rledctl.errors import ConfigError, DivergenceError, ModelError, RledError
from rledctl.plant import PlantDeviations, RLEDPlant
from rledctl.results import SimResult
from rledctl.robot import RobotModel, load_robot
from rledctl.simulate import simulate
from rledctl.symbolic.regressor import AugmentedRegressor, derive_regressor

__all__ = [
    "ActuatorSet",
    "AugmentedRegressor",
    "ConfigError",
    "Controller",
    "DivergenceError",
    "HybridAdaptiveRobust",
    "HybridGains",
    "ModelError",
    "PlantDeviations",
    "RLEDPlant",
    "RledError",
    "RobotModel",
    "Scenario",
    "SimResult",
    "derive_regressor",
    "load_actuators",
    "load_robot",
    "load_scenario",
    "simulate",
]
__version__ = "0.1.0"
