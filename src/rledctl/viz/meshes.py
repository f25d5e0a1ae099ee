"""Triangle meshes from a URDF's ``<visual>`` elements, in their link's frame.

:class:`MeshPart` is one coloured triangle mesh; :func:`_parse_urdf` reads the links,
joints and materials a scene needs, :func:`resolve_mesh` finds the file a mesh element
names, and :func:`_visual_parts` turns one visual (a mesh file trimesh reads, or a URDF
box, cylinder or sphere) into parts with the visual origin, mesh scale and the file's own
node transforms baked in; :func:`_merge_by_color` joins parts of one colour.
"""

from __future__ import annotations

import logging
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from rledctl.errors import ModelError
from rledctl.model.packages import resolve_package_uri

__all__ = ["MeshPart", "resolve_mesh"]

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
