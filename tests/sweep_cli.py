"""Test helper: a grid sweep over Kp through ``rledctl sweep`` in this process."""

from __future__ import annotations

import json
from pathlib import Path

from rledctl.cli.main import main


def kp_sweep(sweep: Path, base, duration: float, backend: str, kp, out: Path, capsys) -> list:
    """Write ``sweep`` (a grid over ``controller.gains.Kp`` of ``base``), run ``rledctl
    sweep SWEEP --out OUT --workers 1 --json``, check it exits 0 with every point ok, and
    return the rows of ``OUT/runs.jsonl``."""
    sweep.write_text(
        f"name: s\nbase: {base}\nsampling: grid\nduration: {duration}\nbackend: {backend}\n"
        f"axes:\n  controller.gains.Kp: {list(kp)}\n"
    )
    code = main(["sweep", str(sweep), "--out", str(out), "--workers", "1", "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert code == 0 and summary["status"]["ok"] == len(kp), summary
    return [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
