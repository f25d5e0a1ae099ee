"""A law of your own: written once against ``rledctl.ops``, registered, run compiled.

A velocity-free PD with the nominal model's gravity compensated and a proportional current
loop (the law of README.md's "Your own controller"; docs/custom_laws.md takes one through a
plugin file, a sweep and the C export). ``update`` is evaluated with NumPy by the python
backend and traced by CasADi into C by the compiled one: the same law, and the two runs
agree to round-off.

    python examples/custom_law.py
"""

import numpy as np

from rledctl import canonical_scenario_path, load_scenario, simulate
from rledctl.control import Law, register_law


class GravityPD(Law):
    """I_d = (Kp (q_d - q) + Kd (qd_dot - v) + G(q)) / KN0 [A], v = (q - q_prev)/Ts;
    u = R0 I_d + L0 w_c (I_d - I) [V]."""

    name, inputs = "gravity_pd", ("q", "I")  # velocity-free: no "q_dot"

    def __init__(self, ctx, Kp=400.0, Kd=40.0):
        super().__init__(ctx.robot.n, ctx.Ts)
        self.gravity = ctx.gravity  # G(q) of the nominal model, on both backends
        a, wc = ctx.nominal, 0.2 / ctx.Ts  # nominal L0, R0, Ke0, KN0, J0; current bandwidth
        self.p = {
            "Kp": Kp / a.KN,
            "Kd": Kd / a.KN,
            "inv_KN": 1 / a.KN,
            "R0": a.R,
            "L0_wc": a.L * wc,
            "inv_Ts": np.array([1 / ctx.Ts]),
        }

    def initial_state(self):
        """q_prev: the previous measured q [rad]."""
        return {"q_prev": np.zeros(self.n)}

    def parameters(self):
        """The numbers: inputs of the generated C.

        Kp: position gain / KN0 [A/rad]
        Kd: velocity gain / KN0 [A·s/rad]
        inv_KN: 1 / KN0 [A/(N·m)]
        R0: nominal resistance [Ohm]
        L0_wc: nominal inductance times the current bandwidth [Ohm]
        inv_Ts: 1/Ts [1/s]
        """
        return self.p

    def update(self, ops, x, y, r, p, first):
        q, I = y["q"], y["I"]
        v = ops.where(first, r["qd_dot"], (q - x["q_prev"]) * p["inv_Ts"])
        I_d = (
            p["Kp"] * (r["q_d"] - q)
            + p["Kd"] * (r["qd_dot"] - v)
            + ops.call(self.gravity, q) * p["inv_KN"]
        )
        u = p["R0"] * I_d + p["L0_wc"] * (I_d - I)
        return u, {"I_d": I_d}, {"q_prev": q}


register_law("gravity_pd", lambda gains, ctx: GravityPD(ctx, **gains))

scenario = load_scenario(canonical_scenario_path()).with_updates(
    controller={"name": "gravity_pd", "gains": {"Kp": 900.0, "Kd": 60.0}},
    simulation={"duration": 0.5},
)
compiled = simulate(scenario, progress=False)  # traced into C, compiled once, cached
python = simulate(scenario, backend="python", progress=False)  # the same law with NumPy

m = compiled.metrics
print(f"gravity_pd on {scenario.spec.robot}: status {m['status']}")
print(
    "RMS q~ over the last quarter [rad]:",
    ", ".join(f"{v:.2e}" for v in m["rms_q_tilde_last_quarter"]),
)
print(f"compiled vs python backend: max |dq| = {np.abs(compiled.q - python.q).max():.1e} rad")
