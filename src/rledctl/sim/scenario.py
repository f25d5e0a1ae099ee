"""Scenario YAML → the objects of one closed-loop run, with one-line errors.

A scenario names the robot, the actuator file, how the plant differs from the nominal
model, the desired trajectory, the initial state, the controller and its gains, the
timing and the measurement model::

    name: two_link_paper
    robot: two_link                      # zoo/bundled name, URDF, xacro or MJCF path, or
                                         # {source: ..., actuated_joints: [...], locked: [...],
                                         #  xacro_args: {name: value}, package_paths: [dir],
                                         #  balance_inertia: false}
    actuators: two_link_actuators.yaml   # relative to this file
    plant:
      inertia_scale: 1.0                 # on every body (or one per body)
      payload: {mass: 0.5, frame: tool, offset: [0, 0, 0], radius: 0.05}
      electrical: {L_scale: 1.1, R_scale: 0.85}   # or L: [...], R: [...], Ke: [...]
      friction: {viscous: [0.1, 0.1], coulomb: [0.0, 0.0]}   # absent: the URDF's <dynamics>
                                         # damping / friction; {from_urdf: false}: none
    trajectory: {type: sinusoid, offset: [0, 0], amplitude: [0.5, 0.5], frequency: [0.2, 0.3]}
    initial: {q_offset: [0.05, -0.05]}   # q(0) = q_d(0) + offset; or q:, q_dot:, I:
    controller:
      name: hybrid                       # hybrid | hybrid_fixed | su1995 | computed_torque
      gains: {kappa: 8, gamma_sq: 30, Gamma: 15, sigma: 0.2, ...}
    simulation: {Ts: 1.0e-5, duration: 20, substeps: null, log_every: 100}
    measurement: {encoder_counts: 65536, current_noise_std: 0.0, seed: 0}

Every key is checked (unknown keys are errors; the schema is :mod:`rledctl.sim.scenario_spec`);
a bad value raises one :class:`~rledctl.errors.ConfigError` line naming the file and the key.
:meth:`Scenario.build` turns the sections into objects with
:mod:`rledctl.sim.scenario_build`. :func:`scenario_for` writes a scenario for any arm.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rledctl import yamlio
from rledctl.cache import LRUCache, code_digest, memo_table
from rledctl.errors import ConfigError, RledError
from rledctl.interrupt import phase
from rledctl.model.actuators import load_actuators
from rledctl.model.friction import JointFriction
from rledctl.model.robot import RobotModel
from rledctl.model.sources import is_file_source, urdf_path
from rledctl.model.trajectory import trajectory_from_config
from rledctl.model.trajectory_base import check_within_limits
from rledctl.sim.loop import LoopSettings, Measurement
from rledctl.sim.plant import RLEDPlant
from rledctl.sim.scenario_build import (
    cached_regressor,
    check_payload_frames,
    initial_plant_state,
    law_friction,
    load_scenario_robot,
    plant_deviations,
    resolve_gains,
    robot_file_options,
    source_stamps,
    true_actuators,
)
from rledctl.sim.scenario_spec import (
    RobotSpec,
    ScenarioSpec,
    validate_spec,
)
from rledctl.sim.system import Setup

__all__ = [
    "Scenario",
    "canonical_scenario_path",
    "load_scenario",
    "read_controller_file",
    "read_yaml",
    "scenario_for",
    "named_trajectory",
    "NAMED_TRAJECTORIES",
]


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
        return Scenario(validate_spec(data, self.where()), self.path)

    def without_urdf_friction(self) -> Scenario:
        """A copy whose plant does not take the URDF's ``<dynamics damping friction>``
        (``plant.friction.from_urdf: false``, what ``--no-urdf-friction`` does); a
        ``viscous`` or ``coulomb`` the scenario gives stays."""
        friction = self.spec.plant.friction
        given = friction.model_dump() if friction is not None else {}
        return self.with_updates(plant={"friction": {**given, "from_urdf": False}})

    def file_friction(self) -> JointFriction:
        """The robot file's ``<dynamics damping friction>`` as the scenario's plant takes
        them (zero with ``plant.friction.from_urdf: false``), without building the run:
        what ``uncertainty.friction``'s scales multiply."""
        robot = self.build_robot()
        fr = self.spec.plant.friction
        if fr is not None and not fr.from_urdf:
            return JointFriction.build(robot.n)
        return JointFriction.build(
            robot.n, viscous=robot.joint_damping, coulomb=robot.joint_friction
        )

    def inputs(self) -> dict[str, str]:
        """What a run of this scenario depends on besides its settings: file → content hash.

        The robot's description file (a URDF, MJCF or a xacro file's expansion — a path,
        bundled or zoo name), the actuator file, a ``csv`` trajectory's file, a controller
        plugin file (or the file of a plugin module), and any other string of the scenario
        that names an existing file with a suffix of :data:`_INPUT_SUFFIXES`; plus
        ``"rledctl"`` → its version. A file that is missing is ``"missing"`` (the run itself
        will say so). Meshes are not inputs (dynamics need none). Hashes are cached per
        (path, size, mtime) for the process. (A sweep's resume key:
        :mod:`rledctl.studies.sweep_resume`.)
        """
        from rledctl import __version__

        spec, base = self.spec, self.base_dir
        files: set[Path] = set()
        robot = RobotSpec(source=spec.robot) if isinstance(spec.robot, str) else spec.robot
        source = robot.source
        if is_file_source(source) and not Path(source).is_absolute():
            source = str(base / source)
        try:
            xacro_args, package_paths = robot_file_options(robot, base)
            files.add(urdf_path(source, dict(xacro_args), package_paths))  # a xacro: its expansion
        except RledError:
            files.add(Path(source))
        files.add(base / spec.actuators)
        traj = spec.trajectory
        csv = isinstance(traj, dict) and traj.get("type") == "csv"
        if csv and isinstance(traj.get("path"), str):
            files.add(base / traj["path"])
        plugin = getattr(spec.controller, "plugin", None)
        if isinstance(plugin, str) and plugin:
            if plugin.endswith(".py") or "/" in plugin:
                files.add(base / plugin)
            else:
                origin = _module_file(plugin)
                if origin is not None:
                    files.add(origin)
        for text in _strings(spec.model_dump()):
            if text.endswith(_INPUT_SUFFIXES):
                cand = Path(text) if Path(text).is_absolute() else base / text
                if cand.is_file():
                    files.add(cand)
        out = {"rledctl": __version__}
        for f in sorted({Path(os.path.abspath(f)) for f in files}):
            out[str(f)] = _file_hash(f)
        return out

    def content_key(self) -> str | None:
        """The SHA-256 (hex) of everything a built run of this scenario is made of: its
        resolved spec (every section, as JSON), the directory its relative paths are read
        from, the content of every file it reads (:meth:`inputs`), the names, sizes and
        mtimes of the files beside a robot file (its includes:
        :func:`~rledctl.sim.scenario_build.source_stamps`) and the code that builds and
        analyses it (:func:`rledctl.cache.code_digest`); None for a scenario with a
        controller plugin (its module may import files that are not inputs). Two scenarios of
        one key build Setups that every deterministic analysis treats alike
        (:attr:`rledctl.sim.system.Setup.content_key`)."""
        if self.spec.controller.plugin:
            return None
        spec, base = self.spec, self.base_dir
        robot = RobotSpec(source=spec.robot) if isinstance(spec.robot, str) else spec.robot
        source = robot.source
        if is_file_source(source) and not Path(source).expanduser().is_absolute():
            source = str((base / source).resolve())
        blob = json.dumps(
            {
                "scenario": spec.model_dump(mode="json"),
                "base": str(base.resolve()),
                "inputs": self.inputs(),
                # the files beside a robot file (an MJCF's or a xacro's includes) by stat
                "robot_files": [list(stamp) for stamp in source_stamps(source)],
                "code": code_digest(),
            },
            sort_keys=True,
        )
        return hashlib.sha256(blob.encode()).hexdigest()

    def _gains(self, content, resolve):
        """The controller's gains: ``resolve()`` (:func:`~rledctl.sim.scenario_build.
        resolve_gains`), for ``gains: auto`` stored on disk under :meth:`content_key`
        (:func:`rledctl.cache.analysis`: the design is deterministic in the scenario's content;
        a warm re-run reads it, as JSON, whose floats round-trip exactly)."""
        given = self.spec.controller.gains
        auto = given == "auto" or (isinstance(given, dict) and bool(given.get("auto")))
        if not auto:
            return resolve()
        from rledctl.cache import analysis
        from rledctl.formats import jsonable

        return analysis(content(), "sim.scenario.gains", lambda: jsonable(resolve(), False))

    def build_robot(self) -> RobotModel:
        """The scenario's robot alone (cached per source, joints and locks)."""
        return load_scenario_robot(self.spec.robot, self.base_dir)

    def build(self) -> Setup:
        """Load the robot and actuators, and build plant, trajectory, controller and state."""
        spec, where = self.spec, self.where()
        content = functools.lru_cache(maxsize=1)(self.content_key)  # once, when first asked
        phase("build")  # an observer (tests/test_interrupt.py): a signal during the build
        robot = load_scenario_robot(spec.robot, self.base_dir)
        check_payload_frames(spec, robot, where)
        act_path = (self.base_dir / spec.actuators).resolve()
        nominal_actuators = load_actuators(act_path, robot)
        actuators = true_actuators(nominal_actuators, spec.plant.electrical, where)
        settings = LoopSettings(**spec.simulation.model_dump())
        step = settings.Ts / (settings.substeps or 1)
        deviations = plant_deviations(spec.plant, robot, where, actuators, step)
        plant = RLEDPlant(robot, actuators, deviations)
        try:
            trajectory = trajectory_from_config(spec.trajectory, robot.n, base_dir=self.base_dir)
        except RledError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        check_within_limits(
            trajectory,
            robot.q_lower,
            robot.q_upper,
            settings.duration,
            joint_names=robot.joint_names,
        )
        q0, q_dot0, I0 = initial_plant_state(spec.initial, trajectory, robot.n, where)
        from rledctl.control.registry import build_controller, load_plugin

        if spec.controller.plugin:
            load_plugin(spec.controller.plugin, self.base_dir)

        terms, smoothing, nominal_friction = law_friction(
            spec.controller, robot, spec.uncertainty, where, spec.plant, plant.file_friction()
        )
        regressor = cached_regressor(robot).with_friction(terms, smoothing, nominal_friction)
        try:
            gains = self._gains(
                content,
                lambda: resolve_gains(
                    spec.controller,
                    regressor,
                    robot,
                    actuators,
                    trajectory,
                    settings,
                    spec.uncertainty,
                    plant.file_friction(),
                ),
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
            name=spec.name,
        ).keyed(content)


#: String values of a scenario with these suffixes that name an existing file are inputs.
_INPUT_SUFFIXES = (
    ".urdf",
    ".xacro",
    ".yaml",
    ".yml",
    ".csv",
    ".py",
    ".json",
    ".xml",
    ".srdf",
    ".txt",
)


#: Content hashes of the files scenarios read, by (path, size, mtime).
_HASHES: LRUCache[str] = memo_table("sim.scenario.file_hashes", 4096)


def _file_hash(path: Path) -> str:
    try:
        st = path.stat()
    except OSError:
        return "missing"
    memo = (str(path), st.st_size, st.st_mtime_ns)
    hit = _HASHES.get(memo)
    if hit is None:
        h = hashlib.sha256()
        try:
            with path.open("rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    h.update(block)
        except OSError:
            return "unreadable"
        hit = _HASHES.put(memo, h.hexdigest()[:16])
    return hit


def _module_file(name: str) -> Path | None:
    import importlib.util

    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None
    return Path(spec.origin) if spec is not None and spec.origin else None


def _strings(obj: Any) -> Iterator[str]:
    """Every string of a nested value (numbers skipped without a call each: a point's gains
    hold Π's bounds, hundreds of numbers)."""
    if isinstance(obj, str):
        yield obj
        return
    values = obj.values() if isinstance(obj, dict) else obj
    if isinstance(obj, (dict, list, tuple)):
        for v in values:
            if isinstance(v, str):
                yield v
            elif isinstance(v, (dict, list, tuple)):
                yield from _strings(v)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file (relative paths inside are relative to it)."""
    path = Path(path)
    data = read_yaml(path, "scenario file")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping of sections")
    return Scenario(validate_spec(data, str(path)), path.resolve())


def read_yaml(path: str | Path, what: str = "file") -> Any:
    """A YAML file's content, read by :func:`rledctl.yamlio.read_yaml` (bounded size, no
    alias bombs, duplicate keys refused); ConfigError ``<path>: <what> not found``,
    ``malformed YAML at line N: ...`` and the like (the one reader of scenario, sweep,
    controller and trajectory files)."""
    return yamlio.read_yaml(path, what)


def read_controller_file(path: str | Path) -> dict[str, Any]:
    """A controller file (``--controller FILE``): the mapping ``{name: ..., gains: {...}}``
    with an optional ``plugin: file.py``, which is made absolute relative to the file itself.

    Raises:
        ConfigError: the file is missing, malformed or not such a mapping (one line).
    """
    data = read_yaml(path, "file")
    if not isinstance(data, dict) or "name" not in data:
        raise ConfigError(f"{path}: expected a mapping with 'name' and 'gains'")
    plugin = data.get("plugin")
    if isinstance(plugin, str) and plugin.endswith(".py"):
        data["plugin"] = str((Path(path).parent / plugin).resolve())
    return data


def canonical_scenario_path() -> Path:
    """``configs/two_link_paper.yaml``: the paper's canonical case (``rledctl simulate``)."""
    from rledctl.model.sources import bundled_root

    root = bundled_root()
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
    xacro_args: dict[str, str] | None = None,
    package_paths: list[str] | None = None,
    balance_inertia: bool = False,
) -> Scenario:
    """A scenario for any arm from its robot source and actuator file (``rledctl simulate R A``).

    Defaults: the redesign with ``gains: auto`` (docs/gain_design.md; also for a controller
    of the hybrid family given without gains); a sinusoid of 0.2 rad
    (kept inside the joint limits) about the robot's reference posture at 0.2–0.35 Hz;
    q(0) = q_d(0) + 0.02 rad; Ts = 1e-4 s for 5 s; the name ``<robot>_<controller>``. Each
    section given replaces the default one. ``actuated_joints``, ``locked``,
    ``balance_inertia``, ``xacro_args`` and ``package_paths`` are those of
    :func:`~rledctl.model.robot.load_robot` (relative package paths: to the current directory).
    """
    act_path = Path(actuators).resolve()
    if not act_path.is_file():
        raise ConfigError(f"{actuators}: actuator file not found")
    source = str(robot)
    if is_file_source(source):
        source = str(Path(source).expanduser().resolve())
    robot_spec = RobotSpec(
        source=source,
        actuated_joints=actuated_joints,
        locked=locked,
        balance_inertia=balance_inertia,
        xacro_args=xacro_args,
        package_paths=[str(Path(p).expanduser().resolve()) for p in package_paths or ()] or None,
    )
    rob = load_scenario_robot(robot_spec, Path.cwd())
    if trajectory is None or isinstance(trajectory, str):
        trajectory = named_trajectory(trajectory or "sinusoid", rob)
    controller = {"name": "hybrid", **(controller or {})}
    if "gains" not in controller and controller["name"] in ("hybrid", "hybrid_fixed", "su1995"):
        controller["gains"] = "auto"
    data = {
        "name": name or f"{rob.name}_{controller['name']}",
        "robot": robot_spec.model_dump(exclude_none=True, exclude_defaults=True),
        "actuators": str(act_path),
        "trajectory": trajectory,
        "initial": {"q_offset": 0.02},
        "controller": controller,
        "simulation": {"Ts": 1e-4, "duration": 5.0, "log_every": 10, **(simulation or {})},
    }
    return Scenario(validate_spec(data, "<scenario>"), None)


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
