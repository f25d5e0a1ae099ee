"""The stepping API: a run advanced in pieces, a disturbance injected, a monitor that stops it.

``rledctl.Simulator`` holds a built Setup's compiled loop (in the manner of Drake's
``Simulator``): ``advance_to(t)`` runs the samples up to t and stops before the one at t, so
the plant state ``sim.x`` = (q, q̇, I) can be read or changed there; a run in pieces is the
one-piece run bit for bit, and a state changed at t changes only what follows. A monitor,
called after every compiled block of samples, stops the run with a status of its choice.

    python examples/stepping.py
"""

import numpy as np

from rledctl import Simulator, canonical_scenario_path, load_scenario

setup = load_scenario(canonical_scenario_path()).with_updates(simulation={"duration": 2.0}).build()
n = setup.robot.n

# ten pieces are one run
whole = Simulator(setup)
whole.advance_to(2.0)
reference = whole.result()
sim = Simulator(setup, whole.runner)  # the compiled loop reused: nothing traced again
for t in np.linspace(0.2, 2.0, 10):
    status = sim.advance_to(t)
print(f"10 pieces vs one run: identical = {np.array_equal(sim.result().q, reference.q)} ({status})")

# a velocity kick at t = 1 s: nothing before it changes, the law recovers after it
sim.initialize()
sim.advance_to(1.0)
x = sim.x  # (q, q_dot, I) (3n,) [rad, rad/s, A], a copy
x[n : 2 * n] += 0.5  # +0.5 rad/s on every joint
sim.x = x
sim.advance_to(2.0)
kicked = sim.result()
before, after = reference.t < 1.0, reference.t >= 1.0
print(f"before the kick: identical = {np.array_equal(kicked.q[before], reference.q[before])}")
dq = np.abs(kicked.q[after] - reference.q[after]).max()
print(
    f"after it: max |dq| = {dq:.2e} rad; max |q~| over the last 0.25 s = "
    f"{np.abs(kicked.q_tilde[kicked.t >= 1.75]).max():.2e} rad"
)


# a monitor: stop once the tracking error has settled below 5 mrad
def settled(sim):
    q_d = setup.trajectory(sim.time)[0]
    if sim.time > 0.05 and np.abs(sim.x[:n] - q_d).max() < 5e-3:
        return "settled"
    return None


sim = Simulator(setup, whole.runner, monitor=settled)
status = sim.advance_to(2.0)
print(f"monitor: status {status!r} at t = {sim.time:.3f} s")
