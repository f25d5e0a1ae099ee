"""A scenario written back as YAML: what ``simulate --out`` ran, what ``rledctl tune`` wrote.

:func:`scenario_document` turns a :class:`~rledctl.sim.scenario.Scenario` into the mapping
its YAML holds (every section, defaults included, so the file reproduces the run exactly
even if rledctl's defaults change), with the paths inside it (actuator file, URDF,
trajectory CSV, controller plugin) rewritten for the directory the file goes to.
:func:`resolved_gains` gives the numbers ``gains: auto`` resolved to, and
:func:`write_scenario` writes the file (a header comment, the document, and the resolved
gains as a commented ``gains:`` block one can uncomment to freeze them).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from rledctl.formats import jsonable

__all__ = ["is_auto", "resolved_gains", "scenario_document", "scenario_yaml", "write_scenario"]


def is_auto(gains: Any) -> bool:
    """Whether ``controller.gains`` asks for the design (``auto`` / ``{auto: true}``)."""
    return gains == "auto" or (isinstance(gains, dict) and bool(gains.get("auto")))


def scenario_document(
    scenario, dest_dir: str | Path, gains: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The scenario as the mapping of its YAML file, paths valid from ``dest_dir``.

    Args:
        scenario: a :class:`~rledctl.sim.scenario.Scenario`.
        dest_dir: the directory the YAML will be written to.
        gains: replaces ``controller.gains`` (e.g. the numbers ``rledctl tune`` found).

    Returns:
        A plain mapping (JSON/YAML types only), sections in the scenario's order.
    """
    doc = jsonable(scenario.spec.model_dump(exclude_none=True), finite=False)
    base, dest = scenario.base_dir, Path(dest_dir)

    def moved(path: str) -> str:
        return _relative(Path(path) if Path(path).is_absolute() else base / path, dest)

    doc["actuators"] = moved(doc["actuators"])
    robot = doc["robot"]
    if isinstance(robot, str) and robot.endswith(".urdf"):
        doc["robot"] = moved(robot)
    elif isinstance(robot, dict) and str(robot.get("source", "")).endswith(".urdf"):
        robot["source"] = moved(robot["source"])
    traj = doc.get("trajectory") or {}
    if traj.get("type") == "csv" and "path" in traj:
        traj["path"] = moved(traj["path"])
    ctrl = doc.get("controller") or {}
    if str(ctrl.get("plugin", "")).endswith(".py"):
        ctrl["plugin"] = moved(ctrl["plugin"])
    if gains is not None:
        ctrl["gains"] = jsonable(gains, finite=False)
    return doc


def resolved_gains(scenario, setup=None) -> dict[str, Any] | None:
    """The numbers a scenario's ``gains: auto`` resolves to (None if its gains are explicit).

    Reads them from ``setup`` (the scenario already built) or builds the scenario (robot and
    regressor are cached, the design takes ~20 ms), and returns the controller's gains as a
    ``controller.gains`` mapping (``gamma`` given as ``gamma_sq``).
    """
    if not is_auto(scenario.spec.controller.gains):
        return None
    gains = (setup or scenario.build()).controller.gains
    out = gains.to_dict()
    out["gamma_sq"] = float(gains.gamma_sq)
    out.pop("gamma", None)
    return {k: v for k, v in jsonable(out, finite=False).items() if v is not None}


def scenario_yaml(doc: dict[str, Any], header: str = "", footer: str = "") -> str:
    """The YAML text: ``header`` and ``footer`` lines as comments around the document."""
    body = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, allow_unicode=True)
    return _comment(header) + body + _comment(footer)


def write_scenario(
    scenario,
    path: str | Path,
    *,
    gains: dict[str, Any] | None = None,
    header: str = "",
    resolve_auto: bool = True,
    dest_dir: str | Path | None = None,
    setup=None,
) -> Path:
    """Write ``scenario`` (``controller.gains`` replaced by ``gains`` if given) to ``path``.

    With ``resolve_auto`` and ``gains: auto``, the numbers it resolved to follow as a
    commented ``gains:`` block (uncomment it, and delete ``gains: auto``, to freeze them).
    ``dest_dir``: where the file will finally live, if not ``path``'s directory (relative
    paths inside are written for it); ``setup``: the scenario as built, whose auto gains
    are written (else it is built for them). Returns the path.
    """
    path = Path(path)
    doc = scenario_document(scenario, path.parent if dest_dir is None else dest_dir, gains)
    footer = ""
    if gains is None and resolve_auto:
        numbers = resolved_gains(scenario, setup)
        if numbers is not None:
            block = yaml.safe_dump(
                {"gains": numbers}, sort_keys=False, default_flow_style=None, allow_unicode=True
            )
            footer = (
                "gains: auto resolved to (docs/gain_design.md); to freeze them, replace\n"
                "controller.gains above with this block:\n"
                + "".join(f"  {line}\n" for line in block.splitlines())
            )
    path.write_text(scenario_yaml(doc, header, footer))
    return path


# --------------------------------------------------------------------------- helpers


def _relative(target: Path, dest: Path) -> str:
    """``target`` relative to ``dest`` when that needs at most one ``..``, else absolute."""
    target = target.resolve()
    try:
        rel = os.path.relpath(target, dest.resolve())
    except ValueError:  # another drive (Windows)
        return str(target)
    return rel if rel.split(os.sep)[:2].count("..") < 2 else str(target)


def _comment(text: str) -> str:
    if not text:
        return ""
    return "".join(f"# {line}".rstrip() + "\n" for line in text.rstrip("\n").split("\n"))
