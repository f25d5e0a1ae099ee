"""The example notebooks run top to bottom without errors, and are stored without outputs.

Each notebook is executed with nbclient in a fresh ``python3`` kernel (ipykernel of this
environment), with the notebooks directory as working directory and ``MPLBACKEND=Agg``.
The executed copy stays in memory: the files on disk keep no outputs.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest

NOTEBOOKS_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(p.name for p in NOTEBOOKS_DIR.glob("*.ipynb"))
EXPECTED = {"01_quickstart.ipynb", "02_your_robot.ipynb", "03_custom_controller.ipynb"}
CELL_TIMEOUT_S = 300


def test_the_example_notebooks_are_there():
    missing = EXPECTED - set(NOTEBOOKS)
    assert not missing, f"missing notebooks in {NOTEBOOKS_DIR}: {', '.join(sorted(missing))}"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs_top_to_bottom(name, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    from nbclient.exceptions import CellExecutionError

    monkeypatch.setenv("MPLBACKEND", "Agg")  # the kernel inherits the environment
    monkeypatch.setenv("JUPYTER_PLATFORM_DIRS", "1")  # silence jupyter_core's path notice
    nb = nbformat.read(NOTEBOOKS_DIR / name, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        timeout=CELL_TIMEOUT_S,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOKS_DIR)}},
    )
    start = time.perf_counter()
    try:
        client.execute()
    except CellExecutionError as exc:
        pytest.fail(f"{name}: a cell raised an error:\n{exc}")
    elapsed = time.perf_counter() - start
    errors = [
        (i, out.get("ename"))
        for i, cell in enumerate(nb.cells)
        if cell.cell_type == "code"
        for out in cell.get("outputs", [])
        if out.get("output_type") == "error"
    ]
    assert not errors, f"{name}: error outputs in cells {errors}"
    print(f"{name}: executed in {elapsed:.1f} s")


def _stored_versions(name: str) -> list[tuple[str, str]]:
    """(where, JSON text) of the notebook: the working tree, and git's index if tracked."""
    path = NOTEBOOKS_DIR / name
    versions = [("working tree", path.read_text(encoding="utf-8"))]
    rel = path.relative_to(NOTEBOOKS_DIR.parent).as_posix()
    try:
        shown = subprocess.run(
            ["git", "show", f":{rel}"],
            cwd=NOTEBOOKS_DIR.parent,
            capture_output=True,
            text=True,
            check=False,
        )
    except OSError:  # no git
        return versions
    if shown.returncode == 0:
        versions.append(("git index", shown.stdout))
    return versions


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_is_stored_without_outputs(name):
    for where, text in _stored_versions(name):
        nb = json.loads(text)
        assert nb["metadata"].get("kernelspec", {}).get("name") == "python3", (
            f"{name} ({where}): kernelspec must be python3"
        )
        for i, cell in enumerate(nb["cells"]):
            if cell["cell_type"] != "code":
                continue
            assert cell.get("outputs") == [], (
                f"{name} ({where}): cell {i} has outputs; strip them before committing"
            )
            assert cell.get("execution_count") is None, (
                f"{name} ({where}): cell {i} has execution_count {cell['execution_count']}"
            )
