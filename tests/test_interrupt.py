"""Ctrl-C (or SIGTERM turned into it by the CLI) during a run keeps what was simulated:
both backends return a partial SimResult marked ``status = "interrupted"``."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rledctl.model.trajectory_base import Trajectory
from rledctl.sim.compiled import run_compiled
from rledctl.sim.python_backend import run_python
from rledctl.sim.scenario import load_scenario

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


class _InterruptAfter(Trajectory):
    """The scenario's trajectory, raising KeyboardInterrupt once asked for t ≥ t_stop."""

    def __init__(self, inner: Trajectory, t_stop: float):
        self.inner, self.t_stop, self.n = inner, t_stop, inner.n

    def _evaluate(self, t):
        if np.max(t) >= self.t_stop:
            raise KeyboardInterrupt
        return self.inner._evaluate(t)


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_an_interrupted_run_keeps_its_samples_and_says_so(backend):
    scenario = load_scenario(CONFIGS / "two_link_practical.yaml").with_updates(
        simulation={"duration": 2.0, "log_every": 10}
    )
    setup = scenario.build()
    # the compiled backend asks for 4000 samples (0.4 s) at a time: stop in the second chunk
    setup = replace(setup, trajectory=_InterruptAfter(setup.trajectory, 0.5))
    run = run_python if backend == "python" else run_compiled
    result = run(setup)
    assert result.info["status"] == "interrupted" and result.info["divergence"] is None
    assert 0.3 < result.t[-1] < 0.5, result.t[-1]
    assert np.all(np.isfinite(result.q)) and result.q.shape[0] == result.t.size
    assert result.metrics["status"] == "interrupted"


def test_sigterm_during_rledctl_simulate_saves_the_partial_run_and_exits_130(tmp_path):
    """A real process: rledctl simulate of a long python-backend run, SIGTERM after 3 s."""
    import signal
    import subprocess
    import sys
    import time

    from rledctl.sim.results import SimResult

    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "rledctl.cli.main",
        "simulate",
        str(CONFIGS / "two_link_paper.yaml"),
    ]
    cmd += ["--backend", "python", "--no-figures", "--no-check", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(8.0)  # imports and build done (the 20 s python run itself takes much longer)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    # one line besides the run's warnings (the paper case's K_N·I passes two_link's effort limit)
    lines = [ln for ln in err.splitlines() if "exceeded the URDF effort limit" not in ln]
    assert len(lines) == 1 and "interrupted at t = " in lines[0], err
    saved = SimResult.load(out)
    assert saved.info["status"] == "interrupted" and 0.0 < saved.t[-1] < 20.0
