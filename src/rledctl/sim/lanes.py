"""The ensemble's step on :data:`LANES` members at once: CasADi's C of the step, one lane each.

CasADi generates the traced step (:func:`~rledctl.sim.compiled.build_closed_loop`) as one
straight-line C function of scalar statements ``aK=<expression>;``. Here each statement
becomes a loop over ``LANES`` members (``for (l = 0; l < LANES; ++l) aK[l] = ...;``) with
the member's X and p lane-interleaved and r shared, and gcc (-O3, this CPU's -march)
turns those loops into vector instructions. Every lane executes CasADi's own expression,
character for character (the same operators, helper functions — casadi_sq, casadi_sign,
fmin, ... — and constant literals, no FMA contraction, no fast-math), so each member
computes exactly the bits the single run's step computes; only the order in which
independent members are computed changes. Measured on the paper case (two_link): 2.1×
fewer CPU ns per member-sample than the scalar step at 8 lanes, bit for bit equal over
20 000 samples.

:func:`lanes_source` returns None when the step's C is not plain straight-line code (a
called function — the symbolic ABA of arms above
:data:`~rledctl.sim.compiled.INLINE_ABA_MAX` instructions is one — or anything it does
not recognise); the ensemble then uses CasADi's ``Function.map`` of the chunk
(:func:`rledctl.sim.ensemble.ensemble_chunk`). The chunk driver here has the map's
semantics and layouts: X (N, nX), P (N, np) one member per row, R (S, n_r) shared, Z
(N·blocks, nZ) member j's blocks from row j·blocks; a member whose divergence code is set
at the start of a call is not stepped (its lanes compute a copy of a stepped member and
are discarded), X passes through and its Z rows are zero.
"""

from __future__ import annotations

import ctypes
import re
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["LANES", "LanesChunk", "compile_lanes", "lanes_source"]

#: Members per vector lane group. 8 doubles: one AVX-512 register or two AVX2 ones; 8 was
#: 6 % faster per member-sample than 4 on the paper case and compiles in half the time
#: (~2 s); a group smaller than 8 fills the other lanes with copies.
LANES = 8

_DECL = re.compile(r"^casadi_real (a\d+(?:, a\d+)*);$")
_OUTPUT = re.compile(r"^if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=(a\d+);$")
_ASSIGN = re.compile(r"^(a\d+)=(.*);$")
_INPUT = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_NUMBER = re.compile(r"(?<![A-Za-z0-9_.])\d+\.?\d*(?:[eE][-+]?\d+)?")
#: Identifiers an expression may hold (besides work variables and the rewritten inputs).
_ALLOWED = {
    "casadi_sq",
    "casadi_sign",
    "casadi_fabs",
    "casadi_fmin",
    "casadi_fmax",
    "sqrt",
    "sin",
    "cos",
    "tan",
    "exp",
    "log",
    "tanh",
    "floor",
    "ceil",
    "fabs",
    "fmin",
    "fmax",
    "atan2",
    "pow",
    "asin",
    "acos",
    "atan",
    "sinh",
    "cosh",
    "expm1",
    "log1p",
    "erf",
    "l",
}


def lanes_source(step: ca.Function, lanes: int = LANES, i_div: int = -1, log_every: int = 1):
    """The C source of the lane step and its chunk driver, or None (module docstring).

    ``step(X, r, p) → (X_next, y)`` as :class:`~rledctl.sim.compiled.ClosedLoop` has it;
    ``i_div`` is the index of the divergence code in X; ``log_every`` samples per block.
    """
    cg = ca.CodeGenerator(f"{step.name()}.c", {"with_header": False, "casadi_real": "double"})
    cg.add(step)
    src = cg.dump()
    start = src.find("static int casadi_f0(")
    if start < 0 or src.find("static int casadi_f1(") >= 0:
        return None  # more than one function: the step calls another one
    helpers_at = src.find("casadi_real casadi_")
    helpers = src[helpers_at : src.find("/* Configuration")] if helpers_at >= 0 else ""
    if helpers_at > start:
        helpers = ""
    body = src[src.find("{", start) + 1 : src.find("\n  return 0;\n}", start)]
    n_in = [step.nnz_in(i) for i in range(3)]
    n_out = [step.nnz_out(j) for j in range(2)]
    L = int(lanes)
    out: list[str] = []
    for raw in body.splitlines():
        line = raw.strip()
        if not line:
            continue
        m = _DECL.match(line)
        if m:
            names = m.group(1).split(", ")
            out.append("  casadi_real " + ", ".join(f"{a}[{L}]" for a in names) + ";")
            continue
        m = _OUTPUT.match(line)
        if m:
            k, j, a = m.groups()
            out.append(f"  for (l = 0; l < {L}; ++l) res{k}[{j} * {L} + l] = {a}[l];")
            continue
        m = _ASSIGN.match(line)
        if m is None:
            return None
        target, expr = m.groups()

        def _arg(mm: re.Match) -> str:
            i, j = int(mm.group(1)), int(mm.group(2))
            if i == 1:
                return f"r[{j}]"  # the reference: one for every member
            return f"arg{i}[{j} * {L} + l]"

        expr = _INPUT.sub(_arg, expr)
        expr = re.sub(r"\b(a\d+)\b", r"\1[l]", expr)
        for ident in _IDENT.findall(_NUMBER.sub("", expr)):
            if ident not in _ALLOWED and not re.fullmatch(r"a\d+|arg[02]|r", ident):
                return None
        out.append(f"  for (l = 0; l < {L}; ++l) {target}[l] = {expr};")
    helpers = helpers.replace("casadi_real casadi_", "static inline casadi_real casadi_")
    nX, nr, nP = n_in
    ny = n_out[1]
    nZ = nX + ny
    return f"""/* rledctl: the closed-loop step on {L} lanes (sim/lanes.py) */
#include <math.h>
#include <string.h>
#define casadi_real double
{helpers}
static void lane_step(const casadi_real* arg0, const casadi_real* r, const casadi_real* arg2,
                      casadi_real* res0, casadi_real* res1) {{
  int l;
{chr(10).join(out)}
}}

#define L {L}
#define NX {nX}
#define NR {nr}
#define NP {nP}
#define NY {ny}
#define NZ {nZ}
#define IDIV {int(i_div)}
#define LE {int(log_every)}

__attribute__((visibility("default")))
int rledctl_lanes_chunk(long N, long blocks, const double* X0, const double* R,
                        const double* P, double* Xe, double* Z) {{
  casadi_real XL[NX * L], XN[NX * L], PL[NP * L], YL[NY * L];
  long g, m, j, b, s;
  int l, src[L], live[L], any;
  for (g = 0; g < N; g += L) {{
    any = -1;
    for (l = 0; l < L; ++l) {{
      m = g + l;
      live[l] = m < N && X0[m * NX + IDIV] == 0;
      if (live[l] && any < 0) any = l;
    }}
    for (l = 0; l < L; ++l) {{
      m = g + l;
      if (m < N && !live[l]) {{  /* idle: X passes through, Z is zero */
        memcpy(Xe + m * NX, X0 + m * NX, sizeof(double) * NX);
        memset(Z + m * blocks * NZ, 0, sizeof(double) * blocks * NZ);
      }}
    }}
    if (any < 0) continue;
    for (l = 0; l < L; ++l) src[l] = live[l] ? (int)(g + l) : (int)(g + any);
    for (l = 0; l < L; ++l) {{
      for (j = 0; j < NX; ++j) XL[j * L + l] = X0[src[l] * NX + j];
      for (j = 0; j < NP; ++j) PL[j * L + l] = P[src[l] * NP + j];
    }}
    for (b = 0; b < blocks; ++b) {{
      for (s = 0; s < LE; ++s) {{
        lane_step(XL, R + (b * LE + s) * NR, PL, XN, YL);
        if (s == 0) {{
          for (l = 0; l < L; ++l) {{
            if (!live[l]) continue;
            double* z = Z + ((g + l) * blocks + b) * NZ;
            for (j = 0; j < NX; ++j) z[j] = XL[j * L + l];
            for (j = 0; j < NY; ++j) z[NX + j] = YL[j * L + l];
          }}
        }}
        memcpy(XL, XN, sizeof(XL));
      }}
    }}
    for (l = 0; l < L; ++l) {{
      if (!live[l]) continue;
      for (j = 0; j < NX; ++j) Xe[(g + l) * NX + j] = XL[j * L + l];
    }}
  }}
  return 0;
}}
"""


@dataclass(eq=False)
class LanesChunk:
    """The compiled lane driver: ``chunk(X, R, P, X_end, Z)`` on C-contiguous arrays."""

    library: Path
    lanes: int
    blocks: int
    _fn: object = None

    def __post_init__(self) -> None:
        dll = ctypes.CDLL(str(self.library))
        fn = dll.rledctl_lanes_chunk
        ptr = ctypes.c_void_p
        fn.argtypes = [ctypes.c_long, ctypes.c_long, ptr, ptr, ptr, ptr, ptr]
        fn.restype = ctypes.c_int
        self._dll, self._fn = dll, fn

    def __call__(self, X, R, P, X_end, Z) -> None:
        for a in (X, R, P, X_end, Z):
            assert a.dtype == np.float64 and a.flags.c_contiguous
        self._fn(X.shape[0], self.blocks, *(a.ctypes.data for a in (X, R, P, X_end, Z)))


def compile_lanes(
    step: ca.Function,
    i_div: int,
    log_every: int,
    blocks: int,
    flags: tuple[str, ...],
    lanes: int = LANES,
) -> LanesChunk | None:
    """Compile (cached by content, like every generated library) the lane driver of
    ``step``; None if its C is not straight-line code or there is no compiler."""
    source = lanes_source(step, lanes, i_div, log_every)
    if source is None:
        return None
    from rledctl.symbolic.codegen import _build_library  # the one cache and compiler policy

    x = ca.SX.sym("x")
    name = ca.Function("rledctl_lanes", [x], [x])  # names the cached library
    lib = _build_library(name, source, flags, None)
    return None if lib is None else LanesChunk(lib, int(lanes), int(blocks))
