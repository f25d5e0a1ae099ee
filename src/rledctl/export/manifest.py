"""An artefact's manifest, ``<name>_controller.json``: what it records and reading it back.

:func:`artefact_manifest` writes down the export's layout (inputs, state, parameters, gains, the
offsets of the opaque state, the magic number from :func:`layout_key`), its origin and
CasADi's instruction counts; :func:`read_manifest` finds and checks it in a directory
(what the harness, :class:`~rledctl.export.library.ExportedController` and a re-export read).
"""

from __future__ import annotations

import json
from pathlib import Path

from rledctl.errors import ConfigError
from rledctl.export import csource
from rledctl.export.trace import TracedLaw

__all__ = ["MANIFEST_VERSION"]

MANIFEST_VERSION = 1


def read_manifest(out_dir: Path) -> dict:
    """The ``<name>_controller.json`` of the artefact in ``out_dir`` as a dict (one-line
    :class:`~rledctl.errors.ConfigError` when there is none, several, or it is unreadable)."""
    found = sorted(out_dir.glob("*_controller.json")) if out_dir.is_dir() else []
    if not found:
        raise ConfigError(f"{out_dir}: no exported controller here (no *_controller.json)")
    if len(found) > 1:
        raise ConfigError(f"{out_dir}: more than one exported controller manifest")
    try:
        manifest = json.loads(found[0].read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{found[0]}: unreadable manifest ({exc})") from None
    if manifest.get("format") != "rledctl-export" or "name" not in manifest:
        raise ConfigError(f"{found[0]}: not an rledctl export manifest")
    return manifest


def layout_key(tl: TracedLaw) -> str:
    """The identity of a traced law's C interface: name, n, inputs and the state and
    parameter fields with their sizes (two artefacts with one key are call-compatible)."""
    parts = [tl.name, str(tl.n), ",".join(tl.inputs)]
    parts += [f"{f.name}:{f.size}" for f in tl.state] + ["|"]
    parts += [f"{f.name}:{f.size}" for f in tl.params]
    parts += [str(tl.n_alpha), str(tl.n_delta), str(tl.ref_fn is not None)]
    return ";".join(parts)


def artefact_manifest(
    tl: TracedLaw, desc: csource.Description, layout: csource.StateOffsets
) -> dict:
    """The manifest of an artefact (format :data:`MANIFEST_VERSION`): the law's name, its
    inputs, state and parameter fields with offsets, the scenario it came from, the layout key."""
    import casadi as ca

    return {
        "format": "rledctl-export",
        "format_version": MANIFEST_VERSION,
        "name": tl.name,
        "law": desc.law,
        "law_class": tl.law_class,
        "law_summary": tl.summary,
        "scenario": desc.scenario,
        "robot": desc.robot,
        "rledctl": desc.version,
        "casadi": ca.__version__,
        "n": tl.n,
        "Ts": desc.Ts,
        "inputs": list(csource.inputs_in_c_order(tl)),
        "law_inputs": list(tl.inputs),
        "joint_names": list(desc.joint_names),
        "joint_types": list(desc.joint_types),
        "state": [f.as_dict() for f in tl.state],
        "params": [{**f.as_dict(), "doc": tl.param_doc(f.name)} for f in tl.params],
        "gains": None if tl.gains is None else [f.as_dict() for f in tl.gains.fields],
        "gains_note": tl.gains_note,
        "n_alpha": tl.n_alpha,
        "n_delta": tl.n_delta,
        "n_params": tl.np_,
        "n_law_state": tl.nx,
        "state_doubles": layout.doubles,
        "layout": {
            "x": layout.x,
            "x_before": layout.xb,
            "p": layout.p,
            "u": layout.u,
            "I_d": layout.I_d,
            "alpha_hat": layout.alpha,
            "delta_hat": layout.delta,
            "work": layout.w,
            "magic": layout.magic,
        },
        "has_reference": tl.ref_fn is not None,
        "reference_note": tl.ref_note,
        "alpha_names": list(desc.alpha_names),
        "instructions": {fn.name(): int(fn.n_instructions()) for fn in tl.functions()},
    }
