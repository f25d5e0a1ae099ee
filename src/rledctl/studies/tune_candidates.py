"""One candidate of ``rledctl tune`` evaluated: its gains from the design's formulas with the
knobs' constants, the linearised loop's certificate numbers and its short compiled run against
the simulated bounds (memoised; one compiled library, p swapped per run)."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from rledctl.errors import ConfigError
from rledctl.studies.tune_report import Knobs, TuneSettings, _z

#: Gains the tune sets; a scenario's own ``{auto: true, <these>}`` overrides are replaced.
_KNOB_GAINS = ("gamma", "gamma_sq", "kappa", "Gamma", "sigma", "eta")


class _Candidates:
    """Candidates evaluated (gains, certificate, runs); ``tune_search._Tuner`` runs the stages."""

    def __init__(self, scenario, settings: TuneSettings, progress):
        self.t_start = time.perf_counter()
        self.S = settings
        self.say = progress or (lambda _m: None)
        self.timings = {"linear": 0.0, "simulation": 0.0, "compile": 0.0}
        self.notes: list[str] = []
        self.search: list[dict[str, Any]] = []
        ctrl = scenario.spec.controller
        if ctrl.name != "hybrid":
            raise ConfigError(
                f"{scenario.where()}: rledctl tune designs the gains of the 'hybrid' controller; "
                f"this scenario's controller is '{ctrl.name}'"
            )
        from rledctl.studies.scenario_file import is_auto

        given = ctrl.gains if isinstance(ctrl.gains, dict) else {}
        self.overrides = (
            {k: v for k, v in given.items() if k != "auto" and k not in _KNOB_GAINS}
            if is_auto(ctrl.gains)
            else {}
        )
        self.scenario0 = scenario
        base = scenario.build()  # the robot, actuators, regressor and trajectory (cached)
        self.regressor, self.robot, self.act = base.regressor, base.robot, base.actuators
        self.traj, self.Ts, self.T = base.trajectory, base.settings.Ts, base.settings.duration
        self.n = base.robot.n
        self._bases: dict[tuple[float, float], dict] = {}
        rule_design = self._design(overrides=self.overrides)
        self.rule_gains = rule_design.gains
        self.rule_knobs = Knobs(
            gamma=math.sqrt(rule_design.gains["gamma_sq"]), joint=(1.0,) * self.n
        )
        # the rule as explicit numbers: every candidate shares its structure (saturation, sgn)
        self.scenario = scenario.with_updates(
            controller={"name": "hybrid", "gains": self.rule_gains, "plugin": ctrl.plugin}
        )
        self.setup = self.scenario.build()
        self.alpha_true = np.asarray(
            self.regressor.alpha_ak(self.setup.plant.model, self.setup.actuators), float
        )
        self.runner = None
        self._sims: dict[tuple, dict[str, Any]] = {}
        self._lins: dict[tuple, dict[str, Any]] = {}

    # ------------------------------------------------------------------ gains

    def _design(self, gamma: float | None = None, overrides: dict | None = None):
        from rledctl.control.gain_design import design_gains

        kw = {} if gamma is None else {"gamma": gamma}
        return design_gains(
            self.regressor,
            self.robot,
            self.act,
            self.traj,
            self.Ts,
            duration=self.T,
            overrides={**self.overrides, **(overrides or {})},
            **kw,
        )

    def gains(self, k: Knobs) -> dict[str, Any]:
        """The design's gains with the knobs' constants."""
        if k == self.rule_knobs:
            return dict(self.rule_gains)
        key = (k.gamma, k.ratio)
        if key not in self._bases:
            self._bases[key] = self._design(k.gamma, {"kappa": k.ratio * k.gamma}).gains
        base = self._bases[key]
        gamma = math.sqrt(base["gamma_sq"])
        joint = np.asarray(k.joint if k.joint else (1.0,) * self.n, float)
        Gamma = k.scale * joint * np.asarray(base["Gamma"], float)
        d = self._design(k.gamma, {"kappa": k.ratio * gamma, "Gamma": Gamma.tolist()})
        g = dict(d.gains)
        g["sigma"] = float(g["sigma"]) * k.sigma_scale
        return g

    def law(self, gains: dict[str, Any]):
        from rledctl.control.registry import build_controller

        s = self.setup
        return build_controller(
            "hybrid",
            gains,
            regressor=s.regressor,
            actuators=s.actuators,
            trajectory=s.trajectory,
            Ts=self.Ts,
            robot=s.robot,
            plant=s.plant,
        )

    # ------------------------------------------------------------------ linear

    def linear(self, gains: dict[str, Any], points: int) -> dict[str, Any]:
        """The certificate's numbers for ``gains`` at ``points`` static points (memoised)."""
        key = (_gains_key(gains), int(points))
        if key not in self._lins:
            self._lins[key] = self._linear(gains, points)
        return self._lins[key]

    def _linear(self, gains: dict[str, Any], points: int) -> dict[str, Any]:
        from rledctl.studies.stability import sampled_data_eigenvalues

        t0 = time.perf_counter()
        models = ("perfect_current", "electrics")
        t_pts = np.linspace(0.0, self.T, max(1, int(points)))
        rho = self._rho(gains, t_pts)
        full = sampled_data_eigenvalues(
            self.setup, self.law(gains), self.alpha_true, t_pts, rho, models
        )
        frozen_gains = {**gains, "sigma": 0.0, "eta": [0.0, 0.0, 0.0]}
        # the frozen loop's rate from model (b) alone: its slow root is (a)'s, its fast pair
        # the electrics' (the one that binds)
        frozen = sampled_data_eigenvalues(
            self.setup, self.law(frozen_gains), self.alpha_true, t_pts, rho, ("electrics",)
        )
        z = np.concatenate([r["z"] for m in models for r in full[m]] or [np.zeros(0)])
        zf = np.concatenate([r["z"] for r in frozen["electrics"]] or [np.zeros(0)])
        fast = z[(np.abs(z.imag) > 1e-12) | (z.real < 0.0)]
        az, afast = np.abs(z), np.abs(fast)
        max_z = float(az.max()) if az.size else 0.0
        max_fast = float(afast.max()) if afast.size else 0.0
        max_frozen = float(np.abs(zf).max()) if zf.size else 0.0
        self.timings["linear"] += time.perf_counter() - t0
        return {
            "points": int(t_pts.size),
            "max_abs_z": max_z,
            "max_abs_z_fast": max_fast,
            "fast_decay": _decay(max_fast, self.Ts),
            "slowest_decay": _decay(max_z, self.Ts),
            "rate": _decay(max_frozen, self.Ts),
        }

    def _rho(self, gains: dict[str, Any], t_pts: np.ndarray) -> np.ndarray:
        d = np.asarray(gains.get("delta_hat0", (0.0, 0.0, 0.0)), float)
        q_d, qd_dot, qd_ddot, _ = self.traj.evaluate(t_pts)
        I_ff = np.einsum("kip,p->ki", self.regressor.phi_a(q_d, qd_dot, qd_ddot), self.alpha_true)
        return d[1] * np.linalg.norm(I_ff, axis=1) + d[2] * np.linalg.norm(qd_dot, axis=1)

    def feasible(self, lin: dict[str, Any]) -> tuple[bool, str]:
        if not lin["max_abs_z"] < 1.0:
            return False, f"unstable: max|z| = {_z(lin['max_abs_z'])}"
        if lin["fast_decay"] < self.min_decay:
            return False, (
                f"margin: an oscillatory mode decays at {lin['fast_decay']:.3g} < "
                f"{self.min_decay:.3g} 1/s"
            )
        return True, ""

    # ------------------------------------------------------------------ simulation

    def simulate(self, gains: dict[str, Any], duration: float) -> dict[str, Any]:
        """A compiled run of ``gains`` for ``duration`` s (one library, p swapped; memoised)."""
        key = (_gains_key(gains), float(duration))
        if key not in self._sims:
            self._sims[key] = self._simulate(gains, duration)
        return self._sims[key]

    def _simulate(self, gains: dict[str, Any], duration: float) -> dict[str, Any]:
        from rledctl.sim.compiled import compile_loop, run_compiled

        if self.runner is None:
            t0 = time.perf_counter()
            self.say("compiling the closed loop (once; cached)")
            self.runner = compile_loop(self.setup)
            self.timings["compile"] += time.perf_counter() - t0
            if not self.runner.compiled:
                self.notes.append("no C compiler: CasADi's VM ran the simulations (slow)")
        t0 = time.perf_counter()
        law = self.law(gains)
        loop = self.runner.loop
        p = np.array(loop.p_value, dtype=float)
        slices = loop.params.slices
        params = law.parameters()
        expected = {k[4:] for k in slices if k.startswith("law.")}
        if set(params) != expected:
            raise RuntimeError(f"tune: law parameters {sorted(params)} ≠ loop's {sorted(expected)}")
        for key, value in params.items():
            sl = slices["law." + key]
            v = np.asarray(value, float).ravel()
            if v.size != sl.stop - sl.start:
                raise RuntimeError(f"tune: law parameter {key} changed size")
            p[sl] = v
        runner = replace(self.runner, loop=replace(loop, p_value=p))
        settings = replace(self.setup.settings, duration=float(duration), progress=False)
        setup = replace(self.setup, controller=law, settings=settings)
        result = run_compiled(setup, runner=runner, progress=False)
        self.timings["simulation"] += time.perf_counter() - t0
        return _sim_summary(result, float(duration))

    def sim_ok(self, sim: dict[str, Any], ref: dict[str, Any] | None) -> tuple[bool, str]:
        """Status ok, peak |u| ≤ the rule's and the limit, |I| ≤ the current rating (or U/R
        without one), TV(u)/s ≤ chatter × rule's."""
        if sim["status"] != "ok":
            return False, f"status {sim['status']}"
        u_lim = np.asarray(self.act.voltage_limit, float)
        u_cap = float(np.min(u_lim)) if np.all(np.isfinite(u_lim)) else math.inf
        if ref is not None and ref["status"] == "ok":
            u_cap = min(u_cap, ref["max_abs_u"]) if math.isfinite(u_cap) else ref["max_abs_u"]
        if sim["max_abs_u"] > u_cap * (1 + 1e-9):
            return False, f"peak |u| {sim['max_abs_u']:.4g} V > {u_cap:.4g} V"
        I_cap = np.where(np.isfinite(u_lim), u_lim / np.asarray(self.act.R, float), np.inf)
        rating = np.asarray(self.act.current_limit, float)
        I_cap = np.where(np.isfinite(rating), rating, I_cap)
        if ref is not None and ref["status"] == "ok":
            I_cap = np.maximum(I_cap, np.asarray(ref["max_abs_I_joint"], float))
        I_cap = I_cap * (1.0 + self.S.current_slack)
        over = np.flatnonzero(np.asarray(sim["max_abs_I_joint"], float) > I_cap * (1 + 1e-9))
        if over.size:
            j = int(over[0])
            return (
                False,
                f"peak |I| {sim['max_abs_I_joint'][j]:.4g} A > {I_cap[j]:.4g} A (joint {j})",
            )
        if ref is not None and ref["status"] == "ok":
            tv_cap = self.S.chatter * np.asarray(ref["tv_per_s"], float)
            over = np.flatnonzero(np.asarray(sim["tv_per_s"], float) > tv_cap * (1 + 1e-9))
            if over.size:
                j = int(over[0])
                return False, (
                    f"chattering TV(u)/s {sim['tv_per_s'][j]:.3g} > {self.S.chatter:g} × the "
                    f"rule's (joint {j})"
                )
        return True, ""


def _gains_key(gains: dict[str, Any]) -> str:
    return repr(sorted((k, repr(v)) for k, v in gains.items()))


def _sim_summary(result, duration: float) -> dict[str, Any]:
    m = result.metrics
    status = m["status"]
    rms = m["rms_q_tilde_last_quarter"]
    t_end = max(float(m["t_end"]), 1e-12)
    ok = status == "ok" and rms is not None and all(x is not None for x in rms)
    div = result.info.get("divergence") or {}
    return {
        "status": status,
        "cause": div.get("cause") if div else None,
        "duration": duration,
        "worst_rms": float(max(rms)) if ok else math.inf,
        "rms_last_quarter": rms,
        "rms_first_second": m["rms_q_tilde_first_second"],
        "max_abs_u": m["max_abs_u_overall"] if m["max_abs_u_overall"] is not None else math.inf,
        "max_abs_I": m["max_abs_I_overall"] if m["max_abs_I_overall"] is not None else math.inf,
        "max_abs_I_joint": [math.inf if x is None else x for x in m["max_abs_I"]],
        "tv_per_s": [math.inf if x is None else x / t_end for x in m["total_variation_u"]],
        "max_tv_per_s": max(
            (math.inf if x is None else x / t_end for x in m["total_variation_u"]), default=0.0
        ),
        "wall_time_s": m["wall_time_s"],
    }


def _decay(abs_z: float, Ts: float) -> float:
    return math.inf if abs_z <= 0.0 else -math.log(abs_z) / Ts
