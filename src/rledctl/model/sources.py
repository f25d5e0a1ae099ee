"""Where a robot comes from: a robot file (URDF, xacro, MJCF) or a bundled/zoo name.

:func:`resolve_source` resolves a source to a :class:`RobotSource` — the description file
Pinocchio reads and its format, with the SRDF, reference posture and the joints locked by
default for zoo arms — without loading it: a ``*.xacro`` file is expanded to a URDF
(:func:`rledctl.model.xacro.expand_xacro`), any other file is a URDF or an MJCF by its root
element (``<robot>`` or ``<mujoco>``). :func:`bundled_robots` and :func:`zoo_robots` list
the names offered.
No robot has special cases: the joints locked by default (grippers) follow from
:func:`~rledctl.model.grippers.gripper_joints` for every file alike.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from os.path import join
from pathlib import Path

from rledctl.errors import ModelError
from rledctl.model.mjcf import is_mjcf
from rledctl.model.urdf import MAX_URDF_BYTES
from rledctl.model.xacro import expand_xacro, is_xacro, xacro_name

__all__ = [
    "ROBOT_FILE_SUFFIXES",
    "RobotSource",
    "is_file_source",
    "resolve_source",
    "urdf_path",
    "bundled_robots",
    "zoo_robots",
    "ZOO_ARMS",
]

#: Suffixes that make a source a file path rather than a name (a path with a "/" is one too).
ROBOT_FILE_SUFFIXES = (".urdf", ".xacro", ".xml", ".mjcf")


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


@dataclass(frozen=True)
class RobotSource:
    """What a robot source names, resolved without loading it.

    Attributes:
        path: the description file Pinocchio reads: a URDF (for a xacro file, its expansion
            in the cache) or an MJCF.
        name: the robot's name: a zoo or bundled name, else the file's stem (``arm`` for
            ``arm.urdf.xacro``).
        format: ``"urdf"`` or ``"mjcf"``.
        origin: the file the user named (the ``.xacro`` for an expansion), None for a name.
        srdf, posture: a zoo robot's SRDF and the reference posture in it.
        free_flyer: True for a zoo robot whose example-robot-data loader adds a free flyer
            to its (fixed-base) URDF: rledctl loads the URDF with its base fixed to the world
            and says so (:func:`~rledctl.model.robot.load_robot`).
    """

    path: Path
    name: str
    format: str = "urdf"
    origin: Path | None = None
    srdf: Path | None = None
    posture: str | None = None
    free_flyer: bool = False


def is_file_source(source: str | Path) -> bool:
    """True when ``source`` names a robot file (a suffix of :data:`ROBOT_FILE_SUFFIXES`, a
    "/" in it, or an existing file) rather than a bundled or zoo name."""
    text = str(source)
    return text.endswith(ROBOT_FILE_SUFFIXES) or "/" in text or Path(text).expanduser().is_file()


def resolve_source(
    source: str | Path,
    xacro_args: Mapping[str, str] | None = None,
    package_paths: Iterable[str | Path] | None = None,
) -> RobotSource:
    """The :class:`RobotSource` that ``source`` names.

    Args:
        source: a URDF, xacro or MJCF file, a bundled name or an example-robot-data name.
        xacro_args, package_paths: as :func:`~rledctl.model.xacro.expand_xacro` (a xacro
            file only; ignored otherwise).

    Raises:
        ModelError: an unknown name, a missing or too large file, a failed xacro expansion.
    """
    text = str(source)
    path = Path(text).expanduser()
    if is_file_source(text):
        if not path.is_file():
            suffix = path.suffix.lower()
            kind = {".urdf": "URDF", ".xacro": "xacro", ".mjcf": "MJCF"}
            kind = kind.get(suffix, "robot")
            raise ModelError(f"{path}: {kind} file not found")
        if path.stat().st_size > MAX_URDF_BYTES:
            raise ModelError(
                f"{path}: {path.stat().st_size / 1e6:.3g} MB is too large for a robot file "
                f"(limit {MAX_URDF_BYTES / 1e6:g} MB)"
            )
        path = path.resolve()
        if is_xacro(path):
            urdf = expand_xacro(path, xacro_args, package_paths)
            return RobotSource(urdf, xacro_name(path), "urdf", origin=path)
        _no_xacro_options(path, xacro_args, package_paths)
        fmt = "mjcf" if is_mjcf(path) else "urdf"
        return RobotSource(path, path.stem, fmt, origin=path)
    _no_xacro_options(text, xacro_args, package_paths)
    bundled = bundled_robots()
    if text in bundled:
        return RobotSource(bundled[text], text)
    from example_robot_data.robots_loader import ROBOTS, getModelPath

    if text in ROBOTS:
        cls = ROBOTS[text]
        if not cls.urdf_filename:
            raise ModelError(f"robot '{text}': example-robot-data ships it as SDF only")
        rel = join(cls.path, cls.urdf_subpath, cls.urdf_filename)
        root = getModelPath(rel)
        urdf = Path(join(root, rel)).resolve()
        srdf = (
            Path(join(root, cls.path, cls.srdf_subpath, cls.srdf_filename))
            if cls.srdf_filename
            else None
        )
        return RobotSource(
            urdf,
            text,
            srdf=srdf,
            posture=cls.ref_posture,
            free_flyer=bool(cls.free_flyer),
        )
    known = sorted(bundled) + list(zoo_robots())
    raise ModelError(
        f"unknown robot '{text}': not a robot file (URDF, xacro, MJCF), a bundled robot or an "
        f"example-robot-data name (try: {', '.join(known)})"
    )


def bundled_robots() -> dict[str, Path]:
    """Robots shipped under the project's ``robots/`` directory: name → URDF path."""
    root = bundled_root()
    if root is None:
        return {}
    return {p.parent.name: p for p in sorted(root.glob("*/*.urdf")) if p.stem == p.parent.name}


def zoo_robots() -> tuple[str, ...]:
    """example-robot-data names offered as fixed-base arms."""
    from example_robot_data.robots_loader import ROBOTS

    return tuple(name for name in ZOO_ARMS if name in ROBOTS)


def urdf_path(
    source: str | Path,
    xacro_args: Mapping[str, str] | None = None,
    package_paths: Iterable[str | Path] | None = None,
) -> Path:
    """The description file ``source`` names (a URDF, a xacro file's expanded URDF, or an
    MJCF): what :func:`load_robot` reads, resolved without loading it (sweeps hash it to
    notice an edited robot). Raises :class:`ModelError` as :func:`resolve_source`."""
    return resolve_source(source, xacro_args, package_paths).path


def _no_xacro_options(source, xacro_args, package_paths) -> None:
    """Refuse a xacro file's options for another source (they would be ignored silently)."""
    given = [
        option
        for option, value in (("--xacro-arg", xacro_args), ("--package-path", package_paths))
        if value
    ]
    if given:
        raise ModelError(
            f"{source}: {' and '.join(given)} apply to xacro files (*.xacro) only; this is not one"
        )


def bundled_root() -> Path | None:
    """The ``robots/`` directory of the bundled robots (beside the package or in the
    repository), or None."""
    for parent in Path(__file__).resolve().parents:
        cand = parent / "robots"
        if (cand / "two_link").is_dir():
            return cand
    return None
