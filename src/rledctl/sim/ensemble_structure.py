"""Which runs can share an ensemble, and each member's numbers: :func:`structure_key` (a hash of
everything the parametric loop's code depends on), :func:`member_inputs` (a run's X0 and p in
an ensemble's layouts, without tracing), :class:`EnsembleMismatch`, and whether one reference
R serves every run. The rules are in :mod:`rledctl.sim.ensemble`'s docstring."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rledctl.control.law import Law
from rledctl.errors import ConfigError
from rledctl.sim.chunks import Layout
from rledctl.sim.compiled import ClosedLoop, build_closed_loop
from rledctl.sim.loop import loop_parameters
from rledctl.sim.system import Setup

__all__ = ["EnsembleMismatch", "member_inputs", "structure_key"]


class EnsembleMismatch(ConfigError):
    """A run cannot join an ensemble: its structure differs from the ensemble's."""


def structure_key(setup: Setup) -> str:
    """A hash of everything of ``setup`` that the parametric loop's code depends on.

    Runs with the same key trace to the same step (module docstring), so they can share an
    ensemble; cheap (no tracing) for the built-in laws.

    Raises:
        ConfigError: the controller is not a Law (it has no compiled form).
    """
    plant, law, s = setup.plant, setup.controller, setup.settings
    if not isinstance(law, Law):
        raise ConfigError(
            f"ensembles run laws (rledctl.control.Law); '{type(law).__name__}' is not one"
        )
    integrator = setup.integrator
    loop_p = loop_parameters(s, setup.measurement, plant.robot.joint_types)
    parts: dict[str, Any] = {
        "law": [type(law).__module__, type(law).__qualname__, law.name, list(law.inputs)],
        "law_p": _sizes(law.parameters()),
        "law_x": _sizes(law.initial_state()),
        "functions": {k: _function_hash(f) for k, f in sorted(law.functions.items())}
        if hasattr(law, "functions")
        else {},
        "plant_p": _sizes(plant.parameters()),
        "loop_p": _sizes(loop_p),
        "kinematics": _kinematics_hash(plant),
        "joint_types": list(plant.robot.joint_types),
        "settings": [float(s.Ts), float(s.duration), int(s.log_every)],
        "integrator": integrator.key(),  # substeps and joint groups: the step's structure
    }
    if not type(law).__module__.startswith("rledctl.control."):
        step = build_closed_loop(setup, parametric_plant=True).step
        parts["step"] = hashlib.sha256(step.serialize().encode()).hexdigest()
    blob = json.dumps(parts, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def member_inputs(loop: ClosedLoop, setup: Setup) -> tuple[np.ndarray, np.ndarray]:
    """(X0, p) of ``setup`` in the layouts of ``loop`` (a parametric loop of the same
    structure), computed without tracing: the numbers :func:`build_closed_loop` would put
    in ``p_value`` and :meth:`ClosedLoop.initial_state` would give, bit for bit.

    Raises:
        EnsembleMismatch: a field of p or X is missing, extra or of another size, or the plant
            integrator differs (substeps, joint groups).
    """
    plant, law = setup.plant, setup.controller
    n = plant.n
    integrator = setup.integrator
    if integrator != loop.integrator:
        raise EnsembleMismatch(
            f"ensemble: {n} joints, {integrator.substeps} substeps, joint groups "
            f"{integrator.groups} vs the ensemble's {loop.n}, {loop.substeps}, "
            f"{loop.integrator.groups}"
        )
    values: dict[str, Any] = {
        f"{section}.{k}": v
        for section, fields in setup.parameter_values().items()
        for k, v in fields.items()
    }
    values["plant.inertias"], values["plant.armature"] = plant.inertial_parameters()
    p = _assemble(loop.params, values, "p")
    z = np.zeros(n)
    state: dict[str, Any] = {
        "x": setup.x0(),
        "first": 1.0,
        "u_prev": z,
        "u_variation": z,
        "divergence": 0.0,
    }
    for k, v in law.initial_state().items():
        state["law." + k] = v
    return _assemble(loop.state, state, "X"), p


def _shared_reference(setups: Sequence[Setup]) -> bool:
    """Whether one R serves every run: no current noise and equal trajectories."""
    if any(float(s.measurement.current_noise_std) != 0.0 for s in setups):
        return False
    first = setups[0].trajectory
    return all(_same_object_state(first, s.trajectory) for s in setups[1:])


def _same_object_state(a: Any, b: Any) -> bool:
    if a is b:
        return True
    if type(a) is not type(b) or not hasattr(a, "__dict__"):
        return False
    da, db = vars(a), vars(b)
    if da.keys() != db.keys():
        return False
    for k, va in da.items():
        vb = db[k]
        if isinstance(va, np.ndarray) or isinstance(vb, np.ndarray):
            if not (
                isinstance(va, np.ndarray)
                and isinstance(vb, np.ndarray)
                and va.shape == vb.shape
                and va.dtype == vb.dtype
                and np.array_equal(va, vb)
            ):
                return False
        elif isinstance(va, (int, float, str, bool, type(None), tuple)):
            if type(va) is not type(vb) or va != vb:
                return False
        elif not _same_object_state(va, vb):
            return False
    return True


def _assemble(layout: Layout, values: Mapping[str, Any], what: str) -> np.ndarray:
    names = [name for name, _ in layout.fields]
    if set(names) != set(values):
        missing = sorted(set(names) - set(values))
        extra = sorted(set(values) - set(names))
        raise EnsembleMismatch(f"ensemble: {what} fields differ (missing {missing}, extra {extra})")
    out = np.empty(layout.size)
    for (name, size), sl in zip(layout.fields, layout.slices.values(), strict=True):
        v = np.atleast_1d(np.asarray(values[name], dtype=float)).ravel()
        if v.size != size:
            raise EnsembleMismatch(f"ensemble: {what}.{name} has {v.size} values, not {size}")
        out[sl] = v
    return out


def _sizes(values: Mapping[str, Any]) -> list:
    return [[k, int(np.asarray(v).size)] for k, v in values.items()]


_FUNCTION_HASHES: dict[int, tuple[Any, str]] = {}


def _function_hash(fn: Any) -> str:
    """Hash of a law's model function by its serialised CasADi form (cached per object)."""
    hit = _FUNCTION_HASHES.get(id(fn))
    if hit is not None and hit[0] is fn:
        return hit[1]
    f = fn.casadi_function() if hasattr(fn, "casadi_function") else fn
    digest = hashlib.sha256(f.serialize().encode()).hexdigest()
    if len(_FUNCTION_HASHES) > 256:
        _FUNCTION_HASHES.clear()
    _FUNCTION_HASHES[id(fn)] = (fn, digest)
    return digest


def _kinematics_hash(plant) -> str:
    """Hash of what the parametric ABA bakes in: parents, joint types, axes, placements
    (snapped as the symbolic ABA snaps them) and gravity of the plant's model."""
    from rledctl.symbolic.dynamics import snapped_model

    model = snapped_model(plant.model)
    h = hashlib.sha256()
    h.update(np.asarray(model.parents, dtype=np.int64).tobytes())
    for i in range(1, model.njoints):
        h.update(model.joints[i].shortname().encode())
        h.update(np.asarray(model.jointPlacements[i].homogeneous, float).tobytes())
    h.update(np.asarray(model.gravity.linear, float).tobytes())
    from rledctl.symbolic.rnea import joint_subspaces

    for S in joint_subspaces(model):
        h.update(np.asarray(S, float).tobytes())
    return h.hexdigest()
