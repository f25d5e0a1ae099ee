"""What README.md and docs/ say, checked (issue 31): every ```python block of README.md and
docs/*.md is executed (a page's blocks in order, in one namespace, in an empty directory whose
``configs/`` and ``robots/`` are the repository's), and the claims of docs/architecture.md
about imports are measured.

A block may say how it is run with an HTML comment on the line before it (invisible on the
rendered page): ``<!-- doc-test: slow -->`` (it runs only in the slow set, where the page's
blocks all run in order; the fast set runs the others, which must not need its names) or
``<!-- doc-test: skip: <reason> -->`` (never run; the reason is required).
docs/custom_laws.md is run whole, with its files and shell blocks, by
tests/test_custom_laws_page.py.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
OWN_TEST = {"custom_laws.md"}  # tests/test_custom_laws_page.py

_BLOCK = re.compile(
    r"(?:^<!-- doc-test: (?P<mode>slow|skip: [^>]+?) -->\n)?^```python\n(?P<code>.*?)^```$",
    re.S | re.M,
)


def _blocks(page: Path) -> list[tuple[int, str, str]]:
    """(line, mode, code) of every python block of ``page``: mode "fast", "slow" or
    "skip: <reason>"."""
    text = page.read_text()
    return [
        (text[: m.start("code")].count("\n"), m.group("mode") or "fast", m.group("code"))
        for m in _BLOCK.finditer(text)
    ]


def _pages() -> list:
    """(page, which blocks) parameters: "fast" runs the page's fast blocks (a fast block must
    not need a slow block's names), "all" (in the slow set) every block in order."""
    params = []
    for page in PAGES:
        if page.name in OWN_TEST:
            continue
        modes = {mode for _, mode, _ in _blocks(page)}
        name = page.relative_to(ROOT).as_posix()
        if "fast" in modes:
            params.append(pytest.param(page, "fast", id=f"{name}-fast"))
        if "slow" in modes:
            params.append(pytest.param(page, "all", id=f"{name}-all", marks=pytest.mark.slow))
    return params


def test_every_page_with_python_blocks_is_found():
    names = {p.values[0].name for p in _pages()}
    assert {"README.md", "animation.md", "export.md", "identification.md"} <= names, names
    for page in PAGES:
        text = page.read_text()
        assert text.count("```python\n") == len(_blocks(page)), page  # no block missed


@pytest.mark.parametrize(("page", "which"), _pages())
def test_the_python_blocks_of_the_page_run(page, which, tmp_path, monkeypatch):
    """The page's blocks in order, as a reader pastes them."""
    for name in ("configs", "robots"):
        (tmp_path / name).symlink_to(ROOT / name)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__doc_block__"}
    ran = 0
    for line, mode, code in _blocks(page):
        if mode.startswith("skip: ") or (which == "fast" and mode != "fast"):
            continue
        try:
            exec(compile(code, f"{page.name}:{line}", "exec"), namespace)
        except Exception as exc:
            raise AssertionError(f"{page.name} line {line}: {type(exc).__name__}: {exc}") from exc
        ran += 1
    assert ran, f"{page.name}: no block ran"


def test_skipped_blocks_give_a_reason():
    for page in PAGES:
        for line, mode, _ in _blocks(page):
            if mode.startswith("skip: "):
                assert len(mode) > len("skip: ") + 10, f"{page.name}:{line}: say why"


def test_rledctl_help_loads_no_numerics():
    """docs/architecture.md: "`rledctl --help` loads no numerics" (issue 31: NumPy came in
    through cli/common.py → formats.py). In a fresh interpreter, the full parser of every
    subcommand (what ``rledctl --help`` builds) imports none of the numerical packages."""
    code = (
        "import sys\n"
        "from rledctl.cli.main import build_parser\n"
        "build_parser().format_help()\n"
        "heavy = ('numpy', 'scipy', 'casadi', 'pinocchio', 'yaml', 'pydantic', 'rich')\n"
        "print(','.join(m for m in heavy if m in sys.modules))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"rledctl --help imported {out.stdout.strip()}"


def test_the_regressor_help_states_the_check_tolerance(capsys):
    """cli/regressor.py writes the tolerance in its help without importing it (above)."""
    from rledctl.cli.main import main
    from rledctl.symbolic.validation import CHECK_TOL

    assert main(["regressor", "--help"]) == 0
    assert f"(tolerance {CHECK_TOL:g})" in " ".join(capsys.readouterr().out.split())
