"""xacro → URDF without ROS: the PyPI ``xacro`` package, with packages found on disk.

:func:`expand_xacro` runs xacro (macros, properties, ``${...}`` math, ``xacro:arg`` with
the caller's ``name:=value`` arguments, ``xacro:include``, ``xacro:if``) on a
``*.urdf.xacro`` file. ``$(find PKG)`` — which xacro asks ROS's package index for — is
answered by :func:`rledctl.model.packages.find_package` (the ``--package-path``
directories, then the including file's ancestors and their subdirectories). Mesh filenames
of the result (``package://PKG/...``, relative paths) are rewritten to absolute paths where
the file exists, so the expanded URDF reads the same from wherever it is stored.

The expansion is written to ``<cache>/xacro/<sha>/<name>.urdf`` (:func:`rledctl.cache.cache_dir`),
``<sha>`` the first 16 hex digits of the SHA-256 of the expanded text: the same inputs give
the same path (so a sweep's resume keys, which hash the URDF, stay stable), edited inputs a
new one; nothing is reused without expanding again, so the cache cannot be stale.
An expansion reused is marked used, and the cache stays under its bound, least recently used
out (:mod:`rledctl.cache`); ``rledctl cache clear`` removes the expansions
(:func:`clear_expansions`).

Errors are one :class:`~rledctl.errors.ModelError` line naming the xacro file: malformed
XML, an ``xacro:arg`` with no value, a package that cannot be found, a missing include, or
what xacro itself says.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import tempfile
import threading
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from pathlib import Path

from rledctl.cache import cache_dir, clear, stored, used
from rledctl.errors import ModelError
from rledctl.formats import one_line
from rledctl.model.packages import find_package, resolve_package_uri

__all__ = ["clear_expansions", "expand_xacro", "expansions", "is_xacro", "xacro_name"]

_LOCK = threading.Lock()  # xacro keeps its state (file stack, arguments) in module globals


def is_xacro(path: str | Path) -> bool:
    """True for a file named ``*.xacro`` (``arm.urdf.xacro``, ``arm.xacro``)."""
    return str(path).endswith(".xacro")


def xacro_name(path: str | Path) -> str:
    """The robot's name from its xacro file: ``arm.urdf.xacro`` → ``arm``."""
    name = Path(path).name.removesuffix(".xacro")
    return name.removesuffix(".urdf") or name


def expand_xacro(
    path: str | Path,
    xacro_args: Mapping[str, str] | None = None,
    package_paths: Iterable[str | Path] | None = None,
) -> Path:
    """Expand the xacro file ``path`` into a URDF file in the cache and return its path.

    Args:
        path: the ``*.xacro`` file.
        xacro_args: values of its ``xacro:arg``s, name → value (``--xacro-arg name:=value``);
            arguments not given take their defaults.
        package_paths: directories searched first for ``$(find PKG)`` and ``package://``.

    Raises:
        ModelError: one line naming the file: not found, malformed XML, an argument with
            no value, an unknown package, a missing include, or xacro's own message.
    """
    path = Path(path).expanduser()
    if not path.is_file():
        raise ModelError(f"{path}: xacro file not found")
    path = path.resolve()
    args = {str(k): str(v) for k, v in (xacro_args or {}).items()}
    roots = tuple(Path(p).expanduser().resolve() for p in package_paths or ())
    for root in roots:
        if not root.is_dir():
            raise ModelError(f"{path}: --package-path {root}: not a directory")
    text = _run_xacro(path, args, roots)
    text = _absolute_meshes(path, text, roots)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    out = cache_dir() / "xacro" / digest / f"{xacro_name(path)}.urdf"
    if out.is_file():
        return used(out)
    _write_atomic(out, text)
    stored(out)
    return out


def expansions() -> list[Path]:
    """The expanded URDFs in the cache."""
    root = cache_dir() / "xacro"
    return sorted(root.glob("*/*.urdf")) if root.is_dir() else []


def clear_expansions() -> int:
    """Remove every expanded URDF from the cache; return how many files were removed."""
    return clear("xacro")


class _PackageNotFound(Exception):
    def __init__(self, name: str, where: str):
        super().__init__(name)
        self.name, self.where = name, where


def _run_xacro(path: Path, args: dict[str, str], roots: tuple[Path, ...]) -> str:
    """The expanded XML text; xacro's warnings become one Python warning."""
    import xml.parsers.expat

    import xacro
    from xacro import substitution_args

    def find(pkg: str) -> str:
        where = xacro.filestack[-1] if xacro.filestack and xacro.filestack[-1] else path
        found = find_package(pkg, where, roots)
        if found is None:
            raise _PackageNotFound(pkg, str(where))
        return str(found)

    said = io.StringIO()
    with _LOCK, contextlib.redirect_stderr(said):
        saved = substitution_args._eval_find, substitution_args._eval_dict["find"]
        substitution_args._eval_find = substitution_args._eval_dict["find"] = find
        try:
            doc = xacro.process_file(str(path), mappings=dict(args))
            text = doc.toxml()
        except xml.parsers.expat.ExpatError as exc:
            current = xacro.filestack[-1] if xacro.filestack else path
            raise ModelError(f"{_shown(current, path)}: malformed XML: {exc}") from None
        except Exception as exc:  # xacro wraps what went wrong in XacroException
            raise ModelError(_explain(path, exc, xacro.filestack)) from None
        finally:
            substitution_args._eval_find, substitution_args._eval_dict["find"] = saved
            xacro.substitution_args_context["arg"] = {}
    lines = [line.strip() for line in said.getvalue().splitlines() if line.strip()]
    if lines:
        warnings.warn(f"{path}: xacro: {'; '.join(lines)[:300]}", UserWarning, stacklevel=4)
    return text


def _explain(path: Path, exc: BaseException, filestack) -> str:
    """One line for a failed expansion, naming the file and what to do."""
    from xacro.substitution_args import ArgException

    chain, e = [], exc
    while e is not None and len(chain) < 8:
        chain.append(e)
        e = getattr(e, "exc", None) or e.__cause__ or e.__context__
    current = filestack[-1] if filestack and filestack[-1] else path
    where = _shown(current, path)
    for e in chain:
        if isinstance(e, _PackageNotFound):
            return (
                f"{where}: $(find {e.name}): no package '{e.name}' among the ancestors of "
                f"{e.where} or the --package-path directories (give --package-path DIR, the "
                f"directory holding {e.name} or its workspace; robot: {{package_paths: [DIR]}} "
                "in a scenario)"
            )
        if isinstance(e, ArgException):
            name = str(e)
            return (
                f"{where}: xacro argument '{name}' has no value and no default (give "
                f"--xacro-arg {name}:=VALUE; robot: {{xacro_args: {{{name}: VALUE}}}} in a "
                "scenario)"
            )
        if isinstance(e, OSError) and e.filename:
            return f"{where}: xacro cannot read {e.filename}: {e.strerror}"
    said = one_line(str(exc))
    if "xacro:arg" in said and "default" in said:
        said += " (give every <xacro:arg> a default=...; --xacro-arg NAME:=VALUE overrides it)"
    return f"{where}: xacro: {said}"


def _shown(current, path: Path) -> str:
    """``path``, or ``path (in included.xacro)`` when the error is in an included file."""
    current = Path(str(current))
    return str(path) if current.resolve() == path else f"{path} (in {current})"


def _absolute_meshes(path: Path, text: str, roots: tuple[Path, ...]) -> str:
    """``text`` with every resolvable mesh filename an absolute path; a <robot> root."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:  # pragma: no cover - xacro wrote it from a DOM
        raise ModelError(f"{path}: the xacro expansion is not XML: {exc}") from None
    if root.tag != "robot":
        raise ModelError(
            f"{path}: the xacro expansion's root element is <{root.tag}>, expected <robot>"
        )
    for mesh in root.iter("mesh"):
        name = mesh.get("filename")
        if not name:
            continue
        found = resolve_package_uri(name, path, roots)
        if found is not None:
            mesh.set("filename", str(found))
    head = f"<!-- expanded from {path} by rledctl (xacro) -->\n"
    return head + ET.tostring(root, encoding="unicode") + "\n"


def _write_atomic(out: Path, text: str) -> None:
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out.parent, suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, out)  # concurrent writers of the same text do not clash
    except OSError as exc:
        raise ModelError(
            f"{out.parent}: cannot write the xacro expansion: {exc.strerror} (set "
            "RLEDCTL_CACHE_DIR to a writable directory)"
        ) from None
