"""Tracing one sample of the closed loop into an SX Function (the compiled backend's front end).

:func:`build_closed_loop` traces :func:`rledctl.sim.loop.closed_loop_sample` with
:data:`~rledctl.control.ops.CASADI` — measurement, the law, the plant's exponential RK4 on the
symbolic ABA, the divergence code — into ``step(X, r, p) → (X_next, y)`` with the layouts of
X, p and y (:class:`ClosedLoop`); :mod:`rledctl.sim.compiled` chains and compiles it. The
compiler flags (:data:`FLAGS`, :func:`native_flags`) live here with what they compile.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from rledctl.control.law import Law, check_layout
from rledctl.control.ops import CASADI
from rledctl.errors import ConfigError
from rledctl.sim.chunks import Layout, Packer
from rledctl.sim.integrator import ExponentialRK4
from rledctl.sim.loop import (
    closed_loop_sample,
)
from rledctl.sim.plant import rled_residual
from rledctl.sim.system import Setup
from rledctl.symbolic.dynamics import aba_function, snapped_model

__all__ = [
    "ClosedLoop",
    "FLAGS",
    "INLINE_ABA_MAX",
    "SIGNALS",
    "build_closed_loop",
    "native_flags",
]


#: C compiler flags: -O3 plus hidden visibility (with the export macro kept), so CasADi's
#: small helpers (casadi_sq, casadi_fabs, ...) are inlined instead of PLT calls, and no fused
#: multiply-add contraction and no fast-math, so the C computes exactly what CasADi's VM
#: computes (the replay of a block in the VM reproduces the compiled run bit for bit). The
#: library is built on the machine that runs it: :func:`native_flags` adds this CPU's
#: ``-march`` (resolved to its name, so the cache key tells CPUs apart).
FLAGS: tuple[str, ...] = (
    "-O3",
    "-fPIC",
    "-shared",
    "-ffp-contract=off",
    "-fvisibility=hidden",
    "-DGCC_HASCLASSVISIBILITY",
)


@functools.cache
def native_flags() -> tuple[str, ...]:
    """``("-march=<this CPU>",)`` as gcc resolves ``-march=native`` (empty if it cannot)."""
    import shutil
    import subprocess

    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        return ()
    try:
        out = subprocess.run(
            [cc, "-march=native", "-Q", "--help=target"],
            capture_output=True,
            text=True,
            timeout=20,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return ()
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 2 and parts[0] == "-march=" and parts[1].replace("-", "").isalnum():
            return (f"-march={parts[1]}",)
    return ()


#: Symbolic ABAs up to this many instructions are expanded into the step at each use;
#: larger ones are one C function called 4·substeps times (less code: faster to compile
#: and, for 6–7 dof arms, faster to run since the step then fits the instruction cache).
INLINE_ABA_MAX = 600

#: The logged signals y of a sample, in order (see :func:`rledctl.sim.loop.closed_loop_sample`).
SIGNALS = ("x", "I_des", "u", "alpha_hat", "delta_hat", "u_variation")


@dataclass(eq=False)
class ClosedLoop:
    """One sample of the whole loop as an SX Function, and how to read its vectors.

    Attributes:
        step: ``step(X, r, p) → (X_next, y)`` (module docstring).
        state, params, signals: layouts of X, p and y.
        p_value: the numbers of p for this setup.
        x0_controller: X at sample 0 after x (flags, the law's initial state, code 0).
        controller: registry name of the law.
        n, log_every: joints, samples per logged sample.
        integrator: the plant step (its substeps and joint groups).
    """

    step: ca.Function
    state: Layout
    params: Layout
    signals: Layout
    p_value: np.ndarray
    x0_controller: np.ndarray
    controller: str
    n: int
    integrator: ExponentialRK4
    log_every: int

    @property
    def substeps(self) -> int:
        """Exponential RK4 steps per sample."""
        return self.integrator.substeps

    @property
    def n_r(self) -> int:
        """Size of r: t, q_d, q̇_d, q̈_d, q_d⁽³⁾, ν (5n + 1,)."""
        return 5 * self.n + 1

    def initial_state(self, q0: np.ndarray, q_dot0: np.ndarray, I0: np.ndarray) -> np.ndarray:
        """X at sample 0 from the plant's q0 [rad], q̇0 [rad/s] and I0 [A]."""
        x = [np.asarray(v, float).ravel() for v in (q0, q_dot0, I0)]
        return np.concatenate(x + [self.x0_controller])


def build_closed_loop(
    setup: Setup, inline_dynamics: bool | None = None, parametric_plant: bool = False
) -> ClosedLoop:
    """The :class:`ClosedLoop` of a setup: step Function, layouts and parameter values.

    Args:
        setup: a :class:`~rledctl.sim.system.Setup` whose controller is a
            :class:`~rledctl.control.law.Law`.
        inline_dynamics: expand the ABA at each of its 4·substeps uses, or call it as one C
            function; None: expand it if it has at most :data:`INLINE_ABA_MAX` instructions.
        parametric_plant: the plant's inertial parameters and rotor inertias are inputs (p)
            instead of constants, so every plant of the same robot (scaled inertias, payloads,
            J) shares one library — what a sweep over plant uncertainty wants; the constant
            form is faster per sample (ur5: 1606 vs 2227 ABA instructions).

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
        "u_prev": S.add("u_prev", np.zeros(n)),
        "u_variation": S.add("u_variation", np.zeros(n)),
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
    rhs = _plant_rhs(plant, P, values["plant"], P_block, inline_dynamics, parametric_plant)
    X_next, out = closed_loop_sample(CASADI, law, X, ref, nu, p, rhs, integrator)
    check_layout(law, X_next["law"], x0_law)
    flat = [X_next["x"], X_next["first"], X_next["u_prev"], X_next["u_variation"]]
    flat += [X_next["law"][k] for k in x0_law] + [X_next["divergence"]]
    sig = [(k, ca.SX(out[k]) if not isinstance(out[k], ca.SX) else out[k]) for k in SIGNALS]
    try:
        step = ca.Function(
            "rledctl_cl_step",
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
        step=step,
        state=S.layout,
        params=P.layout,
        signals=Layout(tuple((name, int(v.numel())) for name, v in sig)),
        p_value=P.value,
        x0_controller=S.value[3 * n :],
        controller=law.name,
        n=n,
        integrator=integrator,
        log_every=int(s.log_every),
    )


# --------------------------------------------------------------------------- helpers


def _plant_rhs(plant, P, plant_values, P_block, inline: bool | None, parametric: bool = False):
    """The q̈ residual N(x) of eqs. (1)–(2) (:func:`~rledctl.sim.plant.rled_residual`) with the
    symbolic ABA on the plant's model and the plant's parameters added to p (``plant.*``)."""
    aba = aba_function(snapped_model(plant.model), "rledctl_cl_aba", parametric=parametric)
    if not (aba.n_instructions() <= INLINE_ABA_MAX if inline is None else inline):
        args = aba.sx_in()
        aba = ca.Function(aba.name(), args, aba.call(args), {"never_inline": True})
    if parametric:
        inertia_values, armature_values = plant.inertial_parameters()
        inertias = P.add("plant.inertias", inertia_values)
        armature = P.add("plant.armature", armature_values)
        dynamics = aba

        def aba(q, q_dot, tau):
            return dynamics(q, q_dot, tau, inertias, armature)

    pp = {k: P.add("plant." + k, v) for k, v in plant_values.items()}
    pp["P"] = P_block

    def rhs(x):
        return rled_residual(CASADI, x, aba, pp)

    return rhs
