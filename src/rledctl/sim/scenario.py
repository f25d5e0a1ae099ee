"""Scenario YAML → the objects of one closed-loop run, with one-line errors.

A scenario names the robot, the actuator file, how the plant differs from the nominal
model, the desired trajectory, the initial state, the controller and its gains, the
timing and the measurement model::

    name: two_link_paper
    robot: two_link                      # zoo/bundled name or URDF path, or
                                         # {source: ..., actuated_joints: [...], locked: [...]}
    actuators: two_link_actuators.yaml   # relative to this file
    plant:
      inertia_scale: 1.0                 # on every body (or one per body)
      payload: {mass: 0.5, frame: tool, offset: [0, 0, 0], radius: 0.05}
      electrical: {L_scale: 1.1, R_scale: 0.85}   # or L: [...], R: [...], Ke: [...]
      friction: {viscous: [0.1, 0.1], coulomb: [0.0, 0.0]}
    trajectory: {type: sinusoid, offset: [0, 0], amplitude: [0.5, 0.5], frequency: [0.2, 0.3]}
    initial: {q_offset: [0.05, -0.05]}   # q(0) = q_d(0) + offset; or q:, q_dot:, I:
    controller:
      name: hybrid                       # hybrid | hybrid_fixed | su1995 | computed_torque
      gains: {kappa: 8, gamma_sq: 30, Gamma: 15, sigma: 0.2, ...}
    simulation: {Ts: 1.0e-5, duration: 20, substeps: null, log_every: 100}
    measurement: {encoder_counts: 65536, current_noise_std: 0.0, seed: 0}

Every key is checked (unknown keys are errors); a bad value raises one
:class:`~rledctl.errors.ConfigError` line naming the file and the key.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from rledctl import yamlio
from rledctl.errors import ConfigError, RledError
from rledctl.model.actuators import ActuatorSet, load_actuators
from rledctl.model.robot import RobotModel, load_robot
from rledctl.model.trajectory import Trajectory, check_within_limits, trajectory_from_config
from rledctl.sim.loop import LoopSettings, Measurement
from rledctl.sim.plant import Payload, PlantDeviations, RLEDPlant
from rledctl.sim.system import Setup

__all__ = [
    "Scenario",
    "Setup",
    "canonical_scenario_path",
    "load_scenario",
    "read_yaml",
    "scenario_for",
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
    voltage_limit: Vector | None = None


class FrictionSpec(_Strict):
    viscous: Vector | None = None
    coulomb: Vector | None = None
    smoothing: float = Field(default=1e-3, gt=0)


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


class SimulationSpec(_Strict):
    Ts: float = Field(default=1e-4, gt=0)
    duration: float = Field(default=20.0, gt=0)
    substeps: int | None = Field(default=None, ge=1)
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

    @field_validator("*", mode="after")
    @classmethod
    def _finite(cls, value):
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError("must be a finite number")
        return value


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario: the spec, the file it came from and its directory."""

    spec: ScenarioSpec
    path: Path | None = None

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def base_dir(self) -> Path:
        return self.path.parent if self.path else Path.cwd()

    def where(self) -> str:
        return str(self.path) if self.path else "<scenario>"

    def with_updates(self, **sections: dict[str, Any]) -> Scenario:
        """A copy with sections updated, e.g. ``with_updates(simulation={"duration": 2})``.

        A mapping is merged into its section, except ``trajectory`` (whose keys depend on
        its type), which is replaced whole.
        """
        data = self.spec.model_dump()
        for key, value in sections.items():
            if key != "trajectory" and isinstance(value, dict) and isinstance(data.get(key), dict):
                data[key] = {**data[key], **value}
            else:
                data[key] = value
        return Scenario(_validate(data, self.where()), self.path)

    def build_robot(self) -> RobotModel:
        """The scenario's robot alone (cached per source, joints and locks)."""
        return _load_robot(self.spec.robot, self.base_dir)

    def build(self) -> Setup:
        """Load the robot and actuators, and build plant, trajectory, controller and state."""
        spec, where = self.spec, self.where()
        robot = _load_robot(spec.robot, self.base_dir)
        act_path = (self.base_dir / spec.actuators).resolve()
        nominal_actuators = load_actuators(act_path, robot)
        actuators = _true_actuators(nominal_actuators, spec.plant.electrical, where)
        plant = RLEDPlant(robot, actuators, _deviations(spec.plant, robot.n, where))
        try:
            trajectory = trajectory_from_config(spec.trajectory, robot.n, base_dir=self.base_dir)
        except RledError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        settings = LoopSettings(**spec.simulation.model_dump())
        check_within_limits(
            trajectory,
            robot.q_lower,
            robot.q_upper,
            settings.duration,
            joint_names=robot.joint_names,
        )
        q0, q_dot0, I0 = _initial_state(spec.initial, trajectory, robot.n, where)
        from rledctl.control.registry import build_controller, load_plugin

        if spec.controller.plugin:
            load_plugin(spec.controller.plugin, self.base_dir)

        regressor = _cached_regressor(robot)
        try:
            gains = _resolve_gains(
                spec.controller, regressor, robot, actuators, trajectory, settings
            )
            controller = build_controller(
                spec.controller.name,
                gains,
                regressor=regressor,
                actuators=actuators,
                trajectory=trajectory,
                Ts=settings.Ts,
                robot=robot,
                plant=plant,
            )
        except RledError as exc:
            raise ConfigError(f"{where}: controller: {exc}") from None
        return Setup(
            robot=robot,
            actuators=actuators,
            plant=plant,
            trajectory=trajectory,
            controller=controller,
            q0=q0,
            q_dot0=q_dot0,
            I0=I0,
            settings=settings,
            measurement=Measurement(**spec.measurement.model_dump()),
            regressor=regressor,
        )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file (relative paths inside are relative to it)."""
    path = Path(path)
    data = read_yaml(path, "scenario file")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping of sections")
    return Scenario(_validate(data, str(path)), path.resolve())


def read_yaml(path: str | Path, what: str = "file") -> Any:
    """A YAML file's content, read by :func:`rledctl.yamlio.read_yaml` (bounded size, no
    alias bombs, duplicate keys refused); ConfigError ``<path>: <what> not found``,
    ``malformed YAML at line N: ...`` and the like (the one reader of scenario, sweep,
    controller and trajectory files)."""
    return yamlio.read_yaml(path, what)


def canonical_scenario_path() -> Path:
    """``configs/two_link_paper.yaml``: the paper's canonical case (``rledctl simulate``)."""
    from rledctl.model.zoo import _bundled_root

    root = _bundled_root()
    path = None if root is None else root.parent / "configs" / "two_link_paper.yaml"
    if path is None or not path.is_file():
        raise ConfigError("the canonical scenario configs/two_link_paper.yaml is not installed")
    return path


def scenario_for(
    robot: str | Path,
    actuators: str | Path,
    controller: dict[str, Any] | None = None,
    trajectory: dict[str, Any] | str | None = None,
    simulation: dict[str, Any] | None = None,
    name: str | None = None,
    actuated_joints: list[str] | None = None,
    locked: list[str] | dict[str, float] | None = None,
) -> Scenario:
    """A scenario for any arm from its robot source and actuator file (``rledctl simulate R A``).

    Defaults: the redesign with ``gains: auto`` (docs/gain_design.md); a sinusoid of 0.2 rad
    (kept inside the joint limits) about the robot's reference posture at 0.2–0.35 Hz;
    q(0) = q_d(0) + 0.02 rad; Ts = 1e-4 s for 5 s. Each section given replaces the default
    one. ``actuated_joints`` and ``locked`` are those of :func:`~rledctl.model.robot.load_robot`.
    """
    act_path = Path(actuators).resolve()
    if not act_path.is_file():
        raise ConfigError(f"{actuators}: actuator file not found")
    source = str(robot)
    if source.endswith(".urdf"):
        source = str(Path(source).resolve())
    robot_spec = RobotSpec(source=source, actuated_joints=actuated_joints, locked=locked)
    rob = _load_robot(robot_spec, Path.cwd())
    if trajectory is None or isinstance(trajectory, str):
        trajectory = named_trajectory(trajectory or "sinusoid", rob)
    data = {
        "name": name or f"{rob.name}_hybrid",
        "robot": robot_spec.model_dump(exclude_none=True),
        "actuators": str(act_path),
        "trajectory": trajectory,
        "initial": {"q_offset": 0.02},
        "controller": controller or {"name": "hybrid", "gains": "auto"},
        "simulation": {"Ts": 1e-4, "duration": 5.0, "log_every": 10, **(simulation or {})},
    }
    return Scenario(_validate(data, "<scenario>"), None)


#: Trajectories ``rledctl simulate --trajectory NAME`` knows, about the reference posture.
NAMED_TRAJECTORIES = ("sinusoid", "point_to_point")


def named_trajectory(name: str, robot: RobotModel) -> dict[str, Any]:
    """A trajectory section about the robot's reference posture, inside its joint limits.

    ``"sinusoid"``: amplitude min(0.2 rad, 80 % of the room to the nearer limit), frequencies
    0.2–0.35 Hz across the joints; ``"point_to_point"``: rest-to-rest septic motions from the
    reference posture to +the same amplitude and back, 2 s each.
    """
    q_ref = robot.q_reference
    span = np.minimum(q_ref - robot.q_lower, robot.q_upper - q_ref)
    amplitude = np.minimum(0.2, 0.8 * span)
    if name == "sinusoid":
        return {
            "type": "sinusoid",
            "offset": q_ref.tolist(),
            "amplitude": amplitude.tolist(),
            "frequency": np.linspace(0.2, 0.35, robot.n).tolist(),
        }
    if name == "point_to_point":
        waypoints = [q_ref.tolist(), (q_ref + amplitude).tolist(), q_ref.tolist()]
        return {"type": "point_to_point", "waypoints": waypoints, "durations": [2.0, 2.0]}
    raise ConfigError(
        f"unknown trajectory '{name}' (named: {', '.join(NAMED_TRAJECTORIES)}; or a YAML/CSV file)"
    )


# --------------------------------------------------------------------------- helpers


def _resolve_gains(ctrl: ControllerSpec, regressor, robot, actuators, trajectory, settings):
    """The gains mapping: as given, or ``design_gains`` for ``auto`` / ``{auto: true, ...}``."""
    gains = ctrl.gains
    if isinstance(gains, str):
        if gains != "auto":
            raise ConfigError(f"gains: expected a mapping or 'auto', got {gains!r}")
        gains = {"auto": True}
    if not gains.get("auto"):
        return {k: v for k, v in gains.items() if k != "auto"}
    if ctrl.name not in ("hybrid", "hybrid_fixed", "su1995"):
        raise ConfigError(f"gains: auto designs the hybrid gains, not those of '{ctrl.name}'")
    from rledctl.control.gain_design import design_gains

    overrides = {k: v for k, v in gains.items() if k not in ("auto", "velocity")}
    design = design_gains(
        regressor,
        robot,
        actuators,
        trajectory,
        settings.Ts,
        duration=settings.duration,
        overrides=overrides,
    )
    return {**design.gains, **({"velocity": gains["velocity"]} if "velocity" in gains else {})}


#: Which pydantic error to report first when a value fails several ways (a union's branches).
_ERROR_RANK = {"extra_forbidden": 0, "finite_number": 1, "value_error": 2, "missing": 3}
#: Union branch names pydantic puts in an error's location (not keys of the file).
_UNION_BRANCHES = {"float", "int", "str", "bool", "RobotSpec", "PayloadSpec"}


def _validate(data: dict, where: str) -> ScenarioSpec:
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


@functools.lru_cache(maxsize=16)
def _robot_cached(source: str, actuated: tuple | None, locked: tuple | None) -> RobotModel:
    locked_arg = dict(locked) if locked and isinstance(locked[0], tuple) else locked
    return load_robot(source, actuated_joints=actuated, locked=locked_arg)


def _load_robot(spec: str | RobotSpec, base: Path) -> RobotModel:
    if isinstance(spec, str):
        spec = RobotSpec(source=spec)
    src = spec.source
    if src.endswith(".urdf") and not Path(src).is_absolute():
        src = str((base / src).resolve())
    locked = spec.locked
    locked_key = (
        tuple(sorted(locked.items()))
        if isinstance(locked, dict)
        else (tuple(locked) if locked else None)
    )
    actuated = tuple(spec.actuated_joints) if spec.actuated_joints else None
    return _robot_cached(src, actuated, locked_key)


_REGRESSORS: dict[int, Any] = {}


def _cached_regressor(robot: RobotModel):
    from rledctl.symbolic.regressor import derive_regressor

    if id(robot) not in _REGRESSORS:
        _REGRESSORS[id(robot)] = derive_regressor(robot)
    return _REGRESSORS[id(robot)]


def _true_actuators(act: ActuatorSet, el: ElectricalSpec | None, where: str) -> ActuatorSet:
    if el is None:
        return act
    values = {k: v for k, v in el.model_dump().items() if v is not None}
    limit = values.pop("voltage_limit", None)
    try:
        act = act.with_true(**values) if values else act
        if limit is not None:
            act = replace(act, voltage_limit=np.broadcast_to(np.asarray(limit, float), (act.n,)))
        return act
    except (RledError, ValueError) as exc:
        raise ConfigError(f"{where}: plant.electrical: {exc}") from None


def _deviations(plant: PlantSpec, n: int, where: str) -> PlantDeviations:
    payloads = plant.payload or []
    if isinstance(payloads, PayloadSpec):
        payloads = [payloads]
    fr = plant.friction or FrictionSpec()
    for key, value in (
        ("inertia_scale", plant.inertia_scale),
        ("friction.viscous", fr.viscous),
        ("friction.coulomb", fr.coulomb),
    ):
        if isinstance(value, list) and len(value) != n:
            raise ConfigError(f"{where}: plant.{key}: expected {n} values, got {len(value)}")
    for p in payloads:
        if len(p.offset) != 3:
            raise ConfigError(f"{where}: plant.payload.offset: expected 3 values")
    return PlantDeviations(
        inertia_scale=plant.inertia_scale,
        payloads=tuple(Payload(p.mass, p.frame, tuple(p.offset), p.radius) for p in payloads),
        viscous_friction=fr.viscous,
        coulomb_friction=fr.coulomb,
        coulomb_smoothing=fr.smoothing,
    )


def _initial_state(init: InitialSpec, traj: Trajectory, n: int, where: str):
    q_d0, qd_dot0, _, _ = traj.evaluate(0.0)

    def vec(name, value, default):
        if value is None:
            return default
        arr = (
            np.broadcast_to(np.asarray(value, float), (n,)).copy()
            if np.ndim(value) == 0
            else (np.asarray(value, float))
        )
        if arr.shape != (n,) or not np.all(np.isfinite(arr)):
            raise ConfigError(f"{where}: initial.{name}: expected {n} finite values")
        return arr

    if init.q is not None and init.q_offset is not None:
        raise ConfigError(f"{where}: initial: give q or q_offset, not both")
    q0 = vec("q", init.q, None)
    if q0 is None:
        q0 = q_d0 + vec("q_offset", init.q_offset, np.zeros(n))
    if isinstance(init.q_dot, str):
        if init.q_dot not in ("desired", "zero"):
            raise ConfigError(f"{where}: initial.q_dot: a list, 'desired' or 'zero'")
        q_dot0 = qd_dot0.copy() if init.q_dot == "desired" else np.zeros(n)
    else:
        q_dot0 = vec("q_dot", init.q_dot, np.zeros(n))
    return q0, q_dot0, vec("I", init.I, np.zeros(n))
