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

The module reads top to bottom: the flat vectors' named fields and their C spellings
(:class:`Field`, :func:`c_identifier`, :func:`exact_literal`), the reference, the gain map,
then :func:`trace_law`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from rledctl.control.law import Inputs, Law, check_layout, checked_update
from rledctl.errors import ConfigError
from rledctl.ops import CASADI

__all__ = [
    "C_KEYWORDS",
    "Field",
    "c_identifier",
    "check_name",
    "exact_literal",
    "reference_function",
    "GainMap",
    "gain_map",
    "TracedLaw",
    "trace_law",
]


@dataclass(frozen=True)
class Field:
    """One named block of a flat vector: ``size`` doubles at ``offset``, default ``value``."""

    name: str
    size: int
    offset: int
    value: np.ndarray

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "size": self.size,
            "offset": self.offset,
            "default": self.value.tolist(),
        }


#: C99 keywords (a parameter named like one could not be a struct field).
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while _Bool _Complex _Imaginary".split()
)


def _fields(values: Mapping[str, Any], what: str, law_name: str) -> tuple[Field, ...]:
    out, offset = [], 0
    for key, v in values.items():
        if not isinstance(key, str) or not (key.isidentifier() and key.isascii()):
            raise ConfigError(f"law '{law_name}': {what} field {key!r} is not a C identifier")
        if key in C_KEYWORDS or key.endswith("_"):
            raise ConfigError(
                f"law '{law_name}': {what} field '{key}' cannot be a C struct field "
                "(a C keyword, or ending in '_'): rename it"
            )
        a = np.atleast_1d(np.asarray(v, dtype=float)).ravel()
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"law '{law_name}': {what} field '{key}' is not finite: {a.tolist()}")
        out.append(Field(key, int(a.size), offset, a.copy()))
        offset += a.size
    return tuple(out)


def _size(fields: tuple[Field, ...]) -> int:
    return sum(f.size for f in fields)


def _concat(fields: tuple[Field, ...]) -> np.ndarray:
    if not fields:
        return np.zeros(0)
    return np.concatenate([f.value for f in fields])


def c_identifier(text: str) -> str:
    """``text`` made a C identifier (letters, digits, underscores; not starting with a digit)."""
    out = "".join(c if (c.isalnum() and c.isascii()) or c == "_" else "_" for c in str(text))
    if not out or out[0].isdigit():
        out = "c_" + out
    return out


def check_name(name: str) -> str:
    """``name`` if it is a usable C prefix, else ConfigError (one line)."""
    if not isinstance(name, str) or not name or not name.isidentifier() or not name.isascii():
        raise ConfigError(f"export: name {name!r} is not a C identifier (letters, digits, _)")
    if len(name) > 40:
        raise ConfigError(f"export: name '{name}' is longer than 40 characters")
    if name.startswith(("casadi", "_")):
        raise ConfigError(f"export: name '{name}' may not start with 'casadi' or '_'")
    return name


def exact_literal(x: float) -> str:
    """A C double literal that parses back to exactly ``x`` (shortest round trip)."""
    x = float(x)
    if not math.isfinite(x):
        raise ConfigError(f"export: cannot write the non-finite number {x} into C")
    text = repr(x)
    if "e" not in text and "." not in text:
        text += ".0"
    return text


def reference_function(trajectory: Any, name: str) -> tuple[ca.Function | None, str]:
    """``<name>_ref(t) -> (q_d, qd_dot, qd_ddot, qd_dddot)`` and a note, or (None, why).

    The trajectory's own closed form (:meth:`~rledctl.model.trajectory_base.Trajectory.formula`,
    the one ``evaluate`` runs with NumPy) traced with :data:`~rledctl.ops.CASADI`, so the C
    reference is the NumPy one operation for operation (bit for bit wherever libm's sin/cos
    are NumPy's). A trajectory without one (a CSV spline) has none: the C then has only the
    ``_step_ref`` variant.
    """
    t = ca.SX.sym("t")
    outs = trajectory.formula(CASADI, t) if trajectory is not None else None
    if outs is None:
        kind = type(trajectory).__name__ if trajectory is not None else "no"
        return None, (
            f"a {kind} trajectory cannot be traced into C: only {name}_step_ref "
            "(the reference given at each sample) is generated"
        )
    outs = [ca.densify(ca.reshape(ca.SX(o), -1, 1)) for o in outs]
    fn = ca.Function(
        f"{name}_reference", [t], outs, ["t"], ["q_d", "qd_dot", "qd_ddot", "qd_dddot"]
    )
    return fn, trajectory.describe()


@dataclass(frozen=True)
class GainMap:
    """The raw gains of an embedded-current law and the parameters they determine.

    Attributes:
        fields: the gains (``gamma``, ``kappa``, ``Gamma`` (n,), ``sigma``, ``eta`` (3,),
            [``boundary_layer``], ``zero_w``), with the law's values as defaults.
        targets: the parameter names ``fn`` computes, in its output order.
        fn: ``<name>_gains(g) -> (params of targets, concatenated)``.
        check: max relative difference to ``law.parameters()`` at the defaults.
    """

    fields: tuple[Field, ...]
    targets: tuple[str, ...]
    fn: ca.Function
    check: float

    @property
    def size(self) -> int:
        return _size(self.fields)


def gain_map(law: Law, name: str) -> tuple[GainMap | None, str]:
    """The raw-gains → parameters map of the redesign and su1995 (module docstring).

    Returns (None, why) for other laws, or when the map does not reproduce
    ``law.parameters()`` (then the parameters are still settable one by one).
    """
    from rledctl.control.hybrid import HybridAdaptiveRobust
    from rledctl.control.su1995 import Su1995

    if type(law) not in (HybridAdaptiveRobust, Su1995):
        return None, f"law '{law.name}' has no gains map: set its parameters directly"
    g, Ts = law.gains, float(law.Ts)
    values: dict[str, np.ndarray] = {
        "gamma": np.array([g.gamma]),
        "kappa": np.array([g.kappa]),
        "Gamma": np.asarray(law.Gamma, float),
        "sigma": np.array([g.sigma]),
        "eta": np.asarray(g.eta, float),
    }
    if g.boundary_layer is not None:
        values["boundary_layer"] = np.array([g.boundary_layer])
    values["zero_w"] = np.array([1.0 if g.w_bar0 == "zero_w" else 0.0])
    fields = _fields(values, "gain", law.name)
    sym = {f.name: ca.SX.sym(f"g_{f.name}", f.size) for f in fields}
    gamma, kappa, Gamma = sym["gamma"], sym["kappa"], sym["Gamma"]
    a, b = 2.0 * gamma, -2.0 * gamma**3
    g2_Gamma = gamma * gamma * Gamma
    derived: dict[str, Any] = {
        "e_aTs": ca.exp(-a * Ts),
        "c_hold": b * (-ca.expm1(-a * Ts)) / a,
        "c_ramp": b * (a * Ts + ca.expm1(-a * Ts)) / (a * a * Ts),
        "gamma_sq": gamma * gamma,
        "w_bar0": ca.if_else(sym["zero_w"], -gamma * gamma, 0.0),
        "Ts_over_gamma": Ts / gamma,
        "kappa": kappa,
        # σW of (9): the adaptation weights W (if any) are constants of the map, σ a gain
        "sigma": sym["sigma"] if law.weights is None else sym["sigma"] * ca.DM(law.weights),
        "minus_g2_Gamma": -g2_Gamma,
        "g2_Gamma_g2_kappa": g2_Gamma * (gamma * gamma + kappa),
        "eta_Ts": sym["eta"] * Ts,
        "two_g3_Gamma": 2.0 * gamma**3 * Gamma,
        "two_gamma": 2.0 * gamma,
        "gamma": gamma,
        "g2_Gamma": g2_Gamma,
    }
    if "boundary_layer" in sym:
        derived["inv_eps"] = 1.0 / sym["boundary_layer"]
    params = law.parameters()
    targets = tuple(k for k in params if k in derived)
    fn = ca.Function(
        f"{name}_gain_map",
        [ca.vertcat(*sym.values())],
        [ca.densify(ca.vertcat(*[ca.reshape(ca.SX(derived[k]), -1, 1) for k in targets]))],
        ["g"],
        ["p"],
    )
    got = np.asarray(fn(_concat(fields))).ravel()
    want = np.concatenate([np.atleast_1d(np.asarray(params[k], float)) for k in targets])
    if got.size != want.size:
        return None, "the gains map does not match the law's parameter sizes"
    scale = np.maximum(np.abs(want), 1e-300)
    err = float(np.max(np.abs(got - want) / scale, initial=0.0))
    if not err <= 1e-13:
        return None, (
            f"the gains map differs from law.parameters() by {err:.1e} relative: "
            "set the parameters directly"
        )
    return GainMap(fields, targets, fn, err), "ok"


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
        param_docs: parameter name → its meaning, from the law (:meth:`Law.parameter_docs`).
        summary: the first line of the law class's own docstring ("" if it has none).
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
    param_docs: dict[str, str] = field(default_factory=dict)
    summary: str = ""

    def param_doc(self, name: str) -> str:
        """The meaning of parameter ``name`` (the law's own text, or "undocumented")."""
        text = self.param_docs.get(name)
        return text or f"undocumented (document it in {self.law_class}.parameters)"

    @property
    def law_class(self) -> str:
        return type(self.law).__name__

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
    u, signals, x_next = checked_update(law, CASADI, xs, Inputs(law.name, inputs, ys), r, ps, first)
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
        param_docs={k: str(v) for k, v in law.parameter_docs().items()},
        summary=_summary(law),
    )


def _summary(law: Law) -> str:
    """The first line of the law class's own docstring (not one inherited from Law)."""
    doc = type(law).__dict__.get("__doc__") or ""
    lines = [line.strip() for line in doc.strip().splitlines()]
    return lines[0] if lines and lines[0] else ""
