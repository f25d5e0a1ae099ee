"""A law traced into the CasADi functions the exported C is generated from.

:func:`trace_law` evaluates ``law.update(CASADI, x, y, r, p, first)`` on symbols — exactly
what the compiled backend does inside its loop sample — and wraps it as

    <name>_law(x, <inputs...>, t, q_d, qd_dot, qd_ddot, qd_dddot, p, first)
        -> (u, x_next, I_d, alpha_hat, delta_hat)

with one input per measurement the law *declares* (``law.inputs``, in that order), the law's
state ``x`` and parameters ``p`` as flat vectors in the order of ``initial_state()`` and
``parameters()``, and ``first`` = 1 at sample 0. Every output is dense.

:func:`reference_function` traces the scenario's trajectory (sinusoid, septic point-to-point)
into ``<name>_ref(t) -> (q_d, qd_dot, qd_ddot, qd_dddot)`` with the operations of
:mod:`rledctl.model.trajectory` in the same order, so the C reference is the NumPy one to
the last bit wherever libm's sin/cos are NumPy's; a CSV spline is refused for it (the C
then has only the ``_step_ref`` variant).

:func:`gain_map` gives, for the redesign and su1995, ``<name>_gains(g) -> params`` from the
raw gains (γ, κ, Γ, σ, η, ε), cross-checked against ``law.parameters()`` at export time.

They live in :mod:`rledctl.export.reference`, :mod:`rledctl.export.gain_map` and (the flat
fields and C spellings) :mod:`rledctl.export.fields`; their names are re-exported here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from rledctl.control.law import Inputs, Law, check_layout
from rledctl.control.ops import CASADI
from rledctl.errors import ConfigError
from rledctl.export.fields import (
    C_KEYWORDS,
    Field,
    _concat,
    _fields,
    _size,
    c_identifier,
    check_name,
    exact_literal,
)
from rledctl.export.gain_map import GainMap, gain_map
from rledctl.export.reference import reference_function

__all__ = [
    "Field",
    "GainMap",
    "TracedLaw",
    "gain_map",
    "reference_function",
    "trace_law",
    "C_KEYWORDS",
    "c_identifier",
    "check_name",
    "exact_literal",
]

#: The reference inputs of a law, after its measurements (each (n,) except t).
REFERENCE = ("t", "q_d", "qd_dot", "qd_ddot", "qd_dddot")
#: The outputs of ``<name>_law``, in order.
OUTPUTS = ("u", "x_next", "I_d", "alpha_hat", "delta_hat")


@dataclass(eq=False)
class TracedLaw:
    """A law traced for export (module docstring).

    Attributes:
        law: the :class:`~rledctl.control.law.Law`.
        name: the C prefix.
        n: joints; inputs: the declared measurements, in argument order.
        state, params: the law's state and parameter fields (flat layouts).
        n_alpha, n_delta: sizes of the α̂ and δ̂ signals (0 if the law has none).
        law_fn: ``<name>_law`` (module docstring).
        ref_fn: ``<name>_ref`` or None; ref_note: why there is none.
        gains: the :class:`GainMap` or None; gains_note: why there is none.
    """

    law: Law
    name: str
    n: int
    inputs: tuple[str, ...]
    state: tuple[Field, ...]
    params: tuple[Field, ...]
    n_alpha: int
    n_delta: int
    law_fn: ca.Function
    ref_fn: ca.Function | None
    ref_note: str
    gains: GainMap | None
    gains_note: str

    @property
    def nx(self) -> int:
        return _size(self.state)

    @property
    def np_(self) -> int:
        return _size(self.params)

    @property
    def x0(self) -> np.ndarray:
        return _concat(self.state)

    @property
    def p0(self) -> np.ndarray:
        return _concat(self.params)

    def functions(self) -> list[ca.Function]:
        """The functions to generate C for, in order."""
        out = [self.law_fn]
        if self.ref_fn is not None:
            out.append(self.ref_fn)
        if self.gains is not None:
            out.append(self.gains.fn)
        return out


def trace_law(law: Any, trajectory: Any, name: str) -> TracedLaw:
    """Trace ``law`` (and ``trajectory``, for the internal reference) for C export.

    Raises:
        ConfigError: the controller is not a :class:`~rledctl.control.law.Law` (a plain
            Python controller has no compiled form), reads an undeclared measurement, uses
            a free symbol, or returns state fields other than ``initial_state()``'s.
    """
    if not isinstance(law, Law):
        label = getattr(law, "name", type(law).__name__)
        raise ConfigError(
            f"export: controller '{label}' is a plain Python controller with no compiled form; "
            "write it as a rledctl.control.Law to export it"
        )
    n = int(law.n)
    inputs = tuple(law.inputs)
    for k in inputs:
        if k not in ("q", "I", "q_dot"):
            raise ConfigError(f"export: law '{law.name}' declares an unknown input '{k}'")
    x0 = law.initial_state()
    state = _fields(x0, "state", law.name)
    params = _fields(law.parameters(), "parameter", law.name)
    xs = {f.name: ca.SX.sym(f"x_{f.name}", f.size) for f in state}
    ps = {f.name: ca.SX.sym(f"p_{f.name}", f.size) for f in params}
    ys = {k: ca.SX.sym(k, n) for k in inputs}
    r = {"t": ca.SX.sym("t")}
    for k in REFERENCE[1:]:
        r[k] = ca.SX.sym(k, n)
    first = ca.SX.sym("first")
    u, signals, x_next = law.update(CASADI, xs, Inputs(law.name, inputs, ys), r, ps, first)
    check_layout(law, x_next, x0)
    for key in ("I_d",):
        if key not in signals:
            raise ConfigError(f"export: law '{law.name}' returns no '{key}' signal")
    outs = {
        "u": u,
        "x_next": ca.vertcat(*[ca.SX(x_next[f.name]) for f in state]) if state else ca.SX(0, 1),
        "I_d": signals["I_d"],
        "alpha_hat": signals.get("alpha_hat", CASADI.empty()),
        "delta_hat": signals.get("delta_hat", CASADI.empty()),
    }
    outs = {k: ca.densify(ca.reshape(ca.SX(v), -1, 1)) for k, v in outs.items()}
    for key, size in (("u", n), ("I_d", n), ("x_next", _size(state))):
        if outs[key].numel() != size:
            raise ConfigError(
                f"export: law '{law.name}': {key} has {outs[key].numel()} values, not {size}"
            )
    args = [ca.vertcat(*xs.values()) if xs else ca.SX(0, 1)]
    args += [ys[k] for k in inputs] + [r[k] for k in REFERENCE]
    args += [ca.vertcat(*ps.values()) if ps else ca.SX(0, 1), first]
    arg_names = ["x", *inputs, *REFERENCE, "p", "first"]
    try:
        law_fn = ca.Function(
            f"{name}_law", args, [outs[k] for k in OUTPUTS], arg_names, list(OUTPUTS)
        )
    except RuntimeError as exc:
        if "free" not in str(exc):
            raise
        raise ConfigError(
            f"export: law '{law.name}' uses symbols that are not its declared inputs "
            f"{inputs}, state or parameters (CasADi: free variables)"
        ) from None
    ref_fn, ref_note = reference_function(trajectory, name)
    gains, gains_note = gain_map(law, name)
    return TracedLaw(
        law=law,
        name=name,
        n=n,
        inputs=inputs,
        state=state,
        params=params,
        n_alpha=int(outs["alpha_hat"].numel()),
        n_delta=int(outs["delta_hat"].numel()),
        law_fn=law_fn,
        ref_fn=ref_fn,
        ref_note=ref_note,
        gains=gains,
        gains_note=gains_note,
    )
