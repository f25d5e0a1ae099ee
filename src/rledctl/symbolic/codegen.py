"""CasADi → C → shared library, compiled once with the system's C compiler and cached.

The cache lives in :func:`rledctl.cache.cache_dir`. A library is keyed by the SHA-256 of
the generated C source, the compiler, its flags and the CasADi version, so a changed robot,
gain structure or compiler gives a new file and an unchanged one is reused (and marked used:
the cache is bounded, least recently used out, :mod:`rledctl.cache`). ``rledctl cache clear``
(or :func:`clear_cache`) removes it. With no compiler on PATH, or an unwritable cache,
:func:`compile_function` returns the function unchanged (CasADi's VM) with one warning.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import re
import shutil
import tempfile
import threading
import warnings
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np

from rledctl.cache import cache_dir, clear, stored, used
from rledctl.interrupt import run_process

__all__ = [
    "BatchFunction",
    "build_library",
    "c_compiler",
    "clear_cache",
    "compile_batched",
    "compile_function",
    "DEFAULT_FLAGS",
    "IF_ELSE_STATEMENTS",
    "one_select_if_else",
]

#: -O1: CasADi's C is already reduced straight-line code; higher levels cost compile time,
#: not speed (:data:`rledctl.sim.compiled.FLAGS` says the measurements).
DEFAULT_FLAGS: tuple[str, ...] = ("-O1", "-fPIC", "-shared")
_warned: set[str] = set()


#: CasADi's SX ``if_else(c, x, y)`` as its C writes it: four statements that keep c in one
#: variable C and the result in another X (CasADi's register reuse; every if_else of the
#: zoo's closed-loop steps has this form, 412 a panda sample, and so have the exported laws'):
#: X = (C ? x : 0); C = !C; C = (C ? y : 0); X = X + C — a select and its complement added.
IF_ELSE_STATEMENTS = re.compile(
    r"^  (?P<X>a\d+)=\((?P<C>a\d+)\?(?P<x>a\d+):0\);\n"
    r"  (?P=C)=\(!(?P=C)\);\n"
    r"  (?P=C)=\((?P=C)\?(?P<y>a\d+):0\);\n"
    r"  (?P=X)=\((?P=X)\+(?P=C)\);$",
    re.MULTILINE,
)


def one_select_if_else(src: str) -> str:
    """CasADi's C ``src`` with each if_else of :data:`IF_ELSE_STATEMENTS` as one select:
    X = (C ? x : y) + 0. — the same double as the four statements in every case (x + 0. or
    0. + y: −0 becomes +0 in both, a NaN stays NaN, a NaN condition selects x) — and then
    C = (C ? 0. : y), the value the four statements leave in C (gcc drops it where nothing
    reads it). Where x or y is X or C (other than x = X, which the statements read first) the
    statements are kept. What it saves (issue 32): a complement and a select per if_else —
    Π's clip is two of them per parameter; the panda chunk 0.93, ur5's 0.87, the paper case's
    0.97 of CasADi's form (``rledctl bench`` ``step_causes``)."""

    def select(m: re.Match) -> str:
        X, C, x, y = m.group("X", "C", "x", "y")
        if len({X, C, x, y}) < 4 and not (x == X and len({X, C, y}) == 3):
            return m.group(0)
        return f"  {X}=(({C}?{x}:{y})+0.);\n  {C}=({C}?0.:{y});"

    return IF_ELSE_STATEMENTS.sub(select, src)


def clear_cache() -> int:
    """Remove every cached library; return how many files were removed."""
    return clear("compiled")


def compile_function(
    fn: ca.Function, flags: tuple[str, ...] = DEFAULT_FLAGS, compiler: str | None = None
) -> ca.Function:
    """Compile a CasADi Function to a cached shared library and load it.

    Args:
        fn: the function (SX or MX); its name names the C symbol.
        flags: compiler flags (part of the cache key).
        compiler: C compiler command; default ``$CC`` or ``gcc`` (then ``cc``).

    Returns:
        A ``casadi.external`` Function with the same signature, or ``fn`` itself (VM)
        with one warning if no compiler is found, the cache is unwritable or the
        compilation fails.
    """
    lib = build_library(fn, _generate_c(fn), flags, compiler)
    return fn if lib is None else ca.external(fn.name(), str(lib))


class BatchFunction:
    """A compiled CasADi Function evaluated over N samples in one C loop (no copies).

    Call with one (N, size_in_i) float64 array per input (a 1-D array is one sample);
    returns one (N, rows_j, cols_j) array per output. Inputs must be dense vectors.
    """

    def __init__(self, fn: ca.Function, lib: Path):
        self.name = fn.name()
        self.n_in = [fn.nnz_in(i) for i in range(fn.n_in())]
        self.shape_out = [fn.size_out(j) for j in range(fn.n_out())]
        self._dll = ctypes.CDLL(str(lib))
        self._batch = getattr(self._dll, f"{self.name}_batch")
        self._batch.restype = ctypes.c_int
        self._batch.argtypes = [
            ctypes.c_long,
            ctypes.POINTER(ctypes.c_void_p),
            ctypes.POINTER(ctypes.c_void_p),
        ]
        self.library = lib
        self._local = threading.local()  # :meth:`one`'s buffers, one set per thread

    def __call__(
        self, *arrays: np.ndarray, out: list[np.ndarray] | None = None
    ) -> list[np.ndarray]:
        """Evaluate; ``out`` (optional) are C-contiguous (N, cols, rows) buffers to reuse.
        One sample (1-D inputs, no ``out``) goes through :meth:`one`."""
        if out is None and all(np.ndim(a) == 1 for a in arrays):
            return self.one(*arrays)
        ins = [np.ascontiguousarray(a, dtype=np.float64) for a in arrays]
        single = ins[0].ndim == 1
        ins = [a.reshape(-1, a.shape[-1]) for a in ins]
        N = ins[0].shape[0]
        for a, size in zip(ins, self.n_in, strict=True):
            if a.shape != (N, size):
                raise ValueError(f"{self.name}: input of shape {a.shape}, expected ({N}, {size})")
        if out is None:
            outs = [np.empty((N, c, r)) for (r, c) in self.shape_out]  # CasADi is column-major
        else:
            outs = list(out)
            for o, (r, c) in zip(outs, self.shape_out, strict=True):
                if o.shape != (N, c, r) or o.dtype != np.float64 or not o.flags.c_contiguous:
                    raise ValueError(
                        f"{self.name}: out buffer must be C-contiguous ({N}, {c}, {r})"
                    )
        in_ptrs = (ctypes.c_void_p * len(ins))(*[a.ctypes.data for a in ins])
        out_ptrs = (ctypes.c_void_p * len(outs))(*[o.ctypes.data for o in outs])
        if self._batch(N, in_ptrs, out_ptrs) != 0:
            raise RuntimeError(f"{self.name}: evaluation failed")
        res = [o.transpose(0, 2, 1) for o in outs]
        return [r[0] for r in res] if single else res

    def one(self, *vectors: np.ndarray) -> list[np.ndarray]:
        """One sample (the python backend's per-sample call): the outputs (rows, cols) for
        (size_in_i,) inputs, the same numbers as ``self(*vectors)`` through input, output
        and pointer buffers made once per thread (no per-call allocation but the results)."""
        buffers = getattr(self._local, "buffers", None)
        if buffers is None:
            ins = [np.empty(size) for size in self.n_in]
            outs = [np.empty((c, r)) for (r, c) in self.shape_out]  # column-major
            in_ptrs = (ctypes.c_void_p * len(ins))(*[a.ctypes.data for a in ins])
            out_ptrs = (ctypes.c_void_p * len(outs))(*[o.ctypes.data for o in outs])
            buffers = self._local.buffers = (ins, outs, in_ptrs, out_ptrs)
        ins, outs, in_ptrs, out_ptrs = buffers
        for buf, v, size in zip(ins, vectors, self.n_in, strict=True):
            v = np.asarray(v, dtype=np.float64)
            if v.shape != (size,):
                raise ValueError(f"{self.name}: input of shape {v.shape}, expected ({size},)")
            buf[:] = v
        if self._batch(1, in_ptrs, out_ptrs) != 0:
            raise RuntimeError(f"{self.name}: evaluation failed")
        # (rows, cols) in CasADi's column-major layout, as ``self(...)`` returns them (a
        # product with it then takes the same BLAS path: the same round-off)
        return [o.T.copy(order="K") for o in outs]


def compile_batched(
    fn: ca.Function, flags: tuple[str, ...] = DEFAULT_FLAGS, compiler: str | None = None
) -> BatchFunction | None:
    """Compile ``fn`` with a C loop over samples; None (after one warning) if impossible.

    The outputs of ``fn`` must be dense (``casadi.densify``) so that sample k's
    outputs are contiguous column-major blocks.
    """
    for j in range(fn.n_out()):
        if fn.nnz_out(j) != fn.numel_out(j):
            raise ValueError(f"{fn.name()}: output {j} is sparse; densify it first")
    source = _generate_c(fn) + _batch_wrapper(fn)
    lib = build_library(fn, source, flags, compiler)
    return None if lib is None else BatchFunction(fn, lib)


def c_compiler(compiler: str | None = None) -> str | None:
    """The C compiler rledctl builds with, as named: ``compiler``, else ``$CC``, else gcc,
    else cc; None when that one is not on PATH (then CasADi's VM runs, or an export is not
    built)."""
    cc = compiler or os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    return cc if cc and shutil.which(cc) else None


def build_library(
    fn: ca.Function | str,
    source: str | Callable[[], str],
    flags: tuple[str, ...],
    compiler: str | None,
    key: str | None = None,
) -> Path | None:
    """Compile ``source`` (the C of ``fn``, or of a library named ``fn``) with ``flags`` into
    the content-hashed cache and return the shared library's path, or None when no C
    compiler is found.

    ``source`` may be a callable that generates the C, called only when the library is not
    cached yet; then ``key`` (text that determines the source, e.g. CasADi's serialisation of
    the function and the generator's templates) is hashed instead of the source itself."""
    cc = c_compiler(compiler)
    if cc is None:
        _warn_once("no C compiler on PATH: running CasADi's VM (slower)")
        return None
    name = fn if isinstance(fn, str) else fn.name()
    if key is None:
        source = source() if callable(source) else source
        key = source
    key = hashlib.sha256(
        "\0".join([key, cc, " ".join(flags), ca.__version__]).encode()
    ).hexdigest()[:20]
    root = cache_dir()
    lib = root / f"{name}_{key}.so"
    if lib.is_file():
        return used(lib)
    try:
        root.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=root) as tmp:
            c_file = Path(tmp) / f"{name}.c"
            c_file.write_text(source() if callable(source) else source)
            tmp_lib = Path(tmp) / lib.name
            # gcc and its cc1/as are killed as a group if rledctl is interrupted meanwhile
            proc = run_process([cc, *flags, str(c_file), "-o", str(tmp_lib), "-lm"])
            if proc.returncode != 0:
                first = (proc.stderr.strip().splitlines() or ["?"])[0]
                _warn_once(f"compiling {name} failed ({first}): running CasADi's VM")
                return None
            os.replace(tmp_lib, lib)  # atomic: concurrent builders do not clash
        stored(lib)  # the cache's bound: least recently used libraries out
    except OSError as exc:
        _warn_once(f"code cache {root} unusable ({exc.strerror}): running CasADi's VM")
        return None
    return lib


def _batch_wrapper(fn: ca.Function) -> str:
    name = fn.name()
    n_in, n_out = fn.n_in(), fn.n_out()
    in_off = "".join(f"    arg[{i}] = in[{i}] + k * {fn.nnz_in(i)};\n" for i in range(n_in))
    out_off = "".join(f"    res[{j}] = out[{j}] + k * {fn.nnz_out(j)};\n" for j in range(n_out))
    return f"""

#include <stdlib.h>
CASADI_SYMBOL_EXPORT int {name}_batch(long n, const casadi_real** in, casadi_real** out) {{
  const casadi_real* arg[{max(fn.sz_arg(), 1)}];
  casadi_real* res[{max(fn.sz_res(), 1)}];
  casadi_int iw[{max(fn.sz_iw(), 1)}];
  casadi_real* w = (casadi_real*) malloc(sizeof(casadi_real) * {max(fn.sz_w(), 1)});
  long k;
  int flag = 0;
  if (!w) return 1;
  for (k = 0; k < n; ++k) {{
{in_off}{out_off}    if ({name}(arg, res, iw, w, 0)) {{ flag = 1; break; }}
  }}
  free(w);
  return flag;
}}
"""


def _generate_c(fn: ca.Function) -> str:
    cg = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False, "casadi_real": "double"})
    cg.add(fn)
    return cg.dump()


def _warn_once(message: str) -> None:
    if message not in _warned:
        _warned.add(message)
        warnings.warn(message, RuntimeWarning, stacklevel=3)  # the CLI adds "rledctl: "
