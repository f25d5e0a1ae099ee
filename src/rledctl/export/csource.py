"""The text of an exported artefact: the hand-written C API around CasADi's generated code,
the example, the timing program and the Makefile (the README is :mod:`rledctl.export.readme`).

Everything is generated from a :class:`~rledctl.export.trace.TracedLaw` and a
:class:`Description` of where it came from. The C is C99 with no heap, no static mutable
data (re-entrant: one state per controller instance) and no header beyond ``<stddef.h>``
and ``<math.h>``; the only file not written here is ``<name>_law.c``/``.h``, CasADi's
``CodeGenerator`` output (post-processed by :func:`casadi_source`, here).

The module reads top to bottom: the API's vocabulary (return codes, the gains' docs,
:class:`Description`, the state layout), ``<name>_controller.h`` (:func:`controller_h`),
``<name>_controller.c`` (:func:`controller_c`), ``main.c``, ``timing.c`` and the Makefile
(:func:`example_c`, :func:`timing_c`, :func:`makefile`, what it builds: :func:`build_outputs`),
and CasADi's source checked and post-processed (:func:`casadi_source`).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca

from rledctl.errors import ConfigError
from rledctl.export.trace import Field, TracedLaw, exact_literal
from rledctl.symbolic.codegen import one_select_if_else

__all__ = [
    "ERRORS",
    "GAIN_DOC",
    "INPUT_DOC",
    "error_codes",
    "Description",
    "StateOffsets",
    "inputs_in_c_order",
    "controller_h",
    "controller_c",
    "example_c",
    "makefile",
    "build_outputs",
    "timing_c",
    "casadi_source",
]


#: Return codes of the C API: (suffix, value, meaning).
ERRORS = (
    ("OK", 0, "success"),
    ("ERR_NULL", -1, "a required pointer argument is NULL"),
    ("ERR_SIZE", -2, "state buffer of the wrong size, or a vector of the wrong length"),
    (
        "ERR_NOT_INIT",
        -3,
        "the state was not initialised by _init / _init_ref (or is another export's)",
    ),
    ("ERR_SAMPLE", -4, "k is neither the current sample (repeat) nor the next one"),
    ("ERR_NONFINITE", -5, "u is not finite (a NaN/inf input or an overflow); u is still written"),
    ("ERR_VALUE", -6, "a gain is out of range (gamma, boundary_layer must be > 0)"),
    ("ERR_EVAL", -7, "the generated function reported an error"),
)


def error_codes(tl: TracedLaw) -> tuple[tuple[str, int, str], ...]:
    """:data:`ERRORS` as they apply to ``tl``: ``ERR_VALUE`` (raised only by the gains map
    of the redesign and su1995) is said to be unused by a law without one."""
    if tl.gains is not None:
        return ERRORS
    unused = "not returned by this controller (it has no gains map)"
    return tuple((s, v, unused if s == "ERR_VALUE" else m) for s, v, m in ERRORS)


#: The measurements in C argument order: (name, unit, meaning).
INPUT_DOC = {
    "q": ("rad (m for prismatic joints)", "measured joint positions q_k"),
    "I": ("A", "measured motor currents I_k"),
    "q_dot": ("rad/s (m/s)", "measured joint velocities (only laws that declare it)"),
}


_INPUT_ORDER = ("q", "I", "q_dot")


#: What the raw gains of the gains map mean.
GAIN_DOC = {
    "gamma": "gamma > 0 of eqs. (6)-(15)",
    "kappa": "kappa of eqs. (6), (10)",
    "Gamma": "Gamma per joint [A/rad]",
    "sigma": "sigma >= 0, adaptation gain of eq. (9)",
    "eta": "eta_1..3 >= 0 of eqs. (18)-(20)",
    "boundary_layer": "epsilon > 0 [A] of sat(I_tilde/epsilon)",
    "zero_w": "1: w_bar(0) = -gamma^2 q_tilde(0) (w(0) = 0); 0: w_bar(0) = 0",
}


_HEADER_SLOTS = 4  # magic, k, first (of the state x_before), reserved


@dataclass(frozen=True)
class Description:
    """Where an export came from (for the comments, README and manifest)."""

    scenario: str
    law: str
    robot: str
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    Ts: float
    alpha_names: tuple[str, ...] = ()
    trajectory: str = ""
    version: str = ""
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class StateOffsets:
    """Offsets of the blocks of ``<name>_state.opaque_`` (doubles)."""

    x: int
    xb: int
    p: int
    u: int
    I_d: int
    alpha: int
    delta: int
    w: int
    doubles: int
    magic: int

    @classmethod
    def of(cls, tl: TracedLaw, magic: int, work: int = 0) -> StateOffsets:
        """The layout of ``tl``'s state with ``work`` doubles of CasADi work vector last."""
        x = _HEADER_SLOTS
        xb = x + tl.nx
        p = xb + tl.nx
        u = p + tl.np_
        I_d = u + tl.n
        alpha = I_d + tl.n
        delta = alpha + tl.n_alpha
        w = delta + tl.n_delta
        end = w + int(work)
        return cls(x, xb, p, u, I_d, alpha, delta, w, max(end, _HEADER_SLOTS + 1), magic)


def inputs_in_c_order(tl: TracedLaw) -> tuple[str, ...]:
    """The declared measurements in C argument order (q, I, q_dot; only those declared)."""
    return tuple(k for k in _INPUT_ORDER if k in tl.inputs)


def _c_comment(text: str) -> str:
    return text.replace("*/", "* /")


def _meas_args(tl: TracedLaw, suffix: str = "") -> str:
    M = tl.name.upper()
    return ", ".join(f"const double {k}{suffix}[{M}_N]" for k in inputs_in_c_order(tl))


def _defines(rows) -> str:
    """Aligned ``#define NAME value /* comment */`` lines."""
    width = min(max(len(f"#define {name} {value}") for name, value, _ in rows) + 2, 44)
    return "\n".join(
        f"#define {name} {value}".ljust(width - 1) + f" /* {_c_comment(str(doc))} */"
        for name, value, doc in rows
    )


def _struct(fields: tuple[Field, ...], doc: Callable[[str], str | None], indent: str = "  ") -> str:
    rows = []
    for f in fields:
        if f.size == 0:
            continue
        decl = f"double {f.name};" if f.size == 1 else f"double {f.name}[{f.size}];"
        meaning = doc(f.name) or ""
        rows.append(f"{indent}{decl:<34} /* {_c_comment(meaning)} */")
    if not rows:
        rows.append(f"{indent}double unused_;                    /* the law has none */")
    return "\n".join(rows)


def _ref_args(tl: TracedLaw) -> str:
    M = tl.name.upper()
    return ", ".join(f"const double {k}[{M}_N]" for k in ("q_d", "qd_dot", "qd_ddot", "qd_dddot"))


def controller_h(tl: TracedLaw, desc: Description, layout: StateOffsets) -> str:
    """``<name>_controller.h``: sizes, return codes, the state and parameter structs, the API."""
    P, M = tl.name, tl.name.upper()
    n = tl.n
    joints = ", ".join(f"{i}: {j}" for i, j in enumerate(desc.joint_names))
    has_ref = tl.ref_fn is not None
    gains = tl.gains
    errors = _defines(
        [(f"{M}_{suffix}", f"({value})", meaning) for suffix, value, meaning in error_codes(tl)]
    )
    sizes = _defines(
        [
            (f"{M}_N", n, "joints"),
            (f"{M}_TS", exact_literal(desc.Ts), "sample period Ts [s] (t_k = k Ts)"),
            (f"{M}_N_ALPHA", tl.n_alpha, "entries of alpha_hat"),
            (f"{M}_N_DELTA", tl.n_delta, "entries of delta_hat"),
            (f"{M}_N_PARAMS", tl.np_, f"doubles in {P}_params"),
            (f"{M}_N_LAW_STATE", tl.nx, "doubles of the law's own state"),
            (f"{M}_HAS_REFERENCE", int(has_ref), f"1: {P}_init, {P}_step (q_d inside)"),
            (f"{M}_HAS_GAINS", int(gains is not None), f"1: {P}_gains, {P}_params_from_gains"),
            (f"{M}_MEASURES_Q_DOT", int("q_dot" in tl.inputs), "1: the law reads q_dot"),
            (f"{M}_STATE_DOUBLES", layout.doubles, f"doubles in {P}_state"),
            (
                f"{M}_STATE_SIZE",
                f"((size_t) {M}_STATE_DOUBLES * sizeof(double))",
                f"bytes of {P}_state",
            ),
        ]
    )
    meas0 = _meas_args(tl, "0")
    meas = _meas_args(tl)
    ref = _ref_args(tl)
    ref0 = ref.replace("q_d[", "q_d0[").replace("qd_dot[", "qd_dot0[")
    ref0 = ref0.replace("qd_ddot[", "qd_ddot0[").replace("qd_dddot[", "qd_dddot0[")
    parts = [
        f"""/* {P}_controller.h: the '{desc.law}' controller of '{_c_comment(desc.scenario)}'
 * ({desc.robot}), exported by rledctl {desc.version} from the same law the simulator runs.
 *
 * C99, no heap allocation, no static mutable data (one {P}_state per controller
 * instance), no dependency beyond libm. Joints, in this order: {joints}.
 * Units: SI (rad, rad/s, A, V, s). See README.md. Generated: re-export instead of editing.
 */
#ifndef {M}_CONTROLLER_H
#define {M}_CONTROLLER_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {{
#endif

{sizes}

{errors}

/* The controller's state: opaque, of known size; no pointer inside (may be copied). */
typedef struct {P}_state {{
  double opaque_[{M}_STATE_DOUBLES];
}} {P}_state;

/* The law's parameters (the scenario's values: {P}_default_params); change them at run
 * time with {P}_get_params / {P}_set_params between two samples. */
typedef struct {P}_params {{
{_struct(tl.params, tl.param_doc)}
}} {P}_params;
"""
    ]
    if gains is not None:
        parts.append(
            f"""
#define {M}_N_GAINS {gains.size}
/* The raw gains the parameters derive from (the scenario's values: {P}_default_gains). */
typedef struct {P}_gains {{
{_struct(gains.fields, GAIN_DOC.get)}
}} {P}_gains;
"""
        )
    parts.append(
        f"""
/* The scenario's parameters. */
void {P}_default_params({P}_params *p);

/* Reset the state and run sample 0 (t = 0: the law initialises from this first
 * measurement). p: NULL for the defaults. size: sizeof(*s) (checked: {M}_STATE_SIZE).
 * u0: the voltage of sample 0 [V] (may be NULL). Returns {M}_OK or an error code. */
"""
    )
    if has_ref:
        parts.append(
            f"int {P}_init({P}_state *s, size_t size, const {P}_params *p,\n"
            f"    {meas0}, double u0[{M}_N]);\n\n"
            f"/* Sample k at t = k {M}_TS, the scenario's reference computed inside: u [V].\n"
            " * k = the last sample + 1 advances; k = the last sample recomputes it\n"
            " * (no advance); another k is an error. */\n"
            f"int {P}_step({P}_state *s, long long k, {meas}, double u[{M}_N]);\n\n"
        )
    parts.append(
        f"/* The same with the reference given (e.g. by a planner): q_d [rad], qd_dot [rad/s],\n"
        f" * qd_ddot [rad/s^2], qd_dddot [rad/s^3] at the sample. _step_ref always advances. */\n"
        f"int {P}_init_ref({P}_state *s, size_t size, const {P}_params *p,\n"
        f"    {meas0},\n    {ref0}, double u0[{M}_N]);\n"
        f"int {P}_step_ref({P}_state *s, {meas},\n    {ref}, double u[{M}_N]);\n"
    )
    parts.append(
        f"""
/* Parameters at run time (take effect at the next sample). */
int {P}_get_params(const {P}_state *s, {P}_params *p);
int {P}_set_params({P}_state *s, const {P}_params *p);
/* The same as flat vectors of {M}_N_PARAMS doubles (order: README.md); count is checked. */
int {P}_get_param_vector(const {P}_state *s, double *values, size_t count);
int {P}_set_param_vector({P}_state *s, const double *values, size_t count);
"""
    )
    if gains is not None:
        parts.append(
            f"""
/* The scenario's raw gains, and the parameters they determine: overwrites the derived
 * fields of p (the others, e.g. theta_min/max, L0, R0, Ke0, are left as they are). */
void {P}_default_gains({P}_gains *g);
int {P}_params_from_gains(const {P}_gains *g, {P}_params *p);
"""
        )
    parts.append(
        f"""
/* Monitoring: the signals of the last sample. */
int {P}_alpha_hat(const {P}_state *s, double alpha_hat[]);  /* {M}_N_ALPHA values */
int {P}_delta_hat(const {P}_state *s, double delta_hat[]);  /* {M}_N_DELTA values */
int {P}_current_demand(const {P}_state *s, double I_d[{M}_N]);   /* I_d [A] */
long long {P}_sample(const {P}_state *s);   /* k of the last sample, -1 if not initialised */
const char *{P}_strerror(int code);

#ifdef __cplusplus
}} /* extern "C" */
#endif

#endif /* {M}_CONTROLLER_H */
"""
    )
    return "".join(parts)


def _array(values, per_line: int = 4) -> str:
    vals = [exact_literal(v) for v in values] or ["0.0"]
    rows = [", ".join(vals[i : i + per_line]) for i in range(0, len(vals), per_line)]
    return "{\n  " + ",\n  ".join(rows) + "\n}"


def _copy_fields(fields: tuple[Field, ...], struct: str, flat: str, to_flat: bool) -> str:
    """C statements copying each field between the struct ``struct->field`` and the flat
    ``flat[offset + i]``: into the flat vector (``to_flat``) or back into the struct."""
    out = []
    for f in fields:
        if f.size == 1:
            pair = (f"{struct}->{f.name}", f"{flat}[{f.offset}]")
        elif f.size > 1:
            pair = (f"{struct}->{f.name}[i]", f"{flat}[{f.offset} + i]")
        else:
            continue
        src, dst = pair if to_flat else pair[::-1]
        loop = f"for (i = 0; i < {f.size}; ++i) " if f.size > 1 else ""
        out.append(f"  {loop}{dst} = {src};")
    return "\n".join(out)


def _uses_i(fields: tuple[Field, ...]) -> bool:
    return any(f.size > 1 for f in fields)


def controller_c(tl: TracedLaw, desc: Description, layout: StateOffsets) -> str:
    """``<name>_controller.c``: the API of :func:`controller_h` over ``<name>_law``."""
    P, M, L = tl.name, tl.name.upper(), layout
    law = f"{P}_law"
    has_ref = tl.ref_fn is not None
    order = inputs_in_c_order(tl)
    n_in = tl.law_fn.n_in()
    # casadi argument index of each input (x, <law.inputs...>, t, q_d, ..., p, first)
    arg_index = {"x": 0}
    for i, k in enumerate(tl.inputs):
        arg_index[k] = 1 + i
    base = 1 + len(tl.inputs)
    for i, k in enumerate(("t", "q_d", "qd_dot", "qd_ddot", "qd_dddot")):
        arg_index[k] = base + i
    arg_index["p"], arg_index["first"] = base + 5, base + 6
    assert n_in == base + 7
    meas_params = ", ".join(f"const double *{k}" for k in order)
    meas_names = ", ".join(order)
    meas_null = " || ".join(f"!{k}" for k in order)
    meas0_null = " || ".join(f"!{k}0" for k in order)
    meas0_names = ", ".join(f"{k}0" for k in order)
    set_meas = "\n".join(f"  arg[{arg_index[k]}] = {k};" for k in order)
    i_decl_p = "  int i;\n" if _uses_i(tl.params) else ""
    pack_p = _copy_fields(tl.params, "p", "d", to_flat=True)
    unpack_p = _copy_fields(tl.params, "p", "d", to_flat=False)
    defaults = f"static const double p0_[{max(tl.np_, 1)}] = {_array(tl.p0)};"
    x0 = f"static const double x0_[{max(tl.nx, 1)}] = {_array(tl.x0)};"
    errors = "\n".join(
        f'    case {M}_{suffix}: return "{meaning}";' for suffix, _value, meaning in error_codes(tl)
    )
    parts = [
        f"""/* {P}_controller.c: the C API of the '{desc.law}' controller (see {P}_controller.h).
 * Generated by rledctl {desc.version}; the law itself is {law}.c (CasADi's code generator,
 * traced from the same Law.update the simulator runs). Do not edit: re-export. */
#include "{P}_controller.h"
#include "{law}.h"

#include <math.h>

/* {P}_state.opaque_ layout (doubles) */
#define MAGIC_ {float(L.magic)!r}   /* identifies an initialised state of this export */
#define K_ 1                       /* index k of the last sample */
#define FIRST_ 2                   /* first-sample flag the last sample received */
#define X_ {L.x}                      /* law state after the last sample ({tl.nx}) */
#define XB_ {L.xb}                     /* law state the last sample received ({tl.nx}) */
#define P_ {L.p}                      /* parameters ({tl.np_}) */
#define U_ {L.u}                      /* u of the last sample ({tl.n}) */
#define ID_ {L.I_d}                     /* I_d of the last sample ({tl.n}) */
#define ALPHA_ {L.alpha}                  /* alpha_hat of the last sample ({tl.n_alpha}) */
#define DELTA_ {L.delta}                  /* delta_hat of the last sample ({tl.n_delta}) */
#define W_ {L.w}                      /* CasADi's work vector ({L.doubles - L.w}) */

#define SZ_ARG_ ({law}_SZ_ARG > 0 ? {law}_SZ_ARG : 1)
#define SZ_RES_ ({law}_SZ_RES > 0 ? {law}_SZ_RES : 1)

typedef char {P}_casadi_real_is_double_[(sizeof(casadi_real) == sizeof(double)) ? 1 : -1];

{defaults}   /* {P}_default_params, flat */
{x0}   /* the law's initial state */

static void copy_(double *dst, const double *src, int count) {{
  int i;
  for (i = 0; i < count; ++i) dst[i] = src[i];
}}

static int ready_(const {P}_state *s) {{
  return s != 0 && s->opaque_[0] == MAGIC_;
}}

static int finite_(const double *v, int count) {{
  int i;
  for (i = 0; i < count; ++i) {{
    if (!isfinite(v[i])) return 0;
  }}
  return 1;
}}

/* One sample of the law from the state at XB_ with the flag at FIRST_: u, X_, signals. */
static int sample_({P}_state *s, {meas_params}, const double *ref, double *u) {{
  double *d = s->opaque_;
  double t = d[K_] * {M}_TS;
  const casadi_real *arg[SZ_ARG_];
  casadi_real *res[SZ_RES_];
  arg[{arg_index["x"]}] = d + XB_;
{set_meas}
  arg[{arg_index["t"]}] = &t;
  arg[{arg_index["q_d"]}] = ref;
  arg[{arg_index["qd_dot"]}] = ref + {M}_N;
  arg[{arg_index["qd_ddot"]}] = ref + 2 * {M}_N;
  arg[{arg_index["qd_dddot"]}] = ref + 3 * {M}_N;
  arg[{arg_index["p"]}] = d + P_;
  arg[{arg_index["first"]}] = d + FIRST_;
  res[0] = d + U_;
  res[1] = d + X_;
  res[2] = d + ID_;
  res[3] = d + ALPHA_;
  res[4] = d + DELTA_;
  if ({law}(arg, res, 0, d + W_, 0)) return {M}_ERR_EVAL;
  if (u) copy_(u, d + U_, {M}_N);
  return finite_(d + U_, {M}_N) ? {M}_OK : {M}_ERR_NONFINITE;
}}

static int reset_({P}_state *s, size_t size, const {P}_params *p) {{
  double *d;
  int i;
  if (!s) return {M}_ERR_NULL;
  if (size != {M}_STATE_SIZE) return {M}_ERR_SIZE;
  d = s->opaque_;
  for (i = 0; i < {M}_STATE_DOUBLES; ++i) d[i] = 0.0;
  copy_(d + XB_, x0_, {M}_N_LAW_STATE);
  copy_(d + X_, x0_, {M}_N_LAW_STATE);
  copy_(d + P_, p0_, {M}_N_PARAMS);
  d[K_] = 0.0;
  d[FIRST_] = 1.0;
  d[0] = MAGIC_;
  if (p) return {P}_set_params(s, p);
  return {M}_OK;
}}

static void advance_({P}_state *s) {{
  double *d = s->opaque_;
  copy_(d + XB_, d + X_, {M}_N_LAW_STATE);
  d[FIRST_] = 0.0;
  d[K_] += 1.0;
}}

void {P}_default_params({P}_params *p) {{
  const double *d = p0_;
{i_decl_p if unpack_p else ""}  if (!p) return;
{unpack_p if unpack_p else "  (void) d;"}
}}
"""
    ]
    if has_ref:
        ref_fn = f"{P}_reference"
        parts.append(
            f"""
/* q_d, qd_dot, qd_ddot, qd_dddot (4 N doubles) of the scenario's trajectory at t. */
static int reference_({P}_state *s, double t, double *ref) {{
  const casadi_real *arg[{ref_fn}_SZ_ARG > 0 ? {ref_fn}_SZ_ARG : 1];
  casadi_real *res[{ref_fn}_SZ_RES > 0 ? {ref_fn}_SZ_RES : 1];
  arg[0] = &t;
  res[0] = ref;
  res[1] = ref + {M}_N;
  res[2] = ref + 2 * {M}_N;
  res[3] = ref + 3 * {M}_N;
  return {ref_fn}(arg, res, 0, s->opaque_ + W_, 0) ? {M}_ERR_EVAL : {M}_OK;
}}

int {P}_init({P}_state *s, size_t size, const {P}_params *p,
    {_meas_args(tl, "0")}, double u0[{M}_N]) {{
  double ref[4 * {M}_N];
  int rc;
  if (!s || {meas0_null}) return {M}_ERR_NULL;
  rc = reset_(s, size, p);
  if (rc) return rc;
  if (reference_(s, 0.0, ref)) return {M}_ERR_EVAL;
  return sample_(s, {meas0_names}, ref, u0);
}}

int {P}_step({P}_state *s, long long k, {_meas_args(tl)}, double u[{M}_N]) {{
  double ref[4 * {M}_N];
  double *d;
  if (!s || {meas_null} || !u) return {M}_ERR_NULL;
  if (!ready_(s)) return {M}_ERR_NOT_INIT;
  d = s->opaque_;
  if ((double) k == d[K_] + 1.0) {{
    advance_(s);
  }} else if ((double) k != d[K_]) {{
    return {M}_ERR_SAMPLE;
  }}
  if (reference_(s, d[K_] * {M}_TS, ref)) return {M}_ERR_EVAL;
  return sample_(s, {meas_names}, ref, u);
}}
"""
        )
    parts.append(
        f"""
static void pack_ref_(double *ref, const double *q_d, const double *qd_dot,
                      const double *qd_ddot, const double *qd_dddot) {{
  copy_(ref, q_d, {M}_N);
  copy_(ref + {M}_N, qd_dot, {M}_N);
  copy_(ref + 2 * {M}_N, qd_ddot, {M}_N);
  copy_(ref + 3 * {M}_N, qd_dddot, {M}_N);
}}

int {P}_init_ref({P}_state *s, size_t size, const {P}_params *p,
    {_meas_args(tl, "0")},
    const double q_d0[{M}_N], const double qd_dot0[{M}_N], const double qd_ddot0[{M}_N],
    const double qd_dddot0[{M}_N], double u0[{M}_N]) {{
  double ref[4 * {M}_N];
  int rc;
  if (!s || {meas0_null} || !q_d0 || !qd_dot0 || !qd_ddot0 || !qd_dddot0) return {M}_ERR_NULL;
  rc = reset_(s, size, p);
  if (rc) return rc;
  pack_ref_(ref, q_d0, qd_dot0, qd_ddot0, qd_dddot0);
  return sample_(s, {meas0_names}, ref, u0);
}}

int {P}_step_ref({P}_state *s, {_meas_args(tl)},
    const double q_d[{M}_N], const double qd_dot[{M}_N], const double qd_ddot[{M}_N],
    const double qd_dddot[{M}_N], double u[{M}_N]) {{
  double ref[4 * {M}_N];
  if (!s || {meas_null} || !q_d || !qd_dot || !qd_ddot || !qd_dddot || !u) return {M}_ERR_NULL;
  if (!ready_(s)) return {M}_ERR_NOT_INIT;
  advance_(s);
  pack_ref_(ref, q_d, qd_dot, qd_ddot, qd_dddot);
  return sample_(s, {meas_names}, ref, u);
}}

int {P}_get_params(const {P}_state *s, {P}_params *p) {{
  const double *d;
{i_decl_p}  if (!s || !p) return {M}_ERR_NULL;
  if (!ready_(s)) return {M}_ERR_NOT_INIT;
  d = s->opaque_ + P_;
{unpack_p if unpack_p else "  (void) d;"}
  return {M}_OK;
}}

int {P}_set_params({P}_state *s, const {P}_params *p) {{
  double *d;
{i_decl_p}  if (!s || !p) return {M}_ERR_NULL;
  if (!ready_(s)) return {M}_ERR_NOT_INIT;
  d = s->opaque_ + P_;
{pack_p if pack_p else "  (void) d;"}
  return {M}_OK;
}}

int {P}_get_param_vector(const {P}_state *s, double *values, size_t count) {{
  if (!s || (!values && count)) return {M}_ERR_NULL;
  if (count != {M}_N_PARAMS) return {M}_ERR_SIZE;
  if (!ready_(s)) return {M}_ERR_NOT_INIT;
  copy_(values, s->opaque_ + P_, {M}_N_PARAMS);
  return {M}_OK;
}}

int {P}_set_param_vector({P}_state *s, const double *values, size_t count) {{
  if (!s || (!values && count)) return {M}_ERR_NULL;
  if (count != {M}_N_PARAMS) return {M}_ERR_SIZE;
  if (!ready_(s)) return {M}_ERR_NOT_INIT;
  copy_(s->opaque_ + P_, values, {M}_N_PARAMS);
  return {M}_OK;
}}

int {P}_alpha_hat(const {P}_state *s, double alpha_hat[]) {{
  if (!s || (!alpha_hat && {M}_N_ALPHA)) return {M}_ERR_NULL;
  if (!ready_(s)) return {M}_ERR_NOT_INIT;
  copy_(alpha_hat, s->opaque_ + ALPHA_, {M}_N_ALPHA);
  return {M}_OK;
}}

int {P}_delta_hat(const {P}_state *s, double delta_hat[]) {{
  if (!s || (!delta_hat && {M}_N_DELTA)) return {M}_ERR_NULL;
  if (!ready_(s)) return {M}_ERR_NOT_INIT;
  copy_(delta_hat, s->opaque_ + DELTA_, {M}_N_DELTA);
  return {M}_OK;
}}

int {P}_current_demand(const {P}_state *s, double I_d[{M}_N]) {{
  if (!s || !I_d) return {M}_ERR_NULL;
  if (!ready_(s)) return {M}_ERR_NOT_INIT;
  copy_(I_d, s->opaque_ + ID_, {M}_N);
  return {M}_OK;
}}

long long {P}_sample(const {P}_state *s) {{
  if (!ready_(s)) return -1;
  return (long long) s->opaque_[K_];
}}

const char *{P}_strerror(int code) {{
  switch (code) {{
{errors}
    default: return "unknown error code";
  }}
}}
"""
    )
    if tl.gains is not None:
        parts.append(_gains_c(tl))
    return "".join(parts)


def _gains_c(tl: TracedLaw) -> str:
    P, M = tl.name, tl.name.upper()
    gm = tl.gains
    fn = f"{P}_gain_map"
    by_name = {f.name: f for f in tl.params}
    scatter, offset = [], 0
    for k in gm.targets:
        f = by_name[k]
        if f.size == 1:
            scatter.append(f"  p->{k} = out[{offset}];")
        elif f.size > 1:
            scatter.append(f"  for (i = 0; i < {f.size}; ++i) p->{k}[i] = out[{offset} + i];")
        offset += f.size
    g0 = f"static const double g0_[{max(gm.size, 1)}] = {_array(_flat(gm.fields))};"
    checks = ["  if (!(g->gamma > 0.0)) return " + f"{M}_ERR_VALUE;"]
    if any(f.name == "boundary_layer" for f in gm.fields):
        checks.append(f"  if (!(g->boundary_layer > 0.0)) return {M}_ERR_VALUE;")
    return f"""
{g0}   /* {P}_default_gains, flat */

void {P}_default_gains({P}_gains *g) {{
  const double *d = g0_;
{"  int i;" if _uses_i(gm.fields) else ""}
  if (!g) return;
{_copy_fields(gm.fields, "g", "d", to_flat=False)}
}}

int {P}_params_from_gains(const {P}_gains *g, {P}_params *p) {{
  double flat[{max(gm.size, 1)}];
  double out[{max(offset, 1)}];
  const casadi_real *arg[{fn}_SZ_ARG > 0 ? {fn}_SZ_ARG : 1];
  casadi_real *res[{fn}_SZ_RES > 0 ? {fn}_SZ_RES : 1];
  casadi_real w[{fn}_SZ_W > 0 ? {fn}_SZ_W : 1];
  double *d = flat;
  int i;
  if (!g || !p) return {M}_ERR_NULL;
{chr(10).join(checks)}
{_copy_fields(gm.fields, "g", "d", to_flat=True)}
  if (!finite_(flat, {M}_N_GAINS)) return {M}_ERR_VALUE;
  arg[0] = flat;
  res[0] = out;
  if ({fn}(arg, res, 0, w, 0)) return {M}_ERR_EVAL;
  if (!finite_(out, {offset})) return {M}_ERR_VALUE;
{chr(10).join(scatter)}
  (void) i;
  return {M}_OK;
}}
"""


def _flat(fields: tuple[Field, ...]):
    out = []
    for f in fields:
        out.extend(float(v) for v in f.value)
    return out


def example_c(tl: TracedLaw, desc: Description) -> str:
    """``main.c``: CSV rows of measurements on stdin → CSV rows of u on stdout."""
    P, M = tl.name, tl.name.upper()
    order = inputs_in_c_order(tl)
    has_ref = tl.ref_fn is not None
    n_meas = len(order)
    cols = " ".join(f"{k}_1..{k}_N," for k in order)
    meas_ptrs = ", ".join(f"v + {i} * {M}_N" for i in range(n_meas))
    ref_ptrs = ", ".join(f"v + {n_meas + i} * {M}_N" for i in range(4))
    header_u = ",".join(f"u_{j}" for j in desc.joint_names)
    with_ref = " and, with --ref," if has_ref else " and always (no internal reference),"
    internal = (
        f"""    if (!use_ref) {{
      rc = k == 0 ? {P}_init(&s, sizeof s, NULL, {meas_ptrs}, u)
                  : {P}_step(&s, k, {meas_ptrs}, u);
    }} else"""
        if has_ref
        else "   "
    )
    return f"""/* main.c: try the exported controller without rledctl.
 *
 *   {P}_example [--ref] < samples.csv > u.csv
 *
 * Each input row is one sample k = 0, 1, 2, ... (t_k = k Ts, Ts = {M}_TS s): the columns
 *   {cols.rstrip(",")}
 * (N = {M}_N, joints in the order of README.md){with_ref}
 *   q_d_1..N, qd_dot_1..N, qd_ddot_1..N, qd_dddot_1..N.
 * Blank lines, lines starting with '#' and a header line (not starting with a number) are
 * skipped. Each output row is u_1..u_N [V] of that sample, printed with 17 digits.
 * Row 0 is {P}_init (sample 0), the others {P}_step (or the _ref variants).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "{P}_controller.h"

#define COLS_ ({n_meas + 4} * {M}_N)
#define LINE_ (64 * COLS_ + 256)

static int parse_(const char *p, double *v, int want) {{
  char *end;
  int i;
  for (i = 0; i < want; ++i) {{
    v[i] = strtod(p, &end);
    if (end == p) return -1;
    p = end;
    while (*p == ' ' || *p == '\\t') ++p;
    if (i + 1 < want) {{
      if (*p != ',') return -1;
      ++p;
    }}
  }}
  while (*p == ' ' || *p == '\\t' || *p == '\\r' || *p == '\\n' || *p == ',') ++p;
  return *p == '\\0' ? 0 : -1;
}}

int main(int argc, char **argv) {{
  static char line[LINE_];
  double v[COLS_], u[{M}_N];
  {P}_state s;
  long long k = 0, row = 0;
  int use_ref = {0 if has_ref else 1}, want, rc, j;
  if (argc > 1 && strcmp(argv[1], "--ref") == 0) use_ref = 1;
  else if (argc > 1) {{
    fprintf(stderr, "usage: %s [--ref] < samples.csv\\n", argv[0]);
    return 2;
  }}
  want = ({n_meas} + (use_ref ? 4 : 0)) * {M}_N;
  printf("{header_u}\\n");
  while (fgets(line, sizeof line, stdin)) {{
    char *p = line;
    ++row;
    while (*p == ' ' || *p == '\\t') ++p;
    if (*p == '\\0' || *p == '\\n' || *p == '\\r' || *p == '#') continue;
    if (k == 0 && !(*p == '-' || *p == '+' || *p == '.' || (*p >= '0' && *p <= '9'))) continue;
    if (parse_(p, v, want) != 0) {{
      fprintf(stderr, "line %lld: expected %d comma-separated numbers\\n", row, want);
      return 1;
    }}
{internal} {{
      rc = k == 0 ? {P}_init_ref(&s, sizeof s, NULL, {meas_ptrs}, {ref_ptrs}, u)
                  : {P}_step_ref(&s, {meas_ptrs}, {ref_ptrs}, u);
    }}
    if (rc != {M}_OK && rc != {M}_ERR_NONFINITE) {{
      fprintf(stderr, "line %lld: %s\\n", row, {P}_strerror(rc));
      return 1;
    }}
    for (j = 0; j < {M}_N; ++j) printf(j ? ",%.17g" : "%.17g", u[j]);
    printf("\\n");
    ++k;
  }}
  return 0;
}}
"""


def timing_c(tl: TracedLaw, desc: Description) -> str:
    """``timing.c``: the CPU time of one step (median of repeats of many samples)."""
    P, M = tl.name, tl.name.upper()
    order = inputs_in_c_order(tl)
    has_ref = tl.ref_fn is not None
    n_meas = len(order)
    meas = ", ".join(f"in + ({n_meas} * j + {i}) * {M}_N" for i in range(n_meas))
    meas0 = meas.replace("j", "0")
    if has_ref:
        first = f"{P}_init(&s, sizeof s, NULL, {meas0}, u)"
        step = f"{P}_step(&s, k, {meas}, u)"
    else:
        first = f"{P}_init_ref(&s, sizeof s, NULL, {meas0}, ref, ref, ref, ref, u)"
        step = f"{P}_step_ref(&s, {meas}, ref, ref, ref, ref, u)"
    variant = f"{P}_step" if has_ref else f"{P}_step_ref"
    return f"""/* timing.c: CPU time per {variant} (thread CPU clock), median of repeats.
 *   {P}_timing [samples [repeats]]   prints one line: ns_per_step=<median> min=<min> samples=<n>
 * The measurements are the defaults' neighbourhood (q = 0.01 sin(...), I = 0.1 cos(...)):
 * the generated code is branch-free but for the projection, so any input costs the same. */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "{P}_controller.h"

#define BLOCK_ 64

static double now_(void) {{
  struct timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return (double) ts.tv_sec + 1e-9 * (double) ts.tv_nsec;
}}

static int cmp_(const void *a, const void *b) {{
  double x = *(const double *) a, y = *(const double *) b;
  return (x > y) - (x < y);
}}

int main(int argc, char **argv) {{
  static double in[BLOCK_ * {n_meas} * {M}_N];
  double ref[{M}_N] = {{0}}, u[{M}_N], times[64], sink = 0.0;
  {P}_state s;
  long long k = 0, samples = argc > 1 ? atoll(argv[1]) : 100000;
  int repeats = argc > 2 ? atoi(argv[2]) : 7, r, i, j, code;
  if (samples < 1) samples = 1;
  if (repeats < 1) repeats = 1;
  if (repeats > 64) repeats = 64;
  for (j = 0; j < BLOCK_; ++j) {{
    for (i = 0; i < {n_meas} * {M}_N; ++i) in[j * {n_meas} * {M}_N + i] = 0.01 * sin(0.1 * j + i);
  }}
  (void) ref;
  for (r = 0; r < repeats; ++r) {{
    double t0;
    long long m;
    if ((code = {first}) != {M}_OK) {{
      fprintf(stderr, "code=%d sample=0: %s\\n", code, {P}_strerror(code));
      return 1;
    }}
    k = 0;
    t0 = now_();
    for (m = 0; m < samples; ++m) {{
      j = (int) (m % BLOCK_);
      ++k;
      if ((code = {step}) < {M}_ERR_SAMPLE) {{
        fprintf(stderr, "code=%d sample=%lld: %s\\n", code, k, {P}_strerror(code));
        return 1;
      }}
      sink += u[0];
    }}
    times[r] = (now_() - t0) / (double) samples;
  }}
  qsort(times, (size_t) repeats, sizeof times[0], cmp_);
  printf("ns_per_step=%.2f min=%.2f samples=%lld repeats=%d sink=%g\\n",
         1e9 * times[repeats / 2], 1e9 * times[0], samples, repeats, sink);
  return 0;
}}
"""


def build_outputs(name: str) -> tuple[str, ...]:
    """The files ``make all shared`` of :func:`makefile` writes for prefix ``name``, each
    after the files it is made from (the objects, then the libraries and the example)."""
    return (
        f"{name}_law.o",
        f"{name}_controller.o",
        "main.o",
        f"lib{name}.a",
        f"lib{name}.so",
        f"{name}_example",
    )


def makefile(tl: TracedLaw) -> str:
    """The Makefile: static library, shared library (same objects), example, timing."""
    P = tl.name
    return f"""# Builds the exported '{P}' controller: make (static library + example), make shared
# (lib{P}.so from the same objects), make timing (CPU time per step), make clean.
# The objects are built once, position-independent, and go into both libraries: the
# shared one is what rledctl's harness loads, the static one what a drive links.
CC ?= cc
AR ?= ar
CFLAGS = -std=c99 -Wall -Wextra -Werror -O2 -ffp-contract=off -fPIC
EXTRA_CFLAGS ?=
LDLIBS = -lm

OBJS = {P}_law.o {P}_controller.o
HEADERS = {P}_controller.h {P}_law.h

.PHONY: all shared timing clean

all: lib{P}.a {P}_example

shared: lib{P}.so

timing: {P}_timing
\t./{P}_timing

lib{P}.a: $(OBJS)
\t$(AR) rcs $@ $(OBJS)

lib{P}.so: $(OBJS)
\t$(CC) -shared -o $@ $(OBJS) $(LDLIBS)

{P}_example: main.o lib{P}.a
\t$(CC) -o $@ main.o lib{P}.a $(LDLIBS)

{P}_timing: timing.o lib{P}.a
\t$(CC) -o $@ timing.o lib{P}.a $(LDLIBS)

%.o: %.c $(HEADERS)
\t$(CC) $(CFLAGS) $(EXTRA_CFLAGS) -c -o $@ $<

clean:
\trm -f *.o lib{P}.a lib{P}.so {P}_example {P}_timing
"""


_PRAGMAS = """\
/* rledctl: CasADi's generated functions take (arg, res, iw, w, mem) whether they use them
   or not; silence only that warning, only in this file, so -Wall -Wextra -Werror holds. */
#if defined(__GNUC__) || defined(__clang__)
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
"""


_ALLOWED_INCLUDES = {"<math.h>"}


_HEAP = re.compile(r"\b(malloc|calloc|realloc|free|alloca)\s*\(")


def casadi_source(tl: TracedLaw, out_dir: Path) -> tuple[Path, Path, dict[str, dict[str, int]]]:
    """Write ``<name>_law.c``/``.h`` with CasADi's ``CodeGenerator`` (``with_header``,
    ``casadi_real`` = double, ``casadi_int`` = long long), check them — no heap, no include
    beyond ``<math.h>``, no integer work vector —, each if_else one select
    (:func:`~rledctl.symbolic.codegen.one_select_if_else`: the same doubles), and return the
    work sizes of each
    function (``SZ_ARG``, ``SZ_RES``, ``SZ_IW``, ``SZ_W`` of the generated header: the
    ``_work`` variant, whose double work vector then lives in the controller's state).

    Raises:
        ConfigError: the generated code allocates, includes another header or needs an
            integer work vector (one line naming what).
    """
    name = f"{tl.name}_law"
    opts = {"with_header": True, "casadi_real": "double", "casadi_int": "long long int"}
    cg = ca.CodeGenerator(f"{name}.c", opts)
    for fn in tl.functions():
        cg.add(fn)
    out_dir = Path(out_dir)
    cg.generate(str(out_dir) + "/")
    c_path, h_path = out_dir / f"{name}.c", out_dir / f"{name}.h"
    text = c_path.read_text()
    for inc in re.findall(r"#include\s+(\S+)", text):
        if inc not in _ALLOWED_INCLUDES:
            raise ConfigError(f"export: CasADi's generated code includes {inc} (only libm allowed)")
    if _HEAP.search(text):
        raise ConfigError("export: CasADi's generated code allocates memory (heap): refused")
    header = h_path.read_text()
    work: dict[str, dict[str, int]] = {}
    for fn in tl.functions():
        sizes = {}
        for key in ("SZ_ARG", "SZ_RES", "SZ_IW", "SZ_W"):
            m = re.search(rf"#define {re.escape(fn.name())}_{key} (\d+)", header)
            if m is None:
                raise ConfigError(f"export: CasADi's header has no {fn.name()}_{key}")
            sizes[key] = int(m.group(1))
        if sizes["SZ_IW"]:
            raise ConfigError(
                f"export: {fn.name()} needs an integer work vector ({sizes['SZ_IW']}): refused"
            )
        work[fn.name()] = sizes
    text = one_select_if_else(text)  # each if_else one select, the same doubles
    lines = text.splitlines(keepends=True)
    # after CasADi's leading comment block
    cut = next(i for i, line in enumerate(lines) if line.startswith("#ifdef __cplusplus"))
    c_path.write_text("".join(lines[:cut]) + _PRAGMAS + "".join(lines[cut:]))
    return c_path, h_path, work
