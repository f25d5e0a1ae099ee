"""A result directory on disk: atomic replacement, the manifest, JSON-able values.

:meth:`~rledctl.sim.results.SimResult.save` writes into a temporary sibling directory that
:func:`_replace_dir` renames into place, with ``manifest.json`` (every file's size and
SHA-256, a run id) written last; :func:`_check_manifest` refuses an interrupted or mixed
directory on load and :func:`check_writable_result_dir` checks a destination before a run.
:func:`jsonable` is rledctl's one converter to JSON types.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from rledctl.errors import ConfigError

__all__ = ["MANIFEST", "MANIFEST_FORMAT", "check_writable_result_dir", "jsonable"]

#: The file :meth:`SimResult.save` writes last: every file of the result, its size and hash.
MANIFEST = "manifest.json"
MANIFEST_FORMAT = "rledctl-result-1"
#: Extensions of files a result directory holds; one the manifest does not list is a mix.
_RESULT_SUFFIXES = (".npz", ".json", ".csv", ".png")


def check_writable_result_dir(directory: str | Path, force: bool = False) -> Path:
    """Check, before a run, that a result can be saved to ``directory``; return it.

    The directory must not exist, or be empty, or (with ``force``) be a saved result (it
    is replaced by the next :meth:`SimResult.save`); its nearest existing ancestor must be
    a writable directory. Raises :class:`ConfigError` with one line saying which and what to do.
    """
    out = Path(directory)
    empty_dir = out.is_dir() and not out.is_symlink() and not any(out.iterdir())
    if (out.exists() or out.is_symlink()) and not empty_dir:
        if not force:
            what = "a saved result" if (out / MANIFEST).is_file() else "it exists"
            raise ConfigError(
                f"{out}: {what}; not overwritten (pass --force to replace it, or choose "
                "another --out)"
            )
        _check_replaceable(out)
    parent = out.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f"{out}: cannot write the result: {parent} is not a directory")
    try:  # a real probe: permissions, read-only file systems, /proc, ... (os.access is not)
        os.rmdir(tempfile.mkdtemp(prefix=".rledctl-probe-", dir=parent))
    except OSError as exc:
        raise ConfigError(
            f"{out}: cannot write the result: {parent}: {exc.strerror or exc}"
        ) from None
    return out


# --- helpers -------------------------------------------------------------------------------


def _check_replaceable(out: Path) -> None:
    """``out`` may be replaced by a save: absent, empty, or a result directory."""
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise ConfigError(f"{out}: exists and is not a directory; a result is not written over it")
    if out.is_dir() and any(out.iterdir()) and not (out / MANIFEST).is_file():
        if not (out / "results.npz").is_file():  # a result from before manifests is replaced
            raise ConfigError(
                f"{out}: a non-empty directory that is not a saved result; not replaced "
                "(choose another output directory)"
            )


def _replace_dir(tmp: Path, out: Path, run_id: str) -> None:
    """Rename the complete ``tmp`` to ``out``; an old ``out`` is moved aside, then deleted."""
    old = None
    if out.exists():
        old = out.parent / f".{out.name}.old-{run_id}"
        os.rename(out, old)
    try:
        os.rename(tmp, out)
    except BaseException:
        if old is not None:  # put the old result back
            os.rename(old, out)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _check_manifest(src: Path) -> str:
    """Check ``src`` against its manifest (complete, one run); return the run id."""
    path = src / MANIFEST
    if not path.is_file():
        raise ConfigError(
            f"{src}: no {MANIFEST}: an incomplete save (interrupted) or not written by "
            "SimResult.save; rerun the simulation"
        )
    try:
        manifest = json.loads(path.read_text())
        files, run_id = manifest["files"], str(manifest["run_id"])
        assert isinstance(files, dict)
    except (json.JSONDecodeError, KeyError, TypeError, AssertionError):
        raise ConfigError(f"{path}: not a result manifest") from None
    for name, expected in files.items():
        f = src / name
        if not f.is_file():
            raise ConfigError(f"{src}: incomplete result: {name} (listed in {MANIFEST}) is missing")
        if not isinstance(expected, dict) or _digest(f) != {
            "size": expected.get("size"),
            "sha256": expected.get("sha256"),
        }:
            raise ConfigError(
                f"{src}: {name} is not the file of this run (size or SHA-256 differs from "
                f"{MANIFEST}): a mixed or modified directory"
            )
    stray = sorted(
        p.name
        for p in src.iterdir()
        if p.is_file()
        and p.suffix in _RESULT_SUFFIXES
        and p.name not in files
        and p.name != MANIFEST
    )
    if stray:
        raise ConfigError(
            f"{src}: {stray[0]} is not part of the saved run (not in {MANIFEST}): a mixed directory"
        )
    return run_id


def _digest(path: Path) -> dict[str, Any]:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return {"size": path.stat().st_size, "sha256": h.hexdigest()}


def _write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(_jsonable(obj), indent=2) + "\n")


def jsonable(obj: Any) -> Any:
    """Recursively turn numpy scalars/arrays, paths and complex numbers into JSON types.

    NaN and ±inf become None (JSON has neither); a complex number becomes [real, imag].
    The one converter of rledctl (results, the CLI's ``--json``, ``rledctl check``).
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, (complex, np.complexfloating)):
        return [jsonable(obj.real), jsonable(obj.imag)]
    if isinstance(obj, Path):
        return str(obj)
    return obj


_jsonable = jsonable
