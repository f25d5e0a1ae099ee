"""`rledctl check`'s verdict against 10 s compiled runs over a corpus; results/check_agreement.json.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_check_agreement.py            # the full corpus (~50 runs)
    .venv/bin/python benchmarks/bench_check_agreement.py --quick    # 6 cases
    .venv/bin/python benchmarks/bench_check_agreement.py --laws     # issue 31's corpus: 7 arms
        × (auto, Γ×3, Γ×10, κ×10, Ts×10 with and without saturation, a thin boundary layer,
        a 1 V supply) + su1995, computed torque and a user's PD on each, 2 s runs
    .venv/bin/python benchmarks/bench_check_agreement.py --held-out # the same on 7 arms the
        start-up criterion was not derived on (zoo arms outside LAW_ARMS, random URDFs)

The corpus and the classification are rledctl.bench.check_agreement (zoo arms, arms outside
the zoo, perturbed plants, deliberately bad gains). Goals (issue 21): no divergence predicted
for a run that converges, ≥ 90 % of the diverged runs predicted, no gains: auto design
failing its own check. Prints one Markdown row per case and the confusion matrix.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from rledctl.bench.check_agreement import HELD_OUT_ARMS, LAW_ARMS, corpus, law_corpus, run_agreement
from rledctl.bench.core import write_record
from rledctl.formats import format_value as fmt

RESULTS = Path(__file__).resolve().parent / "results" / "check_agreement.json"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the small corpus (6 cases)")
    parser.add_argument("--laws", action="store_true", help="issue 31's corpus (every law)")
    parser.add_argument("--arms", default=None, help="--laws: the arms (default LAW_ARMS)")
    parser.add_argument(
        "--held-out",
        action="store_true",
        help="--laws on HELD_OUT_ARMS (arms the start-up criterion was not derived on)",
    )
    parser.add_argument("--out", type=Path, default=None, help=f"default {RESULTS}")
    parser.add_argument(
        "--quick-check",
        metavar="SCENARIO",
        default=None,
        help="only time quick_check (what simulate runs first) on SCENARIO: its first call in "
        "this process (the CasADi traces built) and a second (traces memoised)",
    )
    args = parser.parse_args(argv)
    if args.quick_check:
        return time_quick_check(args.quick_check)
    if args.held_out:
        args.laws = True
    arms = args.arms.split(",") if args.arms else HELD_OUT_ARMS if args.held_out else LAW_ARMS
    if args.out is None:
        name = "check_held_out.json" if args.held_out else "check_laws.json"
        args.out = RESULTS.with_name(name) if args.laws else RESULTS
    with tempfile.TemporaryDirectory() as work:
        if args.laws:
            cases = law_corpus(Path(work), tuple(arms))
        else:
            cases = corpus(Path(work), quick=args.quick)
        out = run_agreement(cases, say=lambda s: print(s, file=sys.stderr))
    head = "| case | kind | check (a) / (b) max\\|z\\| | verdict | predicts | run | RMS q̃ last ¼ |"
    print(head)
    print("|---|---|---|---|---|---|---|")
    for r in out["rows"]:
        print(
            f"| {r['case']} | {r['kind']} | {fmt(r['max_abs_z_perfect'])} / "
            f"{fmt(r['max_abs_z_electrics'])} | {r['stability_verdict']} | "
            f"{'diverges' if r['predicts_divergence'] else '-'} | {r['outcome']} | "
            f"{fmt(r.get('rms_last_quarter'))} |"
        )
    c = out["confusion"]
    print()
    kinds = list(next(iter(c["table"].values())))
    print("| check \\ run | " + " | ".join(kinds) + " |")
    print("|---|" + "---|" * len(kinds))
    for pred, counts in c["table"].items():
        print(f"| {pred} | " + " | ".join(str(counts[k]) for k in counts) + " |")
    print(
        f"\n{c['runs']} runs; {c['diverged_predicted']}/{c['diverged']} diverged runs predicted "
        f"({100 * c['recall']:.0f} %, goal ≥ 90 %); divergence predicted for converged runs: "
        f"{c['false_divergence_on_converged'] or 'none'} (goal none); auto designs failing "
        f"their check: {c['auto_designs_failing_check'] or 'none'}; missed: "
        f"{c['missed'] or 'none'}; {out['timings']['total_s']:.0f} s"
    )
    print(
        f"predicted diverging, run not diverged (false 'diverges'): {c['false_diverges'] or 'none'}"
        f"; quick check ≠ check: {c['quick_check_disagrees'] or 'none'}; stability verdicts per "
        f"law: {c['verdicts_per_law']}"
    )
    write_record(args.out, out)
    print(f"written {args.out}")
    return 0


def time_quick_check(path: str) -> int:
    """Print the wall time of the scenario's build and of two quick checks [s]."""
    import time

    from rledctl.sim.scenario import load_scenario
    from rledctl.studies.check import quick_check

    t0 = time.perf_counter()
    setup = load_scenario(path).build()
    t1 = time.perf_counter()
    lines = quick_check(setup)
    t2 = time.perf_counter()
    quick_check(setup)
    t3 = time.perf_counter()
    print(
        f"{path}: build {t1 - t0:.2f} s, quick_check first {t2 - t1:.2f} s, second "
        f"{t3 - t2:.2f} s; predicts: {lines or 'nothing'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
