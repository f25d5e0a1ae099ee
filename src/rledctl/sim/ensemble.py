"""Ensembles: many plants of one structure stepped by one generated function.

A Monte-Carlo robustness study runs the same loop on many plants (scaled inertias, payloads,
motor values) and often many gains. With ``parametric_plant=True`` every such run already
shares one library (:mod:`rledctl.sim.compiled`): what differs between them is only the
number vector p and the initial state X0. An ensemble runs M of them in one call of one
generated function,

    ensemble(X0 (nX × N), R, P (np × N)) → (X_end (nX × N), Z (nZ × N·blocks)),

in the ``"map"`` engine ``guarded.map(N)`` (CasADi ``Function.map``, serial) of the single
run's chunk (:func:`~rledctl.sim.chunks.closed_loop_chunk`) behind a switch on the member's sticky
divergence code: a member whose code is set (it diverged, or it is an unused slot) is not
stepped at all (its X passes through), so diverged members stop costing time while the
others run on. R, the per-sample reference (t, q_d, q̇_d, q̈_d, q_d⁽³⁾, ν), is passed once
for every member when they share the trajectory and have no current noise, else stacked
(n_r × N·S). Each member computes exactly the single run's step on its own p, so its
:class:`~rledctl.sim.results.SimResult` is the one :func:`~rledctl.sim.compiled.run_compiled`
(``parametric_plant=True``) gives for it, bit for bit (tests/test_ensemble.py); the driver
(:func:`run_ensemble`) applies run_compiled's logging and divergence replay to each member.

**Two engines.** (1) ``"lanes"`` (:mod:`rledctl.sim.lanes`), when the step is straight-line C
(the paper case; arms whose symbolic ABA is a called function are not) and R is shared:
CasADi's C of the step with every statement a loop over 8 members, X and p lane-interleaved,
r shared, which gcc vectorises — 2.1× fewer ns per member-sample, bit for bit the scalar
step's numbers. Its working set per group of 8 is 8·(nX + np) doubles (the paper case:
8·(32 + 187)·8 B = 14 KB), inside L1 (32–48 KiB). (2) ``"map"``: the guarded chunk above,
mapped member after member rather than sample after sample (``step.map(N)`` per sample):
a member keeps its state and p (1–3 k doubles for a 7-dof arm) in L1 for a whole chunk,
exactly like a single run, whereas N members per sample would walk N·(nX + np) doubles
per sample and overflow L1 from N ≈ 2 for a 7-dof arm; the switch costs once per member
and chunk instead of once per sample.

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

The structure key and the members' inputs are in :mod:`rledctl.sim.ensemble_structure`, the
generated function and the members per call in :mod:`rledctl.sim.ensemble_function`; their
names are re-exported here.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rledctl.errors import ConfigError
from rledctl.sim.compiled import SIGNALS, build_closed_loop, fill_reference, log_chunk
from rledctl.sim.ensemble_function import (  # re-exported: the ensemble's function
    CALL_BUDGET,
    LOG_BUDGET,
    MAX_MEMBERS,
    CompiledEnsemble,
    capacity_for,
    compile_ensemble,
    ensemble_chunk,
    member_limit,
)
from rledctl.sim.ensemble_structure import (  # re-exported: which runs share an ensemble
    EnsembleMismatch,
    _shared_reference,
    member_inputs,
    structure_key,
)
from rledctl.sim.loop import Progress, RunLog, run_info
from rledctl.sim.results import SimResult
from rledctl.sim.system import Setup

__all__ = [
    "CALL_BUDGET",
    "CompiledEnsemble",
    "EnsembleMismatch",
    "IDLE",
    "LOG_BUDGET",
    "MAX_MEMBERS",
    "capacity_for",
    "compile_ensemble",
    "ensemble_chunk",
    "member_inputs",
    "member_limit",
    "run_ensemble",
    "simulate_many",
    "structure_key",
]

#: Divergence code of an unused member slot (any nonzero code makes a member idle).
IDLE = -1.0


# --------------------------------------------------------------------------- running


def run_ensemble(
    setups: Sequence[Setup],
    infos: Sequence[Mapping[str, Any] | None] | None = None,
    runner: CompiledEnsemble | None = None,
    progress: bool | None = None,
    checked: bool = False,
) -> list[SimResult]:
    """Run every setup (one structure: :func:`structure_key`) in one ensemble.

    Each member's result is what :func:`~rledctl.sim.compiled.run_compiled` with
    ``parametric_plant=True`` returns for it (same log, same divergence time and cause);
    its ``info`` adds ``ensemble`` (members, slots, index) and its ``wall_time_s`` is the
    ensemble's wall time over the members. A member that diverges stops being stepped, the
    others run on; Ctrl-C stops all with ``status = "interrupted"``.

    Args:
        setups: the runs; at most ``runner.members`` (or :func:`member_limit`) of them.
        infos: extra ``SimResult.info`` entries per run.
        runner: a :class:`CompiledEnsemble` of this structure (default: compiled here, with
            :func:`capacity_for` slots).
        progress: a progress bar over the samples (None: automatic).
        checked: the caller has grouped the setups by :func:`structure_key` already.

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
        X[j], P[j] = member_inputs(loop, setup)
    X[M:], P[M:] = X[0], P[0]
    X[M:, i_div] = IDLE
    X_end = np.empty_like(X)
    R = np.zeros((S if shared_r else N * S, loop.n_r))
    Z = np.empty((N * nb, nX + loop.signals.size))
    stds = [float(m.measurement.current_noise_std) for m in setups]
    rngs = [np.random.default_rng(m.measurement.seed) for m in setups]  # run_compiled's streams
    size = {k: sig[k].stop - sig[k].start for k in ("alpha_hat", "delta_hat")}
    logs = [RunLog(steps // le + 2, n, size["alpha_hat"], size["delta_hat"]) for _ in setups]
    status: list[str] = ["ok"] * M
    divergence: list[dict | None] = [None] * M
    active = list(range(M))

    def rows(Y: np.ndarray) -> dict[str, np.ndarray]:
        return {k: Y[:, sig[k]] for k in SIGNALS}

    bar = Progress(steps, s.progress if progress is None else progress)
    wall0 = time.perf_counter()
    try:
        for k0 in range(0, steps + 1, S):
            if not active:
                break
            t = np.arange(k0, k0 + S) * s.Ts
            if shared_r:
                fill_reference(R, t, base.trajectory, n)
            else:
                for j in active:
                    Rj = R[j * S : (j + 1) * S]
                    fill_reference(Rj, t, setups[j].trajectory, n)
                    if stds[j] != 0.0:
                        Rj[:, 1 + 4 * n :] = rngs[j].standard_normal((S, n))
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
            bar.update(done - done % bar.every)
    except KeyboardInterrupt:
        for j in active:
            status[j] = "interrupted"
    finally:
        bar.close()
    wall = (time.perf_counter() - wall0) / M
    results = []
    for j, setup in enumerate(setups):
        meta = run_info(
            "compiled",
            setup.settings,
            loop.integrator,
            loop.controller,
            setup.plant.robot.name,
            status[j],
            divergence[j],
            wall,
            logs[j].last_u_variation,
            compiled_code=runner.compiled,
            build_time_s=runner.build_time_s,
            samples_per_call=S,
        )
        meta["ensemble"] = {"members": M, "slots": N, "index": j}
        meta.update((infos[j] if infos else None) or {})
        ctl = setup.controller
        results.append(
            SimResult(
                **logs[j].arrays(),
                theta_min=np.asarray(getattr(ctl, "theta_min", np.zeros(0)), float),
                theta_max=np.asarray(getattr(ctl, "theta_max", np.zeros(0)), float),
                joint_names=tuple(setup.plant.robot.joint_names),
                info=meta,
            )
        )
    return results


def simulate_many(
    scenarios: Sequence[Any], ensembles: bool = True, infos: Sequence[dict] | None = None
) -> list[SimResult | Exception]:
    """Run scenarios on the compiled backend (``parametric_plant=True``), those of one
    structure together in ensembles (:func:`structure_key`), the others alone.

    Never raises for one scenario: a scenario that cannot be built or run gives its
    exception in its place. An ensemble that fails as a whole (e.g. it cannot be compiled)
    is retried as single runs, so a failure stays with the scenario that causes it.
    """
    from rledctl.sim.compiled import run_compiled

    out: list[SimResult | Exception | None] = [None] * len(scenarios)
    setups: dict[int, Setup] = {}
    groups: dict[str, list[int]] = {}
    for i, sc in enumerate(scenarios):
        try:
            setups[i] = sc.build()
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

    for members in groups.values():
        if len(members) < 2:
            alone(members[0])
            continue
        first = setups[members[0]]
        key = structure_key(first)
        try:
            loop = _RUNNERS.get((key, "loop")) or build_closed_loop(first, parametric_plant=True)
            _remember((key, "loop"), loop)
            shared_all = _shared_reference([setups[i] for i in members])
            limit = member_limit(loop, first.settings, shared_all)
            for a in range(0, len(members), limit):
                part = members[a : a + limit]
                shared = shared_all or _shared_reference([setups[i] for i in part])
                slots = capacity_for(len(part), member_limit(loop, first.settings, shared))
                runner = (shared and _RUNNERS.get((key, "lanes"))) or _RUNNERS.get(
                    (key, slots, shared)
                )
                if runner is None:
                    runner = compile_ensemble(first, slots, shared, loop=loop)
                    lanes = runner.engine == "lanes"
                    _remember((key, "lanes") if lanes else (key, slots, shared), runner)
                results = run_ensemble(
                    [setups[i] for i in part],
                    [info(i) for i in part],
                    runner,
                    progress=False,
                    checked=True,
                )
                for i, res in zip(part, results, strict=True):
                    out[i] = res
        except Exception:
            for i in members:
                if out[i] is None:
                    alone(i)
    return out  # type: ignore[return-value]


# --------------------------------------------------------------------------- helpers

#: This process's traced loops and compiled ensembles by (structure key, slots, shared R):
#: a sweep worker that runs several ensemble tasks of one structure builds them once.
_RUNNERS: dict[tuple, Any] = {}
_RUNNERS_KEPT = 8


def _remember(key: tuple, value: Any) -> None:
    _RUNNERS.pop(key, None)
    _RUNNERS[key] = value
    while len(_RUNNERS) > _RUNNERS_KEPT:
        del _RUNNERS[next(iter(_RUNNERS))]
