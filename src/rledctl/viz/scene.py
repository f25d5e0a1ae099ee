"""What the animation draws: the arm's links as triangle meshes, each fixed to one frame.

:func:`robot_scene` reads the URDF's ``<visual>`` elements of every link. A visual whose
mesh file resolves (``package://``, ``file://``, relative or absolute; .dae, .stl, .obj and
whatever else trimesh reads) is loaded, baked into its link's frame (visual origin, mesh
scale, the file's own node transforms) and decimated so that the whole arm stays within a
triangle budget; URDF boxes, cylinders and spheres become meshes too. A link whose visuals
do not resolve, and every link of an arm without visuals at all, is drawn as *link
geometry*: a capsule from the link's origin to each child joint's origin, a short cylinder
along each moving joint's axis, a disc under the base. A payload is a sphere at its frame.

Every :class:`Body` is attached to a Pinocchio frame of the reduced model (links of locked
joints stay frames there), so the animation needs one placement per body and frame, which
:mod:`rledctl.viz.animation` computes with Pinocchio; the page does no kinematics.
The module reads top to bottom: the URDF's visuals and their meshes, the link geometry,
then the scene.
"""

from __future__ import annotations

import logging
import math
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from rledctl.errors import ModelError
from rledctl.model.packages import resolve_package_uri
from rledctl.model.robot import RobotModel

__all__ = [
    "MeshPart",
    "resolve_mesh",
    "links_of_model",
    "Body",
    "RobotScene",
    "robot_scene",
    "DEFAULT_MAX_TRIANGLES",
]


_MESH_COLOR = (0.72, 0.74, 0.78, 1.0)


@dataclass
class MeshPart:
    """Triangles in their body's frame: ``vertices`` (V, 3) m, ``faces`` (F, 3), RGBA."""

    vertices: np.ndarray
    faces: np.ndarray
    color: tuple[float, float, float, float]

    @property
    def n_triangles(self) -> int:
        return int(self.faces.shape[0])


@dataclass
class _Urdf:
    path: Path
    links: dict[str, ET.Element]
    joints: list[ET.Element]
    materials: dict[str, tuple[float, float, float, float]]
    has_visuals: bool


class _Unresolved(Exception):
    """A visual whose mesh file cannot be found or read (the message names it)."""


def _parse_urdf(path: Path) -> _Urdf:
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise ModelError(f"{path}: cannot read the URDF for its visuals: {exc}") from None
    materials = {}
    for mat in root.findall("material"):
        color = _color_of(mat)
        if mat.get("name") and color is not None:
            materials[mat.get("name")] = color
    links = {link.get("name"): link for link in root.findall("link") if link.get("name")}
    return _Urdf(
        path=path,
        links=links,
        joints=root.findall("joint"),
        materials=materials,
        has_visuals=any(link.find("visual") is not None for link in links.values()),
    )


def _floats(text: str | None, default: Sequence[float]) -> np.ndarray:
    if not text:
        return np.array(default, dtype=float)
    return np.array([float(x) for x in text.split()], dtype=float)


def _origin(el: ET.Element | None) -> np.ndarray:
    """A URDF ``<origin xyz rpy>`` as a 4×4 homogeneous matrix (identity if absent)."""
    M = np.eye(4)
    if el is None:
        return M
    xyz = _floats(el.get("xyz"), (0, 0, 0))
    rpy = _floats(el.get("rpy"), (0, 0, 0))
    M[:3, :3] = pin.rpy.rpyToMatrix(*rpy)
    M[:3, 3] = xyz
    return M


def _color_of(mat: ET.Element | None) -> tuple[float, float, float, float] | None:
    if mat is None:
        return None
    col = mat.find("color")
    if col is None or not col.get("rgba"):
        return None
    rgba = _floats(col.get("rgba"), (0.7, 0.7, 0.7, 1))
    if rgba.size != 4:
        return None
    return tuple(float(x) for x in np.clip(rgba, 0, 1))  # type: ignore[return-value]


def resolve_mesh(filename: str, urdf_path: Path) -> Path | None:
    """The file a URDF mesh ``filename`` names, or None when it cannot be found.

    ``package://PKG/rest`` is looked up as :func:`rledctl.model.packages.find_package` finds
    PKG from the URDF (a directory PKG, or whose package.xml names PKG, among its ancestors
    or beside one), as :func:`rledctl.model.robot.load_robot` does; ``file://`` and absolute
    paths as they are; anything else relative to the URDF's directory.
    """
    return resolve_package_uri(filename, urdf_path)


def _visual_parts(vis: ET.Element, urdf: _Urdf) -> list[MeshPart]:
    """One ``<visual>`` as mesh parts in its link's frame (raises _Unresolved)."""
    M = _origin(vis.find("origin"))
    mat = vis.find("material")
    color = _color_of(mat)
    if color is None and mat is not None and mat.get("name") in urdf.materials:
        color = urdf.materials[mat.get("name")]
    geom = vis.find("geometry")
    if geom is None or len(geom) == 0:
        raise _Unresolved("a <visual> without <geometry>")
    shape = geom[0]
    import trimesh

    if shape.tag == "mesh":
        name = shape.get("filename", "")
        path = resolve_mesh(name, urdf.path)
        if path is None:
            raise _Unresolved(name)
        scale = _floats(shape.get("scale"), (1, 1, 1))
        parts = []
        for verts, faces, own in _load_mesh_file(path):
            v = verts * scale
            v = v @ M[:3, :3].T + M[:3, 3]
            parts.append(MeshPart(v, faces, color or own or _MESH_COLOR))
        if not parts:
            raise _Unresolved(f"{name} (no triangles)")
        return parts
    if shape.tag == "box":
        mesh = trimesh.creation.box(extents=_floats(shape.get("size"), (0.1, 0.1, 0.1)))
    elif shape.tag == "cylinder":
        mesh = trimesh.creation.cylinder(
            radius=float(shape.get("radius", 0.05)), height=float(shape.get("length", 0.1))
        )
    elif shape.tag == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=float(shape.get("radius", 0.05)))
    elif shape.tag == "capsule":  # not URDF proper, but some exporters write it
        mesh = trimesh.creation.capsule(
            height=float(shape.get("length", 0.1)), radius=float(shape.get("radius", 0.05))
        )
    else:
        raise _Unresolved(f"<{shape.tag}> geometry")
    mesh.apply_transform(M)
    return [MeshPart(np.asarray(mesh.vertices), np.asarray(mesh.faces), color or _MESH_COLOR)]


def _load_mesh_file(path: Path) -> list[tuple[np.ndarray, np.ndarray, tuple | None]]:
    """(vertices, faces, colour or None) per geometry of a mesh file, node transforms baked."""
    import trimesh

    logging.getLogger("trimesh").setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = trimesh.load(str(path), force="scene")
    except Exception as exc:
        raise _Unresolved(f"{path.name} ({type(exc).__name__}: {exc})") from None
    out = []
    for node in scene.graph.nodes_geometry:
        transform, gname = scene.graph[node]
        geom = scene.geometry.get(gname)
        if geom is None or not hasattr(geom, "faces") or len(geom.faces) == 0:
            continue
        v = np.asarray(geom.vertices, dtype=float)
        v = v @ transform[:3, :3].T + transform[:3, 3]
        out.append((v, np.asarray(geom.faces, dtype=np.int64), _mesh_color(geom)))
    return out


def _mesh_color(geom) -> tuple[float, float, float, float] | None:
    """The colour a mesh file gives a geometry (material, else mean vertex colour)."""
    vis = getattr(geom, "visual", None)
    if vis is None:
        return None
    try:
        if vis.kind == "texture":
            mat = vis.material
            rgba = getattr(mat, "baseColorFactor", None)
            if rgba is None:
                rgba = getattr(mat, "diffuse", None)
            if rgba is not None:
                rgba = np.asarray(rgba, dtype=float).ravel()
                if rgba.size >= 3:
                    rgba = rgba / 255.0 if rgba.max() > 1.0 else rgba
                    a = float(rgba[3]) if rgba.size > 3 else 1.0
                    return (float(rgba[0]), float(rgba[1]), float(rgba[2]), a)
        elif vis.kind in ("vertex", "face"):
            cols = np.asarray(vis.vertex_colors if vis.kind == "vertex" else vis.face_colors)
            if cols.size:
                c = cols.reshape(-1, cols.shape[-1]).mean(axis=0) / 255.0
                return (float(c[0]), float(c[1]), float(c[2]), 1.0)
    except Exception:  # a colour is a nicety; never fail the animation over it
        return None
    return None


def _merge_by_color(parts: list[MeshPart]) -> list[MeshPart]:
    """One part per colour (fewer draw calls)."""
    groups: dict[tuple, list[MeshPart]] = {}
    for p in parts:
        key = tuple(round(c, 3) for c in p.color)
        groups.setdefault(key, []).append(p)
    merged = []
    for color, ps in groups.items():
        if len(ps) == 1:
            merged.append(ps[0])
            continue
        offsets = np.cumsum([0] + [p.vertices.shape[0] for p in ps[:-1]])
        merged.append(
            MeshPart(
                np.concatenate([p.vertices for p in ps]),
                np.concatenate([p.faces + o for p, o in zip(ps, offsets, strict=True)]),
                color,  # type: ignore[arg-type]
            )
        )
    return merged


_LINK_COLOR = (0.80, 0.82, 0.86, 1.0)


_JOINT_COLOR = (0.22, 0.24, 0.28, 1.0)


_BASE_COLOR = (0.45, 0.47, 0.52, 1.0)


def links_of_model(robot) -> _Urdf:
    """The links and joints of ``robot``'s Pinocchio model as link geometry reads a URDF's.

    One link per joint (its first BODY frame) and the root body; each joint's ``<origin>`` is
    its link's placement in the parent link's frame at q = 0, its ``<axis>`` the joint's
    motion subspace in its link's frame, each link's ``<inertial><origin>`` its centre of
    mass. Bodies welded to a link are not links here (the link's capsule stands for them).
    An arm without a URDF (an MJCF file) is drawn from these.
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


#: Triangle budget for the whole arm (meshes are decimated to fit; the ghost shares them).
DEFAULT_MAX_TRIANGLES = 30_000


_PAYLOAD_COLOR = (1.0, 0.55, 0.12, 1.0)


_STEEL_DENSITY = 7800.0  # [kg/m³] for the size of a payload given as a point mass


@dataclass
class Body:
    """Meshes fixed to Pinocchio frame ``frame_id`` (placement ``oMf[frame_id] · offset``)."""

    name: str
    frame_id: int
    parts: list[MeshPart]
    kind: str  # "mesh", "link" (link geometry) or "payload"
    offset: pin.SE3 = field(default_factory=pin.SE3.Identity)

    @property
    def n_triangles(self) -> int:
        return sum(p.n_triangles for p in self.parts)


@dataclass
class RobotScene:
    """The bodies of one arm and how they were obtained.

    ``geometry``: ``"meshes"`` (every link from its visual meshes), ``"link geometry"``
    (none resolved, or the URDF has none) or ``"meshes + link geometry"``. ``notes``:
    human-readable remarks (unresolved files, decimation), shown in the page.
    """

    bodies: list[Body]
    geometry: str
    notes: list[str]
    link_radius: float

    @property
    def n_triangles(self) -> int:
        return sum(b.n_triangles for b in self.bodies)


def robot_scene(
    robot: RobotModel,
    payloads: Iterable[Any] = (),
    *,
    meshes: bool = True,
    max_triangles: int = DEFAULT_MAX_TRIANGLES,
) -> RobotScene:
    """The bodies that draw ``robot`` (and its payloads).

    Args:
        robot: the arm (its URDF is read for the visuals).
        payloads: objects with ``frame``, ``offset``, ``radius`` and ``mass`` (a
            :class:`~rledctl.sim.plant.Payload` or the scenario's payload spec); each is a
            sphere of its radius, or of a steel ball of its mass when the radius is 0.
        meshes: False draws link geometry even where meshes resolve.
        max_triangles: budget for all meshes together; larger meshes are decimated.

    Raises:
        ModelError: the URDF cannot be read, or a payload names no frame of the robot.
    """
    notes: list[str] = []
    if robot.file_format == "mjcf":  # no URDF visuals: link geometry from the model
        urdf = links_of_model(robot)
        meshes = False
        notes.append("an MJCF arm: its geoms are not drawn (link geometry from the model)")
    else:
        urdf = _parse_urdf(Path(robot.urdf_path))
    model = robot.model
    radius = _link_radius(urdf)
    bodies: list[Body] = []
    mesh_links: list[str] = []
    fallback_links: list[str] = []
    missing: list[str] = []
    for lname, link in urdf.links.items():
        fid = _frame_id(model, lname)
        if fid is None:  # pragma: no cover - Pinocchio keeps every link as a BODY frame
            continue
        visuals = link.findall("visual")
        parts: list[MeshPart] = []
        failed = 0
        if meshes:
            for vis in visuals:
                try:
                    got = _visual_parts(vis, urdf)
                except _Unresolved as exc:
                    failed += 1
                    missing.append(str(exc))
                    continue
                parts += got
        if parts:
            bodies.append(Body(lname, fid, _merge_by_color(parts), "mesh"))
            mesh_links.append(lname)
        elif failed or not meshes or not urdf.has_visuals:
            geo = _link_geometry(lname, urdf, radius)
            if geo:
                bodies.append(Body(lname, fid, _merge_by_color(geo), "link"))
                fallback_links.append(lname)
    if not mesh_links:  # nothing resolved: every link as link geometry (the base disc too)
        bodies, fallback_links = [], []
        for lname in urdf.links:
            fid = _frame_id(model, lname)
            geo = _link_geometry(lname, urdf, radius) if fid is not None else []
            if geo:
                bodies.append(Body(lname, fid, _merge_by_color(geo), "link"))
                fallback_links.append(lname)
    if missing:
        notes.append(
            f"{len(missing)} visual(s) not resolved (e.g. {missing[0]}): "
            f"{len(fallback_links)} link(s) drawn as link geometry"
        )
    if mesh_links and fallback_links:
        geometry = "meshes + link geometry"
    elif mesh_links:
        geometry = "meshes"
    else:
        geometry = "link geometry"
        if robot.file_format == "mjcf":
            pass  # said above
        elif not meshes:
            notes.append("link geometry requested")
        elif not urdf.has_visuals:
            notes.append("the URDF has no visual elements")
    total = sum(b.n_triangles for b in bodies if b.kind == "mesh")
    if total > max_triangles:
        before = total
        _decimate([b for b in bodies if b.kind == "mesh"], max_triangles)
        total = sum(b.n_triangles for b in bodies if b.kind == "mesh")
        notes.append(f"meshes decimated from {before} to {total} triangles")
    # a payload sphere shows beyond a capsule's end; among meshes it keeps its own size
    min_radius = 1.3 * radius if not mesh_links else 0.015
    for i, p in enumerate(payloads):
        bodies.append(_payload_body(robot, p, min_radius, i))
    return RobotScene(bodies=bodies, geometry=geometry, notes=notes, link_radius=radius)


def _decimate(bodies: list[Body], budget: int) -> None:
    """Quadric decimation of every part in proportion, so that the total fits ``budget``.

    A part the simplifier cannot bring to its target (open borders are kept) is left as it
    came out; the others share what remains of the budget in the next pass.
    """
    import fast_simplification

    stuck: set[int] = set()
    for _ in range(3):
        parts = [(b, k, p) for b in bodies for k, p in enumerate(b.parts)]
        total = sum(p.n_triangles for _, _, p in parts)
        if total <= 1.02 * budget:
            return
        movable = sum(p.n_triangles for _, _, p in parts if id(p) not in stuck)
        if movable == 0:
            return
        ratio = max(0.02, (budget - (total - movable)) / movable)
        for b, k, p in parts:
            if id(p) in stuck:
                continue
            target = max(24, int(p.n_triangles * ratio))
            if target >= 0.95 * p.n_triangles:
                continue
            v, f = _merge_vertices(p.vertices, p.faces)
            if f.shape[0] > target:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    v, f = fast_simplification.simplify(
                        v.astype(np.float32), f.astype(np.int32), target_count=target
                    )
                if f.shape[0] == 0:  # pragma: no cover - keep the original rather than nothing
                    continue
            new = MeshPart(np.asarray(v, float), np.asarray(f, np.int64), p.color)
            b.parts[k] = new
            if new.n_triangles > 1.15 * target:
                stuck.add(id(new))


def _merge_vertices(v: np.ndarray, f: np.ndarray, tol: float = 1e-7):
    """Weld coincident vertices (mesh files repeat them per face) before decimation."""
    key = np.round(v / tol).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    f2 = inverse.ravel()[f]
    keep = (f2[:, 0] != f2[:, 1]) & (f2[:, 1] != f2[:, 2]) & (f2[:, 0] != f2[:, 2])
    return v[first], f2[keep]


def _frame_id(model: pin.Model, name: str) -> int | None:
    """The BODY frame of a link (a joint may share its name), else any frame of that name."""
    if model.existFrame(name, pin.FrameType.BODY):
        return model.getFrameId(name, pin.FrameType.BODY)
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    return matches[0] if matches else None


def _payload_body(robot: RobotModel, p: Any, min_radius: float, i: int) -> Body:
    import trimesh

    frame = str(p.frame)
    fid = _frame_id(robot.model, frame)
    if fid is None:
        raise ModelError(f"{robot.name}: payload frame '{frame}' is not a frame of the robot")
    radius = float(getattr(p, "radius", 0.0) or 0.0)
    if radius <= 0:
        mass = float(getattr(p, "mass", 0.0) or 0.0)
        radius = (3.0 * mass / (4.0 * math.pi * _STEEL_DENSITY)) ** (1.0 / 3.0)
    radius = max(radius, min_radius)
    ball = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    offset = pin.SE3(np.eye(3), np.asarray(getattr(p, "offset", (0, 0, 0)), float))
    part = MeshPart(np.asarray(ball.vertices), np.asarray(ball.faces), _PAYLOAD_COLOR)
    return Body(f"payload{i}:{frame}", fid, [part], "payload", offset)
