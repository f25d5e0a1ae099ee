"""The compiled closed loop: one sample of measurement, controller and plant as one CasADi
function, generated C that chains it, thousands of samples per call from Python.

One sample k (the wiring of :func:`rledctl.sim.run.run_closed_loop`):

1. measurement: q_meas = Δ·floor(q/Δ + 1/2) with an encoder, I_meas = I + σ_I·ν_k
   (ν_k ~ N(0, 1) drawn in Python from the scenario's seeded stream: an input);
2. the controller: the redesign (eqs. (6)–(20)), ``hybrid_fixed``, ``su1995`` or
   ``computed_torque`` (:mod:`rledctl.sim.compiled_laws`), written in CasADi SX
   operation by operation as the NumPy reference computes it, so the two backends agree to
   round-off;
3. the plant, eqs. (1)–(2): ``substeps`` classical RK4 steps of h = Ts/substeps with u held,
   q̈ from the symbolic ABA on the plant's model (armature J), İ = (u − R I − Ke q̇)/L,
   optional viscous and Coulomb friction;
4. divergence of x_{k+1}: a sticky code in X (0 ok, 1 non-finite, 2 |q̇| > max_velocity,
   3 |I| > max_current; the first one stays).

:func:`closed_loop_step` is that sample as an SX Function ``step(X, r, p) → (X_next, y)``:

- X: the loop state: x = (q, q̇, I) [rad, rad/s, A], the controller's evolving quantities
  (q̃_{k−1}, w̄, α̂, δ̂, Ts·dδ̂/dt, the sample-0 flag, ...) and the divergence code;
- r: (5n,) per-sample inputs q_d, q̇_d, q̈_d, q_d⁽³⁾ at t_k (``trajectory.evaluate`` in
  Python, so any Trajectory works) and ν_k;
- p: every gain, nominal and true electrical value, limit and h as numbers: an input, not
  constants in the code, so a sweep over them reuses one compiled library;
- y: the logged signals of sample k: x_k, I_d,k [A], u_k [V], α̂_k, δ̂_k.

Compiled in (a change generates other C, hence another cached library): the robot and plant
models (kinematics, inertias, payloads, armature), the regressor, the controller type, the
structural options (sgn or boundary layer, voltage saturation, encoder, friction, su1995's
velocity mode), ``substeps``, ``log_every`` and the samples per call.

:func:`closed_loop_chunk` builds, from MX, a block of ``log_every`` samples (the first one
logged, the others silent) and chains blocks into one call of S samples, nested at most
``base`` calls per level like ``Function.mapaccum`` but with p shared instead of repeated S
times: the generated C holds the step once and calls it, so gcc's time is the step's.
:func:`run_compiled` compiles it once (``compile_function``: cached by content hash; CasADi's
VM with one warning when there is no compiler) and drives it chunk by chunk.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from rledctl.sim.compiled_laws import controller_law
from rledctl.sim.results import SimResult
from rledctl.symbolic.codegen import compile_function
from rledctl.symbolic.dynamics import aba_function

if TYPE_CHECKING:
    from rledctl.sim.scenario import Setup

__all__ = [
    "ClosedLoop",
    "CompiledLoop",
    "FLAGS",
    "INLINE_ABA_MAX",
    "Layout",
    "SAMPLES_PER_CALL",
    "build_closed_loop",
    "closed_loop_chunk",
    "closed_loop_step",
    "compile_loop",
    "run_compiled",
]

#: Target samples per call of the compiled chunk (rounded to whole ``log_every`` blocks).
SAMPLES_PER_CALL = 4000

#: C compiler flags: codegen's -O2 plus hidden visibility (with the export macro kept), so
#: CasADi's small helpers (casadi_sq, casadi_fabs, ...) are inlined instead of PLT calls, and
#: no fused multiply-add contraction, so the C computes exactly what CasADi's VM computes
#: (the replay of a block in the VM reproduces the compiled run bit for bit, on any CPU).
FLAGS: tuple[str, ...] = (
    "-O2",
    "-fPIC",
    "-shared",
    "-ffp-contract=off",
    "-fvisibility=hidden",
    "-DGCC_HASCLASSVISIBILITY",
)

#: Symbolic ABAs up to this many instructions are expanded into the step at each use;
#: larger ones are one C function called 4·substeps times (less code: faster to compile
#: and, for 6–7 dof arms, faster to run since the step then fits the instruction cache).
INLINE_ABA_MAX = 600

_DBL_MAX = float(np.finfo(float).max)


@dataclass(frozen=True)
class Layout:
    """Named consecutive fields of a flat vector (the loop state X, parameters p, signals y)."""

    fields: tuple[tuple[str, int], ...]

    @property
    def size(self) -> int:
        return sum(size for _, size in self.fields)

    @property
    def slices(self) -> dict[str, slice]:
        out, start = {}, 0
        for name, size in self.fields:
            out[name] = slice(start, start + size)
            start += size
        return out


@dataclass(eq=False)
class ClosedLoop:
    """One sample of the whole loop as an SX Function, and how to read its vectors.

    Attributes:
        step: ``step(X, r, p) → (X_next, y)`` (module docstring).
        state, params, signals: layouts of X, p and y (y: ``x`` (3n,), ``I_des`` (n,) [A],
            ``u`` (n,) [V], ``alpha_hat`` (p,) or (0,), ``delta_hat`` (3,) or (0,)).
        p_value: the numbers of p for this setup.
        x0_controller: X at sample 0 after x (controller fields, divergence code 0).
        controller: registry name of the controller.
        n, substeps, log_every: joints, RK4 steps per sample, samples per logged sample.
    """

    step: ca.Function
    state: Layout
    params: Layout
    signals: Layout
    p_value: np.ndarray
    x0_controller: np.ndarray
    controller: str
    n: int
    substeps: int
    log_every: int

    @property
    def n_r(self) -> int:
        """Size of r: q_d, q̇_d, q̈_d, q_d⁽³⁾, ν (5n,)."""
        return 5 * self.n

    def initial_state(self, q0: np.ndarray, q_dot0: np.ndarray, I0: np.ndarray) -> np.ndarray:
        """X at sample 0 from the plant's q0 [rad], q̇0 [rad/s] and I0 [A]."""
        x = [np.asarray(v, float).ravel() for v in (q0, q_dot0, I0)]
        return np.concatenate(x + [self.x0_controller])


def closed_loop_step(setup: Setup) -> ca.Function:
    """One sample of the loop of a :class:`~rledctl.sim.scenario.Setup`: ``step(X, r, p)``.

    :func:`build_closed_loop` returns it with the layouts of X, p, y and the numbers of p.

    Raises:
        ConfigError: the controller has no compiled form (use backend='python').
    """
    return build_closed_loop(setup).step


def build_closed_loop(
    setup: Setup, inline_dynamics: bool | None = None, parametric_plant: bool = False
) -> ClosedLoop:
    """The :class:`ClosedLoop` of a setup: step Function, layouts and parameter values.

    Args:
        setup: a :class:`~rledctl.sim.scenario.Setup`.
        inline_dynamics: expand the ABA at each of its 4·substeps uses, or call it as one C
            function; None: expand it if it has at most :data:`INLINE_ABA_MAX` instructions.
        parametric_plant: the plant's inertial parameters and rotor inertias are inputs (p)
            instead of constants, so every plant of the same robot (scaled inertias, payloads,
            J) shares one library — what a sweep over plant uncertainty wants; the constant
            form is faster per sample (ur5: 1606 vs 2227 ABA instructions).
    """
    plant, ctl, s = setup.plant, setup.controller, setup.settings
    law = controller_law(ctl)
    n = plant.n
    substeps = s.substeps or max(1, math.ceil(s.Ts / plant.suggested_substep()))
    P, S = _Packer("p"), _Packer("X")
    x = S.add("x", np.zeros(3 * n))
    first = S.add("first", 1.0)  # 1 at sample 0 (reset: no update), 0 after
    u_prev, u_tv = S.add("u_prev", np.zeros(n)), S.add("u_variation", np.zeros(n))
    r = ca.SX.sym("r", 5 * n)
    traj = {k: r[i * n : (i + 1) * n] for i, k in enumerate(("q_d", "qd_dot", "qd_ddot"))}
    traj["qd_dddot"] = r[3 * n : 4 * n]
    q, q_dot, I = x[:n], x[n : 2 * n], x[2 * n :]

    # 1. measurement: Δ·floor(q/Δ + 1/2) (encoder), I + σ_I ν (seeded noise, ν an input)
    meas = setup.measurement
    q_meas = q
    if meas.encoder_counts:
        quantum = [
            meas.linear_resolution if t == "prismatic" else 2 * math.pi / meas.encoder_counts
            for t in plant.robot.joint_types
        ]
        delta = P.add("quantum", quantum)
        q_meas = delta * ca.floor(q / delta + 0.5)
    I_meas = I + P.add("noise_std", float(meas.current_noise_std)) * r[4 * n :]

    # 2. the controller (adds its own fields to X and p); Σ_k |u_k − u_{k−1}| (chattering)
    out = law(ctl, S, P, q_meas, I_meas, q_dot, traj, first)
    u = out["u"]
    out["state"].update(first=ca.SX(0.0), u_prev=u)
    out["state"]["u_variation"] = u_tv + ca.if_else(first, ca.SX.zeros(n), ca.fabs(u - u_prev))

    # 3. the plant over Ts: `substeps` RK4 steps with u held (zero-order hold)
    f = _plant_rhs(plant, P, inline_dynamics, parametric_plant)
    h = P.add("h", s.Ts / substeps)
    x_next = x
    for _ in range(substeps):
        k1 = f(x_next, u)
        k2 = f(x_next + 0.5 * h * k1, u)
        k3 = f(x_next + 0.5 * h * k2, u)
        k4 = f(x_next + h * k3, u)
        x_next = x_next + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    # 4. divergence of x_{k+1}, in the order of simulate._divergence; the first code stays
    v_max, i_max = P.add("max_velocity", s.max_velocity), P.add("max_current", s.max_current)
    finite = ca.mmin(ca.le(ca.fabs(x_next), _DBL_MAX))
    fast = ca.mmax(ca.gt(ca.fabs(x_next[n : 2 * n]), v_max))
    high = ca.mmax(ca.gt(ca.fabs(x_next[2 * n :]), i_max))
    code = ca.if_else(finite, ca.if_else(fast, 2, ca.if_else(high, 3, 0)), 1)
    div = S.add("divergence", 0.0)
    out["state"]["divergence"] = ca.if_else(div, div, code)

    X_next = ca.vertcat(x_next, *[out["state"][name] for name, _ in S.layout.fields[1:]])
    sig = [("x", x), ("I_des", out["I_d"]), ("u", u)]
    sig += [("alpha_hat", out["alpha_hat"]), ("delta_hat", out["delta_hat"])]
    sig += [("u_variation", out["state"]["u_variation"])]
    step = ca.Function(
        "rledctl_cl_step",
        [S.sym, r, P.sym],
        [X_next, ca.vertcat(*[v for _, v in sig])],
        ["X", "r", "p"],
        ["X_next", "y"],
    )
    return ClosedLoop(
        step=step,
        state=S.layout,
        params=P.layout,
        signals=Layout(tuple((name, int(v.numel())) for name, v in sig)),
        p_value=P.value,
        x0_controller=S.value[3 * n :],
        controller=getattr(ctl, "name", type(ctl).__name__),
        n=n,
        substeps=substeps,
        log_every=int(s.log_every),
    )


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


@dataclass(eq=False)
class CompiledLoop:
    """A :class:`ClosedLoop` and its chunk Function, compiled (or CasADi's VM as fallback).

    Attributes:
        loop: the :class:`ClosedLoop`.
        chunk: ``chunk(X0, R, p) → (X_end, Z)`` (:func:`closed_loop_chunk`), a
            ``casadi.external`` of the cached library or the MX Function itself (VM).
        blocks: logged blocks per call; ``samples`` = blocks · log_every per call.
        compiled: whether ``chunk`` is generated C.
        build_time_s: wall time of building the step and chunk and compiling or loading it.
    """

    loop: ClosedLoop
    chunk: ca.Function
    blocks: int
    compiled: bool
    build_time_s: float
    _buffer: Any = field(default=None, repr=False)

    @property
    def samples(self) -> int:
        return self.blocks * self.loop.log_every

    def __call__(self, X0: np.ndarray, R: np.ndarray, p: np.ndarray, X_end, Z) -> None:
        """One chunk in place: R (S, n_r) and Z (blocks, nZ) C-contiguous (column-major)."""
        if not self.compiled:
            X_dm, Z_dm = self.chunk(X0, R.T, p)
            X_end[:] = np.asarray(X_dm).ravel()
            Z[:] = np.asarray(Z_dm).T
            return
        if self._buffer is None:
            self._buffer = self.chunk.buffer()
        buf, run = self._buffer
        for i, a in enumerate((X0, R, p)):
            buf.set_arg(i, memoryview(a))
        buf.set_res(0, memoryview(X_end))
        buf.set_res(1, memoryview(Z))
        run()


def compile_loop(
    setup: Setup,
    samples: int = SAMPLES_PER_CALL,
    inline_dynamics: bool | None = None,
    flags: tuple[str, ...] | None = None,
    parametric_plant: bool = False,
) -> CompiledLoop:
    """Build the step of ``setup``, chain about ``samples`` of it, compile (cached) or load it.

    Args:
        setup: a :class:`~rledctl.sim.scenario.Setup`.
        samples: target samples per call (rounded up to whole ``log_every`` blocks).
        inline_dynamics: see :func:`build_closed_loop`.
        flags: C compiler flags (default :data:`FLAGS`; part of the cache key).
        parametric_plant: see :func:`build_closed_loop`.
    """
    t0 = time.perf_counter()
    loop = build_closed_loop(setup, inline_dynamics, parametric_plant)
    blocks = max(1, -(-int(samples) // loop.log_every))
    chunk = closed_loop_chunk(loop.step, loop.log_every, blocks)
    fn = compile_function(chunk, FLAGS if flags is None else flags)
    return CompiledLoop(loop, fn, blocks, fn is not chunk, time.perf_counter() - t0)


def run_compiled(
    setup: Setup,
    info: dict | None = None,
    progress: bool | None = None,
    runner: CompiledLoop | None = None,
    parametric_plant: bool = False,
) -> SimResult:
    """Run a :class:`~rledctl.sim.scenario.Setup` through the compiled loop.

    Same semantics as :func:`rledctl.sim.run.run_closed_loop`: the same log times (every
    ``log_every``-th sample and the last), divergence stops the run with its time and cause
    and keeps the log up to it (the block it happened in is replayed sample by sample with
    the step in CasADi's VM, as is the block holding the last sample if it is not logged).

    Args:
        setup: the scenario's objects (``Scenario.build()``).
        info: extra entries for ``SimResult.info``.
        progress: progress bar (None: ``setup.settings.progress``, i.e. automatic).
        runner: a :class:`CompiledLoop` of this setup to reuse (default: :func:`compile_loop`).
        parametric_plant: build the loop with the plant's inertias as inputs (see
            :func:`build_closed_loop`); ignored when ``runner`` is given.

    Returns:
        :class:`~rledctl.sim.results.SimResult`, ``info["backend"] = "compiled"``.

    Raises:
        ConfigError: the controller has no compiled form (use backend='python').
    """
    from rledctl.sim.run import _divergence, _Progress

    s = setup.settings
    runner = runner or compile_loop(setup, parametric_plant=parametric_plant)
    loop = runner.loop
    n, le, nb, S = loop.n, loop.log_every, runner.blocks, runner.samples
    steps = int(round(s.duration / s.Ts))
    sig, nX = loop.signals.slices, loop.state.size
    i_div = loop.state.slices["divergence"].start
    z = np.zeros(n)
    X = loop.initial_state(
        setup.q0, z if setup.q_dot0 is None else setup.q_dot0, z if setup.I0 is None else setup.I0
    )
    X_end, p = np.empty_like(X), np.ascontiguousarray(loop.p_value, dtype=float)
    R, Z = np.zeros((S, loop.n_r)), np.empty((nb, nX + loop.signals.size))
    std = float(setup.measurement.current_noise_std)
    rng = np.random.default_rng(setup.measurement.seed)  # the python backend's noise stream
    log = _Log(steps // le + 2, n, sig)
    status, divergence = "ok", None
    bar = _Progress(steps, s.progress if progress is None else progress)
    wall0 = time.perf_counter()
    for k0 in range(0, steps + 1, S):
        t = np.arange(k0, k0 + S) * s.Ts
        for i, d in enumerate(setup.trajectory.evaluate(t)):
            R[:, i * n : (i + 1) * n] = d
        if std != 0.0:
            R[:, 4 * n :] = rng.standard_normal((S, n))
        runner(X, R, p, X_end, Z)
        starts = k0 + le * np.arange(nb)
        after = np.append(Z[1:, i_div], X_end[i_div])  # sticky code after each block
        # blocks to replay: the first that diverged, or the one holding an unlogged last sample
        todo = np.flatnonzero((starts < steps) & ((after != 0) | (steps < starts + le)))
        last = int(todo[0]) if todo.size else nb - 1
        rows = np.flatnonzero(starts[: last + 1] <= steps)
        log.add(t[rows * le], R[rows * le, :n], Z[rows, nX:])
        if todo.size:  # replay the block: the divergence in it, or the last sample
            Xk = Z[last, :nX].copy()
            for k in range(int(starts[last]), int(starts[last]) + le):
                X_next, y = (np.asarray(v).ravel() for v in loop.step(Xk, R[k - k0], p))
                if k == steps:
                    if k != starts[last]:
                        log.add(t[k - k0 : k - k0 + 1], R[k - k0 : k - k0 + 1, :n], y[None])
                    break
                if X_next[i_div] != 0:
                    t_div = (k + 1) * s.Ts
                    x_div = X_next[: 3 * n]
                    cause = _divergence(x_div, n, s) or _CAUSES[int(X_next[i_div])]
                    status, divergence = "diverged", {"t": t_div, "cause": cause}
                    y[sig["x"]] = x_div  # x_{k+1} with the signals of sample k (as python)
                    log.add(np.array([t_div]), setup.trajectory.evaluate(t_div)[0][None], y[None])
                    break
                Xk = X_next
            else:  # the VM did not reproduce the compiled divergence (it should, bit for bit)
                x_div = X_end[: 3 * n] if last + 1 == nb else Z[last + 1, : 3 * n]
                t_div = float(starts[last] + le) * s.Ts
                cause = _divergence(x_div, n, s) or _CAUSES[int(after[last])]
                status, divergence = "diverged", {"t": t_div, "cause": f"{cause} (block end)"}
            break
        X, X_end = X_end, X
        done = min(k0 + S, steps)
        bar.update(done - done % bar.every)
    bar.close()
    meta = {
        "backend": "compiled",
        "Ts": s.Ts,
        "substeps": loop.substeps,
        "log_every": le,
        "duration": s.duration,
        "controller": loop.controller,
        "robot": setup.plant.robot.name,
        "status": status,
        "divergence": divergence,
        "wall_time_s": time.perf_counter() - wall0,
        "steps": steps,
        "u_total_variation": log.last[sig["u_variation"]].tolist(),
        "compiled_code": runner.compiled,
        "build_time_s": runner.build_time_s,
        "samples_per_call": S,
    }
    meta.update(info or {})
    ctl = setup.controller
    return SimResult(
        **log.arrays(),
        theta_min=np.asarray(getattr(ctl, "theta_min", np.zeros(0)), float),
        theta_max=np.asarray(getattr(ctl, "theta_max", np.zeros(0)), float),
        joint_names=tuple(setup.plant.robot.joint_names),
        info=meta,
    )


# --------------------------------------------------------------------------- helpers

_CAUSES = {1: "non-finite state (NaN or inf)", 2: "|q_dot| exceeds max_velocity"}
_CAUSES[3] = "|I| exceeds max_current"


class _Log:
    """The logged rows of a run, preallocated like the python backend's."""

    def __init__(self, size: int, n: int, sig: dict[str, slice]):
        self.sig, self.j = sig, 0
        width = {k: sig[k].stop - sig[k].start for k in ("alpha_hat", "delta_hat")}
        self.t = np.empty(size)
        self.data = {k: np.empty((size, n)) for k in ("q", "q_des", "I", "I_des", "u")}
        self.data.update({k: np.empty((size, w)) for k, w in width.items()})

    def add(self, t: np.ndarray, q_des: np.ndarray, y: np.ndarray) -> None:
        """Rows at times t (m,) [s] with q_d (m, n) [rad] and signals y (m, size of y)."""
        j, m, sig = self.j, len(t), self.sig
        x = y[:, sig["x"]]
        n = x.shape[1] // 3
        self.t[j : j + m] = t
        self.data["q"][j : j + m] = x[:, :n]
        self.data["q_des"][j : j + m] = q_des
        self.data["I"][j : j + m] = x[:, 2 * n :]
        for key in ("I_des", "u", "alpha_hat", "delta_hat"):
            self.data[key][j : j + m] = y[:, sig[key]]
        self.j += m
        self.last = y[-1]

    def arrays(self) -> dict[str, np.ndarray]:
        return {"t": self.t[: self.j], **{k: v[: self.j] for k, v in self.data.items()}}


def _plant_rhs(plant, P, inline: bool | None, parametric: bool = False):
    """ẋ = (q̇, q̈, İ) of eqs. (1)–(2): ABA on the plant's model, İ = (u − R I − Ke q̇)/L."""
    n = plant.n
    aba = aba_function(_snapped(plant.model), "rledctl_cl_aba", parametric=parametric)
    if not (aba.n_instructions() <= INLINE_ABA_MAX if inline is None else inline):
        args = aba.sx_in()
        aba = ca.Function(aba.name(), args, aba.call(args), {"never_inline": True})
    if parametric:
        from rledctl.symbolic.regressor import full_parameters

        theta = full_parameters(plant.model, np.asarray(plant.model.armature, float))
        inertias, armature = (
            P.add("plant_inertias", theta[: 10 * n]),
            P.add("plant_armature", theta[10 * n :]),
        )
        dynamics = aba

        def aba(q, q_dot, tau):
            return dynamics(q, q_dot, tau, inertias, armature)

    KN, R, Ke = (P.add("plant_" + k, getattr(plant, "_" + k)) for k in ("KN", "R", "Ke"))
    L_inv = P.add("plant_L_inv", plant._L_inv)
    friction = plant._friction
    if friction:
        b, c = P.add("plant_viscous", plant._b), P.add("plant_coulomb", plant._c)
        eps = P.add("plant_coulomb_smoothing", plant.deviations.coulomb_smoothing)

    def f(x, u):
        q, q_dot, I = x[:n], x[n : 2 * n], x[2 * n :]
        tau = KN * I
        if friction:
            tau = tau - (b * q_dot + c * ca.tanh(q_dot / eps))
        I_dot = (u - R * I - Ke * q_dot) * L_inv
        return ca.vertcat(q_dot, aba(q, q_dot, tau), I_dot)

    return f


def _snapped(model):
    """A copy of ``model`` whose joint rotations have entries of |x| < 1e-15 set to 0.

    URDF ``rpy = ±π/2`` gives cos(π/2) ≈ 6e-17 instead of 0: dropping it changes q̈ at the
    level of round-off (as pin.aba's own) and lets CasADi drop the dense products it forces
    (panda's ABA: 4186 → 2824 instructions). Entries ≥ 1e-15 (e.g. kinova's 1e-12) are kept.
    """
    import pinocchio as pin

    out = model.copy()
    for i in range(1, out.njoints):
        M = out.jointPlacements[i]
        R = np.array(M.rotation)
        R[np.abs(R) < 1e-15] = 0.0
        out.jointPlacements[i] = pin.SE3(R, np.array(M.translation))
    return out


class _Packer:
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
