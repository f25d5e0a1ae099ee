"""The python backend: the loop of :func:`rledctl.sim.loop.closed_loop_sample` evaluated with
NumPy, q̈ from Pinocchio's ABA — the readable reference, and the backend of plain Python
controllers (objects with ``reset``/``step``/``log`` that are not laws).
"""

from __future__ import annotations

import time

import numpy as np

from rledctl.control.law import Law, check_layout, user_error
from rledctl.errors import RledError
from rledctl.interrupt import phase
from rledctl.ops import NUMPY
from rledctl.sim.loop import closed_loop_sample, divergence_cause, loop_accumulators
from rledctl.sim.results import SimResult
from rledctl.sim.run_record import RunLog, run_info, sample_loop
from rledctl.sim.system import Setup

__all__ = ["ProtocolLaw", "run_python"]


class ProtocolLaw:
    """A plain :class:`~rledctl.control.controller.Controller` seen as a law by the python loop.

    Not pure (the controller keeps its own state): NumPy only. ``reset(t0, q0, I0)`` at
    sample 0, then ``step(t, q, I[, q̇])`` every sample (q̇ only if ``needs_velocity``).
    """

    def __init__(self, controller):
        self.controller = controller
        self.name = getattr(controller, "name", type(controller).__name__)
        self.velocity = bool(getattr(controller, "needs_velocity", False))
        self.inputs = ("q", "I", "q_dot") if self.velocity else ("q", "I")

    def initial_state(self) -> dict:
        return {}

    def parameters(self) -> dict:
        return {}

    def update(self, ops, x, y, r, p, first):
        c, t, q, I = self.controller, float(r["t"]), y["q"], y["I"]
        if first:
            c.reset(t, q, I)
        args = (np.array(y["q_dot"], dtype=float),) if self.velocity else ()
        u = np.array(c.step(t, q, I, *args), dtype=float)  # a copy: u buffers may be reused
        sig = c.log()
        n = u.size
        return (
            u,
            {
                "I_d": np.asarray(sig.get("I_des", np.full(n, np.nan)), float),
                "alpha_hat": np.asarray(sig.get("alpha_hat", np.zeros(0)), float),
                "delta_hat": np.asarray(sig.get("delta_hat", np.zeros(0)), float),
            },
            {},
        )


def run_python(setup: Setup, info: dict | None = None, progress: bool | None = None) -> SimResult:
    """Run a :class:`~rledctl.sim.system.Setup` on the python backend.

    Every sample is :func:`~rledctl.sim.loop.closed_loop_sample` with NumPy: the law's
    ``update`` (or a plain controller's ``step``), the plant's exponential RK4 with
    Pinocchio's ABA.
    Divergence stops the run with its time and cause and keeps the log (the last row is
    x_{k+1} with the signals of sample k); Ctrl-C (or SIGTERM on the command line) stops it
    with ``status = "interrupted"`` where :func:`rledctl.interrupt.keeps_partial_runs` (else
    the interrupt propagates).

    Returns:
        :class:`~rledctl.sim.results.SimResult`, ``info["backend"] = "python"``.
    """
    s, plant, traj = setup.settings, setup.plant, setup.trajectory
    if progress is not None:
        from dataclasses import replace

        s = replace(s, progress=progress)
    n = plant.n
    steps = int(round(s.duration / s.Ts))
    integrator = setup.integrator
    ctl = setup.controller
    law = ctl if isinstance(ctl, Law) else ProtocolLaw(ctl)
    x0_law = {k: np.array(v, dtype=float) for k, v in law.initial_state().items()}
    values = setup.parameter_values()
    p = {k: values[k] for k in ("loop", "law", "plant")}
    p["integrator"] = integrator.matrices(NUMPY, values["integrator"])  # built once
    rhs = plant.residual_function(p["integrator"]["P"])
    z = np.zeros(n)
    X = {"x": setup.x0(), "first": 1.0, **loop_accumulators(n), "divergence": 0.0, "law": x0_law}
    std = float(setup.measurement.current_noise_std)
    rng = np.random.default_rng(setup.measurement.seed)
    log = None
    status, divergence = "ok", None
    wall0 = time.perf_counter()
    with sample_loop(steps, s.progress) as run:
        phase("python-run")
        try:
            for k in range(steps + 1):
                t = k * s.Ts
                q_d, qd_dot, qd_ddot, qd_dddot = traj.evaluate(t)
                r = {"t": t, "q_d": q_d, "qd_dot": qd_dot, "qd_ddot": qd_ddot, "qd_dddot": qd_dddot}
                nu = rng.standard_normal(n) if std != 0.0 else z
                checked = k <= 1 and isinstance(law, Law)  # the law contract, at samples 0 and 1
                X_next, out = closed_loop_sample(NUMPY, law, X, r, nu, p, rhs, integrator, checked)
                if log is None:
                    check_layout(law, X_next["law"], x0_law)
                    sizes = (np.size(out["alpha_hat"]), np.size(out["delta_hat"]))
                    extra = {name: np.size(v) for name, v in out["law"].items()}
                    log = RunLog(steps // s.log_every + 2, n, *sizes, extra)
                if k % s.log_every == 0 or k == steps:
                    log.add(np.array([t]), q_d[None], _row(out))
                if k == steps:
                    break
                code = int(X_next["divergence"])
                if code:
                    t_div = (k + 1) * s.Ts
                    cause = divergence_cause(X_next["x"], n, s, code)
                    status, divergence = "diverged", {"t": t_div, "cause": cause}
                    out["x"] = X_next["x"]  # x_{k+1} with the signals of sample k
                    out["peaks"] = X_next["peaks"]  # and the time over the limits up to t_{k+1}
                    log.add(np.array([t_div]), traj.evaluate(t_div)[0][None], _row(out))
                    break
                X = X_next
                run.bar.update(k)
        except Exception as exc:  # a user's law or controller: its file and line
            what = (
                f"law '{law.name}' update" if isinstance(law, Law) else f"controller '{law.name}'"
            )
            error = None if isinstance(exc, RledError) else user_error(what, exc)
            if error is None:
                raise
            raise error from exc
    if run.interrupted:  # Ctrl-C / SIGTERM: the partial result
        status = "interrupted"
    theta_min = np.asarray(getattr(ctl, "theta_min", np.zeros(0)), float)
    if log is None:  # interrupted before the first sample: no row, α̂ as wide as Π
        log = RunLog(1, n, theta_min.size, 0)
    meta = run_info(
        "python",
        s,
        integrator,
        law.name,
        plant.robot.name,
        status,
        divergence,
        time.perf_counter() - wall0,
        log.last_u_variation,
        log.last_peaks,
    )
    meta.update(info or {})
    return SimResult(
        **log.arrays(),
        theta_min=theta_min,
        theta_max=np.asarray(getattr(ctl, "theta_max", np.zeros(0)), float),
        joint_names=tuple(plant.robot.joint_names),
        info=meta,
    )


def _row(out: dict) -> dict[str, np.ndarray]:
    """One log row of a sample's signals (the law's own as ``law.<name>``, column-major as
    the compiled backend flattens them)."""
    row = {k: np.atleast_1d(np.asarray(v, dtype=float))[None] for k, v in out.items() if k != "law"}
    for k, v in out["law"].items():
        row["law." + k] = np.asarray(v, dtype=float).ravel(order="F")[None]
    return row
