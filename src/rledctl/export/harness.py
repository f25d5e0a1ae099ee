"""``verify``: the exported C controller in closed loop with rledctl's python plant, its u
compared with the compiled backend's log — the artefact a user deploys is the artefact
that was simulated.

The C controller runs inside the python backend's own loop
(:func:`~rledctl.sim.python_backend.run_python`): the law of the setup is replaced by
:class:`CLaw`, whose ``update`` calls the built ``lib<name>.so`` through ctypes (the same
objects as ``lib<name>.a``: ``<name>_init`` at sample 0, ``<name>_step`` after, or the
``_ref`` variants with the loop's reference). Everything else is the python backend's
sample (:func:`rledctl.sim.loop.closed_loop_sample`): the scenario's measurement model
(encoder rounding, current noise from the same seeded stream), the plant of eqs. (1)–(2)
with Pinocchio's ABA integrated with the same substeps, the divergence check, the log.

The reference run is the compiled backend on the same setup with ``log_every = 1`` (or the
python backend). The plants differ only by their ABA (symbolic vs Pinocchio), so with a
boundary layer u agrees to round-off; with sgn(Ĩ) the relay amplifies that round-off over
seconds (docs/architecture.md), hence the first second is what is compared.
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
from rledctl.export.trace import c_identifier, trace_law
from rledctl.ops import NUMPY

__all__ = ["CLaw", "VerifyReport", "check_artefact", "closed_loop_c", "verify"]


@dataclass
class VerifyReport:
    """The agreement of the exported controller with the simulator.

    Attributes:
        name, out_dir: the artefact.
        mode: ``"step"`` (internal reference) or ``"step_ref"`` (reference passed in).
        reference: the backend compared with (``"compiled"`` or ``"python"``).
        duration, steps: simulated time [s] and samples compared (k = 0..steps).
        max_abs_du: max_k,i |u_C − u_ref| [V]; rel_du: that / max |u_ref|.
        max_abs_dq: max |q_C − q_ref| [rad] of the two closed loops.
        status: ``"ok"`` or why the C loop stopped (non-finite u or state).
        us_per_sample: wall time of the harness per sample (Python plant + ctypes call).
        tolerance: the relative bound ``ok`` checks.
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

    @property
    def ok(self) -> bool:
        return self.status == "ok" and self.rel_du <= self.tolerance

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "ok": self.ok}

    def format(self) -> str:
        verdict = "OK" if self.ok else "FAILED"
        return (
            f"{self.name}: C controller ({self.mode}) vs {self.reference} backend over "
            f"{self.duration:g} s ({self.steps + 1} samples): max|du| = {self.max_abs_du:.3e} V "
            f"({self.rel_du:.2e} relative, bound {self.tolerance:g}), max|dq| = "
            f"{self.max_abs_dq:.3e} rad; {verdict}"
            + ("" if self.status == "ok" else f" ({self.status})")
        )


def check_artefact(artefact: Artefact, setup) -> None:
    """ConfigError (one line) unless ``artefact`` was exported for the setup's law: the same
    joints, inputs, state and parameter sizes, initial state and default parameters."""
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


class CLaw(Law):
    """The exported C controller as a :class:`~rledctl.control.law.Law` of the python backend.

    ``update`` (NumPy only) calls ``<name>_init`` at the first sample and ``<name>_step``
    (k = 1, 2, ...) after, or the ``_ref`` variants with the reference the loop passes;
    its signals are the library's getters (I_d, α̂, δ̂). Its own state lives in the C
    state buffer: one run at a time.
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
        self.ctl, self.mode, self.k = ctl, mode, -1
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
        self.k = 0 if first else self.k + 1
        if self.mode == "step":
            u = c.init(*args, q_dot) if first else c.step(self.k, *args, q_dot)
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
        tolerance: the relative bound on max|Δu|/max|u| (default 1e-12 with a boundary
            layer or a continuous law, 1e-6 with sgn(Ĩ) over at most 1 s).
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
    else:
        art = artefact if isinstance(artefact, Artefact) else Artefact.open(artefact)
        check_artefact(art, setup)
        if not art.shared_library.is_file():
            from rledctl.export.build import build_artefact

            build_artefact(art.out_dir, art.name)
    try:
        ctl = art.load()
        mode = mode or ("step" if ctl.has_reference else "step_ref")
        run = closed_loop_c(ctl, setup, mode)
        from rledctl.sim.run import simulate

        ref = simulate(setup, reference, progress=False)
        K = min(len(run.u), len(ref.u))
        du = np.abs(run.u[:K] - ref.u[:K])
        dq = np.abs(run.q[:K] - ref.q[:K])
        scale = float(np.max(np.abs(ref.u[:K]), initial=0.0)) or 1.0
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
