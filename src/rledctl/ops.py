"""The operations a control law may use, with one NumPy and one CasADi implementation.

A law (:mod:`rledctl.control.law`) — and a closed-form trajectory
(:meth:`rledctl.model.trajectory_base.Trajectory.formula`, which the C export traces) — is
written once against this small facade, so the same
Python function is *evaluated* by the python backend (``NUMPY``: floats and ``ndarray``) and
*traced* by the compiled backend (``CASADI``: ``casadi.SX``), which generates C from it.
Nothing here dispatches through NumPy on symbols (``math.sqrt(SX)`` silently gives NaN,
``np.clip`` on SX changes NaN behaviour): each operation is spelled out for each backend,
with the same semantics, including NaN propagation (a NaN stays a NaN through ``clip``,
``sign`` and ``where``'s chosen branch, as in the generated C).

Arithmetic (``+ - * /``, unary minus, indexing ``v[i]``, slicing ``v[a:b]``) is Python's
own and works on both. Everything else goes through ``ops``:

==========================  ===============================================================
``ops.norm(v)``             Euclidean norm ‖v‖ of a vector (a scalar)
``ops.dot(a, b)``           aᵀb
``ops.mtimes(A, b)``        A b (matrix × vector or matrix)
``ops.transpose(A)``        Aᵀ
``ops.sign(x)``             sgn(x) elementwise (0 at 0)
``ops.clip(x, lo, hi)``     min(max(x, lo), hi) elementwise
``ops.where(c, a, b)``      a where c is non-zero, else b (c a scalar flag or elementwise)
``ops.exp, sqrt, tanh,``    elementwise functions
``fabs, floor, sin, cos``
``ops.constant(a)``         a NumPy constant as a value of this backend (``DM`` for CasADi)
``ops.all(m), ops.any(m)``  whether every / some entry of a boolean mask is true
``ops.outward(x, y, lo,``   the boolean mask of eq. (11)'s Proj: (x ≥ hi ∧ y > 0) ∨ (x ≤ lo ∧ y < 0)
``hi)``
``ops.zeros(n)``            a zero vector (n,)
``ops.vector(items)``       a vector from scalars (``vertcat``)
``ops.concat(vectors)``     vectors one after the other
``ops.empty()``             a (0,) vector (a signal a law does not have)
``ops.call(fn, *args)``     a :class:`ModelFunction` (Φa, Φ̇a, RNEA, ...) on this backend
==========================  ===============================================================
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["CASADI", "DIRECT", "NUMPY", "CasadiOps", "ModelFunction", "NumpyOps", "Ops"]


@dataclass(frozen=True, eq=False)
class ModelFunction:
    """A function of the model available to a law on both backends.

    Attributes:
        name: what it computes (``"phi_a"``, ``"phi_a_dot"``, ``"rnea"``, ...).
        numeric: the NumPy evaluation (e.g. ``AugmentedRegressor.phi_a``, ``pin.rnea``):
            arrays in, one array out.
        symbolic: the same function as a ``casadi.Function`` of SX (traced into the C),
            or a zero-argument callable building it (built on first use: a law used only
            on the python backend never pays for it).
    """

    name: str
    numeric: Callable[..., np.ndarray]
    symbolic: ca.Function | Callable[[], ca.Function]

    def casadi_function(self) -> ca.Function:
        fn = self.symbolic
        if not isinstance(fn, ca.Function):
            fn = fn()
            object.__setattr__(self, "symbolic", fn)
        return fn


#: The operations that are one library function on each backend, under their names in
#: ``ops``: name → (the NumPy function, the CasADi function), same semantics (NaN in, NaN out).
#: Each implementation holds the function itself (no wrapper: these are on the python
#: backend's hot path).
DIRECT: dict[str, tuple[Callable, Callable]] = {
    "transpose": (np.transpose, ca.transpose),
    "sign": (np.sign, ca.sign),
    "exp": (np.exp, ca.exp),
    "sqrt": (np.sqrt, ca.sqrt),
    "tanh": (np.tanh, ca.tanh),
    "fabs": (np.abs, ca.fabs),
    "floor": (np.floor, ca.floor),
    "sin": (np.sin, ca.sin),
    "cos": (np.cos, ca.cos),
}


class Ops:
    """The facade (see the module docstring); :data:`NUMPY` and :data:`CASADI` implement it.

    An implementation subclasses it with ``backend=0`` (NumPy) or ``backend=1`` (CasADi),
    which gives it the :data:`DIRECT` operations of that column, and spells out the rest.
    """

    name: str = "ops"
    symbolic: bool = False

    def __init_subclass__(cls, backend: int, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        for op, functions in DIRECT.items():
            setattr(cls, op, staticmethod(functions[backend]))


class NumpyOps(Ops, backend=0):
    """Evaluation with NumPy: vectors are float ``ndarray`` (n,), matrices (n, m)."""

    name = "numpy"
    symbolic = False

    @staticmethod
    def norm(v):
        return math.sqrt(float(np.dot(v, v)))

    @staticmethod
    def dot(a, b):
        return float(np.dot(a, b))

    @staticmethod
    def mtimes(A, b):
        return A @ b  # the operator: faster than the np.matmul ufunc call

    @staticmethod
    def clip(x, lo, hi):
        return np.minimum(np.maximum(x, lo), hi)

    # where, all, any: the python backend calls them ~20 times a sample; the type tests skip
    # NumPy's generic dispatch (np.ndim, np.any) for the common cases, same results

    @staticmethod
    def where(c, a, b):
        if isinstance(c, np.ndarray):
            return np.where(c != 0, a, b) if c.ndim else (a if c else b)
        if isinstance(c, (float, int)) or np.ndim(c) == 0:
            return a if c else b
        return np.where(np.asarray(c) != 0, a, b)

    @staticmethod
    def all(mask):
        return bool(mask.all() if isinstance(mask, np.ndarray) else np.all(mask))

    @staticmethod
    def any(mask):
        return bool(mask.any() if isinstance(mask, np.ndarray) else np.any(mask))

    @staticmethod
    def outward(x, y, lo, hi):
        return ((x >= hi) & (y > 0.0)) | ((x <= lo) & (y < 0.0))

    @staticmethod
    def constant(a):
        return np.asarray(a, dtype=float)

    @staticmethod
    def zeros(n: int):
        return np.zeros(n)

    @staticmethod
    def vector(items: Sequence[Any]):
        return np.array(items, dtype=float).reshape(-1)

    @staticmethod
    def concat(vectors: Sequence[Any]):
        try:
            return np.concatenate(vectors)
        except ValueError:  # scalars among the vectors
            return np.concatenate([np.atleast_1d(np.asarray(v, float)) for v in vectors])

    @staticmethod
    def empty():
        return np.zeros(0)

    @staticmethod
    def call(fn: ModelFunction, *args):
        return np.asarray(fn.numeric(*args), dtype=float)


class CasadiOps(Ops, backend=1):
    """Tracing with CasADi: vectors are ``SX`` columns (n, 1), matrices (n, m)."""

    name = "casadi"
    symbolic = True
    dot = staticmethod(ca.dot)
    mtimes = staticmethod(ca.mtimes)
    where = staticmethod(ca.if_else)
    all = staticmethod(ca.mmin)
    any = staticmethod(ca.mmax)
    zeros = staticmethod(ca.SX.zeros)

    @staticmethod
    def norm(v):
        return ca.sqrt(ca.dot(v, v))

    @staticmethod
    def clip(x, lo, hi):
        # if_else instead of fmin/fmax: inline in the C, and NaN stays NaN as in NumPy
        y = ca.if_else(x < lo, lo, x)
        return ca.if_else(y > hi, hi, y)

    @staticmethod
    def outward(x, y, lo, hi):
        return ca.logic_or(
            ca.logic_and(ca.ge(x, hi), ca.gt(y, 0.0)), ca.logic_and(ca.le(x, lo), ca.lt(y, 0.0))
        )

    @staticmethod
    def constant(a):
        return ca.DM(np.asarray(a, dtype=float))

    @staticmethod
    def vector(items: Sequence[Any]):
        return ca.vertcat(*items)

    @staticmethod
    def concat(vectors: Sequence[Any]):
        return ca.vertcat(*vectors)

    @staticmethod
    def empty():
        return ca.SX(0, 1)

    @staticmethod
    def call(fn: ModelFunction, *args):
        return fn.casadi_function()(*args)


#: The NumPy implementation (python backend).
NUMPY = NumpyOps()
#: The CasADi implementation (compiled backend, C export).
CASADI = CasadiOps()
