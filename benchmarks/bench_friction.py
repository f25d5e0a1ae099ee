"""Benchmark friction compensation on uncertain, friction-dominated arms (issue 29).

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_friction.py                 # 64 plants per arm, 5 s
    .venv/bin/python benchmarks/bench_friction.py --samples 16 --arms iiwa --laws columns

For each arm, ``rledctl init`` sizes its motors and writes a scenario (gains: auto); its
``uncertainty`` section declares the issue's set — payload 0.1 kg to the rating at the
flange, inertia ×0.7–1.3, L/R/Ke ×0.8–1.2, friction ×0.5–1.5 of the file's, 17-bit
encoders, 10 mA — and the design for that set runs on ``--samples`` plants drawn from it
(and its 16 vertices), with the law's friction columns (``columns``, the default) and without
them (``rigid``: ``controller.friction: none``). The zoo xArm7 and the corpus xArm6 carry their
URDFs' friction; the UR10's, the KUKA iiwa's (tests/data/corpus) and the zoo Panda's files get
viscous 10→2 N·m·s/rad and Coulomb 1 N·m added to every joint (the Panda and the xArm6: arms
the design was not tuned on). Reported per arm and law: the plants that converge (last
quarter < 1e-3 rad and ≥ 5× below the first second, issue 29), the median and worst
last-quarter RMS, the worst plant's per-joint RMS and the wall time. Writes
benchmarks/results/friction.json. This is not a test: nothing fails.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
RESULTS = ROOT / "benchmarks" / "results" / "friction.json"

ARMS = {  # name: (source, flange frame, rated payload [kg], friction tags added)
    "xarm7": ("xarm7", "link_eef", 3.0, False),
    "ur10": ("ur10", "tool0", 10.0, True),
    "iiwa": (
        str(ROOT / "tests" / "data" / "corpus" / "kuka_iiwa.urdf"),
        "lbr_iiwa_link_7",
        7.0,
        True,
    ),
    # arms the design was not tuned on (issue 29's check of the mechanism)
    "panda": ("panda", "panda_hand", 3.0, True),
    "xarm6": (str(ROOT / "tests" / "data" / "corpus" / "xarm6_robot.urdf"), "link6", 5.0, False),
}
LAWS = {"columns": "friction columns", "rigid": "rigid-body law"}
#: "Converged" (issue 29): last quarter below CONVERGED_RMS and ≥ RATIO × below the first second.
RATIO = 5.0


def bench_arm(name: str, samples: int, tmp: Path, laws=tuple(LAWS)) -> list[dict]:
    from test_friction import declared_arm, with_friction_tags

    from rledctl.model.sources import urdf_path
    from rledctl.studies.robust import CONVERGED_RMS, evaluate_gains, plant_set

    source, frame, payload, tags = ARMS[name]
    if tags:
        src = Path(source) if source.endswith(".urdf") else urdf_path(source)
        source = with_friction_tags(src, tmp / f"{name}_friction.urdf")
    scenario = declared_arm(tmp, source, frame, payload, samples)
    unc, plants = plant_set(scenario)
    rows = []
    for law in laws:
        label = LAWS[law]
        sc = (
            scenario if law == "columns" else scenario.with_updates(controller={"friction": "none"})
        )
        t0 = time.perf_counter()
        s = evaluate_gains(sc, "auto", plants, unc, label=f"{name}: {label}")
        ratio_ok = [
            r
            for r in s.rows
            if r["status"] == "ok"
            and r["rms"] < CONVERGED_RMS
            and r["rms"] * RATIO <= r.get("rms_first_second", math.inf)
        ]
        worst = max(s.rows, key=lambda r: r.get("rms", math.inf))
        rows.append(
            {
                "arm": name,
                "law": label,
                "plants": s.runs,
                "converged": len(ratio_ok),
                "converged_share": len(ratio_ok) / max(1, s.runs),
                "below_1e-3": s.converged,
                "median_rms": s.median_rms,
                "worst_rms": s.worst_rms,
                "worst_plant": worst["plant"],
                "worst_joint_rms": worst.get("rms_joint"),
                "wall_s": time.perf_counter() - t0,
            }
        )
        print(
            f"{s.line()}\n  converged with the ratio ≥ {RATIO:g} to the first second: "
            f"{len(ratio_ok)}/{s.runs}; worst plant {worst['plant']}: per joint "
            f"{[float(f'{x:.3g}') for x in worst.get('rms_joint') or []]}",
            flush=True,
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--arms", nargs="+", default=list(ARMS), choices=list(ARMS))
    parser.add_argument("--laws", nargs="+", default=list(LAWS), choices=list(LAWS))
    args = parser.parse_args()
    rows = []
    for name in args.arms:
        with tempfile.TemporaryDirectory() as tmp:
            rows += bench_arm(name, args.samples, Path(tmp), args.laws)
    from rledctl.bench.core import write_record

    write_record(RESULTS, rows)


if __name__ == "__main__":
    main()
