"""The compiled backend: one sample of the loop traced into CasADi, generated C that chains it,
thousands of samples per call from Python.

The sample is :func:`rledctl.sim.loop.closed_loop_sample` — the same function the python
backend evaluates — traced with :data:`~rledctl.ops.CASADI`: the measurement model,
the law (any registered :class:`~rledctl.control.law.Law`, built-in or a user's), the
chattering sum, ``substeps`` exponential RK4 steps of the plant with q̈ from the symbolic ABA
(:func:`~rledctl.symbolic.dynamics.aba_function`; the python backend uses Pinocchio's: the
independent pair) and the sticky divergence code.

:func:`build_closed_loop` makes it an SX Function ``step(X, r, p) → (X_next, y)``:

- X: the loop state: x = (q, q̇, I) [rad, rad/s, A], the sample-0 flag, u_{k−1}, Σ|Δu|, the
  peaks (:data:`~rledctl.sim.loop.PEAKS`), the law's state fields (``law.<name>``) and the
  divergence code;
- r: (5n + 1,) per-sample inputs t_k, q_d, q̇_d, q̈_d, q_d⁽³⁾ at t_k
  (``trajectory.evaluate`` in Python, so any Trajectory works) and ν_k;
- p: the loop's, the plant's and the law's parameters as numbers (``loop.*``, ``plant.*``,
  ``law.*``): inputs, not constants in the code, so a sweep over them reuses one library;
- y: the logged signals of sample k: x_k, I_d,k [A], u_k [V], α̂_k, δ̂_k, Σ|Δu|, the peaks,
  and the law's other signals (``law.<name>``, each flattened column-major).

The traced function has exactly these inputs: a law that reads a measurement it did not
declare fails while tracing (:class:`~rledctl.control.law.Inputs`), and one that smuggles a
symbol in is refused by CasADi (free variables) — velocity-freeness is machine-checked.

Compiled in (a change generates other C, hence another cached library): the robot's
kinematics, which of the plant's inertial parameters are nonzero (:func:`inertia_pattern`;
their values and the rotor inertias are inputs, unless ``parametric_plant=False`` compiles
them in), the regressor, the law and its structural options (sgn or boundary layer, voltage
saturation, su1995's velocity mode, ...), the encoder, friction, ``substeps`` and
``log_every``.

:func:`loop_source` is the C of the library: CasADi's C of the step and a driver that runs
blocks of ``log_every`` samples (the first one logged, the others silent), any number of
blocks per call, the step held once and called per sample. :func:`compile_loop` compiles it
once (cached by :func:`loop_key`; CasADi's VM with one warning when there is no compiler,
on :func:`closed_loop_chunk`, the same chain in MX) and :class:`Simulator` drives it chunk by
chunk, the samples short of a block in the library's own step (:meth:`CompiledLoop.sample`).

A warm start traces nothing: a Setup built from a scenario (its
:attr:`~rledctl.sim.system.Setup.content_key`: the spec, every file it reads, rledctl's code
and the numeric libraries' versions) finds the library and the layouts of X, p and y that
:func:`store_keyed_loop` stored under that key (:func:`keyed_loop`), and p and X₀ are
assembled from its numbers by those layouts (:func:`loop_inputs`: what :func:`build_closed_loop`
gives, bit for bit); the SX step is traced only if asked for (:attr:`ClosedLoop.step`). A
Setup with no content key — a plugin law, a field replaced, wired by hand — is traced.
"""

from __future__ import annotations

import functools
import re
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from rledctl.cache import LRUCache, memo_table
from rledctl.control.law import Law, check_layout
from rledctl.errors import ConfigError
from rledctl.interrupt import phase, run_process
from rledctl.ops import CASADI
from rledctl.sim.integrator import ExponentialRK4
from rledctl.sim.loop import closed_loop_sample, divergence_cause, loop_accumulators
from rledctl.sim.plant import rled_residual
from rledctl.sim.results import SimResult
from rledctl.sim.run_record import RunLog, run_info, sample_loop
from rledctl.sim.system import Setup
from rledctl.symbolic.codegen import (
    IF_ELSE_STATEMENTS,
    build_library,
    c_compiler,
    one_select_if_else,
)
from rledctl.symbolic.dynamics import aba_function, snapped_model

__all__ = [
    "ClosedLoop",
    "FLAGS",
    "LOOP_FLAGS",
    "INLINE_ABA_MAX",
    "inertia_pattern",
    "loop_key",
    "loop_source",
    "SIGNALS",
    "build_closed_loop",
    "machine_identity",
    "native_flags",
    "native_target",
    "Layout",
    "Packer",
    "closed_loop_chunk",
    "CompiledLoop",
    "SAMPLES_PER_CALL",
    "compile_loop",
    "fill_reference",
    "sinusoid_filler",
    "sinusoid_rows",
    "keyed_loop",
    "loop_inputs",
    "store_keyed_loop",
    "STEP_NAME",
    "in_place_call",
    "log_chunk",
    "log_divergence",
    "compiled_result",
    "run_compiled",
    "Simulator",
]


#: C compiler flags: -O1 plus hidden visibility (with the export macro kept), so CasADi's
#: small helpers (casadi_sq, casadi_fabs, ...) are inlined instead of PLT calls, and no fused
#: multiply-add contraction and no fast-math, so the C computes exactly what CasADi's VM
#: computes (a run without a compiler, in the VM, is the compiled run bit for bit). The
#: library is built on the machine that runs it: :func:`native_flags` adds this CPU's
#: ``-march`` (resolved to its name, so the cache key tells CPUs apart).
#:
#: Why -O1: the generated C is straight-line code CasADi has already reduced (common
#: subexpressions shared), so gcc's -O2/-O3 passes add compile time, not speed. Measured on
#: this project's 2-core machine (the same -march): the loop runs within 5–10 % of -O3
#: (ur5 2 s: 0.065 vs 0.059 s; panda, kinova 1 s: 0.048 vs 0.045 s), the ensemble's lanes
#: faster (8 × 1 s ur5: 0.32 vs 0.42 s), and builds 1.7–3.6× sooner (ur5 loop 1.5 vs 4.4 s,
#: lanes 2.2 vs 7.8 s); the results are bit-identical (IEEE arithmetic, no contraction).
#: These are the flags of CasADi's C as it generates it (the ensemble's lanes); the loop's
#: own C, whose inputs are read unguarded, is built with :data:`LOOP_FLAGS`.
FLAGS: tuple[str, ...] = (
    "-O1",
    "-fPIC",
    "-shared",
    "-ffp-contract=off",
    "-fvisibility=hidden",
    "-DGCC_HASCLASSVISIBILITY",
)

#: The flags of the compiled loop (:func:`compile_loop`; with :func:`native_flags`): -O2 and
#: no errno from libm (``sqrt`` of a negative then needs no library call to set it), else
#: :data:`FLAGS`. Why they differ: CasADi's guard of every input element read
#: (``a=arg[2]? arg[2][343] : 0;``) splits the step into thousands of basic blocks, which
#: made -O2 slow to build (ur5 11 s against 3.9 s at -O1) for ≤ 5 % at run time; the loop's
#: C reads its inputs unguarded (:func:`loop_source`), one basic block, and then -O2 runs the
#: sample 12–15 % sooner than the guarded C at -O1 (ur5 0.85, panda 0.88; two_link 0.93;
#: unguarded at -O1: 0.94, 0.91) and builds in about the same gcc time for ur5 (3.8 against
#: 3.9 CPU s), 1.35× for panda (6.4 against 4.7 CPU s; measured interleaved on this 2-core
#: machine at load ≈ 12, bench ``step_causes``), bit-identical (IEEE arithmetic, no
#: contraction, no fast-math: the paper case's result SHA-256 unchanged).
LOOP_FLAGS: tuple[str, ...] = ("-O2", "-fno-math-errno") + FLAGS[1:]


@functools.cache
def native_flags() -> tuple[str, ...]:
    """``("-march=<this CPU>",)`` as gcc resolves ``-march=native`` (empty if it cannot)."""
    arch = native_target().get("-march=", "")
    return (f"-march={arch}",) if arch.replace("-", "").isalnum() else ()


@functools.cache
def native_target() -> dict[str, str]:
    """gcc's target options under ``-march=native`` (``gcc -march=native -Q --help=target``):
    option → value, e.g. ``{"-march=": "znver3", "-mavx512f": "[enabled]", ...}`` (empty
    without gcc). The name of ``-march`` may not say every extension the CPU has (gcc 12
    names a Zen 4 ``znver3``, whose AVX-512 it enables under ``native`` only). Stored on
    disk under this machine's identity (:func:`machine_identity`), so a warm command starts no
    gcc (50–90 ms a command)."""
    import shutil

    from rledctl.cache import read_analysis, write_analysis

    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        return {}
    identity = machine_identity(cc)
    what = "sim.compiled.native_target"
    if identity is not None:
        stored = read_analysis(identity, what)
        if isinstance(stored, dict):
            return {str(k): str(v) for k, v in stored.items()}
    out = _query_target(cc)
    if out is None:  # gcc failed (or timed out): nothing stored
        return {}
    if identity is not None:
        write_analysis(identity, what, out)
    return out


def machine_identity(cc: str) -> str | None:
    """The SHA-256 (hex) of what gcc's ``-march=native`` answer depends on: the compiler
    (its resolved path, size and mtime), this CPU as Linux describes it (the first
    processor's vendor, family, model, stepping and flags in ``/proc/cpuinfo``) and rledctl's
    code (:func:`rledctl.cache.code_digest`); None where either cannot be read (then gcc is
    asked every time)."""
    import hashlib
    import os

    from rledctl.cache import code_digest

    try:
        real = os.path.realpath(cc)
        st = os.stat(real)
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            first = fh.read(1 << 16).split("\n\n")[0]
    except OSError:
        return None
    keys = ("vendor_id", "cpu family", "model", "stepping", "flags")
    cpu = [line.strip() for line in first.splitlines() if line.split(":")[0].strip() in keys]
    if not any(line.startswith("flags") for line in cpu):
        return None
    text = "\0".join([real, str(st.st_size), str(st.st_mtime_ns), *cpu, code_digest()])
    return hashlib.sha256(text.encode()).hexdigest()


def _query_target(cc: str) -> dict[str, str] | None:
    """``cc -march=native -Q --help=target`` as option → value; None if it fails."""
    import subprocess

    try:
        proc = run_process([cc, "-march=native", "-Q", "--help=target"], timeout=20, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    out: dict[str, str] = {}
    for line in proc.stdout.splitlines():
        parts = line.split()
        if len(parts) == 2 and parts[0].startswith("-m"):
            out.setdefault(parts[0], parts[1])
    return out


#: Symbolic ABAs up to this many instructions are expanded into the step at each use;
#: larger ones are one C function called 4·substeps times (less code: faster to compile
#: and, for 6–7 dof arms, faster to run since the step then fits the instruction cache).
INLINE_ABA_MAX = 600


#: The name of the traced step's Function and its C symbol in the loop's library.
STEP_NAME = "rledctl_cl_step"


#: The logged signals y of a sample, in order (see :func:`rledctl.sim.loop.closed_loop_sample`);
#: the law's other signals follow, as ``law.<name>`` (:attr:`ClosedLoop.law_signals`).
SIGNALS = ("x", "I_des", "u", "alpha_hat", "delta_hat", "u_variation", "peaks")


@dataclass(eq=False)
class ClosedLoop:
    """One sample of the whole loop as an SX Function, and how to read its vectors.

    Attributes:
        traced: ``step(X, r, p) → (X_next, y)`` (module docstring) once traced; None for a
            loop found by its content key (:func:`keyed_loop`), whose :attr:`step` is traced
            on first use by ``retrace``.
        state, params, signals: layouts of X, p and y.
        p_value: the numbers of p for this setup.
        x0_controller: X at sample 0 after x (flags, the law's initial state, code 0).
        controller: registry name of the law.
        n, log_every: joints, samples per logged sample.
        integrator: the plant step (its substeps and joint groups).
        inertia_pattern: the plant's inertial parameters that are inputs (p's
            ``plant.inertias``; :func:`inertia_pattern`), None if the plant is constant.
        retrace: builds this loop again by tracing (:func:`build_closed_loop`), for
            :attr:`step` when ``traced`` is None.
    """

    traced: ca.Function | None
    state: Layout
    params: Layout
    signals: Layout
    p_value: np.ndarray
    x0_controller: np.ndarray
    controller: str
    n: int
    integrator: ExponentialRK4
    log_every: int
    inertia_pattern: np.ndarray | None = None
    retrace: Callable[[], ClosedLoop] | None = field(default=None, repr=False)

    @property
    def step(self) -> ca.Function:
        """``step(X, r, p) → (X_next, y)`` as an SX Function (:data:`STEP_NAME`): the traced
        one, or, for a loop found by its content key, traced now (once) — with the same
        layouts, else RuntimeError (the key did not name everything the trace depends on)."""
        if self.traced is None:
            if self.retrace is None:
                raise RuntimeError("ClosedLoop: no step and nothing to trace it from")
            again = self.retrace()
            if (again.state, again.params, again.signals) != (
                self.state,
                self.params,
                self.signals,
            ):
                raise RuntimeError(
                    "ClosedLoop: the traced step's layouts differ from those stored under the "
                    "run's content key"
                )
            self.traced = again.traced
        return self.traced

    @property
    def substeps(self) -> int:
        """Exponential RK4 steps per sample."""
        return self.integrator.substeps

    @property
    def law_signals(self) -> dict[str, int]:
        """The law's other signals in y (name → size), in the order it returns them."""
        prefix = "law."
        return {k[len(prefix) :]: m for k, m in self.signals.fields if k.startswith(prefix)}

    def rows(self, Y: np.ndarray) -> dict[str, np.ndarray]:
        """The signals of y rows Y (m, size y) by name, as :meth:`RunLog.add` takes them."""
        return {k: Y[:, sl] for k, sl in self.signals.slices.items()}

    @property
    def n_r(self) -> int:
        """Size of r: t, q_d, q̇_d, q̈_d, q_d⁽³⁾, ν (5n + 1,)."""
        return 5 * self.n + 1

    def initial_state(self, q0: np.ndarray, q_dot0=None, I0=None) -> np.ndarray:
        """X at sample 0 from the plant's q0 [rad], q̇0 [rad/s] and I0 [A] (None: zero)."""
        n = np.asarray(q0).size
        x = [np.zeros(n) if v is None else np.asarray(v, float).ravel() for v in (q0, q_dot0, I0)]
        return np.concatenate(x + [self.x0_controller])


def build_closed_loop(
    setup: Setup, inline_dynamics: bool | None = None, parametric_plant: bool = True
) -> ClosedLoop:
    """The :class:`ClosedLoop` of a setup: step Function, layouts and parameter values.

    Args:
        setup: a :class:`~rledctl.sim.system.Setup` whose controller is a
            :class:`~rledctl.control.law.Law`.
        inline_dynamics: expand the ABA at each of its 4·substeps uses, or call it as one C
            function; None: expand it if it has at most :data:`INLINE_ABA_MAX` instructions.
        parametric_plant: the plant's inertial parameters (those of its
            :func:`inertia_pattern`) and rotor inertias are inputs (p) instead of constants
            (the default), so the plants of one robot — scaled inertias, payload masses, J —
            share one library: what a sweep, a tune or a notebook loop over plant numbers
            wants; the same per-sample cost as the constant form within 1 % (ur5's ABA 1617
            vs 1606 instructions) and the paper case's numbers bit for bit. False: the numbers
            compiled in (another library per plant).

    Raises:
        ConfigError: the controller is not a Law (a plain Python controller: use
            backend='python'), or the law reads an undeclared input or a free symbol.
    """
    plant, law, s = setup.plant, setup.controller, setup.settings
    if not isinstance(law, Law):
        name = getattr(law, "name", type(law).__name__)
        raise ConfigError(
            f"backend 'compiled' runs laws (rledctl.control.Law); controller '{name}' is a "
            "plain Python controller: use backend='python' or write it as a Law"
        )
    n = plant.n
    integrator = setup.integrator
    values = setup.parameter_values()
    S, P = Packer("X"), Packer("p")
    x0_law = law.initial_state()
    X = {
        "x": S.add("x", np.zeros(3 * n)),
        "first": S.add("first", 1.0),  # 1 at sample 0 (initialise, no update), 0 after
        **{k: S.add(k, v) for k, v in loop_accumulators(n).items()},
        "law": {k: S.add("law." + k, v) for k, v in x0_law.items()},
        "divergence": S.add("divergence", 0.0),
    }
    p = {
        sec: {k: P.add(f"{sec}.{k}", v) for k, v in values[sec].items()} for sec in ("loop", "law")
    }
    r = ca.SX.sym("r", 5 * n + 1)
    ref = {"t": r[0]}
    for i, k in enumerate(("q_d", "qd_dot", "qd_ddot", "qd_dddot")):
        ref[k] = r[1 + i * n : 1 + (i + 1) * n]
    nu = r[1 + 4 * n :]
    p["integrator"] = {k: P.add("integrator." + k, v) for k, v in values["integrator"].items()}
    P_block = integrator.matrix(CASADI, p["integrator"]["P"], "P")
    rhs, p["plant"], pattern = _plant_rhs(
        plant, P, values["plant"], P_block, inline_dynamics, parametric_plant
    )
    X_next, out = closed_loop_sample(CASADI, law, X, ref, nu, p, rhs, integrator, checked=True)
    check_layout(law, X_next["law"], x0_law)
    flat = [X_next["x"], X_next["first"], X_next["u_prev"], X_next["u_variation"]]
    flat += [X_next["peaks"]] + [X_next["law"][k] for k in x0_law] + [X_next["divergence"]]
    sig = [(k, ca.SX(out[k]) if not isinstance(out[k], ca.SX) else out[k]) for k in SIGNALS]
    sig += [("law." + k, _signal_vector(law, k, v)) for k, v in out["law"].items()]
    try:
        step = ca.Function(
            STEP_NAME,
            [S.sym, r, P.sym],
            [ca.vertcat(*flat), ca.vertcat(*[v for _, v in sig])],
            ["X", "r", "p"],
            ["X_next", "y"],
            {"cse": True},  # common subexpressions once (the same operations: same values)
        )
    except RuntimeError as exc:
        if "free" not in str(exc):
            raise
        raise ConfigError(
            f"law '{law.name}' uses symbols that are not its declared inputs {law.inputs}, "
            "state or parameters (CasADi: free variables)"
        ) from None
    return ClosedLoop(
        traced=step,
        state=S.layout,
        params=P.layout,
        signals=Layout(tuple((name, int(v.numel())) for name, v in sig)),
        p_value=P.value,
        x0_controller=S.value[3 * n :],
        controller=law.name,
        n=n,
        integrator=integrator,
        log_every=int(s.log_every),
        inertia_pattern=pattern,
    )


def _plant_rhs(plant, P, plant_values, P_block, inline: bool | None, parametric: bool = True):
    """(N, its parameters, the inertial pattern): the q̈ residual N(x) of eqs. (1)–(2)
    (:func:`~rledctl.sim.plant.rled_residual`) with the symbolic ABA on the plant's model, the
    plant's parameters added to p (``plant.*``) by name and, if ``parametric``, the
    :func:`inertia_pattern` whose parameters are in p (``plant.inertias``, then
    ``plant.armature``; None otherwise)."""
    pattern = inertia_pattern(plant) if parametric else None
    model = snapped_model(plant.model)
    aba = aba_function(model, "rledctl_cl_aba", parametric, pattern)
    called = not (aba.n_instructions() <= INLINE_ABA_MAX if inline is None else inline)
    used = [False] * plant.n  # the joints whose sin θ, cos θ the called ABA reads
    if called:  # sin θ, cos θ as inputs: the step's own (the law's Φa at q shares them)
        aba = aba_function(model, "rledctl_cl_aba", parametric, pattern, trig_inputs=True)
        args = aba.sx_in()
        q_ddot = aba.call(args)
        sin_q, cos_q = args[-2:]
        depends = [ca.depends_on(q_ddot[0], x[k]) for x in (sin_q, cos_q) for k in range(plant.n)]
        used = [a or b for a, b in zip(depends[: plant.n], depends[plant.n :], strict=True)]
        aba = ca.Function(aba.name(), args, q_ddot, {"never_inline": True})
    dynamics, constants = aba, []
    if parametric:
        inertia_values, armature_values = plant.inertial_parameters()
        inertias = P.add("plant.inertias", inertia_values[pattern])
        armature = P.add("plant.armature", armature_values)
        constants = [inertias, armature]

    def aba(q, q_dot, tau):
        if not called:
            return dynamics(q, q_dot, tau, *constants)
        trig = [[f(q[k]) if u else ca.SX(0.0) for k, u in enumerate(used)] for f in _TRIG]
        return dynamics(q, q_dot, tau, *constants, *(ca.vertcat(*t) for t in trig))

    pp = {k: P.add("plant." + k, v) for k, v in plant_values.items()}
    pp["P"] = P_block

    def rhs(x):
        return rled_residual(CASADI, x, aba, pp)

    return rhs, pp, pattern


#: sin and cos, in the order of :func:`~rledctl.symbolic.dynamics.aba_function`'s inputs.
_TRIG = (ca.sin, ca.cos)


def inertia_pattern(plant) -> np.ndarray:
    """Which of the plant's inertial parameters (10n, :meth:`RLEDPlant.inertial_parameters`'s
    order) are inputs of the parametric loop (bool (10n,)): those nonzero in the plant or in
    the nominal robot. The others are zeros of the generated code (its structure, like the
    kinematics): a URDF's diagonal inertias and axis-aligned centres of mass keep the ABA as
    short as with constant numbers (ur5: 1617 against 1606 instructions, all 60 parameters
    as inputs: 2227), and every plant with no new nonzero — scaled inertias, other payload
    masses at the same place — shares one library."""
    from rledctl.symbolic.regressor import full_parameters

    own = plant.inertial_parameters()[0]
    robot = plant.robot.model
    nominal = full_parameters(robot, np.zeros(robot.nv))[: own.size]
    return (own != 0.0) | (nominal != 0.0)


def _signal_vector(law, name: str, value) -> ca.SX:
    """A law's signal as an SX column (a matrix flattened column-major)."""
    try:
        return ca.vec(ca.densify(ca.SX(value)))
    except (NotImplementedError, TypeError, RuntimeError):
        raise ConfigError(
            f"law '{law.name}': signal '{name}' is not numeric ({type(value).__name__})"
        ) from None


@dataclass(frozen=True)
class Layout:
    """Named consecutive fields of a flat vector (the loop state X, parameters p, signals y)."""

    fields: tuple[tuple[str, int], ...]

    @functools.cached_property
    def size(self) -> int:
        """The vector's length (computed once: the drivers ask at every chunk)."""
        return sum(size for _, size in self.fields)

    @property
    def slices(self) -> dict[str, slice]:
        """Field name → its slice of the vector (a new dict each time)."""
        return dict(self._slices)

    @functools.cached_property
    def _slices(self) -> dict[str, slice]:
        out, start = {}, 0
        for name, size in self.fields:
            out[name] = slice(start, start + size)
            start += size
        return out


class Packer:
    """A flat symbolic vector built field by field, with a numeric value per field."""

    def __init__(self, prefix: str):
        self.prefix = prefix
        self.params: dict[str, ca.SX] = {}
        self._fields: list[tuple[str, int]] = []
        self._values: list[np.ndarray] = []

    def add(self, name: str, value) -> ca.SX:
        if name in self.params:
            raise ValueError(f"{self.prefix}: field {name} added twice")
        v = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
        self.params[name] = ca.SX.sym(f"{self.prefix}_{name}", v.size)
        self._fields.append((name, v.size))
        self._values.append(v)
        return self.params[name]

    @property
    def sym(self) -> ca.SX:
        return ca.vertcat(*self.params.values())

    @property
    def layout(self) -> Layout:
        return Layout(tuple(self._fields))

    @property
    def value(self) -> np.ndarray:
        return np.concatenate(self._values)


def closed_loop_chunk(
    step: ca.Function, log_every: int, blocks: int, base: int = 10
) -> ca.Function:
    """``chunk(X0, R, p) → (X_end, Z)``: ``blocks`` blocks of ``log_every`` samples, in MX.

    R is (n_r, S) with S = blocks·log_every, column k the r of sample k; p is shared by every
    call; Z is (size X + size y, blocks): column j is X at the start of block j and y of that
    block's first sample (the logged one). The other samples run a silent step (X only).
    Calls are nested at most ``base`` per level, so the C holds the step once.
    """
    if log_every < 1 or blocks < 1 or base < 2:
        raise ValueError(f"closed_loop_chunk: log_every {log_every}, blocks {blocks}, base {base}")
    X, r, p = step.mx_in()
    X1, y = step(X, r, p)
    block = ca.Function("rledctl_cl_block1", [X, r, p], [X1, ca.vertcat(X, y)])
    if log_every > 1:
        rest = _chain(step, log_every - 1, base, "rledctl_cl_silent", collect=False)
        R = ca.MX.sym("R", step.size1_in(1), log_every)
        first, others = ca.horzsplit(R, [0, 1, log_every])
        X1, z = block(X, first, p)
        X_end = rest.call([X1, others, p])[0]
        block = ca.Function(f"rledctl_cl_block{log_every}", [X, R, p], [X_end, z])
    return _chain(block, blocks, base, "rledctl_cl_chunk", collect=True)


def _chain(
    f: ca.Function, count: int, base: int, name: str, collect: bool, memo: dict | None = None
) -> ca.Function:
    """``F(X, R, p) → (X_end, Z)`` (or ``X_end`` alone if not ``collect``): ``count`` chained
    calls of ``f(X, R_f, p) → (X', z)``, R split by columns, at most ``base`` calls per level."""
    memo = {} if memo is None else memo
    if count in memo:
        return memo[count]
    if count <= base:
        parts = [(f, 1)] * count
    else:
        block = base
        while block * base < count:
            block *= base
        reps, rest = divmod(count, block)
        parts = [(_chain(f, block, base, name, collect, memo), block)] * reps
        if rest:
            parts.append((_chain(f, rest, base, name, collect, memo), rest))
    m = f.size2_in(1)
    X = ca.MX.sym("X", f.size1_in(0))
    R = ca.MX.sym("R", f.size1_in(1), count * m)
    p = ca.MX.sym("p", f.size1_in(2))
    cuts = np.concatenate([[0], np.cumsum([c * m for _, c in parts])]).astype(int).tolist()
    xk, zs = X, []
    for (fn, _), piece in zip(parts, ca.horzsplit(R, cuts), strict=True):
        res = fn.call([xk, piece, p])
        xk = res[0]
        if collect:
            zs.append(res[1])
    outs, names = [xk], ["X_end"]
    if collect:
        outs, names = [xk, ca.horzcat(*zs)], ["X_end", "Z"]
    F = ca.Function(f"{name}{count}", [X, R, p], outs, ["X", "R", "p"], names)
    memo[count] = F
    return F


#: Target samples per call of the compiled chunk (rounded to whole ``log_every`` blocks).
SAMPLES_PER_CALL = 4000


@dataclass(eq=False)
class CompiledLoop:
    """A :class:`ClosedLoop` compiled into one library (or CasADi's VM as fallback): the chunk
    driver (:func:`loop_source`) and the step itself, for the samples run one at a time.

    Attributes:
        loop: the :class:`ClosedLoop`.
        blocks: logged blocks per call; ``samples`` = blocks · log_every per call.
        compiled: whether the loop runs generated C (else CasADi's VM runs
            :func:`closed_loop_chunk` and the SX step).
        build_time_s: wall time of building the step, generating its C and compiling or
            loading it.
        library: the shared library (None in the VM).
    """

    loop: ClosedLoop
    blocks: int
    compiled: bool
    build_time_s: float
    library: Path | None = None
    _calls: dict = field(default_factory=dict, repr=False)

    @property
    def samples(self) -> int:
        return self.blocks * self.loop.log_every

    def __call__(self, X0: np.ndarray, R: np.ndarray, p: np.ndarray, X_end, Z) -> None:
        """One chunk in place: ``blocks`` blocks of ``log_every`` samples from X0 with R (S,
        n_r) and p; X_end the state after them, Z (blocks, nZ) column j = X at the start of
        block j and y of its first sample (:func:`closed_loop_chunk`'s Z). Arrays float64,
        C-contiguous; R holds at least S rows, Z exactly ``blocks`` rows."""
        if not self.compiled:
            chunk = self._calls.get("vm_chunk")
            if chunk is None:
                chunk = self._calls["vm_chunk"] = closed_loop_chunk(
                    self.loop.step, self.loop.log_every, self.blocks
                )
            X_dm, Z_dm = chunk(X0, R[: self.samples].T, p)
            X_end[:] = np.asarray(X_dm).ravel()
            Z[:] = np.asarray(Z_dm).T
            return
        driver = self._calls.get("driver")
        if driver is None:
            driver = self._calls["driver"] = _chunk_driver(self.library)
        arrays = (X0, R, p, X_end, Z)
        for a in arrays:
            if a.dtype != np.float64 or not a.flags.c_contiguous:
                raise ValueError("CompiledLoop: arrays must be C-contiguous float64")
        if R.shape[0] < self.samples or Z.shape[0] != self.blocks:
            raise ValueError(f"CompiledLoop: R {R.shape}, Z {Z.shape} for {self.blocks} blocks")
        code = driver(self.blocks, *(a.ctypes.data for a in arrays))
        if code:
            raise RuntimeError(f"rledctl_cl_chunk: evaluation failed (code {code})")

    def scratch(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """This thread's buffers of one call: R (samples, n_r), Z (blocks, nZ) and X_end
        (nX,), made once per runner and thread (a run's first touch of fresh pages costs
        ~1 µs a page: about 5 % of an 8000-sample ur5 run). What a call writes there is read
        before the next call (:class:`Simulator` copies what it keeps)."""
        local = self._calls.get("scratch")
        if local is None:
            local = self._calls["scratch"] = threading.local()
        buffers = getattr(local, "buffers", None)
        if buffers is None:
            loop = self.loop
            buffers = local.buffers = (
                np.zeros((self.samples, loop.n_r)),
                np.zeros((self.blocks, loop.state.size + loop.signals.size)),
                np.zeros(loop.state.size),
            )
        return buffers

    def sample(self, X: np.ndarray, r: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One sample ``step(X, r, p) → (X_next, y)`` as new (size,) arrays: the library's
        step (the chunk's own code, so the same numbers bit for bit) or CasADi's VM."""
        if not self.compiled:
            X_next, y = self.loop.step(X, r, p)
            return np.asarray(X_next).ravel(), np.asarray(y).ravel()
        local = self._calls.get("sample")
        if local is None:
            local = self._calls["sample"] = threading.local()
        kit = getattr(local, "kit", None)
        if kit is None:  # this thread's arrays, their addresses taken once (~2 µs each)
            loop = self.loop
            arrays = [np.zeros(k) for k in (loop.state.size, loop.n_r, loop.p_value.size)]
            arrays += [np.zeros(loop.state.size), np.zeros(loop.signals.size)]
            kit = local.kit = (
                _sample_function(self.library),
                arrays,
                [a.ctypes.data for a in arrays],
            )
        call, (Xb, rb, pb, Xn, yb), addresses = kit
        for buffer, given in ((Xb, X), (rb, r), (pb, p)):
            given = np.ravel(given)
            if given.shape != buffer.shape:
                raise ValueError(f"CompiledLoop.sample: {given.size} numbers, {buffer.size} read")
            buffer[:] = given
        code = call(*addresses)
        if code:
            raise RuntimeError(f"rledctl_cl_sample: evaluation failed (code {code})")
        return Xn.copy(), yb.copy()


def _chunk_driver(library: Path):
    import ctypes

    dll = ctypes.CDLL(str(library))
    fn = dll.rledctl_cl_chunk
    fn.argtypes = [ctypes.c_long] + [ctypes.c_void_p] * 5
    fn.restype = ctypes.c_int
    fn._rledctl_dll = dll  # kept loaded while the function is
    return fn


def _sample_function(library: Path):
    """The loop library's ``rledctl_cl_sample(X, r, p, X_next, y)`` (:func:`loop_source`): one
    sample of the chunk's own step body, through ctypes on arrays whose addresses are taken
    once (:meth:`CompiledLoop.sample`: ~3 µs a call beyond the step against ~12 µs through
    CasADi's external and its buffer on this 2-core machine)."""
    import ctypes

    dll = ctypes.CDLL(str(library))
    fn = dll.rledctl_cl_sample
    fn.argtypes = [ctypes.c_void_p] * 5
    fn.restype = ctypes.c_int
    fn._rledctl_dll = dll  # kept loaded while the function is
    return fn


def in_place_call(fn: ca.Function) -> Callable[[Sequence[np.ndarray], Sequence[np.ndarray]], None]:
    """``fn`` (a compiled ``casadi.external``) evaluated in place through CasADi's buffer
    interface (~1–3 µs a call, no copy): the returned ``call(args, results)`` reads each
    argument from and writes each result into a C-contiguous float64 array (column-major
    as CasADi stores it), in ``fn``'s input and output order; RuntimeError if the evaluation
    returns a failure code."""
    buf, run = fn.buffer()

    def call(args: Sequence[np.ndarray], results: Sequence[np.ndarray]) -> None:
        for i, a in enumerate(args):
            buf.set_arg(i, memoryview(a))
        for i, r in enumerate(results):
            buf.set_res(i, memoryview(r))
        run()
        if buf.ret() != 0:
            raise RuntimeError(f"{fn.name()}: evaluation failed (code {buf.ret()})")

    return call


def loop_source(
    step: ca.Function, log_every: int, unguarded: bool = True, one_select: bool = True
) -> str:
    """The C of the compiled loop: CasADi's C of ``step`` (exported under its own name, for
    the samples run one at a time) and the chunk driver

        int rledctl_cl_chunk(long blocks, const double* X0, const double* R,
                             const double* p, double* X_end, double* Z)

    which chains ``blocks`` blocks of ``log_every`` samples — R (S, n_r) row k the r of
    sample k, p shared — writing X at the start of block j and y of its first sample into
    row j of Z (blocks, nX + ny), the state after the last sample into X_end: the numbers of
    :func:`closed_loop_chunk` (the same step, called in the same order), without its
    nested MX calls and their copies of X and Z at every level; and

        int rledctl_cl_sample(const double* X, const double* r, const double* p,
                              double* X_next, double* y)

    one sample of the same step body (:meth:`CompiledLoop.sample`). CasADi's small helpers
    (``casadi_sq``, ``casadi_fabs``, ``casadi_copy``, ...) are made ``static inline`` so that
    gcc inlines them (a call each otherwise; the same arithmetic), fmin and fmax written out
    (:data:`_MIN_MAX`), and each if_else one select instead of a select, its complement and
    their sum (:func:`~rledctl.symbolic.codegen.one_select_if_else`; the same doubles).

    CasADi's C tests the pointer of an input at every element it reads
    (``a=arg[2]? arg[2][343] : 0;``: a null input reads as zeros) — ~1000 tests and branches
    a ur5 sample, and thousands of basic blocks that make gcc's -O2 slow to compile. The
    step's body reads its inputs unguarded (:func:`_unguarded`): the driver passes it X, r
    and p, and the exported step substitutes zeros for a null input before calling it (the
    same numbers, CasADi's convention kept). Results are still tested (the driver passes no
    y for the samples it does not log). ``unguarded=False``: CasADi's C as it is, and
    ``one_select=False``: CasADi's if_else as it writes it (the bench's ``step_causes``
    measures each difference)."""
    cg = ca.CodeGenerator(f"{step.name()}.c", {"with_header": False, "casadi_real": "double"})
    cg.add(step)
    src = _HELPER.sub(r"static inline \1 casadi_", cg.dump())
    for call, inline in _MIN_MAX.items():
        src = src.replace(call, inline)
    if one_select:
        src = one_select_if_else(src)
    src, body = _unguarded(src, step.name()) if unguarded else (src, step.name())
    nX, nr, nP = (int(step.nnz_in(i)) for i in range(3))
    sizes = {
        "NX": nX,
        "NR": nr,
        "NP": nP,
        "NIN": max(nX, nr, nP, 1),
        "NZ": nX + int(step.nnz_out(1)),
        "LE": int(log_every),
        "SZ_ARG": max(int(step.sz_arg()), 3),
        "SZ_RES": max(int(step.sz_res()), 2),
        "SZ_IW": max(int(step.sz_iw()), 1),
        "SZ_W": max(int(step.sz_w()), 1),
    }
    defines = "".join(f"#define RLEDCTL_{k} {v}\n" for k, v in sizes.items())
    wrapper = "" if body == step.name() else _EXPORTED.replace("STEP", step.name())
    return (
        src
        + "\n/* rledctl: the chunk driver (sim/compiled.py, loop_source) */\n"
        + "#include <stdlib.h>\n#include <string.h>\n"
        + defines
        + wrapper.replace("BODY", body)
        + _DRIVER.replace("STEP", body)
    )


def _unguarded(src: str, name: str) -> tuple[str, str]:
    """``(C, the function the driver calls)``: CasADi's C with every input element read
    without its null test (:data:`_INPUT_GUARD`) and the exported ``name`` removed (the body
    it called is returned; :data:`_EXPORTED` replaces it) — or ``(src, name)`` unchanged when
    the C is not of the form this expects (an exported ``name`` that only calls its body, no
    call passing a null input to a function within)."""
    found = re.search(_CASADI_EXPORTED.replace("NAME", re.escape(name)), src)
    if found is None or _NULL_ARGUMENT.search(src):
        return src, name
    src = src[: found.start()] + src[found.end() :]
    return _INPUT_GUARD.sub(r"arg[\1][\2]", src), found.group(1)


#: An input element as CasADi reads it (``arg[2]? arg[2][343] : 0``): a null input is zeros.
_INPUT_GUARD = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")

#: A call that passes a null input to a function of the same C (then the guards stay).
_NULL_ARGUMENT = re.compile(r"\barg\[\d+\] ?= ?0;")

#: CasADi's exported function (NAME) that calls its body (group 1).
_CASADI_EXPORTED = (
    r"CASADI_SYMBOL_EXPORT int NAME\(const casadi_real\*\* arg, casadi_real\*\* res, "
    r"casadi_int\* iw, casadi_real\* w, int mem\)\{\n  return (casadi_f\d+)\(arg, res, iw, w, "
    r"mem\);\n\}\n"
)

#: The exported step over the unguarded body: a null input reads as zeros (CasADi's
#: convention), the caller's arg array (``sz_arg`` entries, the body's scratch beyond the
#: three inputs) copied so that the substitution does not write into it.
_EXPORTED = r"""
CASADI_SYMBOL_EXPORT int STEP(const casadi_real** arg, casadi_real** res, casadi_int* iw,
    casadi_real* w, int mem) {
  static const casadi_real zeros[RLEDCTL_NIN];
  const casadi_real* a[RLEDCTL_SZ_ARG];
  int i;
  for (i = 0; i < RLEDCTL_SZ_ARG; ++i) a[i] = i < 3 && !arg[i] ? zeros : arg[i];
  return BODY(a, res, iw, w, mem);
}
"""


#: A helper's definition in CasADi's C (``casadi_real casadi_sq(casadi_real x) {...``).
_HELPER = re.compile(r"^(casadi_real|void|casadi_int) casadi_", re.MULTILINE)

#: CasADi's fmin/fmax helpers call libm (gcc keeps the call: minsd differs on NaN); written
#: out with libm's results — the other operand if one is NaN, the second of two equal ones
#: (−0 and +0 alike) — they inline (the same numbers as the VM's fmin/fmax; Panda: 32
#: calls a sample).
_MIN_MAX = {
    "return fmin(x, y);": "return x < y ? x : (y != y ? x : y);",
    "return fmax(x, y);": "return x > y ? x : (y != y ? x : y);",
}

_DRIVER = r"""
CASADI_SYMBOL_EXPORT int rledctl_cl_chunk(long blocks, const casadi_real* X0,
    const casadi_real* R, const casadi_real* p, casadi_real* Xe, casadi_real* Z) {
  const casadi_real* arg[RLEDCTL_SZ_ARG];
  casadi_real* res[RLEDCTL_SZ_RES];
  casadi_int iw[RLEDCTL_SZ_IW];
  casadi_real *XA, *XB, *XT, *w, *z;
  long b, s, k;
  void* mem = malloc(sizeof(casadi_real) * (2 * RLEDCTL_NX + RLEDCTL_SZ_W));
  if (!mem) return 2;
  XA = (casadi_real*) mem; XB = XA + RLEDCTL_NX; w = XB + RLEDCTL_NX;
  memcpy(XA, X0, sizeof(casadi_real) * RLEDCTL_NX);
  for (b = 0; b < blocks; ++b) {
    z = Z + b * RLEDCTL_NZ;
    memcpy(z, XA, sizeof(casadi_real) * RLEDCTL_NX);  /* X at the block's start */
    for (s = 0; s < RLEDCTL_LE; ++s) {
      k = b * RLEDCTL_LE + s;
      arg[0] = XA; arg[1] = R + k * RLEDCTL_NR; arg[2] = p;
      res[0] = XB; res[1] = s == 0 ? z + RLEDCTL_NX : 0;  /* y of the block's first sample */
      if (STEP(arg, res, iw, w, 0)) { free(mem); return 1; }
      XT = XA; XA = XB; XB = XT;
    }
  }
  memcpy(Xe, XA, sizeof(casadi_real) * RLEDCTL_NX);
  free(mem);
  return 0;
}

CASADI_SYMBOL_EXPORT int rledctl_cl_sample(const casadi_real* X, const casadi_real* r,
    const casadi_real* p, casadi_real* X_next, casadi_real* y) {
  const casadi_real* arg[RLEDCTL_SZ_ARG];
  casadi_real* res[RLEDCTL_SZ_RES];
  casadi_int iw[RLEDCTL_SZ_IW];
  int code;
  casadi_real* w = (casadi_real*) malloc(sizeof(casadi_real) * RLEDCTL_SZ_W);
  if (!w) return 2;
  arg[0] = X; arg[1] = r; arg[2] = p;
  res[0] = X_next; res[1] = y;
  code = STEP(arg, res, iw, w, 0);
  free(w);
  return code;
}
"""


def loop_key(step: ca.Function, log_every: int) -> str:
    """What :func:`loop_source`'s C is made of, as text for the cache key: CasADi's
    serialisation of ``step``, ``log_every`` and the generator itself (its code and
    templates). A warm start hashes it (~0.03 s for ur5's step) instead of generating the C
    (~0.08 s): the C is generated only to build a library."""
    return "\0".join([step.serialize(), str(int(log_every)), _generator_text()])


@functools.cache
def _generator_text() -> str:
    import inspect

    templates = [_DRIVER, _EXPORTED, _CASADI_EXPORTED, _INPUT_GUARD.pattern]
    templates += [_NULL_ARGUMENT.pattern, _HELPER.pattern, repr(sorted(_MIN_MAX.items()))]
    code = [inspect.getsource(f) for f in (loop_source, _unguarded, one_select_if_else)]
    templates += [IF_ELSE_STATEMENTS.pattern]
    return "\0".join([*code, *templates])


def compile_loop(
    setup: Setup,
    samples: int = SAMPLES_PER_CALL,
    inline_dynamics: bool | None = None,
    flags: tuple[str, ...] | None = None,
    parametric_plant: bool = True,
) -> CompiledLoop:
    """Build the step of ``setup``, generate its C with the chunk driver (:func:`loop_source`),
    compile it (cached by content) or load it; CasADi's VM (one warning) without a compiler.

    A Setup with a content key (:attr:`~rledctl.sim.system.Setup.content_key`: built from a
    scenario, no plugin, no field replaced since) whose loop was compiled before is not traced:
    :func:`keyed_loop` finds its library and layouts under that key (its step is traced only if
    asked for: :attr:`ClosedLoop.step`); otherwise the step is traced and, once built, stored
    under the key (:func:`store_keyed_loop`).

    Args:
        setup: a :class:`~rledctl.sim.scenario.Setup`.
        samples: target samples per call (rounded up to whole ``log_every`` blocks; not part
            of the code: the driver takes the blocks per call).
        inline_dynamics: see :func:`build_closed_loop`.
        flags: C compiler flags (default :data:`LOOP_FLAGS` + :func:`native_flags`; part of the
            cache key).
        parametric_plant: see :func:`build_closed_loop`.
    """
    t0 = time.perf_counter()
    flags = LOOP_FLAGS + native_flags() if flags is None else flags
    found = keyed_loop(setup, inline_dynamics, flags, parametric_plant)
    if found is not None:
        loop, lib = found
    else:
        loop = build_closed_loop(setup, inline_dynamics, parametric_plant)
        lib = build_library(
            "rledctl_cl_loop",
            functools.partial(loop_source, loop.step, loop.log_every),
            flags,
            None,
            key=loop_key(loop.step, loop.log_every),
        )
        if lib is not None:
            store_keyed_loop(setup, loop, lib, inline_dynamics, flags, parametric_plant)
    blocks = max(1, -(-int(samples) // loop.log_every))
    return CompiledLoop(loop, blocks, lib is not None, time.perf_counter() - t0, lib)


def keyed_loop(
    setup: Setup,
    inline_dynamics: bool | None,
    flags: tuple[str, ...],
    parametric_plant: bool = True,
) -> tuple[ClosedLoop, Path] | None:
    """The :class:`ClosedLoop` of ``setup`` and its compiled library without tracing: what
    :func:`store_keyed_loop` stored under the Setup's content key, the build's options and
    the compiler (:func:`_keyed_what`) — the library's file name in the cache, the layouts of
    X, p and y, the inertial pattern, the law's name and the plant step's structure — with
    p and X at sample 0 assembled from the Setup's numbers by those layouts
    (:func:`loop_inputs`: the values :func:`build_closed_loop` would give, bit for bit). The
    step itself is traced only when asked for (:attr:`ClosedLoop.step`). None — trace — when
    the Setup has no content key (a plugin, a field replaced, wired by hand), nothing is
    stored, the library is gone from the cache, or the Setup's numbers do not fit the layouts.
    """
    content = setup.content_key
    if content is None or not isinstance(setup.controller, Law):
        return None
    from rledctl.cache import cache_dir, read_analysis, used

    what = _keyed_what(inline_dynamics, flags, parametric_plant)
    if what is None:
        return None
    record = read_analysis(content, what)
    if not isinstance(record, dict):
        return None
    try:
        lib = cache_dir() / str(record["library"])
        if lib.parent != cache_dir() or not lib.is_file():
            return None
        state, params, signals = (
            Layout(tuple((str(k), int(m)) for k, m in record[name]))
            for name in ("state", "params", "signals")
        )
        pattern = record["inertia_pattern"]
        pattern = None if pattern is None else np.asarray(pattern, dtype=bool)
        if setup.integrator.key() != record["integrator"]:
            return None
        x0_controller, p = loop_inputs(setup, state, params, pattern)
    except (KeyError, TypeError, ValueError):  # an entry of another shape: trace
        return None
    loop = ClosedLoop(
        traced=None,
        state=state,
        params=params,
        signals=signals,
        p_value=p,
        x0_controller=x0_controller,
        controller=setup.controller.name,
        n=setup.plant.n,
        integrator=setup.integrator,
        log_every=int(setup.settings.log_every),
        inertia_pattern=pattern,
        retrace=functools.partial(build_closed_loop, setup, inline_dynamics, parametric_plant),
    )
    return loop, used(lib)


def store_keyed_loop(
    setup: Setup,
    loop: ClosedLoop,
    library: Path,
    inline_dynamics: bool | None,
    flags: tuple[str, ...],
    parametric_plant: bool = True,
) -> None:
    """Store what :func:`keyed_loop` needs to run ``loop`` (traced from ``setup`` with these
    options, compiled into ``library``) again without tracing, under the Setup's content key
    (nothing without one, or for a library outside the cache directory)."""
    content = setup.content_key
    what = _keyed_what(inline_dynamics, flags, parametric_plant)
    from rledctl.cache import cache_dir, write_analysis

    if content is None or what is None or Path(library).parent != cache_dir():
        return
    pattern = loop.inertia_pattern
    record = {
        "library": Path(library).name,
        "state": [list(f) for f in loop.state.fields],
        "params": [list(f) for f in loop.params.fields],
        "signals": [list(f) for f in loop.signals.fields],
        "inertia_pattern": None if pattern is None else [bool(b) for b in pattern],
        "integrator": loop.integrator.key(),
    }
    write_analysis(content, what, record)


def _keyed_what(
    inline_dynamics: bool | None, flags: tuple[str, ...], parametric_plant: bool
) -> str | None:
    """The name of a keyed loop's entry besides the content key: the build's options and the
    compiler (:func:`~rledctl.symbolic.codegen.c_compiler`, the one
    :func:`~rledctl.symbolic.codegen.build_library` builds with, and its path); None without a
    compiler (CasADi's VM runs the traced step)."""
    import shutil

    cc = c_compiler()
    if cc is None:
        return None
    options = [str(inline_dynamics), str(bool(parametric_plant)), " ".join(flags), cc]
    options.append(str(shutil.which(cc)))
    return "sim.compiled.loop:" + "\0".join(options)


def loop_inputs(
    setup: Setup, state: Layout, params: Layout, pattern: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """(X at sample 0 after x, p) of ``setup`` in the layouts of a loop traced from a Setup of
    the same structure — :attr:`ClosedLoop.x0_controller` and :attr:`ClosedLoop.p_value`
    as :func:`build_closed_loop` assembles them (the flags, accumulators, the law's initial
    state and the code 0; the loop's, law's, integrator's and plant's parameters, with the
    inertial parameters of ``pattern`` when the plant is parametric), without tracing.

    Raises:
        ValueError: a field is missing, extra or of another size, or the plant's inertial
            parameters do not fit ``pattern``.
    """
    plant, law = setup.plant, setup.controller
    n = plant.n
    values: dict[str, Any] = {
        f"{section}.{k}": v
        for section, fields in setup.parameter_values().items()
        for k, v in fields.items()
    }
    if pattern is not None:
        inertias, values["plant.armature"] = plant.inertial_parameters()
        if pattern.shape != inertias.shape or np.any(inertias[~pattern] != 0.0):
            raise ValueError(
                "the plant's inertial parameters are nonzero where the loop's parametric plant "
                "has zeros (another payload place or inertia structure)"
            )
        values["plant.inertias"] = inertias[pattern]
    X: dict[str, Any] = {"first": 1.0, **loop_accumulators(n)}
    X.update({"law." + k: v for k, v in law.initial_state().items()})
    X["divergence"] = 0.0
    x_fields = state.fields
    if not x_fields or x_fields[0] != ("x", 3 * n):
        raise ValueError("X does not start with x (3n,)")
    return _assembled(Layout(x_fields[1:]), X, "X"), _assembled(params, values, "p")


def _assembled(layout: Layout, values: Mapping[str, Any], what: str) -> np.ndarray:
    """``values`` by name in ``layout``'s order, each as :class:`Packer` stores it."""
    names = {name for name, _ in layout.fields}
    if names != set(values):
        raise ValueError(
            f"{what} fields differ (missing {sorted(names - set(values))}, "
            f"extra {sorted(set(values) - names)})"
        )
    parts = []
    for name, size in layout.fields:
        v = np.atleast_1d(np.asarray(values[name], dtype=float)).ravel()
        if v.size != size:
            raise ValueError(f"{what}.{name} has {v.size} values, not {size}")
        parts.append(v)
    return np.concatenate(parts) if parts else np.zeros(0)


class Simulator:
    """Step a :class:`~rledctl.sim.system.Setup` through its compiled loop: the stepping API
    (in the manner of Drake's ``Simulator.Initialize()`` / ``AdvanceTo(t)``).

    ``initialize()`` puts the loop at sample 0 (x = (q0, q̇0, I0), the law's initial state);
    ``advance_to(t)`` runs samples k = current … round(t/Ts) − 1 and stops *before* the sample
    at t (so the state at t can be read or changed first); at the run's end (t = duration)
    the last sample is evaluated for its log row. ``x`` is the plant state (q, q̇, I) (3n,)
    [rad, rad/s, A] at the current time, settable (a disturbance: it changes only what
    follows); ``state`` the whole loop state X (the law's state, the accumulators);
    ``result()`` the :class:`~rledctl.sim.results.SimResult` of what ran. Stepping in pieces
    is bit-identical to one uninterrupted run (:func:`run_compiled` is one ``advance_to``):
    the samples are the same compiled blocks or the library's step running them one at a
    time (the same code), the current noise the same stream, sample by sample.

    Args:
        setup: the run's wiring.
        runner: a :class:`CompiledLoop` of this setup to reuse (default: :func:`compile_loop`).
        parametric_plant: see :func:`build_closed_loop` (ignored with ``runner``).
        monitor: ``monitor(simulator) -> str | None``, called after every compiled block of
            samples and at the end of each ``advance_to``: a string stops the run with that
            status (e.g. ``"stopped"``), what the divergence code does for a diverged state.
    """

    def __init__(
        self,
        setup: Setup,
        runner: CompiledLoop | None = None,
        parametric_plant: bool = True,
        monitor: Callable[[Simulator], str | None] | None = None,
    ):
        self.setup = setup
        self.runner = runner or compile_loop(setup, parametric_plant=parametric_plant)
        self.monitor = monitor
        self.initialize()

    # ------------------------------------------------------------------ state

    def initialize(self) -> Simulator:
        """Back to sample 0: the initial state, an empty log, the noise stream restarted."""
        setup, loop, s = self.setup, self.runner.loop, self.setup.settings
        n, le = loop.n, loop.log_every
        self.steps = int(round(s.duration / s.Ts))
        self.k = 0
        self.X = np.concatenate([setup.x0(), loop.x0_controller])
        self.p = np.ascontiguousarray(loop.p_value, dtype=float)
        sig = loop.signals.slices
        size = {k: sig[k].stop - sig[k].start for k in ("alpha_hat", "delta_hat")}
        self.log = RunLog(
            self.steps // le + 2, n, size["alpha_hat"], size["delta_hat"], loop.law_signals
        )
        self.status, self.divergence = "running", None
        self.wall_time_s = 0.0
        self._std = float(setup.measurement.current_noise_std)
        self._rng = np.random.default_rng(setup.measurement.seed)  # the python backend's stream
        self._drawn, self._drawn_from = np.zeros((0, n)), 0
        self._R, self._Z, self._X_end = self.runner.scratch()
        return self

    @property
    def time(self) -> float:
        """The current time k·Ts [s] (the next sample's)."""
        return self.k * self.setup.settings.Ts

    @property
    def finished(self) -> bool:
        """Whether the run has ended (its last sample done, diverged or stopped)."""
        return self.status != "running"

    @property
    def x(self) -> np.ndarray:
        """The plant state (q, q̇, I) (3n,) [rad, rad/s, A] at :attr:`time` (a copy)."""
        return self.X[: 3 * self.runner.loop.n].copy()

    @x.setter
    def x(self, value) -> None:
        n3 = 3 * self.runner.loop.n
        value = np.asarray(value, float).ravel()
        if value.shape != (n3,) or not np.all(np.isfinite(value)):
            raise ConfigError(f"Simulator.x: expected {n3} finite numbers (q, q̇, I)")
        self.X[:n3] = value

    @property
    def state(self) -> np.ndarray:
        """The whole loop state X at :attr:`time` (layout: ``runner.loop.state``; a copy)."""
        return self.X.copy()

    @state.setter
    def state(self, value) -> None:
        value = np.asarray(value, float).ravel()
        if value.shape != self.X.shape:
            raise ConfigError(f"Simulator.state: expected {self.X.size} numbers")
        self.X[:] = value

    # ------------------------------------------------------------------ running

    def advance_to(self, t: float, progress: bool | None = False) -> str:
        """Run up to time ``t`` [s] (rounded to a sample, at most the duration); returns the
        status: ``"running"``, ``"ok"`` (the run's end reached), ``"diverged"``,
        ``"interrupted"`` (Ctrl-C where partial runs are kept) or the monitor's."""
        s = self.setup.settings
        if self.finished:
            return self.status
        K = min(self.steps, int(round(float(t) / s.Ts)))
        if K < self.k:
            raise ConfigError(
                f"Simulator.advance_to({t:g}): the run is at t = {self.time:g} s (no going back: "
                "initialize() restarts it)"
            )
        wall0 = time.perf_counter()
        with sample_loop(K - self.k, progress) as run:
            phase("compiled-run")
            start = self.k
            while self.k < K and not self.finished:
                self._advance(K)
                if self.monitor is not None and not self.finished:
                    stop = self.monitor(self)
                    if stop:
                        self.status = str(stop)
                done = self.k - start
                run.bar.update(done - done % run.bar.every)
            if self.k == self.steps and not self.finished:
                self._last_sample()
        if run.interrupted:  # Ctrl-C / SIGTERM: the partial result
            self.status = "interrupted"
        self.wall_time_s += time.perf_counter() - wall0
        return self.status

    def result(self, info: dict | None = None) -> SimResult:
        """The :class:`~rledctl.sim.results.SimResult` of the samples run so far
        (``info["backend"] = "compiled"``; status ``"running"`` before the end)."""
        return compiled_result(
            self.setup,
            self.runner,
            self.log,
            self.status,
            self.divergence,
            self.wall_time_s,
            info,
        )

    # ------------------------------------------------------------------ internals

    def _noise(self, k: int, m: int) -> np.ndarray:
        """ν for samples k … k+m−1 (m, n), drawn once each in sample order from the stream."""
        n = self.runner.loop.n
        drop = k - self._drawn_from
        self._drawn, self._drawn_from = self._drawn[drop:], k
        need = m - self._drawn.shape[0]
        if need > 0:
            fresh = self._rng.standard_normal((need, n))
            self._drawn = np.concatenate([self._drawn, fresh]) if self._drawn.size else fresh
        return self._drawn[:m]

    def _reference(self, k: int, m: int) -> np.ndarray:
        loop, s = self.runner.loop, self.setup.settings
        R = self._R[:m] if m <= self._R.shape[0] else np.zeros((m, loop.n_r))
        t = np.arange(k, k + m) * s.Ts
        noise = self._noise(k, m) if self._std != 0.0 else None
        fill_reference(R, t, self.setup.trajectory, loop.n, noise)
        return R

    def _advance(self, K: int) -> None:
        """Samples from k toward K: one compiled chunk where whole blocks fit (k on the
        log_every grid), else sample by sample (the chunk's own step: its numbers bit for
        bit)."""
        runner, loop = self.runner, self.runner.loop
        le, nb, S, k0 = loop.log_every, runner.blocks, runner.samples, self.k
        if k0 % le or K - k0 < le:
            self._single_samples(min(K, k0 + le - k0 % le) - k0)
            return
        R = self._reference(k0, S)
        runner(self.X, R, self.p, self._X_end, self._Z)
        accept = min(nb, (K - k0) // le)  # whole blocks before K
        nX = loop.state.size
        X_next = self._X_end if accept == nb else self._Z[accept, :nX]
        t = R[:, 0]  # the chunk's times k·Ts [s], as _reference wrote them
        starts = k0 + le * np.arange(accept)
        Z = self._Z[:accept]
        end = log_chunk(
            loop,
            self.setup,
            self.log,
            self.p,
            R,
            Z,
            X_next,
            t,
            starts,
            k0,
            self.steps,
            loop.rows,
            runner.sample,
        )
        if end is not None:
            self.status, self.divergence = end
            return
        self.X = np.array(X_next, dtype=float)
        self.k = k0 + le * accept

    def _single_samples(self, m: int) -> None:
        """m samples one at a time (:meth:`CompiledLoop.sample`: the library's step, or
        CasADi's VM), logged on the log_every grid, the divergence stopped."""
        loop, s = self.runner.loop, self.setup.settings
        n, le = loop.n, loop.log_every
        R = self._reference(self.k, m).copy()
        i_div = loop.state.slices["divergence"].start
        for j in range(m):
            k = self.k
            X_next, y = self.runner.sample(self.X, R[j], self.p)
            if k % le == 0:
                self.log.add(np.array([k * s.Ts]), R[j : j + 1, 1 : 1 + n], loop.rows(y[None]))
            if X_next[i_div] != 0:
                self._diverged(k, X_next, y)
                return
            self.X, self.k = X_next, k + 1

    def _last_sample(self) -> None:
        """The run's last sample (k = steps): its log row, then the run is over."""
        loop, s = self.runner.loop, self.setup.settings
        n = loop.n
        R = self._reference(self.k, 1)
        y = self.runner.sample(self.X, R[0], self.p)[1]
        self.log.add(np.array([self.k * s.Ts]), R[:1, 1 : 1 + n], loop.rows(y[None]))
        self.status = "ok"

    def _diverged(self, k: int, X_next: np.ndarray, y: np.ndarray) -> None:
        loop = self.runner.loop
        self.divergence = log_divergence(loop, self.setup, self.log, k, X_next, y.copy())
        self.status = "diverged"


def compiled_result(
    setup: Setup,
    runner,
    log: RunLog,
    status: str,
    divergence: dict | None,
    wall_time_s: float,
    info: Mapping[str, Any] | None = None,
) -> SimResult:
    """The :class:`~rledctl.sim.results.SimResult` of one compiled run — alone
    (:class:`Simulator`) or an ensemble's member — from its log: :func:`run_info` of the
    runner (a :class:`CompiledLoop` or an ensemble's, with ``loop``, ``compiled``,
    ``build_time_s``, ``samples``), then ``info``."""
    loop, ctl = runner.loop, setup.controller
    meta = run_info(
        "compiled",
        setup.settings,
        loop.integrator,
        loop.controller,
        setup.plant.robot.name,
        status,
        divergence,
        wall_time_s,
        log.last_u_variation,
        log.last_peaks,
        compiled_code=runner.compiled,
        build_time_s=runner.build_time_s,
        samples_per_call=runner.samples,
    )
    meta.update(info or {})
    return SimResult(
        **log.arrays(),
        theta_min=np.asarray(getattr(ctl, "theta_min", np.zeros(0)), float),
        theta_max=np.asarray(getattr(ctl, "theta_max", np.zeros(0)), float),
        joint_names=tuple(setup.plant.robot.joint_names),
        info=meta,
    )


def log_divergence(loop: ClosedLoop, setup: Setup, log: RunLog, k: int, X_next, y) -> dict:
    """Log the row of a run that diverged at sample k (its state x_{k+1} with the signals y
    of sample k, the time over the limits up to t_{k+1}; ``y`` is written into) and return
    the divergence record ``{"t": t_{k+1}, "cause": ...}``."""
    s, n, sig = setup.settings, loop.n, loop.signals.slices
    t_div = (k + 1) * s.Ts
    x_div = X_next[: 3 * n]
    cause = divergence_cause(x_div, n, s, int(X_next[loop.state.slices["divergence"].start]))
    y[sig["x"]] = x_div  # x_{k+1} with the signals of sample k
    y[sig["peaks"]] = X_next[loop.state.slices["peaks"]]  # time over up to t_{k+1}
    q_des = setup.trajectory.evaluate(t_div)[0][None]
    log.add(np.array([t_div]), q_des, loop.rows(y[None]))
    return {"t": t_div, "cause": cause}


def run_compiled(
    setup: Setup,
    info: dict | None = None,
    progress: bool | None = None,
    runner: CompiledLoop | None = None,
    parametric_plant: bool = True,
) -> SimResult:
    """Run a :class:`~rledctl.sim.system.Setup` through the compiled loop: one
    :class:`Simulator` advanced to the duration.

    Same semantics as :func:`rledctl.sim.python_backend.run_python`: the same log times (every
    ``log_every``-th sample and the last), divergence stops the run with its time and cause
    and keeps the log up to it (the block it happened in is replayed sample by sample with
    the library's step, which also runs the samples of a last, partial block); Ctrl-C stops it
    with ``status = "interrupted"`` and keeps what was simulated (where
    :func:`rledctl.interrupt.keeps_partial_runs`; else the interrupt propagates).

    Args:
        setup: the scenario's objects (``Scenario.build()``).
        info: extra entries for ``SimResult.info``.
        progress: progress bar (None: ``setup.settings.progress``, i.e. automatic).
        runner: a :class:`CompiledLoop` of this setup to reuse (default: :func:`compile_loop`).
        parametric_plant: build the loop with the plant's inertias as inputs (the default;
            see :func:`build_closed_loop`); ignored when ``runner`` is given.

    Returns:
        :class:`~rledctl.sim.results.SimResult`, ``info["backend"] = "compiled"``.

    Raises:
        ConfigError: the controller has no compiled form (use backend='python').
    """
    s = setup.settings
    sim = Simulator(setup, runner, parametric_plant)
    sim.advance_to(s.duration, s.progress if progress is None else progress)
    return sim.result(info)


def fill_reference(
    R: np.ndarray, t: np.ndarray, trajectory, n: int, noise: np.ndarray | None = None
) -> None:
    """Fill a chunk's R (m, n_r = 5n + 1: :attr:`ClosedLoop.n_r`) at times t (m,) [s]: r's
    t, q_d, q̇_d, q̈_d, q_d⁽³⁾ — ``trajectory.evaluate(t)``'s numbers bit for bit, written in
    place: a :class:`~rledctl.model.trajectory.Sinusoid`'s by :func:`sinusoid_rows` (C: one
    libm ``sincos`` per joint and sample, where it gives NumPy's sin and cos), any other's by
    :meth:`~rledctl.model.trajectory_base.Trajectory.evaluate_into` — and ν, the current
    noise ``noise`` (m, n) [A] (None: zeros)."""
    from rledctl.model.trajectory import Sinusoid

    if isinstance(trajectory, Sinusoid) and sinusoid_rows(R, t, trajectory, noise):
        return
    R[:, 0] = t
    trajectory.evaluate_into(t, [R[:, 1 + i * n : 1 + (i + 1) * n] for i in range(4)])
    R[:, 1 + 4 * n :] = 0.0 if noise is None else noise


def sinusoid_rows(
    R: np.ndarray, t: np.ndarray, trajectory, noise: np.ndarray | None = None
) -> bool:
    """Write a chunk's rows r = (t, q_d, q̇_d, q̈_d, q_d⁽³⁾, ν) of a
    :class:`~rledctl.model.trajectory.Sinusoid` (R (m, 5n + 1), C-contiguous float64) at
    times t (m,) [s], ν = ``noise`` (m, n) [A] (None: zeros), in C:
    per joint and sample ω t + φ, libm's ``sincos``, then offset + A sin, A ω cos, −A ω² sin,
    −A ω³ cos with :meth:`~rledctl.model.trajectory.Sinusoid.coefficients` — the operations
    of its :meth:`~rledctl.model.trajectory.Sinusoid.formula` in the same order without
    contraction, so :meth:`~rledctl.model.trajectory_base.Trajectory.evaluate`'s numbers,
    in about 40 % of NumPy's time (``sincos`` reduces the argument once). False (nothing
    written) without a C compiler, for an R of another layout, or where this machine's
    ``sincos`` does not give NumPy's ``sin`` and ``cos`` bit for bit on a probe
    (:func:`sinusoid_filler`)."""
    fn = sinusoid_filler()
    n = trajectory.n
    if (
        fn is None
        or R.dtype != np.float64
        or not R.flags.c_contiguous
        or R.ndim != 2
        or R.shape[1] != 5 * n + 1
        or np.shape(t) != (R.shape[0],)
        or (noise is not None and np.shape(noise) != (R.shape[0], n))
    ):
        return False
    t = np.ascontiguousarray(t, dtype=float)
    c = np.ascontiguousarray(np.concatenate(trajectory.coefficients()), dtype=float)
    nu = None if noise is None else np.ascontiguousarray(noise, dtype=float)
    fn(
        R.shape[0],
        n,
        t.ctypes.data,
        c.ctypes.data,
        None if nu is None else nu.ctypes.data,
        R.ctypes.data,
    )
    return True


#: The C of :func:`sinusoid_rows`: sincos called through a volatile pointer, so that gcc
#: neither splits it into sin and cos nor vectorises it (libmvec's numbers are not libm's).
_SINUSOID_SOURCE = r"""
#define _GNU_SOURCE
#include <math.h>
static void (*volatile rledctl_sincos)(double, double *, double *) = sincos;
__attribute__((visibility("default")))
void rledctl_sinusoid_rows(long m, long n, const double *t, const double *c, const double *nu,
                           double *R) {
  const double *omega = c, *phase = c + n, *offset = c + 2 * n, *a = c + 3 * n;
  const double *a1 = c + 4 * n, *a2 = c + 5 * n, *a3 = c + 6 * n;
  void (*sc)(double, double *, double *) = rledctl_sincos;
  for (long k = 0; k < m; ++k) {
    double *r = R + k * (5 * n + 1), s, co, arg;
    r[0] = t[k];
    for (long i = 0; i < n; ++i) {
      arg = omega[i] * t[k];
      arg = arg + phase[i];
      sc(arg, &s, &co);
      r[1 + i] = offset[i] + a[i] * s;
      r[1 + n + i] = a1[i] * co;
      r[1 + 2 * n + i] = a2[i] * s;
      r[1 + 3 * n + i] = a3[i] * co;
      r[1 + 4 * n + i] = nu ? nu[k * n + i] : 0.0;
    }
  }
}
"""

#: :func:`sinusoid_filler`'s one entry: the loaded and probed C function, or None (refused).
_SINUSOID_FILLER: LRUCache[Any] = memo_table("sim.compiled.sinusoid_filler", 1)


def sinusoid_filler() -> Callable[..., None] | None:
    """The compiled :func:`sinusoid_rows` kernel (built once into the code cache with
    :data:`LOOP_FLAGS`, loaded and probed once a process), or None: no C compiler (asked
    again next time), or its numbers differ from NumPy's ``evaluate`` on a probe (4096 times
    of six joints, arguments up to ±10⁴ rad: a libm whose ``sincos`` is not its ``sin`` and
    ``cos``, a NumPy with a sin of its own)."""
    if None in _SINUSOID_FILLER:
        return _SINUSOID_FILLER.get(None)
    lib = build_library("rledctl_reference", _SINUSOID_SOURCE, LOOP_FLAGS, None)
    if lib is None:
        return None
    return _SINUSOID_FILLER.put(None, _probed_sinusoid_filler(lib))


def _probed_sinusoid_filler(lib: Path) -> Callable[..., None] | None:
    """The kernel of ``lib`` if it gives :meth:`Sinusoid.evaluate`'s bits on the probe."""
    import ctypes

    from rledctl.model.trajectory import Sinusoid

    dll = ctypes.CDLL(str(lib))
    fn = dll.rledctl_sinusoid_rows
    fn.argtypes = [ctypes.c_long] * 2 + [ctypes.c_void_p] * 4
    fn.restype = None
    fn._rledctl_dll = dll  # kept loaded while the function is
    rng = np.random.default_rng(0)
    probe = Sinusoid(
        rng.normal(size=6), rng.normal(size=6), rng.uniform(0, 50, 6), rng.normal(size=6)
    )
    t = np.concatenate([np.arange(2048) * 1e-4, rng.uniform(-1e4 / 300, 1e4 / 300, 2048)])
    t[:4] = (0.0, -0.0, 1e-300, 1e300)
    R, nu = np.full((t.size, 5 * 6 + 1), np.nan), rng.normal(size=(t.size, 6))
    coefficients = np.concatenate(probe.coefficients())
    fn(t.size, 6, t.ctypes.data, coefficients.ctypes.data, nu.ctypes.data, R.ctypes.data)
    want = np.column_stack([t, *probe.evaluate(t), nu])
    return fn if R.tobytes() == want.tobytes() else None


def log_chunk(loop, setup, log, p, R, Z, X_end, t, starts, k0, steps, rows, sample=None):
    """One chunk of one run (alone or an ensemble's member) after the compiled call: log its
    blocks, replay the one it diverged in (or the block holding an unlogged last sample)
    sample by sample with ``sample(X, r, p) → (X_next, y)`` (default: the SX step in CasADi's
    VM; a single run's :meth:`CompiledLoop.sample`), bit for bit. Returns None (runs on),
    ``("ok", None)`` (reached the last sample) or ``("diverged", {t, cause})``."""
    if sample is None:

        def sample(X, r, p):
            return tuple(np.asarray(v).ravel() for v in loop.step(X, r, p))

    s = setup.settings
    n, le = loop.n, loop.log_every
    nX = loop.state.size
    i_div = loop.state.slices["divergence"].start
    after = np.append(Z[1:, i_div], X_end[i_div])  # sticky code after each block
    todo = np.flatnonzero((starts < steps) & ((after != 0) | (steps < starts + le)))
    last = int(todo[0]) if todo.size else len(starts) - 1
    m = int(np.count_nonzero(starts[: last + 1] <= steps))  # blocks 0 … m − 1 (starts grow)
    log.add(t[: m * le : le], R[: m * le : le, 1 : 1 + n], rows(Z[:m, nX:]))  # views
    if not todo.size:
        return ("ok", None) if starts[-1] + le > steps else None
    Xk = Z[last, :nX].copy()
    for k in range(int(starts[last]), int(starts[last]) + le):
        X_next, y = sample(Xk, R[k - k0], p)
        if k == steps:
            if k != starts[last]:
                j = k - k0
                log.add(t[j : j + 1], R[j : j + 1, 1 : 1 + n], rows(y[None]))
            return ("ok", None)
        if X_next[i_div] != 0:
            return ("diverged", log_divergence(loop, setup, log, k, X_next, y))
        Xk = X_next
    # the replay did not reproduce the compiled divergence (it should, bit for bit)
    x_div = X_end[: 3 * n] if last + 1 == len(starts) else Z[last + 1, : 3 * n]
    t_div = float(starts[last] + le) * s.Ts
    cause = divergence_cause(x_div, n, s, int(after[last]))
    return ("diverged", {"t": t_div, "cause": f"{cause} (block end)"})
