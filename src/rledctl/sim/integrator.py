"""The plant integrator of the loop, written once for both backends (NumPy and CasADi).

:func:`exponential_rk4` — the exponential RK4 of Cox & Matthews (ETDRK4) with the per-joint
linear electromechanics of eqs. (1)–(2) integrated exactly — is the plant step of every
sample; :func:`rk4` (classical) is the fine-step reference its accuracy is measured against
(:mod:`rledctl.studies.accuracy`) and the mechanics-only step of the stability linearisation.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from rledctl.control.ops import Ops

__all__ = [
    "exponential_coefficients",
    "exponential_rk4",
    "integrator_parameters",
    "rk4",
]


def exponential_coefficients(A: np.ndarray, h: float) -> dict[str, np.ndarray]:
    """The matrices of ETDRK4 for a per-joint linear part A (9n,) and step h [s], each (9n,):

    E1 = e^{hA}, E2 = e^{hA/2}, Q = (h/2)·φ1(hA/2), F1 = h(φ1 − 3φ2 + 4φ3)(hA),
    F2 = h(2φ2 − 4φ3)(hA), F3 = h(4φ3 − φ2)(hA) (Cox & Matthews' weights), with
    φ_k(Z) = Σ_j Z^j/(j + k)!, from one matrix exponential of an augmented block matrix per
    joint (exact to round-off at any hA, no cancellation).
    """
    from scipy.linalg import expm

    n = A.size // 9
    blocks = np.asarray(A, float).reshape(3, 3, n)
    out = {k: np.zeros((3, 3, n)) for k in ("E1", "E2", "Q", "F1", "F2", "F3")}

    def phis(Z):
        m = Z.shape[0]
        big = np.zeros((4 * m, 4 * m))
        big[:m, :m] = Z
        for j in range(3):
            big[j * m : (j + 1) * m, (j + 1) * m : (j + 2) * m] = np.eye(m)
        X = expm(big)
        return X[:m, :m], X[:m, m : 2 * m], X[:m, 2 * m : 3 * m], X[:m, 3 * m :]

    from threadpoolctl import threadpool_limits

    # 12×12 matrices: a threaded BLAS only adds overhead (measured 16 ms vs 12 µs per expm
    # with OpenBLAS threads spinning against another process)
    with threadpool_limits(limits=1, user_api="blas"):
        blocks_phi = [
            (phis(h * blocks[:, :, i]), phis(0.5 * h * blocks[:, :, i])) for i in range(n)
        ]
    for i in range(n):
        (E1, p1, p2, p3), (E2, q1, _, _) = blocks_phi[i]
        for key, value in (
            ("E1", E1),
            ("E2", E2),
            ("Q", 0.5 * h * q1),
            ("F1", h * (p1 - 3.0 * p2 + 4.0 * p3)),
            ("F2", h * (2.0 * p2 - 4.0 * p3)),
            ("F3", h * (4.0 * p3 - p2)),
        ):
            out[key][:, :, i] = value
    return {k: v.reshape(9 * n) for k, v in out.items()}


def _block_times(B, x, n: int, ops: Ops):
    """(B x) for per-joint 3×3 blocks B (9n,) and x = (x0, x1, x2) of three (n,) parts."""
    if not ops.symbolic:  # the same sums, in the same order, on (3, n) arrays at once
        Bm, X = B.reshape(3, 3, n), x.reshape(3, n)
        return (Bm[:, 0] * X[0] + Bm[:, 1] * X[1] + Bm[:, 2] * X[2]).reshape(3 * n)
    parts = [x[:n], x[n : 2 * n], x[2 * n :]]
    rows = []
    for r in range(3):
        acc = B[(3 * r) * n : (3 * r + 1) * n] * parts[0]
        for c in (1, 2):
            k = 3 * r + c
            acc = acc + B[k * n : (k + 1) * n] * parts[c]
        rows.append(acc)
    return ops.concat(rows)


def exponential_rk4(ops: Ops, N: Callable, x, u, c: Mapping[str, Any], substeps: int):
    """``substeps`` steps of the exponential RK4 of Cox & Matthews (ETDRK4) of ẋ = A x + N(x, u).

    A is the per-joint linear electromechanics (:meth:`~rledctl.sim.plant.RLEDPlant.
    electromechanics`), integrated exactly by the coefficients ``c``
    (:func:`exponential_coefficients`); N (:func:`~rledctl.sim.plant.rled_residual`) is
    evaluated 4 times per step (one ABA each), u held. Fourth order; with A = 0 it is the
    classical RK4. The stiff electrics (L/R) and the motor–link coupling K_N K_e/(L M̂) no
    longer limit the step, so one step per sample is as accurate as two classical RK4 steps
    (rledctl bench reports the error against a fine-step reference).
    """
    n = x.shape[0] // 3
    E1, E2, Q, F1, F2, F3 = (c[k] for k in ("E1", "E2", "Q", "F1", "F2", "F3"))
    for _ in range(substeps):
        Nx = N(x, u)
        E2x = _block_times(E2, x, n, ops)
        a = E2x + _block_times(Q, Nx, n, ops)
        Na = N(a, u)
        b = E2x + _block_times(Q, Na, n, ops)
        Nb = N(b, u)
        cc = _block_times(E2, a, n, ops) + _block_times(Q, 2.0 * Nb - Nx, n, ops)
        Nc = N(cc, u)
        x = (
            _block_times(E1, x, n, ops)
            + _block_times(F1, Nx, n, ops)
            + _block_times(F2, Na + Nb, n, ops)
            + _block_times(F3, Nc, n, ops)
        )
    return x


def integrator_parameters(plant, q_ref: np.ndarray, h: float) -> dict[str, np.ndarray]:
    """The exponential integrator's numbers for a plant: its coefficients at step h [s]
    about the posture q_ref [rad], and K_N/M̂ for the residual (:func:`rled_residual`)."""
    A = plant.electromechanics(q_ref)
    n = plant.n
    out = exponential_coefficients(A, h)
    out["KN_over_M"] = A[5 * n : 6 * n].copy()  # block entry (1, 2): K_N,i / M̂_i
    return out


def rk4(f: Callable, x, u, h, substeps: int):
    """``substeps`` classical Runge–Kutta steps of length h [s] of ẋ = f(x, u), u held."""
    for _ in range(substeps):
        k1 = f(x, u)
        k2 = f(x + 0.5 * h * k1, u)
        k3 = f(x + 0.5 * h * k2, u)
        k4 = f(x + h * k3, u)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x
