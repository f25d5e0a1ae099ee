"""URDF checks: what a URDF must satisfy before Pinocchio sees it.

:func:`check_urdf` reads the XML and checks it element by element (names, joint types,
the tree, origins, axes, limits, inertials, then yourdfpy's parser), so a bad file gets one
:class:`~rledctl.errors.ModelError` line naming the file and the element; the size and
physical bounds a URDF must respect are here too.
"""

from __future__ import annotations

import hashlib
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rledctl.errors import ModelError
from rledctl.formats import one_line
from rledctl.model.inertia import (
    InertiaBalance,
    TriangleViolation,
    balance_link_inertia,
    triangle_violation,
)

__all__ = [
    "MAX_URDF_BYTES",
    "MAX_MASS",
    "MAX_INERTIA",
    "URDF_UNSUPPORTED",
    "check_urdf",
    "links_moved_by",
    "read_xml_root",
    "clear_check_markers",
]

_URDF_MOVING = {"revolute", "continuous", "prismatic"}

#: Largest URDF file read [bytes] (the zoo's largest is ~0.1 MB; meshes are separate files).
MAX_URDF_BYTES = 50_000_000
#: Largest link mass accepted [kg] (a larger one is a unit error, and ruins the numerics).
MAX_MASS = 1e6
#: Largest inertia component accepted [kg·m²].
MAX_INERTIA = 1e8
#: Relative tolerance of the positive-semidefinite check (of the largest principal moment:
#: exporters round to a few digits; a thin rod or plate sits on the boundary).
_INERTIA_RTOL = 1e-6
#: URDF joint types rledctl cannot actuate, with the words an error uses.
URDF_UNSUPPORTED = {"floating": "free-flyer", "planar": "planar", "spherical": "spherical"}


def check_urdf(path: Path, balance_inertia: bool = False) -> _UrdfInfo:
    """Check a URDF before Pinocchio sees it; return what :func:`load_robot` needs.

    Checks, each failure one :class:`ModelError` line naming the file and the element:
    well-formed XML with a <robot> root; unique link and joint names; known joint types;
    every joint's <parent> and <child> links exist; the links form a tree (one root, no
    link the child of two joints, no loop); origins finite; the axis of every moving joint
    finite and non-zero (normalised when not unit); <limit> values numbers, velocity and
    effort ≥ 0, lower ≤ upper; <dynamics> damping and friction finite and ≥ 0; masses
    finite, ≥ 0 and ≤ :data:`MAX_MASS`; inertias finite and positive semidefinite (a zero
    inertia, a point mass, is fine); <mimic> names a movable joint, with finite multiplier
    and offset; then what yourdfpy's parser checks besides (origins, attributes).

    An inertia that breaks the triangle inequality is not refused (every rigid-body algorithm
    runs on a positive-definite one): it is listed in ``violations``, or with
    ``balance_inertia`` replaced in the XML by its nearest consistent inertia
    (:func:`~rledctl.model.inertia.nearest_consistent_inertia`) and listed in ``balanced``.

    An inertia that is not positive semidefinite, or a mass without an ``<inertia>``, is a
    *defect*: whether it is refused depends on which joints are actuated, so it is not
    refused here but listed in ``defects`` (link → the one-line message) and the link's
    inertia written as zero in the XML Pinocchio reads; :func:`~rledctl.model.robot.load_robot`
    refuses it when an actuated joint moves the link and ignores it (one Notice) otherwise.
    """
    root = read_xml_root(path)
    if root.tag != "robot":
        raise ModelError(
            f"{path}: root element is <{root.tag}>, expected <robot> (URDF) or <mujoco> (MJCF)"
        )

    links = _named(root, "link", path)
    joints: dict[str, dict] = {}
    parent_of: dict[str, str] = {}  # child link → joint
    normalised = False
    for jname, joint in _named(root, "joint", path).items():
        jtype = joint.get("type")
        if jtype not in _URDF_MOVING | set(URDF_UNSUPPORTED) | {"fixed"}:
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
        if jtype in URDF_UNSUPPORTED:
            raise ModelError(
                f"{path}: joint '{jname}' is {URDF_UNSUPPORTED[jtype]} ({jtype}): rledctl "
                "supports fixed-base arms with revolute, continuous and prismatic joints"
            )
        joints[jname] = {
            "type": jtype,
            "mimic": _read_mimic(path, jname, joint) if jtype in _URDF_MOVING else None,
            "child": cname,
            "parent": pname,
        }
        _check_origin(path, f"joint '{jname}'", joint)
        if jtype in _URDF_MOVING:
            normalised |= _check_axis(path, jname, joint)
            _check_limit(path, jname, jtype, joint)
            _check_dynamics(path, jname, joint)
        joints[jname]["inertial"] = links[cname].find("inertial") is not None
    _check_tree(path, links, joints, parent_of)
    _check_mimics(path, joints)
    inertia: dict[str, tuple[float, float]] = {}  # link → (mass, trace of the inertia)
    violations: list[TriangleViolation] = []
    balanced: list[InertiaBalance] = []
    defects: dict[str, str] = {}
    for lname, link in links.items():
        inertial = link.find("inertial")
        if inertial is not None:
            _check_origin(path, f"link '{lname}' <inertial>", inertial)
            try:
                mass, trace, matrix = _check_inertial(path, lname, inertial)
            except _InertiaDefect as defect:
                defects[lname] = str(defect)
                element = inertial.find("inertia")
                if element is None:
                    element = ET.SubElement(inertial, "inertia")
                _write_inertia(element, np.zeros((3, 3)))
                inertia[lname] = (defect.mass, 0.0)
                continue
            inertia[lname] = (mass, trace)
            violation = triangle_violation(lname, matrix) if matrix is not None else None
            if violation is not None and balance_inertia:
                new, record = balance_link_inertia(lname, matrix)
                _write_inertia(inertial.find("inertia"), new)
                balanced.append(record)
            elif violation is not None:
                violations.append(violation)
    _check_with_yourdfpy(path)  # what our element checks do not cover
    _warn_unresolved_meshes(path, root)
    xml = ET.tostring(root, encoding="unicode") if normalised or balanced or defects else None
    return _UrdfInfo(joints, inertia, xml, tuple(violations), tuple(balanced), defects)


@dataclass(frozen=True)
class _UrdfInfo:
    """What :func:`check_urdf` found: joints (name → type, mimic (None or {joint,
    multiplier, offset}), child, parent), each link's (mass, inertia trace), the XML to build
    from when an axis was normalised, an inertia balanced or a defect zeroed, the links whose
    inertia breaks the triangle inequality (as given) and those balanced, and the inertia
    defects (link → the one-line message; the link's inertia zeroed in ``xml``)."""

    joints: dict[str, dict]
    inertia: dict[str, tuple[float, float]]
    xml: str | None
    violations: tuple[TriangleViolation, ...] = ()
    balanced: tuple[InertiaBalance, ...] = ()
    defects: dict[str, str] = field(default_factory=dict)

    def moved_links(self, actuated: list[str] | tuple[str, ...]) -> set[str]:
        """The links that an ``actuated`` joint moves (:func:`links_moved_by`)."""
        return links_moved_by(self.joints, actuated)

    def check_actuable(self, path: Path, joint: str) -> None:
        """Raise :class:`ModelError` (one line) when ``joint`` cannot be actuated: its child
        link has no <inertial> (a gripper finger without one is fine while locked), or it
        carries no mass at all."""
        j = self.joints[joint]
        if not j["inertial"]:
            raise ModelError(
                f"{path}: link '{j['child']}' (child of moving joint '{joint}') has no <inertial>"
            )
        if self.moves_nothing(joint):
            raise ModelError(
                f"{path}: joint '{joint}' moves no mass: link '{j['child']}' and every "
                "link it carries have zero mass and inertia (give them an <inertial> or lock "
                "the joint)"
            )

    def moves_nothing(self, joint: str) -> bool:
        """True when no link carried by ``joint`` (its child and below) has mass or inertia."""
        carried = {self.joints[joint]["child"]}
        grew = True
        while grew:
            below = {j["child"] for j in self.joints.values() if j["parent"] in carried}
            grew = not below <= carried
            carried |= below
        return all(self.inertia.get(link, (0.0, 0.0)) == (0.0, 0.0) for link in carried)


def links_moved_by(joints: dict[str, dict], actuated) -> set[str]:
    """The links (bodies) that the ``actuated`` joints move: each one's child and every link
    below it, through any joint (locked or fixed); the others are welded to the base.
    ``joints``: name → {child, parent, ...} (every joint of the file, fixed ones too)."""
    moved = {joints[j]["child"] for j in actuated}
    grew = True
    while grew:
        below = {j["child"] for j in joints.values() if j["parent"] in moved}
        grew = not below <= moved
        moved |= below
    return moved


def _named(root: ET.Element, tag: str, path) -> dict[str, ET.Element]:
    """The ``<tag>`` children of ``root`` by their name, in document order; a missing or
    repeated name is a one-line :class:`ModelError` naming ``path``."""
    elements: dict[str, ET.Element] = {}
    for element in root.findall(tag):
        name = element.get("name")
        if not name:
            raise ModelError(f"{path}: a <{tag}> has no name attribute")
        if name in elements:
            raise ModelError(f"{path}: two {tag}s are named '{name}'")
        elements[name] = element
    return elements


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


def _check_dynamics(path: Path, jname: str, joint: ET.Element) -> None:
    """``<dynamics damping friction>``: numbers, finite and ≥ 0 (the plant's viscous
    [N·m·s/rad] and Coulomb [N·m] friction by default, :class:`~rledctl.model.robot.RobotModel`'s
    ``joint_damping`` and ``joint_friction``)."""
    dynamics = joint.find("dynamics")
    if dynamics is None:
        return
    for attr in ("damping", "friction"):
        text = dynamics.get(attr)
        if text is None:
            continue
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise ModelError(
                f"{path}: joint '{jname}' <dynamics {attr}='{text}'>: not a finite number"
            )
        if value < 0:
            raise ModelError(f"{path}: joint '{jname}' <dynamics {attr}='{text}'>: must be >= 0")


def _warn_unresolved_meshes(path: Path, root: ET.Element) -> None:
    """One warning line for mesh files that cannot be found: dynamics need no meshes."""
    from rledctl.model.packages import package_uri_resolver

    missing = []
    resolve = package_uri_resolver(path)  # each package searched for once
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        # package://PKG/rest: PKG among the URDF's ancestors or beside one (by directory name
        # or package.xml), as rledctl.model.packages finds ROS packages
        if resolve(name) is None:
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
    """yourdfpy's parse of the file, once per content: a file it accepted (the same bytes,
    the same yourdfpy version) is not parsed again — a marker under
    ``<cache>/urdf-checked/`` remembers it, as importing yourdfpy and trimesh alone costs
    ~0.4 s of every command that loads a robot."""
    from importlib.metadata import version

    from rledctl.cache import cache_dir

    key = hashlib.sha256(path.read_bytes() + version("yourdfpy").encode()).hexdigest()
    marker = cache_dir() / "urdf-checked" / key
    if marker.is_file():
        return
    import logging

    from rledctl.interrupt import import_module

    yourdfpy = import_module("yourdfpy")  # trimesh's imports would swallow a Ctrl-C
    logging.getLogger("yourdfpy").setLevel(logging.CRITICAL)
    try:
        yourdfpy.URDF.load(
            str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
        )
    except Exception as exc:
        raise ModelError(f"{path}: yourdfpy cannot parse it: {one_line(str(exc))}") from None
    try:
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.touch()
    except OSError:  # a read-only cache: check again next time
        pass


def read_xml_root(path: Path) -> ET.Element:
    """The root element of the XML file ``path`` (a URDF, an MJCF); a one-line
    :class:`ModelError` naming the file when it is malformed or unreadable."""
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"{path}: malformed XML: {exc}") from None
    except OSError as exc:
        raise ModelError(f"{path}: cannot read: {exc.strerror}") from None


def clear_check_markers() -> int:
    """Remove the markers of URDFs yourdfpy accepted (``rledctl cache clear``); how many."""
    from rledctl.cache import cache_dir

    root = cache_dir() / "urdf-checked"
    removed = 0
    for marker in root.glob("*") if root.is_dir() else []:
        marker.unlink(missing_ok=True)
        removed += 1
    return removed


def _check_inertial(
    path: Path, lname: str, inertial: ET.Element
) -> tuple[float, float, np.ndarray | None]:
    """Check one <inertial>; return (mass, trace of the inertia, the inertia (3, 3) or None
    when the element has no <inertia>)."""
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
            raise _InertiaDefect(f"{where}: mass {mass} kg but no <inertia>", mass)
        return mass, 0.0, None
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
        raise _InertiaDefect(
            f"{where} <inertia>: not positive semidefinite (eigenvalues {shown} kg·m²)", mass
        )
    return mass, max(trace, 0.0), mat


class _InertiaDefect(ModelError):
    """An ``<inertial>`` no dynamics can use (not positive semidefinite, or a mass without an
    ``<inertia>``): refused only where an actuated joint moves the link."""

    def __init__(self, message: str, mass: float):
        super().__init__(message)
        self.mass = mass


def _write_inertia(element: ET.Element, inertia: np.ndarray) -> None:
    """Set an <inertia> element's six components to ``inertia`` (3, 3) [kg·m²]."""
    for key, (i, j) in {
        "ixx": (0, 0),
        "ixy": (0, 1),
        "ixz": (0, 2),
        "iyy": (1, 1),
        "iyz": (1, 2),
        "izz": (2, 2),
    }.items():
        element.set(key, repr(float(inertia[i, j])))


def _read_mimic(path: Path, jname: str, joint: ET.Element) -> dict | None:
    """A joint's <mimic joint= multiplier= offset=> as {joint, multiplier, offset}, or None
    (URDF defaults: multiplier 1, offset 0)."""
    mimic = joint.find("mimic")
    if mimic is None:
        return None
    leader = mimic.get("joint")
    if not leader:
        raise ModelError(f"{path}: joint '{jname}' <mimic>: no joint attribute")
    out: dict = {"joint": leader}
    for attr, default in (("multiplier", 1.0), ("offset", 0.0)):
        text = mimic.get(attr)
        try:
            value = default if text is None else float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise ModelError(
                f"{path}: joint '{jname}' <mimic {attr}='{text}'>: expected a finite number"
            )
        out[attr] = value
    return out


def _check_mimics(path: Path, joints: dict[str, dict]) -> None:
    """Every <mimic> names another movable joint, and mimic relations form no cycle."""
    for jname, j in joints.items():
        if j["mimic"] is None:
            continue
        leader = j["mimic"]["joint"]
        if leader == jname or leader not in joints or joints[leader]["type"] not in _URDF_MOVING:
            raise ModelError(
                f"{path}: joint '{jname}' <mimic joint='{leader}'>: not another movable joint"
            )
        seen, k = {jname}, leader
        while joints[k]["mimic"] is not None:
            if k in seen:
                raise ModelError(f"{path}: joint '{jname}' <mimic>: the mimic relations loop")
            seen.add(k)
            k = joints[k]["mimic"]["joint"]
