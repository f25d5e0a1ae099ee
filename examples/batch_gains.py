"""The batch API: many gain vectors of one Setup evaluated in one build, as an optimiser would.

``rledctl.sim.ensemble.rollout(setup, law_parameters, x0)`` runs N members that differ only
in numbers (the law's parameters, the initial plant state) as ensembles of one compiled
library, each member bit for bit its own run (in the manner of MuJoCo's ``rollout``);
``law_parameters_for(setup, gains)`` turns a gain vector into the law's parameters without
rebuilding a scenario. Here: a random search over the redesign's kappa, gamma and sigma
around the paper's gains: the paper's and 15 candidates, 1 s each.

    python examples/batch_gains.py
"""

import numpy as np

from rledctl import canonical_scenario_path, load_scenario
from rledctl.sim.ensemble import law_parameters_for, rollout

scenario = load_scenario(canonical_scenario_path()).with_updates(simulation={"duration": 1.0})
setup = scenario.build()
paper = {k: v for k, v in setup.controller.gains.to_dict().items() if v is not None}

rng = np.random.default_rng(0)
candidates = [paper] + [
    {**paper, "kappa": 8 * f_kappa, "gamma": paper["gamma"] * f_gamma, "sigma": 0.2 * f_sigma}
    for f_kappa, f_gamma, f_sigma in rng.uniform(0.5, 2.0, (15, 3))
]
results = rollout(setup, [law_parameters_for(setup, g) for g in candidates], progress=False)

scores = [max(r.metrics["rms_q_tilde_last_quarter"]) for r in results]  # worst joint [rad]
print(f"{len(results)} candidates evaluated in one build")
print(f"the paper's gains: RMS q~ over the last quarter {scores[0]:.2e} rad")
for j in np.argsort(scores)[:3]:
    g = candidates[j]
    print(
        f"kappa {g['kappa']:5.2f}  gamma {g['gamma']:5.2f}  sigma {g['sigma']:.3f}: "
        f"RMS q~ over the last quarter {scores[j]:.2e} rad"
    )
