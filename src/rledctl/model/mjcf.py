"""MJCF (MuJoCo's XML) arms, compiled by MuJoCo itself.

:func:`read_mjcf` compiles an MJCF file with MuJoCo (``mujoco.MjModel.from_xml_path``: its
``<include>``s, ``<default>`` classes, ``childclass``, ``<frame>``s, compiler options
(``angle``, ``autolimits``, ``inertiafromgeom``, ``inertiagrouprange``, ``fusestatic``,
``boundmass`` ...) and the inertias of mesh and primitive geoms all as MuJoCo computes them)
into an :class:`MjcfDescription` — the compiled model, its joints, torque motors, gravity and
home posture — and refuses, one :class:`~rledctl.errors.ModelError` line each, what rledctl
cannot represent. :func:`build_mjcf_model` builds the Pinocchio model joint by joint from
what MuJoCo compiled (``body_pos``/``body_quat``, ``jnt_pos``/``jnt_axis``, ``qpos0``,
``body_mass``/``body_inertia`` in the body's inertial frame ``body_ipos``/``body_iquat``,
``jnt_range``, the actuators' gear and ctrlrange), so M(q) and the RNEA are MuJoCo's to
round-off: Pinocchio's configuration is MuJoCo's ``qpos``. The rigid-body model keeps no
armature, damping or friction: rledctl's rotor inertia lives in the actuator file and
friction in the scenario's plant (``rledctl init`` writes both from the MJCF).

Supported: fixed-base trees of hinge and slide joints (one joint per body); bodies without a
joint are welded to their parent (their inertia joins it). Torque actuators (``<motor>``,
``<general>`` without bias or dynamics) on a joint give the effort limit |gear|·ctrlrange
(and ``forcerange``, joint ``actuatorfrcrange``); keyframe ``home`` the reference posture.
Refused: free and ball joints, several joints in one body, unnamed joints, flexes and
composites, files MuJoCo does not compile (a missing mesh, an unknown class: MuJoCo's message
on one line). Noted as not modelled (one warning): joint stiffness (springs), tendons,
gravcomp, equality constraints other than joint couplings (kept as mimic relations).
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from rledctl.errors import ModelError
from rledctl.formats import one_line
from rledctl.model.urdf import links_moved_by, read_xml_root

__all__ = [
    "MjcfDescription",
    "MjcfJoint",
    "MjcfModel",
    "MjcfMotor",
    "build_mjcf_model",
    "is_mjcf",
    "read_mjcf",
]


def is_mjcf(path: str | Path) -> bool:
    """True when the file's root element is ``<mujoco>`` (False for anything unreadable)."""
    try:
        for _event, element in ET.iterparse(str(path), events=("start",)):
            return element.tag == "mujoco"
    except (ET.ParseError, OSError):
        return False
    return False


@dataclass(frozen=True)
class MjcfJoint:
    """A hinge or slide joint as MuJoCo compiles it (SI units: rad or m).

    Attributes:
        name, type: the joint's name and ``"hinge"`` or ``"slide"``.
        body, parent: the body it moves and that body's parent (``"world"`` at the root).
        range: (lower, upper) [rad or m] when limited, else None.
        ref: the joint value of the model's pose as written [rad or m].
        armature: rotor inertia reflected to the joint [kg·m² or kg].
        damping: viscous friction [N·m·s/rad or N·s/m].
        frictionloss: dry friction [N·m or N].
        stiffness: spring stiffness [N·m/rad or N/m] (not modelled by rledctl).
        force_limit: the joint's ``actuatorfrcrange`` as max |·| [N·m or N], inf if none.
        axis: the unit axis in the body's frame (``jnt_axis``).
        anchor: a hinge's anchor in the body's frame [m] (``jnt_pos``).
        body_id: the body's index in the compiled model.
        qpos_address: the joint's index in MuJoCo's ``qpos``.
    """

    name: str
    type: str
    body: str
    parent: str
    range: tuple[float, float] | None
    ref: float
    armature: float
    damping: float
    frictionloss: float
    stiffness: float
    force_limit: float
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    anchor: tuple[float, float, float] = (0.0, 0.0, 0.0)
    body_id: int = -1
    qpos_address: int = -1


@dataclass(frozen=True)
class MjcfMotor:
    """A torque actuator on one joint: torque = gain · gear · ctrl (clamped by forcerange).

    Attributes:
        name: the actuator's name (or ``actuator#k``).
        joint: the joint it drives.
        kind: ``"torque"`` (no dynamics, a fixed gain, no bias: ``<motor>``, such a
            ``<general>``) or ``"servo"`` (position, velocity, ... : its control is no torque).
        gear: the transmission's first gear component (the reduction).
        gain: the gain of a torque motor (``gainprm[0]``, 1 for ``<motor>``); None for a servo.
        ctrl_limit: max |ctrlrange| when control-limited, else inf.
        force_limit: max |forcerange| when force-limited, else inf (actuator units).
    """

    name: str
    joint: str
    kind: str
    gear: float
    gain: float | None
    ctrl_limit: float
    force_limit: float

    @property
    def torque_limit(self) -> float:
        """The largest joint torque [N·m or N]: |gear| · min(|gain|·ctrl_limit, force_limit)."""
        ctrl = abs(self.gain) * self.ctrl_limit if self.gain is not None else math.inf
        return abs(self.gear) * min(ctrl, self.force_limit)


@dataclass(frozen=True)
class MjcfDescription:
    """What :func:`read_mjcf` found in an MJCF file.

    Attributes:
        path: the file.
        name: ``<mujoco model=...>`` or the file's stem.
        joints: name → :class:`MjcfJoint`, in MuJoCo's order (its ``qpos``, Pinocchio's q).
        motors: joint name → its :class:`MjcfMotor` (the first actuator on the joint).
        gravity: (3,) [m/s²] of ``<option gravity>``.
        home: name → value of keyframe ``home`` [rad or m], or of each joint's ``ref``.
        mimic: joint1 of each ``<equality><joint joint1 joint2 polycoef>`` → (joint2, a, b):
            q1 = a·q2 + b (MuJoCo's polynomial about ``qpos0`` to first order; higher terms
            noted).
        notes: what was read but is not modelled, one line each.
        compiled: MuJoCo's compiled model (``mujoco.MjModel``).
    """

    path: Path
    name: str
    joints: dict[str, MjcfJoint]
    motors: dict[str, MjcfMotor]
    gravity: np.ndarray
    home: dict[str, float]
    mimic: dict[str, tuple[str, float, float]] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    compiled: Any = field(default=None, repr=False, compare=False)

    @property
    def body_names(self) -> list[str]:
        """The compiled model's body names by index (``body#k`` for an unnamed one)."""
        m = self.compiled
        return [m.body(b).name or f"body#{b}" for b in range(m.nbody)]

    @property
    def urdf_joints(self) -> dict[str, dict]:
        """Joints as :func:`~rledctl.model.robot.load_robot` reads a URDF's: name →
        {type (revolute | prismatic), mimic, child, parent}."""
        kind = {"hinge": "revolute", "slide": "prismatic"}
        return {
            j.name: {
                "type": kind[j.type],
                "mimic": None
                if j.name not in self.mimic
                else dict(zip(("joint", "multiplier", "offset"), self.mimic[j.name], strict=True)),
                "inertial": True,
                "child": j.body,
                "parent": j.parent,
            }
            for j in self.joints.values()
        }


@dataclass(frozen=True, eq=False)
class MjcfModel:
    """Pinocchio's model of an MJCF arm (:func:`build_mjcf_model`) and what it was built from.

    Attributes:
        model: the full ``pin.Model`` (every hinge and slide joint).
        description: the :class:`MjcfDescription` it was built from.
        joints: ``description.urdf_joints``.
    """

    model: pin.Model
    description: MjcfDescription
    joints: dict[str, dict]
    violations: tuple = ()  # (the URDF checks' fields: MuJoCo compiled the inertias)
    balanced: tuple = ()
    defects: dict = field(default_factory=dict)

    def moved_links(self, actuated) -> set[str]:
        """The bodies that an ``actuated`` joint moves (its own and every one below it)."""
        return links_moved_by(self.joints, actuated)

    def check_actuable(self, path: Path, joint: str) -> None:
        """ModelError (one line) when ``joint`` moves no mass (nothing to control)."""
        if self.moves_nothing(joint):
            raise ModelError(f"{path}: joint '{joint}' moves no mass: lock it")

    def moves_nothing(self, joint: str) -> bool:
        """True when no body carried by ``joint`` (its own and below) has mass or inertia."""
        model = self.model
        top = model.getJointId(joint)
        below = {top}
        for jid in range(top + 1, model.njoints):
            if model.parents[jid] in below:
                below.add(jid)
        return all(
            model.inertias[k].mass == 0.0 and not np.any(model.inertias[k].inertia) for k in below
        )


def read_mjcf(path: str | Path) -> MjcfDescription:
    """Compile an MJCF arm with MuJoCo and check it (module docstring: what is supported).

    Raises:
        ModelError: one line naming the file and the element (or MuJoCo's message).
    """
    path = Path(path)
    root = read_xml_root(path)
    if root.tag != "mujoco":
        raise ModelError(f"{path}: root element is <{root.tag}>, expected <mujoco>")
    import mujoco

    try:
        m = mujoco.MjModel.from_xml_path(str(path))
    except Exception as exc:
        raise ModelError(f"{path}: MuJoCo cannot compile it: {one_line(str(exc))}") from None
    if m.nflex:
        raise ModelError(f"{path}: {m.nflex} flex(es) or composites: rledctl supports rigid arms")
    hinge, slide = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
    kinds = {hinge: "hinge", slide: "slide", int(mujoco.mjtJoint.mjJNT_BALL): "ball"}
    bodies = [m.body(b).name or f"body#{b}" for b in range(m.nbody)]
    joints: dict[str, MjcfJoint] = {}
    for b in range(1, m.nbody):
        count, first = int(m.body_jntnum[b]), int(m.body_jntadr[b])
        ids = range(first, first + count)
        if any(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE for j in ids):
            raise ModelError(
                f"{path}: body '{bodies[b]}' has a free joint (<freejoint>): rledctl supports "
                "fixed-base arms (remove it to weld the base to the world)"
            )
        if count > 1:
            names = ", ".join(m.joint(j).name or "?" for j in ids)
            raise ModelError(
                f"{path}: body '{bodies[b]}' has {count} joints ({names}): rledctl needs "
                "one joint per body (split it into bodies with one joint each)"
            )
        for j in ids:
            jname = m.joint(j).name
            jtype = int(m.jnt_type[j])
            if jtype not in (hinge, slide):
                raise ModelError(
                    f"{path}: joint '{jname or '?'}' in body '{bodies[b]}' is a "
                    f"{kinds.get(jtype, str(jtype))} joint: rledctl supports hinge and slide joints"
                )
            if not jname:
                raise ModelError(
                    f"{path}: body '{bodies[b]}' has a <joint> without a name (name it: "
                    "rledctl's files refer to joints by name)"
                )
            joints[jname] = _joint(m, j, kinds[jtype], bodies)
    if not joints:
        raise ModelError(f"{path}: no hinge or slide joint in <worldbody>")
    names = list(joints)
    notes: list[str] = []
    springs = [j.name for j in joints.values() if j.stiffness]
    if springs:
        notes.append(
            f"joint stiffness (springs) of {', '.join(springs)} is not modelled by rledctl"
        )
    if m.ntendon:
        notes.append("tendons are not modelled by rledctl")
    compensated = [bodies[b] for b in range(1, m.nbody) if m.body_gravcomp[b]]
    if compensated:
        notes.append(f"gravcomp of {', '.join(compensated[:4])} is not modelled by rledctl")
    mimic: dict[str, tuple[str, float, float]] = {}
    others = 0
    for e in range(m.neq):
        if not m.eq_active0[e]:
            continue
        j1, j2 = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
        if m.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT or j2 < 0:
            others += 1
            continue
        coef = np.asarray(m.eq_data[e, :5], float)
        n1, n2 = m.joint(j1).name, m.joint(j2).name
        if any(coef[2:]):
            notes.append(f"the equality of {n1} and {n2} is kept to first order")
        # MuJoCo: q1 − q1₀ = a0 + a1·(q2 − q2₀), the ₀ at qpos0
        q10, q20 = joints[n1].ref, joints[n2].ref
        mimic[n1] = (n2, float(coef[1]), float(q10 + coef[0] - coef[1] * q20))
    if others:
        notes.append(f"{others} equality constraint(s) other than joint couplings not modelled")
    if notes:
        warnings.warn(f"{path}: {'; '.join(notes)}", UserWarning, stacklevel=3)
    home = {j.name: j.ref for j in joints.values()}
    for k in range(m.nkey):
        if m.key(k).name == "home":
            home = {jn: float(m.key_qpos[k][joints[jn].qpos_address]) for jn in names}
    return MjcfDescription(
        path=path,
        name=m.names[: m.names.index(b"\0")].decode() or path.stem,
        joints=joints,
        motors=_motors(m, joints),
        gravity=np.array(m.opt.gravity, dtype=float),
        home=home,
        mimic=mimic,
        notes=tuple(notes),
        compiled=m,
    )


def build_mjcf_model(desc: MjcfDescription) -> MjcfModel:
    """The Pinocchio model of MuJoCo's compiled model ``desc.compiled``, joint by joint.

    Each hinge (slide) joint is a Pinocchio revolute (prismatic) joint about (along)
    ``jnt_axis``, its frame at the joint's anchor ``jnt_pos`` with the body's orientation,
    turned by −``qpos0`` about the axis so that Pinocchio's q is MuJoCo's ``qpos``; each
    body's inertia (``body_mass``, principal ``body_inertia`` [kg·m²] in the inertial frame
    ``body_ipos``/``body_iquat``) joins the joint that moves the body (bodies without a joint
    join their parent's; those welded to the world, the universe). One BODY frame per
    MuJoCo body. Joint limits ``jnt_range`` (±inf where not limited), effort limits the
    motors' torque limits (and joint ``actuatorfrcrange``; inf without either), gravity
    ``opt.gravity``; armature, damping and friction zero (module docstring); velocity
    limits inf (MJCF has none).
    """
    m = desc.compiled
    model = pin.Model()
    model.name = desc.name
    by_body = {j.body_id: j for j in desc.joints.values()}
    carrier: dict[int, tuple[int, pin.SE3]] = {0: (0, pin.SE3.Identity())}
    frame_of = {0: 0}
    for b in range(1, m.nbody):
        parent = int(m.body_parentid[b])
        pj, X_parent = carrier[parent]
        X = X_parent * _se3(m.body_quat[b], m.body_pos[b])  # the body in pj's frame, at qpos0
        joint = by_body.get(b)
        previous = frame_of[parent]
        if joint is None:
            carrier[b] = (pj, X)
        else:
            axis = np.asarray(joint.axis, float)
            if joint.type == "hinge":
                anchor = np.asarray(joint.anchor, float)
                turn = pin.SE3(pin.AngleAxis(-joint.ref, axis).matrix(), np.zeros(3))
                placement = X * pin.SE3(np.eye(3), anchor) * turn
                jmodel = _revolute(axis)
                offset = pin.SE3(np.eye(3), -anchor)  # the body frame in the joint's frame
            else:
                placement = X * pin.SE3(np.eye(3), -joint.ref * axis)
                jmodel = _prismatic(axis)
                offset = pin.SE3.Identity()
            jid = model.addJoint(pj, jmodel, placement, joint.name)
            previous = model.addJointFrame(jid, previous)
            carrier[b] = (jid, offset)
        jid, X_body = carrier[b]
        if m.body_mass[b] > 0 or np.any(m.body_inertia[b]):
            inertial = X_body * _se3(m.body_iquat[b], m.body_ipos[b])
            Y = pin.Inertia(float(m.body_mass[b]), np.zeros(3), np.diag(m.body_inertia[b]))
            model.appendBodyToJoint(jid, Y, inertial)
        frame_of[b] = model.addBodyFrame(desc.body_names[b], jid, X_body, previous)
    for jid in range(1, model.njoints):
        joint = desc.joints[model.names[jid]]
        iq, iv = model.joints[jid].idx_q, model.joints[jid].idx_v
        lo, hi = joint.range if joint.range is not None else (-np.inf, np.inf)
        model.lowerPositionLimit[iq], model.upperPositionLimit[iq] = lo, hi
        motor = desc.motors.get(joint.name)
        model.effortLimit[iv] = min(joint.force_limit, motor.torque_limit if motor else np.inf)
        model.velocityLimit[iv] = np.inf
    model.armature = np.zeros(model.nv)
    model.damping = np.zeros(model.nv)
    model.friction = np.zeros(model.nv)
    model.gravity = pin.Motion(np.asarray(desc.gravity, float), np.zeros(3))
    return MjcfModel(model, desc, desc.urdf_joints)


# --------------------------------------------------------------------------- reading


def _se3(quat, pos) -> pin.SE3:
    """MuJoCo's (w, x, y, z) quaternion and position → a ``pin.SE3``."""
    w, x, y, z = (float(v) for v in quat)
    return pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), np.asarray(pos, float))


def _revolute(axis: np.ndarray):
    for k, jm in enumerate((pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ)):
        if np.array_equal(axis, np.eye(3)[k]):
            return jm()
    return pin.JointModelRevoluteUnaligned(axis)


def _prismatic(axis: np.ndarray):
    for k, jm in enumerate((pin.JointModelPX, pin.JointModelPY, pin.JointModelPZ)):
        if np.array_equal(axis, np.eye(3)[k]):
            return jm()
    return pin.JointModelPrismaticUnaligned(axis)


def _joint(m, j: int, jtype: str, bodies: list[str]) -> MjcfJoint:
    """Joint ``j`` of the compiled model ``m``."""
    b = int(m.jnt_bodyid[j])
    qadr, vadr = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
    range_ = tuple(float(x) for x in m.jnt_range[j]) if m.jnt_limited[j] else None
    force_limit = (
        float(np.max(np.abs(m.jnt_actfrcrange[j]))) if m.jnt_actfrclimited[j] else math.inf
    )
    return MjcfJoint(
        name=m.joint(j).name,
        type=jtype,
        body=bodies[b],
        parent=bodies[int(m.body_parentid[b])] if m.body_parentid[b] else "world",
        range=range_,
        ref=float(m.qpos0[qadr]),
        armature=float(m.dof_armature[vadr]),
        damping=float(m.dof_damping[vadr]),
        frictionloss=float(m.dof_frictionloss[vadr]),
        stiffness=float(m.jnt_stiffness[j]),
        force_limit=force_limit,
        axis=tuple(float(x) for x in m.jnt_axis[j]),
        anchor=tuple(float(x) for x in m.jnt_pos[j]),
        body_id=b,
        qpos_address=qadr,
    )


def _motors(m, joints: dict[str, MjcfJoint]) -> dict[str, MjcfMotor]:
    """The first actuator on each joint of the compiled model ``m``."""
    import mujoco

    motors: dict[str, MjcfMotor] = {}
    for a in range(m.nu):
        if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
            continue
        joint = m.joint(int(m.actuator_trnid[a, 0])).name
        if joint not in joints or joint in motors:
            continue
        torque = (
            m.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE
            and m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
            and m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
        )
        motors[joint] = MjcfMotor(
            name=m.actuator(a).name or f"actuator#{a}",
            joint=joint,
            kind="torque" if torque else "servo",
            gear=float(m.actuator_gear[a, 0]),
            gain=float(m.actuator_gainprm[a, 0]) if torque else None,
            ctrl_limit=_limit(m.actuator_ctrllimited[a], m.actuator_ctrlrange[a]),
            force_limit=_limit(m.actuator_forcelimited[a], m.actuator_forcerange[a]),
        )
    return motors


def _limit(limited, bounds) -> float:
    return float(np.max(np.abs(bounds))) if limited else math.inf
