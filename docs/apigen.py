"""The API pages of the reference site, generated from the source (``docs/conf.py`` runs it).

One page per module of ``src/rledctl`` (``docs/api/<module>.rst``, git-ignored): its
docstring (``automodule``), then one autodoc entry per public name whose home it is — the
names of its ``__all__`` defined there, and any name another module's ``__all__`` (or the
top level's lazy ``_API``) re-exports from it — and a table linking the names it re-exports
to their home pages. A package's page lists its modules. The modules are read with
:mod:`ast`, not imported (a fraction of a second); ``tests/test_docs_site.py`` runs this
without Sphinx and checks the pages against every imported module's ``__all__``.

Usage (what conf.py does)::

    write_pages(Path("src/rledctl"), Path("docs/api"))
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from pathlib import Path

#: The order of the subpackages on their parent's page (the layers, bottom up).
PACKAGE_ORDER = (
    "rledctl",
    "rledctl.model",
    "rledctl.symbolic",
    "rledctl.control",
    "rledctl.sim",
    "rledctl.logs",
    "rledctl.studies",
    "rledctl.viz",
    "rledctl.export",
    "rledctl.bench",
    "rledctl.cli",
)

_EXCEPTION_BASES = ("Error", "Exception", "Warning")


@dataclass
class Definition:
    """A name bound at a module's top level: its kind (``class``, ``exception``,
    ``function``, ``data``), source line, and for data whether its value is a literal."""

    kind: str
    line: int
    literal: bool = False


@dataclass
class ModuleInfo:
    """What the generator needs of one module, read from its source.

    Attributes:
        name: the dotted module name (``rledctl.sim.run``).
        is_package: the module is a package's ``__init__.py``.
        all: its ``__all__`` after the last top-level assignment or ``+=`` (None: none).
        defined: top-level names bound by ``def``/``class``/assignment → their definition.
        imported: top-level ``from M import X as Y`` (and the top level's ``_API``):
            Y → (M, X).
        lazy: the names of the top level's ``_API`` (imported when first used, PEP 562).
    """

    name: str
    is_package: bool
    all: list[str] | None = None
    defined: dict[str, Definition] = field(default_factory=dict)
    imported: dict[str, tuple[str, str]] = field(default_factory=dict)
    lazy: list[str] = field(default_factory=list)


def _literal_strings(node: ast.AST) -> list[str]:
    value = ast.literal_eval(node)
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise ValueError("__all__ must be a literal list of strings")
    return list(value)


def _top_level(body: list[ast.stmt]):
    """The statements run at import: the body, and the branches of top-level if/try
    (but not ``if TYPE_CHECKING:``, which only static analysers see)."""
    for node in body:
        if isinstance(node, ast.If):
            test = node.test
            if isinstance(test, ast.Name) and test.id == "TYPE_CHECKING":
                continue
            yield from _top_level(node.body)
            yield from _top_level(node.orelse)
        elif isinstance(node, ast.Try):
            yield from _top_level(node.body)
            for handler in node.handlers:
                yield from _top_level(handler.body)
            yield from _top_level(node.orelse)
            yield from _top_level(node.finalbody)
        else:
            yield node


def _resolve_relative(module: str, is_package: bool, level: int, target: str | None) -> str:
    parts = module.split(".")
    if not is_package:
        parts = parts[:-1]
    if level > 1:
        parts = parts[: len(parts) - (level - 1)]
    return ".".join([*parts, target] if target else parts)


def read_module(path: Path, name: str) -> ModuleInfo:
    """The :class:`ModuleInfo` of the module ``name`` whose source is ``path``."""
    info = ModuleInfo(name, path.name == "__init__.py")
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    for node in _top_level(tree.body):
        if isinstance(node, ast.ClassDef):
            bases = [ast.unparse(b).rsplit(".", 1)[-1] for b in node.bases]
            exc = any(
                b.endswith(_EXCEPTION_BASES)
                or (b in info.defined and info.defined[b].kind == "exception")
                for b in bases
            )
            info.defined[node.name] = Definition("exception" if exc else "class", node.lineno)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            info.defined[node.name] = Definition("function", node.lineno)
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            targets = [
                t
                for target in targets
                for t in (target.elts if isinstance(target, ast.Tuple) else [target])
            ]
            for target in targets:
                if not isinstance(target, ast.Name) or node.value is None:
                    continue
                if target.id == "__all__":
                    names = _literal_strings(node.value)
                    if isinstance(node, ast.AugAssign):
                        info.all = [*(info.all or []), *names]
                    else:
                        info.all = names
                elif target.id == "_API" and name == "rledctl":
                    api = ast.literal_eval(node.value)
                    info.lazy = list(api)
                    info.imported.update({k: (v, k) for k, v in api.items()})
                elif not isinstance(node, ast.AugAssign):
                    info.defined[target.id] = Definition(
                        "data", node.lineno, isinstance(node.value, ast.Constant)
                    )
        elif isinstance(node, ast.ImportFrom):
            source = node.module or ""
            if node.level:
                source = _resolve_relative(name, info.is_package, node.level, node.module)
            for alias in node.names:
                info.imported[alias.asname or alias.name] = (source, alias.name)
    return info


def read_package(src: Path) -> dict[str, ModuleInfo]:
    """Every module of the package whose directory is ``src`` (``src/rledctl``), by name."""
    modules = {}
    root = src.name
    for path in sorted(src.rglob("*.py")):
        rel = path.relative_to(src.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if any(p.startswith("_") for p in parts[1:]):
            continue
        name = ".".join(parts)
        assert name.split(".")[0] == root
        modules[name] = read_module(path, name)
    return modules


def home(modules: dict[str, ModuleInfo], module: str, name: str) -> tuple[str, str]:
    """Where ``module.name`` is defined: (home module, name there), following the
    ``from ... import`` chain within the package; a name imported from outside the package
    (or not found) has its home in the last package module of the chain.

    Raises:
        ValueError: ``name`` is neither defined in nor imported into ``module``.
    """
    seen = set()
    while (module, name) not in seen:
        seen.add((module, name))
        info = modules[module]
        if name in info.defined:
            return module, name
        if f"{module}.{name}" in modules:  # a submodule named in __all__
            return f"{module}.{name}", ""
        if name not in info.imported:
            raise ValueError(f"{module}: '{name}' of __all__ is neither defined nor imported")
        source, original = info.imported[name]
        if f"{source}.{original}" in modules:
            return f"{source}.{original}", ""
        if source not in modules:  # from outside the package: documented where it is named
            return module, name
        module, name = source, original
    raise ValueError(f"{module}: an import cycle for '{name}'")


@dataclass
class Page:
    """One module's API page: its own entries (name → definition) and its re-exports
    (name → the home's dotted target)."""

    module: str
    entries: dict[str, Definition] = field(default_factory=dict)
    reexports: dict[str, str] = field(default_factory=dict)
    children: list[str] = field(default_factory=list)


def plan_pages(modules: dict[str, ModuleInfo]) -> dict[str, Page]:
    """The pages of ``modules``: each module's entries are the public names whose home it
    is; each ``__all__`` name that lives elsewhere is a re-export linking to its home."""
    pages = {name: Page(name) for name in modules}
    for name, info in modules.items():
        names = list(info.all or [])
        names += [n for n in info.lazy if n not in names]
        for public in names:
            where, original = home(modules, name, public)
            if not original:  # a module
                pages[name].reexports[public] = where
                continue
            info_home = modules[where]
            definition = info_home.defined.get(original)
            if definition is None:  # imported from outside the package
                definition = Definition("data", 0)
            pages[where].entries[original] = definition
            if where != name:
                pages[name].reexports[public] = f"{where}.{original}"
    for name in modules:
        parent = name.rpartition(".")[0]
        if parent in pages:
            pages[parent].children.append(name)
    for page in pages.values():
        page.children.sort(key=lambda child: _child_order(child, pages))
    return pages


def _title(text: str, underline: str = "=") -> str:
    return f"{text}\n{underline * len(text)}\n"


def _entry(name: str, definition: Definition) -> str:
    if definition.kind in ("class", "exception"):
        directive = "autoclass" if definition.kind == "class" else "autoexception"
        return f".. {directive}:: {name}\n   :members:\n   :show-inheritance:\n"
    if definition.kind == "function":
        return f".. autofunction:: {name}\n"
    return f".. autodata:: {name}\n" + ("" if definition.literal else "   :no-value:\n")


def render(page: Page) -> str:
    """The reStructuredText of one page."""
    out = [_title(f"``{page.module}``"), f".. automodule:: {page.module}\n"]
    entries = sorted(page.entries.items(), key=lambda kv: kv[1].line)
    for name, definition in entries:
        out.append(_entry(name, definition))
    if page.reexports:
        what = "Names defined elsewhere, importable from here"
        if page.module.count(".") == 0:
            what = f"The top-level API (``from {page.module} import ...``)"
        out.append(_title(what, "-"))
        rows = "".join(f"   ~{target}\n" for target in page.reexports.values())
        out.append(f".. currentmodule:: None\n\n.. autosummary::\n\n{rows}")
    if page.children:
        out.append(_title("Modules", "-"))
        rows = "".join(f"   {child}\n" for child in page.children)
        out.append(f".. toctree::\n   :maxdepth: 1\n\n{rows}")
    return "\n".join(out)


def _child_order(child: str, pages: dict[str, Page]) -> tuple:
    package = bool(pages[child].children)
    rank = PACKAGE_ORDER.index(child) if child in PACKAGE_ORDER else len(PACKAGE_ORDER)
    return (package, rank, child)


def render_index(pages: dict[str, Page]) -> str:
    """The API index: the top-level package, whose page lists the rest."""
    return "\n".join(
        [
            _title("API reference"),
            "Every public name of the package: each module's ``__all__`` (and the top "
            "level's\nlazily imported names), documented where it is defined, with a link "
            "from every\nmodule that re-exports it. The pages are generated from the source "
            "by\n``docs/apigen.py``; ``tests/test_docs_site.py`` checks that none is missing.\n",
            ".. toctree::\n   :maxdepth: 2\n\n   rledctl\n",
        ]
    )


def write_pages(src: Path, out: Path) -> list[Path]:
    """Write the API pages of the package at ``src`` into ``out`` (``index.rst`` and one
    ``<module>.rst`` per module), rewriting only the files whose text changed and removing
    pages of modules that no longer exist. Returns the pages' paths."""
    pages = plan_pages(read_package(src))
    out.mkdir(parents=True, exist_ok=True)
    texts = {out / "index.rst": render_index(pages)}
    texts.update({out / f"{name}.rst": render(page) for name, page in pages.items()})
    for path, text in texts.items():
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
    for stale in set(out.glob("*.rst")) - set(texts):
        stale.unlink()
    return sorted(texts)
