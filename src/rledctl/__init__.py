"""rledctl: hybrid adaptive/robust velocity-free control of RLED robot arms.

The public API (see README.md and docs/architecture.md): ``load_robot``,
``load_actuators``, ``derive_regressor``, ``HybridAdaptiveRobust`` and ``HybridGains``,
``RLEDPlant``, ``load_scenario``, ``scenario_for``, ``simulate`` (one run of a scenario or a
built ``Setup``, either backend), ``Simulator`` (a compiled run stepped: ``advance_to(t)``,
its state read and set, a monitor), ``simulate_many`` (ensembles and sweeps of scenarios),
``JointFriction`` (docs/friction.md),
``SimResult``, ``write_figures``, ``run_sweep`` (a sweep file on Dask), identification
(``design_excitation``, ``log_from_result``, ``load_log`` and ``EffortSpec``, ``identify``
and ``IdentifySettings``,
``validate_identification``, ``write_identification``), and the errors.
``rledctl.control`` holds the law author's API, ``rledctl.viz.animate`` the 3D animation of a
run, ``rledctl.export`` the C export.

The names are imported when first used (PEP 562), so ``import rledctl`` and ``rledctl --help``
do not pay for Pinocchio, CasADi and SciPy before a command needs them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: Public name → the module that defines it.
_API = {
    "ActuatorSet": "rledctl.model.actuators",
    "load_actuators": "rledctl.model.actuators",
    "AugmentedRegressor": "rledctl.symbolic.regressor",
    "derive_regressor": "rledctl.symbolic.regressor",
    "ConfigError": "rledctl.errors",
    "DivergenceError": "rledctl.errors",
    "ModelError": "rledctl.errors",
    "RledError": "rledctl.errors",
    "Notice": "rledctl.errors",
    "Controller": "rledctl.control.controller",
    "HybridAdaptiveRobust": "rledctl.control.hybrid",
    "HybridGains": "rledctl.control.gains",
    "PlantDeviations": "rledctl.sim.plant",
    "RLEDPlant": "rledctl.sim.plant",
    "RobotModel": "rledctl.model.robot",
    "load_robot": "rledctl.model.robot",
    "Scenario": "rledctl.sim.scenario",
    "load_scenario": "rledctl.sim.scenario",
    "scenario_for": "rledctl.sim.scenario",
    "canonical_scenario_path": "rledctl.sim.scenario",
    "Setup": "rledctl.sim.system",
    "SimResult": "rledctl.sim.results",
    "simulate": "rledctl.sim.run",
    "Simulator": "rledctl.sim.compiled",
    "JointFriction": "rledctl.model.friction",
    "simulate_many": "rledctl.sim.ensemble",
    "write_figures": "rledctl.sim.plots",
    "run_sweep": "rledctl.studies.sweep",
    "log_from_result": "rledctl.logs.joint_log",
    "load_log": "rledctl.logs.readers",
    "EffortSpec": "rledctl.logs.joint_log",
    "IdentifySettings": "rledctl.studies.identify",
    "design_excitation": "rledctl.studies.excite",
    "identify": "rledctl.studies.identify",
    "validate_identification": "rledctl.studies.identify",
    "write_identification": "rledctl.studies.identify_report",
}

__all__ = [
    "ActuatorSet",
    "AugmentedRegressor",
    "ConfigError",
    "Controller",
    "DivergenceError",
    "EffortSpec",
    "HybridAdaptiveRobust",
    "HybridGains",
    "IdentifySettings",
    "ModelError",
    "Notice",
    "PlantDeviations",
    "RLEDPlant",
    "RledError",
    "RobotModel",
    "Scenario",
    "Setup",
    "SimResult",
    "canonical_scenario_path",
    "derive_regressor",
    "design_excitation",
    "identify",
    "load_actuators",
    "load_log",
    "load_robot",
    "load_scenario",
    "log_from_result",
    "run_sweep",
    "scenario_for",
    "simulate",
    "simulate_many",
    "Simulator",
    "JointFriction",
    "validate_identification",
    "write_figures",
    "write_identification",
]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'rledctl' has no attribute '{name}'")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))


if TYPE_CHECKING:  # static analysers and IDEs see the names
    from rledctl.control.controller import Controller
    from rledctl.control.gains import HybridGains
    from rledctl.control.hybrid import HybridAdaptiveRobust
    from rledctl.errors import ConfigError, DivergenceError, ModelError, RledError
    from rledctl.logs.joint_log import log_from_result
    from rledctl.logs.readers import load_log
    from rledctl.model.actuators import ActuatorSet, load_actuators
    from rledctl.model.friction import JointFriction
    from rledctl.model.robot import RobotModel, load_robot
    from rledctl.sim.compiled import Simulator
    from rledctl.sim.ensemble import simulate_many
    from rledctl.sim.plant import PlantDeviations, RLEDPlant
    from rledctl.sim.plots import write_figures
    from rledctl.sim.results import SimResult
    from rledctl.sim.run import simulate
    from rledctl.sim.scenario import Scenario, canonical_scenario_path, load_scenario, scenario_for
    from rledctl.sim.system import Setup
    from rledctl.studies.excite import design_excitation
    from rledctl.studies.identify import identify, validate_identification
    from rledctl.studies.identify_report import write_identification
    from rledctl.studies.sweep import run_sweep
    from rledctl.symbolic.regressor import AugmentedRegressor, derive_regressor
