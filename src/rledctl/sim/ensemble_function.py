"""An ensemble's generated function and its size: :func:`ensemble_chunk` (the guarded chunk
mapped over member slots), :class:`CompiledEnsemble` and :func:`compile_ensemble` (the lane
driver of :mod:`rledctl.sim.lanes` or the mapped chunk), :func:`member_limit` and
:func:`capacity_for` (members per call under :data:`LOG_BUDGET`, :data:`CALL_BUDGET` and
:data:`MAX_MEMBERS`)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from rledctl.sim.chunks import closed_loop_chunk
from rledctl.sim.compiled import (
    FLAGS,
    SAMPLES_PER_CALL,
    ClosedLoop,
    build_closed_loop,
    native_flags,
)
from rledctl.sim.system import Setup
from rledctl.symbolic.codegen import compile_function

__all__ = [
    "CALL_BUDGET",
    "CompiledEnsemble",
    "LOG_BUDGET",
    "MAX_MEMBERS",
    "capacity_for",
    "compile_ensemble",
    "ensemble_chunk",
    "member_limit",
]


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
            ``"map"``) or the lane driver of :mod:`rledctl.sim.lanes` (engine ``"lanes"``).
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
            self._buffer = self.chunk.buffer()
        buf, run = self._buffer
        for i, a in enumerate((X, R, P)):
            buf.set_arg(i, memoryview(a))
        buf.set_res(0, memoryview(X_end))
        buf.set_res(1, memoryview(Z))
        run()


def member_limit(loop: ClosedLoop, settings, shared_r: bool = True) -> int:
    """Most members per call for this loop and run length (module docstring): bounded by
    :data:`LOG_BUDGET`, :data:`CALL_BUDGET` and :data:`MAX_MEMBERS`, a power of two."""
    steps = int(round(settings.duration / settings.Ts))
    sig = loop.signals.slices
    width = 1 + 5 * loop.n + sum(sig[k].stop - sig[k].start for k in ("alpha_hat", "delta_hat"))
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
    driver (:mod:`rledctl.sim.lanes`) when the step is straight-line C, else the guarded
    chunk mapped over ``members`` slots (:func:`ensemble_chunk`)."""
    t0 = time.perf_counter()
    loop = loop or build_closed_loop(setup, parametric_plant=True)
    blocks = max(1, -(-int(samples) // loop.log_every))
    flags = FLAGS + native_flags() if flags is None else flags
    if lanes and shared_r:
        from rledctl.sim.lanes import compile_lanes

        i_div = loop.state.slices["divergence"].start
        fast = compile_lanes(loop.step, i_div, loop.log_every, blocks, flags)
        if fast is not None:
            dt = time.perf_counter() - t0
            return CompiledEnsemble(loop, fast, int(members), blocks, True, True, dt, "lanes")
    fn = ensemble_chunk(loop, blocks, int(members), shared_r)
    lib = compile_function(fn, flags)
    return CompiledEnsemble(
        loop, lib, int(members), blocks, shared_r, lib is not fn, time.perf_counter() - t0
    )
