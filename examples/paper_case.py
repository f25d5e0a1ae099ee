"""The paper's canonical case: the two-link arm under the redesigned law, and its metrics.

The scenario ships with rledctl (``configs/two_link_paper.yaml``: the paper's gains, a 0.2 kg
payload the controller does not know, motors 10-15 % off their nominal values). It runs 20 s;
here 2 s on the compiled backend, enough to see the error fall by orders of magnitude.

    python examples/paper_case.py
"""

import tempfile
from pathlib import Path

from rledctl import canonical_scenario_path, load_scenario, simulate

scenario = load_scenario(canonical_scenario_path())  # configs/two_link_paper.yaml
scenario = scenario.with_updates(simulation={"duration": 2.0})
result = simulate(scenario, progress=False)

m = result.metrics  # JSON-able: per-joint lists in joint order


def per_joint(values, unit):
    return ", ".join(f"{v:.2e}" for v in values) + f" {unit}"


print(f"{scenario.name}: {m['n_samples']} logged samples over {m['t_end']:.1f} s")
print(f"max |q~| over the first second: {per_joint(m['max_abs_q_tilde_first_second'], 'rad')}")
print(f"RMS q~ over the last quarter:   {per_joint(m['rms_q_tilde_last_quarter'], 'rad')}")
print(f"peak |I| of every sample:       {per_joint(m['max_abs_I'], 'A')}")
print(f"alpha_hat stayed in the projection box Pi: {m['alpha_in_Pi']}")

with tempfile.TemporaryDirectory() as tmp:
    result.save(Path(tmp) / "run")  # results.npz, metrics.json, signals.csv
    print("saved:", ", ".join(sorted(p.name for p in (Path(tmp) / "run").iterdir())))
