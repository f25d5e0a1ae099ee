"""Ensembles: many plants of one structure stepped by one generated function.

A Monte-Carlo robustness study runs the same loop on many plants (scaled inertias, payloads,
motor values) and often many gains. With ``parametric_plant=True`` every such run already
shares one library (:mod:`rledctl.sim.compiled`): what differs between them is only the
number vector p and the initial state X0. An ensemble runs M of them in one call of one
generated function,

    ensemble(X0 (nX × N), R, P (np × N)) → (X_end (nX × N), Z (nZ × N·blocks)),

in the ``"map"`` engine ``guarded.map(N)`` (CasADi ``Function.map``, serial) of the single
run's chunk (:func:`~rledctl.sim.compiled.closed_loop_chunk`) behind a switch on the member's sticky
divergence code: a member whose code is set (it diverged, or it is an unused slot) is not
stepped at all (its X passes through), so diverged members stop costing time while the
others run on. R, the per-sample reference (t, q_d, q̇_d, q̈_d, q_d⁽³⁾, ν), is passed once
for every member when they share the trajectory and the current noise stream (no noise, or
every member noisy with one seed: ν is drawn before the member's σ, a number of p, scales
it), else stacked (n_r × N·S). Each member computes exactly the single run's step on its own
p, so its :class:`~rledctl.sim.results.SimResult` is the one
:func:`~rledctl.sim.compiled.run_compiled` (``parametric_plant=True``) gives for it, bit for
bit (tests/test_ensemble.py); the driver (:func:`run_ensemble`) applies run_compiled's
logging and divergence replay to each member.

**Two engines.** (1) ``"lanes"`` (:func:`compile_lanes`, :func:`lanes_source`): CasADi's C
of the step — and of every function it calls, such as the symbolic ABA of a 6–7 dof arm
(larger than :data:`~rledctl.sim.compiled.INLINE_ABA_MAX`, so called 4·substeps times) —
with every ``casadi_real`` a GCC vector of one double per member (:func:`lane_width`: 8
with AVX-512, 4 with AVX), X, p and r lane-interleaved (r broadcast when shared, gathered
per member when not): + − × ÷ are the vector instructions, comparisons, ``c ? x : 0`` and
fabs bit masks, the library functions (sin/cos — gcc's sincos —, tanh, sqrt, ...) the
scalar call per lane — bit for bit the scalar step's numbers; fmin and fmax vector compares
where every lane's pair has one answer (no NaN, not +0 against −0: else the call per lane,
``_LANE_MIN_MAX``). Measured on this 2-core
machine (Zen, AVX-512, -O1), in one run: the Panda step 1.3 µs a member-sample in C (0.76
without its 30 sincos, 28 tanh and 32 fmin/fmax calls a sample), 3× fewer core·s per 5 s
Panda run than the mapped chunk in a whole sweep task (0.11 vs 0.32); compiling it ~4 s
(as the mapped chunk); 8 lanes on AVX2 alone (vectors held in memory) compiled 4× slower
and ran slower than 4 lanes. The old form (each statement a loop over the lanes, left to
gcc's vectoriser) took 340 s to compile for the Panda step with its ABA inlined and ran 9×
slower than the mapped chunk. (2) ``"map"``: the guarded chunk above, mapped member after
member rather than sample after sample (``step.map(N)`` per sample): a member keeps its
state and p in L1 for a whole chunk, exactly like a single run; the fallback when the step
holds a statement :func:`lanes_source` has no lane form for.

**How many members per call** (:func:`member_limit`): the generated code does not grow
with N (a C loop over members), so N is bounded by memory only: each member's whole log is
held until the ensemble ends (``LOG_BUDGET`` for all members together; the paper case for
5 s logged at 1 ms is ~1.1 MB a member, panda for 20 s ~22 MB), and one call's Z (and a
stacked R) must stay small (``CALL_BUDGET``); at most :data:`MAX_MEMBERS` (32), beyond
which the per-call Python work is amortised already and the sweep's tasks would get too
coarse to keep two workers busy. For the map engine N is a power of two (:func:`capacity_for`), so a
sweep compiles at most a few libraries per structure (a smaller group fills the unused
slots with idle members, which cost nothing); the lane driver takes any N.

**Which runs can share an ensemble** (:func:`structure_key`): the same robot kinematics,
law class, name, inputs and state fields, the same names and sizes of every entry of p
(a structural option — boundary layer, voltage saturation, encoder, friction, su1995's
velocity mode — shows as a field present or absent), the same model functions of the law
(compared by their serialised CasADi form: computed torque's true-plant RNEA bakes the
plant's inertias in, so its runs on different plants never share), and the same Ts,
duration, log_every and plant integrator (substeps, and the joints it integrates together:
plants whose inertia couplings put the joints in other groups have another step). A law not
defined in ``rledctl.control`` (a plugin) could use a number that is not in p: for it the key
also holds the hash of the whole traced step (exact, at the cost of one trace per run).
:func:`simulate_many` groups scenarios by this key and runs each group of two or more as
ensembles, the others alone.

:func:`prepare_ensembles` does the set-up of :func:`simulate_many` (build, trace, compile or
load into this process's table of runners) without running: what a sweep worker does while the
client still computes the points' keys (:func:`rledctl.studies.sweep.run_sweep`).

The module reads top to bottom: the structure key and the members' inputs, the lane
driver, the generated function and the members per call, then the runs.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import json
import re
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from rledctl.cache import LRUCache, memo_table
from rledctl.control.law import Law
from rledctl.errors import ConfigError, Notice
from rledctl.formats import one_line
from rledctl.sim.compiled import (
    FLAGS,
    SAMPLES_PER_CALL,
    ClosedLoop,
    build_closed_loop,
    closed_loop_chunk,
    compiled_result,
    fill_reference,
    in_place_call,
    inertia_pattern,
    log_chunk,
    loop_inputs,
    native_flags,
    native_target,
)
from rledctl.sim.loop import loop_parameters
from rledctl.sim.results import SimResult
from rledctl.sim.run_record import RunLog, sample_loop
from rledctl.sim.system import Setup
from rledctl.symbolic.codegen import compile_function

__all__ = [
    "law_parameters_for",
    "rollout",
    "EnsembleMismatch",
    "member_inputs",
    "structure_key",
    "LANES",
    "lane_width",
    "LanesChunk",
    "compile_lanes",
    "lanes_source",
    "CALL_BUDGET",
    "CompiledEnsemble",
    "LOG_BUDGET",
    "MAX_MEMBERS",
    "capacity_for",
    "compile_ensemble",
    "ensemble_chunk",
    "member_limit",
    "IDLE",
    "run_ensemble",
    "simulate_many",
    "prepare_ensembles",
]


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
    loop_p = loop_parameters(s, setup.measurement, plant)
    parts: dict[str, Any] = {
        "law": [type(law).__module__, type(law).__qualname__, law.name, list(law.inputs)],
        "law_p": _sizes(law.parameters()),
        "law_x": _sizes(law.initial_state()),
        "functions": {k: _function_hash(f) for k, f in sorted(law.functions.items())}
        if hasattr(law, "functions")
        else {},
        "plant_p": _sizes(plant.parameters()),
        "inertia_pattern": inertia_pattern(plant).tolist(),  # the parametric ABA's inputs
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
    n = setup.plant.n
    integrator = setup.integrator
    if integrator != loop.integrator:
        raise EnsembleMismatch(
            f"ensemble: {n} joints, {integrator.substeps} substeps, joint groups "
            f"{integrator.groups} vs the ensemble's {loop.n}, {loop.substeps}, "
            f"{loop.integrator.groups}"
        )
    if loop.inertia_pattern is None:
        raise EnsembleMismatch("ensemble: the loop's plant is not parametric (numbers in code)")
    try:
        rest, p = loop_inputs(setup, loop.state, loop.params, loop.inertia_pattern)
    except ValueError as exc:
        raise EnsembleMismatch(f"ensemble: {exc}") from None
    return np.concatenate([np.asarray(setup.x0(), dtype=float).ravel(), rest]), p


def _shared_reference(setups: Sequence[Setup]) -> bool:
    """Whether one R serves every run: equal trajectories, and no current noise or the same
    noise stream ν for all (every run noisy with the same seed: ν is drawn before it is
    scaled by the run's own standard deviation, a number of p)."""
    stds = [float(s.measurement.current_noise_std) for s in setups]
    if any(stds):
        if not all(stds) or len({int(s.measurement.seed) for s in setups}) > 1:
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


def _sizes(values: Mapping[str, Any]) -> list:
    return [[k, int(np.asarray(v).size)] for k, v in values.items()]


_FUNCTION_HASHES: LRUCache[tuple[Any, str]] = memo_table("sim.ensemble.function_hashes", 256)


def _function_hash(fn: Any) -> str:
    """Hash of a law's model function by its serialised CasADi form (cached per object)."""
    hit = _FUNCTION_HASHES.get(id(fn))
    if hit is not None and hit[0] is fn:
        return hit[1]
    f = fn.casadi_function() if hasattr(fn, "casadi_function") else fn
    digest = hashlib.sha256(f.serialize().encode()).hexdigest()
    _FUNCTION_HASHES.put(id(fn), (fn, digest))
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


#: Members per vector lane group where the CPU has AVX-512 (one register of 8 doubles per
#: scalar of the step, :func:`lanes_source`); :func:`lane_width` chooses.
LANES = 8


#: The AVX-512 extensions the lanes' code may use (those the CPU has, :func:`lane_width`).
_AVX512 = ("-mavx512f", "-mavx512dq", "-mavx512vl", "-mavx512bw")


@functools.cache
def lane_width() -> tuple[int, tuple[str, ...]]:
    """(members per vector, the compiler flags that enable it) on this CPU: 8 with AVX-512
    (gcc's ``-march=`` name may leave it out: :func:`~rledctl.sim.compiled.native_target`),
    4 with AVX (AVX2's 4 doubles), else 2 (SSE2 / NEON). A vector wider than the CPU's
    registers is emulated in memory: measured on the Panda step (Zen 4, -O1) 8 lanes with
    AVX-512 3.1 µs a member-sample, 4 with AVX2 3.9 µs, 8 on AVX2 alone several times
    slower to compile (its vectors live on the stack)."""
    target = native_target()
    if target.get("-mavx512f") == "[enabled]":
        return LANES, tuple(f for f in _AVX512 if target.get(f) == "[enabled]")
    if target.get("-mavx") == "[enabled]":
        return 4, ()
    return 2, ()


#: The C of one CasADi function: ``static int casadi_f<k>(arg, res, iw, w, mem) { ... }``.
_FUNCTION = re.compile(
    r"^static int casadi_f(\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, "
    r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n(.*?)\n  return 0;\n\}",
    re.M | re.S,
)
_OPERAND = r"(a\d+|-?\d+\.?\d*(?:[eE][-+]?\d+)?)"
_A = r"(a\d+)"
#: The statement forms of CasADi's SX code (one operation each) as (pattern, vector form,
#: whether the groups after the target are operands): moves and calls first, then operations.
_LANE_FORMS: tuple[tuple[re.Pattern, str, bool], ...] = tuple(
    (re.compile("^" + p + "$"), v, i >= 8)
    for i, (p, v) in enumerate(
        (
            (r"casadi_real (a\d+(?:, a\d+)*);", "rv {0};"),
            (rf"if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]={_A};", "res[{0}][{1}]={2};"),
            (
                r"(arg|res)\[(\d+)\] = \1\[(\d+)\]\? \1\[\3\] \+ (\d+) : 0;",
                "{0}[{1}]={0}[{2}]+{3};",
            ),
            (r"(arg|res)\[(\d+)\]=w\+(\d+);", "{0}[{1}]=w+{2};"),
            (rf"w\[(\d+)\] = {_A};", "w[{0}]={1};"),
            (rf"{_A} = w\[(\d+)\];", "{0}=w[{1}];"),
            (
                r"if \(casadi_f(\d+)\(arg\+(\d+), res\+(\d+), iw, w\+(\d+), 0\)\) return 1;",
                "lane_f{0}(arg+{1}, res+{2}, w+{3});",
            ),
            (rf"{_A}=arg\[(\d+)\]\? arg\[\2\]\[(\d+)\] : 0;", "{0}=arg[{1}][{2}];"),
            (rf"{_A}=\({_OPERAND}([-+*/]){_OPERAND}\);", "{0}=({1}{2}{3});"),
            (rf"{_A}=\({_OPERAND}(<|<=|==|!=|>|>=){_OPERAND}\);", "{0}=B({1}{2}{3});"),
            (rf"{_A}=\({_OPERAND}&&{_OPERAND}\);", "{0}=B(({1}!=Z0)&({2}!=Z0));"),
            (rf"{_A}=\({_OPERAND}\|\|{_OPERAND}\);", "{0}=B(({1}!=Z0)|({2}!=Z0));"),
            (rf"{_A}=\(!{_OPERAND}\);", "{0}=B({1}==Z0);"),
            (rf"{_A}=\(-{_A}\);", "{0}=(-{1});"),
            (rf"{_A}=\({_OPERAND}\?{_OPERAND}:0\);", "{0}=(rv)(((rl){2})&({1}!=Z0));"),
            (
                rf"{_A}=\({_OPERAND}\?{_OPERAND}:{_OPERAND}\);",
                "{0}=(rv)((((rl){2})&({1}!=Z0))|(((rl){3})&({1}==Z0)));",
            ),
            (rf"{_A}=casadi_sq\({_OPERAND}\);", "{0}=({1}*{1});"),
            (rf"{_A}=casadi_fabs\({_OPERAND}\);", "{0}=(rv)(((rl){1})&ABS);"),
            (rf"{_A}={_OPERAND};", "{0}={1};"),
        )
    )
)
#: Functions evaluated lane by lane with the scalar C library (the scalar step's own calls:
#: the same numbers).
_LANE_CALLS = re.compile(
    rf"^{_A}=(casadi_sign|casadi_fmin|casadi_fmax|sqrt|sin|cos|tan|asin|acos|atan|atan2|"
    rf"sinh|cosh|tanh|exp|log|expm1|log1p|erf|floor|ceil|fmod|pow)\({_OPERAND}(?:,{_OPERAND})?\);$"
)
_CONSTANT = re.compile(r"^-?\d+\.?\d*(?:[eE][-+]?\d+)?$")


def lanes_source(
    step: ca.Function,
    lanes: int = LANES,
    i_div: int = -1,
    log_every: int = 1,
    shared_r: bool = True,
    vector_min_max: bool = True,
) -> str | None:
    """The C source of the step on ``lanes`` members at once and its chunk driver, or None
    when the step's C holds a statement the rewriter does not know (module docstring).

    Every scalar ``casadi_real`` of CasADi's C of ``step(X, r, p) → (X_next, y)`` (and of
    every function it calls, e.g. the ABA of a 7-dof arm) becomes a GCC vector of ``lanes``
    doubles: + − × ÷ and negation are the vector instructions (IEEE, per lane: the scalar
    results), comparisons, ``!``, ``&&``, ``c ? x : 0`` and ``fabs`` bit masks of the same
    values, ``casadi_sq`` a product, and the library functions (sin, tanh, fmin, ...) the
    scalar call once per lane — so each lane computes the scalar step's numbers bit for bit;
    fmin and fmax are vector compares where each lane's answer is one value
    (:data:`_LANE_MIN_MAX`; ``vector_min_max`` False: the call per lane throughout).
    ``i_div`` is the index of the divergence code in X; ``log_every`` samples per block;
    ``shared_r``: R is one (S, n_r) array for all members, else (N·S, n_r), member m's
    samples in rows m·S … (:func:`ensemble_chunk`'s layout).
    """
    cg = ca.CodeGenerator(f"{step.name()}.c", {"with_header": False, "casadi_real": "double"})
    cg.add(step)
    src = cg.dump()
    bodies = {int(m.group(1)): m.group(2) for m in _FUNCTION.finditer(src)}
    if 0 not in bodies or src.count("static int casadi_f") != len(bodies):
        return None  # a function of another form (not SX code)
    helpers_at, config_at = src.find("casadi_real casadi_"), src.find("/* Configuration")
    helpers = src[helpers_at:config_at] if 0 <= helpers_at < config_at else ""
    helpers = helpers.replace("casadi_real casadi_", "static inline casadi_real casadi_")
    L = int(lanes)
    functions: list[str] = []
    for k in sorted(bodies, reverse=True):  # callees first (casadi_f1 … before casadi_f0)
        out = _lane_body(bodies[k], L, vector_min_max)
        if out is None:
            return None
        functions.append(f"static void lane_f{k}(const rv** arg, rv** res, rv* w) {{\n{out}\n}}\n")
    nX, nr, nP = (step.nnz_in(i) for i in range(3))
    ny = step.nnz_out(1)
    sizes = {"SZ_ARG": step.sz_arg(), "SZ_RES": step.sz_res(), "SZ_W": max(step.sz_w(), 1)}
    defines = {
        "L": L, "NX": nX, "NR": nr, "NP": nP, "NY": ny, "NZ": nX + ny,
        "IDIV": int(i_div), "LE": int(log_every), "SHARED_R": int(bool(shared_r)), **sizes,
    }  # fmt: skip
    one = "0x3FF0000000000000L"  # the bits of 1.0
    absmask = "0x7FFFFFFFFFFFFFFFL"
    return (
        f"/* rledctl: the closed-loop step on {L} lanes (sim/ensemble.py, lanes_source) */\n"
        "#include <math.h>\n#include <stdlib.h>\n#include <string.h>\n"
        "#define casadi_real double\n#define casadi_int long long\n"
        + "".join(f"#define {k} {v}\n" for k, v in defines.items())
        + f"typedef double rv __attribute__((vector_size({8 * L})));\n"
        f"typedef long rl __attribute__((vector_size({8 * L})));\n"
        f"#define Z0 ((rv){{0}})\n#define ONE ((rl){{{', '.join([one] * L)}}})\n"
        f"#define ABS ((rl){{{', '.join([absmask] * L)}}})\n"
        "#define B(m) ((rv)((m) & ONE))  /* a comparison's mask as 1.0 / 0.0 */\n"
        + helpers
        + (_min_max_helpers(helpers, L) if vector_min_max else "")
        + "\n".join(functions)
        + _LANES_DRIVER
    )


def _lane_body(body: str, L: int, vector_min_max: bool = True) -> str | None:
    """One CasADi function body in vector form (:func:`lanes_source`), or None."""
    out: list[str] = []
    for raw in body.splitlines():
        line = raw.strip()
        if not line:
            continue
        for pattern, form, operands in _LANE_FORMS:
            m = pattern.match(line)
            if m:
                groups = [_lane_operand(g, L) if operands else g for g in m.groups()]
                out.append("  " + form.format(*groups))
                break
        else:
            m = _LANE_CALLS.match(line)
            if m is None:
                return None
            target, fn, *args = m.groups()
            args = [a for a in args if a is not None]
            if vector_min_max and fn in ("casadi_fmin", "casadi_fmax") and len(args) == 2:
                a, b = (_lane_operand(x, L) for x in args)
                out.append(f"  {target}=lane_{fn[len('casadi_') :]}({a}, {b});")
                continue
            lanes = ", ".join(
                f"{fn}({', '.join(a if _CONSTANT.match(a) else f'{a}[{i}]' for a in args)})"
                for i in range(L)
            )
            out.append(f"  {target}=(rv){{{lanes}}};")
    return "\n".join(out)


#: fmin / fmax on whole vectors (:func:`lanes_source`): ``x < y ? x : y`` (``x > y ? x :
#: y``) by a compare and bit masks where every lane's pair has one answer — no NaN, and not
#: +0 against -0 (C leaves that tie's sign open and gcc may swap a call's operands: the
#: scalar step's answer is its call's); a vector holding such a pair takes CasADi's scalar
#: call per lane, exactly as before. Measured (Panda step, 8 lanes, 16 members,
#: interleaved): ~5 % of a member-sample.
_LANE_MIN_MAX = {
    "any": r"""
/* the lanes whose fmin / fmax is not one value: a NaN, or +0 against -0 */
#define LANE_OPEN(x, y) (((x) != (x)) | ((y) != (y)) | (((x) == (y)) & ((rl)(x) != (rl)(y))))
#define LANE_INLINE static inline __attribute__((always_inline))
""",
    "casadi_fmin": r"""
static void __attribute__((noinline)) lane_fmin_calls(const rv* x, const rv* y, rv* r) {
  int i;
  for (i = 0; i < L; ++i) (*r)[i] = casadi_fmin((*x)[i], (*y)[i]);
}
LANE_INLINE rv lane_fmin(rv x, rv y) {
  rl lt = x < y, open = LANE_OPEN(x, y); rv r;
  if (LANE_ANY(open)) { lane_fmin_calls(&x, &y, &r); return r; }
  return (rv)((lt & (rl)x) | (~lt & (rl)y));
}
""",
    "casadi_fmax": r"""
static void __attribute__((noinline)) lane_fmax_calls(const rv* x, const rv* y, rv* r) {
  int i;
  for (i = 0; i < L; ++i) (*r)[i] = casadi_fmax((*x)[i], (*y)[i]);
}
LANE_INLINE rv lane_fmax(rv x, rv y) {
  rl gt = x > y, open = LANE_OPEN(x, y); rv r;
  if (LANE_ANY(open)) { lane_fmax_calls(&x, &y, &r); return r; }
  return (rv)((gt & (rl)x) | (~gt & (rl)y));
}
""",
}


def _min_max_helpers(helpers: str, lanes: int) -> str:
    """The C of :data:`_LANE_MIN_MAX` that CasADi's helpers of the step need, for ``lanes``."""
    needed = [k for k in ("casadi_fmin", "casadi_fmax") if f"casadi_real {k}(" in helpers]
    if not needed:
        return ""
    any_lane = " | ".join(f"(m)[{i}]" for i in range(lanes))
    return (
        _LANE_MIN_MAX["any"]
        + f"#define LANE_ANY(m) (({any_lane}) != 0)\n"
        + "".join(_LANE_MIN_MAX[k] for k in needed)
    )


def _lane_operand(text: str, L: int) -> str:
    """A constant operand as a vector of it (the same double in every lane); others as is."""
    if text is not None and _CONSTANT.match(text):
        value = text if any(c in text for c in ".eE") else text + "."
        return "((rv){" + ", ".join([value] * L) + "})"
    return text


#: The chunk driver of :func:`lanes_source`: members in groups of L (an idle or missing
#: member's lane computes a copy of a live one, its results dropped), X, p and r gathered
#: lane-interleaved (r broadcast when shared), the step chained over the chunk's samples,
#: X and the logged y of each block's first sample written per member.
_LANES_DRIVER = r"""
__attribute__((visibility("default")))
int rledctl_lanes_chunk(long N, long blocks, const double* X0, const double* R,
                        const double* P, double* Xe, double* Z) {
  rv *XA, *XB, *XT, *PL, *YL, *RV, *W;
  const rv* arg[SZ_ARG + 3];
  rv* res[SZ_RES + 2];
  long g, m, j, b, s, k, S = blocks * LE;
  int l, src[L], live[L], any;
  void* mem;
  if (posix_memalign(&mem, 64, sizeof(rv) * (2 * NX + NP + NY + NR + SZ_W))) return 1;
  XA = (rv*)mem; XB = XA + NX; PL = XB + NX; YL = PL + NP; RV = YL + NY; W = RV + NR;
  for (g = 0; g < N; g += L) {
    any = -1;
    for (l = 0; l < L; ++l) {
      m = g + l;
      live[l] = m < N && X0[m * NX + IDIV] == 0;
      if (live[l] && any < 0) any = l;
    }
    for (l = 0; l < L; ++l) {
      m = g + l;
      if (m < N && !live[l]) {  /* idle: X passes through, Z is zero */
        memcpy(Xe + m * NX, X0 + m * NX, sizeof(double) * NX);
        memset(Z + m * blocks * NZ, 0, sizeof(double) * blocks * NZ);
      }
    }
    if (any < 0) continue;
    for (l = 0; l < L; ++l) src[l] = live[l] ? (int)(g + l) : (int)(g + any);
    for (l = 0; l < L; ++l) {
      for (j = 0; j < NX; ++j) XA[j][l] = X0[src[l] * NX + j];
      for (j = 0; j < NP; ++j) PL[j][l] = P[src[l] * NP + j];
    }
    for (b = 0; b < blocks; ++b) {
      for (s = 0; s < LE; ++s) {
        k = b * LE + s;
        for (j = 0; j < NR; ++j)
          for (l = 0; l < L; ++l)
            RV[j][l] = SHARED_R ? R[k * NR + j] : R[(src[l] * S + k) * NR + j];
        arg[0] = XA; arg[1] = RV; arg[2] = PL; res[0] = XB; res[1] = YL;
        lane_f0(arg, res, W);
        if (s == 0) {
          for (l = 0; l < L; ++l) {
            if (!live[l]) continue;
            double* z = Z + ((g + l) * blocks + b) * NZ;
            for (j = 0; j < NX; ++j) z[j] = XA[j][l];
            for (j = 0; j < NY; ++j) z[NX + j] = YL[j][l];
          }
        }
        XT = XA; XA = XB; XB = XT;
      }
    }
    for (l = 0; l < L; ++l) {
      if (!live[l]) continue;
      for (j = 0; j < NX; ++j) Xe[(g + l) * NX + j] = XA[j][l];
    }
  }
  free(mem);
  return 0;
}
"""


@dataclass(eq=False)
class LanesChunk:
    """The compiled lane driver: ``chunk(X, R, P, X_end, Z)`` on C-contiguous arrays."""

    library: Path
    lanes: int
    blocks: int
    shared_r: bool = True
    _fn: object = None

    def __post_init__(self) -> None:
        dll = ctypes.CDLL(str(self.library))
        fn = dll.rledctl_lanes_chunk
        ptr = ctypes.c_void_p
        fn.argtypes = [ctypes.c_long, ctypes.c_long, ptr, ptr, ptr, ptr, ptr]
        fn.restype = ctypes.c_int
        self._dll, self._fn = dll, fn

    def __call__(self, X, R, P, X_end, Z) -> None:
        for a in (X, R, P, X_end, Z):
            assert a.dtype == np.float64 and a.flags.c_contiguous
        if self._fn(X.shape[0], self.blocks, *(a.ctypes.data for a in (X, R, P, X_end, Z))):
            raise MemoryError("rledctl_lanes_chunk: no memory for the lanes' buffers")


def compile_lanes(
    step: ca.Function,
    i_div: int,
    log_every: int,
    blocks: int,
    flags: tuple[str, ...],
    lanes: int | None = None,
    shared_r: bool = True,
    vector_min_max: bool = True,
) -> LanesChunk | None:
    """Compile (cached by content, like every generated library) the lane driver of
    ``step`` (:func:`lanes_source`; ``lanes`` None: :func:`lane_width`'s, with its flags
    added to ``flags``); None if its C has a statement the rewriter does not know or there
    is no compiler."""
    if lanes is None:
        lanes, extra = lane_width()
        flags = (*flags, *extra)
    source = lanes_source(step, lanes, i_div, log_every, shared_r, vector_min_max)
    if source is None:
        return None
    from rledctl.symbolic.codegen import build_library  # the one cache and compiler policy

    x = ca.SX.sym("x")
    name = ca.Function("rledctl_lanes", [x], [x])  # names the cached library
    lib = build_library(name, source, flags, None)
    return None if lib is None else LanesChunk(lib, int(lanes), int(blocks), bool(shared_r))


#: Most members in one ensemble call (module docstring).
MAX_MEMBERS = 32


#: Bytes all members' logs of one ensemble may take together (held until it ends).
LOG_BUDGET = 512 * 2**20


#: Bytes of one call's Z and stacked R together.
CALL_BUDGET = 64 * 2**20


def ensemble_chunk(
    loop: ClosedLoop, blocks: int, members: int, shared_r: bool = True
) -> ca.Function:
    """``ensemble(X, R, P) → (X_end, Z)``: ``members`` guarded chunks of ``blocks`` blocks.

    X (nX × N) and P (np × N) hold one member per column; R is (n_r × S), one for all, if
    ``shared_r``, else (n_r × N·S), member j's samples in columns j·S … (j+1)·S − 1; Z is
    (nZ × N·blocks), member j's blocks in columns j·blocks …. A member whose divergence code
    (X's ``divergence`` field) is nonzero is not stepped: X_end = X, its Z is zero.
    """
    chunk = closed_loop_chunk(loop.step, loop.log_every, blocks)
    X, R, p = chunk.mx_in()
    i_div = loop.state.slices["divergence"].start
    nZ = chunk.size1_out(1)
    idle = ca.Function("rledctl_ens_idle", [X, R, p], [X, ca.MX.zeros(nZ, blocks)])
    switch = ca.Function.conditional("rledctl_ens_switch", [chunk], idle)
    guarded = ca.Function(
        "rledctl_ens_member",
        [X, R, p],
        switch.call([X[i_div], X, R, p]),
        ["X", "R", "p"],
        ["X_end", "Z"],
    )
    return guarded.map(f"rledctl_ens{members}", "serial", members, [1] if shared_r else [], [])


@dataclass(eq=False)
class CompiledEnsemble:
    """The ensemble function of a structure, compiled (or CasADi's VM as fallback).

    Attributes:
        loop: the :class:`~rledctl.sim.compiled.ClosedLoop` (parametric) of the structure.
        chunk: ``ensemble(X, R, P) → (X_end, Z)``: :func:`ensemble_chunk` (engine
            ``"map"``) or the lane driver of :func:`compile_lanes` (engine ``"lanes"``).
        members: member slots N per call (``"lanes"``: any number, up to this one).
        blocks: logged blocks per member and call.
        shared_r: R is one (S, n_r) array for every member (else (N·S, n_r)).
        compiled, build_time_s: as :class:`~rledctl.sim.compiled.CompiledLoop`.
        engine: ``"lanes"`` (CasADi's C of the step on 8 members at once) or ``"map"``.
    """

    loop: ClosedLoop
    chunk: Any
    members: int
    blocks: int
    shared_r: bool
    compiled: bool
    build_time_s: float
    engine: str = "map"
    _buffer: Any = field(default=None, repr=False)

    @property
    def samples(self) -> int:
        return self.blocks * self.loop.log_every

    def __call__(self, X: np.ndarray, R: np.ndarray, P: np.ndarray, X_end, Z) -> None:
        """One call in place: X, P (N, ·), R (S or N·S, n_r), Z (N·blocks, nZ), C-contiguous."""
        if self.engine == "lanes":
            self.chunk(X, R, P, X_end, Z)
            return
        if not self.compiled:
            X_dm, Z_dm = self.chunk(X.T, R.T, P.T)
            X_end[:] = np.asarray(X_dm).T
            Z[:] = np.asarray(Z_dm).T
            return
        if self._buffer is None:
            self._buffer = in_place_call(self.chunk)
        self._buffer((X, R, P), (X_end, Z))


def member_limit(loop: ClosedLoop, settings, shared_r: bool = True) -> int:
    """Most members per call for this loop and run length (module docstring): bounded by
    :data:`LOG_BUDGET`, :data:`CALL_BUDGET` and :data:`MAX_MEMBERS`, a power of two."""
    steps = int(round(settings.duration / settings.Ts))
    sig = loop.signals.slices
    logged = ("alpha_hat", "delta_hat", *("law." + k for k in loop.law_signals))
    width = 1 + 5 * loop.n + sum(sig[k].stop - sig[k].start for k in logged)
    log_bytes = 8 * width * (steps // loop.log_every + 2)
    blocks = max(1, -(-SAMPLES_PER_CALL // loop.log_every))
    call_bytes = 8 * blocks * (loop.state.size + loop.signals.size)
    if not shared_r:
        call_bytes += 8 * blocks * loop.log_every * loop.n_r
    limit = min(MAX_MEMBERS, LOG_BUDGET // max(log_bytes, 1), CALL_BUDGET // max(call_bytes, 1))
    return 1 << (max(int(limit), 1).bit_length() - 1)


def capacity_for(count: int, limit: int = MAX_MEMBERS) -> int:
    """Member slots for ``count`` runs: the smallest power of two ≥ count, at most ``limit``."""
    slots = 1
    while slots < min(count, limit):
        slots *= 2
    return min(slots, limit)


def compile_ensemble(
    setup: Setup,
    members: int,
    shared_r: bool = True,
    samples: int = SAMPLES_PER_CALL,
    flags: tuple[str, ...] | None = None,
    loop: ClosedLoop | None = None,
    lanes: bool = True,
) -> CompiledEnsemble:
    """Trace ``setup``'s parametric loop (or take ``loop``) and compile its ensemble
    (cached by content, as every generated library): with ``lanes`` and a shared R the lane
    driver (:func:`compile_lanes`) when the step is straight-line C, else the guarded
    chunk mapped over ``members`` slots (:func:`ensemble_chunk`)."""
    t0 = time.perf_counter()
    loop = loop or build_closed_loop(setup, parametric_plant=True)
    blocks = max(1, -(-int(samples) // loop.log_every))
    flags = FLAGS + native_flags() if flags is None else flags
    if lanes:
        i_div = loop.state.slices["divergence"].start
        fast = compile_lanes(loop.step, i_div, loop.log_every, blocks, flags, shared_r=shared_r)
        if fast is not None:
            dt = time.perf_counter() - t0
            return CompiledEnsemble(
                loop, fast, int(members), blocks, bool(shared_r), True, dt, "lanes"
            )
    fn = ensemble_chunk(loop, blocks, int(members), shared_r)
    lib = compile_function(fn, flags)
    return CompiledEnsemble(
        loop, lib, int(members), blocks, shared_r, lib is not fn, time.perf_counter() - t0
    )


#: Divergence code of an unused member slot (any nonzero code makes a member idle).
IDLE = -1.0


def run_ensemble(
    setups: Sequence[Setup],
    infos: Sequence[Mapping[str, Any] | None] | None = None,
    runner: CompiledEnsemble | None = None,
    progress: bool | None = None,
    checked: bool = False,
    inputs: Sequence[tuple[np.ndarray, np.ndarray]] | None = None,
) -> list[SimResult]:
    """Run every setup (one structure: :func:`structure_key`) in one ensemble.

    Each member's result is what :func:`~rledctl.sim.compiled.run_compiled` with
    ``parametric_plant=True`` returns for it (same log, same divergence time and cause);
    its ``info`` adds ``ensemble`` (members, slots, index) and its ``wall_time_s`` is the
    ensemble's wall time over the members. A member that diverges stops being stepped, the
    others run on; Ctrl-C stops all with ``status = "interrupted"`` (where
    :func:`rledctl.interrupt.keeps_partial_runs`; else the interrupt propagates).

    Args:
        setups: the runs; at most ``runner.members`` (or :func:`member_limit`) of them.
        infos: extra ``SimResult.info`` entries per run.
        runner: a :class:`CompiledEnsemble` of this structure (default: compiled here, with
            :func:`capacity_for` slots).
        progress: a progress bar over the samples (None: automatic).
        checked: the caller has grouped the setups by :func:`structure_key` already.
        inputs: each member's (X0, p) in the loop's layouts instead of its setup's
            (:func:`member_inputs`): what :func:`rollout` varies.

    Raises:
        EnsembleMismatch: a setup's structure differs from the first one's.
    """
    setups = list(setups)
    if not setups:
        return []
    base = setups[0]
    if not checked:
        key = structure_key(base)
        for j, other in enumerate(setups[1:], 1):
            if structure_key(other) != key:
                raise EnsembleMismatch(f"ensemble: run {j} has another structure than run 0")
    shared_r = _shared_reference(setups)
    if runner is None:
        loop = build_closed_loop(base, parametric_plant=True)
        slots = capacity_for(len(setups), member_limit(loop, base.settings, shared_r))
        if slots < len(setups):
            raise ConfigError(f"ensemble: {len(setups)} runs, at most {slots} per ensemble")
        runner = compile_ensemble(base, slots, shared_r, loop=loop)
    loop = runner.loop
    M, N = len(setups), runner.members
    if runner.engine == "lanes":
        N = M  # the lane driver takes any number of members
    if M > N:
        raise ConfigError(f"ensemble: {M} runs for {N} member slots")
    if not runner.shared_r:
        shared_r = False
    elif not shared_r:
        raise ConfigError("ensemble: the runs need their own R (noise or trajectories differ)")
    s = base.settings
    n, le, nb, S = loop.n, loop.log_every, runner.blocks, runner.samples
    steps = int(round(s.duration / s.Ts))
    sig, nX = loop.signals.slices, loop.state.size
    i_div = loop.state.slices["divergence"].start
    X = np.empty((N, nX))
    P = np.empty((N, loop.params.size))
    for j, setup in enumerate(setups):
        X[j], P[j] = member_inputs(loop, setup) if inputs is None else inputs[j]
    X[M:], P[M:] = X[0], P[0]
    X[M:, i_div] = IDLE
    X_end = np.empty_like(X)
    R = np.zeros((S if shared_r else N * S, loop.n_r))
    Z = np.empty((N * nb, nX + loop.signals.size))
    stds = [float(m.measurement.current_noise_std) for m in setups]
    streams = setups[:1] if shared_r else setups
    rngs = [np.random.default_rng(m.measurement.seed) for m in streams]  # run_compiled's
    size = {k: sig[k].stop - sig[k].start for k in ("alpha_hat", "delta_hat")}
    logs = [
        RunLog(steps // le + 2, n, size["alpha_hat"], size["delta_hat"], loop.law_signals)
        for _ in setups
    ]
    status: list[str] = ["ok"] * M
    divergence: list[dict | None] = [None] * M
    active = list(range(M))

    rows = loop.rows
    wall0 = time.perf_counter()
    with sample_loop(steps, s.progress if progress is None else progress) as run:
        for k0 in range(0, steps + 1, S):
            if not active:
                break
            t = np.arange(k0, k0 + S) * s.Ts
            if shared_r:  # one noise stream for all (_shared_reference)
                noise = rngs[0].standard_normal((S, n)) if stds[0] != 0.0 else None
                fill_reference(R, t, base.trajectory, n, noise)
            else:
                for j in active:
                    noise = rngs[j].standard_normal((S, n)) if stds[j] != 0.0 else None
                    fill_reference(R[j * S : (j + 1) * S], t, setups[j].trajectory, n, noise)
            runner(X, R, P, X_end, Z)
            starts = k0 + le * np.arange(nb)
            for j in list(active):
                Rj = R if shared_r else R[j * S : (j + 1) * S]
                Zj, Xe = Z[j * nb : (j + 1) * nb], X_end[j]
                end = log_chunk(
                    loop, setups[j], logs[j], P[j], Rj, Zj, Xe, t, starts, k0, steps, rows
                )
                if end is not None:
                    active.remove(j)
                    if end[0] == "diverged":
                        status[j], divergence[j] = end
                        X_end[j, i_div] = X_end[j, i_div] or IDLE  # idle from now on
            X, X_end = X_end, X
            done = min(k0 + S, steps)
            run.bar.update(done - done % run.bar.every)
    if run.interrupted:  # Ctrl-C / SIGTERM: the partial results
        for j in active:
            status[j] = "interrupted"
    wall = (time.perf_counter() - wall0) / M
    results = []
    for j, setup in enumerate(setups):
        info = {
            "ensemble": {"members": M, "slots": N, "index": j},
            **((infos[j] if infos else None) or {}),
        }
        results.append(
            compiled_result(setup, runner, logs[j], status[j], divergence[j], wall, info)
        )
    return results


def law_parameters_for(setup: Setup, gains: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """The numbers ``parameters()`` of ``setup``'s law built with ``gains`` (its registry
    factory on the setup's model; no scenario is rebuilt): one row of :func:`rollout`'s
    ``law_parameters`` for a gain vector an optimiser proposes."""
    from rledctl.control.registry import build_law

    law = setup.controller
    built = build_law(law.name, dict(gains), setup.law_context())
    return {k: np.asarray(v, float) for k, v in built.parameters().items()}


def rollout(
    setup: Setup,
    law_parameters: Sequence[Mapping[str, Any]] | None = None,
    x0: np.ndarray | None = None,
    progress: bool | None = None,
) -> list[SimResult]:
    """N runs of one Setup that differ only in numbers, in one build: the batch API for an
    optimiser (gain vectors) or a study of initial states (in the manner of MuJoCo's
    ``rollout``). Member j's result is :func:`~rledctl.sim.compiled.run_compiled`
    (``parametric_plant=True``) of ``setup`` with its law's parameters and initial state
    replaced, bit for bit; the members run as ensembles of one compiled library (at most
    :data:`MAX_MEMBERS` per call).

    Args:
        setup: the run's wiring (its law's parameters are the default of every member).
        law_parameters: N mappings name → value of the law's ``parameters()`` (a subset;
            :func:`law_parameters_for` turns gains into them), or None.
        x0: (N, 3n) initial plant states (q, q̇, I) [rad, rad/s, A], or None.
        progress: a progress bar per ensemble (None: automatic).

    Raises:
        ConfigError: N differs between the arguments, or a name or size is not the law's
            (naming it and the known ones).
    """
    counts = {len(law_parameters) if law_parameters is not None else None}
    if x0 is not None:
        x0 = np.asarray(x0, float)
        n3 = 3 * setup.plant.n
        if x0.ndim != 2 or x0.shape[1] != n3:
            raise ConfigError(f"rollout: x0 must be (N, {n3}), got {x0.shape}")
        counts.add(x0.shape[0])
    counts.discard(None)
    if len(counts) != 1:
        raise ConfigError(f"rollout: law_parameters and x0 give different N: {sorted(counts)}")
    N = counts.pop()
    loop = build_closed_loop(setup, parametric_plant=True)
    X0, P0 = member_inputs(loop, setup)
    slices = loop.params.slices
    names = sorted(k[len("law.") :] for k in slices if k.startswith("law."))
    inputs = []
    for j in range(N):
        X, P = X0.copy(), P0.copy()
        for name, value in (law_parameters[j] if law_parameters is not None else {}).items():
            sl = slices.get(f"law.{name}")
            if sl is None:
                raise ConfigError(
                    f"rollout: law_parameters[{j}]: '{name}' is not a parameter of "
                    f"{setup.controller.name} (known: {', '.join(names)})"
                )
            v = np.asarray(value, float).ravel()
            if v.size != sl.stop - sl.start or not np.all(np.isfinite(v)):
                raise ConfigError(
                    f"rollout: law_parameters[{j}].{name}: {v.size} values, the law has "
                    f"{sl.stop - sl.start} (finite)"
                )
            P[sl] = v
        if x0 is not None:
            X[: x0.shape[1]] = x0[j]
        inputs.append((X, P))
    shared_r = _shared_reference([setup])
    slots = capacity_for(min(N, MAX_MEMBERS), member_limit(loop, setup.settings, shared_r))
    runner = compile_ensemble(setup, slots, shared_r, loop=loop)
    out: list[SimResult] = []
    per = runner.members if runner.engine != "lanes" else slots
    for j0 in range(0, N, per):
        part = inputs[j0 : j0 + per]
        out += run_ensemble(
            [setup] * len(part), runner=runner, progress=progress, checked=True, inputs=part
        )
    return out


def simulate_many(
    scenarios: Sequence[Any],
    ensembles: bool = True,
    infos: Sequence[dict] | None = None,
    lanes: bool = True,
) -> list[SimResult | Exception]:
    """Run scenarios on the compiled backend (``parametric_plant=True``), those of one
    structure together in ensembles (:func:`structure_key`), the others alone; ``lanes``
    False runs every ensemble on the mapped chunk (the ``"map"`` engine, e.g. to compare).

    Never raises for one scenario: a scenario that cannot be built or run gives its
    exception in its place. An ensemble that fails as a whole (e.g. it cannot be compiled)
    is retried as single runs, so a failure stays with the scenario that causes it; that
    fallback is said once per call (one :class:`~rledctl.errors.Notice` naming the first
    cause and how many runs it concerns) and in each such result's
    ``info["ensemble_fallback"]`` (the cause).
    """
    from rledctl.sim.compiled import run_compiled

    out: list[SimResult | Exception | None] = [None] * len(scenarios)
    setups: dict[int, Setup] = {}
    groups: dict[str, list[int]] = {}
    for i, sc in enumerate(scenarios):
        try:
            # unkeyed: an ensemble member is built once and not re-run warm, so its plant
            # step's numbers are derived, not stored on disk by content (a 1000-point sweep
            # wrote ~1000 11 kB entries and hashed every member's inputs: ~5 ms a member)
            setups[i] = sc.build().keyed(None)
            key = structure_key(setups[i]) if ensembles else f"single-{i}"
        except Exception as exc:  # recorded for this scenario only
            out[i] = exc
            continue
        groups.setdefault(key, []).append(i)

    def info(i: int) -> dict:
        return {"scenario": scenarios[i].name, **((infos[i] if infos else None) or {})}

    def alone(i: int) -> None:
        try:
            out[i] = run_compiled(setups[i], info=info(i), progress=False, parametric_plant=True)
        except Exception as exc:
            out[i] = exc

    fallbacks: list[tuple[str, int]] = []  # (cause, members) of the ensembles that failed
    for members in groups.values():
        if len(members) < 2:
            alone(members[0])
            continue
        try:
            for part, runner in _ensemble_parts([setups[i] for i in members], lanes):
                part = [members[j] for j in part]
                results = run_ensemble(
                    [setups[i] for i in part],
                    [info(i) for i in part],
                    runner,
                    progress=False,
                    checked=True,
                )
                for i, res in zip(part, results, strict=True):
                    out[i] = res
        except Exception as exc:  # the whole ensemble: its members run alone, said once
            cause = one_line(f"{type(exc).__name__}: {exc}")
            fallbacks.append((cause, len(members)))
            for i in members:
                if out[i] is None:
                    alone(i)
                    if isinstance(out[i], SimResult):
                        out[i].info["ensemble_fallback"] = cause
    if fallbacks:
        runs = sum(m for _, m in fallbacks)
        groups_text = "an ensemble" if len(fallbacks) == 1 else f"{len(fallbacks)} ensembles"
        warnings.warn(
            f"{groups_text} of {runs} runs failed as a whole ({fallbacks[0][0]}): each run "
            "ran alone instead (correct, slower)",
            Notice,
            stacklevel=2,
        )
    return out  # type: ignore[return-value]


def _ensemble_parts(setups: Sequence[Setup], lanes: bool = True):
    """The calls :func:`simulate_many` makes for setups of one structure (two or more): yields
    (indices into ``setups``, the :class:`CompiledEnsemble` that runs them), each part at
    most :func:`member_limit` members; the traced loop and the compiled ensembles are taken
    from, or put in, this process's table of runners (:data:`_RUNNERS`)."""
    first = setups[0]
    key = structure_key(first)
    loop = _RUNNERS.get((key, "loop")) or build_closed_loop(first, parametric_plant=True)
    _RUNNERS.put((key, "loop"), loop)
    shared_all = _shared_reference(setups)
    limit = member_limit(loop, first.settings, shared_all)
    for a in range(0, len(setups), limit):
        part = list(range(a, min(a + limit, len(setups))))
        shared = shared_all or _shared_reference([setups[i] for i in part])
        slots = capacity_for(len(part), member_limit(loop, first.settings, shared))
        runner = (lanes and _RUNNERS.get((key, "lanes", shared))) or _RUNNERS.get(
            (key, slots, shared)
        )
        if runner is None:
            runner = compile_ensemble(first, slots, shared, loop=loop, lanes=lanes)
            kind = "lanes" if runner.engine == "lanes" else slots
            _RUNNERS.put((key, kind, shared), runner)
        yield part, runner


def prepare_ensembles(scenarios: Sequence[Any], lanes: bool = True) -> int:
    """Build, trace and compile (or load from the code cache) what :func:`simulate_many`
    would run ``scenarios`` with, into this process's table of runners, without running them:
    the set-up a sweep worker does once, done while it would otherwise wait (the client still
    computing the points' keys; :func:`rledctl.studies.sweep.run_sweep`). Returns how many
    ensembles are ready. Never raises (a failure is left to the runs, which say it)."""
    groups: dict[str, list[Setup]] = {}
    for sc in scenarios:
        try:
            setup = sc.build().keyed(None)
            groups.setdefault(structure_key(setup), []).append(setup)
        except Exception:
            continue
    ready = 0
    for setups in groups.values():
        if len(setups) < 2:
            continue
        try:
            ready += sum(1 for _ in _ensemble_parts(setups, lanes))
        except Exception:
            continue
    return ready


#: This process's traced loops and compiled ensembles by (structure key, slots, shared R):
#: a sweep worker that runs several ensemble tasks of one structure builds them once.
_RUNNERS: LRUCache[Any] = memo_table("sim.ensemble.runners", 8)
