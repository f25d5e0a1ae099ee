"""The held-out corpus (issue 20 part 6): real arm files as other tools ship them, each driven
through ``rledctl init`` → ``rledctl check`` → ``rledctl simulate --duration 10`` with the
defaults, as a new user would, then ``rledctl export --verify``. Done when every file
converges: last-quarter RMS error < 1e-3 rad on every joint and ≥ 5× below its first
second, and its C controller verifies (tests/data/corpus/README.md says where each file
comes from)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import DATA

from rledctl.cli.main import main
from rledctl.export import verify
from rledctl.model.sources import urdf_path

CORPUS = DATA / "corpus"


def _erd(relative: str) -> Path:
    return urdf_path("panda").parents[2] / relative  # example-robot-data's robots/


# file → (extra init options, the one-line messages init must print: fragments per line)
CASES = {
    "xarm6_robot": (
        CORPUS / "xarm6_robot.urdf",
        [],
        ["warning: ", "'link2' by 0.742 %", "'link3' by 15.6 %", "--balance-inertia"],
    ),
    "xarm6_robot_balanced": (
        CORPUS / "xarm6_robot.urdf",
        ["--balance-inertia"],
        ["note: ", "balance_inertia: moved", "'link2' 0.003058, 0.02364, 0.0269 → 0.003124"],
    ),
    "xarm6_with_gripper": (
        CORPUS / "xarm6_with_gripper.urdf",
        [],
        ["note: ", "locked the gripper/mimic joints drive_joint = 0 rad", "--actuated-joints"],
    ),
    "pybullet_panda": (
        CORPUS / "pybullet_panda.urdf",
        [],
        ["note: ", "panda_finger_joint2 = 0 m (mimics panda_finger_joint1: 1·q + 0)"],
    ),
    "kuka_iiwa": (
        CORPUS / "kuka_iiwa.urdf",
        [],
        ["note: ", "URDF effort limits beyond 30×", "lbr_iiwa_joint_7 300 → "],
    ),
    "two_joint_fixed": (
        CORPUS / "TwoJointRobot_w_fixedJoints.urdf",
        [],
        ["note: ", "URDF effort limits beyond 30×", "joint_1 1e+04 → "],
    ),
    "pendulum5": (CORPUS / "pendulum5.urdf", [], []),
    "erd_panda_with_hand": (
        _erd("panda_description/urdf/panda.urdf"),
        [],
        ["note: ", "panda_finger_joint1 = 0 m, panda_finger_joint2 = 0 m"],
    ),
    "erd_so100": (_erd("so_arm_description/urdf/so100.urdf"), [], ["note: ", "gripper = 0 rad"]),
    "erd_bravo7_gripper": (
        _erd("bravo7_description/urdf/bravo7_gripper.urdf"),
        [],
        ["note: ", "bravo_finger1_joint = 0 rad, bravo_finger2_joint = 0 rad"],
    ),
    "erd_z1": (_erd("z1_description/urdf/z1.urdf"), [], ["note: ", "jointGripper = 0 rad"]),
}

#: `rledctl check` findings that fail although the run converges. Empty since issue 21: the
#: Panda's stability_electrics failed (max|z| = 1.000586, the relay as its deadbeat gain L/Ts)
#: until gains: auto held the coupled fast mode with the adaptation stiffness inside the
#: sampled-data limit; a marginal relay result is a warning now, not a failure.
CHECK_FAILS: dict[str, set[str]] = {}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_corpus_file_goes_init_check_simulate_and_converges(tmp_path, capsys, case):
    source, options, expected = CASES[case]
    out = tmp_path / "init"
    assert main(["init", str(source), "--out", str(out), *options]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert all(line.startswith(("rledctl: warning: ", "rledctl: note: ")) for line in err), err
    if expected:
        kind, *fragments = expected
        hits = [
            line for line in err if line.startswith(f"rledctl: {kind}") and fragments[0] in line
        ]
        assert len(hits) == 1, err
        assert all(f in hits[0] for f in fragments), hits[0]
    if "--balance-inertia" in options:
        assert not any("triangle" in line for line in err), err
    scenario = out / f"{source.stem}.yaml"

    code = main(["check", str(scenario), "--json"])
    report = json.loads(capsys.readouterr().out)
    failed = {f["name"] for f in report["findings"] if f["level"] == "fail"}
    assert failed == CHECK_FAILS.get(case, set()), report["findings"]
    assert code == (1 if failed else 0)

    code = main(
        ["simulate", str(scenario), "--duration", "10", "--json", "--out", str(tmp_path / "run")]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    m = json.loads(captured.out)
    assert m["divergence"] is None
    last = np.asarray(m["rms_q_tilde_last_quarter"])
    first = np.asarray(m["rms_q_tilde_first_second"])
    shown = ", ".join(f"{x:.3g}" for x in last)
    print(f"{case}: last-quarter RMS [{shown}] rad, ratio ≥ {np.min(first / last):.3g}")
    assert np.all(last < 1e-3), last
    assert np.all(first >= 5 * last), first / last

    # the arm's C controller: open loop bit for bit, closed loop within the loop's own
    # round-off floor (issue 20: FAILED only when the C is wrong)
    rep = verify(scenario, tmp_path / "c", duration=0.5)
    print(f"{case}: {rep.format()}")
    assert rep.ok and rep.open_loop_bitwise, rep.format()
