"""Chaining one traced sample into blocks and chunks of thousands of samples (MX), and the flat
vectors (state X, parameters p, signals y) of the compiled loop with their named fields.

Used by :mod:`rledctl.sim.compiled`: :class:`Packer` builds X and p field by field,
:class:`Layout` reads them back, :func:`closed_loop_chunk` turns ``step(X, r, p)`` into
``chunk(X0, R, p) → (X_end, Z)`` so the generated C holds the step once and loops.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["Layout", "Packer", "closed_loop_chunk"]


@dataclass(frozen=True)
class Layout:
    """Named consecutive fields of a flat vector (the loop state X, parameters p, signals y)."""

    fields: tuple[tuple[str, int], ...]

    @property
    def size(self) -> int:
        return sum(size for _, size in self.fields)

    @property
    def slices(self) -> dict[str, slice]:
        out, start = {}, 0
        for name, size in self.fields:
            out[name] = slice(start, start + size)
            start += size
        return out


class Packer:
    """A flat symbolic vector built field by field, with a numeric value per field."""

    def __init__(self, prefix: str):
        self.prefix = prefix
        self.params: dict[str, ca.SX] = {}
        self._fields: list[tuple[str, int]] = []
        self._values: list[np.ndarray] = []

    def add(self, name: str, value) -> ca.SX:
        if name in self.params:
            raise ValueError(f"{self.prefix}: field {name} added twice")
        v = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
        self.params[name] = ca.SX.sym(f"{self.prefix}_{name}", v.size)
        self._fields.append((name, v.size))
        self._values.append(v)
        return self.params[name]

    @property
    def sym(self) -> ca.SX:
        return ca.vertcat(*self.params.values())

    @property
    def layout(self) -> Layout:
        return Layout(tuple(self._fields))

    @property
    def value(self) -> np.ndarray:
        return np.concatenate(self._values)


def closed_loop_chunk(
    step: ca.Function, log_every: int, blocks: int, base: int = 10
) -> ca.Function:
    """``chunk(X0, R, p) → (X_end, Z)``: ``blocks`` blocks of ``log_every`` samples, in MX.

    R is (n_r, S) with S = blocks·log_every, column k the r of sample k; p is shared by every
    call; Z is (size X + size y, blocks): column j is X at the start of block j and y of that
    block's first sample (the logged one). The other samples run a silent step (X only).
    Calls are nested at most ``base`` per level, so the C holds the step once.
    """
    if log_every < 1 or blocks < 1 or base < 2:
        raise ValueError(f"closed_loop_chunk: log_every {log_every}, blocks {blocks}, base {base}")
    X, r, p = step.mx_in()
    X1, y = step(X, r, p)
    block = ca.Function("rledctl_cl_block1", [X, r, p], [X1, ca.vertcat(X, y)])
    if log_every > 1:
        rest = _chain(step, log_every - 1, base, "rledctl_cl_silent", collect=False)
        R = ca.MX.sym("R", step.size1_in(1), log_every)
        first, others = ca.horzsplit(R, [0, 1, log_every])
        X1, z = block(X, first, p)
        X_end = rest.call([X1, others, p])[0]
        block = ca.Function(f"rledctl_cl_block{log_every}", [X, R, p], [X_end, z])
    return _chain(block, blocks, base, "rledctl_cl_chunk", collect=True)


def _chain(
    f: ca.Function, count: int, base: int, name: str, collect: bool, memo: dict | None = None
) -> ca.Function:
    """``F(X, R, p) → (X_end, Z)`` (or ``X_end`` alone if not ``collect``): ``count`` chained
    calls of ``f(X, R_f, p) → (X', z)``, R split by columns, at most ``base`` calls per level."""
    memo = {} if memo is None else memo
    if count in memo:
        return memo[count]
    if count <= base:
        parts = [(f, 1)] * count
    else:
        block = base
        while block * base < count:
            block *= base
        reps, rest = divmod(count, block)
        parts = [(_chain(f, block, base, name, collect, memo), block)] * reps
        if rest:
            parts.append((_chain(f, rest, base, name, collect, memo), rest))
    m = f.size2_in(1)
    X = ca.MX.sym("X", f.size1_in(0))
    R = ca.MX.sym("R", f.size1_in(1), count * m)
    p = ca.MX.sym("p", f.size1_in(2))
    cuts = np.concatenate([[0], np.cumsum([c * m for _, c in parts])]).astype(int).tolist()
    xk, zs = X, []
    for (fn, _), piece in zip(parts, ca.horzsplit(R, cuts), strict=True):
        res = fn.call([xk, piece, p])
        xk = res[0]
        if collect:
            zs.append(res[1])
    outs, names = [xk], ["X_end"]
    if collect:
        outs, names = [xk, ca.horzcat(*zs)], ["X_end", "Z"]
    F = ca.Function(f"{name}{count}", [X, R, p], outs, ["X", "R", "p"], names)
    memo[count] = F
    return F
