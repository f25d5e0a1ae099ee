"""Robot loading: a source → a :class:`RobotModel` reduced to its actuated joints.

The source is resolved by :mod:`rledctl.model.sources` (a xacro file is expanded to a URDF
there); a URDF is checked (:mod:`rledctl.model.urdf`) before Pinocchio sees it, an MJCF is
read and checked by :mod:`rledctl.model.mjcf`, so a bad file gets one line naming the file
and the element. Joints that are not actuated are locked at a reference
configuration with ``pin.buildReducedModel``. Outside this module every joint is one
coordinate: a continuous joint is an angle θ here and (cos θ, sin θ) in Pinocchio's
configuration; :meth:`RobotModel.to_pin_q` converts.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
import warnings
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from rledctl.errors import ModelError, Notice
from rledctl.formats import one_line
from rledctl.interrupt import phase
from rledctl.model.grippers import gripper_joints, mimic_chains
from rledctl.model.inertia import InertiaBalance, TriangleViolation
from rledctl.model.mjcf import build_mjcf_model, read_mjcf
from rledctl.model.sources import (
    resolve_source,
)
from rledctl.model.urdf import (
    URDF_UNSUPPORTED,
    check_urdf,
)

__all__ = ["JOINT_UNITS", "RobotModel", "joint_unit", "load_robot"]

#: The unit of a per-joint quantity by joint kind (a prismatic joint's are linear).
JOINT_UNITS: dict[str, dict[str, str]] = {
    "angular": {
        "q": "rad",
        "q_dot": "rad/s",
        "q_ddot": "rad/s²",
        "effort": "N·m",
        "inertia": "kg·m²",
        "K_N": "N·m/A",
        "Ke": "V·s/rad",
        "damping": "N·m·s/rad",
    },
    "linear": {
        "q": "m",
        "q_dot": "m/s",
        "q_ddot": "m/s²",
        "effort": "N",
        "inertia": "kg",
        "K_N": "N/A",
        "Ke": "V·s/m",
        "damping": "N·s/m",
    },
}


def joint_unit(joint_type: str, quantity: str) -> str:
    """The unit of ``quantity`` (a key of :data:`JOINT_UNITS`: q, q_dot, q_ddot, effort,
    inertia, K_N, Ke, damping) for a joint of ``joint_type`` (revolute, continuous: angular;
    prismatic: linear)."""
    return JOINT_UNITS["linear" if joint_type == "prismatic" else "angular"][quantity]


_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_CONTINUOUS = {
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A fixed-base arm reduced to its actuated joints.

    Attributes:
        name: robot name (zoo name, bundled name or the file's stem).
        urdf_path: the description file the model was built from: a URDF (for a xacro
            source, its expansion in the cache) or, when ``file_format`` is ``"mjcf"``, the
            MJCF file.
        model: the reduced ``pin.Model`` (actuated joints only, others locked).
        joint_names: actuated joint names, in Pinocchio's order (length n).
        joint_types: ``"revolute"``, ``"continuous"`` or ``"prismatic"`` per joint.
        locked_joints: names of the joints locked, with their values in ``locked_values``.
        q_lower, q_upper: (n,) position limits [rad or m]; ±inf for continuous joints and
            where the URDF gives none (lower = upper, as some exporters write).
        velocity_limit, effort_limit: (n,) URDF limits [rad/s or m/s], [N·m or N].
        q_reference: (n,) a reference configuration inside the limits (SRDF posture
            for zoo robots, keyframe ``home`` or the joints' ``ref`` for MJCF, else zero;
            moved to the middle of the limits where outside them).
        file_format: ``"urdf"`` or ``"mjcf"``: what ``urdf_path`` holds.
        joint_damping: (n,) the URDF's ``<dynamics damping>`` [N·m·s/rad or N·s/m], 0 where
            absent: the plant's viscous friction b unless a scenario says otherwise
            (``plant.friction``; the controller does not know it).
        joint_friction: (n,) the URDF's ``<dynamics friction>`` [N·m or N], 0 where absent:
            the plant's Coulomb friction c, likewise.
        gripper_joints: the joints the gripper rule finds (locked by default;
            :func:`~rledctl.model.grippers.gripper_joints`).
        mimic_relations: mimic joint → (root leader, a, b), q = a·q_root + b.
        inertia_violations: links loaded with an inertia that breaks the triangle
            inequality (as the file gives it).
        inertia_balance: what ``balance_inertia`` changed, per link.
    """

    name: str
    urdf_path: Path
    model: pin.Model
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    locked_joints: tuple[str, ...]
    locked_values: tuple[float, ...]
    q_lower: np.ndarray
    q_upper: np.ndarray
    velocity_limit: np.ndarray
    effort_limit: np.ndarray
    q_reference: np.ndarray
    joint_damping: np.ndarray
    joint_friction: np.ndarray
    _continuous: np.ndarray = field(repr=False)
    file_format: str = "urdf"
    gripper_joints: tuple[str, ...] = ()
    mimic_relations: dict[str, tuple[str, float, float]] = field(default_factory=dict)
    inertia_violations: tuple[TriangleViolation, ...] = ()
    inertia_balance: tuple[InertiaBalance, ...] = ()

    @property
    def n(self) -> int:
        """Number of actuated joints (the paper's n)."""
        return len(self.joint_names)

    def to_pin_q(self, theta: np.ndarray) -> np.ndarray:
        """Joint coordinates θ (..., n) [rad, m] → Pinocchio configuration (..., nq)."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape[-1] != self.n:
            raise ModelError(f"{self.name}: expected {self.n} joint coordinates, got {theta.shape}")
        if not self._continuous.any():
            return theta.copy()
        parts = []
        for i in range(self.n):
            if self._continuous[i]:
                parts += [np.cos(theta[..., i]), np.sin(theta[..., i])]
            else:
                parts.append(theta[..., i])
        return np.stack(parts, axis=-1)

    def from_pin_q(self, q_pin: np.ndarray) -> np.ndarray:
        """Pinocchio configuration (..., nq) → joint coordinates θ (..., n) [rad, m]."""
        q_pin = np.asarray(q_pin, dtype=float)
        out, k = [], 0
        for i in range(self.n):
            if self._continuous[i]:
                out.append(np.arctan2(q_pin[..., k + 1], q_pin[..., k]))
                k += 2
            else:
                out.append(q_pin[..., k])
                k += 1
        return np.stack(out, axis=-1)

    def random_configuration(self, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
        """Uniform joint coordinates inside the limits (continuous joints in [-π, π])."""
        lo = np.where(np.isfinite(self.q_lower), self.q_lower, -np.pi)
        hi = np.where(np.isfinite(self.q_upper), self.q_upper, np.pi)
        shape = (self.n,) if size is None else (size, self.n)
        return rng.uniform(lo, hi, size=shape)

    def inertia(self, q: np.ndarray, armature) -> np.ndarray:
        """The joint-space inertia D(q) + J of eq. (1) [kg·m², kg], symmetric: (n, n) for one
        q (n,) [rad, m], (N, n, n) for a batch (N, n); ``armature`` J (n,) the rotor inertias
        (CRBA with J as Pinocchio's armature)."""
        model = self.model.copy()
        model.armature = np.broadcast_to(np.asarray(armature, float), (model.nv,)).copy()
        data = model.createData()
        q_pin = np.atleast_2d(self.to_pin_q(np.asarray(q, float)))
        out = []
        for qp in q_pin:
            M = np.array(pin.crba(model, data, qp))
            out.append(np.triu(M) + np.triu(M, 1).T)  # crba fills the upper triangle
        return out[0] if np.ndim(q) == 1 else np.array(out)

    def axis_types(self) -> tuple[str, ...]:
        """Pinocchio joint model short names, e.g. ``JointModelRZ``, per actuated joint."""
        return tuple(self.model.joints[i].shortname() for i in range(1, self.model.njoints))


def load_robot(
    source: str | Path,
    actuated_joints: Iterable[str] | None = None,
    locked: Iterable[str] | Mapping[str, float] | None = None,
    *,
    xacro_args: Mapping[str, str] | None = None,
    package_paths: Iterable[str | Path] | None = None,
    balance_inertia: bool = False,
) -> RobotModel:
    """Load a fixed-base arm and reduce it to its actuated joints.

    Args:
        source: a URDF, xacro (``*.xacro``) or MJCF file (root ``<mujoco>``), a bundled
            robot name (``"two_link"``) or an example-robot-data name (``"ur5"``, ...).
        actuated_joints: names of the joints to actuate; every other movable joint is
            locked. Default: every movable joint except ``locked`` and the gripper joints
            (:func:`~rledctl.model.grippers.gripper_joints`: fingers, jaws and their mimic
            linkages; one :class:`~rledctl.errors.Notice` line names those locked).
        locked: joint names to lock, or a mapping name → locked value [rad or m];
            unlisted locked joints take the reference posture (SRDF) or zero (the middle of
            the limits when zero is outside them). A locked joint in a mimic relation is
            locked where the relation puts it: q_F = multiplier·q_L + offset, from its
            leader's value (a value given for a follower alone sets its leader's).
        xacro_args: values of a xacro file's arguments (``xacro:arg``), name → value.
        package_paths: directories searched first for ``$(find PKG)`` and ``package://``
            (:mod:`rledctl.model.packages`).
        balance_inertia: replace each link inertia that breaks the triangle inequality by
            its nearest consistent one (:func:`~rledctl.model.inertia.nearest_consistent_inertia`)
            and say so in one Notice line; without it such a link loads as given, with
            one warning line naming it and by how much.

    Returns:
        The :class:`RobotModel`.

    Raises:
        ModelError: unknown source, unusable URDF or MJCF, failed xacro expansion (one line
            naming the file and the element), unsupported joint type, unknown joint name,
            locked values that contradict a mimic relation.
    """
    phase("robot")  # an observer (tests/test_interrupt.py): a signal while a robot loads
    src = resolve_source(source, xacro_args, package_paths)
    try:
        return _load_resolved(src, actuated_joints, locked, balance_inertia)
    except ModelError as exc:
        if src.origin is None or src.origin == src.path:
            raise
        # an expansion's errors name the xacro file the user gave, and where it expanded to
        text = str(exc).replace(str(src.path), f"{src.origin} (expanded to {src.path})", 1)
        raise ModelError(text) from None


def _load_resolved(src, actuated_joints, locked, balance_inertia: bool = False) -> RobotModel:
    """:func:`load_robot` of a resolved :class:`~rledctl.model.sources.RobotSource`."""
    path, name, srdf, posture = src.path, src.name, src.srdf, src.posture
    q_start = None
    if src.free_flyer:
        warnings.warn(
            f"robot '{name}': example-robot-data's loader adds a free flyer to {path.name}; "
            "rledctl loads that URDF with its base fixed to the world (fixed-base arms only)",
            Notice,
            stacklevel=3,
        )
    if src.format == "mjcf":
        description = read_mjcf(path)  # (its warnings reach the terminal)
        with _captured_stderr():  # Pinocchio's MJCF parser may print; its error is the line
            info = build_mjcf_model(description)
        full, q_start = info.model, description.home
    else:
        info = check_urdf(path, balance_inertia=balance_inertia)
        with _captured_stderr() as parser_output:  # urdfdom prints its errors on fd 2
            try:
                full = (
                    pin.buildModelFromXML(info.xml)
                    if info.xml
                    else pin.buildModelFromUrdf(str(path))
                )
            except Exception as exc:
                failure = exc
            else:
                failure = None
        if failure is not None:  # our checks should have caught it: say what the parser said
            said = _parser_message(parser_output.text) or one_line(str(failure))
            raise ModelError(f"{path}: Pinocchio could not build the model: {said}") from None
    joints = info.joints

    movable = [full.names[i] for i in range(1, full.njoints)]
    locked_values: dict[str, float] = {}
    if isinstance(locked, Mapping):
        locked_values = {k: float(v) for k, v in locked.items()}
        locked_names = list(locked)
    else:
        locked_names = list(locked) if locked is not None else []
    for j in locked_names:
        if j not in movable:
            raise ModelError(f"{path}: cannot lock joint '{j}': no movable joint of that name")
    grippers = gripper_joints(joints)
    by_rule: list[str] = []
    if actuated_joints is not None:
        actuated = list(actuated_joints)
        for j in actuated:
            if j not in movable:
                raise ModelError(
                    f"{path}: cannot actuate joint '{j}': movable joints are {', '.join(movable)}"
                )
        overlap = set(actuated) & set(locked_names)
        if overlap:
            raise ModelError(
                f"{path}: joint(s) {', '.join(sorted(overlap))} both actuated and locked"
            )
        locked_names = [j for j in movable if j not in actuated]
    else:
        by_rule = [j for j in grippers if j not in locked_names]
        locked_names = [j for j in movable if j in set(locked_names) | set(grippers)]
    actuated = [j for j in movable if j not in locked_names]
    if not actuated:
        raise ModelError(f"{path}: no actuated joint left after locking {', '.join(locked_names)}")
    chains = mimic_chains(joints)
    _warn_broken_mimics(path, chains, actuated, locked_names)
    for j in actuated:
        kind = joints[j]["type"]
        if kind in URDF_UNSUPPORTED:
            raise ModelError(f"{path}: joint '{j}' is {URDF_UNSUPPORTED[kind]}: not supported")
        info.check_actuable(path, j)
    moved = info.moved_links(actuated)
    _report_inertias(path, info, moved)

    q_full = _reference_configuration(full, srdf, posture, q_start)
    for j, val in _mimic_consistent_values(path, full, q_full, chains, locked_values).items():
        _set_joint_value(full, q_full, j, val)
    lock_ids = [full.getJointId(j) for j in locked_names]
    reduced = (
        pin.buildReducedModel(_unambiguous_joint_frames(full, lock_ids), lock_ids, q_full)
        if lock_ids
        else full.copy()
    )
    if by_rule:
        _note_locked_grippers(path, full, q_full, by_rule, chains)

    names, types, cont = [], [], []
    lo, hi, vel, eff, qref, damping, friction = [], [], [], [], [], [], []
    for jid in range(1, reduced.njoints):
        jm = reduced.joints[jid]
        short = jm.shortname()
        jname = reduced.names[jid]
        if short in _REVOLUTE:
            kind = "revolute"
        elif short in _CONTINUOUS:
            kind = "continuous"
        elif short in _PRISMATIC:
            kind = "prismatic"
        else:
            raise ModelError(f"{path}: joint '{jname}' has Pinocchio type {short}: not supported")
        names.append(jname)
        types.append(kind)
        cont.append(kind == "continuous")
        iq, iv = jm.idx_q, jm.idx_v
        if kind == "continuous":
            lo.append(-np.inf)
            hi.append(np.inf)
            fid = full.getJointId(jname)
            fq = full.joints[fid].idx_q
            qref.append(math.atan2(q_full[fq + 1], q_full[fq]))
        else:
            low, up = float(reduced.lowerPositionLimit[iq]), float(reduced.upperPositionLimit[iq])
            if not low < up:  # exporters write lower = upper = 0 for "no limit"
                low, up = -np.inf, np.inf
            lo.append(low)
            hi.append(up)
            qref.append(float(q_full[full.joints[full.getJointId(jname)].idx_q]))
        vel.append(float(reduced.velocityLimit[iv]) or np.inf)  # 0 means "not given"
        eff.append(float(reduced.effortLimit[iv]) or np.inf)
        damping.append(float(reduced.damping[iv]))  # <dynamics damping>, 0 if absent
        friction.append(float(reduced.friction[iv]))  # <dynamics friction>, 0 if absent
    return RobotModel(
        name=name,
        urdf_path=path,
        model=reduced,
        joint_names=tuple(names),
        joint_types=tuple(types),
        locked_joints=tuple(locked_names),
        locked_values=tuple(_joint_value(full, q_full, j) for j in locked_names),
        q_lower=np.array(lo),
        q_upper=np.array(hi),
        velocity_limit=np.array(vel),
        effort_limit=np.array(eff),
        q_reference=np.array(qref),
        joint_damping=np.array(damping),
        joint_friction=np.array(friction),
        _continuous=np.array(cont, dtype=bool),
        file_format=src.format,
        gripper_joints=grippers,
        mimic_relations={f: (r, a, b) for f, (r, a, b) in chains.items()},
        inertia_violations=tuple(v for v in info.violations if v.link in moved),
        inertia_balance=info.balanced,
    )


def _unambiguous_joint_frames(full: pin.Model, lock_ids: list[int]) -> pin.Model:
    """A copy of ``full`` in which each locked joint named like another frame (the SO-100's
    joint and link ``gripper``) is renamed ``<name>#joint``: ``buildReducedModel`` looks the
    joint's frame up by name and refuses an ambiguous one."""
    model = full.copy()
    counts: dict[str, int] = {}
    for frame in model.frames:
        counts[frame.name] = counts.get(frame.name, 0) + 1
    for jid in lock_ids:
        name = model.names[jid]
        if counts.get(name, 0) < 2:
            continue
        model.names[jid] = f"{name}#joint"
        for fid, frame in enumerate(model.frames):
            if frame.name == name and frame.type == pin.FrameType.JOINT:
                model.frames[fid].name = f"{name}#joint"
    return model


def _report_inertias(path: Path, info, moved: set[str]) -> None:
    """What the file's inertias need said, given the links an actuated joint ``moves``:
    a ModelError for an inertia defect (not positive semidefinite, a mass without inertia) on
    a moved link; one Notice for the defects on links welded to the base (their inertia
    ignored: no actuated joint moves them); one warning line for the moved links whose
    inertia breaks the triangle inequality (loaded as given), or one note for those balanced."""
    shown = 4
    refused = [message for link, message in info.defects.items() if link in moved]
    if refused:
        raise ModelError(refused[0])
    if info.defects:
        d = list(info.defects)
        more = f" and {len(d) - shown} more" if len(d) > shown else ""
        warnings.warn(
            f"{path}: ignored the inertia defects of {', '.join(d[:shown])}{more} (e.g. "
            f"{info.defects[d[0]].removeprefix(f'{path}: ')}): no actuated joint moves "
            f"{'it' if len(d) == 1 else 'them'}",
            Notice,
            stacklevel=3,
        )
    v = [x for x in info.violations if x.link in moved]
    if v:
        listed = ", ".join(x.describe() for x in v[:shown])
        more = f" and {len(v) - shown} more" if len(v) > shown else ""
        which = "1 link" if len(v) == 1 else f"{len(v)} links"
        warnings.warn(
            f"{path}: the principal moments of {which} violate the triangle inequality: "
            f"{listed}{more}; loaded as given (as Pinocchio, PyBullet and Gazebo do); "
            "balance_inertia: true (--balance-inertia) projects each to the nearest "
            "consistent inertia",
            UserWarning,
            stacklevel=3,
        )
    if info.balanced:
        b = info.balanced
        listed = ", ".join(x.describe() for x in b[:shown])
        more = f" and {len(b) - shown} more" if len(b) > shown else ""
        warnings.warn(
            f"{path}: balance_inertia: moved the principal moments of {len(b)} link(s) to the "
            f"nearest consistent inertia (axes, mass and centre of mass kept): {listed}{more}",
            Notice,
            stacklevel=3,
        )


def _warn_broken_mimics(path: Path, chains, actuated: list[str], locked: list[str]) -> None:
    """One warning line when the selection breaks a mimic relation while the arm moves:
    a locked mimic joint whose root leader is actuated (locked where the relation puts it at
    the leader's reference value, it does not follow), an actuated one (moves on its own)."""
    act = set(actuated)
    held = [f"{f} (mimics {r})" for f, (r, _, _) in chains.items() if f in locked and r in act]
    free = [f for f in chains if f in act]
    parts = []
    if held:
        parts.append(
            f"{', '.join(held)} locked where the relation puts it at the reference posture, "
            "not following its actuated leader"
        )
    if free:
        parts.append(f"{', '.join(free)} actuated on its own, the relation not enforced")
    if parts:
        warnings.warn(
            f"{path}: mimic joint(s) {'; '.join(parts)} (rledctl does not couple joints: lock "
            "a mimic joint together with its leader to keep the relation exactly)",
            UserWarning,
            stacklevel=3,
        )


def _mimic_consistent_values(
    path: Path, full: pin.Model, q_ref: np.ndarray, chains, given: Mapping[str, float]
) -> dict[str, float]:
    """Joint values to set in the full configuration: the user's, and every mimic joint's
    from its root leader (q_F = a·q_root + b). A root takes its given value, else one
    implied by a given follower value (when a ≠ 0), else its reference value."""
    values = dict(given)
    roots: dict[str, float] = {}
    for follower, (root, a, b) in chains.items():
        if root in given or follower not in given or a == 0:
            continue
        implied = (given[follower] - b) / a
        if root in roots and not math.isclose(roots[root], implied, rel_tol=1e-9, abs_tol=1e-12):
            raise ModelError(
                f"{path}: locked values contradict the mimic relations of joint '{root}' "
                f"({follower} implies {implied:g}, another follower {roots[root]:g}); give "
                f"the value of '{root}' alone"
            )
        roots[root] = implied
    values.update(roots)
    for follower, (root, a, b) in chains.items():
        q_root = values[root] if root in values else _joint_value(full, q_ref, root)
        value = a * q_root + b
        if follower in given and not math.isclose(
            given[follower], value, rel_tol=1e-9, abs_tol=1e-12
        ):
            raise ModelError(
                f"{path}: joint '{follower}' locked at {given[follower]:g}, but it mimics "
                f"'{root}' (q = {a:g}·q_{root} + {b:g} = {value:g}); give one of the two values"
            )
        values[follower] = value
    return values


def _set_joint_value(full: pin.Model, q_full: np.ndarray, jname: str, value: float) -> None:
    jm = full.joints[full.getJointId(jname)]
    if jm.nq == 2:
        q_full[jm.idx_q : jm.idx_q + 2] = (math.cos(value), math.sin(value))
    else:
        q_full[jm.idx_q] = value


def _note_locked_grippers(path: Path, full: pin.Model, q_full: np.ndarray, names, chains) -> None:
    """One note: the gripper joints the default rule locked, where, and how to actuate them."""
    parts = []
    for j in names:
        unit = "m" if full.joints[full.getJointId(j)].shortname() in _PRISMATIC else "rad"
        part = f"{j} = {_joint_value(full, q_full, j):.4g} {unit}"
        if j in chains:
            root, a, b = chains[j]
            part += f" (mimics {root}: {a:g}·q + {b:g})"
        parts.append(part)
    warnings.warn(
        f"{path}: locked the gripper/mimic joints {', '.join(parts)} (not arm joints: "
        "docs/robot_files.md); to actuate them, list them with the arm's in "
        "--actuated-joints (robot: {actuated_joints: [...]})",
        Notice,
        stacklevel=3,
    )


def _reference_configuration(
    full: pin.Model,
    srdf: Path | None,
    posture: str | None,
    start: Mapping[str, float] | None = None,
) -> np.ndarray:
    """The full model's reference configuration: the SRDF posture, else ``start`` (joint name
    → value), else neutral; single-coordinate joints outside their limits moved to the middle."""
    q = pin.neutral(full)
    for jname, value in (start or {}).items():
        if full.existJointName(jname) and full.joints[full.getJointId(jname)].nq == 1:
            q[full.joints[full.getJointId(jname)].idx_q] = value
    if srdf is not None and posture:
        lost, said = None, _Captured()
        try:
            if not srdf.is_file():
                raise FileNotFoundError("file not found")
            with _captured_stderr() as said:
                pin.loadReferenceConfigurations(full, str(srdf), False)
            if posture in full.referenceConfigurations:
                q = np.array(full.referenceConfigurations[posture], dtype=float)
            else:
                known = ", ".join(sorted(full.referenceConfigurations)) or "none"
                lost = f"it has no posture '{posture}' (postures: {known})"
        except Exception as exc:  # a broken SRDF only loses the posture, not the robot
            lost = _parser_message(said.text) or one_line(str(exc)) or type(exc).__name__
        if lost is not None:
            warnings.warn(
                f"{srdf}: the reference posture '{posture}' is not read from this SRDF "
                f"({lost}): the reference configuration is the neutral one (a joint's mid-range "
                "where zero is outside its limits)",
                Notice,
                stacklevel=4,
            )
    for jid in range(1, full.njoints):
        jm = full.joints[jid]
        if jm.nq == 1:
            lo, hi = full.lowerPositionLimit[jm.idx_q], full.upperPositionLimit[jm.idx_q]
            if np.isfinite(lo) and np.isfinite(hi) and not lo <= q[jm.idx_q] <= hi:
                q[jm.idx_q] = 0.5 * (lo + hi)
    return q


class _Captured:
    text = ""


@contextlib.contextmanager
def _captured_stderr() -> Iterator[_Captured]:
    """Redirect file descriptor 2 (where C++ parsers print) into a buffer meanwhile.

    The text is in the yielded object's ``text`` afterwards; the user's terminal sees none
    of it (rledctl's one line says what matters).
    """
    out = _Captured()
    try:
        saved = os.dup(2)
    except OSError:  # no fd 2 (embedded interpreter): nothing to capture
        yield out
        return
    with tempfile.TemporaryFile() as tmp:
        sys.stderr.flush()
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.text = tmp.read(64_000).decode("utf-8", "replace")


def _parser_message(text: str) -> str:
    """urdfdom's "Error: <what>\n at line N in model.cpp" → "<what>" (first error only)."""
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    for line in lines:
        if line.startswith("Error:"):
            return one_line(line.removeprefix("Error:"))
    return one_line(lines[0]) if lines else ""


def _joint_value(full: pin.Model, q_full: np.ndarray, jname: str) -> float:
    jm = full.joints[full.getJointId(jname)]
    if jm.nq == 2:
        return math.atan2(q_full[jm.idx_q + 1], q_full[jm.idx_q])
    return float(q_full[jm.idx_q])
