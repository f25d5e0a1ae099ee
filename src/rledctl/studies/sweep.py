"""Gain-tuning and robustness sweeps on Dask: a sweep YAML → one run per point → a table.

The paper (section III, last paragraph) leaves the gains to "iterative simulations" and a
trade-off between the response and the control effort; a sweep is that iteration::

    name: paper_gain_grid
    base: ../two_link_paper.yaml        # the scenario, relative to this file
    sampling: grid                      # grid | random | lhs (Latin hypercube)
    samples: 20                         # random / lhs: number of sampled points
    seed: 0
    duration: 5.0                       # optional override of simulation.duration [s]
    backend: python
    axes:                               # dotted paths into the scenario's sections
      controller.gains.kappa: [4, 8, 12]              # a list: grid values / categories
      controller.gains.gamma_sq: {low: 10, high: 60}  # a range (log: true, integer: true;
      plant.payload.mass: {low: 0.0, high: 0.5}       #   grid: num: k values low … high)
      controller.name: [hybrid, su1995]
    cross: [controller.name]            # random / lhs: list axes crossed with the samples
    fixed: {simulation.log_every: 10}   # applied to every point
    uncertainty: from_scenario          # optional: the base's declared set as further axes

With ``uncertainty: from_scenario`` the base scenario's ``uncertainty:`` section
(:mod:`rledctl.sim.uncertainty`) adds one ``{low, high}`` axis per uncertain number and its
sensors as fixed values (:func:`~rledctl.sim.uncertainty.sweep_axes`; the file's own axes and
fixed values win), sampled by Latin hypercube with the section's ``samples`` and ``seed``
unless the file gives them; ``axes`` may then be left out. A base with ``gains: auto`` is
designed once, for its declared set, and every point runs that one design (unless the
file's axes or fixed values set what the design reads: the controller, the trajectory, Ts).

Paths: ``controller.gains.eta1`` … ``eta3`` set one entry of η, ``epsilon`` is the
boundary layer ε, ``name[i]`` sets entry i of a list; setting ``gamma`` drops the base's
``gamma_sq`` and back; ``plant.payload.mass`` ≤ 0 removes the payload; a computed-torque
point keeps only computed-torque gains (the other gain axes do not apply to it).

Grid points are the product of the axes in file order; random / LHS axes are drawn from
streams seeded by (seed, axis name), so a point set is fixed by the file. LHS splits each
range into ``samples`` equal strata with one draw in each, and spreads categories evenly.

:func:`run_sweep` runs each point as one Dask task (a ``LocalCluster`` of one-thread
worker processes, or a running scheduler) — or, on the compiled backend, points that differ
only in numbers (plant, gains, initial state) as ensembles of up to 32 per task (whole
vector lane groups, about four tasks per worker) in one generated function
(:func:`plan_tasks`, :mod:`rledctl.sim.ensemble`; local workers keep freed memory between
tasks, :data:`WORKER_ENVIRON`),
each still its own row and key —, appends each finished run to
``out_dir/runs.jsonl`` and writes ``results.csv``, ``results.parquet``, ``pareto.png`` and
``summary.json``. The resume key of a point hashes its resolved scenario, the backend,
rledctl's version and the content of every file the point reads (:func:`point_inputs`:
the URDF, the actuator file, a trajectory CSV, a controller plugin; meshes do not count), so
a rerun in the same ``out_dir`` skips exactly the finished points whose inputs are
unchanged, reruns the others and says why (:attr:`SweepTable.rerun`). A run that diverges
or raises is a row with ``status`` ``diverged`` / ``error`` and its ``cause``; the sweep
goes on. A task Dask itself loses (a worker died) is an ``error`` row too, not saved, so a
rerun retries it. While the sweep runs, everything Dask and the workers print goes to
``out_dir/sweep.log``, not to the terminal. A ``scheduler`` address is probed first (a
deadline of :data:`CONNECT_TIMEOUT` s and a check that the peer speaks Dask's protocol).

The module reads top to bottom: the resume keys' inputs (:func:`point_inputs`) and the
stored runs; the sweep file (:class:`Sweep`, :func:`load_sweep`, :func:`scenario_for_point`);
the Dask client, progress bar and log; which points run together as ensembles
(:func:`plan_tasks`); the table (:class:`SweepTable`), its non-dominated front, the robustness
summary and the files written from them (which also define *bounded* and *converged* runs);
then :func:`run_sweep`.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import itertools
import json
import math
import os
import re
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from rledctl.errors import ConfigError, DivergenceError, RledError
from rledctl.formats import format_value as fmt
from rledctl.formats import one_line
from rledctl.interrupt import deferred, received
from rledctl.memo import LRUCache
from rledctl.model.zoo import is_file_source, urdf_path
from rledctl.sim.scenario import Scenario, load_scenario
from rledctl.sim.scenario_build import robot_file_options
from rledctl.sim.scenario_spec import RobotSpec
from rledctl.yamlio import excerpt

__all__ = [
    "point_inputs",
    "SECTIONS",
    "Range",
    "Sweep",
    "SweepSpec",
    "load_sweep",
    "scenario_for_point",
    "CONNECT_TIMEOUT",
    "HANDSHAKE_QUIET",
    "check_scheduler",
    "MIN_MEMBERS",
    "TASKS_PER_WORKER",
    "WORKER_ENVIRON",
    "group_key",
    "members_per_task",
    "plan_tasks",
    "CONVERGED_RATIO",
    "CONVERGED_RMS",
    "PEAK_I",
    "PEAK_U",
    "RMS",
    "TIMING_COLUMNS",
    "SweepTable",
    "best_rows",
    "format_best",
    "format_robustness",
    "robustness_rows",
    "pareto_front",
    "summarize_robustness",
    "write_pareto_figure",
    "write_report",
    "run_sweep",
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


def _end_with_newline(path: Path) -> None:
    if path.is_file() and path.stat().st_size:
        with open(path, "rb+") as fh:
            fh.seek(-1, os.SEEK_END)
            if fh.read(1) != b"\n":
                fh.write(b"\n")


def _rerun_reasons(keyed: list, done: dict[str, dict]) -> dict[str, int]:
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


def _identity(scenario: Scenario, backend: str) -> str:
    spec = scenario.spec.model_dump(mode="json")
    blob = json.dumps({"scenario": spec, "backend": backend}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


#: Content hashes of the files a sweep's points read, by (path, size, mtime).
_HASHES: LRUCache[str] = LRUCache(4096)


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


def _read_runs(path: Path) -> dict[str, dict]:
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


SECTIONS = ("plant", "trajectory", "initial", "controller", "simulation", "measurement")


_ALIASES = {"eta1": "eta[0]", "eta2": "eta[1]", "eta3": "eta[2]", "epsilon": "boundary_layer"}


_CT_GAINS = {"Kp", "Kd", "current_bandwidth", "saturate_voltage"}


_FLOAT = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$")


_COMPONENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class Range(_Strict):
    """A continuous axis: uniform (or log-uniform) on [low, high]; ``num`` values on a grid."""

    low: float
    high: float
    log: bool = False
    integer: bool = False
    num: int | None = Field(default=None, ge=2)

    @model_validator(mode="after")
    def _ordered(self) -> Range:
        if not (math.isfinite(self.low) and math.isfinite(self.high)) or self.high < self.low:
            raise ValueError(f"need finite low ≤ high, got [{self.low}, {self.high}]")
        if self.log and self.low <= 0:
            raise ValueError(f"log: true needs low > 0, got {self.low}")
        return self

    def at(self, u: float) -> float | int:
        """The value at quantile u ∈ [0, 1) of the (log-)uniform distribution."""
        if self.integer and not self.log:
            lo, hi = math.ceil(self.low), math.floor(self.high)
            return int(min(hi, lo + math.floor(u * (hi - lo + 1))))
        if self.log:
            x = math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        else:
            x = self.low + u * (self.high - self.low)
        return int(round(x)) if self.integer else float(x)

    def grid(self) -> list[float | int]:
        """``num`` values from low to high (geometric if ``log``), deduplicated if integer."""
        f = np.geomspace if self.log else np.linspace
        values = [float(v) for v in f(self.low, self.high, self.num)]
        return list(dict.fromkeys(int(round(v)) for v in values)) if self.integer else values


class SweepSpec(_Strict):
    """The keys of a sweep file (axes are parsed separately for clearer errors)."""

    name: str
    base: str
    description: str | None = None
    sampling: Literal["grid", "random", "lhs"] = "grid"
    samples: int | None = Field(default=None, ge=1)
    seed: int = 0
    duration: float | None = Field(default=None, gt=0)
    backend: str = "python"
    axes: dict[str, Any] = {}
    cross: list[str] = []
    fixed: dict[str, Any] = {}
    uncertainty: Literal["from_scenario"] | None = None


@dataclass(frozen=True, eq=False)
class Sweep:
    """A validated sweep: its spec, its axes (path → values or :class:`Range`), its base."""

    spec: SweepSpec
    axes: dict[str, tuple | Range]
    base: Scenario
    path: Path | None = None

    @property
    def name(self) -> str:
        return self.spec.name

    def points(self) -> list[dict[str, Any]]:
        """Every point (axis path → value, in axis order); deterministic for the file."""
        names = list(self.axes)
        if self.spec.sampling == "grid":
            combos = itertools.product(*(_grid_values(self.axes[a]) for a in names))
            return [dict(zip(names, c, strict=True)) for c in combos]
        n, lhs = int(self.spec.samples or 0), self.spec.sampling == "lhs"
        drawn = {
            a: _draw(self.axes[a], n, _axis_rng(self.spec.seed, a), lhs)
            for a in names
            if a not in self.spec.cross
        }
        cross = list(self.spec.cross)
        points = []
        for combo in itertools.product(*(_grid_values(self.axes[a]) for a in cross)):
            fixed = dict(zip(cross, combo, strict=True))
            for i in range(n):
                p = {**fixed, **{a: v[i] for a, v in drawn.items()}}
                points.append({a: p[a] for a in names})
        return points

    def scenario(self, point: dict[str, Any]) -> Scenario:
        """The base scenario with ``fixed``, the point and the duration override applied."""
        return scenario_for_point(self.base, {**self.spec.fixed, **point}, self.spec.duration)

    def key(self, point: dict[str, Any]) -> str:
        """The resume key: a hash of :meth:`identity` and :func:`point_inputs` (file contents
        and rledctl's version), so an edited input file gives a new key."""
        return self._keyed(point)[0]

    def identity(self, point: dict[str, Any]) -> str:
        """Hash of the point's resolved scenario and backend alone (which point it is)."""
        return _identity(self.scenario(point), self.spec.backend)

    def _keyed(self, point: dict[str, Any]) -> tuple[str, str, dict[str, str]]:
        """(key, identity, inputs) of one point."""
        scenario = self.scenario(point)
        ident = _identity(scenario, self.spec.backend)
        inputs = point_inputs(scenario)
        blob = json.dumps({"point": ident, "inputs": inputs}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16], ident, inputs


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; one :class:`ConfigError` line naming file and key."""
    from rledctl.sim.scenario import read_yaml

    path = Path(path)
    data = read_yaml(path, "sweep file")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping (name, base, axes, ...)")
    spec = validate_spec(SweepSpec, data, str(path))
    if "axes" not in data and spec.uncertainty is None:
        raise ConfigError(f"{path}: axes: missing (or uncertainty: from_scenario)")
    spec.fixed = {k: _number(v) for k, v in spec.fixed.items()}
    try:
        base = load_scenario((path.parent / spec.base).resolve())
    except ConfigError as exc:
        raise ConfigError(f"{path}: base: {exc}") from None
    if spec.uncertainty == "from_scenario":
        spec = _declared_axes(spec, data, base, str(path))
        base = _designed_once(spec, base, str(path))
    return _checked(Sweep(spec, _parse_axes(spec, str(path)), base, path.resolve()))


#: Paths ``gains: auto`` designs from (besides the nominal model and the declared set): a
#: sweep over the declared set that sets one of them designs per point.
_DESIGN_PATHS = ("controller.", "trajectory.", "simulation.Ts", "uncertainty.")


def _designed_once(spec: SweepSpec, base: Scenario, where: str) -> Scenario:
    """``uncertainty: from_scenario`` with ``gains: auto``: the base with the gains designed
    once for its declared set (on the base as the sweep runs it: its plant, the sweep's
    duration), so every sampled plant meets one controller — a robustness study of one
    design, as ``rledctl tune --robust`` evaluates it (:mod:`rledctl.studies.robust`). A
    design per point reads the point's plant only through the true motor values δ of
    eq. (16) is taken over (the shipped Panda set: the same numbers, measured) and took
    ~0.25 s a Panda point (1000 points: 250 core·s, more than their simulation). Unchanged
    when the gains are explicit or an axis or fixed value sets what the design reads."""
    from rledctl.studies.scenario_file import is_auto, resolved_gains

    if not is_auto(base.spec.controller.gains):
        return base
    if any(p.startswith(_DESIGN_PATHS) for p in [*spec.axes, *spec.fixed]):
        return base
    design = base
    if spec.duration is not None:
        design = base.with_updates(simulation={"duration": float(spec.duration)})
    try:
        gains = resolved_gains(design)
    except RledError as exc:
        raise ConfigError(f"{where}: base: gains: auto: {exc}") from None
    return base.with_updates(controller={"name": base.spec.controller.name, "gains": gains})


def _declared_axes(spec: SweepSpec, data: dict, base: Scenario, where: str) -> SweepSpec:
    """``uncertainty: from_scenario``: the base scenario's declared set as axes and fixed values
    (:func:`rledctl.sim.uncertainty.sweep_axes`; the file's own axes and fixed win), sampled by
    Latin hypercube unless ``sampling`` says otherwise, ``samples`` and ``seed`` the section's
    unless given."""
    from rledctl.sim.uncertainty import DeclaredUncertainty, sweep_axes

    unc = DeclaredUncertainty.of(base)
    if unc is None:
        raise ConfigError(
            f"{where}: uncertainty: from_scenario, but the base scenario {spec.base} has no "
            "uncertainty section"
        )
    axes, fixed = sweep_axes(unc)
    if not axes:
        raise ConfigError(f"{where}: uncertainty: the base scenario's section declares no range")
    update: dict[str, Any] = {
        "axes": {**axes, **spec.axes},
        "fixed": {**fixed, **spec.fixed},
        "sampling": spec.sampling if "sampling" in data else "lhs",
        "samples": spec.samples if spec.samples is not None else unc.spec.samples,
        "seed": spec.seed if "seed" in data else unc.spec.seed,
    }
    if update["sampling"] == "grid":
        raise ConfigError(f"{where}: uncertainty: from_scenario samples the set (random or lhs)")
    return spec.model_copy(update=update)


def scenario_for_point(
    base: Scenario, point: dict[str, Any], duration: float | None = None
) -> Scenario:
    """``base`` with each dotted path of ``point`` set (see the module docstring)."""
    data = base.spec.model_dump()
    for path, value in point.items():
        _set_path(data, path, value)
    ctrl = data["controller"]
    if ctrl["name"] == "computed_torque":
        ctrl["gains"] = {k: v for k, v in ctrl["gains"].items() if k in _CT_GAINS}
    payload = data["plant"].get("payload")
    if isinstance(payload, dict) and (payload.get("mass") or 0) <= 0:
        data["plant"]["payload"] = None
    elif isinstance(payload, list):
        data["plant"]["payload"] = [p for p in payload if (p.get("mass") or 0) > 0] or None
    if duration is not None:
        data["simulation"]["duration"] = float(duration)
    touched = {p.split(".")[0] for p in point} | ({"simulation"} if duration else set())
    return base.with_updates(**{s: data[s] for s in touched | {"controller", "plant"}})


def _parse_axes(spec: SweepSpec, where: str) -> dict[str, tuple | Range]:
    axes: dict[str, tuple | Range] = {}
    for path, value in spec.axes.items():
        head = path.split(".")[0]
        parts = [_ALIASES.get(c, c) for c in path.split(".")]
        if head not in SECTIONS or len(parts) < 2 or not all(_COMPONENT.match(c) for c in parts):
            raise ConfigError(f"{where}: axes.{path}: not a dotted path into {', '.join(SECTIONS)}")
        if isinstance(value, list) and value:
            axes[path] = tuple(_number(v) for v in value)
        elif isinstance(value, dict):
            axes[path] = validate_spec(Range, value, where, prefix=f"axes.{path}")
        else:
            raise ConfigError(f"{where}: axes.{path}: a non-empty list or {{low, high}}")
        if isinstance(axes[path], Range) and axes[path].num is None:
            if spec.sampling == "grid" or path in spec.cross:
                raise ConfigError(f"{where}: axes.{path}: on a grid, give a list or num:")
    if not axes:
        raise ConfigError(f"{where}: axes: give at least one axis")
    for path in spec.cross:
        if path not in axes:
            raise ConfigError(f"{where}: cross: '{path}' is not an axis")
    if spec.sampling == "grid" and (spec.cross or spec.samples is not None):
        raise ConfigError(f"{where}: samples / cross: only for random or lhs sampling")
    if spec.sampling != "grid" and spec.samples is None:
        raise ConfigError(f"{where}: samples: missing (needed for {spec.sampling} sampling)")
    return axes


def _checked(sweep: Sweep) -> Sweep:
    """Apply every axis value alone to the base (scenario schema, controller, gains)."""
    from rledctl.control.gains import HybridGains
    from rledctl.control.registry import available_laws, load_plugin

    where = str(sweep.path)
    for path, axis in [("fixed", None), *sweep.axes.items()]:
        if axis is None:
            values = [None]
        else:
            values = axis if isinstance(axis, tuple) else (axis.at(0.0), axis.at(0.999999))
        for v in values:
            point = {} if axis is None else {path: v}
            try:
                gains = (sc := sweep.scenario(point)).spec.controller.gains
                name = sc.spec.controller.name
                if sc.spec.controller.plugin:
                    load_plugin(sc.spec.controller.plugin, sc.base_dir)
                laws = available_laws()
                if name not in laws:
                    raise ConfigError(f"unknown controller '{name}' ({', '.join(laws)})")
                if name in ("hybrid", "hybrid_fixed", "su1995") and isinstance(gains, dict):
                    if not gains.get("auto"):
                        hybrid = {k: g for k, g in gains.items() if k not in ("velocity", "auto")}
                        HybridGains.from_dict(hybrid)
            except ConfigError as exc:
                msg = str(exc).removeprefix(f"{sweep.base.where()}: ")
                shown = "" if axis is None else f" = {excerpt(v)}"
                raise ConfigError(f"{where}: {_axis_label(path)}{shown}: {msg}") from None
    return sweep


def _axis_label(path: str) -> str:
    return path if path == "fixed" else f"axes.{path}"


def _set_path(data: dict, path: str, value: Any) -> None:
    parts = [_ALIASES.get(c, c) for c in path.split(".")]
    node: Any = data
    for depth, part in enumerate(parts):
        m = _COMPONENT.match(part)
        if m is None:
            raise ConfigError(f"{path}: '{part}' is not a key or key[index]")
        name, index, last = m.group(1), m.group(2), depth == len(parts) - 1
        if not isinstance(node, dict):
            raise ConfigError(f"{path}: '{parts[depth - 1]}' is not a mapping")
        if last and name in ("gamma", "gamma_sq"):
            node.pop("gamma_sq" if name == "gamma" else "gamma", None)
        if index is None:
            if last:
                node[name] = value
            elif not isinstance(node.get(name), (dict, list)):
                node[name] = {}
            node = node[name]
            continue
        seq = node.get(name)
        if seq is None and name in ("eta", "delta_hat0"):
            from rledctl.control.gains import HybridGains

            seq = list(np.asarray(getattr(HybridGains(), name), float).tolist())
        if not isinstance(seq, list) or int(index) >= len(seq):
            raise ConfigError(f"{path}: '{name}' is not a list with an entry {index}")
        node[name] = seq = list(seq)
        if last:
            seq[int(index)] = value
        node = seq[int(index)]


def _number(value: Any) -> Any:
    """YAML 1.1 reads ``1.0e4`` as a string; such a string is the float it spells."""
    return float(value) if isinstance(value, str) and _FLOAT.match(value) else value


def _grid_values(axis: tuple | Range) -> list:
    return list(axis) if isinstance(axis, tuple) else axis.grid()


def _axis_rng(seed: int, name: str) -> np.random.Generator:
    return np.random.default_rng([seed, int(hashlib.sha256(name.encode()).hexdigest()[:8], 16)])


def _draw(axis: tuple | Range, n: int, rng: np.random.Generator, lhs: bool) -> list:
    """n values of one axis: LHS strata (one draw per 1/n of the range) or i.i.d."""
    if isinstance(axis, Range):
        u = (rng.permutation(n) + rng.random(n)) / n if lhs else rng.random(n)
        return [axis.at(float(x)) for x in u]
    idx = rng.permutation(np.arange(n) % len(axis)) if lhs else rng.integers(0, len(axis), n)
    return [axis[int(i)] for i in idx]


def validate_spec(model: type[BaseModel], data: dict, where: str, prefix: str = "") -> Any:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join([prefix] * bool(prefix) + [str(x) for x in err["loc"]]) or prefix
        kind = err["type"]
        msg = {"extra_forbidden": "unknown key", "missing": "missing"}.get(kind)
        msg = msg or f"{err['msg']} (got {excerpt(err.get('input'))})"
        raise ConfigError(f"{where}: {loc}: {msg}".replace("Value error, ", "")) from None


#: Seconds to connect to a ``--scheduler`` and see it answer as a Dask scheduler.
CONNECT_TIMEOUT = 10.0

#: Seconds of silence after connecting to a ``--scheduler`` (a Dask scheduler speaks at
#: once) before :func:`check_scheduler` asks the peer in HTTP whether it is a web server.
HANDSHAKE_QUIET = 2.0


def check_scheduler(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Check that ``address`` is a Dask scheduler answering within ``timeout`` seconds.

    For ``tcp://host:port`` (or ``host:port``): connect and wait for Dask's handshake (a
    scheduler speaks first). Raises :class:`ConfigError`: one line for another scheme
    (``tls://`` needs Dask's security objects, ``ws://``, ``ucx://`` their transports, and
    ``udp://`` is none of Dask's: pass a configured ``distributed.Client`` to
    :func:`run_sweep` instead), a refused or timed-out connection, an unknown host, or a
    peer that is not a Dask scheduler (an HTTP server such as the dashboard: the
    scheduler's port is usually 8786).
    """
    import socket

    scheme, _, rest = address.rpartition("://")
    if scheme not in ("", "tcp"):
        known = scheme in ("tls", "ws", "wss", "ucx", "inproc")
        why = (
            f"Dask's '{scheme}' transport needs its configuration (TLS certificates, ...)"
            if known
            else f"'{scheme}' is not a Dask transport"
        )
        raise ConfigError(
            f"--scheduler {address}: {why}; rledctl sweep connects to tcp://HOST:PORT "
            "(other transports: pass a configured distributed.Client to "
            "rledctl.studies.sweep.run_sweep)"
        )
    host, _, port_text = rest.rpartition(":")
    host = host.strip("[]")
    if not host or not port_text.isdigit():
        raise ConfigError(f"--scheduler {address}: expected tcp://HOST:PORT")
    deadline = time.monotonic() + timeout
    try:
        sock = socket.create_connection((host, int(port_text)), timeout=timeout)
    except TimeoutError:
        raise ConfigError(f"--scheduler {address}: no connection within {timeout:g} s") from None
    except OSError as exc:
        raise ConfigError(f"--scheduler {address}: cannot connect: {exc.strerror or exc}") from None
    try:
        greeting = _greeting(sock, deadline)
    except OSError as exc:
        raise ConfigError(
            f"--scheduler {address}: the connection failed: {exc.strerror or exc}"
        ) from None
    finally:
        sock.close()
    if greeting is None:
        raise ConfigError(
            f"--scheduler {address}: connected, but no Dask handshake within {timeout:g} s: "
            "not a Dask scheduler (the scheduler's port is usually 8786)"
        )
    if greeting.startswith(b"HTTP/"):
        raise ConfigError(
            f"--scheduler {address}: an HTTP server (the dashboard?), not a Dask scheduler "
            "(its port is usually 8786; the dashboard's 8787)"
        )
    if b"compression" not in greeting:
        said = greeting[:24].decode("ascii", "replace")
        said = "".join(c if c.isprintable() else "." for c in said)
        closed = " and closed the connection" if not greeting else ""
        raise ConfigError(f"--scheduler {address}: not a Dask scheduler (it said {said!r}{closed})")


def _greeting(sock: Any, deadline: float) -> bytes | None:
    """What the peer sends first (a Dask scheduler speaks at once); after
    :data:`HANDSHAKE_QUIET` s of silence, an HTTP request tells an HTTP server by its
    answer. None: silent until the deadline."""
    sock.settimeout(max(min(HANDSHAKE_QUIET, deadline - time.monotonic()), 0.05))
    try:
        return sock.recv(256)
    except TimeoutError:
        pass
    if time.monotonic() >= deadline:
        return None
    sock.sendall(b"GET / HTTP/1.0\r\n\r\n")
    sock.settimeout(max(deadline - time.monotonic(), 0.05))
    try:
        return sock.recv(256)
    except TimeoutError:
        return None


def _worker_count(client) -> int:
    try:
        return max(1, len(client.scheduler_info().get("workers", {})))
    except Exception:
        return 1


#: The environment of the local workers a sweep starts, over Dask's (its nanny's
#: ``pre-spawn-environ``): glibc's malloc keeps freed memory for the next task. Dask sets
#: ``MALLOC_TRIM_THRESHOLD_=65536``, which also fixes the mmap threshold at 128 KiB, so every
#: array a task frees goes back to the system and the next task faults its memory in afresh
#: — an ensemble task's member logs (Panda, 32 members of 5 s: ~320 MB) cost 0.4–0.7 s of a
#: 3 s task that way (measured; ~0.07 s reused). Arrays up to 32 MiB now come from the heap,
#: which keeps up to 1 GiB free: a worker's memory stays at its largest task's.
WORKER_ENVIRON = {"MALLOC_TRIM_THRESHOLD_": 1 << 30, "MALLOC_MMAP_THRESHOLD_": 1 << 25}


@contextlib.contextmanager
def _client(scheduler: Any, workers: int | None) -> Iterator[Any]:
    from distributed import Client, LocalCluster

    if isinstance(scheduler, Client):
        yield scheduler
    elif scheduler:
        with Client(scheduler) as client:
            yield client
    else:
        import multiprocessing

        n = workers or os.cpu_count() or 1
        started: list[Any] = []  # the cluster, even while its start-up is interrupted
        others = set(multiprocessing.active_children())  # not the cluster's: left alone

        class _Cluster(LocalCluster):
            def __init__(self, *args: Any, **kwargs: Any):
                started.append(self)
                super().__init__(*args, **kwargs)

        import dask

        environ = {**dask.config.get("distributed.nanny.pre-spawn-environ"), **WORKER_ENVIRON}
        try:
            with (
                dask.config.set({"distributed.nanny.pre-spawn-environ": environ}),
                _Cluster(
                    n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0"
                ) as cluster,
                Client(cluster) as client,
            ):
                try:
                    yield client
                except KeyboardInterrupt:
                    _stop_at_once(started, others)
                    raise
        except KeyboardInterrupt:  # in the start-up, or after the stop above
            _stop_at_once(started, others)
            raise


def _stop_at_once(clusters: list[Any], others: set) -> None:
    """Stop local Dask clusters now (Ctrl-C / SIGTERM): kill their worker processes (the
    children started since, not ``others``; a graceful close waits for the running tasks:
    seconds), then close each cluster with a short timeout (0.25 s); Dask's exit hook is
    told to leave them alone. Never raises."""
    import multiprocessing

    for cluster in clusters:
        cluster.shutdown_on_close = False  # distributed's atexit close_clusters skips it
    for child in set(multiprocessing.active_children()) - others:  # the nannies' workers
        with contextlib.suppress(Exception):
            child.kill()
    for cluster in clusters:
        if getattr(cluster, "status", None) is not None and cluster.status.name != "closed":
            with contextlib.suppress(BaseException):
                cluster.close(timeout=0.25)  # starting up, it would wait for its workers


class _Bar:
    """Rich progress over completed runs with ok / diverged / error counts (or nothing)."""

    def __init__(self, total: int, name: str, stream: Any):
        self.total, self.name, self.stream = total, name, stream
        self.enabled = bool(stream)
        self.counts = {"ok": 0, "diverged": 0, "error": 0}

    def __enter__(self) -> _Bar:
        if self.enabled:
            from rich.console import Console
            from rich.progress import Progress

            file = self.stream if hasattr(self.stream, "write") else None
            self.bar = Progress(console=Console(file=file, stderr=file is None))
            self.bar.start()
            self.task = self.bar.add_task(self.name, total=self.total)
        return self

    def advance(self, status: str) -> None:
        self.counts[status] = self.counts.get(status, 0) + 1
        if self.enabled:
            text = " ".join(f"{v} {k}" for k, v in self.counts.items())
            self.bar.update(self.task, advance=1, description=f"{self.name}: {text}")

    def __exit__(self, *exc: Any) -> None:
        if self.enabled:
            if exc[0] is not None and issubclass(exc[0], KeyboardInterrupt):
                self.bar.live.transient = True  # interrupted: the one line, not the bar
            self.bar.stop()


@contextlib.contextmanager
def _dask_output_to(log: Path) -> Iterator[Any]:
    """Send file descriptor 2 (Dask's logging, worker processes, tracebacks) to ``log``.

    Yields a text stream on the original stderr (for the progress bar). The worker
    processes started meanwhile inherit the redirection. ``log`` is appended to.
    """
    import sys

    try:
        saved = os.dup(2)
    except OSError:  # no fd 2: nothing to redirect
        yield sys.stderr
        return
    with open(log, "ab") as fh:
        fh.write(f"--- rledctl sweep {time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode())
        fh.flush()
        sys.stderr.flush()
        os.dup2(fh.fileno(), 2)
        terminal = os.fdopen(os.dup(saved), "w", encoding="utf-8", errors="replace")
        try:
            yield terminal
        except KeyboardInterrupt:
            if received() is not None:  # the command ends: Dask's loop thread, still
                _silence_dask()  # closing its connections, must not print on the terminal
            raise
        finally:
            with contextlib.suppress(Exception):
                sys.stderr.flush()
            terminal.close()
            os.dup2(saved, 2)
            os.close(saved)


def _silence_dask() -> None:
    """Disable the loggers of Dask, Tornado and asyncio and their children (a child logs
    through its parent's handlers even when the parent is disabled)."""
    import logging

    prefixes = ("distributed", "tornado", "asyncio")
    names = [*prefixes, *logging.root.manager.loggerDict]
    for name in names:
        if name.split(".")[0] in prefixes:
            logging.getLogger(name).disabled = True


#: Tasks per worker a group is split into (when its size allows).
TASKS_PER_WORKER = 4


#: Fewest points in one ensemble task (below it the build is not amortised).
MIN_MEMBERS = 8


#: Laws whose compiled code holds the true plant's inertias (never grouped across plants).
TRUE_PLANT_LAWS = frozenset({"computed_torque"})


#: Simulation settings that are numbers of p (the others fix the loop's structure).
_NUMERIC_SIMULATION = ("max_velocity", "max_current")


_NUMERIC_MEASUREMENT = ("current_noise_std", "seed", "linear_resolution")


def group_key(scenario: Any) -> str:
    """The scenario's structure as far as the file tells (module docstring), as JSON."""
    data = scenario.spec.model_dump(mode="json")
    data.pop("name", None)
    ctrl = data["controller"]
    if ctrl.get("name") not in TRUE_PLANT_LAWS:
        data["plant"] = _masked(data["plant"])
    if isinstance(ctrl.get("gains"), dict):
        ctrl["gains"] = _masked(ctrl["gains"])
    data["initial"] = _masked(data["initial"])
    for section, names in (
        ("simulation", _NUMERIC_SIMULATION),
        ("measurement", _NUMERIC_MEASUREMENT),
    ):
        for name in names:
            if name in data[section]:
                data[section][name] = _masked(data[section][name])
    return json.dumps(data, sort_keys=True)


def members_per_task(count: int, workers: int) -> int:
    """Points per ensemble task for a group of ``count`` on ``workers`` workers: about
    :data:`TASKS_PER_WORKER` tasks per worker (so the last tasks leave no worker idle for
    long), at least :data:`MIN_MEMBERS` (the build amortised) and at most
    :data:`~rledctl.sim.ensemble.MAX_MEMBERS` (the members' logs in memory), in whole
    vector lane groups (:func:`~rledctl.sim.ensemble.lane_width`: a task of 31 would leave
    a lane of its last group idle)."""
    from rledctl.sim.ensemble import MAX_MEMBERS, lane_width

    lanes = lane_width()[0]
    target = math.ceil(count / max(1, workers * TASKS_PER_WORKER))
    per = max(1, min(MAX_MEMBERS, max(MIN_MEMBERS, target), count))
    if per > lanes and MAX_MEMBERS % lanes == 0:
        per = min(MAX_MEMBERS, -(-per // lanes) * lanes)
    return per


def plan_tasks(
    scenarios: Mapping[str, Any], workers: int, backend: str = "compiled"
) -> list[list[str]]:
    """The Dask tasks of a sweep: lists of point keys, largest first.

    Args:
        scenarios: key → the point's :class:`~rledctl.sim.scenario.Scenario` (or an
            exception if it could not be resolved: that point runs alone and fails there).
        workers: workers the tasks are spread over.
        backend: only ``"compiled"`` points are grouped.

    A group (same :func:`group_key`) of two or more is split into tasks of
    :func:`members_per_task` points and one of the rest (run last: the smallest); every
    other point is a task of its own.
    """
    if backend != "compiled":
        return [[k] for k in scenarios]
    groups: dict[str, list[str]] = {}
    tasks: list[list[str]] = []
    for key, sc in scenarios.items():
        try:
            g = group_key(sc)
        except Exception:
            tasks.append([key])
            continue
        groups.setdefault(g, []).append(key)
    for keys in groups.values():
        per = members_per_task(len(keys), workers)
        tasks += [keys[a : a + per] for a in range(0, len(keys), per)]
    return sorted(tasks, key=len, reverse=True)


def _masked(value: Any) -> Any:
    """Every int or float (not bool) of a nested value replaced by ``"#"``."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        return "#"
    if isinstance(value, dict):
        return {k: _masked(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [
            "#" if isinstance(v, (int, float)) and not isinstance(v, bool) else _masked(v)
            for v in value
        ]
    return value


#: Converged: last-quarter RMS q̃ (max over joints) below this [rad] ...
CONVERGED_RMS = 1e-3


#: ... and first-second RMS q̃ / last-quarter RMS q̃ (both max over joints) at least this.
CONVERGED_RATIO = 5.0


#: Table columns of the trade-off: last-quarter RMS [rad], peak |u| [V], peak |I| [A].
RMS, PEAK_U, PEAK_I = "rms_last_quarter_max", "max_abs_u_overall", "max_abs_I_overall"


_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


@dataclass(eq=False)
class SweepTable:
    """One row per point in point order (a list of dicts; no pandas).

    Columns: ``key``, the axes, ``controller``, ``status`` (ok | diverged | error),
    ``cause``, ``t_end`` [s], ``rms_last_quarter_max`` / ``rms_first_second_max`` [rad]
    (max over joints), ``convergence_ratio`` (their ratio), every metric of
    :attr:`SimResult.metrics` flattened per joint (``rms_q_tilde_last_quarter_0``, ...),
    ``wall_time_s`` (the point's run, build included: its Dask task's wall time), or, for a
    point run in an ensemble task (:func:`plan_tasks`), ``ensemble_wall_time_s`` (that whole
    task's) and ``ensemble_points`` (the points it ran) instead — a point of an ensemble has
    no time of its own (:data:`TIMING_COLUMNS`). ``ran``: runs executed by this call;
    ``reused``: points whose run was already in runs.jsonl; ``rerun``: reason → number of
    points run again because an input file (or rledctl's version) changed since their
    stored run.
    """

    rows: list[dict[str, Any]]
    columns: list[str]
    axes: tuple[str, ...] = ()
    ran: int = 0
    reused: int = 0
    rerun: dict[str, int] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)

    def failures(self) -> dict[str, dict[str, int]]:
        """Rows that are not ``ok``: status (``diverged`` / ``error``) → cause → count.

        Causes that differ only in their numbers count together (shown by the first one
        met), cut to their first clause (before `` at t = `` and ``;``).
        """
        out: dict[str, dict[str, int]] = {}
        shown: dict[tuple[str, str], str] = {}
        for r in self.rows:
            if r.get("status") in ("diverged", "error"):
                cause = str(r.get("cause") or "no cause recorded").split(" at t = ")[0]
                cause = cause.split(";")[0].strip()[:160]
                group = (r["status"], _NUMBER.sub("#", cause))
                label = shown.setdefault(group, cause)
                causes = out.setdefault(r["status"], {})
                causes[label] = causes.get(label, 0) + 1
        return out

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.rows)

    def column(self, name: str) -> np.ndarray:
        """A column as a float array (None → NaN) if numeric, else an object array."""
        values = [r.get(name) for r in self.rows]
        if all(v is None or isinstance(v, (int, float)) for v in values):
            return np.array([np.nan if v is None else float(v) for v in values])
        return np.array(values, dtype=object)

    def write_csv(self, path: str | Path) -> Path:
        """All rows as CSV (empty cell for a missing value)."""
        with open(path, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=self.columns, restval="")
            writer.writeheader()
            for r in self.rows:
                writer.writerow({k: "" if v is None else v for k, v in r.items()})
        return Path(path)

    def write_parquet(self, path: str | Path) -> Path:
        """All rows as Parquet (pyarrow); a column of mixed types is stored as strings."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        arrays = {}
        for c in self.columns:
            values = [r.get(c) for r in self.rows]
            try:
                arrays[c] = pa.array(values)
            except (pa.ArrowInvalid, pa.ArrowTypeError):
                arrays[c] = pa.array([None if v is None else str(v) for v in values])
        pq.write_table(pa.table(arrays), path)
        return Path(path)


def write_report(table: SweepTable, out: Path, name: str) -> dict[str, Path]:
    """Write results.csv, results.parquet, pareto.png and summary.json; return their paths.

    ``summary.json``: the sweep's ``name``, point / ran / reused counts, ``rerun`` (why
    finished points ran again), ``failures`` (:meth:`SweepTable.failures`), status counts,
    the non-dominated runs (``best``) and :func:`summarize_robustness` (``robustness``).
    """
    files = {
        "csv": table.write_csv(out / "results.csv"),
        "parquet": table.write_parquet(out / "results.parquet"),
        "pareto": write_pareto_figure(table, out / "pareto.png"),
    }
    summary = {
        "sweep": name,
        "points": len(table),
        "ran": table.ran,
        "reused": table.reused,
        "rerun": table.rerun,
        "failures": table.failures(),
        "status": {
            s: sum(r["status"] == s for r in table.rows) for s in ("ok", "diverged", "error")
        },
        "best": [_best_entry(table, i) for i in pareto_front(table)],
        "robustness": summarize_robustness(table),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    files["summary"] = out / "summary.json"
    return files


def pareto_front(table: SweepTable, x: str = PEAK_U, y: str = RMS) -> list[int]:
    """Row indices of the non-dominated ``ok`` runs (minimise ``x`` and ``y``), sorted by y."""
    cand = [
        (float(r[y]), float(r[x]), i)
        for i, r in enumerate(table.rows)
        if r["status"] == "ok" and _finite(r.get(x)) and _finite(r.get(y))
    ]
    front, best_x = [], math.inf
    for _y, rx, i in sorted(cand):
        if rx < best_x:
            front.append(i)
            best_x = rx
    return front


def summarize_robustness(table: SweepTable, by: str = "controller") -> list[dict[str, Any]]:
    """Per value of ``by``: runs, status counts, bounded / converged shares, RMS and peaks.

    ``bounded``: status ok (finite, |q̇| and |I| within the scenario's limits to the end).
    ``converged``: bounded, last-quarter RMS q̃ (max over joints) < :data:`CONVERGED_RMS`
    and first-second / last-quarter RMS ≥ :data:`CONVERGED_RATIO`. Shares are over all runs
    of the group (errors included, and counted); medians and maxima over bounded runs.
    """
    groups: dict[Any, list[dict]] = {}
    for r in table.rows:
        groups.setdefault(r.get(by), []).append(r)
    out = []
    for name, rows in groups.items():
        ok = [r for r in rows if r["status"] == "ok"]
        conv = [
            r
            for r in ok
            if _finite(r.get(RMS))
            and r[RMS] < CONVERGED_RMS
            and _finite(r.get("convergence_ratio"))
            and r["convergence_ratio"] >= CONVERGED_RATIO
        ]

        def stat(col: str, f, rows=ok) -> float | None:
            vals = [float(r[col]) for r in rows if _finite(r.get(col))]
            return float(f(vals)) if vals else None

        out.append(
            {
                by: name,
                "runs": len(rows),
                "ok": len(ok),
                "converged": len(conv),
                "diverged": sum(r["status"] == "diverged" for r in rows),
                "error": sum(r["status"] == "error" for r in rows),
                "bounded_share": len(ok) / len(rows),
                "converged_share": len(conv) / len(rows),
                "rms_last_quarter_median": stat(RMS, np.median),
                "rms_last_quarter_worst": stat(RMS, np.max),
                "peak_u_median": stat(PEAK_U, np.median),
                "peak_u_worst": stat(PEAK_U, np.max),
                "peak_I_median": stat(PEAK_I, np.median),
                "peak_I_worst": stat(PEAK_I, np.max),
            }
        )
    return out


def robustness_rows(
    summary: list[dict[str, Any]], by: str = "controller"
) -> tuple[list[str], list[list[str]]]:
    """``(header, cells)`` of :func:`summarize_robustness`'s table (``rledctl sweep`` prints
    it; :func:`format_robustness` as Markdown)."""
    header = [
        by,
        "runs",
        "bounded",
        "converged",
        "diverged",
        "error",
        "RMS q̃ last ¼ median / worst [rad]",
        "peak |u| median / worst [V]",
        "peak |I| median / worst [A]",
    ]
    cells = [
        [
            str(s[by]),
            str(s["runs"]),
            f"{s['ok']} ({fmt(100 * s['bounded_share'])} %)",
            f"{s['converged']} ({fmt(100 * s['converged_share'])} %)",
            str(s["diverged"]),
            str(s["error"]),
            f"{fmt(s['rms_last_quarter_median'])} / {fmt(s['rms_last_quarter_worst'])}",
            f"{fmt(s['peak_u_median'])} / {fmt(s['peak_u_worst'])}",
            f"{fmt(s['peak_I_median'])} / {fmt(s['peak_I_worst'])}",
        ]
        for s in summary
    ]
    return header, cells


def format_robustness(summary: list[dict[str, Any]], by: str = "controller") -> str:
    """A Markdown table of :func:`summarize_robustness` (:func:`robustness_rows`)."""
    return _markdown(*robustness_rows(summary, by))


def best_rows(table: SweepTable, limit: int = 10) -> tuple[list[str], list[list[str]], int]:
    """``(header, cells, more)`` of the non-dominated set (RMS vs peak |u|) sorted by RMS:
    its first ``limit`` runs, and how many more there are (``rledctl sweep`` prints it;
    :func:`format_best` as Markdown)."""
    front = pareto_front(table)
    axes = [a for a in table.axes if len({str(r.get(a)) for r in table.rows}) > 1]
    cols = [*axes, RMS, PEAK_U, PEAK_I]
    cells = [[fmt(table.rows[i].get(c)) for c in cols] for i in front[:limit]]
    return cols, cells, max(0, len(front) - limit)


def format_best(table: SweepTable, limit: int = 10) -> str:
    """The non-dominated set (RMS vs peak |u|) sorted by RMS, as a Markdown table
    (:func:`best_rows`)."""
    header, cells, more = best_rows(table, limit)
    text = _markdown(header, cells)
    return text + (f"\n({more} more non-dominated runs in summary.json)" if more else "")


def _markdown(header: list[str], cells: list[list[str]]) -> str:
    lines = ["| " + " | ".join(h.replace("|", "\\|") for h in header) + " |"]
    lines.append("|" + "---|" * len(header))
    lines += ["| " + " | ".join(row) + " |" for row in cells]
    return "\n".join(lines)


def write_pareto_figure(table: SweepTable, path: str | Path) -> Path:
    """RMS q̃ last quarter (max over joints) vs peak |u| and vs peak |I|, fronts highlighted."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter

    fig = Figure(figsize=(10.0, 4.2), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    groups = sorted({str(r.get("controller")) for r in table.rows})
    n_bad = sum(r["status"] != "ok" for r in table.rows)
    for k, (x, label) in enumerate(((PEAK_U, "peak |u| [V]"), (PEAK_I, "peak |I| [A]"))):
        ax = fig.add_subplot(1, 2, k + 1)
        for j, g in enumerate(groups):
            rows = [r for r in table.rows if r["status"] == "ok" and str(r.get("controller")) == g]
            xs = [r.get(x) for r in rows if _finite(r.get(x)) and _finite(r.get(RMS))]
            ys = [r[RMS] for r in rows if _finite(r.get(x)) and _finite(r.get(RMS))]
            ax.scatter(xs, ys, s=14, alpha=0.6, color=f"C{j}", label=g)
        front = [table.rows[i] for i in pareto_front(table, x=x)]
        if front:
            fx, fy = [r[x] for r in front], [r[RMS] for r in front]
            ax.step(fx, fy, where="post", color="k", lw=0.8)
            ax.scatter(fx, fy, s=40, facecolors="none", edgecolors="k", label="non-dominated")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(label)
        ax.set_ylabel("RMS q̃ last quarter, max over joints [rad]")
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(f"{len(table) - n_bad} bounded runs ({n_bad} diverged or failed, not shown)")
    fig.savefig(path)
    return Path(path)


def _best_entry(table: SweepTable, i: int) -> dict[str, Any]:
    r = table.rows[i]
    return {"key": r["key"], **{a: r.get(a) for a in table.axes}, RMS: r[RMS], PEAK_U: r[PEAK_U]}


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


RUNS_FILE = "runs.jsonl"


LOG_FILE = "sweep.log"


def run_sweep(
    sweep: Sweep | str | Path,
    out_dir: str | Path,
    scheduler: Any = None,
    workers: int | None = None,
    progress: bool = True,
    ensembles: bool = True,
) -> SweepTable:
    """Run every point not yet in ``out_dir/runs.jsonl`` on Dask; write and return the table.

    Args:
        sweep: a :class:`Sweep` or the path of its file.
        out_dir: results directory (created): runs.jsonl, results.csv, results.parquet,
            pareto.png, summary.json.
        scheduler: None: a ``LocalCluster(n_workers=workers or os.cpu_count(),
            threads_per_worker=1, processes=True)`` for this call; a scheduler address
            (``tcp://host:8786``; its workers need rledctl and the scenario's files at the
            same paths); or a ``distributed.Client`` to reuse.
        workers: worker processes of the local cluster.
        progress: a rich progress bar on stderr as runs complete.
        ensembles: compiled points that differ only in numbers run together, several per
            Dask task, as ensembles (:mod:`rledctl.studies.sweep`); each keeps its
            own row, key and failure. False: one task per point.

    Returns the :class:`SweepTable`: ``ran``, ``reused``, ``rerun`` (reason → count of
    finished points run again because an input changed) and ``files``.

    Raises:
        ConfigError: a bad sweep file, an unwritable ``out_dir``, a ``scheduler`` that does
            not answer within :data:`CONNECT_TIMEOUT` s or is not a Dask scheduler.
    """
    sweep = sweep if isinstance(sweep, Sweep) else load_sweep(sweep)
    out = Path(out_dir)
    points = sweep.points()
    keyed = [sweep._keyed(p) for p in points]
    keys = [k for k, _, _ in keyed]
    done = _read_runs(out / RUNS_FILE)
    todo = {k: p for (k, _, _), p in zip(keyed, points, strict=True) if k not in done}
    meta = {k: {"_point": ident, "_inputs": inputs} for k, ident, inputs in keyed if k in todo}
    rerun = _rerun_reasons(keyed, done)
    if todo and isinstance(scheduler, str):  # before anything is written to out_dir
        check_scheduler(scheduler)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{out}: cannot create the sweep directory: {exc.strerror}") from None
    failed: dict[str, dict] = {}
    if todo:
        with _dask_output_to(out / LOG_FILE) as terminal, _client(scheduler, workers) as client:
            failed = _execute(
                client, sweep, todo, meta, out / RUNS_FILE, done, progress and terminal, ensembles
            )
    rows = []
    for k, p in zip(keys, points, strict=True):
        stored = done.get(k) or failed[k]
        kept = {c: v for c, v in stored.items() if c not in p and not c.startswith("_")}
        rows.append({"key": k, **p, **kept})
    table = SweepTable(rows, _columns(rows, list(sweep.axes)), tuple(sweep.axes))
    table.ran, table.reused = len(todo) - len(failed), len(points) - len(todo)
    table.rerun = rerun
    table.files = {"runs": out / RUNS_FILE, **write_report(table, out, sweep.name)}
    if (out / LOG_FILE).is_file():
        table.files["log"] = out / LOG_FILE
    return table


def _run_point(sweep: Sweep, point: dict[str, Any], key: str) -> dict[str, Any]:
    """One Dask task: simulate a point; never raises (an exception is a row's cause)."""
    from rledctl.sim.run import simulate

    t0 = time.perf_counter()
    row: dict[str, Any] = {"key": key, **point}
    try:
        scenario = sweep.scenario(point)
        row["controller"] = scenario.spec.controller.name
        # compiled: plant inertias as inputs, so every sampled plant shares one library
        result = simulate(
            scenario,
            backend=sweep.spec.backend,
            progress=False,
            parametric_plant=sweep.spec.backend == "compiled",
        )
    except DivergenceError as exc:
        row.update(status="diverged", cause=one_line(str(exc)))
    except Exception as exc:
        row.update(status="error", cause=one_line(f"{type(exc).__name__}: {exc}"))
    else:
        row.update(_result_columns(result))
    row["wall_time_s"] = time.perf_counter() - t0
    return json.loads(json.dumps(row, default=_json_default))


def _run_points(sweep: Sweep, items: list[tuple[str, dict[str, Any]]]) -> list[dict[str, Any]]:
    """One Dask task of several points: those of one loop structure run as ensembles
    (:func:`rledctl.sim.ensemble.simulate_many`), any other alone; one row per point, as
    :func:`_run_point` would write it, except its time: a point of an ensemble task has no
    wall time of its own (``wall_time_s`` empty), its row gives the task's
    (``ensemble_wall_time_s``: building, compiling and running all ``ensemble_points`` of
    them). Never raises."""
    from rledctl.sim.ensemble import simulate_many

    t0 = time.perf_counter()
    rows: list[dict[str, Any]] = []
    scenarios, where = [], []
    for key, point in items:
        row: dict[str, Any] = {"key": key, **point}
        try:
            scenario = sweep.scenario(point)
            row["controller"] = scenario.spec.controller.name
        except Exception as exc:
            row.update(status="error", cause=one_line(f"{type(exc).__name__}: {exc}"))
        else:
            scenarios.append(scenario)
            where.append(len(rows))
        rows.append(row)
    try:
        results: list[Any] = simulate_many(scenarios)
    except Exception as exc:  # simulate_many keeps failures per scenario; this is a last resort
        results = [exc] * len(scenarios)
    for i, result in zip(where, results, strict=True):
        if isinstance(result, DivergenceError):
            rows[i].update(status="diverged", cause=one_line(str(result)))
        elif isinstance(result, Exception):
            rows[i].update(status="error", cause=one_line(f"{type(result).__name__}: {result}"))
        else:
            rows[i].update(_result_columns(result))
    wall = time.perf_counter() - t0
    for row in rows:
        row.update(wall_time_s=None, ensemble_wall_time_s=wall, ensemble_points=len(items))
    return [json.loads(json.dumps(row, default=_json_default)) for row in rows]


def _result_columns(result: Any) -> dict[str, Any]:
    m = result.metrics
    div = result.info.get("divergence")
    lq, fs = _max(m["rms_q_tilde_last_quarter"]), _max(m["rms_q_tilde_first_second"])
    out: dict[str, Any] = {
        "status": "ok" if m["status"] == "ok" else "diverged",
        "cause": f"{div['cause']} at t = {div['t']:.6g} s" if div else None,
        "t_end": m["t_end"],
        RMS: lq,
        "rms_first_second_max": fs,
        "convergence_ratio": fs / lq if lq and fs is not None else None,
    }
    for name, value in m.items():
        if name in ("joint_names", "wall_time_s", "status", "t_end"):
            continue
        if isinstance(value, list):
            out.update({f"{name}_{j}": v for j, v in enumerate(value)})
        else:
            out[name] = value
    return out


def _execute(
    client,
    sweep: Sweep,
    todo: dict,
    meta: dict,
    runs: Path,
    done: dict,
    progress: Any,
    ensembles: bool = True,
) -> dict:
    """Submit the tasks (one per point, or one per ensemble of points:
    :func:`~rledctl.studies.sweep.plan_tasks`); append each finished run (with
    ``meta[key]``: its identity and inputs) to ``runs``; return the failed points.
    ``progress``: a terminal stream for the bar, or False."""
    from distributed import as_completed

    _end_with_newline(runs)  # a line cut by an interrupted write must not swallow the next

    shared = client.scatter(sweep, broadcast=True)
    plan = [[k] for k in todo]
    if ensembles and sweep.spec.backend == "compiled":
        plan = plan_tasks(_scenarios(sweep, todo), _worker_count(client))
    futures, keys_of = [], {}
    for keys in plan:
        if len(keys) == 1:
            k = keys[0]
            fut = client.submit(
                _run_point, shared, todo[k], k, key=f"rledctl-sweep-{k}", pure=False
            )
        else:
            items = [(k, todo[k]) for k in keys]
            key = f"rledctl-ensemble-{keys[0]}"
            fut = client.submit(_run_points, shared, items, key=key, pure=False)
        futures.append(fut)
        keys_of[fut.key] = keys
    failed: dict[str, dict] = {}
    with open(runs, "a") as fh, _Bar(len(todo), sweep.name, progress) as bar:
        for fut in as_completed(futures):
            keys = keys_of[fut.key]
            if fut.status == "finished":
                result = fut.result()
                rows = [{**found, **meta[found["key"]]} for found in _as_list(result)]
                lines = "".join(json.dumps(row, allow_nan=False) + "\n" for row in rows)
                with deferred():  # a task's rows are appended whole (Ctrl-C waits for it)
                    fh.write(lines)
                    fh.flush()
                for row in rows:
                    done[row["key"]] = row
                    bar.advance(row["status"])
            else:  # the task could not run (worker lost, cancelled): retried by a rerun
                exc = fut.exception() if fut.status == "error" else None
                what = f"{type(exc).__name__}: {exc}" if exc else f"task {fut.status}"
                cause = one_line(f"dask: {what}")
                for key in keys:
                    name = sweep.scenario(todo[key]).spec.controller.name
                    row = failed[key] = {"key": key, "controller": name, "status": "error"}
                    row["cause"] = cause
                    bar.advance(row["status"])
            fut.release()
    return failed


def _as_list(result: Any) -> list:
    return result if isinstance(result, list) else [result]


def _scenarios(sweep: Sweep, todo: dict) -> dict[str, Any]:
    """key → the point's scenario, or the exception resolving it raised."""
    out: dict[str, Any] = {}
    for k, p in todo.items():
        try:
            out[k] = sweep.scenario(p)
        except Exception as exc:
            out[k] = exc
    return out


#: The columns that say how a point was run, not what it computed: its own wall time [s], or
#: the wall time [s] of the ensemble task it ran in and that task's number of points.
TIMING_COLUMNS = ("wall_time_s", "ensemble_wall_time_s", "ensemble_points")


def _columns(rows: list[dict], axes: list[str]) -> list[str]:
    first = ["key", *axes, "controller", "status", "cause"]
    rest = dict.fromkeys(c for r in rows for c in r if c not in first and c not in TIMING_COLUMNS)
    timing = [c for c in TIMING_COLUMNS if c == "wall_time_s" or any(c in r for r in rows)]
    return [*first, *rest, *timing]


def _max(values: list) -> float | None:
    return None if not values or any(v is None for v in values) else float(max(values))


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)
