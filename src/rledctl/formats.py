"""Plain data and printed text, shared by every layer: :func:`jsonable`, :func:`format_value`,
:func:`one_line` and :func:`per_joint`.

:func:`jsonable` is the one converter to JSON types; :func:`format_value` the shared number
formatter of the results, ``rledctl check``, the gain design's explanations, tune, sweep,
init, excite and the exported README (short messages also format inline with f-strings);
:func:`per_joint` the one reading of a per-joint number (one value or n, checked, with a
one-line error) for the plant's friction, the drive limits and the baselines' gains.
NumPy is imported when a value is converted, not with this module (``rledctl --help`` loads
no numerics).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["format_value", "jsonable", "one_line", "per_joint"]


def jsonable(obj: Any, finite: bool = True) -> Any:
    """Recursively turn NumPy scalars/arrays, paths and complex numbers into plain Python data.

    With ``finite`` (for JSON, which has neither) NaN and ±inf become None; without (for YAML,
    which writes ``.inf``) they stay floats. A complex number becomes [real, imag]; mappings
    become dicts with string keys, tuples lists.
    """
    import numpy as np  # here, not at import: `rledctl --help` loads no numerics

    if isinstance(obj, Mapping):
        return {str(k): jsonable(v, finite) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v, finite) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist(), finite)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) or not finite else None
    if isinstance(obj, (complex, np.complexfloating)):
        return [jsonable(obj.real, finite), jsonable(obj.imag, finite)]
    if isinstance(obj, Path):
        return str(obj)
    return obj


def format_value(
    value: Any,
    digits: int = 3,
    *,
    none: str = "—",
    limit: int | None = None,
    brackets: bool = True,
    zero_below: float = 0.0,
) -> str:
    """``value`` as printed text with ``digits`` significant digits (``%.{digits}g``).

    None prints as ``none``; strings and booleans as themselves; integers in full; a float
    (``inf``/``nan`` included) with ``digits`` digits; a sequence or array of more than one
    number as ``(a, b, c)`` (``brackets=False``: ``a, b, c``), its first ``limit`` values
    then ``… (N values)`` when longer. Entries with ``|x| < zero_below`` print as 0
    (round-off shown as round-off, not as a number).
    """
    import numpy as np  # here, not at import: `rledctl --help` loads no numerics

    if value is None:
        return none
    if isinstance(value, (str, bool, np.bool_)):
        return str(value)
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (Sequence, np.ndarray)):
        arr = np.asarray(value, float).reshape(-1)
        if arr.size == 1:
            return format_value(float(arr[0]), digits, zero_below=zero_below)
        texts = [format_value(float(x), digits, zero_below=zero_below) for x in arr]
        if limit is not None and len(texts) > limit:
            texts = texts[:limit] + [f"… ({arr.size} values)"]
        joined = ", ".join(texts)
        return f"({joined})" if brackets else joined
    x = float(value)
    if abs(x) < zero_below:
        x = 0.0
    return f"{x:.{digits}g}"


def one_line(text: str, limit: int | None = None) -> str:
    """``text`` on one line: its non-blank lines stripped and joined by ``; `` (an error
    message of a parser, a warning), cut to ``limit`` characters with ``...`` if given."""
    joined = "; ".join(line.strip() for line in str(text).splitlines() if line.strip())
    if limit is not None and len(joined) > limit:
        return joined[: limit - 3] + "..."
    return joined


#: What :func:`per_joint` requires of the values besides being finite, and how it says so.
SIGNS = {"any": "finite", "nonnegative": "finite and >= 0", "positive": "finite and > 0"}


def per_joint(value: Any, n: int, what: str, sign: str = "any", finite: bool = True):
    """``value`` (one number for every joint, or n numbers) as an (n,) float array, checked
    finite (unless not ``finite``: a limit may be inf) and, with ``sign`` ``"nonnegative"`` /
    ``"positive"``, ≥ 0 / > 0 (its unit is the caller's).

    Raises:
        ConfigError: not numbers, neither 1 nor n of them, or a value breaking the rule (one
            line naming ``what``).
    """
    import numpy as np

    from rledctl.errors import ConfigError

    try:
        a = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"{what}: expected numbers, got {value!r}") from None
    if a.size == 1:
        a = np.full(n, float(a[0]))
    if a.size != n:
        raise ConfigError(f"{what}: expected 1 or {n} values, got {a.size}")
    bad = {"any": False, "nonnegative": np.any(a < 0), "positive": np.any(a <= 0)}[sign]
    if (finite and not np.all(np.isfinite(a))) or bad:
        raise ConfigError(f"{what} must be {SIGNS[sign]} (got {a.tolist()})")
    return a
