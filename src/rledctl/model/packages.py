"""ROS package names without ROS: where ``$(find PKG)`` and ``package://PKG/...`` point.

A robot description names files by package (xacro's ``$(find PKG)``, URDF meshes'
``package://PKG/path``). With no ROS installation to ask, :func:`find_package` looks for the
package where a checkout keeps it: a directory is package PKG when it is named PKG or holds
a ``package.xml`` whose ``<name>`` is PKG (both: installed data packages are not always
consistent, e.g. example-robot-data's directory and URIs say ``example-robot-data``, its
package.xml ``example_robot_data``).
The search order:

1. each directory of ``package_paths`` (``--package-path DIR``): DIR itself, then its
   subdirectories down to :data:`SEARCH_DEPTH` levels (a workspace's ``src/`` holds its
   packages one or two levels down), hidden directories skipped;
2. the ancestors of the describing file, nearest first: the ancestor itself, then its
   direct subdirectories (a sibling package in the same workspace).

:func:`resolve_package_uri` turns a mesh filename into a file path the same way.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

__all__ = [
    "SEARCH_DEPTH",
    "find_package",
    "package_name",
    "package_uri_resolver",
    "resolve_package_uri",
]

#: How many directory levels below a ``--package-path`` directory are searched.
SEARCH_DEPTH = 3


def find_package(
    name: str, start: str | Path, package_paths: Iterable[str | Path] = ()
) -> Path | None:
    """The directory of ROS package ``name`` (module docstring's rule), or None.

    Args:
        name: the package name, as in ``$(find name)``.
        start: the file naming the package (its ancestors are searched).
        package_paths: directories given with ``--package-path``, searched first.
    """
    return next(_package_candidates(name, start, package_paths), None)


def package_name(directory: str | Path) -> str | None:
    """The ``<name>`` of ``directory/package.xml``, or None (no file, or no name in it)."""
    manifest = Path(directory) / "package.xml"
    if not manifest.is_file():
        return None
    try:
        element = ET.parse(manifest).getroot().find("name")
    except (ET.ParseError, OSError):
        return None
    return element.text.strip() if element is not None and element.text else None


def resolve_package_uri(
    filename: str, base_file: str | Path, package_paths: Iterable[str | Path] = ()
) -> Path | None:
    """The file a description's ``filename`` names, or None when it cannot be found.

    ``package://PKG/rest``: ``rest`` inside :func:`find_package`'s PKG; ``file://`` and
    absolute paths as they are; anything else relative to ``base_file``'s directory.
    """
    if filename.startswith("package://"):
        pkg, _, rest = filename[len("package://") :].partition("/")
        # a package is not always unique under the ancestors (a directory named PKG and a
        # package.xml naming it): the first that holds the file wins
        for directory in _package_candidates(pkg, base_file, package_paths):
            if (directory / rest).is_file():
                return directory / rest
        return None
    if filename.startswith("file://"):
        cand = Path(filename[len("file://") :])
    else:
        cand = Path(filename)
        if not cand.is_absolute():
            cand = Path(base_file).resolve().parent / cand
    return cand if cand.is_file() else None


def package_uri_resolver(
    base_file: str | Path, package_paths: Iterable[str | Path] = ()
) -> Callable[[str], Path | None]:
    """:func:`resolve_package_uri` for the many ``filename`` s of one description file: each
    package's candidate directories are searched for once and remembered (in the order
    found, as far as a lookup needed), so a URDF's 14 meshes of one package scan the
    directories once, not 14 times (the answers are :func:`resolve_package_uri`'s)."""
    paths = tuple(package_paths)
    found: dict[str, tuple[list[Path], Iterator[Path]]] = {}

    def candidates(pkg: str) -> Iterator[Path]:
        if pkg not in found:
            found[pkg] = ([], _package_candidates(pkg, base_file, paths))
        seen, rest = found[pkg]
        yield from list(seen)
        for directory in rest:
            seen.append(directory)
            yield directory

    def resolve(filename: str) -> Path | None:
        if filename.startswith("package://"):
            pkg, _, rest = filename[len("package://") :].partition("/")
            for directory in candidates(pkg):
                if (directory / rest).is_file():
                    return directory / rest
            return None
        return resolve_package_uri(filename, base_file, paths)

    return resolve


def _package_candidates(
    name: str, start: str | Path, package_paths: Iterable[str | Path]
) -> Iterator[Path]:
    for root in package_paths:
        for cand in _walk(Path(root).expanduser().resolve(), SEARCH_DEPTH):
            if _is_package(cand, name):
                yield cand
    for ancestor in Path(start).resolve().parents:
        if _is_package(ancestor, name):
            yield ancestor
        for child in _subdirectories(ancestor):
            if _is_package(child, name):
                yield child


def _is_package(directory: Path, name: str) -> bool:
    return directory.name == name or package_name(directory) == name


def _subdirectories(directory: Path) -> list[Path]:
    try:
        return sorted(
            Path(e.path) for e in os.scandir(directory) if e.is_dir() and not e.name.startswith(".")
        )
    except OSError:
        return []


def _walk(root: Path, depth: int) -> Iterator[Path]:
    """``root`` and its subdirectories, breadth first, down to ``depth`` levels."""
    level = [root] if root.is_dir() else []
    for _ in range(depth + 1):
        yield from level
        level = [child for d in level for child in _subdirectories(d)]
