"""Friction: a URDF's ``<dynamics damping friction>`` in the plant, compensated by the law.

rledctl simulates the friction a robot file declares (viscous b q̇ and Coulomb c tanh(q̇/ε))
by default, and the redesigned law compensates it with regressor columns evaluated on the
*desired* velocity (``controller.friction: auto``, the default), so it still measures only
q and I (docs/friction.md). Here: the two-link arm's URDF with friction added to its joints,
the law with its friction columns against the rigid-body law (``friction: none``).

    python examples/friction.py
"""

import re
import tempfile
from pathlib import Path

from rledctl import canonical_scenario_path, scenario_for, simulate

configs = canonical_scenario_path().parent
urdf = (configs.parent / "robots" / "two_link" / "two_link.urdf").read_text()
# viscous b = 5 N·m·s/rad and Coulomb c = 3 N·m at both joints
urdf = re.sub(r"(<limit [^>]*/>)", r'\1\n    <dynamics damping="5.0" friction="3.0"/>', urdf)

paper_trajectory = {  # the paper case's (configs/two_link_paper.yaml)
    "type": "sinusoid",
    "offset": [0.5, 0.25],
    "amplitude": [0.5, 0.4],
    "frequency": [0.25, 0.4],
}

with tempfile.TemporaryDirectory() as tmp:
    path = Path(tmp) / "two_link_friction.urdf"
    path.write_text(urdf)
    actuators = configs / "two_link_actuators.yaml"
    runs = {}
    for friction in ("auto", "none"):
        scenario = scenario_for(
            path,
            actuators,
            controller={"name": "hybrid", "gains": "auto", "friction": friction},
            trajectory=paper_trajectory,
            simulation={"Ts": 1e-4, "duration": 2.0},
        )
        setup = scenario.build()
        if friction == "auto":
            print(setup.plant.friction_summary()["message"])
            columns = setup.regressor.friction_terms
            print(f"the law's friction columns per joint: {', '.join(columns)}")
        runs[friction] = simulate(setup, progress=False)

for friction, result in runs.items():
    rms = max(result.metrics["rms_q_tilde_last_quarter"])
    print(f"controller.friction: {friction:4s} -> RMS q~ over the last quarter {rms:.2e} rad")
