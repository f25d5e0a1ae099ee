"""Control laws of RLED arms: the redesign (eqs. (6)–(20)) and the baselines it is compared with.

Every controller is a :class:`Law` (:mod:`rledctl.control.law`): written once against
:mod:`rledctl.ops`, run with NumPy by the python backend and traced into C by the
compiled one. Laws are registered by name (:mod:`rledctl.control.registry`):

- ``"hybrid"``: :class:`HybridAdaptiveRobust`, position and current feedback only;
- ``"su1995"``: :class:`Su1995`, the design of [16] (needs q̇ and Φ̇a);
- ``"computed_torque"``: :class:`ComputedTorque`, perfect-model best case (needs q̇);
- ``"hybrid_fixed"``: :func:`hybrid_fixed`, the redesign with adaptation off;

and any law a user registers with :func:`register_law`. A plain Python object implementing
the :class:`Controller` protocol (``reset``, ``step``, ``log``) runs on the python backend only.
"""

from rledctl.control.computed_torque import ComputedTorque
from rledctl.control.controller import Controller
from rledctl.control.gains import HybridGains, theorem_conditions, with_adaptation_off
from rledctl.control.hybrid import (
    EmbeddedCurrentLaw,
    HybridAdaptiveRobust,
    hybrid_fixed,
    projection_set,
)
from rledctl.control.law import INPUTS, Law, LawState, LawStepper
from rledctl.control.model_functions import (
    ModelFunctions,
    nominal_model_functions,
    regressor_functions,
)
from rledctl.control.projection import box_project, project
from rledctl.control.registry import (
    LawContext,
    available_laws,
    build_controller,
    build_law,
    load_plugin,
    register_law,
)
from rledctl.control.su1995 import Su1995
from rledctl.ops import CASADI, NUMPY, ModelFunction

__all__ = [
    "CASADI",
    "INPUTS",
    "NUMPY",
    "ComputedTorque",
    "Controller",
    "EmbeddedCurrentLaw",
    "HybridAdaptiveRobust",
    "HybridGains",
    "Law",
    "LawContext",
    "LawState",
    "LawStepper",
    "ModelFunction",
    "ModelFunctions",
    "Su1995",
    "available_laws",
    "box_project",
    "build_controller",
    "build_law",
    "hybrid_fixed",
    "load_plugin",
    "nominal_model_functions",
    "project",
    "projection_set",
    "regressor_functions",
    "register_law",
    "theorem_conditions",
    "with_adaptation_off",
]
