"""Benchmark the interrupt latency: seconds from Ctrl-C / SIGTERM to the exit of a command.

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_interrupt.py              # 5 repetitions per case
    .venv/bin/python benchmarks/bench_interrupt.py --repeats 10

Goals (docs/interrupts.md): a plain stop within 1 s of the signal, an interrupted
``simulate`` that saves its partial result within 3 s. Cases: ``rledctl simulate`` of the
paper case over 200 s with ``--no-figures`` signalled 1.5 s after its start (SIGINT, SIGTERM:
the partial result saved), and ``rledctl check`` signalled at 0.5 s (a plain stop). Each row
reports the median and the worst latency and their ratio to the goal, measured in one run:
the test suite checks only that a signal stops a command (a hang is minutes, not seconds),
never these timings, which a loaded machine stretches. Writes
benchmarks/results/interrupt.json. This is not a test: nothing fails.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "interrupt.json"
RLEDCTL = Path(sys.executable).parent / "rledctl"


def latency(args: list[str], sig: int, after: float) -> tuple[float, int]:
    """(seconds from the signal to the exit, exit code) of ``rledctl args``."""
    proc = subprocess.Popen(
        [str(RLEDCTL), *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    time.sleep(after)
    t0 = time.monotonic()
    proc.send_signal(sig)
    code = proc.wait(timeout=120)
    return time.monotonic() - t0, code


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    paper = str(ROOT / "configs" / "two_link_paper.yaml")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        cases = [
            ("simulate, SIGINT (saves)", signal.SIGINT, 1.5, 3.0, "simulate"),
            ("simulate, SIGTERM (saves)", signal.SIGTERM, 1.5, 3.0, "simulate"),
            ("check, SIGINT (plain stop)", signal.SIGINT, 0.5, 1.0, "check"),
        ]
        for label, sig, after, goal, command in cases:
            times = []
            for k in range(args.repeats):
                if command == "simulate":
                    out = os.path.join(tmp, f"run{k}_{sig}")
                    cmd = ["simulate", paper, "--duration", "200", "--no-figures"]
                    cmd += ["--out", out, "--force"]
                else:
                    cmd = ["check", paper]
                dt, code = latency(cmd, sig, after)
                times.append(dt)
            med, worst = statistics.median(times), max(times)
            rows.append(
                {
                    "case": label,
                    "goal_s": goal,
                    "median_s": med,
                    "worst_s": worst,
                    "median_over_goal": med / goal,
                    "worst_over_goal": worst / goal,
                    "load_average": os.getloadavg()[0],
                }
            )
            print(
                f"{label:32s} median {med:.2f} s, worst {worst:.2f} s "
                f"({med / goal:.2f} / {worst / goal:.2f} × the {goal:g} s goal; "
                f"load {os.getloadavg()[0]:.1f})"
            )
    from rledctl.bench.core import write_record

    write_record(RESULTS, rows)


if __name__ == "__main__":
    main()
