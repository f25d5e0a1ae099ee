"""What a sweep's rerun skips: the resume key of a point (its resolved scenario, the
backend, rledctl's version and the content of every file it reads: :func:`point_inputs`),
the stored runs of ``runs.jsonl`` and why a point runs again."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rledctl.cache import LRUCache, memo_table
from rledctl.errors import RledError
from rledctl.model.sources import is_file_source, urdf_path
from rledctl.sim.scenario import Scenario
from rledctl.sim.scenario_build import robot_file_options
from rledctl.sim.scenario_spec import RobotSpec

__all__ = [
    "point_inputs",
    "end_with_newline",
    "rerun_reasons",
    "identity",
    "read_runs",
]


#: String values of a scenario with these suffixes that name an existing file are inputs.
_INPUT_SUFFIXES = (
    ".urdf",
    ".xacro",
    ".yaml",
    ".yml",
    ".csv",
    ".py",
    ".json",
    ".xml",
    ".srdf",
    ".txt",
)


def point_inputs(scenario: Scenario) -> dict[str, str]:
    """What a run of ``scenario`` depends on besides its settings: file → content hash.

    The robot's description file (a URDF, MJCF or a xacro file's expansion — a path, bundled
    or zoo name), the actuator file, a ``csv``
    trajectory's file, a controller plugin file (or the file of a plugin module), and any
    other string of the scenario that names an existing file with a suffix of
    :data:`_INPUT_SUFFIXES`; plus ``"rledctl"`` → its version. A file that is missing is
    ``"missing"`` (the run itself will say so). Meshes are not inputs (dynamics need none).
    Hashes are cached per (path, size, mtime) for the process.
    """
    from rledctl import __version__

    spec, base = scenario.spec, scenario.base_dir
    files: set[Path] = set()
    robot = RobotSpec(source=spec.robot) if isinstance(spec.robot, str) else spec.robot
    source = robot.source
    if is_file_source(source) and not Path(source).is_absolute():
        source = str(base / source)
    try:
        xacro_args, package_paths = robot_file_options(robot, base)
        files.add(urdf_path(source, dict(xacro_args), package_paths))  # a xacro: its expansion
    except RledError:
        files.add(Path(source))
    files.add(base / spec.actuators)
    traj = spec.trajectory
    if isinstance(traj, dict) and traj.get("type") == "csv" and isinstance(traj.get("path"), str):
        files.add(base / traj["path"])
    plugin = getattr(spec.controller, "plugin", None)
    if isinstance(plugin, str) and plugin:
        if plugin.endswith(".py") or "/" in plugin:
            files.add(base / plugin)
        else:
            origin = _module_file(plugin)
            if origin is not None:
                files.add(origin)
    for text in _strings(spec.model_dump()):
        if text.endswith(_INPUT_SUFFIXES):
            cand = Path(text) if Path(text).is_absolute() else base / text
            if cand.is_file():
                files.add(cand)
    out = {"rledctl": __version__}
    for f in sorted({Path(os.path.abspath(f)) for f in files}):
        out[str(f)] = _file_hash(f)
    return out


def end_with_newline(path: Path) -> None:
    if path.is_file() and path.stat().st_size:
        with open(path, "rb+") as fh:
            fh.seek(-1, os.SEEK_END)
            if fh.read(1) != b"\n":
                fh.write(b"\n")


def rerun_reasons(keyed: list, done: dict[str, dict]) -> dict[str, int]:
    """Why points finished before are run again: reason → count.

    A stored row of the same point (identity) under another key had other inputs: the
    files whose hash changed (or rledctl's version) are the reason; a row stored before
    inputs were hashed (its key is the identity) counts as such.
    """
    latest: dict[str, dict] = {}
    for row in done.values():
        if "_point" in row and row.get("status") != "error":
            latest[row["_point"]] = row
    reasons: dict[str, int] = {}
    for key, ident, inputs in keyed:
        if key in done:
            continue
        old = latest.get(ident)
        if old is not None:
            before = old.get("_inputs") or {}
            changed = sorted(n for n in {*before, *inputs} if before.get(n) != inputs.get(n))
            names = [
                f"rledctl {before.get(n)} → {inputs.get(n)}" if n == "rledctl" else Path(n).name
                for n in changed
            ]
            reason = "changed: " + ", ".join(names) if names else "inputs changed"
        elif ident in done and done[ident].get("status") != "error":
            reason = "stored before input files were hashed"
        else:
            continue
        reasons[reason] = reasons.get(reason, 0) + 1
    return reasons


def identity(scenario: Scenario, backend: str) -> str:
    spec = scenario.spec.model_dump(mode="json")
    blob = json.dumps({"scenario": spec, "backend": backend}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


#: Content hashes of the files a sweep's points read, by (path, size, mtime).
_HASHES: LRUCache[str] = memo_table("studies.sweep.file_hashes", 4096)


def _file_hash(path: Path) -> str:
    try:
        st = path.stat()
    except OSError:
        return "missing"
    memo = (str(path), st.st_size, st.st_mtime_ns)
    hit = _HASHES.get(memo)
    if hit is None:
        h = hashlib.sha256()
        try:
            with path.open("rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    h.update(block)
        except OSError:
            return "unreadable"
        hit = _HASHES.put(memo, h.hexdigest()[:16])
    return hit


def _module_file(name: str) -> Path | None:
    import importlib.util

    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None
    return Path(spec.origin) if spec is not None and spec.origin else None


def _strings(obj: Any) -> Iterator[str]:
    """Every string of a nested value (numbers skipped without a call each: a point's gains
    hold Π's bounds, hundreds of numbers)."""
    if isinstance(obj, str):
        yield obj
        return
    values = obj.values() if isinstance(obj, dict) else obj
    if isinstance(obj, (dict, list, tuple)):
        for v in values:
            if isinstance(v, str):
                yield v
            elif isinstance(v, (dict, list, tuple)):
                yield from _strings(v)


def read_runs(path: Path) -> dict[str, dict]:
    """key → row of runs.jsonl (a line cut by an interrupted write is ignored)."""
    rows: dict[str, dict] = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(row, dict) and "key" in row and "status" in row:
                rows[row["key"]] = row
    return rows
