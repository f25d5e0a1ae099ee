"""The scenario file's schema: pydantic specs of its sections, and one-line validation.

Every key is checked (unknown keys are errors, every float finite) and :func:`validate_spec`
turns pydantic's errors into one :class:`~rledctl.errors.ConfigError` line naming the file
and the key; the bounds on one run's length (:data:`MAX_SAMPLES`,
:data:`MAX_LOGGED_SAMPLES`) are part of the schema.
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from rledctl import yamlio
from rledctl.errors import ConfigError

__all__ = [
    "MAX_LOGGED_SAMPLES",
    "MAX_SAMPLES",
    "ControllerSpec",
    "ElectricalSpec",
    "FrictionSpec",
    "InitialSpec",
    "MeasurementSpec",
    "PayloadSpec",
    "PlantSpec",
    "RobotSpec",
    "ScenarioSpec",
    "SimulationSpec",
    "UncertaintySpec",
    "Vector",
]


class _Strict(BaseModel):
    # every float of a scenario is finite (NaN and ±inf are refused, also inside lists)
    model_config = ConfigDict(extra="forbid", arbitrary_types_allowed=True, allow_inf_nan=False)


#: Most controller samples one run may take (duration / Ts): beyond it a run is a typo.
MAX_SAMPLES = 1e9
#: Most logged samples one run may keep (duration / (Ts · log_every)): the log is in memory.
MAX_LOGGED_SAMPLES = 2e7


Vector = float | list[float]


class RobotSpec(_Strict):
    source: str
    actuated_joints: list[str] | None = None
    locked: list[str] | dict[str, float] | None = None
    xacro_args: dict[str, str | int | float | bool] | None = None  # a xacro file's arguments
    package_paths: list[str] | None = None  # ROS package directories (relative to the file)
    balance_inertia: bool = False  # project inconsistent link inertias (docs/robot_files.md)


class PayloadSpec(_Strict):
    mass: float = Field(gt=0, le=1e6)
    frame: str
    offset: list[float] = Field(default=[0.0, 0.0, 0.0], min_length=3, max_length=3)
    radius: float = Field(default=0.0, ge=0)


class ElectricalSpec(_Strict):
    L: Vector | None = None
    R: Vector | None = None
    Ke: Vector | None = None
    KN: Vector | None = None
    J: Vector | None = None
    L_scale: Vector | None = None
    R_scale: Vector | None = None
    Ke_scale: Vector | None = None
    KN_scale: Vector | None = None
    voltage_limit: Vector | None = None
    current_limit: Vector | None = None  # the drives' peak current rating [A] (checked)


class FrictionSpec(_Strict):
    """``plant.friction`` (:mod:`rledctl.model.friction`): τ_f = b·q̇ + Coulomb (c⁺ for q̇ > 0,
    c⁻ = ``coulomb_negative`` for q̇ < 0, regularised by tanh(q̇/ε_f)) + a Stribeck excess
    Δ·e^{−(q̇/v_s)²} + an offset τ_0. A part not given (``viscous`` b [N·m·s/rad], ``coulomb``
    c [N·m]) is the URDF's ``<dynamics damping>`` / ``<dynamics friction>`` unless
    ``from_urdf: false`` (then zero); ``smoothing`` is ε_f [rad/s], or ``auto`` (the
    default): the smallest ε_f ≥ 1e-3 rad/s whose rest mode the plant step resolves
    (:func:`~rledctl.model.friction.coulomb_smoothing_for`)."""

    viscous: Vector | None = None
    coulomb: Vector | None = None
    coulomb_negative: Vector | None = None
    stribeck: Vector | None = None
    stribeck_velocity: Vector | None = None
    offset: Vector | None = None
    smoothing: float | Literal["auto"] = "auto"
    from_urdf: bool = True

    @field_validator("smoothing")
    @classmethod
    def _smoothing(cls, value):
        if value != "auto" and not value > 0:
            raise ValueError(f"expected 'auto' or a value > 0 [rad/s], got {value!r}")
        return value


class LawFrictionSpec(_Strict):
    """``controller.friction``: the friction columns of the law's regressor
    (:meth:`~rledctl.symbolic.regressor.AugmentedRegressor.with_friction`): ``terms`` (a
    subset of viscous, coulomb, coulomb_asymmetry, offset), ``smoothing`` ε_d [rad/s] of
    tanh(q̇_d/ε_d), and nominal values (``viscous`` b, ``coulomb`` c⁺, ``coulomb_negative``
    c⁻, ``offset`` τ_0) that replace the robot file's ``<dynamics>`` in α̂(0)."""

    terms: list[str] | None = None
    smoothing: float = Field(default=1e-3, gt=0)
    viscous: Vector | None = None
    coulomb: Vector | None = None
    coulomb_negative: Vector | None = None
    offset: Vector | None = None


class PlantSpec(_Strict):
    inertia_scale: Vector = 1.0
    payload: PayloadSpec | list[PayloadSpec] | None = None
    electrical: ElectricalSpec | None = None
    friction: FrictionSpec | None = None


class InitialSpec(_Strict):
    q_offset: Vector | None = None
    q: list[float] | None = None
    q_dot: list[float] | str | None = None  # values, "desired" (q̇_d(0)) or "zero"
    I: list[float] | None = None


class ControllerSpec(_Strict):
    name: str = "hybrid"
    plugin: str | None = None  # a .py file (relative to the scenario) or module registering laws
    gains: dict[str, Any] | str = {}  # or "auto" / {auto: true, ...}: control/gain_design.py
    # "auto": viscous + coulomb columns when the robot file, controller.friction or the
    # uncertainty section gives friction; "none"; a list of terms; or LawFrictionSpec
    friction: Literal["auto", "none"] | list[str] | LawFrictionSpec = "auto"


class SimulationSpec(_Strict):
    Ts: float = Field(default=1e-4, gt=0)
    duration: float = Field(default=20.0, gt=0)
    substeps: int | None = Field(default=None, ge=1)
    coupling_threshold: float | None = Field(default=None, ge=0)  # None: from the tolerance
    log_every: int = Field(default=1, ge=1)
    max_velocity: float = Field(default=1e3, gt=0)
    max_current: float = Field(default=1e5, gt=0)

    @model_validator(mode="after")
    def _bounded_run(self) -> SimulationSpec:
        if self.Ts > self.duration:
            raise ValueError(
                f"Ts = {self.Ts:g} s is longer than duration = {self.duration:g} s "
                "(not one full sample)"
            )
        samples = self.duration / self.Ts
        if samples > MAX_SAMPLES:
            raise ValueError(
                f"duration / Ts = {samples:.3g} samples, more than {MAX_SAMPLES:.0e}: "
                "shorten duration or raise Ts"
            )
        if samples / self.log_every > MAX_LOGGED_SAMPLES:
            raise ValueError(
                f"duration / (Ts · log_every) = {samples / self.log_every:.3g} logged samples, "
                f"more than {MAX_LOGGED_SAMPLES:.0e} (kept in memory): raise log_every"
            )
        return self


class MeasurementSpec(_Strict):
    encoder_counts: int | None = Field(default=None, ge=2)
    linear_resolution: float = Field(default=1e-6, gt=0)
    current_noise_std: float = Field(default=0.0, ge=0)
    seed: int = 0


def _range(value: list[float], what: str, positive: bool = True) -> list[float]:
    if len(value) != 2 or not value[0] <= value[1] or (positive and value[0] <= 0) or value[0] < 0:
        bound = "0 < low ≤ high" if positive else "0 ≤ low ≤ high"
        raise ValueError(f"expected [low, high] with {bound}{what}, got {value}")
    return [float(value[0]), float(value[1])]


class PayloadRangeSpec(_Strict):
    """``uncertainty.payload``: an unknown payload at ``frame``: its mass anywhere in
    [low, high] [kg], its centre of mass anywhere in the box ``com_box`` (two opposite
    corners [m] in the frame; default the point ``offset``), a solid sphere of ``radius``."""

    mass: list[float]
    frame: str
    com_box: list[list[float]] | None = None
    offset: list[float] = Field(default=[0.0, 0.0, 0.0], min_length=3, max_length=3)
    radius: float = Field(default=0.0, ge=0)

    @field_validator("mass")
    @classmethod
    def _mass(cls, value):
        return _range(value, " [kg]", positive=False)

    @field_validator("com_box")
    @classmethod
    def _box(cls, value):
        if value is None:
            return value
        if len(value) != 2 or any(len(c) != 3 for c in value):
            raise ValueError("expected two corners [[x, y, z], [x, y, z]] [m]")
        lo = [min(a, b) for a, b in zip(*value, strict=True)]
        hi = [max(a, b) for a, b in zip(*value, strict=True)]
        return [lo, hi]


class MotorRangeSpec(_Strict):
    """``uncertainty.electrical``: each joint's true L, R, Ke, K_N anywhere in
    [low, high] × its value in the actuator file (every joint on its own)."""

    L_scale: list[float] | None = None
    R_scale: list[float] | None = None
    Ke_scale: list[float] | None = None
    KN_scale: list[float] | None = None

    @field_validator("L_scale", "R_scale", "Ke_scale", "KN_scale")
    @classmethod
    def _scales(cls, value, info):
        return None if value is None else _range(value, " (× the actuator file's value)")


class SensorSpec(_Strict):
    """``uncertainty.measurement``: the sensors every sampled plant is measured with."""

    encoder_counts: int | None = Field(default=None, ge=2)
    current_noise_std: float | None = Field(default=None, ge=0)


class FrictionRangeSpec(_Strict):
    """``uncertainty.friction``: each joint's true friction anywhere in the declared range:
    ``viscous_scale`` / ``coulomb_scale`` [low, high] × the robot file's ``<dynamics>``
    values, or absolute ranges ``viscous`` [N·m·s/rad] / ``coulomb`` [N·m] [low, high] (every
    joint on its own)."""

    viscous_scale: list[float] | None = None
    coulomb_scale: list[float] | None = None
    viscous: list[float] | None = None
    coulomb: list[float] | None = None

    @field_validator("viscous_scale", "coulomb_scale")
    @classmethod
    def _scales(cls, value):
        return None if value is None else _range(value, " (× the file's friction)")

    @field_validator("viscous", "coulomb")
    @classmethod
    def _absolute(cls, value):
        return None if value is None else _range(value, " [N·m·s/rad or N·m]", positive=False)


class UncertaintySpec(_Strict):
    """``uncertainty``: what the user does not know about the plant (studies/uncertainty:
    ``gains: auto`` designs for it, ``rledctl tune --robust`` and sweeps sample it)."""

    payload: PayloadRangeSpec | None = None
    inertia_scale: list[float] | None = None
    electrical: MotorRangeSpec | None = None
    measurement: SensorSpec | None = None
    friction: FrictionRangeSpec | None = None
    samples: int = Field(default=48, ge=1, le=10000)
    seed: int = 0

    @field_validator("inertia_scale")
    @classmethod
    def _inertia(cls, value):
        return None if value is None else _range(value, " (× each link's inertial parameters)")


class ScenarioSpec(_Strict):
    name: str = "scenario"
    robot: str | RobotSpec
    actuators: str
    plant: PlantSpec = PlantSpec()
    trajectory: dict[str, Any]
    initial: InitialSpec = InitialSpec()
    controller: ControllerSpec = ControllerSpec()
    simulation: SimulationSpec = SimulationSpec()
    measurement: MeasurementSpec = MeasurementSpec()
    uncertainty: UncertaintySpec | None = None

    @field_validator("*", mode="after")
    @classmethod
    def _finite(cls, value):
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError("must be a finite number")
        return value


#: Which pydantic error to report first when a value fails several ways (a union's branches).
_ERROR_RANK = {"extra_forbidden": 0, "finite_number": 1, "value_error": 2, "missing": 3}
#: Union branch names pydantic puts in an error's location (not keys of the file).
_UNION_BRANCHES = {"float", "int", "str", "bool", "RobotSpec", "PayloadSpec", "list[float]"}


def validate_spec(data: dict, where: str) -> ScenarioSpec:
    """``data`` validated into a :class:`ScenarioSpec`; a one-line ConfigError naming
    ``where`` and the offending key otherwise."""
    try:
        return ScenarioSpec.model_validate(data)
    except ValidationError as exc:
        err = min(exc.errors(), key=lambda e: _ERROR_RANK.get(e["type"], len(_ERROR_RANK)))
        loc = ".".join(
            str(x)
            for x in err["loc"]
            if not str(x).startswith(("function-", "union"))
            and str(x) not in _UNION_BRANCHES
            and "[" not in str(x)
        )
        kind = err["type"]
        if kind == "extra_forbidden":
            msg = "unknown key"
        elif kind == "missing":
            msg = "missing"
        elif kind == "value_error":
            msg = str(err["msg"]).removeprefix("Value error, ")
        else:
            msg = f"{err['msg']} (got {yamlio.excerpt(err.get('input'))})"
        more = f" (and {len(exc.errors()) - 1} more)" if len(exc.errors()) > 1 else ""
        raise ConfigError(f"{where}: {loc}: {msg}{more}") from None
