"""MJCF (MuJoCo's XML) arms: checks, what Pinocchio's parser leaves out, and the motors.

:func:`read_mjcf` reads an MJCF file into an :class:`MjcfDescription` — its joints with the
attributes MuJoCo would give them (element, then its ``class`` or the enclosing bodies'
``childclass``, then the ``main`` default), its torque motors, gravity and home posture —
and refuses, one :class:`~rledctl.errors.ModelError` line each, what rledctl or Pinocchio's
MJCF parser cannot represent faithfully. :func:`build_mjcf_model` builds the Pinocchio model
with ``pin.buildModelFromMJCF`` (kinematics, ``<inertial>`` with ``diaginertia`` or
``fullinertia``, and inertias of primitive geoms) and corrects what that parser gets wrong or
ignores: joint limits (it converts a slide joint's range as if in degrees and shifts every
range by the joint's ``ref``; MuJoCo's ``limited``/``autolimits`` are honoured here), gravity
(``<option gravity>``) and the effort limits (from the motors). The rigid-body model keeps no
armature, damping or friction: rledctl's rotor inertia lives in the actuator file and
friction in the scenario's plant (``rledctl init`` writes both from the MJCF).

Supported: fixed-base trees of hinge and slide joints (one joint per body) in
``<worldbody>``; ``<include>`` (inlined first); ``<default>`` classes; ``pos`` with
``quat``, ``euler``, ``axisangle``, ``xyaxes`` or ``zaxis``; ``compiler angle``; joint
``range``, ``limited``, ``ref``, ``armature``, ``damping``, ``frictionloss``; ``<motor>``
and ``<general>`` actuators without bias on a joint (``gear``, ``ctrlrange``,
``forcerange``) and the torque limit of any actuator's ``forcerange``; keyframe ``home``.
Refused: free and ball joints, several joints in one body, ``<frame>``, ``<replicate>``,
``<attach>``, composites and flexes, unnamed joints, ``inertiafromgeom="true"`` and bodies
whose inertia would come from mesh geoms (Pinocchio's parser gives them 1 kg and a unit
inertia). Joint stiffness (springs) and tendons are not modelled (one warning).
"""

from __future__ import annotations

import math
import os
import tempfile
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from rledctl.errors import ModelError
from rledctl.model.urdf import read_xml_root

__all__ = [
    "MjcfDescription",
    "MjcfJoint",
    "MjcfModel",
    "MjcfMotor",
    "build_mjcf_model",
    "is_mjcf",
    "read_mjcf",
]

#: Elements of <worldbody> Pinocchio's parser does not read → what to do instead.
_REFUSED_ELEMENTS = {
    "frame": "fold the frame's pos and orientation into its bodies",
    "replicate": "write the copies out",
    "attach": "inline the attached model",
    "composite": "rledctl supports rigid arms",
    "flexcomp": "rledctl supports rigid arms",
}
_JOINT_DEFAULTS = {
    "type": "hinge",
    "limited": "auto",
    "armature": "0",
    "damping": "0",
    "frictionloss": "0",
    "stiffness": "0",
    "ref": "0",
    "actuatorfrclimited": "auto",
}
_ACTUATOR_TAGS = (
    "general",
    "motor",
    "position",
    "velocity",
    "intvelocity",
    "damper",
    "cylinder",
    "muscle",
    "adhesion",
)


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


@dataclass(frozen=True)
class MjcfMotor:
    """A torque actuator on one joint: torque = gain · gear · ctrl (clamped by forcerange).

    Attributes:
        name: the actuator's name (or ``<tag>#k``).
        joint: the joint it drives.
        kind: its element (``motor``, ``general``, or a servo's tag).
        gear: the transmission's first gear component (the reduction).
        gain: the gain of a torque motor (``general``'s ``gainprm[0]``, 1 for ``motor``);
            None for a servo (position, velocity, general with bias): its control is no torque.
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
        joints: name → :class:`MjcfJoint`, in document order (Pinocchio's order).
        motors: joint name → its :class:`MjcfMotor` (the first actuator on the joint).
        gravity: (3,) [m/s²] of ``<option gravity>``.
        home: name → value of keyframe ``home`` [rad or m], or of each joint's ``ref``.
        mimic: joint1 of each ``<equality><joint joint1 joint2 polycoef>`` → (joint2, a1, a0):
            q1 = a0 + a1·q2 (MuJoCo's polynomial to first order; higher terms noted).
        notes: what was read but is not modelled, one line each.
        xml: the model as Pinocchio reads it when it differs from the file: ``<include>``s
            inlined, repeated sections merged, geoms prepared (``_geoms_for_pinocchio``).
    """

    path: Path
    name: str
    joints: dict[str, MjcfJoint]
    motors: dict[str, MjcfMotor]
    gravity: np.ndarray
    home: dict[str, float]
    mimic: dict[str, tuple[str, float, float]] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    xml: str | None = field(default=None, repr=False)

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
        model: the full ``pin.Model`` (every hinge and slide joint), corrected.
        description: the :class:`MjcfDescription` it was built from.
        joints: ``description.urdf_joints``.
    """

    model: pin.Model
    description: MjcfDescription
    joints: dict[str, dict]
    violations: tuple = ()  # (the URDF checks' fields: MJCF inertias are checked by read_mjcf)
    balanced: tuple = ()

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
    """Read and check an MJCF arm (module docstring: what is supported and refused).

    Raises:
        ModelError: one line naming the file and the element.
    """
    path = Path(path)
    root = read_xml_root(path)
    if root.tag != "mujoco":
        raise ModelError(f"{path}: root element is <{root.tag}>, expected <mujoco>")
    rewritten = _inline_includes(path, root, path.parent, depth=0)
    rewritten |= _merge_sections(root)  # (before the bodies are read: one <worldbody>)
    compiler = {}
    for el in root.iter("compiler"):
        compiler.update(el.attrib)
    degrees = compiler.get("angle", "degree") == "degree"
    autolimits = compiler.get("autolimits", "true") == "true"
    if compiler.get("inertiafromgeom") == "true":
        raise ModelError(
            f"{path}: <compiler inertiafromgeom='true'>: Pinocchio's MJCF parser does not "
            "compute inertias as MuJoCo does then (remove it and give bodies <inertial>)"
        )
    defaults = _Defaults(root)
    worldbody = root.find("worldbody")
    if worldbody is None:
        raise ModelError(f"{path}: no <worldbody>")
    for tag, fix in _REFUSED_ELEMENTS.items():
        if worldbody.find(f".//{tag}") is not None:
            raise ModelError(
                f"{path}: <{tag}> elements are not supported by Pinocchio's MJCF parser ({fix})"
            )

    groups = _numbers(
        path, "<compiler inertiagrouprange>", compiler.get("inertiagrouprange", "0 5"), 2
    )
    joints: dict[str, MjcfJoint] = {}
    notes: list[str] = []
    changed = [False]
    springs: list[str] = []

    def visit(body: ET.Element, parent: str, childclass: str) -> None:
        bname = body.get("name") or f"body#{len(joints)}"
        childclass = body.get("childclass", childclass)
        if body.find("freejoint") is not None:
            raise ModelError(
                f"{path}: body '{bname}' has a <freejoint>: rledctl supports fixed-base arms "
                "(remove it to weld the base to the world)"
            )
        elements = body.findall("joint")
        if len(elements) > 1:
            names = ", ".join(j.get("name", "?") for j in elements)
            raise ModelError(
                f"{path}: body '{bname}' has {len(elements)} joints ({names}): rledctl needs "
                "one joint per body (split it into bodies with one joint each)"
            )
        for el in elements:
            attr = defaults.resolve("joint", el, childclass)
            jname = el.get("name")
            jtype = attr.get("type", "hinge")
            if jtype in ("free", "ball"):
                raise ModelError(
                    f"{path}: joint '{jname or '?'}' in body '{bname}' is a {jtype} joint: "
                    "rledctl supports hinge and slide joints"
                )
            if jtype not in ("hinge", "slide"):
                raise ModelError(f"{path}: joint '{jname}' has unknown type '{jtype}'")
            if not jname:
                raise ModelError(
                    f"{path}: body '{bname}' has a <joint> without a name (name it: rledctl's "
                    "files refer to joints by name)"
                )
            if jname in joints:
                raise ModelError(f"{path}: two joints are named '{jname}'")
            joints[jname] = _joint(path, jname, jtype, bname, parent, attr, degrees, autolimits)
            if joints[jname].stiffness:
                springs.append(jname)
        changed[0] |= _geoms_for_pinocchio(path, body, bname, childclass, defaults, groups)
        for child in body.findall("body"):
            visit(child, bname, childclass)

    try:
        for body in worldbody.findall("body"):
            visit(body, "world", "main")
        motors = _motors(path, root, defaults, joints, autolimits)
    except _UnknownClass as exc:
        raise ModelError(f"{path}: {exc}") from None
    if not joints:
        raise ModelError(f"{path}: no hinge or slide joint in <worldbody>")
    if springs:
        notes.append(
            f"joint stiffness (springs) of {', '.join(springs)} is not modelled by rledctl"
        )
    if root.find("tendon") is not None:
        notes.append("tendons are not modelled by rledctl")
    compensated = [
        b.get("name", "?") for b in worldbody.iter("body") if _nonzero(b.get("gravcomp"))
    ]
    if compensated:
        notes.append(f"gravcomp of {', '.join(compensated[:4])} is not modelled by rledctl")
    if notes:
        warnings.warn(f"{path}: {'; '.join(notes)}", UserWarning, stacklevel=3)

    mimic: dict[str, tuple[str, float, float]] = {}
    for eq in root.iter("equality"):
        for el in eq.findall("joint"):
            j1, j2 = el.get("joint1"), el.get("joint2")
            if j1 in joints and j2 in joints:
                coef = [float(x) for x in (el.get("polycoef") or "0 1 0 0 0").split()]
                coef += [0.0] * (5 - len(coef))
                if any(coef[2:]):
                    notes.append(f"the equality of {j1} and {j2} is kept to first order")
                mimic[j1] = (j2, coef[1], coef[0])
    option = root.find("option")
    gravity = np.array([0.0, 0.0, -9.81])
    if option is not None and option.get("gravity") is not None:
        gravity = _numbers(path, "<option gravity>", option.get("gravity"), 3)
    home = {j.name: j.ref for j in joints.values()}
    for key in root.iter("key"):
        if key.get("name") == "home" and key.get("qpos"):
            qpos = _numbers(path, "keyframe 'home' qpos", key.get("qpos"), len(joints))
            home = dict(zip(joints, map(float, qpos), strict=True))
    return MjcfDescription(
        path=path,
        name=root.get("model") or path.stem,
        joints=joints,
        motors=motors,
        gravity=gravity,
        home=home,
        mimic=mimic,
        notes=tuple(notes),
        xml=ET.tostring(root, encoding="unicode") if rewritten or changed[0] else None,
    )


def build_mjcf_model(desc: MjcfDescription) -> MjcfModel:
    """The Pinocchio model of ``desc``'s arm (``pin.buildModelFromMJCF``), corrected.

    Joint limits are ``desc``'s (±inf where a joint is not limited), effort limits the
    motors' torque limits (and joint ``actuatorfrcrange``; inf without either), gravity
    ``<option gravity>``; armature, damping and friction are zero (module docstring).
    Velocity limits are inf (MJCF has none).

    Raises:
        ModelError: what Pinocchio's parser refused, on one line.
    """
    if desc.xml is None:
        source, tmp = desc.path, None
    else:  # the prepared model (no asset is read, so it can live anywhere)
        fd, tmp = tempfile.mkstemp(suffix=".xml", prefix="rledctl-mjcf-")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(desc.xml)
        source = Path(tmp)
    try:
        model = pin.buildModelFromMJCF(str(source))
    except Exception as exc:
        said = " ".join(str(exc).split())[:300]
        raise ModelError(f"{desc.path}: Pinocchio could not build the model: {said}") from None
    finally:
        if tmp is not None:
            os.unlink(tmp)
    for jid in range(1, model.njoints):
        jname = model.names[jid]
        if jname not in desc.joints:
            raise ModelError(
                f"{desc.path}: Pinocchio built joint '{jname}' that is not a named hinge or "
                "slide joint of the file"
            )
        joint = desc.joints[jname]
        iq, iv = model.joints[jid].idx_q, model.joints[jid].idx_v
        lo, hi = joint.range if joint.range is not None else (-np.inf, np.inf)
        model.lowerPositionLimit[iq], model.upperPositionLimit[iq] = lo, hi
        motor = desc.motors.get(jname)
        model.effortLimit[iv] = min(joint.force_limit, motor.torque_limit if motor else np.inf)
        model.velocityLimit[iv] = np.inf
    model.armature = np.zeros(model.nv)
    model.damping = np.zeros(model.nv)
    model.friction = np.zeros(model.nv)
    model.gravity = pin.Motion(np.asarray(desc.gravity, float), np.zeros(3))
    return MjcfModel(model, desc, desc.urdf_joints)


# --------------------------------------------------------------------------- reading


class _Defaults:
    """MuJoCo's ``<default>`` classes: class → element kind → attributes (inherited)."""

    def __init__(self, root: ET.Element):
        self.classes: dict[str, dict[str, dict[str, str]]] = {}
        for top in root.findall("default"):
            self._read(top, "main", {})

    def _read(self, el: ET.Element, name: str, inherited: dict[str, dict[str, str]]) -> None:
        own = {kind: dict(attrs) for kind, attrs in inherited.items()}
        for child in el:
            if child.tag == "default":
                continue
            kind = "actuator" if child.tag in _ACTUATOR_TAGS else child.tag
            own.setdefault(kind, {}).update(child.attrib)
        existing = self.classes.setdefault(name, {})
        for kind, attrs in own.items():
            existing.setdefault(kind, {}).update(attrs)
        for child in el.findall("default"):
            self._read(child, child.get("class", name), self.classes[name])

    def resolve(self, kind: str, el: ET.Element, childclass: str = "main") -> dict[str, str]:
        """The element's attributes over its class's (``class``, else ``childclass``).

        Raises:
            ModelError: a ``class`` that no ``<default>`` defines (the message's file is
                filled in by :func:`read_mjcf`).
        """
        cls = el.get("class", childclass)
        if cls not in self.classes and cls != "main":
            raise _UnknownClass(f"<{el.tag} class='{cls}'>: no <default class='{cls}'>")
        return {**self.classes.get(cls, {}).get(kind, {}), **el.attrib}


class _UnknownClass(Exception):
    pass


def _inline_includes(path: Path, el: ET.Element, base: Path, depth: int) -> bool:
    """Replace every ``<include file=...>`` under ``el`` by the included file's children."""
    if depth > 8:
        raise ModelError(f"{path}: <include> nested more than 8 deep (a cycle?)")
    found = False
    for i, child in list(enumerate(el)):
        if child.tag != "include":
            found |= _inline_includes(path, child, base, depth)
            continue
        name = child.get("file")
        target = base / name if name else None
        if target is None or not target.is_file():
            raise ModelError(f"{path}: <include file='{name}'>: file not found")
        try:
            included = ET.parse(target).getroot()
        except ET.ParseError as exc:
            raise ModelError(f"{target}: malformed XML: {exc}") from None
        _inline_includes(target, included, base, depth + 1)
        el.remove(child)
        for k, grandchild in enumerate(list(included)):
            el.insert(i + k, grandchild)
        found = True
    return found


def _merge_sections(root: ET.Element) -> bool:
    """Merge repeated top-level sections (``<worldbody>``, ``<default>``, ...) into the
    first of each tag, as MuJoCo reads them (Pinocchio's parser reads the first one twice)."""
    first: dict[str, ET.Element] = {}
    merged = False
    for el in list(root):
        if el.tag not in first:
            first[el.tag] = el
            continue
        keep = first[el.tag]
        for key, value in el.attrib.items():
            keep.set(key, value)
        keep.extend(list(el))
        root.remove(el)
        merged = True
    return merged


def _joint(path, jname, jtype, bname, parent, attr, degrees, autolimits) -> MjcfJoint:
    where = f"{path}: joint '{jname}'"
    scale = math.pi / 180 if (degrees and jtype == "hinge") else 1.0
    limited = attr.get("limited", "auto")
    has_range = attr.get("range") is not None
    if limited == "auto":
        limited = "true" if (autolimits and has_range) else "false"
    range_ = None
    if limited == "true":
        if not has_range:
            raise ModelError(f"{where}: limited='true' but no range")
        lo, hi = _numbers(path, f"joint '{jname}' range", attr["range"], 2) * scale
        if not lo < hi:
            raise ModelError(f"{where} range='{attr['range']}': lower must be < upper")
        range_ = (float(lo), float(hi))
    values = {}
    for key in ("ref", "armature", "damping", "frictionloss", "stiffness"):
        values[key] = float(_numbers(path, f"joint '{jname}' {key}", attr.get(key, "0"), 1)[0])
        if key != "ref" and values[key] < 0:
            raise ModelError(f"{where} {key}='{attr[key]}': must be >= 0")
    force_limit = math.inf
    frc_limited = attr.get("actuatorfrclimited", "auto")
    if frc_limited == "auto":
        frc_limited = "true" if (autolimits and "actuatorfrcrange" in attr) else "false"
    if frc_limited == "true" and "actuatorfrcrange" in attr:
        lo, hi = _numbers(path, f"joint '{jname}' actuatorfrcrange", attr["actuatorfrcrange"], 2)
        force_limit = float(max(abs(lo), abs(hi)))
    return MjcfJoint(
        name=jname,
        type=jtype,
        body=bname,
        parent=parent,
        range=range_,
        ref=values["ref"] * scale,
        armature=values["armature"],
        damping=values["damping"],
        frictionloss=values["frictionloss"],
        stiffness=values["stiffness"],
        force_limit=force_limit,
    )


def _geoms_for_pinocchio(path, body, bname, childclass, defaults, groups) -> bool:
    """Make the geoms of a body without <inertial> weigh in Pinocchio as in MuJoCo.

    MuJoCo infers such a body's inertia from all its geoms whose ``group`` is within
    ``<compiler inertiagrouprange>``; Pinocchio's parser skips geoms with ``contype`` and
    ``conaffinity`` both 0 (as visual) and ignores the group range. So geoms outside the
    range are removed, and visual ones marked ``contype="1"`` (rledctl has no contacts).
    A mesh geom that would weigh is refused (Pinocchio gives it 1 kg and a unit inertia).
    Returns True when the body was changed.
    """
    if body.find("inertial") is not None:
        return False
    changed = False
    for geom in body.findall("geom"):
        attr = defaults.resolve("geom", geom, childclass)
        weight = attr.get("mass", attr.get("density", "1000"))
        group = int(float(attr.get("group", "0")))
        try:
            heavy = float(weight) > 0.0
        except ValueError:
            heavy = True
        if not groups[0] <= group <= groups[1]:
            body.remove(geom)
            changed = True
            continue
        if heavy and (attr.get("type") == "mesh" or "mesh" in attr):
            raise ModelError(
                f"{path}: body '{bname}' has no <inertial> and a mesh geom: Pinocchio's MJCF "
                "parser does not compute mesh inertias (it gives 1 kg and a unit inertia); "
                "give the body an <inertial>"
            )
        if heavy and attr.get("contype", "1") == "0" and attr.get("conaffinity", "1") == "0":
            geom.set("contype", "1")
            changed = True
    return changed


def _motors(path, root, defaults, joints, autolimits) -> dict[str, MjcfMotor]:
    motors: dict[str, MjcfMotor] = {}
    for section in root.findall("actuator"):
        for k, el in enumerate(section):
            if el.tag not in _ACTUATOR_TAGS:
                continue
            attr = defaults.resolve("actuator", el)
            joint = attr.get("joint")
            name = el.get("name") or f"{el.tag}#{k}"
            if joint is None or joint not in joints or joint in motors:
                continue
            where = f"actuator '{name}'"
            gear = float(_numbers(path, f"{where} gear", attr.get("gear", "1"), None)[0])
            gain: float | None = None  # a servo: its control is no torque
            if el.tag == "motor":
                gain = 1.0
            elif el.tag == "general" and all(
                attr.get(key, "none" if key != "gaintype" else "fixed") == value
                for key, value in (("biastype", "none"), ("gaintype", "fixed"), ("dyntype", "none"))
            ):
                gainprm = attr.get("gainprm", "1")
                gain = float(_numbers(path, f"{where} gainprm", gainprm, None)[0])
            ctrl = _limit(path, where, attr, "ctrl", autolimits)
            force = _limit(path, where, attr, "force", autolimits)
            motors[joint] = MjcfMotor(name, joint, el.tag, gear, gain, ctrl, force)
    return motors


def _limit(path, where, attr, prefix, autolimits) -> float:
    limited = attr.get(f"{prefix}limited", "auto")
    given = f"{prefix}range" in attr
    if limited == "auto":
        limited = "true" if (autolimits and given) else "false"
    if limited != "true" or not given:
        return math.inf
    lo, hi = _numbers(path, f"{where} {prefix}range", attr[f"{prefix}range"], 2)
    return float(max(abs(lo), abs(hi)))


def _nonzero(text: str | None) -> bool:
    try:
        return text is not None and float(text) != 0.0
    except ValueError:
        return True


def _numbers(path, where: str, text: str, count: int | None) -> np.ndarray:
    try:
        values = np.array([float(x) for x in text.split()], dtype=float)
    except ValueError:
        values = np.array([])
    if (count is not None and values.size != count) or values.size == 0:
        want = f"{count} numbers" if count else "numbers"
        raise ModelError(f"{path}: {where}='{text}': expected {want}")
    if not np.all(np.isfinite(values)):
        raise ModelError(f"{path}: {where}='{text}': must be finite")
    return values
