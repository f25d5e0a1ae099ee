"""rledctl: hybrid adaptive/robust velocity-free control of RLED robot arms."""

from rledctl.errors import ConfigError, DivergenceError, ModelError, RledError
from rledctl.robot import RobotModel, load_robot

__all__ = [
    "ConfigError",
    "DivergenceError",
    "ModelError",
    "RledError",
    "RobotModel",
    "load_robot",
]
__version__ = "0.1.0"
