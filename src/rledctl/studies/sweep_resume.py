"""What a sweep's rerun skips: the resume key of a point (its resolved scenario, the
backend, rledctl's version and the content of every file it reads:
:meth:`~rledctl.sim.scenario.Scenario.inputs`), the stored runs of ``runs.jsonl`` and why a
point runs again."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from rledctl.sim.scenario import Scenario

__all__ = [
    "end_with_newline",
    "rerun_reasons",
    "identity",
    "read_runs",
]


def end_with_newline(path: Path) -> None:
    if path.is_file() and path.stat().st_size:
        with open(path, "rb+") as fh:
            fh.seek(-1, os.SEEK_END)
            if fh.read(1) != b"\n":
                fh.write(b"\n")


def rerun_reasons(keyed: list, done: dict[str, dict]) -> dict[str, int]:
    """Why points finished before are run again: reason → count.

    A stored row of the same point (identity) under another key had other inputs: the
    files whose hash changed (or rledctl's version) are the reason; a row stored before
    inputs were hashed (its key is the identity) counts as such.
    """
    latest: dict[str, dict] = {}
    for row in done.values():
        if "_point" in row and row.get("status") != "error":
            latest[row["_point"]] = row
    reasons: dict[str, int] = {}
    for key, ident, inputs in keyed:
        if key in done:
            continue
        old = latest.get(ident)
        if old is not None:
            before = old.get("_inputs") or {}
            changed = sorted(n for n in {*before, *inputs} if before.get(n) != inputs.get(n))
            names = [
                f"rledctl {before.get(n)} → {inputs.get(n)}" if n == "rledctl" else Path(n).name
                for n in changed
            ]
            reason = "changed: " + ", ".join(names) if names else "inputs changed"
        elif ident in done and done[ident].get("status") != "error":
            reason = "stored before input files were hashed"
        else:
            continue
        reasons[reason] = reasons.get(reason, 0) + 1
    return reasons


def identity(scenario: Scenario, backend: str) -> str:
    spec = scenario.spec.model_dump(mode="json")
    blob = json.dumps({"scenario": spec, "backend": backend}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def read_runs(path: Path) -> dict[str, dict]:
    """key → row of runs.jsonl (a line cut by an interrupted write is ignored)."""
    rows: dict[str, dict] = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(row, dict) and "key" in row and "status" in row:
                rows[row["key"]] = row
    return rows
