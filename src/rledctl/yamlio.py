"""YAML reading for every rledctl file: bounded, alias-safe, strict, with one-line errors.

The one reader of scenario, actuator, sweep, controller and trajectory files. On top of
PyYAML's safe loader (libyaml when available) it refuses, each with one
:class:`~rledctl.errors.ConfigError` line naming the file:

- a file larger than :data:`MAX_BYTES` (checked before reading, so a huge file is refused
  at once);
- a file that is not UTF-8 text;
- a mapping with the same key twice (named, with both lines): PyYAML silently keeps the last;
- aliases that expand the document by more than :data:`MAX_ALIAS_NODES` nodes (the
  "billion laughs": a few hundred bytes of nested anchors that expand to 10⁹ values) and
  recursive aliases (``&a [*a]``): the node graph is measured before anything is built;
- nesting deeper than libyaml's limit (1000 levels) or Python's recursion limit.

Error messages quote values through :func:`excerpt`, at most :data:`EXCERPT_CHARS`
characters. This module imports only :mod:`yaml` and :mod:`rledctl.errors` (a base layer).
"""

from __future__ import annotations

import reprlib
from pathlib import Path
from typing import Any

import yaml

from rledctl.errors import ConfigError

__all__ = ["EXCERPT_CHARS", "MAX_ALIAS_NODES", "MAX_BYTES", "excerpt", "loads", "read_yaml"]

#: Largest YAML file read [bytes]: 1 MB (scenario, actuator, sweep files are a few kB).
MAX_BYTES = 1_000_000

#: Nodes aliases may add to a document beyond the ones written in it.
MAX_ALIAS_NODES = 100_000

#: Longest quotation of a value in an error message [characters].
EXCERPT_CHARS = 60

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 2, 4, 4, 4
_REPR.maxset = _REPR.maxfrozenset = 4
_REPR.maxstring = _REPR.maxother = EXCERPT_CHARS
_REPR.maxlong = 40

_Base = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def excerpt(value: Any, limit: int = EXCERPT_CHARS) -> str:
    """A short ``repr`` of ``value`` for an error message: at most ``limit`` characters.

    Nested and long containers are abbreviated with ``...`` (never walked in full), so
    quoting a huge or recursive value is cheap.
    """
    text = _REPR.repr(value)
    return text if len(text) <= limit else text[: max(limit - 3, 1)] + "..."


def read_yaml(path: str | Path, what: str = "file", max_bytes: int = MAX_BYTES) -> Any:
    """The content of the YAML file ``path`` (None for an empty document).

    Args:
        path: the file.
        what: how the file is named in the "not found" message (``"scenario file"``).
        max_bytes: the largest size accepted.

    Raises:
        ConfigError: one line starting with the path: ``<what> not found``, ``not a file``,
            too large, cannot read, not UTF-8, malformed YAML at line N, duplicate key,
            alias expansion beyond the limit, recursive alias, nesting too deep.
    """
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"{path}: {what} not found")
    if not p.is_file():
        raise ConfigError(f"{path}: not a file ({what} expected)")
    try:
        size = p.stat().st_size
        if size > max_bytes:
            raise ConfigError(
                f"{path}: {_size(size)} is too large for a {what} (limit {_size(max_bytes)})"
            )
        with p.open("rb") as fh:
            raw = fh.read(max_bytes + 1)  # a file growing meanwhile is still bounded
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(raw) > max_bytes:
        raise ConfigError(f"{path}: larger than {_size(max_bytes)}: too large for a {what}")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        bad = raw[exc.start : exc.start + 1].hex()
        raise ConfigError(
            f"{path}: not UTF-8 text (byte 0x{bad} at offset {exc.start}); save it as UTF-8"
        ) from None
    return loads(text, str(path))


def loads(text: str, source: str = "<yaml>") -> Any:
    """Parse the YAML document ``text`` with the checks of :func:`read_yaml`.

    ``source`` names the document in the error messages. Raises :class:`ConfigError`.
    """
    loader = _Loader(text)
    loader.source = source
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_expansion(node, source)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: {_describe(exc)}") from None
    except RecursionError:
        raise ConfigError(f"{source}: malformed YAML: nested too deeply") from None
    finally:
        loader.dispose()


# --------------------------------------------------------------------------- helpers


class _Loader(_Base):  # type: ignore[misc, valid-type]
    """The safe loader with a key written twice in one mapping as an error."""

    source = "<yaml>"

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue  # '<<: *base' then overriding keys is the point of a merge
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:
                    continue  # an unhashable key: SafeConstructor reports it
                line = key_node.start_mark.line + 1
                if first is not None:
                    raise ConfigError(
                        f"{self.source}: line {line}: duplicate key {excerpt(key)} "
                        f"(first at line {first}): a key may appear once per mapping"
                    )
                seen[key] = line
        return super().construct_mapping(node, deep=deep)


def _check_expansion(root: yaml.Node, source: str) -> None:
    """Refuse recursive aliases and aliases adding more than MAX_ALIAS_NODES nodes.

    One iterative pass over the node graph: each distinct node's expanded size is computed
    once (so a billion laughs costs as much as its few dozen distinct nodes).
    """
    size: dict[int, int] = {}
    on_path: set[int] = set()
    distinct = 0
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        nid = id(node)
        if children_done:
            on_path.discard(nid)
            total = 1 + sum(size[id(c)] for c in _children(node))
            size[nid] = total
            if total > distinct + MAX_ALIAS_NODES:
                line = node.start_mark.line + 1
                raise ConfigError(
                    f"{source}: line {line}: aliases expand the document beyond "
                    f"{MAX_ALIAS_NODES} extra nodes (an alias bomb?); refused"
                )
            continue
        if nid in size:
            continue
        if nid in on_path:
            line = node.start_mark.line + 1
            raise ConfigError(f"{source}: line {line}: recursive alias (a value contains itself)")
        on_path.add(nid)
        distinct += 1
        stack.append((node, True))
        for child in _children(node):
            cid = id(child)
            if cid in on_path:
                line = child.start_mark.line + 1
                raise ConfigError(
                    f"{source}: line {line}: recursive alias (a value contains itself)"
                )
            if cid not in size:
                stack.append((child, False))


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def _describe(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    line = f" at line {mark.line + 1}" if mark is not None else ""
    problem = getattr(exc, "problem", None) or (str(exc).splitlines() or [type(exc).__name__])[0]
    problem = " ".join(str(problem).split())
    if len(problem) > 120:
        problem = problem[:117] + "..."
    return f"malformed YAML{line}: {problem}"


def _size(n: int) -> str:
    return f"{n / 1e6:.3g} MB" if n >= 1e5 else f"{n} bytes"
