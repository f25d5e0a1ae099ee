"""The declared-uncertainty options of ``simulate``, ``check`` and ``tune``: the
``uncertainty:`` section of a scenario (:mod:`rledctl.sim.uncertainty`) from the command line::

    --payload-range 0.1:3@tool0      a payload of 0.1–3 kg at frame tool0
    --com-box -0.02,-0.02,0:0.02,0.02,0.1   its centre of mass anywhere in this box [m]
    --inertia-range 0.7:1.3          each link's inertial parameters × 0.7–1.3
    --motor-range L=0.8:1.2          each joint's true L × 0.8–1.2 (repeat: R, Ke, KN)
    --declare-encoder-counts 131072 --declare-current-noise 0.01   the sampled plants'
                                     sensors (the run's own: --encoder-counts, --current-noise
                                     of rledctl.cli.sensing_args)
    --samples 48 --sample-seed 0     plants a robustness study samples, and their seed

Each option replaces its part of the scenario's section; an option given creates the section.
A malformed value is a one-line error naming the option and the expected form. None of them
changes the run's plant or sensors: they declare what the controller does not know (``gains:
auto`` designs for it, ``tune --robust`` samples it).
"""

from __future__ import annotations

import argparse
from typing import Any

from rledctl.errors import ConfigError

__all__ = ["add_uncertainty_arguments", "apply_uncertainty"]


def add_uncertainty_arguments(p: argparse.ArgumentParser) -> None:
    """The options of the module docstring, in their own argument group."""
    g = p.add_argument_group(
        "declared uncertainty",
        "what the controller does not know (the scenario's uncertainty: section; gains: auto "
        "designs for it, tune --robust samples it)",
    )
    g.add_argument("--payload-range", metavar="LOW:HIGH@FRAME", help="payload mass range [kg]")
    g.add_argument("--com-box", metavar="X,Y,Z:X,Y,Z", help="payload centre-of-mass box [m]")
    g.add_argument("--inertia-range", metavar="LOW:HIGH", help="factor on each link's inertia")
    g.add_argument(
        "--motor-range",
        metavar="NAME=LOW:HIGH",
        action="append",
        help="factor on each joint's true L, R, Ke or KN (repeat)",
    )
    g.add_argument(
        "--declare-encoder-counts",
        type=int,
        metavar="N",
        help="the sampled plants' encoder counts (uncertainty.measurement; the run's own: "
        "--encoder-counts)",
    )
    g.add_argument(
        "--declare-current-noise",
        type=float,
        metavar="A",
        help="the sampled plants' current noise std [A] (uncertainty.measurement; the run's "
        "own: --current-noise)",
    )
    g.add_argument("--samples", type=int, metavar="N", help="plants sampled (default 48)")
    g.add_argument(
        "--sample-seed", type=int, metavar="N", help="seed of the sampled plants (uncertainty.seed)"
    )


def _range(option: str, text: str, unit: str = "") -> list[float]:
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise ConfigError(f"{option} {text}: expected LOW:HIGH{unit}, e.g. 0.8:1.2") from None
    return [lo, hi]


def _point(option: str, text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3:
        raise ConfigError(f"{option}: expected X,Y,Z:X,Y,Z [m], got '{text}'")
    return values


def apply_uncertainty(scenario, args: argparse.Namespace):
    """``scenario`` with the options given merged into its ``uncertainty`` section."""
    section: dict[str, Any] = (
        scenario.spec.uncertainty.model_dump() if scenario.spec.uncertainty is not None else {}
    )
    given = False
    if getattr(args, "payload_range", None):
        text = args.payload_range
        mass, sep, frame = text.partition("@")
        if not sep or not frame:
            raise ConfigError(f"--payload-range {text}: expected LOW:HIGH@FRAME, e.g. 0.1:3@tool0")
        payload = dict(section.get("payload") or {})
        payload.update(mass=_range("--payload-range", mass, "@FRAME"), frame=frame)
        section["payload"], given = payload, True
    if getattr(args, "com_box", None):
        if not section.get("payload"):
            raise ConfigError("--com-box: give --payload-range (or a payload in the scenario)")
        a, sep, b = args.com_box.partition(":")
        if not sep:
            raise ConfigError(f"--com-box {args.com_box}: expected X,Y,Z:X,Y,Z [m]")
        section["payload"] = {
            **section["payload"],
            "com_box": [_point("--com-box", a), _point("--com-box", b)],
        }
        given = True
    if getattr(args, "inertia_range", None):
        section["inertia_scale"], given = _range("--inertia-range", args.inertia_range), True
    for item in getattr(args, "motor_range", None) or []:
        name, sep, text = item.partition("=")
        if not sep or name not in ("L", "R", "Ke", "KN"):
            raise ConfigError(
                f"--motor-range {item}: expected NAME=LOW:HIGH with NAME one of L, R, Ke, KN"
            )
        electrical = dict(section.get("electrical") or {})
        electrical[f"{name}_scale"] = _range("--motor-range", text)
        section["electrical"], given = electrical, True
    sensors = {}
    if getattr(args, "declare_encoder_counts", None) is not None:
        sensors["encoder_counts"] = args.declare_encoder_counts
    if getattr(args, "declare_current_noise", None) is not None:
        sensors["current_noise_std"] = args.declare_current_noise
    if sensors:
        section["measurement"] = {**(section.get("measurement") or {}), **sensors}
        given = True
    for key, option in (("samples", "samples"), ("seed", "sample_seed")):
        if getattr(args, option, None) is not None:
            section[key], given = getattr(args, option), True
    if not given:
        return scenario
    return scenario.with_updates(uncertainty=section)
