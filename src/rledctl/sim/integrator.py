"""The plant integrator of the loop, written once for both backends (NumPy and CasADi).

:class:`ExponentialRK4` — the exponential RK4 of Cox & Matthews (ETDRK4) with the linear
electromechanics of eqs. (1)–(2) of inertia-coupled joint groups integrated exactly — is the
plant step of every sample; :func:`rk4` (classical) is the fine-step reference its accuracy is
measured against (:mod:`rledctl.studies.accuracy`) and the mechanics-only step of the stability
linearisation.

**Why joint groups.** The linear part A of eqs. (1)–(2) about a posture q0 is, in x = (q, q̇, I),

    q̇' = q̇,   q̈ = M̂⁻¹ K_N I,   İ = −L⁻¹(K_e q̇ + R I)     (M̂ = D(q0) + J),

stiff through the electrics (R/L) and the motor–link coupling K_N K_e/(L M̂). Its off-diagonal
part — the inertia coupling of the joints through M̂ — is as fast as its diagonal: a shoulder
and an elbow whose normalised coupling c_ij = |(M̂⁻¹)_ij| / √((M̂⁻¹)_ii (M̂⁻¹)_jj) is 0.5
(UR5) leave a per-joint A's remainder an error of 2.5e-7 A per 0.1 s, the whole coupled A
2e-10 A. The dense 3n×3n exponential costs about an ABA per stage for 7 joints, but the coupling is
concentrated, so the joints are integrated in groups and every coupling across groups is left
to the stages. Which groups: the coarsest grouping of :func:`joint_groups` (joints linked by
c_ij ≥ a threshold) whose one-sample error on the linear electromechanics
(:func:`coupling_error`: from rest, a voltage step on each joint, against the exact exponential
of the fully coupled part), times :data:`ERROR_GROWTH` = 10, meets the tolerance
:data:`Q_TOLERANCE`, :data:`I_TOLERANCE` (:func:`choose_joint_groups`); the estimate was within
0.5–9× of the measured start-up error in 20 comparisons (ur5, z1, kinova, panda and random
4–5-joint arms at L/R = 1 and 0.1 ms, each per joint and grouped). Stiffer electrics (a smaller
L/R against Ts) need more coupling: a random 5-joint arm goes from two groups at L/R = 1 ms to
one at 0.3 ms. The estimate needs a bound on the voltage step: without a voltage limit on every
joint the groups are those of c_ij ≥ :data:`COUPLING_THRESHOLD` (0.2; the paper case: both
joints, 3.6e-9 A). ``simulation.coupling_threshold`` fixes the threshold instead. Measured for
the zoo scenarios (per 0.1 s, vs RK4 at Ts/16): ≤ 1.5e-8 A with groups of at most 3 joints (the
structure of x and N is used: the q-column of e^{hA} is the identity and N's current part is
u/L, held; the bench's ur5 step has 6281 SX instructions besides its ABA calls, 5795 per joint,
and the same per-sample time within noise). The groups are structure (the generated code
depends on them): :class:`~rledctl.sim.system.Setup` chooses them from the nominal model
(D0(q0) + J0, the nominal motors), which the plants of a sweep over plant uncertainty share.
The estimate is about the start-up posture q0: ``rledctl check`` measures the start-up of the
nonlinear plant (``integration_accuracy``) and names the substeps that a stiff plant needs.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from rledctl.cache import LRUCache, memo_table
from rledctl.ops import NUMPY as _NUMPY
from rledctl.ops import Ops

__all__ = [
    "COUPLING_THRESHOLD",
    "ERROR_GROWTH",
    "I_TOLERANCE",
    "Q_TOLERANCE",
    "ExponentialRK4",
    "choose_joint_groups",
    "coupling_error",
    "inertia_coupling",
    "joint_groups",
    "rk4",
]

#: Joints whose normalised inertia coupling c_ij reaches this are integrated together when the
#: grouping cannot be chosen from the tolerance (an amplifier without a voltage limit).
COUPLING_THRESHOLD = 0.2


def inertia_coupling(M: np.ndarray) -> np.ndarray:
    """The normalised inertia coupling c_ij = |(M⁻¹)_ij| / √((M⁻¹)_ii (M⁻¹)_jj) of a joint-space
    inertia matrix M (n, n) [kg·m²]: 1 on the diagonal, in [0, 1) off it (dimensionless; the
    same for M and any diagonal rescaling of its joints, e.g. the motors' K_N)."""
    M_inv = np.linalg.inv(0.5 * (M + M.T))
    d = np.sqrt(np.diag(M_inv))
    return np.abs(M_inv) / np.outer(d, d)


def joint_groups(
    M: np.ndarray, threshold: float = COUPLING_THRESHOLD
) -> tuple[tuple[int, ...], ...]:
    """The joints linked by a chain of couplings c_ij ≥ ``threshold`` (:func:`inertia_coupling`)
    as groups of sorted indices, ordered by their first joint: the connected components of that
    graph. ``threshold`` > 1 gives one group per joint, 0 one group of all joints."""
    n = M.shape[0]
    linked = inertia_coupling(M) >= threshold
    group = list(range(n))

    def root(i: int) -> int:
        while group[i] != i:
            group[i] = group[group[i]]
            i = group[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if linked[i, j]:
                group[root(j)] = root(i)
    out: dict[int, list[int]] = {}
    for i in range(n):
        out.setdefault(root(i), []).append(i)
    return tuple(sorted(tuple(g) for g in out.values()))


#: The plant step's accuracy: max|Δq| [rad] and max|ΔI| [A] against a fine-step reference
#: (``rledctl bench``, ``tests/test_integrator.py``, ``rledctl check``).
Q_TOLERANCE, I_TOLERANCE = 1e-9, 1e-7

#: Global error of a run's start-up / the one-step coupling error of :func:`coupling_error`
#: (measured 0.5 … 9 on the zoo and on random arms with L/R from 0.1 to 1.7 ms).
ERROR_GROWTH = 10.0


def coupling_error(
    groups, M: np.ndarray, KN, Ke, R, L, U, Ts: float, substeps: int = 1
) -> tuple[float, float]:
    """The error a grouping leaves in one sample on the linear electromechanics: max|Δq| [rad]
    and max|ΔI| [A] of the step (:class:`ExponentialRK4` with the couplings across groups in
    its stages) against the exact exponential of the fully coupled linear part, from rest
    under a voltage step U_j [V] on each joint j in turn.

    Args:
        groups: the joint groups; M: the inertia D(q0) + J (n, n) [kg·m²]; KN, Ke, R, L: the
            motors (n,) [N·m/A, V·s/rad, Ω, H]; U: the voltage steps (n,) [V]; Ts: the sample
            [s]; substeps: steps per sample.
    """
    from scipy.linalg import expm

    n = M.shape[0]
    L = np.broadcast_to(np.asarray(L, float), (n,))
    A = ExponentialRK4(n, (tuple(range(n)),)).linear_part(M, KN, Ke, R, L)
    integrator = ExponentialRK4(n, tuple(groups), substeps)
    c = integrator.coefficients(integrator.linear_part(M, KN, Ke, R, L), L, Ts)
    c = integrator.matrices(_NUMPY, c)
    P_rest = A[n : 2 * n, 2 * n :] - c["P"]

    def N(x):
        return P_rest @ x[2 * n :]

    # the exact responses to 1 V on each joint, Ts·φ1(Ts·A)·B with B = (0, 0, diag(1/L)),
    # from one exponential of the augmented [[A, B], [0, 0]] (4n × 4n; a threaded BLAS
    # only adds overhead at this size, as in coefficients)
    big = np.zeros((4 * n, 4 * n))
    big[: 3 * n, : 3 * n] = A
    big[2 * n : 3 * n, 3 * n :] = np.diag(1.0 / L)
    with _one_blas_thread():
        per_volt = expm(Ts * big)[: 3 * n, 3 * n :]
    worst_q = worst_I = 0.0
    for j in range(n):
        u = np.zeros(n)
        u[j] = U[j]
        exact = per_volt[:, j] * U[j]
        d = np.abs(integrator.step(_NUMPY, N, np.zeros(3 * n), u, c) - exact)
        worst_q, worst_I = max(worst_q, float(d[:n].max())), max(worst_I, float(d[2 * n :].max()))
    return worst_q, worst_I


def choose_joint_groups(
    M: np.ndarray, KN, Ke, R, L, U, Ts: float, substeps: int = 1
) -> tuple[tuple[int, ...], ...]:
    """The coarsest grouping of the joints whose :func:`coupling_error`, times
    :data:`ERROR_GROWTH`, meets :data:`Q_TOLERANCE` and :data:`I_TOLERANCE`.

    The candidates are the groupings of :func:`joint_groups` as its threshold falls through the
    couplings c_ij (each joint alone first, one group of all joints last, which leaves no
    coupling to the stages); the first that meets the tolerance is taken, else the last.
    Cached on its arguments: the plants of a sweep share one nominal model.
    """
    arrays = [np.asarray(v, float) for v in (M, KN, Ke, R, L, U)]
    key = tuple(a.tobytes() for a in arrays) + (float(Ts), int(substeps))
    hit = _GROUPS.get(key)
    if hit is None:
        M = arrays[0]
        c = inertia_coupling(M)
        levels = sorted({float(v) for v in c[np.triu_indices(M.shape[0], 1)]}, reverse=True)
        chosen = None
        for threshold in [1.5, *levels]:
            groups = joint_groups(M, threshold)
            if chosen is not None and groups == chosen:
                continue
            chosen = groups
            q_err, I_err = coupling_error(groups, *arrays, Ts, substeps)
            if ERROR_GROWTH * q_err <= Q_TOLERANCE and ERROR_GROWTH * I_err <= I_TOLERANCE:
                break
        hit = _GROUPS.put(key, chosen)
    return hit


#: The joint groups chosen per nominal model, Ts and substeps (docs/architecture.md, Caches).
_GROUPS: LRUCache[tuple[tuple[int, ...], ...]] = memo_table("sim.integrator.joint_groups", 256)


@dataclass(frozen=True)
class ExponentialRK4:
    """``substeps`` exponential RK4 steps (Cox & Matthews' ETDRK4) per sample of

        ẋ = A x + (0, N(x), u/L),   x = (q, q̇, I) (3n,),

    A the linear electromechanics of the joint ``groups`` (:meth:`linear_part`; block diagonal
    after a permutation) and N (n,) the rest of q̈ (:func:`~rledctl.sim.plant.rled_residual`,
    one ABA per evaluation, 4 per step); u held over the sample (zero-order hold). A x is
    integrated exactly, N to fourth order; with A = 0 it is the classical RK4.

    Attributes:
        n: joints.
        groups: joints integrated together (:func:`joint_groups`).
        substeps: steps per sample.
    """

    n: int
    groups: tuple[tuple[int, ...], ...]
    substeps: int = 1

    def __post_init__(self) -> None:
        flat = sorted(i for g in self.groups for i in g)
        if flat != list(range(self.n)):
            raise ValueError(f"groups {self.groups} are not a partition of {self.n} joints")
        if self.substeps < 1:
            raise ValueError(f"substeps must be >= 1 (got {self.substeps})")

    # ------------------------------------------------------------------ structure

    def _pattern(self, kind: str) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
        """(rows, cols, shape) of a coefficient's nonzeros in column-major order: ``"E"`` acts on
        (q̇, I) (3n × 2n), ``"N"`` on an (n,) vector of q̈ or u (3n × n), ``"P"`` is n × n."""
        n = self.n
        entries = []
        for g in self.groups:
            j = np.asarray(g)
            rows = np.concatenate([j, n + j, 2 * n + j]) if kind != "P" else j
            cols = {"E": np.concatenate([j, n + j]), "N": j, "P": j}[kind]
            entries += [(c, r) for c in cols for r in rows]
        entries.sort()
        shape = {"E": (3 * n, 2 * n), "N": (3 * n, n), "P": (n, n)}[kind]
        cols, rows = (np.array(v, dtype=int) for v in zip(*entries, strict=True))
        return rows, cols, shape

    def matrix(self, ops: Ops, values, kind: str):
        """The coefficient with nonzeros ``values`` (column-major, :meth:`coefficients`) as a
        NumPy array or a CasADi SX matrix with exactly those structural nonzeros."""
        rows, cols, shape = self._pattern(kind)
        if ops.symbolic:
            import casadi as ca

            sp = ca.Sparsity.triplet(shape[0], shape[1], rows.tolist(), cols.tolist())
            return ca.SX(sp, values)
        out = np.zeros(shape)
        out[rows, cols] = values
        return out

    def key(self) -> list:
        """What the generated step depends on (ensembles' structure key)."""
        return [self.n, [list(g) for g in self.groups], self.substeps]

    def parameters(self, plant, q_ref, Ts: float) -> dict[str, np.ndarray]:
        """The coefficients (:meth:`coefficients`) of a plant's linear part about q_ref [rad]
        with its true motors, for a sample of Ts [s]."""
        L = 1.0 / np.asarray(plant.parameters()["L_inv"], float)
        return self.coefficients(self.plant_linear_part(plant, q_ref), L, Ts)

    def plant_linear_part(self, plant, q_ref) -> np.ndarray:
        """:meth:`linear_part` of a plant (:class:`~rledctl.sim.plant.RLEDPlant`: its true
        inertia and motors) about q_ref [rad], (3n, 3n)."""
        M = plant.inertia(np.asarray(q_ref, float))
        p = plant.parameters()
        return self.linear_part(M, p["KN"], p["Ke"], p["R"], 1.0 / np.asarray(p["L_inv"], float))

    # ------------------------------------------------------------------ numbers

    def linear_part(self, M: np.ndarray, KN, Ke, R, L) -> np.ndarray:
        """A (3n, 3n) about an inertia M = D(q0) + J [kg·m²] (n, n) for motors K_N [N·m/A],
        K_e [V·s/rad], R [Ω], L [H] (n,): q̇' = q̇, q̈ = M̂⁻¹K_N I with M̂ the block diagonal of M
        over the groups, İ = −L⁻¹(K_e q̇ + R I). A group of one joint has M̂_i = M_ii."""
        n = self.n
        KN, Ke, R, L = (np.broadcast_to(np.asarray(v, float), (n,)) for v in (KN, Ke, R, L))
        A = np.zeros((3 * n, 3 * n))
        A[:n, n : 2 * n] = np.eye(n)
        for g in self.groups:
            j = np.asarray(g)
            M_g = 0.5 * (M[np.ix_(j, j)] + M[np.ix_(j, j)].T)
            A[np.ix_(n + j, 2 * n + j)] = np.linalg.solve(M_g, np.diag(KN[j]))
        A[2 * n :, n : 2 * n] = np.diag(-Ke / L)
        A[2 * n :, 2 * n :] = np.diag(-R / L)
        return A

    def coefficients(self, A: np.ndarray, L, Ts: float) -> dict[str, np.ndarray]:
        """The numbers of a step h = Ts/substeps [s] for the linear part A (:meth:`linear_part`)
        and inductances L [H], as the nonzeros of :meth:`matrix`:

        ``E1``, ``E2`` = e^{hA}, e^{hA/2} on (q̇, I); ``Q`` = (h/2)φ1(hA/2), ``F1`` =
        h(φ1 − 3φ2 + 4φ3)(hA), ``F2`` = h(2φ2 − 4φ3)(hA), ``F3`` = h(4φ3 − φ2)(hA) on the q̈
        residual (Cox & Matthews' weights); ``Qu`` = Q L⁻¹ and ``Fu`` = (F1 + 2F2 + F3) L⁻¹ on u;
        ``P`` = the q̈-per-ampere block M̂⁻¹K_N of A (what the residual subtracts). φ_k(Z) =
        Σ_j Z^j/(j + k)! from one matrix exponential of an augmented block matrix per group
        (exact to round-off at any hA, no cancellation).
        """
        from scipy.linalg import expm

        n, h = self.n, float(Ts) / self.substeps
        L_inv = 1.0 / np.broadcast_to(np.asarray(L, float), (n,))
        full = {k: np.zeros((3 * n, 3 * n)) for k in ("E1", "E2", "Q", "F1", "F2", "F3")}

        def phis(Z):
            m = Z.shape[0]
            big = np.zeros((4 * m, 4 * m))
            big[:m, :m] = Z
            for j in range(3):
                big[j * m : (j + 1) * m, (j + 1) * m : (j + 2) * m] = np.eye(m)
            X = expm(big)
            return X[:m, :m], X[:m, m : 2 * m], X[:m, 2 * m : 3 * m], X[:m, 3 * m :]

        # ≤ 21×21 matrices: a threaded BLAS only adds overhead (measured 16 ms vs 12 µs per
        # expm with OpenBLAS threads spinning against another process)
        with _one_blas_thread():
            for g in self.groups:
                j = np.asarray(g)
                idx = np.concatenate([j, n + j, 2 * n + j])
                A_g = A[np.ix_(idx, idx)]
                E1, p1, p2, p3 = phis(h * A_g)
                E2, q1, _, _ = phis(0.5 * h * A_g)
                for key, value in (
                    ("E1", E1),
                    ("E2", E2),
                    ("Q", 0.5 * h * q1),
                    ("F1", h * (p1 - 3.0 * p2 + 4.0 * p3)),
                    ("F2", h * (2.0 * p2 - 4.0 * p3)),
                    ("F3", h * (4.0 * p3 - p2)),
                ):
                    full[key][np.ix_(idx, idx)] = value
        v, i = slice(n, 2 * n), slice(2 * n, 3 * n)
        on = {
            "E1": full["E1"][:, n:],
            "E2": full["E2"][:, n:],
            "Q": full["Q"][:, v],
            "F1": full["F1"][:, v],
            "F2": full["F2"][:, v],
            "F3": full["F3"][:, v],
            "Qu": full["Q"][:, i] * L_inv,
            "Fu": (full["F1"][:, i] + 2.0 * full["F2"][:, i] + full["F3"][:, i]) * L_inv,
            "P": A[v, i],
        }
        out = {}
        for key, value in on.items():
            rows, cols, _ = self._pattern(
                "E" if key in ("E1", "E2") else "P" if key == "P" else "N"
            )
            out[key] = value[rows, cols].copy()
        return out

    # ------------------------------------------------------------------ the step

    def matrices(self, ops: Ops, c: Mapping[str, Any]) -> dict[str, Any]:
        """The coefficients ``c`` (:meth:`coefficients`) as the matrices :meth:`step` applies,
        built once (a NumPy run reuses them at every sample; pass the result as ``c``)."""
        kinds = {"E1": "E", "E2": "E", "P": "P"}
        return _Matrices((k, self.matrix(ops, c[k], kinds.get(k, "N"))) for k in _COEFFICIENTS)

    def step(self, ops: Ops, N: Callable, x, u, c: Mapping[str, Any]):
        """x after one sample [rad, rad/s, A]: ``substeps`` ETDRK4 steps of ẋ = A x +
        (0, N(x), u/L) with u [V] held; ``c`` the coefficients (:meth:`coefficients`, as
        numbers or symbols, or :meth:`matrices` of them) and N(x) (n,) [rad/s²] the q̈
        residual."""
        n = self.n
        m = c if isinstance(c, _Matrices) else self.matrices(ops, c)
        E1, E2, Q, F1, F2, F3, Qu, Fu = (m[k] for k in _COEFFICIENTS[:-1])
        zero = ops.zeros(2 * n)
        Q_u, F_u = ops.mtimes(Qu, u), ops.mtimes(Fu, u)  # u's part, the same in every stage

        def e(E, x):  # e^{·A} x: the q-column of e^{·A} is the identity
            return ops.concat([x[:n], zero]) + ops.mtimes(E, x[n:])

        for _ in range(self.substeps):
            Nx = N(x)
            E2x = e(E2, x)
            a = E2x + ops.mtimes(Q, Nx) + Q_u
            Na = N(a)
            b = E2x + ops.mtimes(Q, Na) + Q_u
            Nb = N(b)
            cc = e(E2, a) + ops.mtimes(Q, 2.0 * Nb - Nx) + Q_u
            Nc = N(cc)
            x = e(E1, x) + ops.mtimes(F1, Nx) + ops.mtimes(F2, Na + Nb) + ops.mtimes(F3, Nc) + F_u
        return x


class _Matrices(dict):
    """:meth:`ExponentialRK4.matrices`: the coefficients as the matrices a step applies."""


#: The coefficients of :meth:`ExponentialRK4.coefficients`, in :meth:`~ExponentialRK4.step`'s order.
_COEFFICIENTS = ("E1", "E2", "Q", "F1", "F2", "F3", "Qu", "Fu", "P")


def rk4(f: Callable, x, u, h, substeps: int):
    """``substeps`` classical Runge–Kutta steps of length h [s] of ẋ = f(x, u), u held."""
    for _ in range(substeps):
        k1 = f(x, u)
        k2 = f(x + 0.5 * h * k1, u)
        k3 = f(x + 0.5 * h * k2, u)
        k4 = f(x + h * k3, u)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def _one_blas_thread():
    """A context manager holding BLAS at one thread (the small matrices here: a threaded
    BLAS only adds overhead), through one process-wide threadpoolctl controller: making one
    scans the loaded libraries (~5–8 ms, once per plant before: the Monte-Carlo sweep's
    members each built their coefficients)."""
    return _blas_controller().limit(limits=1, user_api="blas")


@functools.cache
def _blas_controller():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()
