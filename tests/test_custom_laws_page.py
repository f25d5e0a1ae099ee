"""docs/custom_laws.md, run as a newcomer would: its files written into an empty directory,
its Python blocks executed in order (fast), its shell blocks run as commands (slow: a
2-worker sweep, an export built and verified, a benchmark), and what they produce checked —
the law's name and parameter texts in the export, no text of the redesign for it, the sweep's
rows, the benchmark's row.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

PAGE = Path(__file__).resolve().parents[1] / "docs" / "custom_laws.md"
SRC = Path(__file__).resolve().parents[1] / "src"

_BLOCK = re.compile(r"^```(\w+)(?: file=(\S+))?\n(.*?)^```$", re.S | re.M)


def _blocks() -> list[tuple[str, str | None, str]]:
    """(language, file or None, text) of every fenced block of the page, in order."""
    return [(m.group(1), m.group(2), m.group(3)) for m in _BLOCK.finditer(PAGE.read_text())]


def _write_files(root: Path) -> list[str]:
    written = []
    for _lang, name, text in _blocks():
        if name:
            path = root / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            written.append(name)
    return written


def test_the_page_has_the_files_and_commands_it_promises():
    blocks = _blocks()
    files = {name for _lang, name, _text in blocks if name}
    assert {
        "cascade/filters.py",
        "cascade/laws.py",
        "cascade/two_link_actuators.yaml",
        "cascade/cascade.yaml",
        "cascade/gains_sweep.yaml",
    } <= files
    commands = [t.split()[1] for lang, name, t in blocks if lang == "sh"]
    assert commands == ["simulate", "sweep", "export", "bench"], commands
    laws = next(t for _lang, name, t in blocks if name == "cascade/laws.py")
    assert "from .filters import" in laws and "ctx.gravity" in laws
    assert 'inputs = ("q", "I")' in laws


def test_the_pages_python_runs_the_law_on_both_backends(tmp_path, monkeypatch):
    """The Python blocks, in order, in one namespace (each asserts what it shows)."""
    monkeypatch.chdir(tmp_path)
    _write_files(tmp_path)
    namespace: dict = {"__name__": "custom_laws_page"}
    python = [t for lang, name, t in _blocks() if lang == "python" and not name]
    assert len(python) >= 3
    for i, text in enumerate(python):
        code = compile(text, f"{PAGE.name}: python block {i + 1}", "exec")
        exec(code, namespace)  # noqa: S102 - the page's own code
    law, compiled = namespace["law"], namespace["compiled"]
    assert law.name == "cascade_pd" and tuple(law.inputs) == ("q", "I")
    assert compiled.info["controller"] == "cascade_pd" and compiled.info["compiled_code"]
    docs = law.parameter_docs()
    assert docs["Kp"] == "position gain per joint [N·m/rad]" and set(docs) == set(law.parameters())


def _run(command: str, cwd: Path) -> subprocess.CompletedProcess:
    argv = shlex.split(command)
    assert argv[0] == "rledctl"
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]),
    }
    return subprocess.run(
        [sys.executable, "-m", "rledctl.cli.main", *argv[1:]],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )


@pytest.mark.slow
def test_the_pages_commands_simulate_sweep_export_and_bench_the_law(tmp_path):
    _write_files(tmp_path)
    outputs = {}
    for lang, _name, text in _blocks():
        if lang != "sh":
            continue
        proc = _run(text.strip(), tmp_path)
        sub = text.split()[1]
        assert proc.returncode == 0, (
            f"{text.strip()}: exit {proc.returncode}\n{proc.stderr[-3000:]}"
        )
        outputs[sub] = proc.stdout
    # simulate: the law's run prints no α̂/δ̂ verdict and a real wall time
    sim = outputs["simulate"]
    assert "cascade_two_link" in sim and "α̂" not in sim and "δ̂" not in sim, sim
    assert "wall 0.0 s" not in sim and re.search(r"wall \d", sim), sim
    # sweep: four points of the law, all ok, on two workers
    runs = [json.loads(x) for x in (tmp_path / "out/sweep/runs.jsonl").read_text().splitlines()]
    assert len(runs) == 4 and {r["controller"] for r in runs} == {"cascade_pd"}
    assert {r["status"] for r in runs} == {"ok"}, runs
    for r in runs:
        own, shared = r.get("wall_time_s"), r.get("ensemble_wall_time_s")
        assert (own is None) != (shared is None), r
    # export: named after the scenario, the law's name and texts, verified
    out = tmp_path / "out/cascade_c"
    readme = (out / "README.md").read_text()
    header = (out / "cascade_two_link_controller.h").read_text()
    assert readme.startswith("# `cascade_two_link`: the exported 'cascade_pd' controller")
    assert "Velocity-free cascade: PD + G(q) torque" in readme
    assert "| `Kp` | 0 | 2 | 400, 400 | position gain per joint [N·m/rad] |" in readme
    assert "nominal armature resistance per joint [Ohm] |" in readme
    for text in (readme, header):
        for redesign in ("eq. (17)", "w̄", "w_bar", "gamma", "α̂(0)", ", )", "undocumented"):
            assert redesign not in text, redesign
    assert "Verified by `rledctl export --verify`" in readme
    manifest = json.loads((out / "cascade_two_link_controller.json").read_text())
    assert manifest["law"] == "cascade_pd" and manifest["law_class"] == "CascadePD"
    # bench: one row, the law against the redesign
    bench = outputs["bench"]
    assert "law_vs_redesign" in bench and "'cascade_pd' / the redesign" in bench, bench
