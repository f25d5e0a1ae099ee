"""``verify``: the exported C controller in closed loop with rledctl's python plant, its u
compared with the compiled backend's log — the artefact a user deploys is the artefact
that was simulated.

Per sample k (t_k = k·Ts), as :func:`rledctl.sim.loop.closed_loop_sample` does:

1. the measurement model of the scenario (:func:`rledctl.sim.loop.measure`: encoder
   rounding, current noise from the same seeded stream);
2. the C controller through ctypes (``lib<name>.so``, built by the artefact's Makefile from
   the objects of ``lib<name>.a``): ``<name>_init`` at k = 0, ``<name>_step`` after (or the
   ``_step_ref`` variants with the reference from ``trajectory.evaluate``);
3. ``substeps`` RK4 steps (:func:`rledctl.sim.loop.rk4`) of the plant
   (:meth:`~rledctl.sim.plant.RLEDPlant.state_derivative`, Pinocchio's ABA) with u held.

The reference run is the compiled backend on the same setup with ``log_every = 1`` (or the
python backend). The plants differ only by their ABA (symbolic vs Pinocchio), so with a
boundary layer u agrees to round-off; with sgn(Ĩ) the relay amplifies that round-off over
seconds (docs/architecture.md), hence the first second is what is compared.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from rledctl.control.ops import NUMPY
from rledctl.errors import ConfigError
from rledctl.export.artefact import Artefact, ExportedController, export_controller, resolve_setup
from rledctl.export.trace import c_identifier, trace_law
from rledctl.sim.loop import loop_parameters, measure, rk4, substeps_for

__all__ = ["VerifyReport", "check_artefact", "closed_loop_c", "verify"]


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


def closed_loop_c(ctl: ExportedController, setup, steps: int, mode: str = "step") -> dict:
    """The C controller against the python plant for samples 0..steps (module docstring).

    Returns ``{"u": (K, n), "x": (K, 3n), "status": str, "wall_s": float}`` with K the
    samples run (steps + 1 unless the loop stopped).
    """
    if mode not in ("step", "step_ref"):
        raise ConfigError(f"verify: mode must be 'step' or 'step_ref', got {mode!r}")
    if mode == "step" and not ctl.has_reference:
        raise ConfigError(
            f"verify: {ctl.name} has no internal reference ({ctl.manifest['reference_note']})"
        )
    plant, s, traj = setup.plant, setup.settings, setup.trajectory
    n = plant.n
    substeps = substeps_for(s, plant)
    lp = loop_parameters(s, setup.measurement, plant.robot.joint_types, substeps)
    h = lp["h"]
    z = np.zeros(n)
    x = np.concatenate(
        [np.asarray(setup.q0, float)]
        + [z if v is None else np.asarray(v, float) for v in (setup.q_dot0, setup.I0)]
    )
    std = float(setup.measurement.current_noise_std)
    rng = np.random.default_rng(setup.measurement.seed)
    U, X = np.full((steps + 1, n), np.nan), np.full((steps + 1, 3 * n), np.nan)
    refs = None
    if mode == "step_ref":
        refs = traj.evaluate(np.arange(steps + 1) * s.Ts)
    f = plant.state_derivative
    status = "ok"
    wall0 = time.perf_counter()
    K = 0
    for k in range(steps + 1):
        q, q_dot, I = x[:n], x[n : 2 * n], x[2 * n :]
        nu = rng.standard_normal(n) if std != 0.0 else z
        q_meas, I_meas = measure(NUMPY, q, I, nu, lp)
        if mode == "step":
            u = ctl.init(q_meas, I_meas, q_dot) if k == 0 else ctl.step(k, q_meas, I_meas, q_dot)
        else:
            ref = tuple(d[k] for d in refs)
            if k == 0:
                u = ctl.init_ref(q_meas, I_meas, ref, q_dot)
            else:
                u = ctl.step_ref(q_meas, I_meas, ref, q_dot)
        U[k], X[k] = u, x
        K = k + 1
        if ctl.last_rc != 0:
            status = f"non-finite u at sample {k}"
            break
        if k == steps:
            break
        x = rk4(f, x, u, h, substeps)
        if not np.all(np.isfinite(x)):
            status = f"non-finite plant state after sample {k}"
            break
    return {"u": U[:K], "x": X[:K], "status": status, "wall_s": time.perf_counter() - wall0}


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
    setup = replace(setup, settings=replace(s, duration=dur, log_every=1, progress=False))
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
            from rledctl.export.artefact import build_artefact

            build_artefact(art.out_dir, art.name)
    try:
        ctl = art.load()
        mode = mode or ("step" if ctl.has_reference else "step_ref")
        steps = int(round(dur / s.Ts))
        run = closed_loop_c(ctl, setup, steps, mode)
        if reference == "compiled":
            from rledctl.sim.compiled import run_compiled

            ref = run_compiled(setup, progress=False)
        else:
            from rledctl.sim.python_backend import run_python

            ref = run_python(setup)
        K = min(len(run["u"]), len(ref.u))
        du = np.abs(run["u"][:K] - ref.u[:K])
        n = setup.plant.n
        dq = np.abs(run["x"][:K, :n] - ref.q[:K])
        scale = float(np.max(np.abs(ref.u[:K]), initial=0.0)) or 1.0
        if tolerance is None:
            tolerance = 1e-12 if _has_boundary_layer(setup.controller) else 1e-6
        status = run["status"] if ref.info["status"] == "ok" else f"reference {ref.info['status']}"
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
            us_per_sample=1e6 * run["wall_s"] / max(K, 1),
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
