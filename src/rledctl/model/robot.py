"""Robot loading: a URDF path, a bundled robot or an example-robot-data name → RobotModel.

The URDF is checked (XML, joint types, inertials) before Pinocchio sees it, so a bad
file gets one line naming the file and the element. Joints that are not actuated are
locked at a reference configuration with ``pin.buildReducedModel``. Outside this
module every joint is one coordinate: a continuous joint is an angle θ here and
(cos θ, sin θ) in Pinocchio's configuration; :meth:`RobotModel.to_pin_q` converts.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from os.path import join
from pathlib import Path

import numpy as np
import pinocchio as pin

from rledctl.errors import ModelError

__all__ = [
    "RobotModel",
    "load_robot",
    "urdf_path",
    "bundled_robots",
    "zoo_robots",
    "ZOO_DEFAULT_LOCKED",
]

#: Joints locked by default for zoo robots (grippers are not part of the arm).
ZOO_DEFAULT_LOCKED: dict[str, tuple[str, ...]] = {
    "panda": ("panda_finger_joint1", "panda_finger_joint2"),
    "z1": ("jointGripper",),
    "baxter": (  # its electric grippers (one finger mimics the other)
        "l_gripper_l_finger_joint",
        "l_gripper_r_finger_joint",
        "r_gripper_l_finger_joint",
        "r_gripper_r_finger_joint",
    ),
}

#: Zoo names offered by ``rledctl robots`` (fixed-base arms that load without meshes).
ZOO_ARMS: tuple[str, ...] = (
    "double_pendulum",
    "double_pendulum_continuous",
    "ur3",
    "ur5",
    "ur10",
    "panda",
    "z1",
    "kinova",
    "xarm7",
    "bravo7_no_ee",
    "asr_twodof",
)

_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_CONTINUOUS = {
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
_URDF_MOVING = {"revolute", "continuous", "prismatic"}

#: Largest URDF file read [bytes] (the zoo's largest is ~0.1 MB; meshes are separate files).
MAX_URDF_BYTES = 50_000_000
#: Largest link mass accepted [kg] (a larger one is a unit error, and ruins the numerics).
MAX_MASS = 1e6
#: Largest inertia component accepted [kg·m²].
MAX_INERTIA = 1e8
#: Relative tolerance of the positive-semidefinite and triangle-inequality checks (of the
#: largest principal moment: exporters round to a few digits; a thin rod or plate sits on
#: the boundary).
_INERTIA_RTOL = 1e-6
_URDF_UNSUPPORTED = {"floating": "free-flyer", "planar": "planar", "spherical": "spherical"}


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A fixed-base arm reduced to its actuated joints.

    Attributes:
        name: robot name (zoo name, bundled name or URDF stem).
        urdf_path: the URDF the model was built from.
        model: the reduced ``pin.Model`` (actuated joints only, others locked).
        joint_names: actuated joint names, in Pinocchio's order (length n).
        joint_types: ``"revolute"``, ``"continuous"`` or ``"prismatic"`` per joint.
        locked_joints: names of the joints locked, with their values in ``locked_values``.
        q_lower, q_upper: (n,) position limits [rad or m]; ±inf for continuous joints and
            where the URDF gives none (lower = upper, as some exporters write).
        velocity_limit, effort_limit: (n,) URDF limits [rad/s or m/s], [N·m or N].
        q_reference: (n,) a reference configuration inside the limits (SRDF posture
            for zoo robots, else the middle of the limits / zero).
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
    _continuous: np.ndarray = field(repr=False)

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

    def axis_types(self) -> tuple[str, ...]:
        """Pinocchio joint model short names, e.g. ``JointModelRZ``, per actuated joint."""
        return tuple(self.model.joints[i].shortname() for i in range(1, self.model.njoints))


def bundled_robots() -> dict[str, Path]:
    """Robots shipped under the project's ``robots/`` directory: name → URDF path."""
    root = _bundled_root()
    if root is None:
        return {}
    return {p.parent.name: p for p in sorted(root.glob("*/*.urdf")) if p.stem == p.parent.name}


def zoo_robots() -> tuple[str, ...]:
    """example-robot-data names offered as fixed-base arms."""
    from example_robot_data.robots_loader import ROBOTS

    return tuple(name for name in ZOO_ARMS if name in ROBOTS)


def urdf_path(source: str | Path) -> Path:
    """The URDF file ``source`` (a path, bundled name or example-robot-data name) names.

    What :func:`load_robot` reads, resolved without loading it (sweeps hash it to notice an
    edited robot). Raises :class:`ModelError` for an unknown source or a missing file.
    """
    return _resolve_source(source)[0]


def load_robot(
    source: str | Path,
    actuated_joints: Iterable[str] | None = None,
    locked: Iterable[str] | Mapping[str, float] | None = None,
) -> RobotModel:
    """Load a fixed-base arm and reduce it to its actuated joints.

    Args:
        source: a URDF path, a bundled robot name (``"two_link"``) or an
            example-robot-data name (``"ur5"``, ``"panda"``, ...).
        actuated_joints: names of the joints to actuate; every other movable joint is
            locked. Default: all movable joints except ``locked`` and the zoo defaults
            (Panda's fingers, Z1's gripper).
        locked: joint names to lock, or a mapping name → locked value [rad or m];
            unlisted locked joints take the reference posture (SRDF) or zero.

    Returns:
        The :class:`RobotModel`.

    Raises:
        ModelError: unknown source, unusable URDF (one line naming the file and the
            element), unsupported joint type, unknown joint name.
    """
    path, name, srdf, posture, default_locked = _resolve_source(source)
    info = _check_urdf(path)
    joints = info.joints
    with _captured_stderr() as parser_output:  # urdfdom prints its errors on fd 2
        try:
            full = (
                pin.buildModelFromXML(info.xml) if info.xml else pin.buildModelFromUrdf(str(path))
            )
        except Exception as exc:
            failure = exc
        else:
            failure = None
    if failure is not None:  # our checks should have caught it: say what the parser said
        said = _parser_message(parser_output.text) or _one_line(str(failure))
        raise ModelError(f"{path}: Pinocchio could not build the model: {said}") from None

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
        locked_names = sorted(set(locked_names) | (set(default_locked) & set(movable)))
        locked_names = [j for j in movable if j in locked_names]
    actuated = [j for j in movable if j not in locked_names]
    if not actuated:
        raise ModelError(f"{path}: no actuated joint left after locking {', '.join(locked_names)}")
    for j in actuated:
        kind = joints[j]["type"]
        if joints[j]["mimic"]:
            raise ModelError(
                f"{path}: joint '{j}' is a mimic joint; lock it to use this robot (--locked {j}, "
                f"or robot: {{source: ..., locked: [{j}]}} in a scenario)"
            )
        if kind in _URDF_UNSUPPORTED:
            raise ModelError(f"{path}: joint '{j}' is {_URDF_UNSUPPORTED[kind]}: not supported")
        if info.moves_nothing(j):
            raise ModelError(
                f"{path}: joint '{j}' moves no mass: link '{joints[j]['child']}' and every "
                "link it carries have zero mass and inertia (give them an <inertial> or lock "
                "the joint)"
            )

    q_full = _reference_configuration(full, srdf, posture)
    for j, val in locked_values.items():
        jid = full.getJointId(j)
        jm = full.joints[jid]
        if jm.nq == 2:
            q_full[jm.idx_q : jm.idx_q + 2] = (math.cos(val), math.sin(val))
        else:
            q_full[jm.idx_q] = val
    lock_ids = [full.getJointId(j) for j in locked_names]
    reduced = pin.buildReducedModel(full, lock_ids, q_full) if lock_ids else full.copy()

    names, types, cont = [], [], []
    lo, hi, vel, eff, qref = [], [], [], [], []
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
        _continuous=np.array(cont, dtype=bool),
    )


# --------------------------------------------------------------------------- helpers


def _bundled_root() -> Path | None:
    for parent in Path(__file__).resolve().parents:
        cand = parent / "robots"
        if (cand / "two_link").is_dir():
            return cand
    return None


def _resolve_source(source: str | Path):
    """→ (urdf path, name, srdf path or None, posture name, default locked joints)."""
    text = str(source)
    path = Path(text).expanduser()
    if text.endswith(".urdf") or path.is_file() or "/" in text:
        if not path.is_file():
            raise ModelError(f"{path}: URDF file not found")
        if path.stat().st_size > MAX_URDF_BYTES:
            raise ModelError(
                f"{path}: {path.stat().st_size / 1e6:.3g} MB is too large for a URDF "
                f"(limit {MAX_URDF_BYTES / 1e6:g} MB)"
            )
        return path.resolve(), path.stem, None, None, ()
    bundled = bundled_robots()
    if text in bundled:
        return bundled[text], text, None, None, ()
    from example_robot_data.robots_loader import ROBOTS, getModelPath

    if text in ROBOTS:
        cls = ROBOTS[text]
        if not cls.urdf_filename:
            raise ModelError(f"robot '{text}': example-robot-data ships it as SDF only")
        if cls.free_flyer:
            raise ModelError(f"robot '{text}': floating-base robots are not supported")
        rel = join(cls.path, cls.urdf_subpath, cls.urdf_filename)
        root = getModelPath(rel)
        urdf = Path(join(root, rel)).resolve()
        srdf = (
            Path(join(root, cls.path, cls.srdf_subpath, cls.srdf_filename))
            if cls.srdf_filename
            else None
        )
        return urdf, text, srdf, cls.ref_posture, ZOO_DEFAULT_LOCKED.get(text, ())
    known = sorted(bundled) + list(zoo_robots())
    raise ModelError(
        f"unknown robot '{text}': not a URDF file, a bundled robot or an example-robot-data "
        f"name (try: {', '.join(known)})"
    )


def _check_urdf(path: Path) -> _UrdfInfo:
    """Check a URDF before Pinocchio sees it; return what :func:`load_robot` needs.

    Checks, each failure one :class:`ModelError` line naming the file and the element:
    well-formed XML with a <robot> root; unique link and joint names; known joint types;
    every joint's <parent> and <child> links exist; the links form a tree (one root, no
    link the child of two joints, no loop); origins finite; the axis of every moving joint
    finite and non-zero (normalised when not unit); <limit> values numbers, velocity and
    effort ≥ 0, lower ≤ upper; every moving joint's child has an <inertial>; masses
    finite, ≥ 0 and ≤ :data:`MAX_MASS`; inertias finite, positive semidefinite and
    satisfying the triangle inequality (a zero inertia, a point mass, is fine); then what
    yourdfpy's parser checks besides (origins, attributes).
    """
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"{path}: malformed XML: {exc}") from None
    except OSError as exc:
        raise ModelError(f"{path}: cannot read: {exc.strerror}") from None
    if root.tag != "robot":
        raise ModelError(f"{path}: root element is <{root.tag}>, expected <robot>")

    links: dict[str, ET.Element] = {}
    for link in root.findall("link"):
        lname = link.get("name")
        if not lname:
            raise ModelError(f"{path}: a <link> has no name attribute")
        if lname in links:
            raise ModelError(f"{path}: two links are named '{lname}'")
        links[lname] = link
    joints: dict[str, dict] = {}
    parent_of: dict[str, str] = {}  # child link → joint
    normalised = False
    for joint in root.findall("joint"):
        jname = joint.get("name")
        if not jname:
            raise ModelError(f"{path}: a <joint> has no name attribute")
        if jname in joints:
            raise ModelError(f"{path}: two joints are named '{jname}'")
        jtype = joint.get("type")
        if jtype not in _URDF_MOVING | set(_URDF_UNSUPPORTED) | {"fixed"}:
            raise ModelError(f"{path}: joint '{jname}' has unknown type '{jtype}'")
        child = joint.find("child")
        parent = joint.find("parent")
        if child is None or parent is None:
            raise ModelError(f"{path}: joint '{jname}' lacks a <parent> or <child> element")
        cname, pname = child.get("link"), parent.get("link")
        for tag, name in (("child", cname), ("parent", pname)):
            if name not in links:
                raise ModelError(f"{path}: joint '{jname}' <{tag} link='{name}'>: no such link")
        if cname == pname:
            raise ModelError(
                f"{path}: joint '{jname}': link '{cname}' is its own parent (a kinematic loop)"
            )
        if cname in parent_of:
            raise ModelError(
                f"{path}: link '{cname}' is the child of joints '{parent_of[cname]}' and "
                f"'{jname}': a URDF is a tree (closed kinematic loops are not supported)"
            )
        parent_of[cname] = jname
        if jtype in _URDF_UNSUPPORTED:
            raise ModelError(
                f"{path}: joint '{jname}' is {_URDF_UNSUPPORTED[jtype]} ({jtype}): rledctl "
                "supports fixed-base arms with revolute, continuous and prismatic joints"
            )
        joints[jname] = {
            "type": jtype,
            "mimic": joint.find("mimic") is not None,
            "child": cname,
            "parent": pname,
        }
        _check_origin(path, f"joint '{jname}'", joint)
        if jtype in _URDF_MOVING:
            normalised |= _check_axis(path, jname, joint)
            _check_limit(path, jname, jtype, joint)
            if links[cname].find("inertial") is None:
                raise ModelError(
                    f"{path}: link '{cname}' (child of moving joint '{jname}') has no <inertial>"
                )
    _check_tree(path, links, joints, parent_of)
    inertia: dict[str, tuple[float, float]] = {}  # link → (mass, trace of the inertia)
    for lname, link in links.items():
        inertial = link.find("inertial")
        if inertial is not None:
            _check_origin(path, f"link '{lname}' <inertial>", inertial)
            inertia[lname] = _check_inertial(path, lname, inertial)
    _check_with_yourdfpy(path)  # what our element checks do not cover
    _warn_unresolved_meshes(path, root)
    xml = ET.tostring(root, encoding="unicode") if normalised else None
    return _UrdfInfo(joints, inertia, xml)


@dataclass(frozen=True)
class _UrdfInfo:
    """What :func:`_check_urdf` found: joints (name → type, mimic, child, parent), each
    link's (mass, inertia trace), and the XML to build from when an axis was normalised."""

    joints: dict[str, dict]
    inertia: dict[str, tuple[float, float]]
    xml: str | None

    def moves_nothing(self, joint: str) -> bool:
        """True when no link carried by ``joint`` (its child and below) has mass or inertia."""
        carried = {self.joints[joint]["child"]}
        grew = True
        while grew:
            below = {j["child"] for j in self.joints.values() if j["parent"] in carried}
            grew = not below <= carried
            carried |= below
        return all(self.inertia.get(link, (0.0, 0.0)) == (0.0, 0.0) for link in carried)


def _check_tree(path: Path, links: dict, joints: dict, parent_of: dict[str, str]) -> None:
    """One root link, every link reachable from it: the links and joints form a tree."""
    roots = [name for name in links if name not in parent_of]
    if len(roots) > 1:
        shown = ", ".join(f"'{r}'" for r in roots[:4]) + (", ..." if len(roots) > 4 else "")
        raise ModelError(
            f"{path}: {len(roots)} root links ({shown}): every link but the base must be the "
            "child of a joint"
        )
    if links and not roots:
        first = next(iter(links))
    elif links:
        children: dict[str, list[str]] = {}
        for j in joints.values():
            children.setdefault(j["parent"], []).append(j["child"])
        reached, todo = set(), [roots[0]]
        while todo:
            link = todo.pop()
            reached.add(link)
            todo.extend(c for c in children.get(link, ()) if c not in reached)
        unreached = [name for name in links if name not in reached]
        if not unreached:
            return
        first = unreached[0]
    else:
        return
    cycle, link = [first], first
    while True:
        link = joints[parent_of[link]]["parent"]
        if link in cycle:
            cycle = cycle[cycle.index(link) :] + [link]
            break
        cycle.append(link)
    shown = " → ".join(reversed(cycle))
    raise ModelError(
        f"{path}: kinematic loop {shown}: a URDF is a tree (closed loops are not supported)"
    )


def _floats(text: str | None, count: int, default: str) -> list[float] | None:
    try:
        values = [float(x) for x in (default if text is None else text).split()]
    except ValueError:
        return None
    return values if len(values) == count else None


def _check_origin(path: Path, where: str, element: ET.Element) -> None:
    origin = element.find("origin")
    if origin is None:
        return
    for attr in ("xyz", "rpy"):
        values = _floats(origin.get(attr), 3, "0 0 0")
        if values is None or not all(math.isfinite(v) for v in values):
            raise ModelError(
                f"{path}: {where} <origin {attr}='{origin.get(attr)}'>: expected 3 finite numbers"
            )


def _check_axis(path: Path, jname: str, joint: ET.Element) -> bool:
    """Check a moving joint's axis; normalise it in place; True when it was changed."""
    axis = joint.find("axis")
    text = None if axis is None else axis.get("xyz")
    values = _floats(text, 3, "1 0 0")
    if values is None or not all(math.isfinite(v) for v in values):
        raise ModelError(f"{path}: joint '{jname}' <axis xyz='{text}'>: expected 3 finite numbers")
    norm = math.sqrt(sum(v * v for v in values))
    if norm < 1e-9:
        raise ModelError(f"{path}: joint '{jname}' <axis xyz='{text}'>: a zero axis")
    if abs(norm - 1.0) <= 1e-12 or axis is None:
        return False
    axis.set("xyz", " ".join(repr(v / norm) for v in values))
    return True


def _check_limit(path: Path, jname: str, jtype: str, joint: ET.Element) -> None:
    limit = joint.find("limit")
    if limit is None:
        return
    values = {}
    for attr in ("lower", "upper", "velocity", "effort"):
        text = limit.get(attr)
        if text is None:
            continue
        try:
            values[attr] = float(text)
        except ValueError:
            raise ModelError(
                f"{path}: joint '{jname}' <limit {attr}='{text}'>: not a number"
            ) from None
        if math.isnan(values[attr]):
            raise ModelError(f"{path}: joint '{jname}' <limit {attr}='{text}'>: not a number")
    for attr in ("velocity", "effort"):
        if values.get(attr, 0.0) < 0:
            raise ModelError(
                f"{path}: joint '{jname}' <limit {attr}='{limit.get(attr)}'>: must be >= 0"
            )
    lower, upper = values.get("lower", 0.0), values.get("upper", 0.0)
    if jtype != "continuous" and lower > upper:
        raise ModelError(
            f"{path}: joint '{jname}' <limit lower='{limit.get('lower')}' "
            f"upper='{limit.get('upper')}'>: lower > upper"
        )


def _warn_unresolved_meshes(path: Path, root: ET.Element) -> None:
    """One warning line for mesh files that cannot be found: dynamics need no meshes."""
    missing = []
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name.startswith("package://"):
            # package://PKG/rest: a directory PKG among the URDF's ancestors (or beside one)
            pkg, _, rest = name[len("package://") :].partition("/")
            found = any(
                (a.name == pkg and (a / rest).is_file()) or (a / pkg / rest).is_file()
                for a in path.resolve().parents
            )
        elif name.startswith("file://"):
            found = Path(name[len("file://") :]).is_file()
        else:
            found = (path.parent / name).is_file()
        if not found:
            missing.append(name)
    if missing:
        import warnings

        warnings.warn(
            f"{path}: {len(missing)} mesh file(s) not found (e.g. {missing[0]}); "
            "ignored: dynamics need no meshes",
            UserWarning,
            stacklevel=4,
        )


def _check_with_yourdfpy(path: Path) -> None:
    import logging

    import yourdfpy

    logging.getLogger("yourdfpy").setLevel(logging.CRITICAL)
    try:
        yourdfpy.URDF.load(
            str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
        )
    except Exception as exc:
        raise ModelError(f"{path}: yourdfpy cannot parse it: {_one_line(str(exc))}") from None


def _check_inertial(path: Path, lname: str, inertial: ET.Element) -> tuple[float, float]:
    """Check one <inertial>; return (mass, trace of the inertia)."""
    where = f"{path}: link '{lname}' <inertial>"
    mass_el = inertial.find("mass")
    if mass_el is None or mass_el.get("value") is None:
        raise ModelError(f"{where}: no <mass value=...>")
    try:
        mass = float(mass_el.get("value"))
    except ValueError:
        raise ModelError(f"{where}: mass '{mass_el.get('value')}' is not a number") from None
    if not math.isfinite(mass) or mass < 0:
        raise ModelError(f"{where}: mass {mass} must be finite and non-negative")
    if mass > MAX_MASS:
        raise ModelError(f"{where}: mass {mass:g} kg is beyond {MAX_MASS:g} kg (a unit error?)")
    inertia = inertial.find("inertia")
    if inertia is None:
        if mass > 0:
            raise ModelError(f"{where}: mass {mass} kg but no <inertia>")
        return mass, 0.0
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    try:
        v = {k: float(inertia.get(k, "0")) for k in keys}
    except ValueError:
        raise ModelError(f"{where} <inertia>: a component is not a number") from None
    if not all(math.isfinite(x) for x in v.values()):
        raise ModelError(f"{where} <inertia>: components must be finite")
    if max(abs(x) for x in v.values()) > MAX_INERTIA:
        raise ModelError(
            f"{where} <inertia>: a component beyond {MAX_INERTIA:g} kg·m² (a unit error?)"
        )
    mat = np.array(
        [
            [v["ixx"], v["ixy"], v["ixz"]],
            [v["ixy"], v["iyy"], v["iyz"]],
            [v["ixz"], v["iyz"], v["izz"]],
        ]
    )
    eig = np.linalg.eigvalsh(mat)
    trace = float(eig.sum())
    tol = _INERTIA_RTOL * max(float(np.max(np.abs(eig))), 0.0)
    shown = ", ".join(f"{e:.3g}" for e in eig)
    if eig.min() < -tol:
        raise ModelError(
            f"{where} <inertia>: not positive semidefinite (eigenvalues {shown} kg·m²)"
        )
    if eig[2] > eig[0] + eig[1] + tol:
        raise ModelError(
            f"{where} <inertia>: principal moments {shown} kg·m² violate the triangle "
            "inequality (the largest exceeds the sum of the others: no body has them)"
        )
    return mass, max(trace, 0.0)


def _reference_configuration(full: pin.Model, srdf: Path | None, posture: str | None) -> np.ndarray:
    q = pin.neutral(full)
    if srdf is not None and srdf.is_file() and posture:
        try:
            with _captured_stderr():
                pin.loadReferenceConfigurations(full, str(srdf), False)
            if posture in full.referenceConfigurations:
                q = np.array(full.referenceConfigurations[posture], dtype=float)
        except Exception:  # a broken SRDF only loses the posture, not the robot
            pass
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
            return _one_line(line.removeprefix("Error:"))
    return _one_line(lines[0]) if lines else ""


def _one_line(text: str, limit: int = 300) -> str:
    """``text`` on one line (blank lines dropped, ``; `` between), at most ``limit`` chars."""
    joined = "; ".join(line.strip() for line in text.splitlines() if line.strip())
    return joined if len(joined) <= limit else joined[: limit - 3] + "..."


def _joint_value(full: pin.Model, q_full: np.ndarray, jname: str) -> float:
    jm = full.joints[full.getJointId(jname)]
    if jm.nq == 2:
        return math.atan2(q_full[jm.idx_q + 1], q_full[jm.idx_q])
    return float(q_full[jm.idx_q])
