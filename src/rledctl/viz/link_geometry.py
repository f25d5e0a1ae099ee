"""Link geometry: how a link without resolvable visuals is drawn.

A capsule from the link's origin to each child joint's origin (a leaf link: to twice its
centre of mass), a short cylinder along its moving joint's axis, a disc under the base;
the capsule radius scales with the arm's reach (:func:`_link_radius`). An arm without a
URDF (an MJCF file) gets its links and joints from the Pinocchio model instead
(:func:`links_of_model`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from rledctl.viz.meshes import MeshPart, _floats, _origin, _Urdf

__all__ = ["links_of_model"]

_LINK_COLOR = (0.80, 0.82, 0.86, 1.0)
_JOINT_COLOR = (0.22, 0.24, 0.28, 1.0)
_BASE_COLOR = (0.45, 0.47, 0.52, 1.0)


def links_of_model(robot) -> _Urdf:
    """The links and joints of ``robot``'s Pinocchio model as link geometry reads a URDF's.

    One link per joint (its first BODY frame) and the root body; each joint's ``<origin>`` is
    its link's placement in the parent link's frame at q = 0, its ``<axis>`` the joint's
    motion subspace in its link's frame, each link's ``<inertial><origin>`` its centre of
    mass. Bodies welded to a link are not links here (the link's capsule stands for them).
    """
    model = robot.model
    data = model.createData()
    q = pin.neutral(model)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    link_of: dict[int, int] = {}  # joint id → its first BODY frame
    for fid, frame in enumerate(model.frames):
        if frame.type == pin.FrameType.BODY and frame.parentJoint not in link_of:
            link_of[frame.parentJoint] = fid
    links: dict[str, ET.Element] = {}
    joints: list[ET.Element] = []
    for jid in sorted(link_of):
        frame = model.frames[link_of[jid]]
        link = ET.Element("link", name=frame.name)
        com = frame.placement.actInv(model.inertias[jid].lever) if jid else np.zeros(3)
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz=" ".join(repr(float(x)) for x in com))
        links[frame.name] = link
        if jid == 0:
            continue
        parent = data.oMf[link_of[model.parents[jid]]] if model.parents[jid] in link_of else None
        placement = data.oMf[link_of[jid]]
        M = parent.actInv(placement) if parent is not None else placement
        S = np.array(data.joints[jid].S).ravel()
        prismatic = np.linalg.norm(S[:3]) > np.linalg.norm(S[3:])
        axis = frame.placement.rotation.T @ (S[:3] if prismatic else S[3:])
        rpy = pin.rpy.matrixToRpy(M.rotation)
        joint = ET.Element(
            "joint", name=model.names[jid], type="prismatic" if prismatic else "revolute"
        )
        ET.SubElement(joint, "parent", link=model.frames[link_of[model.parents[jid]]].name)
        ET.SubElement(joint, "child", link=frame.name)
        ET.SubElement(
            joint,
            "origin",
            xyz=" ".join(repr(float(x)) for x in M.translation),
            rpy=" ".join(repr(float(x)) for x in rpy),
        )
        ET.SubElement(joint, "axis", xyz=" ".join(repr(float(x)) for x in axis))
        joints.append(joint)
    return _Urdf(path=robot.urdf_path, links=links, joints=joints, materials={}, has_visuals=False)


def _child_joints(urdf: _Urdf, lname: str) -> list[ET.Element]:
    out = []
    for j in urdf.joints:
        parent = j.find("parent")
        if parent is not None and parent.get("link") == lname:
            out.append(j)
    return out


def _parent_joint(urdf: _Urdf, lname: str) -> ET.Element | None:
    for j in urdf.joints:
        child = j.find("child")
        if child is not None and child.get("link") == lname:
            return j
    return None


def _link_radius(urdf: _Urdf) -> float:
    """Capsule radius: 3.5 % of the sum of the joint offsets, within [8 mm, 60 mm]."""
    reach = 0.0
    for j in urdf.joints:
        reach += float(np.linalg.norm(_origin(j.find("origin"))[:3, 3]))
    return float(np.clip(0.035 * reach, 0.008, 0.06))


def _link_geometry(lname: str, urdf: _Urdf, r: float) -> list[MeshPart]:
    """Capsules from the link's origin to its child joints, a cylinder along its joint axis."""
    import trimesh

    parts: list[MeshPart] = []
    ends = []
    for j in _child_joints(urdf, lname):
        ends.append(_origin(j.find("origin"))[:3, 3])
    parent = _parent_joint(urdf, lname)
    if not ends and parent is not None and parent.get("type") != "fixed":
        com = _origin(urdf.links[lname].find("inertial/origin"))[:3, 3]
        if np.linalg.norm(com) > 1e-6:
            ends.append(2.0 * com)  # a leaf link: to twice its centre of mass
    for end in ends:
        length = float(np.linalg.norm(end))
        if length < 1e-6:
            continue
        cap = trimesh.creation.capsule(height=length, radius=r, count=[16, 16])
        cap.apply_transform(_z_to(end / length, 0.5 * end))
        parts.append(MeshPart(np.asarray(cap.vertices), np.asarray(cap.faces), _LINK_COLOR))
    if parent is not None and parent.get("type") in ("revolute", "continuous", "prismatic"):
        axis = _floats(
            parent.find("axis").get("xyz") if parent.find("axis") is not None else None, (1, 0, 0)
        )
        axis = axis / (np.linalg.norm(axis) or 1.0)
        cyl = trimesh.creation.cylinder(radius=1.3 * r, height=3.0 * r, sections=24)
        cyl.apply_transform(_z_to(axis, np.zeros(3)))
        parts.append(MeshPart(np.asarray(cyl.vertices), np.asarray(cyl.faces), _JOINT_COLOR))
    elif parent is None:  # the root: a disc under it
        disc = trimesh.creation.cylinder(radius=2.5 * r, height=0.8 * r, sections=32)
        disc.apply_translation([0, 0, -0.4 * r])
        parts.append(MeshPart(np.asarray(disc.vertices), np.asarray(disc.faces), _BASE_COLOR))
    return parts


def _z_to(direction: np.ndarray, position: np.ndarray) -> np.ndarray:
    """A 4×4 placement whose z axis is ``direction`` (unit), at ``position``."""
    z = np.asarray(direction, float)
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    M = np.eye(4)
    M[:3, :3] = np.column_stack([x, y, z])
    M[:3, 3] = position
    return M
