"""Where a robot comes from: a URDF path, a bundled robot or an example-robot-data name.

:func:`urdf_path` resolves a source to its URDF (with the SRDF and reference posture for
zoo arms) without loading it; :func:`bundled_robots` and :func:`zoo_robots` list the names
offered. No robot has special cases: the joints locked by default (grippers) follow from
:func:`~rledctl.model.grippers.gripper_joints` for every file alike.
"""

from __future__ import annotations

from os.path import join
from pathlib import Path

from rledctl.errors import ModelError
from rledctl.model.urdf import MAX_URDF_BYTES

__all__ = ["urdf_path", "bundled_robots", "zoo_robots", "ZOO_ARMS"]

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


def _bundled_root() -> Path | None:
    for parent in Path(__file__).resolve().parents:
        cand = parent / "robots"
        if (cand / "two_link").is_dir():
            return cand
    return None


def _resolve_source(source: str | Path):
    """→ (urdf path, name, srdf path or None, posture name)."""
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
        return path.resolve(), path.stem, None, None
    bundled = bundled_robots()
    if text in bundled:
        return bundled[text], text, None, None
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
        return urdf, text, srdf, cls.ref_posture
    known = sorted(bundled) + list(zoo_robots())
    raise ModelError(
        f"unknown robot '{text}': not a URDF file, a bundled robot or an example-robot-data "
        f"name (try: {', '.join(known)})"
    )
