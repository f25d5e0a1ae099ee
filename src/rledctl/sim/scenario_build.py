"""A validated scenario's sections → the objects of one run.

The robot (loaded once per source, joints and locks) and its regressor (once per robot),
the gains (as given, or designed for ``gains: auto``), the plant's true actuators and
deviations, and the initial state: what :meth:`~rledctl.sim.scenario.Scenario.build`
wires into a :class:`~rledctl.sim.system.Setup`.
"""

from __future__ import annotations

import hashlib
from dataclasses import replace
from pathlib import Path

import numpy as np

from rledctl.cache import LRUCache, WeakMemo, memo_table, weak_memo_table
from rledctl.errors import ConfigError, RledError
from rledctl.formats import per_joint
from rledctl.model.actuators import ActuatorSet
from rledctl.model.friction import (
    MIN_SMOOTHING,
    JointFriction,
    coulomb_smoothing_for,
    parse_friction_terms,
)
from rledctl.model.robot import RobotModel, load_robot
from rledctl.model.sources import is_file_source
from rledctl.model.trajectory_base import Trajectory
from rledctl.sim.plant import FrictionOrigin, Payload, PlantDeviations
from rledctl.sim.scenario_spec import (
    ControllerSpec,
    ElectricalSpec,
    FrictionSpec,
    InitialSpec,
    LawFrictionSpec,
    PayloadSpec,
    PlantSpec,
    RobotSpec,
)

__all__ = ["check_payload_frames", "robot_file_options", "source_stamps"]


def resolve_gains(
    ctrl: ControllerSpec,
    regressor,
    robot,
    actuators,
    trajectory,
    settings,
    uncertainty=None,
    base_friction=None,
):
    """The gains mapping: as given, or ``design_gains`` for ``auto`` / ``{auto: true, ...}``
    (for the declared ``uncertainty`` if any: :mod:`rledctl.sim.uncertainty`; its friction
    scales multiply ``base_friction``, the plant's)."""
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
    from rledctl.sim.uncertainty import declared_bounds

    overrides = {k: v for k, v in gains.items() if k not in ("auto", "velocity")}
    declared = declared_bounds(
        uncertainty,
        regressor,
        robot,
        actuators,
        trajectory,
        settings.duration,
        base_friction=base_friction,
    )
    design = design_gains(
        regressor,
        robot,
        actuators,
        trajectory,
        settings.Ts,
        duration=settings.duration,
        overrides=overrides,
        declared=declared,
    )
    return {**design.gains, **({"velocity": gains["velocity"]} if "velocity" in gains else {})}


#: Loaded robots, by source, joints, locks and file options, with the stamps of the files
#: they were read from (:func:`source_stamps`): an edited file is loaded again.
_ROBOTS: LRUCache[tuple[tuple, RobotModel]] = memo_table("sim.scenario_build.robots", 16)


def source_stamps(source: str) -> tuple:
    """What a robot file source's in-process cache entry is valid for: the SHA-256 of the
    file's bytes (a same-size edit within the file system's timestamp granularity counts),
    and (name, mtime_ns, size) of every file beside it (a xacro's or an MJCF's includes
    usually are; stat calls only); ``()`` for a bundled or zoo name (installed files)."""
    if not is_file_source(source):
        return ()
    path = Path(source).expanduser()
    stamps = []
    try:
        files = sorted(p for p in path.parent.iterdir() if p.is_file())
    except OSError:
        files = [path]
    for f in files:
        try:
            st = f.stat()
        except OSError:
            continue
        stamps.append((f.name, st.st_mtime_ns, st.st_size))
    try:
        stamps.append(("sha256", hashlib.sha256(path.read_bytes()).hexdigest()))
    except OSError:
        pass
    return tuple(stamps)


def _robot_cached(
    source: str,
    actuated: tuple | None,
    locked: tuple | None,
    xacro_args: tuple = (),
    package_paths: tuple = (),
    balance_inertia: bool = False,
) -> RobotModel:
    key = (source, actuated, locked, xacro_args, package_paths, balance_inertia)
    stamps = source_stamps(source)
    hit = _ROBOTS.get(key)
    if hit is not None and hit[0] == stamps:
        return hit[1]
    locked_arg = dict(locked) if locked and isinstance(locked[0], tuple) else locked
    robot = load_robot(
        source,
        actuated_joints=actuated,
        locked=locked_arg,
        xacro_args=dict(xacro_args),
        package_paths=package_paths,
        balance_inertia=balance_inertia,
    )
    _ROBOTS.put(key, (stamps, robot))
    return robot


def load_scenario_robot(spec: str | RobotSpec, base: Path) -> RobotModel:
    """The scenario's robot (a source string or its ``robot:`` section, paths relative to
    ``base``), loaded once per source, joints, locks and file options while its files are
    unchanged (cached: :func:`source_stamps`)."""
    if isinstance(spec, str):
        spec = RobotSpec(source=spec)
    src = spec.source
    if is_file_source(src) and not Path(src).expanduser().is_absolute():
        src = str((base / src).resolve())
    locked = spec.locked
    locked_key = (
        tuple(sorted(locked.items()))
        if isinstance(locked, dict)
        else (tuple(locked) if locked else None)
    )
    actuated = tuple(spec.actuated_joints) if spec.actuated_joints else None
    return _robot_cached(
        src, actuated, locked_key, *robot_file_options(spec, base), spec.balance_inertia
    )


def robot_file_options(spec: RobotSpec, base: Path) -> tuple[tuple, tuple]:
    """A robot section's ``xacro_args`` as sorted (name, text) pairs (booleans as xacro
    writes them, ``true``/``false``) and its ``package_paths`` made absolute against
    ``base`` (the scenario's directory)."""
    args = tuple(
        sorted(
            (k, ("true" if v else "false") if isinstance(v, bool) else str(v))
            for k, v in (spec.xacro_args or {}).items()
        )
    )
    paths = tuple(str((base / Path(p).expanduser()).resolve()) for p in spec.package_paths or ())
    return args, paths


#: The derived regressor of each robot alive (weak: it goes with its robot; the robots are
#: held by ``_ROBOTS``' 16 entries and by their users): a reloaded robot derives its own.
_REGRESSORS: WeakMemo = weak_memo_table("sim.scenario_build.regressors")


def cached_regressor(robot: RobotModel):
    """The derived :class:`~rledctl.symbolic.regressor.AugmentedRegressor` of ``robot``, once
    per robot alive (the Caches of docs/architecture.md)."""
    from rledctl.symbolic.regressor import derive_regressor

    reg = _REGRESSORS.get(robot)
    if reg is None:
        reg = _REGRESSORS.put(robot, derive_regressor(robot))
    return reg


def check_payload_frames(spec, robot: RobotModel, where: str) -> None:
    """Refuse a payload frame the robot does not have or that is on its fixed base, in the
    scenario ``spec``'s ``plant.payload`` and ``uncertainty.payload`` (one line naming the
    scenario file ``where``, the key and the robot's frames), at build — before a study
    that samples the declared payload would.

    Raises:
        ConfigError: ``<file>: uncertainty.payload.frame: 'x' is not a frame of the robot
            (frames: ...)`` or ``...: is on the fixed base``.
    """
    keys: list[tuple[str, str]] = []
    payloads = spec.plant.payload
    if isinstance(payloads, PayloadSpec):
        keys.append(("plant.payload.frame", payloads.frame))
    elif payloads:
        keys += [(f"plant.payload[{i}].frame", p.frame) for i, p in enumerate(payloads)]
    if spec.uncertainty is not None and spec.uncertainty.payload is not None:
        keys.append(("uncertainty.payload.frame", spec.uncertainty.payload.frame))
    model = robot.model
    for key, frame in keys:
        if not model.existFrame(frame):
            frames = ", ".join(f.name for f in model.frames if f.name != "universe")
            raise ConfigError(
                f"{where}: {key}: '{frame}' is not a frame of the robot (frames: {frames})"
            )
        if model.frames[model.getFrameId(frame)].parentJoint == 0:
            raise ConfigError(f"{where}: {key}: '{frame}' is on the fixed base (nothing moves it)")


def true_actuators(act: ActuatorSet, el: ElectricalSpec | None, where: str) -> ActuatorSet:
    """The plant's actuators: the file's true values, or those of the scenario's
    ``plant.electrical`` section (scales, values, limits) when given."""
    if el is None:
        return act
    values = {k: v for k, v in el.model_dump().items() if v is not None}
    limits = {k: values.pop(k) for k in ("voltage_limit", "current_limit") if k in values}
    try:
        act = act.with_true(**values) if values else act
        for k, v in limits.items():
            act = replace(act, **{k: per_joint(v, act.n, k, finite=False)})
        return act
    except (RledError, ValueError) as exc:
        raise ConfigError(f"{where}: plant.electrical: {exc}") from None


def plant_deviations(
    plant: PlantSpec, robot: RobotModel, where: str, actuators=None, step: float | None = None
) -> PlantDeviations:
    """The plant's deviations from ``plant``: inertia scale, payloads and the friction
    (:func:`_friction`: the URDF's by default). ``smoothing: auto`` chooses ε_f for the plant
    step ``step`` [s] (Ts / substeps) and the rotor inertias of ``actuators``
    (:func:`plant_smoothing`); without them it is ``MIN_SMOOTHING``."""
    n = robot.n
    payloads = plant.payload or []
    if isinstance(payloads, PayloadSpec):
        payloads = [payloads]
    fr = plant.friction or FrictionSpec()
    for key, value in (
        ("inertia_scale", plant.inertia_scale),
        ("friction.viscous", fr.viscous),
        ("friction.coulomb", fr.coulomb),
        ("friction.coulomb_negative", fr.coulomb_negative),
        ("friction.stribeck", fr.stribeck),
        ("friction.stribeck_velocity", fr.stribeck_velocity),
        ("friction.offset", fr.offset),
    ):
        if isinstance(value, list) and len(value) != n:
            raise ConfigError(f"{where}: plant.{key}: expected {n} values, got {len(value)}")
    for p in payloads:
        if len(p.offset) != 3:
            raise ConfigError(f"{where}: plant.payload.offset: expected 3 values")
    viscous, coulomb, origin = _friction(fr, robot)
    deviations = PlantDeviations(
        inertia_scale=plant.inertia_scale,
        payloads=tuple(Payload(p.mass, p.frame, tuple(p.offset), p.radius) for p in payloads),
        viscous_friction=viscous,
        coulomb_friction=coulomb,
        friction_origin=origin,
        coulomb_negative=fr.coulomb_negative,
        stribeck=fr.stribeck,
        stribeck_velocity=fr.stribeck_velocity,
        friction_offset=fr.offset,
    )
    try:
        friction = deviations.joint_friction(n, where="plant.friction")
    except RledError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    smoothing = fr.smoothing
    if smoothing == "auto":
        smoothing = (
            MIN_SMOOTHING
            if actuators is None or step is None
            else plant_smoothing(robot, actuators.J, friction, step)
        )
    return replace(deviations, coulomb_smoothing=smoothing)


def plant_smoothing(robot: RobotModel, J, friction: JointFriction, step: float):
    """ε_f (n,) [rad/s] of ``smoothing: auto``: :func:`~rledctl.model.friction.
    coulomb_smoothing_for` with 1.2 × the largest (D(q) + J)⁻¹_ii over 128 postures within
    the joint limits (seeded; the factor for the postures between them; the nominal links,
    so a payload only makes the choice safer) and the largest rest slope c⁺, c⁻ + Δ;
    ``MIN_SMOOTHING`` (scalar) without Coulomb friction."""
    peak = np.maximum(friction.coulomb, friction.coulomb_negative) + friction.stribeck
    if not np.any(peak):
        return MIN_SMOOTHING
    qs = robot.random_configuration(np.random.default_rng(0), 128)
    M = robot.inertia(qs, J)
    m_inv = np.max(np.diagonal(np.linalg.inv(M), axis1=-2, axis2=-1), axis=0)
    return coulomb_smoothing_for(peak, 1.2 * m_inv, step)


def law_friction(
    ctrl: ControllerSpec,
    robot: RobotModel,
    uncertainty=None,
    where="scenario",
    plant: PlantSpec | None = None,
    plant_friction: JointFriction | None = None,
):
    """The law's friction columns from ``controller.friction``: (terms, ε_d [rad/s], nominal
    :class:`~rledctl.model.friction.JointFriction` or None for the robot file's).

    ``auto`` (the default): a viscous column when the robot file's ``<dynamics damping>``,
    ``controller.friction.viscous`` or ``uncertainty.friction`` gives viscous friction, a
    Coulomb column likewise (``friction``, ``coulomb``), an asymmetry and an offset column
    when the nominal values have them; none otherwise — so an arm without friction (the
    paper's) keeps the rigid-body regressor of eq. (4). The robot file's values count only
    while the plant takes them (``plant.friction.from_urdf``, ``--no-urdf-friction``).

    The nominal friction (α̂(0)'s friction entries) is ``controller.friction``'s values when
    given, else the middle of ``uncertainty.friction``'s ranges when declared (its scales
    multiply ``plant_friction``, the robot file's as the plant takes it), else the
    robot file's.
    """
    spec = ctrl.friction
    n = robot.n
    if isinstance(spec, str) or isinstance(spec, list):
        spec = LawFrictionSpec(terms=None if spec == "auto" else ([] if spec == "none" else spec))
    nominal = None
    values = {k: getattr(spec, k) for k in ("viscous", "coulomb", "coulomb_negative", "offset")}
    try:
        if any(v is not None for v in values.values()):
            nominal = JointFriction.build(
                n,
                viscous=robot.joint_damping if values["viscous"] is None else values["viscous"],
                coulomb=robot.joint_friction if values["coulomb"] is None else values["coulomb"],
                coulomb_negative=values["coulomb_negative"],
                offset=values["offset"],
                where="controller.friction",
            )
        if spec.terms is not None:
            terms = parse_friction_terms(spec.terms, "controller.friction.terms")
        else:
            declared = None if uncertainty is None else uncertainty.friction
            from_file = plant is None or plant.friction is None or plant.friction.from_urdf
            b = robot.joint_damping if from_file else np.zeros(n)
            c = robot.joint_friction if from_file else np.zeros(n)
            if nominal is not None:
                b, c = nominal.viscous, nominal.coulomb
            if nominal is None and declared is not None:
                from rledctl.sim.uncertainty import DeclaredUncertainty

                ranges = DeclaredUncertainty(uncertainty, n, plant_friction).friction_intervals()
                middle = {k: 0.5 * (lo + hi) for k, (lo, hi) in ranges.items()}
                nominal = JointFriction.build(
                    n, viscous=middle.get("viscous", b), coulomb=middle.get("coulomb", c)
                )
                b, c = nominal.viscous, nominal.coulomb
            terms = ()
            if np.any(b) or (declared and (declared.viscous or declared.viscous_scale)):
                terms = ("viscous",)
            if np.any(c) or (declared and (declared.coulomb or declared.coulomb_scale)):
                terms = (*terms, "coulomb")
            if nominal is not None:
                if np.any(nominal.coulomb != nominal.coulomb_negative):
                    terms = (*terms, "coulomb_asymmetry")
                if np.any(nominal.offset):
                    terms = (*terms, "offset")
                terms = parse_friction_terms(terms)
    except RledError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    return terms, float(spec.smoothing), nominal


def _friction(fr: FrictionSpec, robot: RobotModel):
    """(b, c, origin): each part as ``plant.friction`` gives it, else the URDF's
    ``<dynamics damping>`` [N·m·s/rad] / ``<dynamics friction>`` [N·m] (``robot.joint_damping``,
    ``robot.joint_friction``) unless ``from_urdf`` is false, else None (zero)."""

    def part(given, urdf: np.ndarray):
        if given is not None:
            return given, "scenario"
        if fr.from_urdf and np.any(urdf):
            return urdf.copy(), "urdf"
        return None, "none"

    viscous, viscous_origin = part(fr.viscous, robot.joint_damping)
    coulomb, coulomb_origin = part(fr.coulomb, robot.joint_friction)
    origin = FrictionOrigin(
        viscous_origin,
        coulomb_origin,
        tuple(float(x) for x in robot.joint_damping),
        tuple(float(x) for x in robot.joint_friction),
        from_urdf=fr.from_urdf,
    )
    return viscous, coulomb, origin


def initial_plant_state(init: InitialSpec, traj: Trajectory, n: int, where: str):
    """The plant's (q0 [rad], q̇0 [rad/s] or None, I0 [A] or None) from the scenario's
    ``initial`` section: q_d(0) plus the given offset by default, or the values given."""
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
