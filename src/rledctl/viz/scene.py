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
Reading the visuals is :mod:`rledctl.viz.meshes`; the link geometry,
:mod:`rledctl.viz.link_geometry`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from rledctl.errors import ModelError
from rledctl.model.robot import RobotModel
from rledctl.viz.link_geometry import _link_geometry, _link_radius, links_of_model
from rledctl.viz.meshes import (
    MeshPart,
    _merge_by_color,
    _parse_urdf,
    _Unresolved,
    _visual_parts,
    resolve_mesh,
)

__all__ = [
    "Body",
    "MeshPart",
    "RobotScene",
    "robot_scene",
    "resolve_mesh",
    "DEFAULT_MAX_TRIANGLES",
]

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


# --------------------------------------------------------------------------- the scene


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
