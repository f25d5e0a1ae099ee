"""The scripts of examples/ run as a user runs them (issue 33): each in its own process (as
Pinocchio registers its examples as unit tests), from an empty working directory that it
must leave empty, exiting 0 and printing the numbers checked here."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
FLOAT = r"([0-9.]+(?:e[+-]?[0-9]+)?)"


def _floats(pattern: str, out: str) -> list[float]:
    match = re.search(pattern, out)
    assert match, f"no line matching {pattern!r} in:\n{out}"
    return [float(g) for g in match.groups()]


def _paper_case(out: str) -> None:
    first = _floats(rf"max \|q~\| over the first second: {FLOAT}, {FLOAT} rad", out)
    last = _floats(rf"RMS q~ over the last quarter: +{FLOAT}, {FLOAT} rad", out)
    assert first == [0.1, 0.1]  # the scenario's q(0) - q_d(0)
    assert max(last) < 5e-3 and max(last) < max(first) / 20
    assert "alpha_hat stayed in the projection box Pi: True" in out
    assert re.search(r"saved: .*metrics\.json.*results\.npz.*signals\.csv", out)


def _any_arm(out: str) -> None:
    assert "ur5_robot.urdf: 6 actuated joints shoulder_pan_joint" in out
    assert "status ok" in out
    (worst,) = _floats(rf"RMS q~ over the last quarter: {FLOAT} rad", out)
    assert worst < 0.02  # q(0) is 0.02 rad off: the error does not grow


def _custom_law(out: str) -> None:
    assert "gravity_pd on two_link: status ok" in out
    rms = _floats(rf"last quarter \[rad\]: {FLOAT}, {FLOAT}", out)
    assert max(rms) < 1e-2
    (dq,) = _floats(rf"compiled vs python backend: max \|dq\| = {FLOAT} rad", out)
    assert dq < 1e-9  # one law, two backends: round-off


def _stepping(out: str) -> None:
    assert "10 pieces vs one run: identical = True (ok)" in out
    assert "before the kick: identical = True" in out
    dq, settled = _floats(rf"max \|dq\| = {FLOAT} rad; .* last 0.25 s = {FLOAT} rad", out)
    assert dq > 1e-3 and settled < 5e-3
    (t,) = _floats(rf"monitor: status 'settled' at t = {FLOAT} s", out)
    assert 0.05 < t < 2.0


def _batch_gains(out: str) -> None:
    assert "16 candidates evaluated in one build" in out
    (paper,) = _floats(rf"the paper's gains: RMS q~ over the last quarter {FLOAT} rad", out)
    best = _floats(rf"sigma [0-9.]+: RMS q~ over the last quarter {FLOAT} rad", out)
    assert best[0] <= paper  # the paper's gains are one of the candidates


def _friction(out: str) -> None:
    assert "viscous b = 5 N·m·s/rad (URDF <dynamics damping>)" in out
    assert "the law's friction columns per joint: viscous, coulomb" in out
    (auto,) = _floats(rf"friction: auto -> RMS q~ over the last quarter {FLOAT} rad", out)
    (none,) = _floats(rf"friction: none -> RMS q~ over the last quarter {FLOAT} rad", out)
    assert auto < none / 2


def _identify(out: str) -> None:
    assert "log: 20001 samples at 10000 Hz, joints joint1, joint2" in out
    for name in ("L", "R", "Ke"):
        est, nominal = _floats(
            rf"{name} +relative error of the estimate {FLOAT} \(of the nominal value {FLOAT}\)", out
        )
        assert est < 1e-3 and nominal > 0.1
    est, nominal = _floats(rf"alpha_ak: max error of the estimate {FLOAT} .* {FLOAT}\)", out)
    assert est < 1e-2 < nominal


def _real_log(out: str) -> None:
    assert "6800 samples at 100 Hz over 68.0 s, joints 8" in out
    (sigma,) = _floats(rf"stamps jitter sigma {FLOAT} ms", out)
    assert 0.3 < sigma < 0.5  # the published stamps' jitter on 10 ms
    lo, hi = _floats(rf"velocity channel lag \[ms\]: {FLOAT} to {FLOAT}, corrected", out)
    assert 150 < lo <= hi < 200
    assert "dead effort channels: arm_5_joint, arm_6_joint, arm_7_joint" in out
    scores = re.findall(rf"normalised RMS {FLOAT} \(noise floor {FLOAT}\)", out)
    assert len(scores) == 5  # the torso and arm_1 ... arm_4
    for nrms, floor in scores:
        assert 0.0 < float(floor) < float(nrms) < 1.0  # predicted, above the sensor's floor
    (wall,) = _floats(rf"read \+ identify: {FLOAT} s", out)
    assert wall > 0
    assert "written: identification.json, identified_actuators.yaml" in out


CHECKS = {
    "paper_case.py": _paper_case,
    "any_arm.py": _any_arm,
    "custom_law.py": _custom_law,
    "stepping.py": _stepping,
    "batch_gains.py": _batch_gains,
    "friction.py": _friction,
    "identify.py": _identify,
    "real_log.py": _real_log,
}
SLOW = {"identify.py", "real_log.py"}  # ~4 s of CPU: the inductance fit over 20k samples


def test_every_example_is_checked_and_linked():
    scripts = sorted(p.name for p in EXAMPLES.glob("*.py"))
    assert scripts == sorted(CHECKS)
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    page = (ROOT / "docs" / "examples.md").read_text(encoding="utf-8")
    for name in scripts:
        assert f"examples/{name}" in readme, f"README.md does not name examples/{name}"
        assert f"{{literalinclude}} ../examples/{name}" in page, f"docs/examples.md: {name}"


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=[pytest.mark.slow] if n in SLOW else []) for n in CHECKS]
)
def test_example_runs_and_prints_its_numbers(name, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / name)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    assert proc.returncode == 0, f"{name} exited {proc.returncode}:\n{proc.stderr[-3000:]}"
    CHECKS[name](proc.stdout)
    assert list(tmp_path.iterdir()) == [], f"{name} wrote into its working directory"
