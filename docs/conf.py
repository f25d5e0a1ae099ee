"""Sphinx configuration of rledctl's reference site: ``make docs`` → docs/_build/html.

The guides are the Markdown pages of docs/ (MyST); the API pages are generated from the
source by :mod:`apigen` (docs/apigen.py) into docs/api/ (git-ignored) each build, and
filled by autodoc from the docstrings (Google style, read by napoleon). The modules are
imported for real (Pinocchio, CasADi, ... are installed): nothing is mocked.
"""

from __future__ import annotations

import importlib.metadata
import inspect
import re
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import apigen  # noqa: E402

apigen.write_pages(ROOT / "src" / "rledctl", HERE / "api")

project = "rledctl"
author = "the rledctl authors"
copyright = "the rledctl authors (BSD-3-Clause)"
release = version = importlib.metadata.version("rledctl")

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "**/.ipynb_checkpoints"]

# autodoc: members in source order, signatures with their annotations as written
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
autosummary_generate = False  # the tables link to the entries apigen writes; no stubs
# the objects are not entries of the site's table of contents (furo copies that tree into
# every page's navigation: with ~600 objects it was half of the build's time)
toc_object_entries = False
# napoleon: the docstrings are Google style (Args/Returns/Raises/Attributes); instance
# attributes as fields of their class, so that a dataclass's documented fields are not
# described twice
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True

# MyST: the guides' headings are link targets (architecture.md#caches)
myst_heading_anchors = 3

html_theme = "furo"
html_title = "rledctl"


# ------------------------------------------------------------------ docstrings as written
# The docstrings are written to be read as plain text too (``help()``, an editor): they
# write |x| for a magnitude and ‖x‖ for a norm, and "formula: meaning" on the first line of
# a property. Hooks around napoleon's (priority 500) keep them as written.

_MARKUP = re.compile(r"``|`|\|")


def _escape_bars(lines: list[str]) -> None:
    """``|x|`` is reST's substitution syntax: escape every bar outside inline literals,
    interpreted text and literal blocks (``::`` and doctest lines), in place."""
    block_indent = None  # the indent of the paragraph that opened a literal block
    in_literal = in_role = False
    for k, line in enumerate(lines):
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        if block_indent is not None:
            if not stripped or indent > block_indent:
                continue
            block_indent = None
        if stripped.startswith(">>>"):
            continue
        out, pos = [], 0
        for m in _MARKUP.finditer(line):
            out.append(line[pos : m.start()])
            token = m.group()
            if token == "``" and not in_role:
                in_literal = not in_literal
            elif token == "`" and not in_literal:
                in_role = not in_role
            elif token == "|" and not (in_literal or in_role):
                token = "\\|"
            out.append(token)
            pos = m.end()
        out.append(line[pos:])
        lines[k] = "".join(out)
        if stripped.endswith("::") and not (in_literal or in_role):
            block_indent = indent
        if not stripped:  # inline markup does not cross paragraphs
            in_literal = in_role = False


_AS_WRITTEN: dict[tuple[str, str], list[str]] = {}


def _process_docstring(app, what, name, obj, options, lines) -> None:
    # a data value without a docstring of its own shows its type's (dict's, float's): none
    if what in ("data", "attribute") and lines:
        type_doc = inspect.getdoc(type(obj)) or ""
        if type_doc and "\n".join(lines).strip() == type_doc.strip():
            lines[:] = []
    _escape_bars(lines)
    if what in ("attribute", "data", "property"):
        _AS_WRITTEN[what, name] = list(lines)


_IVARS = re.compile(r"^(\s*):ivar ([\w]+(?:, [\w]+)+): (.*)$")


def _after_napoleon(app, what, name, obj, options, lines) -> None:
    # napoleon reads the first line of a property's or a value's docstring as "type:
    # description" (its only change to those); here that line is "formula (shape) [unit]:
    # meaning", so the docstring is put back as it was written
    if (what, name) in _AS_WRITTEN:
        lines[:] = _AS_WRITTEN.pop((what, name))
        return
    # "Attributes:" entries of several names ("q_lower, q_upper: ...") are one field per
    # name, as napoleon does for "Args:" (reST would read the first name as a type)
    out, k = [], 0
    while k < len(lines):
        m = _IVARS.match(lines[k])
        if not m:
            out.append(lines[k])
            k += 1
            continue
        indent, names, first = m.groups()
        rest, k = [], k + 1
        while k < len(lines) and lines[k].startswith(indent + " ") and lines[k].strip():
            rest.append(lines[k])
            k += 1
        for one in names.split(", "):
            out += [f"{indent}:ivar {one}: {first}", *rest]
    lines[:] = out


def _skip_member(app, what, name, obj, skip, options):
    # a class member that is another library's routine (``zeros = staticmethod(ca.SX.zeros)``)
    # is that library's to document
    if what in ("class", "exception") and inspect.isroutine(obj):
        module = getattr(obj, "__module__", None) or ""
        if not module.startswith("rledctl"):
            return True
    return None


def setup(app):
    app.connect("autodoc-process-docstring", _process_docstring, priority=400)
    app.connect("autodoc-process-docstring", _after_napoleon, priority=600)
    app.connect("autodoc-skip-member", _skip_member)
