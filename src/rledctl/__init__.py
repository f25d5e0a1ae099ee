"""rledctl: hybrid adaptive/robust velocity-free control of RLED robot arms.

The public API (see README.md and docs/architecture.md): ``load_robot``,
``load_actuators``, ``derive_regressor``, ``HybridAdaptiveRobust`` and ``HybridGains``,
``RLEDPlant``, ``load_scenario``, ``simulate``, ``SimResult``, and the errors
(``rledctl.viz.animate``, the 3D animation page of a run, sits above ``sim`` as a layer
of its own, beside ``studies``).
"""

from rledctl.control import Controller, HybridAdaptiveRobust, HybridGains
from rledctl.errors import ConfigError, DivergenceError, ModelError, Notice, RledError
from rledctl.model.actuators import ActuatorSet, load_actuators
from rledctl.model.robot import RobotModel, load_robot
from rledctl.sim.plant import PlantDeviations, RLEDPlant
from rledctl.sim.results import SimResult
from rledctl.sim.run import simulate
from rledctl.sim.scenario import Scenario, load_scenario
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
    "Notice",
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
