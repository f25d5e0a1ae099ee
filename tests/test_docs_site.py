"""The reference site's sources cover the package (issue 33), checked without Sphinx.

``docs/apigen.py`` (run by docs/conf.py at every ``make docs``) writes the API pages from
the source read as text; here every module is imported instead and each name of its
``__all__`` (and the top level's lazily imported ones) must have an autodoc entry on the
page of the module Python says defines it — or, for a value, on its own module's page or
one it links to — so a new public name, module or package the generator misses fails
``make test``. The guides of docs/ must all be pages of the site."""

from __future__ import annotations

import importlib
import importlib.util
import pkgutil
import re
import sys
import types
from pathlib import Path

import pytest

import rledctl

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
ENTRY = re.compile(r"^\.\. auto(class|exception|function|data|module):: (\S+)$", re.M)
LINK = re.compile(r"^   ~(\S+)$", re.M)


def _apigen():
    """docs/apigen.py, imported from its file (docs/ is not a package)."""
    if "apigen" not in sys.modules:
        spec = importlib.util.spec_from_file_location("apigen", DOCS / "apigen.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules["apigen"] = module  # its dataclasses look their module up
        spec.loader.exec_module(module)
    return sys.modules["apigen"]


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """module name → (its documented names, the dotted targets it links to)."""
    out = tmp_path_factory.mktemp("api")
    written = _apigen().write_pages(ROOT / "src" / "rledctl", out)
    assert (out / "index.rst") in written
    pages = {}
    for path in written:
        if path.name == "index.rst":
            continue
        text = path.read_text(encoding="utf-8")
        entries = ENTRY.findall(text)
        modules = [target for kind, target in entries if kind == "module"]
        assert len(modules) == 1, f"{path.name}: one automodule per page"
        names = {target for kind, target in entries if kind != "module"}
        pages[modules[0]] = (names, set(LINK.findall(text)))
    return pages


def _all_modules() -> list[str]:
    names = ["rledctl"]
    for info in pkgutil.walk_packages(rledctl.__path__, "rledctl."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return names


def _documented(pages, dotted: str) -> bool:
    module, _, name = dotted.rpartition(".")
    return module in pages and name in pages[module][0]


def test_every_public_name_has_a_reference_entry(pages):
    modules = _all_modules()
    assert set(pages) == set(modules), "a page per module, and no other"
    missing, checked = [], 0
    for module_name in modules:
        module = importlib.import_module(module_name)
        names = list(getattr(module, "__all__", []))
        if module is rledctl:  # the lazily imported names (its __dir__) are the API too
            names += [
                n
                for n in dir(rledctl)
                if not n.startswith("_")
                and n not in names
                and getattr(getattr(rledctl, n), "__module__", "").startswith("rledctl.")
            ]
        own, links = pages[module_name]
        for name in names:
            checked += 1
            obj = getattr(module, name)
            if isinstance(obj, types.ModuleType):
                ok = obj.__name__ in pages and obj.__name__ in links
            elif isinstance(obj, (type, types.FunctionType)):
                home = f"{obj.__module__}.{obj.__qualname__}"  # where Python says it is defined
                ok = _documented(pages, home) and (obj.__module__ == module_name or home in links)
            else:  # a value: documented here, or linked to a module documenting this object
                ok = name in own or any(
                    _documented(pages, target)
                    and getattr(importlib.import_module(target.rpartition(".")[0]), name, None)
                    is obj
                    for target in links
                    if target.rpartition(".")[2] == name
                )
            if not ok:
                missing.append(f"{module_name}.{name}")
    assert not missing, f"public names without a reference entry: {missing}"
    assert checked > 500  # every module's __all__ was read


def test_a_name_added_to_all_without_a_definition_fails_the_generator(tmp_path):
    """The generator refuses what it cannot place (the build would document nothing)."""
    src = tmp_path / "rledctl"
    src.mkdir()
    (src / "__init__.py").write_text('"""Top."""\n__all__ = ["ghost"]\n')
    with pytest.raises(ValueError, match="'ghost' of __all__ is neither defined nor imported"):
        _apigen().write_pages(src, tmp_path / "api")


def test_every_guide_is_a_page_of_the_site():
    index = (DOCS / "index.md").read_text(encoding="utf-8")
    toctrees = "\n".join(re.findall(r"```\{toctree\}(.*?)```", index, re.S))
    listed = {line.strip() for line in toctrees.splitlines()}
    guides = {p.stem for p in DOCS.glob("*.md")} - {"index"}
    assert guides - listed == set(), "docs/*.md missing from index.md's toctrees"
    assert "api/index" in listed
