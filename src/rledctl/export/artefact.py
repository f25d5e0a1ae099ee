"""``export_controller``: a scenario's law as a directory of dependency-free C, built with its
own Makefile, and :class:`ExportedController`, the built shared library driven from Python.

The artefact directory holds ``<name>_controller.c``/``.h`` (the API),
``<name>_law.c``/``.h`` (CasADi's generated law, reference and gains map), ``main.c``,
``timing.c``, ``Makefile``, ``README.md`` and ``<name>_controller.json`` (the layout the
harness checks). Building it (``make all shared``) compiles the objects once, with
``-fPIC``, into both ``lib<name>.a`` and ``lib<name>.so``: the library the harness loads
holds the very objects a drive links (:mod:`rledctl.export.build`); the manifest is
:mod:`rledctl.export.manifest` and the ctypes driver :mod:`rledctl.export.library`.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rledctl.errors import ConfigError
from rledctl.export import csource
from rledctl.export.build import build_artefact, measure_stack, measure_timing
from rledctl.export.library import ExportedController
from rledctl.export.manifest import artefact_manifest, layout_key, read_manifest
from rledctl.export.readme import readme
from rledctl.export.trace import TracedLaw, c_identifier, check_name, trace_law
from rledctl.interrupt import deferred

__all__ = ["Artefact", "export_controller", "resolve_setup"]


def resolve_setup(target: Any):
    """(setup, scenario name) from a Setup, a Scenario or a scenario YAML path."""
    from rledctl.sim.scenario import Scenario, load_scenario
    from rledctl.sim.system import Setup

    if isinstance(target, Setup):
        return target, getattr(target.controller, "name", "controller")
    if isinstance(target, (str, Path)):
        target = load_scenario(target)
    if isinstance(target, Scenario):
        return target.build(), target.name
    raise ConfigError(
        f"export: expected a scenario (file or object) or a Setup, got {type(target).__name__}"
    )


@dataclass
class Artefact:
    """An exported controller directory.

    Attributes:
        out_dir: the directory; name: the C prefix; manifest: the parsed JSON layout.
        built: whether ``make all shared`` ran; timing: ``make timing``'s numbers (or None).
    """

    out_dir: Path
    name: str
    manifest: dict
    built: bool = False
    timing: dict | None = None
    files: list[Path] = field(default_factory=list)

    @property
    def shared_library(self) -> Path:
        return self.out_dir / f"lib{self.name}.so"

    @property
    def static_library(self) -> Path:
        return self.out_dir / f"lib{self.name}.a"

    @property
    def example(self) -> Path:
        return self.out_dir / f"{self.name}_example"

    def load(self) -> ExportedController:
        """The built shared library as an :class:`ExportedController`."""
        return ExportedController(self.out_dir)

    @classmethod
    def open(cls, out_dir: str | Path) -> Artefact:
        """An artefact directory written by :func:`export_controller` (its manifest read)."""
        out_dir = Path(out_dir)
        manifest = read_manifest(out_dir)
        built = (out_dir / f"lib{manifest['name']}.so").is_file()
        return cls(out_dir, manifest["name"], manifest, built, manifest.get("timing"))


def export_controller(
    target: Any,
    out_dir: str | Path,
    name: str | None = None,
    *,
    build: bool = True,
    timing: bool = True,
    overwrite: bool = False,
) -> Artefact:
    """Export the law of a scenario as dependency-free C (module docstring).

    Args:
        target: a :class:`~rledctl.sim.scenario.Scenario`, its YAML path, or a
            :class:`~rledctl.sim.system.Setup`.
        out_dir: the artefact directory (created; refused if it holds anything but a
            previous export, which ``overwrite`` replaces).
        name: the C prefix (default: the scenario's name made a C identifier).
        build: run ``make all shared`` (needs make and a C compiler; without them the
            sources are written and one warning says so).
        timing: measure for the README: run ``make timing``, time one ``pin.aba`` call and
            bound the stack of one step (gcc ``-fstack-usage``); False (as :func:`verify`
            does) builds only, and the README says nothing of time or stack.
        overwrite: replace a previous export in ``out_dir``.

    Raises:
        ConfigError: the controller has no compiled form (a plain Python controller), the
            name is not a C identifier, or the directory is not free (one line each).
    """
    setup, scenario_name = resolve_setup(target)
    name = check_name(name or c_identifier(scenario_name))
    tl = trace_law(setup.controller, setup.trajectory, name)
    out_dir = Path(out_dir)
    _prepare(out_dir, overwrite)
    desc = _description(setup, scenario_name, tl)
    magic = int(hashlib.sha256(layout_key(tl).encode()).hexdigest()[:7], 16) + 1
    created = not out_dir.exists()
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        files, layout = _write_sources(tl, desc, magic, out_dir)
        manifest = artefact_manifest(tl, desc, layout)
        art = Artefact(out_dir, name, manifest, files=files)
        _write_manifest(art)  # first: a failed build can be replaced by the next export
        if build:
            art.built = build_artefact(out_dir, name)
            if art.built and timing:  # the README's measurements, only when asked for
                manifest["stack"] = measure_stack(out_dir, name)
                art.timing = measure_timing(out_dir, name, setup)
                manifest["timing"] = art.timing
        _write_manifest(art)
        (out_dir / "README.md").write_text(
            readme(tl, desc, layout, art.timing, manifest.get("stack"))
        )
        art.files += [out_dir / "README.md", out_dir / f"{name}_controller.json"]
    except BaseException as exc:
        # nothing half-written left behind (the next export would refuse it): the sources
        # on any failure to write them, everything on an interrupt (Ctrl-C / SIGTERM) or
        # when the export is refused (a ConfigError: the law's C step fails)
        refused = isinstance(exc, (KeyboardInterrupt, ConfigError))
        if refused or not (out_dir / f"{name}_controller.json").exists():
            with deferred():
                _remove(out_dir, created)
        raise
    return art


def _write_sources(tl: TracedLaw, desc, magic: int, out_dir: Path):
    """CasADi's ``<name>_law.c``/``.h``, the API, example, timing program and Makefile."""
    name = tl.name
    c_law, h_law, work = csource.casadi_source(tl, out_dir)
    files = [c_law, h_law]
    # the law's and the reference's work vectors live in the state (the gains map's on the stack)
    state_work = max([w["SZ_W"] for fn, w in work.items() if fn != f"{name}_gain_map"] + [0])
    layout = csource.StateOffsets.of(tl, magic, state_work)
    texts = {
        f"{name}_controller.h": csource.controller_h(tl, desc, layout),
        f"{name}_controller.c": csource.controller_c(tl, desc, layout),
        "main.c": csource.example_c(tl, desc),
        "timing.c": csource.timing_c(tl, desc),
        "Makefile": csource.makefile(tl),
    }
    for fname, text in texts.items():
        path = out_dir / fname
        path.write_text(text)
        files.append(path)
    return files, layout


def _remove(out_dir: Path, created: bool) -> None:
    """Remove what an export wrote into ``out_dir`` (the directory too if it made it)."""
    if created:
        shutil.rmtree(out_dir, ignore_errors=True)
        return
    for p in out_dir.iterdir():
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)


def _prepare(out_dir: Path, overwrite: bool) -> None:
    if not out_dir.exists():
        return
    if not out_dir.is_dir():
        raise ConfigError(f"export: {out_dir} exists and is not a directory")
    if not any(out_dir.iterdir()):
        return
    try:
        read_manifest(out_dir)
    except ConfigError:
        raise ConfigError(
            f"export: {out_dir} is not empty and holds no previous export: choose another --out"
        ) from None
    if not overwrite:
        raise ConfigError(f"export: {out_dir} holds a previous export (--force to replace it)")
    shutil.rmtree(out_dir)


def _description(setup, scenario_name: str, tl: TracedLaw) -> csource.Description:
    from rledctl import __version__

    law = setup.controller
    robot = setup.plant.robot
    alpha_names: tuple[str, ...] = ()
    reg = getattr(law, "regressor", None)
    if reg is not None and len(getattr(reg, "parameter_names", ())) == tl.n_alpha:
        alpha_names = tuple(str(a) for a in reg.parameter_names)
    return csource.Description(
        scenario=str(scenario_name),
        law=str(law.name),
        robot=str(robot.name),
        joint_names=tuple(str(j) for j in robot.joint_names),
        joint_types=tuple(str(t) for t in robot.joint_types),
        Ts=float(law.Ts),
        alpha_names=alpha_names,
        trajectory=type(setup.trajectory).__name__,
        version=__version__,
    )


def _write_manifest(art: Artefact) -> None:
    path = art.out_dir / f"{art.name}_controller.json"
    path.write_text(json.dumps(art.manifest, indent=2, ensure_ascii=False) + "\n")
