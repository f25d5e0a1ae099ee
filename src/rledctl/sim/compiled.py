"""The compiled backend: one sample of the loop traced into CasADi, generated C that chains it,
thousands of samples per call from Python.

The sample is :func:`rledctl.sim.loop.closed_loop_sample` — the same function the python
backend evaluates — traced with :data:`~rledctl.control.ops.CASADI`: the measurement model,
the law (any registered :class:`~rledctl.control.law.Law`, built-in or a user's), the
chattering sum, ``substeps`` exponential RK4 steps of the plant with q̈ from the symbolic ABA
(:func:`~rledctl.symbolic.dynamics.aba_function`; the python backend uses Pinocchio's: the
independent pair) and the sticky divergence code.

:func:`build_closed_loop` makes it an SX Function ``step(X, r, p) → (X_next, y)``:

- X: the loop state: x = (q, q̇, I) [rad, rad/s, A], the sample-0 flag, u_{k−1}, Σ|Δu|,
  the law's state fields (``law.<name>``) and the divergence code;
- r: (5n + 1,) per-sample inputs t_k, q_d, q̇_d, q̈_d, q_d⁽³⁾ at t_k
  (``trajectory.evaluate`` in Python, so any Trajectory works) and ν_k;
- p: the loop's, the plant's and the law's parameters as numbers (``loop.*``, ``plant.*``,
  ``law.*``): inputs, not constants in the code, so a sweep over them reuses one library;
- y: the logged signals of sample k: x_k, I_d,k [A], u_k [V], α̂_k, δ̂_k, Σ|Δu|.

The traced function has exactly these inputs: a law that reads a measurement it did not
declare fails while tracing (:class:`~rledctl.control.law.Inputs`), and one that smuggles a
symbol in is refused by CasADi (free variables) — velocity-freeness is machine-checked.

Compiled in (a change generates other C, hence another cached library): the robot and plant
models (kinematics, inertias, payloads, armature), the regressor, the law and its structural
options (sgn or boundary layer, voltage saturation, su1995's velocity mode, ...), the
encoder, friction, ``substeps``, ``log_every`` and the samples per call.

:func:`closed_loop_chunk` builds, from MX, a block of ``log_every`` samples (the first one
logged, the others silent) and chains blocks into one call of S samples, nested at most
``base`` calls per level like ``Function.mapaccum`` but with p shared instead of repeated S
times: the generated C holds the step once and calls it, so gcc's time is the step's.
:func:`run_compiled` compiles it once (``compile_function``: cached by content hash; CasADi's
VM with one warning when there is no compiler) and drives it chunk by chunk.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from rledctl.sim.chunks import Layout, closed_loop_chunk
from rledctl.sim.compiled_build import (
    FLAGS,
    INLINE_ABA_MAX,
    SIGNALS,
    ClosedLoop,
    build_closed_loop,
    native_flags,
)
from rledctl.sim.loop import (
    Progress,
    RunLog,
    divergence_cause,
    run_info,
)
from rledctl.sim.results import SimResult
from rledctl.sim.system import Setup
from rledctl.symbolic.codegen import compile_function

__all__ = [
    "ClosedLoop",
    "CompiledLoop",
    "FLAGS",
    "INLINE_ABA_MAX",
    "Layout",
    "SAMPLES_PER_CALL",
    "SIGNALS",
    "build_closed_loop",
    "native_flags",
    "closed_loop_chunk",
    "compile_loop",
    "fill_reference",
    "log_chunk",
    "run_compiled",
]

#: Target samples per call of the compiled chunk (rounded to whole ``log_every`` blocks).
SAMPLES_PER_CALL = 4000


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
        flags: C compiler flags (default :data:`FLAGS` + :func:`native_flags`; part of the
            cache key).
        parametric_plant: see :func:`build_closed_loop`.
    """
    t0 = time.perf_counter()
    loop = build_closed_loop(setup, inline_dynamics, parametric_plant)
    blocks = max(1, -(-int(samples) // loop.log_every))
    chunk = closed_loop_chunk(loop.step, loop.log_every, blocks)
    fn = compile_function(chunk, FLAGS + native_flags() if flags is None else flags)
    return CompiledLoop(loop, fn, blocks, fn is not chunk, time.perf_counter() - t0)


def run_compiled(
    setup: Setup,
    info: dict | None = None,
    progress: bool | None = None,
    runner: CompiledLoop | None = None,
    parametric_plant: bool = False,
) -> SimResult:
    """Run a :class:`~rledctl.sim.system.Setup` through the compiled loop.

    Same semantics as :func:`rledctl.sim.python_backend.run_python`: the same log times (every
    ``log_every``-th sample and the last), divergence stops the run with its time and cause
    and keeps the log up to it (the block it happened in is replayed sample by sample with
    the step in CasADi's VM, as is the block holding the last sample if it is not logged);
    Ctrl-C stops it with ``status = "interrupted"`` and keeps what was simulated.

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
    s = setup.settings
    runner = runner or compile_loop(setup, parametric_plant=parametric_plant)
    loop = runner.loop
    n, le, nb, S = loop.n, loop.log_every, runner.blocks, runner.samples
    steps = int(round(s.duration / s.Ts))
    sig, nX = loop.signals.slices, loop.state.size
    X = np.concatenate([setup.x0(), loop.x0_controller])
    X_end, p = np.empty_like(X), np.ascontiguousarray(loop.p_value, dtype=float)
    R, Z = np.zeros((S, loop.n_r)), np.empty((nb, nX + loop.signals.size))
    std = float(setup.measurement.current_noise_std)
    rng = np.random.default_rng(setup.measurement.seed)  # the python backend's noise stream
    size = {k: sig[k].stop - sig[k].start for k in ("alpha_hat", "delta_hat")}
    log = RunLog(steps // le + 2, n, size["alpha_hat"], size["delta_hat"])

    def rows(Y: np.ndarray) -> dict[str, np.ndarray]:
        return {k: Y[:, sig[k]] for k in SIGNALS}

    status, divergence = "ok", None
    bar = Progress(steps, s.progress if progress is None else progress)
    wall0 = time.perf_counter()
    try:
        for k0 in range(0, steps + 1, S):
            t = np.arange(k0, k0 + S) * s.Ts
            fill_reference(R, t, setup.trajectory, n)
            if std != 0.0:
                R[:, 1 + 4 * n :] = rng.standard_normal((S, n))
            runner(X, R, p, X_end, Z)
            starts = k0 + le * np.arange(nb)
            end = log_chunk(loop, setup, log, p, R, Z, X_end, t, starts, k0, steps, rows)
            if end is not None:
                status, divergence = end
                break
            X, X_end = X_end, X
            done = min(k0 + S, steps)
            bar.update(done - done % bar.every)
    except KeyboardInterrupt:
        status = "interrupted"
    finally:
        bar.close()
    ctl = setup.controller
    meta = run_info(
        "compiled",
        s,
        loop.integrator,
        loop.controller,
        setup.plant.robot.name,
        status,
        divergence,
        time.perf_counter() - wall0,
        log.last_u_variation,
        compiled_code=runner.compiled,
        build_time_s=runner.build_time_s,
        samples_per_call=S,
    )
    meta.update(info or {})
    return SimResult(
        **log.arrays(),
        theta_min=np.asarray(getattr(ctl, "theta_min", np.zeros(0)), float),
        theta_max=np.asarray(getattr(ctl, "theta_max", np.zeros(0)), float),
        joint_names=tuple(setup.plant.robot.joint_names),
        info=meta,
    )


def fill_reference(R: np.ndarray, t: np.ndarray, trajectory, n: int) -> None:
    """Fill r's columns t, q_d, q̇_d, q̈_d, q_d⁽³⁾ (:attr:`ClosedLoop.n_r`) of a chunk's R."""
    R[:, 0] = t
    for i, d in enumerate(trajectory.evaluate(t)):
        R[:, 1 + i * n : 1 + (i + 1) * n] = d


def log_chunk(loop, setup, log, p, R, Z, X_end, t, starts, k0, steps, rows):
    """One chunk of one run (alone or an ensemble's member) after the compiled call: log its
    blocks, replay the one it diverged in (or the block holding an unlogged last sample) in
    CasADi's VM, bit for bit. Returns None (runs on), ``("ok", None)`` (reached the last
    sample) or ``("diverged", {t, cause})``."""
    s = setup.settings
    n, le = loop.n, loop.log_every
    sig, nX = loop.signals.slices, loop.state.size
    i_div = loop.state.slices["divergence"].start
    after = np.append(Z[1:, i_div], X_end[i_div])  # sticky code after each block
    todo = np.flatnonzero((starts < steps) & ((after != 0) | (steps < starts + le)))
    last = int(todo[0]) if todo.size else len(starts) - 1
    kept = np.flatnonzero(starts[: last + 1] <= steps)
    log.add(t[kept * le], R[kept * le, 1 : 1 + n], rows(Z[kept, nX:]))
    if not todo.size:
        return ("ok", None) if starts[-1] + le > steps else None
    Xk = Z[last, :nX].copy()
    for k in range(int(starts[last]), int(starts[last]) + le):
        X_next, y = (np.asarray(v).ravel() for v in loop.step(Xk, R[k - k0], p))
        if k == steps:
            if k != starts[last]:
                j = k - k0
                log.add(t[j : j + 1], R[j : j + 1, 1 : 1 + n], rows(y[None]))
            return ("ok", None)
        if X_next[i_div] != 0:
            t_div = (k + 1) * s.Ts
            x_div = X_next[: 3 * n]
            cause = divergence_cause(x_div, n, s, int(X_next[i_div]))
            y[sig["x"]] = x_div  # x_{k+1} with the signals of sample k
            q_des = setup.trajectory.evaluate(t_div)[0][None]
            log.add(np.array([t_div]), q_des, rows(y[None]))
            return ("diverged", {"t": t_div, "cause": cause})
        Xk = X_next
    # the VM did not reproduce the compiled divergence (it should, bit for bit)
    x_div = X_end[: 3 * n] if last + 1 == len(starts) else Z[last + 1, : 3 * n]
    t_div = float(starts[last] + le) * s.Ts
    cause = divergence_cause(x_div, n, s, int(after[last]))
    return ("diverged", {"t": t_div, "cause": f"{cause} (block end)"})
