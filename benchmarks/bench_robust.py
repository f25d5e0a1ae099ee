"""gains: auto over a declared set of plants, on arms nobody tuned: results/robust.json.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_robust.py                      # every arm, 48 + 8 plants
    .venv/bin/python benchmarks/bench_robust.py --arms ur10 --samples 16

Per arm: ``rledctl init``'s actuators and scenario (5 s), and the declared set of issue 21 —
a payload of 0.1 kg up to the arm's rating at its flange, every link's inertia × 0.7–1.3,
every motor's L, R, Ke × 0.8–1.2, 17-bit encoders, 10 mA current noise — sampled (Latin
hypercube, 48 plants) with its 8 vertices. Two gain sets run on the same plants (ensembles,
compiled): ``gains: auto`` designed for the nominal model alone, and ``gains: auto`` designed
for the declared set (the scenario's ``uncertainty`` section: docs/gain_design.md). Goal
(issue 21): ≥ 95 % of the plants converge (last-quarter RMS q̃ < 1e-3 rad) with the robust
design, all bounded, peak |u| within the voltage limit.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from rledctl.bench.core import write_record

RESULTS = Path(__file__).resolve().parent / "results" / "robust.json"

#: arm → (init source, init options, payload frame, rated payload [kg], note)
ARMS = {
    "ur10": ("ur10", {}, "tool0", 10.0, "zoo"),
    "kinova": ("kinova", {}, "j2s6s200_end_effector", 2.6, "zoo"),
    "xarm7": ("xarm7", {}, "link_eef", 3.5, "zoo; URDF friction b = 2–10 N·m·s/rad, c = 1 N·m"),
    "iiwa (pybullet)": ("corpus:kuka_iiwa.urdf", {}, "lbr_iiwa_link_7", 7.0, "not in the zoo"),
    "panda (pybullet)": ("corpus:pybullet_panda.urdf", {}, "panda_hand", 3.0, "not in the zoo"),
}


def declared(frame: str, rating: float, samples: int) -> dict:
    """The declared set of the module docstring."""
    return {
        "payload": {"mass": [0.1, rating], "frame": frame},
        "inertia_scale": [0.7, 1.3],
        "electrical": {"L_scale": [0.8, 1.2], "R_scale": [0.8, 1.2], "Ke_scale": [0.8, 1.2]},
        "measurement": {"encoder_counts": 131072, "current_noise_std": 0.01},
        "samples": samples,
        "seed": 0,
    }


CORPUS = Path(__file__).resolve().parents[1] / "tests" / "data" / "corpus"


def source_of(spec: str) -> str | None:
    """A zoo name, or ``corpus:FILE`` (tests/data/corpus: pybullet's files, issue 20)."""
    if not spec.startswith("corpus:"):
        return spec
    return str(CORPUS / spec.removeprefix("corpus:"))


def run_arm(name: str, work: Path, samples: int, duration: float) -> dict:
    from rledctl.sim.scenario import load_scenario
    from rledctl.studies.robust import evaluate_gains, plant_set
    from rledctl.studies.sizing import init_robot

    spec, kw, frame, rating, note = ARMS[name]
    source = source_of(spec)
    if source is None:
        return {"arm": name, "skipped": "not found"}
    res = init_robot(source, work / name.replace(" ", "_"), **kw)
    nominal = load_scenario(res["scenario"]).with_updates(simulation={"duration": duration})
    robust = nominal.with_updates(uncertainty=declared(frame, rating, samples))
    unc, plants = plant_set(robust)
    out = {"arm": name, "note": note, "payload": [0.1, rating], "frame": frame, "n": unc.n}
    for label, scenario in (("nominal auto", nominal), ("robust auto", robust)):
        t = time.perf_counter()
        s = evaluate_gains(scenario, "auto", plants, unc, label=label)
        out[label] = {**s.to_dict(), "wall_s": time.perf_counter() - t}
        print(f"{name}: {s.line()}", file=sys.stderr, flush=True)
    return out


def run_tune(name: str, work: Path, samples: int, duration: float, tune_samples: int) -> dict:
    """``rledctl tune --robust`` on ``tune_samples`` plants with a fresh code cache (its wall
    time is the goal's: < 3 min for a 7-dof arm over 32 plants), then its gains on the
    benchmark's plants beside the rule's."""
    import os

    from rledctl.sim.scenario import load_scenario
    from rledctl.studies.robust import evaluate_gains, plant_set
    from rledctl.studies.sizing import init_robot
    from rledctl.studies.tune import RobustTuneSettings, tune_robust

    spec, kw, frame, rating, note = ARMS[name]
    source = source_of(spec)
    if source is None:
        return {"arm": name, "skipped": "not found"}
    res = init_robot(source, work / f"tune_{name.replace(' ', '_')}", **kw)
    nominal = load_scenario(res["scenario"]).with_updates(simulation={"duration": duration})
    robust = nominal.with_updates(uncertainty=declared(frame, rating, samples))
    old = os.environ.get("RLEDCTL_CACHE_DIR")
    os.environ["RLEDCTL_CACHE_DIR"] = str(work / "fresh_cache")
    try:
        t = time.perf_counter()
        report = tune_robust(
            robust,
            RobustTuneSettings(samples=tune_samples, duration=duration),
            progress=lambda m: print(f"tune {name}: {m}", file=sys.stderr, flush=True),
        )
        wall = time.perf_counter() - t
    finally:
        if old is None:
            os.environ.pop("RLEDCTL_CACHE_DIR", None)
        else:
            os.environ["RLEDCTL_CACHE_DIR"] = old
    print(report.format(), file=sys.stderr)
    unc, plants = plant_set(robust)
    tuned = evaluate_gains(robust, report.gains, plants, unc, label="robust-tuned")
    print(f"{name}: {tuned.line()}", file=sys.stderr, flush=True)
    return {
        "arm": name,
        "n": unc.n,
        "payload": [0.1, rating],
        "tune_wall_s_fresh_cache": wall,
        "tune": report.to_dict(),
        "robust-tuned": tuned.to_dict(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", default=",".join(ARMS), help="comma-separated arms")
    parser.add_argument("--samples", type=int, default=48, help="sampled plants per arm")
    parser.add_argument("--duration", type=float, default=5.0, help="simulated s per run")
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"default {RESULTS}")
    parser.add_argument(
        "--tune", default="", help="comma-separated arms to run tune --robust on as well"
    )
    parser.add_argument("--tune-samples", type=int, default=32, help="tune --robust's plants")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as work:
        for name in filter(None, args.arms.split(",")):
            rows.append(run_arm(name.strip(), Path(work), args.samples, args.duration))
        for name in filter(None, args.tune.split(",")):
            rows.append(
                run_tune(name.strip(), Path(work), args.samples, args.duration, args.tune_samples)
            )
    head = "| arm | plants | gains | converged | bounded | worst / median RMS q̃ last ¼ [rad] |"
    print(head + " peak \\|u\\| [V] |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        if "skipped" in r:
            print(f"| {r['arm']} | – | – | skipped: {r['skipped']} | | | |")
            continue
        for label in ("nominal auto", "robust auto", "robust-tuned"):
            if label not in r:
                continue
            s = r[label]
            print(
                f"| {r['arm']} ({r['n']} dof, payload ≤ {r['payload'][1]:g} kg) | {s['runs']} | "
                f"{label} | {s['converged']} ({100 * s['converged_share']:.1f} %) | "
                f"{s['bounded']} | {s['worst_rms']:.3g} / {s['median_rms']:.3g} | "
                f"{s['max_abs_u']:.4g} (limit {s['u_limit']:g}) |"
            )
    for r in rows:
        if "tune" in r:
            t = r["tune"]
            print(
                f"tune --robust {r['arm']} ({r['n']} dof, {t['rule']['summary']['runs']} plants): "
                f"{r['tune_wall_s_fresh_cache']:.0f} s with a fresh code cache; worst RMS "
                f"{t['rule']['summary']['worst_rms']:.3g} (rule) → "
                f"{t['tuned']['summary']['worst_rms']:.3g} rad (tuned); certified at the "
                f"vertices: max|z| = {max(c['max_abs_z'] for c in t['tuned']['vertices']):.7f}"
            )
    write_record(args.out, {"arms": rows})
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
