"""``verify``: the exported C controller against the law it was generated from, open loop
and in closed loop with rledctl's python plant — the artefact a user deploys is the artefact
that was simulated.

**Open loop** (always; :func:`open_loop`): the built library and the traced law
``<name>_law`` (evaluated by CasADi's VM, the function the C was generated from) receive the
same measurements at every sample (the reference run's logged q, I, q̇) and the same
reference, each carrying its own state; their u agree bit for bit (``-ffp-contract=off``) or
to round-off. A wrong C shows here from the first sample it matters, whatever the law.

The C controller runs inside the python backend's own loop
(:func:`~rledctl.sim.python_backend.run_python`): the law of the setup is replaced by
:class:`CLaw`, whose ``update`` calls the built ``lib<name>.so`` through ctypes (the same
objects as ``lib<name>.a``: ``<name>_init`` at sample 0, ``<name>_step`` after, or the
``_ref`` variants with the loop's reference). Everything else is the python backend's
sample (:func:`rledctl.sim.loop.closed_loop_sample`): the scenario's measurement model
(encoder rounding, current noise from the same seeded stream), the plant of eqs. (1)–(2)
with Pinocchio's ABA integrated with the same substeps, the divergence check, the log.

**Closed loop**: the reference run is the compiled backend on the same setup with
``log_every = 1`` (or the python backend). The plants differ only by their ABA (symbolic vs
Pinocchio), so with a boundary layer (or any continuous law) u agrees to round-off over the
whole run. With the sgn(Ĩ) relay two things happen. A one-ulp difference decides a switch
differently once Ĩ crosses zero within round-off, and from that sample on the two runs
chatter apart (a u different by 2ρ is a correct output of both): the closed loop is compared
up to the *first relay flip* — the first sample at which sign(Ĩ) of some joint differs
between the runs — and the report says where that was. And before it, the chattering loop
itself amplifies round-off (measured on an xArm7 sized by ``init``: ×10 every ~40 ms, so two
correct implementations part by 1e-5 relative within 0.4 s): the C's distance to the
reference is therefore judged against the *loop's own round-off floor*, the distance of the
other backend (the python one, for a compiled reference) to the same reference over the same
samples — two correct implementations of one loop. The bound is the larger of the relative
tolerance and :data:`FLOOR_FACTOR` × that floor. FAILED means the C disagrees with the law it
came from (the open loop), or departs from the simulated loop faster than round-off does.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from rledctl.control.law import Law
from rledctl.errors import ConfigError
from rledctl.export.artefact import Artefact, export_controller, resolve_setup
from rledctl.export.library import ExportedController
from rledctl.export.trace import TracedLaw, c_identifier, trace_law
from rledctl.interrupt import partial_runs
from rledctl.ops import NUMPY
from rledctl.sim.compiled import in_place_call

#: The closed loop may differ from the reference by this many times the loop's own round-off
#: floor (the other backend's distance to the reference): two orders of magnitude of the
#: same exponential growth, i.e. a few samples' head start.
FLOOR_FACTOR = 100.0

__all__ = [
    "FLOOR_FACTOR",
    "CLaw",
    "VerifyReport",
    "check_artefact",
    "closed_loop_c",
    "first_relay_flip",
    "open_loop",
    "verify",
]


@dataclass
class VerifyReport:
    """The agreement of the exported controller with the simulator.

    Attributes:
        name, out_dir: the artefact.
        mode: ``"step"`` (internal reference) or ``"step_ref"`` (reference passed in).
        reference: the backend compared with (``"compiled"`` or ``"python"``).
        duration, steps: simulated time [s] and samples compared (k = 0..steps).
        max_abs_du: max_k,i |u_C − u_ref| [V] of the two closed loops over the samples
            compared (all, or those before the first relay flip); rel_du: that / max |u_ref|.
        max_abs_dq: max |q_C − q_ref| [rad] of the two closed loops over the whole run.
        status: ``"ok"`` or why the C loop stopped (non-finite u or state).
        us_per_sample: wall time of the harness per sample (Python plant + ctypes call).
        tolerance: the relative bound ``ok`` checks on the closed loop.
        open_loop_max_abs_du, open_loop_rel_du: the C against the traced law on the same
            inputs [V] and relative; open_loop_bitwise: whether they are equal to the bit.
        open_loop_tolerance: its relative bound.
        compared_steps: closed-loop samples compared (k = 0..compared_steps − 1).
        relay_flip_t: time [s] of the first relay flip, or None (none, or no relay).
        floor_du: the loop's round-off floor [V]: max|u_other − u_ref| of the other backend
            over the samples compared; the closed loop's bound is
            max(tolerance·max|u_ref|, FLOOR_FACTOR·floor_du).
    """

    name: str
    out_dir: str
    mode: str
    reference: str
    duration: float
    steps: int
    max_abs_du: float
    rel_du: float
    max_abs_dq: float
    status: str
    us_per_sample: float
    tolerance: float
    open_loop_max_abs_du: float = 0.0
    open_loop_rel_du: float = 0.0
    open_loop_bitwise: bool = True
    open_loop_tolerance: float = 1e-12
    compared_steps: int = 0
    relay_flip_t: float | None = None
    floor_du: float = 0.0
    scale_u: float = 1.0

    @property
    def bound_du(self) -> float:
        """The closed loop's bound on max|Δu| [V] (see ``floor_du``)."""
        return max(self.tolerance * self.scale_u, FLOOR_FACTOR * self.floor_du)

    @property
    def ok(self) -> bool:
        return (
            self.status == "ok"
            and self.open_loop_rel_du <= self.open_loop_tolerance
            and self.max_abs_du <= self.bound_du
        )

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "ok": self.ok}

    def format(self) -> str:
        verdict = "OK" if self.ok else "FAILED"
        same = (
            "bit for bit"
            if self.open_loop_bitwise
            else (
                f"max|du| = {self.open_loop_max_abs_du:.3e} V, "
                f"{self.open_loop_rel_du:.2e} relative, bound {self.open_loop_tolerance:g}"
            )
        )
        if self.relay_flip_t is None:
            window = f"over {self.duration:g} s ({self.steps + 1} samples)"
            after = f", max|dq| = {self.max_abs_dq:.3e} rad"
        else:
            window = (
                f"up to the first relay flip at t = {self.relay_flip_t:.4g} s "
                f"({self.compared_steps} of {self.steps + 1} samples)"
            )
            after = (
                f"; after it the sgn relay's chatter separates the runs: max|dq| = "
                f"{self.max_abs_dq:.3e} rad over {self.duration:g} s"
            )
        return (
            f"{self.name}: open loop, the C against the traced law on the same inputs: {same}; "
            f"closed loop ({self.mode}) vs the {self.reference} backend {window}: max|du| = "
            f"{self.max_abs_du:.3e} V ({self.rel_du:.2e} relative; bound {self.bound_du:.3e} V: "
            f"{self.tolerance:g} relative or {FLOOR_FACTOR:g} × the loop's round-off floor "
            f"{self.floor_du:.2e} V){after}; {verdict}"
            + ("" if self.status == "ok" else f" ({self.status})")
        )


def check_artefact(artefact: Artefact, setup) -> TracedLaw:
    """ConfigError (one line) unless ``artefact`` was exported for the setup's law: the same
    joints, inputs, state and parameter sizes, initial state and default parameters.
    Returns the setup's law traced under the artefact's prefix."""
    m = artefact.manifest
    tl = trace_law(setup.controller, setup.trajectory, m["name"])
    where = f"export: {artefact.out_dir} ({m['name']}, law '{m['law']}')"
    checks = [
        ("joints", m["n"], tl.n),
        ("inputs", list(m["law_inputs"]), list(tl.inputs)),
        ("state values", m["n_law_state"], tl.nx),
        ("parameter values", m["n_params"], tl.np_),
        ("alpha_hat values", m["n_alpha"], tl.n_alpha),
    ]
    for what, have, want in checks:
        if have != want:
            raise ConfigError(
                f"{where} has {have} {what}, the scenario's law '{tl.law.name}' has {want}: "
                "re-export it"
            )
    p = np.concatenate([np.asarray(f["default"], float) for f in m["params"]] or [np.zeros(0)])
    x = np.concatenate([np.asarray(f["default"], float) for f in m["state"]] or [np.zeros(0)])
    if not (np.array_equal(p, tl.p0) and np.array_equal(x, tl.x0)):
        raise ConfigError(
            f"{where}: its default parameters or initial state differ from the scenario's "
            "law: re-export it"
        )
    if float(m["Ts"]) != float(setup.settings.Ts):
        raise ConfigError(
            f"{where} runs at Ts = {m['Ts']:g} s, the scenario at "
            f"{setup.settings.Ts:g} s: re-export it"
        )
    return tl


class CLaw(Law):
    """The exported C controller as a :class:`~rledctl.control.law.Law` of the python backend.

    ``update`` (NumPy only) calls ``<name>_init`` at the first sample and ``<name>_step``
    (k = 1, 2, ...) after, or the ``_ref`` variants with the reference the loop passes;
    its signals are the library's getters (I_d, α̂, δ̂), k is t_k / Ts. Its own state lives in
    the C state buffer: one run at a time.
    """

    def __init__(self, ctl: ExportedController, law: Law, mode: str = "step"):
        if mode not in ("step", "step_ref"):
            raise ConfigError(f"verify: mode must be 'step' or 'step_ref', got {mode!r}")
        if mode == "step" and not ctl.has_reference:
            note = ctl.manifest["reference_note"]
            raise ConfigError(f"verify: {ctl.name} has no internal reference ({note})")
        self.name = law.name
        super().__init__(law.n, law.Ts)
        self.inputs = tuple(law.inputs)
        self.ctl, self.mode = ctl, mode
        self.theta_min = np.asarray(getattr(law, "theta_min", np.zeros(0)), float)
        self.theta_max = np.asarray(getattr(law, "theta_max", np.zeros(0)), float)

    def initial_state(self) -> dict[str, np.ndarray]:
        return {}

    def parameters(self) -> dict[str, np.ndarray]:
        return {}

    def update(self, ops, x, y, r, p, first):
        if ops is not NUMPY:
            raise ConfigError("verify: the exported C controller runs on the python backend")
        c = self.ctl
        meas = {k: y[k] for k in self.inputs}
        args = (meas.get("q"), meas.get("I"))
        q_dot = meas.get("q_dot")
        ref = (r["q_d"], r["qd_dot"], r["qd_ddot"], r["qd_dddot"])
        k = int(round(float(r["t"]) / self.Ts))  # the sample's index (t_k = k·Ts)
        if self.mode == "step":
            u = c.init(*args, q_dot) if first else c.step(k, *args, q_dot)
        else:
            u = c.init_ref(*args, ref, q_dot) if first else c.step_ref(*args, ref, q_dot)
        signals = {
            "I_d": c.current_demand(),
            "alpha_hat": c.alpha_hat(),
            "delta_hat": c.delta_hat(),
        }
        return u, signals, {}


def closed_loop_c(ctl: ExportedController, setup, mode: str = "step"):
    """The C controller against the python plant: :func:`~rledctl.sim.python_backend.run_python`
    of the setup with its law replaced by :class:`CLaw` — the python backend's own sample
    (measurement, integrator, substeps, divergence, logging). Returns its SimResult."""
    from rledctl.sim.run import simulate

    law = CLaw(ctl, setup.controller, mode)
    law_setup = setup.with_changes(controller=law)
    return simulate(law_setup, "python", info={"export": ctl.name, "mode": mode})


def open_loop(ctl: ExportedController, tl, setup, result) -> dict[str, Any]:
    """The built C law and the traced law ``tl.law_fn`` (CasADi's VM) on the same inputs.

    At every logged sample k of ``result`` (a run of ``setup`` with ``log_every = 1``) both
    receive the measurements q_k, I_k (and q̇_k if declared) and the reference at t_k
    (``trajectory.evaluate`` of the logged times; ``_init_ref``/``_step_ref`` for the C),
    each advancing its own state. The traced law is evaluated sample by sample through a
    CasADi function buffer (the VM's own evaluation, without converting arguments).

    Returns:
        ``{"max_abs_du": [V], "rel_du": max|Δu|/max|u|, "bitwise": bool}``.
    """
    n = tl.n
    meas = {"q": result.q, "I": result.I, "q_dot": getattr(result, "q_dot", None)}
    if "q_dot" in tl.inputs and meas["q_dot"] is None:
        meas["q_dot"] = np.gradient(result.q, result.t, axis=0)
    t = np.asarray(result.t, float)
    refs = [np.ascontiguousarray(r, dtype=float) for r in setup.trajectory.evaluate(t)]
    K = len(t)
    rows = [np.ascontiguousarray(meas[name], dtype=float) for name in tl.inputs]
    law = _TracedStep(tl)
    u_c, u_t = np.empty((K, n)), np.empty((K, n))
    for k in range(K):
        ref = tuple(r[k] for r in refs)
        u_t[k] = law(k == 0, [a[k] for a in rows], t[k], ref)
        q_dot = meas["q_dot"][k] if "q_dot" in tl.inputs else None
        if k == 0:
            u_c[k] = ctl.init_ref(meas["q"][k], meas["I"][k], ref, q_dot)
        else:
            u_c[k] = ctl.step_ref(meas["q"][k], meas["I"][k], ref, q_dot)
    du = np.abs(u_c - u_t)
    scale = float(np.max(np.abs(u_t), initial=0.0)) or 1.0
    worst = float(np.max(du, initial=0.0))
    return {"max_abs_du": worst, "rel_du": worst / scale, "bitwise": bool(np.array_equal(u_c, u_t))}


class _TracedStep:
    """``tl.law_fn`` carried from sample to sample with its own state, evaluated in place
    (:func:`rledctl.sim.compiled.in_place_call`): the inputs are copied into fixed arrays, no
    conversion per call. Its arguments are ``(x, <inputs...>, t, q_d, qd_dot, qd_ddot,
    qd_dddot, p, first)`` and its first two results ``(u, x_next)`` (:mod:`rledctl.export.
    trace`)."""

    def __init__(self, tl):
        fn = tl.law_fn
        self.args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self.res = [np.zeros(fn.nnz_out(j)) for j in range(fn.n_out())]
        self.call = in_place_call(fn)
        self.args[0][:] = tl.x0
        self.args[-2][:] = tl.p0
        self.n_inputs = len(tl.inputs)

    def __call__(self, first: bool, inputs, t: float, ref) -> np.ndarray:
        """u [V] of one sample (and the state advanced): ``first`` at sample 0."""
        a = self.args
        for i, v in enumerate(inputs, start=1):
            a[i][:] = v
        j = 1 + self.n_inputs
        a[j][0] = t
        for i, v in enumerate(ref, start=j + 1):
            a[i][:] = v
        a[-1][0] = 1.0 if first else 0.0
        self.call(a, self.res)
        a[0][:] = self.res[1]  # x_next
        return self.res[0].copy()


def first_relay_flip(law, run, ref) -> int | None:
    """The first sample at which sign(Ĩ) = sign(I − I_d) of some joint differs between two
    closed-loop runs of a sgn-relay law, or None (no flip, or not a relay law)."""
    if _has_boundary_layer(law):
        return None
    K = min(len(run.t), len(ref.t))
    s_run = np.sign(run.I[:K] - run.I_des[:K])
    s_ref = np.sign(ref.I[:K] - ref.I_des[:K])
    differs = np.flatnonzero(np.any(s_run != s_ref, axis=1))
    return int(differs[0]) if differs.size else None


@partial_runs(False)  # an interrupt ends the verification (not a failed comparison)
def verify(
    target: Any,
    out_dir: str | Path | None = None,
    *,
    artefact: Artefact | str | Path | None = None,
    duration: float | None = 1.0,
    mode: str | None = None,
    reference: str = "compiled",
    tolerance: float | None = None,
    name: str | None = None,
) -> VerifyReport:
    """Build (if needed) and verify the exported controller of a scenario.

    Args:
        target: a scenario (file or object) or a Setup.
        out_dir: where to export (default: a temporary directory) when ``artefact`` is None.
        artefact: an existing export to verify (checked against the scenario's law first).
        duration: simulated time [s] (None: the scenario's); 1 s by default.
        mode: ``"step"`` (the internal reference; the default when there is one) or
            ``"step_ref"`` (the reference passed in from ``trajectory.evaluate``).
        reference: ``"compiled"`` (its log at every sample) or ``"python"``.
        tolerance: the closed loop's relative bound on max|Δu|/max|u| (default 1e-12 with a
            boundary layer or a continuous law; 1e-6 with sgn(Ĩ), compared up to the first
            relay flip). The open loop's bound is 1e-12.
        name: the C prefix when exporting.

    Raises:
        ConfigError: the controller has no compiled form, the artefact does not match the
            scenario's law (sizes, defaults, Ts), or an unknown mode/reference.
    """
    if reference not in ("compiled", "python"):
        raise ConfigError(f"verify: reference must be 'compiled' or 'python', got {reference!r}")
    setup, scenario_name = resolve_setup(target)
    s = setup.settings
    dur = s.duration if duration is None else float(duration)
    if not (math.isfinite(dur) and dur > 0):
        raise ConfigError(f"verify: duration must be > 0 s, got {duration}")
    setup = setup.with_changes(settings=replace(s, duration=dur, log_every=1, progress=False))
    tmp = None
    if artefact is None:
        if out_dir is None:
            tmp = tempfile.TemporaryDirectory(prefix="rledctl-verify-")
            out_dir = Path(tmp.name) / "export"
        name = name or c_identifier(scenario_name)
        art = export_controller(setup, out_dir, name=name, timing=False, overwrite=True)
        if not art.built:
            raise ConfigError("verify: the artefact could not be built (no make or C compiler)")
        tl = trace_law(setup.controller, setup.trajectory, art.name)
    else:
        art = artefact if isinstance(artefact, Artefact) else Artefact.open(artefact)
        tl = check_artefact(art, setup)
        if not art.shared_library.is_file():
            from rledctl.export.build import build_artefact

            build_artefact(art.out_dir, art.name)
    try:
        ctl = art.load()
        mode = mode or ("step" if ctl.has_reference else "step_ref")
        run = closed_loop_c(ctl, setup, mode)
        from rledctl.sim.run import simulate

        ref = simulate(setup, reference, progress=False)
        other = simulate(setup, "python" if reference == "compiled" else "compiled", progress=False)
        K = min(len(run.u), len(ref.u), len(other.u))
        flip = first_relay_flip(setup.controller, run, ref)
        flip_other = first_relay_flip(setup.controller, other, ref)
        Kc = K if flip is None else max(flip, 1)
        Kf = Kc if flip_other is None else max(min(Kc, flip_other), 1)
        floor = float(np.max(np.abs(other.u[:Kf] - ref.u[:Kf]), initial=0.0))
        du = np.abs(run.u[:Kc] - ref.u[:Kc])
        dq = np.abs(run.q[:K] - ref.q[:K])
        scale = float(np.max(np.abs(ref.u[:Kc]), initial=0.0)) or 1.0
        ol = open_loop(art.load(), tl, setup, ref)
        if tolerance is None:
            tolerance = 1e-12 if _has_boundary_layer(setup.controller) else 1e-6
        status = run.info["status"]
        if status == "ok" and ref.info["status"] != "ok":
            status = f"reference run {ref.info['status']}"
        return VerifyReport(
            name=art.name,
            out_dir=str(art.out_dir),
            mode=mode,
            reference=reference,
            duration=dur,
            steps=K - 1,
            max_abs_du=float(np.max(du, initial=0.0)),
            rel_du=float(np.max(du, initial=0.0)) / scale,
            max_abs_dq=float(np.max(dq, initial=0.0)),
            status=status,
            us_per_sample=1e6 * run.info["wall_time_s"] / max(K, 1),
            tolerance=float(tolerance),
            open_loop_max_abs_du=ol["max_abs_du"],
            open_loop_rel_du=ol["rel_du"],
            open_loop_bitwise=ol["bitwise"],
            compared_steps=Kc,
            relay_flip_t=None if flip is None else float(ref.t[flip]),
            floor_du=floor,
            scale_u=scale,
        )
    finally:
        if tmp is not None:
            tmp.cleanup()


def _has_boundary_layer(law) -> bool:
    """True unless the law switches with sgn(Ĩ) (the built-in laws without ``inv_eps``)."""
    from rledctl.control.hybrid import EmbeddedCurrentLaw

    if isinstance(law, EmbeddedCurrentLaw):
        return "inv_eps" in law.parameters()
    return True
