"""Named blocks of the exported flat vectors, and the C spellings an export needs.

A law's state, parameters and raw gains become flat vectors of named blocks, :class:`Field`
(each a C identifier, checked by :func:`_fields`); :func:`c_identifier` and :func:`check_name` make
and check the C prefix, :func:`exact_literal` writes a double that C parses back exactly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from rledctl.errors import ConfigError

__all__ = ["C_KEYWORDS", "Field", "c_identifier", "check_name", "exact_literal"]


@dataclass(frozen=True)
class Field:
    """One named block of a flat vector: ``size`` doubles at ``offset``, default ``value``."""

    name: str
    size: int
    offset: int
    value: np.ndarray

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "size": self.size,
            "offset": self.offset,
            "default": self.value.tolist(),
        }


#: C99 keywords (a parameter named like one could not be a struct field).
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while _Bool _Complex _Imaginary".split()
)


def _fields(values: Mapping[str, Any], what: str, law_name: str) -> tuple[Field, ...]:
    out, offset = [], 0
    for key, v in values.items():
        if not isinstance(key, str) or not (key.isidentifier() and key.isascii()):
            raise ConfigError(f"law '{law_name}': {what} field {key!r} is not a C identifier")
        if key in C_KEYWORDS or key.endswith("_"):
            raise ConfigError(
                f"law '{law_name}': {what} field '{key}' cannot be a C struct field "
                "(a C keyword, or ending in '_'): rename it"
            )
        a = np.atleast_1d(np.asarray(v, dtype=float)).ravel()
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"law '{law_name}': {what} field '{key}' is not finite: {a.tolist()}")
        out.append(Field(key, int(a.size), offset, a.copy()))
        offset += a.size
    return tuple(out)


def _size(fields: tuple[Field, ...]) -> int:
    return sum(f.size for f in fields)


def _concat(fields: tuple[Field, ...]) -> np.ndarray:
    if not fields:
        return np.zeros(0)
    return np.concatenate([f.value for f in fields])


def c_identifier(text: str) -> str:
    """``text`` made a C identifier (letters, digits, underscores; not starting with a digit)."""
    out = "".join(c if (c.isalnum() and c.isascii()) or c == "_" else "_" for c in str(text))
    if not out or out[0].isdigit():
        out = "c_" + out
    return out


def check_name(name: str) -> str:
    """``name`` if it is a usable C prefix, else ConfigError (one line)."""
    if not isinstance(name, str) or not name or not name.isidentifier() or not name.isascii():
        raise ConfigError(f"export: name {name!r} is not a C identifier (letters, digits, _)")
    if len(name) > 40:
        raise ConfigError(f"export: name '{name}' is longer than 40 characters")
    if name.startswith(("casadi", "_")):
        raise ConfigError(f"export: name '{name}' may not start with 'casadi' or '_'")
    return name


def exact_literal(x: float) -> str:
    """A C double literal that parses back to exactly ``x`` (shortest round trip)."""
    x = float(x)
    if not math.isfinite(x):
        raise ConfigError(f"export: cannot write the non-finite number {x} into C")
    text = repr(x)
    if "e" not in text and "." not in text:
        text += ".0"
    return text
