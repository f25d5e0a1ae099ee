"""``<name>_controller.h``: the exported controller's header.

Sizes and return codes as ``#define`` lines, the opaque state, the parameter and gain
structs (each field commented with its meaning) and the declarations of the API.
"""

from __future__ import annotations

from rledctl.export.c_api import (
    ERRORS,
    GAIN_DOC,
    PARAM_DOC,
    Description,
    Layout,
    _c_comment,
    _meas_args,
)
from rledctl.export.trace import Field, TracedLaw, exact_literal

__all__ = ["controller_h"]


def _defines(rows) -> str:
    """Aligned ``#define NAME value /* comment */`` lines."""
    width = min(max(len(f"#define {name} {value}") for name, value, _ in rows) + 2, 44)
    return "\n".join(
        f"#define {name} {value}".ljust(width - 1) + f" /* {_c_comment(str(doc))} */"
        for name, value, doc in rows
    )


def _struct(fields: tuple[Field, ...], doc: dict[str, str], indent: str = "  ") -> str:
    rows = []
    for f in fields:
        if f.size == 0:
            continue
        decl = f"double {f.name};" if f.size == 1 else f"double {f.name}[{f.size}];"
        meaning = doc.get(f.name, "law parameter")
        rows.append(f"{indent}{decl:<34} /* {_c_comment(meaning)} */")
    if not rows:
        rows.append(f"{indent}double unused_;                    /* the law has none */")
    return "\n".join(rows)


def _ref_args(tl: TracedLaw) -> str:
    M = tl.name.upper()
    return ", ".join(f"const double {k}[{M}_N]" for k in ("q_d", "qd_dot", "qd_ddot", "qd_dddot"))


def controller_h(tl: TracedLaw, desc: Description, layout: Layout) -> str:
    """``<name>_controller.h``: sizes, return codes, the state and parameter structs, the API."""
    P, M = tl.name, tl.name.upper()
    n = tl.n
    joints = ", ".join(f"{i}: {j}" for i, j in enumerate(desc.joint_names))
    has_ref = tl.ref_fn is not None
    gains = tl.gains
    errors = _defines(
        [(f"{M}_{suffix}", f"({value})", meaning) for suffix, value, meaning in ERRORS]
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
{_struct(tl.params, PARAM_DOC)}
}} {P}_params;
"""
    ]
    if gains is not None:
        parts.append(
            f"""
#define {M}_N_GAINS {gains.size}
/* The raw gains the parameters derive from (the scenario's values: {P}_default_gains). */
typedef struct {P}_gains {{
{_struct(gains.fields, GAIN_DOC)}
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
