"""Plain data and printed text, shared by every layer: :func:`jsonable`, :func:`format_value`
and :func:`one_line`.

:func:`jsonable` is the one converter to JSON types; :func:`format_value` the shared number
formatter of the results, ``rledctl check``, the gain design's explanations, tune, sweep,
init, excite and the exported README (short messages also format inline with f-strings).
NumPy is imported when a value is converted, not with this module (``rledctl --help`` loads
no numerics).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["format_value", "jsonable", "one_line"]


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
