"""The example notebooks run top to bottom without errors (the slow set: CI), import only
the public API (as the README's examples do) and are stored without outputs.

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
EXPECTED = {
    "01_quickstart.ipynb",
    "02_your_robot.ipynb",
    "03_custom_controller.ipynb",
    "05_real_log.ipynb",
}
CELL_TIMEOUT_S = 300


def test_the_example_notebooks_are_there():
    missing = EXPECTED - set(NOTEBOOKS)
    assert not missing, f"missing notebooks in {NOTEBOOKS_DIR}: {', '.join(sorted(missing))}"


@pytest.mark.slow  # each is a whole worked example (10 s runs, a Dask sweep): 3–9 s apiece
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


#: The packages whose ``__all__`` is the public API (docs/architecture.md): what the shipped
#: notebooks and the README may import.
PUBLIC_PACKAGES = ("rledctl", "rledctl.control", "rledctl.viz")


def _code_blocks() -> list[tuple[str, str]]:
    """(where, Python text) of every notebook code cell (a ``%%writefile`` cell: the file it
    writes) and every ```python block of the README."""
    import re

    blocks = []
    for name in NOTEBOOKS:
        nb = json.loads((NOTEBOOKS_DIR / name).read_text(encoding="utf-8"))
        for i, cell in enumerate(nb["cells"]):
            if cell["cell_type"] == "code":
                lines = "".join(cell["source"]).splitlines()
                code = "\n".join(line for line in lines if not line.lstrip().startswith("%"))
                blocks.append((f"{name} cell {i}", code))
    readme = (NOTEBOOKS_DIR.parent / "README.md").read_text(encoding="utf-8")
    for j, match in enumerate(re.finditer(r"```python\n(.*?)```", readme, re.S)):
        blocks.append((f"README.md python block {j}", match.group(1)))
    return blocks


def test_notebooks_and_readme_import_only_the_public_api():
    """Every ``rledctl`` import of the notebooks (and the plugin file notebook 03 writes) and
    of the README's examples names a public package and a name in its ``__all__``."""
    import ast
    import importlib

    public = {m: set(importlib.import_module(m).__all__) for m in PUBLIC_PACKAGES}
    seen, wrong = 0, []
    for where, code in _code_blocks():
        for node in ast.walk(ast.parse(code)):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("rledctl"):
                seen += 1
                for alias in node.names:
                    if node.module not in public or alias.name not in public[node.module]:
                        wrong.append(f"{where}: from {node.module} import {alias.name}")
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("rledctl"):
                        seen += 1
                        if alias.name not in public:
                            wrong.append(f"{where}: import {alias.name}")
    assert seen >= 15, f"only {seen} rledctl imports found: the parser missed the examples"
    assert not wrong, "imports beyond the public API:\n" + "\n".join(wrong)
