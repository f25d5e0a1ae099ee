"""The text of an exported artefact: the hand-written C API around CasADi's generated code,
the example, the timing program and the Makefile (the README is :mod:`rledctl.export.readme`).

Everything is generated from a :class:`~rledctl.export.trace.TracedLaw` and a
:class:`Description` of where it came from. The C is C99 with no heap, no static mutable
data (re-entrant: one state per controller instance) and no header beyond ``<stddef.h>``
and ``<math.h>``; the only file not written here is ``<name>_law.c``/``.h``, CasADi's
``CodeGenerator`` output (post-processed by :func:`casadi_source`, here).

The files are written by :mod:`rledctl.export.c_header` (``<name>_controller.h``),
:mod:`rledctl.export.c_controller` (``<name>_controller.c``) and
:mod:`rledctl.export.c_programs` (``main.c``, ``timing.c``, the Makefile), with the
vocabulary of :mod:`rledctl.export.c_api`; their names are re-exported here.
"""

from __future__ import annotations

import re
from pathlib import Path

import casadi as ca

from rledctl.errors import ConfigError
from rledctl.export.c_api import (
    ERRORS,
    GAIN_DOC,
    INPUT_DOC,
    PARAM_DOC,
    Description,
    Layout,
    inputs_in_c_order,
)
from rledctl.export.c_controller import controller_c
from rledctl.export.c_header import controller_h
from rledctl.export.c_programs import example_c, makefile, timing_c
from rledctl.export.trace import TracedLaw

__all__ = [
    "ERRORS",
    "GAIN_DOC",
    "INPUT_DOC",
    "PARAM_DOC",
    "Description",
    "Layout",
    "casadi_source",
    "controller_c",
    "controller_h",
    "example_c",
    "inputs_in_c_order",
    "makefile",
    "timing_c",
]

# --------------------------------------------------------------------------- CasADi's part

_PRAGMAS = """\
/* rledctl: CasADi's generated functions take (arg, res, iw, w, mem) whether they use them
   or not; silence only that warning, only in this file, so -Wall -Wextra -Werror holds. */
#if defined(__GNUC__) || defined(__clang__)
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
"""

_ALLOWED_INCLUDES = {"<math.h>"}
_HEAP = re.compile(r"\b(malloc|calloc|realloc|free|alloca)\s*\(")


def casadi_source(tl: TracedLaw, out_dir: Path) -> tuple[Path, Path, dict[str, dict[str, int]]]:
    """Write ``<name>_law.c``/``.h`` with CasADi's ``CodeGenerator`` (``with_header``,
    ``casadi_real`` = double, ``casadi_int`` = long long), check them — no heap, no include
    beyond ``<math.h>``, no integer work vector — and return the work sizes of each
    function (``SZ_ARG``, ``SZ_RES``, ``SZ_IW``, ``SZ_W`` of the generated header: the
    ``_work`` variant, whose double work vector then lives in the controller's state).

    Raises:
        ConfigError: the generated code allocates, includes another header or needs an
            integer work vector (one line naming what).
    """
    name = f"{tl.name}_law"
    opts = {"with_header": True, "casadi_real": "double", "casadi_int": "long long int"}
    cg = ca.CodeGenerator(f"{name}.c", opts)
    for fn in tl.functions():
        cg.add(fn)
    out_dir = Path(out_dir)
    cg.generate(str(out_dir) + "/")
    c_path, h_path = out_dir / f"{name}.c", out_dir / f"{name}.h"
    text = c_path.read_text()
    for inc in re.findall(r"#include\s+(\S+)", text):
        if inc not in _ALLOWED_INCLUDES:
            raise ConfigError(f"export: CasADi's generated code includes {inc} (only libm allowed)")
    if _HEAP.search(text):
        raise ConfigError("export: CasADi's generated code allocates memory (heap): refused")
    header = h_path.read_text()
    work: dict[str, dict[str, int]] = {}
    for fn in tl.functions():
        sizes = {}
        for key in ("SZ_ARG", "SZ_RES", "SZ_IW", "SZ_W"):
            m = re.search(rf"#define {re.escape(fn.name())}_{key} (\d+)", header)
            if m is None:
                raise ConfigError(f"export: CasADi's header has no {fn.name()}_{key}")
            sizes[key] = int(m.group(1))
        if sizes["SZ_IW"]:
            raise ConfigError(
                f"export: {fn.name()} needs an integer work vector ({sizes['SZ_IW']}): refused"
            )
        work[fn.name()] = sizes
    lines = text.splitlines(keepends=True)
    # after CasADi's leading comment block
    cut = next(i for i, line in enumerate(lines) if line.startswith("#ifdef __cplusplus"))
    c_path.write_text("".join(lines[:cut]) + _PRAGMAS + "".join(lines[cut:]))
    return c_path, h_path, work
