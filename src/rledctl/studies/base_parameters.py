"""The arm's base parameters: one set for the whole arm, shared by every row, and its fit.

Every row i of the joint torque regressor is Y_i = Φa,i E_i (symbolic/regressor.py: Φa,i
the row's own base columns, α_a,i = E_i θ, θ = [π; J] the 11n full parameters). Stacked
over the rows and over random states, Y's column space has rank r ≤ Σm_i: the
**base parameters of the arm** β = B θ (r,), the combinations of θ that the torques of all
joints together determine (Gautier & Khalil 1990; FIGAROH's "base parameters"). A QR with
column pivoting of the *unscaled* stacked Y (:func:`base_parameters`) with an absolute
tolerance picks r lead columns b of θ and expresses the others as constant combinations,
Y[:, d] = Y[:, b] C, so β = θ_b + C θ_d (named ``lead + c·other + …``); a column of θ that
no row moves (its pivot ≤ tolerance × the largest column norm) is in no β and named.

Because Φa,i's columns are independent functions, E_i[:, d] = E_i[:, b] C, so each row's
augmented parameters are a **linear map of β**, α_a = T β with T = E[:, b] (Σm_i × r), and
the controller's α_ak,i = T_i β / K_N,i (eq. (5)) follows from the one set without a refit.

:func:`fit_base_parameters` estimates β from the filtered current-domain rows of
:func:`~rledctl.studies.identify.identify` (eq. (1) divided by K_N,i),

    I_i = k_i Φa,i T_i β / K_N0,i + b_i/K_N,i q̇_i + c_i/K_N,i tanh(q̇_i/ε),

with k_i = K_N0,i/K_N,i per joint (the currents cannot tell a common scale of K_N from one
of the inertias; they do tell the joints' ratios through the parameters rows share), plus
parameters outside the rigid body that several rows share (a coupled drive's motor: its
inertia, viscous and Coulomb e on both rows it turns, k_i S_i e / K_N0,i with S_i the
transmission's columns), by
weighted least squares (each row divided by its noise σ_i; with ``whiten``, then feasible
GLS: each row filtered by its residual's AR prediction-error filter), Gauss–Newton on the
bilinear k_i·β, a prior toward the CAD model β_CAD (weight λ chosen from the data by blocked
cross-validation over contiguous segments of the log), the gauge Σ ln k_i = 0 (the common
scale: K_N0's geometric mean) and a prior ln k_i ~ N(0, σ_g²) on the ratios (σ_g: ``gain_prior``).
The covariance is the sandwich H⁻¹ (S + Λ) H⁻¹: H the penalised information, Λ the
priors' precision, S the long-run covariance of the score by **batch means over contiguous
segments** (the scores of every row at a time summed, then per segment, so the residual's
colour after the filters, the correlation across joints and the slow model errors of
friction and of the differentiated q are in it), segments several times the residual's
correlation length, each segment's score taken at the fit that leaves the segment out (the
jackknife's, CR3: J_gᵀ(I − L_g)⁻¹r_g, L_g the segment's leverage); plus bbᵀ,
b = H⁻¹Λ(ẑ − z_prior) the priors' pull (a bias). The Coulomb columns' ε that the log chose
(``eps_column``) are parameters of that covariance beside z (with the prior of the interval
searched, ``eps_prior_sd``), marginalised.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from rledctl.errors import ConfigError
from rledctl.symbolic.regressor import combination_name

__all__ = [
    "batch_edges",
    "EXCITATION_TOLERANCE",
    "BaseParameters",
    "BaseFit",
    "base_parameters",
    "dependent_columns",
    "fit_base_parameters",
]

#: A base parameter is unexcited on a log (held at its CAD value, named, never estimated)
#: when its column, normalised, is reproduced by the others to within this pivot (the QR's
#: |R_kk| of the unit columns): its estimate's σ would be ≥ 1/EXCITATION_TOLERANCE × that of
#: a lone column. Measured pivots: 3e-7 for the one such column of the xArm7's zoo log, the
#: next 1.6e-2.
EXCITATION_TOLERANCE = 1e-4


@dataclass(frozen=True, eq=False)
class BaseParameters:
    """The arm's base parameters β = B θ (module docstring); describes, never changes.

    Attributes:
        moved: (Σm_i,) bool, the per-row entries of α_a whose Φa column is not structurally
            zero (the absolute rank test of each row on its own); T maps β onto those.
        names: (r,) readable names, ``lead + c·other + …`` over the full parameters.
        lead: (r,) indices into θ (11n) of the lead columns b.
        B: (r, 11n) the map β = B θ.
        T: (Σm_i, r) the map α_a = T β (= E[:, b]).
        unidentifiable: names of the entries of θ that no row moves (in no β).
        tolerance: the absolute rank tolerance used (× the largest column norm).
        map_error: max |E[:, d] − T C| / max |E|: how exactly the per-row parameters are
            maps of β (round-off).
    """

    moved: np.ndarray
    names: tuple[str, ...]
    lead: np.ndarray
    B: np.ndarray
    T: np.ndarray
    unidentifiable: tuple[str, ...]
    tolerance: float
    map_error: float

    @property
    def r(self) -> int:
        """The number of base parameters."""
        return int(self.lead.size)

    def of(self, theta: np.ndarray) -> np.ndarray:
        """β (r,) of full parameters θ = [π; J] (11n,)."""
        return self.B @ np.asarray(theta, float)


def base_parameters(
    regressor, tolerance: float = 1e-8, samples: int | None = None
) -> BaseParameters:
    """The whole arm's base parameters of ``regressor`` (module docstring).

    The rows Φa,i E_i evaluated at seeded random states (q uniform in the limits, q̇, q̈ ~
    N(0, 1); ``samples`` of them, default max(200, 4·11n)), stacked (n·K × 11n), go through
    a QR factorisation with column pivoting of the unscaled columns; a pivot at most
    ``tolerance`` × the largest column norm ends the rank (absolute, not per normalised
    column). Returns the :class:`BaseParameters`.
    """
    reg = regressor.base or regressor
    robot = reg.robot
    n = reg.n
    E = np.asarray(reg.combination, float)
    p = E.shape[1]
    rng = np.random.default_rng(12345)
    K = samples or max(200, 4 * p)
    q = robot.random_configuration(rng, K)
    v, a = rng.normal(size=(K, n)), rng.normal(size=(K, n))
    blocks = reg.phi_a_blocks(q, v, a)
    # per-row columns that are structurally zero (a symbolic identity's round-off residue):
    # in no row's torque, held by identify, left out here
    moved = np.concatenate([_independent(blocks[:, sl], tolerance) for sl in reg.row_slices])
    W = np.vstack([(blocks[:, sl] * moved[sl]) @ E[sl] for sl in reg.row_slices])
    norms = np.linalg.norm(W, axis=0)
    top = float(norms.max(initial=0.0))
    if not top > 0:
        raise ConfigError(f"{robot.name}: the regressor is zero at random states")
    dep = dependent_columns(W, tolerance)
    lead = np.setdiff1d(np.arange(p), dep)
    rank = int(lead.size)
    C = np.linalg.lstsq(W[:, lead], W[:, dep], rcond=None)[0] if dep.size else np.zeros((rank, 0))
    C[np.abs(C) < 1e-10 * max(1.0, float(np.abs(C).max(initial=0.0)))] = 0.0
    B = np.zeros((rank, p))
    B[:, lead] = np.eye(rank)
    B[:, dep] = C
    T = E[:, lead]
    scale = max(float(np.abs(E).max(initial=0.0)), 1e-300)
    map_error = float(np.abs((E[:, dep] - T @ C)[moved]).max(initial=0.0)) / scale
    if map_error > 1e-6:
        raise ConfigError(
            f"{robot.name}: the per-row parameters are not maps of the arm's base parameters "
            f"(error {map_error:.2g}): the per-row reduction and the whole-arm one disagree"
        )
    full = reg.full_names
    zero = tuple(full[j] for j in dep if norms[j] <= tolerance * top)
    names = tuple(combination_name(B[k], full, int(lead[k])) for k in range(rank))
    return BaseParameters(
        moved=moved,
        names=names,
        lead=lead,
        B=B,
        T=T,
        unidentifiable=zero,
        tolerance=float(tolerance),
        map_error=map_error,
    )


#: The σ of ln ε beyond which a searched Coulomb ε is not a parameter of the covariance: its
#: column's first-order change (the derivative in ln ε) describes what an error of ε does to
#: the fit only while that error is well below a factor e. Beyond it the log does not tell ε
#: (rledctl's own 2 s two-link logs, two reversals a joint: ε̂ from 1e-3 to 0.23 rad/s over
#: 20 seeds, σ(ln ε) up to 4.8), and its first order made the α_ak intervals of those logs,
#: already on the safe side, wider still (coverage 0.970 → 0.995)
EPS_LINEAR_SIGMA = 1.0


@dataclass(eq=False)
class BaseFit:
    """The whole-arm estimate of :func:`fit_base_parameters`.

    Attributes:
        beta: (r,) β̂ [torque-domain units of θ: kg, kg·m, kg·m²], ``beta_cad`` the prior's.
        gain: (n,) k̂_i = K_N0,i/K̂_N,i (dimensionless; 1 when the torque constants are the
            nominal ones).
        friction: (n, 2) b/K_N [A·s/rad], c/K_N [A] per joint.
        shared: (q,) the parameters several rows share (``shared_names``; a coupled drive's
            motor inertia [kg·m²], viscous [N·m·s/rad], Coulomb [N·m]), torque domain;
            ``shared_held`` (q,) bool those whose columns the excited β's and the friction
            reproduce on the log (the excitation test, β first): held at 0 (σ 0), their
            effect in β.
        covariance: (r + 3n + q, r + 3n + q) covariance of (β, ln k, friction, shared)
            (ln k with the gauge Σ ln k_i = 0).
        alpha_ak: (Σm_i,) α̂_ak,i = k̂_i T_i β̂ / K_N0,i, ``alpha_ak_covariance`` its covariance.
        residual_std: (n,) the fit's residual σ per row [A] on the rows as filtered (before
            any whitening: what a prediction of the filtered current is compared with).
        prior_weight: λ of the CAD prior (chosen by cross-validation), ``cv`` the
            (λ, score) grid.
        held: (r,) bool, base parameters the log does not excite (absolute rank test on the
            log's stacked columns): held at β_CAD, never estimated; ``unexcited`` their names.
        segments: the number of contiguous segments of the batch-means covariance and their
            length in samples.
        coulomb_smoothing_std: (n,) σ of ln ε of each row's Coulomb column where the log
            chose ε (``eps_column``; ≈ the relative σ of ε), 0 where ε was not estimated.
    """

    beta: np.ndarray
    beta_cad: np.ndarray
    gain: np.ndarray
    friction: np.ndarray
    covariance: np.ndarray
    alpha_ak: np.ndarray
    alpha_ak_covariance: np.ndarray
    residual_std: np.ndarray
    prior_weight: float
    cv: list
    held: np.ndarray
    unexcited: tuple[str, ...]
    segments: dict
    shared: np.ndarray = None
    shared_names: tuple[str, ...] = ()
    shared_held: np.ndarray = None
    coulomb_smoothing_std: np.ndarray = None

    @property
    def beta_std(self) -> np.ndarray:
        """σ of β̂ (r,)."""
        r = self.beta.size
        return np.sqrt(np.maximum(np.diag(self.covariance)[:r], 0.0))

    @property
    def gain_std(self) -> np.ndarray:
        """σ of ln k̂ (n,) (≈ the relative σ of k̂)."""
        r, n = self.beta.size, self.gain.size
        return np.sqrt(np.maximum(np.diag(self.covariance)[r : r + n], 0.0))

    @property
    def friction_std(self) -> np.ndarray:
        """σ of the friction (n, 2)."""
        r, n = self.beta.size, self.gain.size
        return np.sqrt(np.maximum(np.diag(self.covariance)[r + n : r + 3 * n], 0.0)).reshape(n, 2)

    @property
    def shared_std(self) -> np.ndarray:
        """σ of the shared parameters (q,)."""
        start = self.beta.size + 3 * self.gain.size
        return np.sqrt(np.maximum(np.diag(self.covariance)[start:], 0.0))


def fit_base_parameters(
    rows,
    base: BaseParameters,
    row_slices,
    KN0,
    beta_cad,
    *,
    tolerance: float = 1e-8,
    gain_prior: float = 0.2,
    folds: int = 5,
    segment_factor: float = 4.0,
    min_segments: int = 20,
    whiten: int = 0,
    whiten_floor: float = 1e-2,
    shared_names: tuple[str, ...] = (),
) -> BaseFit:
    """β̂, k̂, the friction and their covariance from the filtered rows (module docstring).

    Args:
        rows: per joint, None (a row not fitted: a dead effort channel) or a dict with
            ``X`` (N_i, m_i + 2) the filtered columns [Φa,i, q̇_i, tanh(q̇_i/ε)], ``y`` (N_i,)
            the filtered current [A], ``key`` (N_i,) int the sample's global time index (rows
            at the same instant share it), ``sigma`` the row's noise estimate [A] (the
            weights; re-estimated from this fit's residual once), ``free`` (m_i,) bool the
            α_ak entries estimated (False: held, their column and ``held_value`` taken out);
            optionally ``shared`` (N_i, q) the row's columns of the ``shared_names``
            parameters in the torque domain (divided by K_N0,i and scaled by k_i here), and
            ``eps_column`` (N_i,) the derivative of the Coulomb column in ln ε where the row's
            ε was estimated from the log (its search): ln ε then enters the covariance as a
            parameter (its estimate stays the search's), so its uncertainty reaches the
            friction and every parameter its column is correlated with; ``eps_prior_sd`` the
            σ of ln ε before the log (the searched interval's), its prior.
        base: the :class:`BaseParameters`.
        row_slices: the row blocks of α_ak.
        KN0: (n,) the nominal torque constants [N·m/A].
        beta_cad: (r,) the CAD model's β (the prior's centre).
        tolerance: the absolute rank tolerance on the log's stacked columns.
        gain_prior: σ of ln k_i (the torque constants' tolerance about K_N0).
        folds: blocks of the cross-validation of the prior weight.
        segment_factor, min_segments: the batch-means segments are ``segment_factor`` × the
            residual's correlation length long, and at least ``min_segments`` of them.
        whiten: > 0: feasible GLS — after the weighted fit, each row's residual gets an AR
            model (order by AIC up to ``whiten``; per contiguous run of its keys, a log, when
            the run has ≥ 50·``whiten`` samples, else the row's pooled one) and the fit, the
            cross-validation and the covariance are repeated on the rows filtered by its
            prediction-error filter (their first samples, the filter's start, dropped); 0: off.
        whiten_floor: the white floor under the residual's spectrum in that AR model (a share
            of its variance): no band is weighted more than 1/√floor above the others.
        shared_names: the q parameters several rows share (free, no prior).

    Returns:
        The :class:`BaseFit`.
    """
    n = len(row_slices)
    r = base.r
    KN0 = np.asarray(KN0, float)
    beta_cad = np.asarray(beta_cad, float)
    live = [i for i in range(n) if rows[i] is not None]
    if not live:
        raise ConfigError("identify: no effort channel to fit")
    q = len(shared_names)
    A, S, Xf, y, keys, row_of, Ecol = [], [], [], [], [], [], []
    eps_rows = [i for i in live if rows[i].get("eps_column") is not None]
    eps_precision = np.array([1.0 / rows[i]["eps_prior_sd"] ** 2 for i in eps_rows])
    for i in live:
        d = rows[i]
        sl = row_slices[i]
        m = sl.stop - sl.start
        X = np.asarray(d["X"], float)
        free = np.asarray(d["free"], bool)
        Ti = base.T[sl][free] / KN0[i]
        A.append(X[:, :m][:, free] @ Ti)
        columns = d.get("shared")
        S.append(np.zeros((X.shape[0], q)) if columns is None else np.asarray(columns) / KN0[i])
        Xf.append(X[:, m:])
        e = np.zeros((X.shape[0], len(eps_rows)))
        if i in eps_rows:
            e[:, eps_rows.index(i)] = np.asarray(d["eps_column"], float)
        Ecol.append(e)
        y.append(np.asarray(d["y"], float) - X[:, :m][:, ~free] @ np.asarray(d["held_value"]))
        keys.append(np.asarray(d["key"], int))
        row_of.append(np.full(X.shape[0], i))
    sigma = np.ones(n)
    for i in live:
        sigma[i] = max(float(rows[i]["sigma"]), 1e-300)
    A_all = np.vstack(A)
    Xf_all = np.vstack(Xf)
    E_all = np.vstack(Ecol)
    y_all = np.concatenate(y)
    key_all = np.concatenate(keys)
    row_all = np.concatenate(row_of)
    # base parameters the log does not excite: absolute rank test of the stacked columns, and
    # the log's own collinearity (a column the others reproduce to EXCITATION_TOLERANCE of its
    # norm: its estimate would be noise × 1/that, as on the xArm7's Izz[link2]-vs-J[joint2]
    # pair of an excitation about joint 2 alone, ±220 for a truth of 0.1)
    w0 = 1.0 / sigma[row_all]
    weighted = A_all * w0[:, None]
    col = np.sqrt(np.mean(weighted**2, axis=0))
    floor = 10.0 / np.maximum(col, 1e-300)  # a β that moves the weighted current by 10 σ
    # a held β: its CAD value with 100 % uncertainty (a CAD zero: the floor's)
    held_sd = np.where(beta_cad != 0, np.abs(beta_cad), floor)
    excited = _excited_in_order(weighted, held_sd * col, tolerance, EXCITATION_TOLERANCE)
    held = ~excited
    s = np.maximum(np.abs(beta_cad), 0.0)
    s = np.where(excited, np.maximum(s, floor), s)
    s = np.where(s > 0, s, 1.0)
    # a shared parameter whose columns the excited β's and the friction reproduce (a coupled
    # motor's cross inertia beside a link inertia of the same shape: two parallel axes) is not
    # told from the rigid body by the log: held at 0, its effect left in β (where the
    # controller, which models no coupled motor, wants it); ``shared_held``
    S_all = np.vstack(S)
    friction_blocks = np.zeros((y_all.size, 2 * n))
    for k in range(2):
        friction_blocks[np.arange(y_all.size), 2 * row_all + k] = Xf_all[:, k] * w0
    shared_held = np.zeros(q, bool)
    if q:
        stack = np.column_stack([weighted[:, excited], friction_blocks, S_all * w0[:, None]])
        order = np.concatenate([np.full(stack.shape[1] - q, 2.0), np.ones(q)])
        shared_held = ~_excited_in_order(stack, order, tolerance, EXCITATION_TOLERANCE)[-q:]
    keep = ~shared_held
    problem = _Problem(
        A_all, Xf_all, y_all, row_all, key_all, n, held, beta_cad, s, gain_prior, S_all[:, keep]
    )
    problem.held_sd = held_sd
    problem.eps = (E_all, np.array(eps_rows, int), eps_precision)
    z = problem.start()
    lam = 1e-6
    for _ in range(2):  # the weights from the whole-arm residual, once
        z = problem.solve(z, sigma, lam)
        lam, cv = problem.cross_validate(z, sigma, folds)
        z = problem.solve(z, sigma, lam)
        sigma[live] = np.maximum(_row_std(problem, z, live), 1e-300)
    raw = problem
    if whiten > 0:
        # feasible GLS: each row's residual colour (an AR model of it) taken out of its
        # columns and current, the fit repeated on the whitened rows
        res = problem.residual(z)
        samples = np.ones(y_all.size, bool)
        Aw, Xw, yw, Sw = A_all.copy(), Xf_all.copy(), y_all.copy(), S_all[:, keep].copy()
        Ew = E_all.copy()
        for i in live:
            idx = np.flatnonzero(row_all == i)
            # contiguous runs of the row's samples (a log, or its fitted part), each whitened
            # by its own residual's AR model (the row's pooled one when too short for it)
            cut = np.flatnonzero(np.diff(key_all[idx]) != 1) + 1
            runs = np.split(np.arange(idx.size), cut)
            pooled = _ar_whitener([res[idx][r] for r in runs], whiten, whiten_floor)
            for run in runs:
                j = idx[run]
                a = pooled
                if run.size >= 50 * whiten:  # enough for the largest order
                    a = _ar_whitener([res[j]], whiten, whiten_floor)
                for M in (Aw, Xw, yw, Sw, Ew):
                    if M.size == 0:
                        continue
                    M[j] = scipy.signal.lfilter(np.concatenate([[1.0], -a]), [1.0], M[j], axis=0)
                samples[j[: a.size]] = False
        A_all, Xf_all, y_all = Aw[samples], Xw[samples], yw[samples]
        key_all, row_all = key_all[samples], row_all[samples]
        problem = _Problem(
            A_all, Xf_all, y_all, row_all, key_all, n, held, beta_cad, s, gain_prior, Sw[samples]
        )
        problem.held_sd = held_sd
        problem.eps = (Ew[samples], np.array(eps_rows, int), eps_precision)
        for _ in range(2):
            sigma[live] = np.maximum(_row_std(problem, z, live), 1e-300)
            z = problem.solve(z, sigma, lam)
            lam, cv = problem.cross_validate(z, sigma, folds)
            z = problem.solve(z, sigma, lam)
    cov, segments = problem.covariance(z, sigma, lam, segment_factor, min_segments)
    eps_std = np.zeros(n)
    eps_std[eps_rows] = problem.eps_std
    told = problem.eps_std <= EPS_LINEAR_SIGMA
    if not told.all():  # an ε the log does not tell: its column's first order is no model
        E, which, precision = problem.eps
        problem.eps = (E[:, told], which[told], precision[told])
        cov, segments = problem.covariance(z, sigma, lam, segment_factor, min_segments)
    beta, ell, f, estimated = problem.split(z)
    shared = np.zeros(q)
    shared[keep] = estimated
    r_full = r + 3 * n + q
    if shared_held.any():  # the held shared parameters' rows and columns: zero
        index = np.concatenate([np.arange(r + 3 * n), r + 3 * n + np.flatnonzero(keep)])
        full = np.zeros((r_full, r_full))
        full[np.ix_(index, index)] = cov
        cov = full
    # the noise model reported: the residual of the rows as filtered (not the whitened
    # innovations), what a prediction of the filtered current is compared with
    noise = np.full(n, np.nan)
    noise[live] = _row_std(raw, z, live)
    gain = np.exp(ell)
    # α_ak,i = k_i T_i β / K_N0,i and its Jacobian in (β, ln k)
    m_total = base.T.shape[0]
    alpha = np.zeros(m_total)
    J = np.zeros((m_total, r_full))
    for i, sl in enumerate(row_slices):
        Ti = base.T[sl] / KN0[i]
        alpha[sl] = gain[i] * Ti @ beta
        J[sl, :r] = gain[i] * Ti
        J[sl, r + i] = alpha[sl]
    acov = J @ cov @ J.T
    names = tuple(base.names[k] for k in np.flatnonzero(held))
    return BaseFit(
        beta=beta,
        beta_cad=beta_cad.copy(),
        gain=gain,
        friction=f.reshape(n, 2),
        covariance=cov,
        alpha_ak=alpha,
        alpha_ak_covariance=0.5 * (acov + acov.T),
        residual_std=noise,
        prior_weight=float(lam),
        cv=cv,
        held=held,
        unexcited=names,
        segments=segments,
        shared=shared,
        shared_names=tuple(shared_names),
        shared_held=shared_held,
        coulomb_smoothing_std=eps_std,
    )


# --------------------------------------------------------------------------- helpers


class _Problem:
    """The penalised, weighted bilinear least squares of :func:`fit_base_parameters` in the
    variables z = [β/s (r); g (n − 1), ln k = Q g; friction (2n); shared (q)] (β scaled by
    the prior's scale s; the shared parameters' columns ``S`` scaled by k like A's)."""

    def __init__(self, A, Xf, y, row, key, n, held, beta_cad, s, gain_prior, S=None):
        self.A, self.Xf, self.y, self.row, self.key = A, Xf, y, row, key
        self.S = np.zeros((y.size, 0)) if S is None else S
        self.q = self.S.shape[1]
        self.n, self.held, self.cad, self.s = n, held, beta_cad, s
        self.r = A.shape[1]
        self.gain_prior = gain_prior
        # ln k = Q g with g (n − 1): the gauge Σ ln k_i = 0 (the common scale of K_N and the
        # inertias, which no current tells, is K_N0's geometric mean)
        Q = np.linalg.qr(np.column_stack([np.ones(n), np.eye(n)[:, : n - 1]]))[0][:, 1:]
        self.Q = Q if n > 1 else np.zeros((1, 0))
        self.ng = self.Q.shape[1]
        self.p = self.r + self.ng + 2 * n + self.q
        # the Coulomb columns' derivatives in ln ε (M, e) and their rows (e,): the searched
        # ε's, parameters of the covariance only (the fit holds them at the search's values)
        self.eps = (np.zeros((y.size, 0)), np.zeros(0, int), np.zeros(0))
        self.eps_std = np.zeros(0)

    def split(self, z):
        """(β, ln k, friction (2n,), shared (q,)) of z."""
        r, g, f = self.r, self.ng, self.r + self.ng + 2 * self.n
        return self.s * z[:r], self.Q @ z[r : r + g], z[r + g : f], z[f:]

    def jacobian_ell(self):
        """∂(β, ln k, friction, shared)/∂z (r + 3n + q, p)."""
        r, n, g = self.r, self.n, self.ng
        D = np.zeros((r + 3 * n + self.q, self.p))
        D[:r, :r] = np.diag(self.s)
        D[r : r + n, r : r + g] = self.Q
        D[r + n :, r + g :] = np.eye(2 * n + self.q)
        return D

    def start(self):
        z = np.zeros(self.p)
        z[: self.r] = self.cad / self.s
        return z

    def _prediction(self, z):
        """(k per sample (M,), the rigid body's and shared parameters' part (M,), the whole
        prediction (M,) [A]) at z."""
        beta, ell, f, shared = self.split(z)
        k = np.exp(ell)[self.row]
        pred_rb = self.A @ beta + self.S @ shared
        fr = f.reshape(self.n, 2)[self.row]
        return k, pred_rb, k * pred_rb + np.sum(self.Xf * fr, axis=1)

    def _cost(self, z, sigma, P, centre):
        """The penalised cost at z: Σ weighted residual² + Σ P (z − centre)² (inf if not
        finite)."""
        with np.errstate(over="ignore", invalid="ignore"):
            res = (self.y - self._prediction(z)[2]) / sigma[self.row]
            cost = float(res @ res + np.sum(P * (z - centre) ** 2))
        return cost if math.isfinite(cost) else math.inf

    def _jacobian(self, z, sigma, held_columns=False):
        """Weighted residual (M,) and its Jacobian (M, p) at z (the held β's columns zero,
        or as they are with ``held_columns``)."""
        k, pred_rb, pred = self._prediction(z)
        w = 1.0 / sigma[self.row]
        res = w * (self.y - pred)
        M = self.y.size
        J = np.zeros((M, self.p))
        J[:, : self.r] = (w * k)[:, None] * self.A * self.s
        idx = np.arange(M)
        J[:, self.r : self.r + self.ng] = (w * k * pred_rb)[:, None] * self.Q[self.row]
        g = self.r + self.ng
        J[idx, g + 2 * self.row] = w * self.Xf[:, 0]
        J[idx, g + 2 * self.row + 1] = w * self.Xf[:, 1]
        J[:, g + 2 * self.n :] = (w * k)[:, None] * self.S
        if not held_columns:
            J[:, : self.r][:, self.held] = 0.0
        return res, J

    def _prior(self, lam):
        """The priors' precision (p,) on z and their centre."""
        P = np.zeros(self.p)
        P[: self.r] = lam
        P[: self.r][self.held] = 1.0  # a dummy: held entries do not move
        P[self.r : self.r + self.ng] = 1.0 / self.gain_prior**2
        centre = self.start()
        return P, centre

    def solve(self, z, sigma, lam, iterations=30):
        """Gauss–Newton on the penalised cost from z, each step halved until the cost does
        not rise (a backtracking line search: from a start far from the data — the CAD
        model without a 7 kg payload on the iiwa's fast excitation — the full step of the
        bilinear k·β overshoots, ln k by 5 and then 600, and the iteration diverged)."""
        P, centre = self._prior(lam)
        z = z.copy()
        z[: self.r][self.held] = centre[: self.r][self.held]
        for _ in range(iterations):
            res, J = self._jacobian(z, sigma)
            cost = float(res @ res + np.sum(P * (z - centre) ** 2))
            H = J.T @ J + np.diag(P)
            g = J.T @ res - P * (z - centre)
            step = _solve_psd(H, g)
            step[: self.r][self.held] = 0.0
            # the full step unless it raises the cost (beyond round-off): halve it until not
            t = 1.0
            while t > 1e-6 and self._cost(z + t * step, sigma, P, centre) > cost * (1 + 1e-9):
                t *= 0.5
            if t <= 1e-6:
                break  # no descent along the step: z is the minimum to round-off
            z = z + t * step
            if t == 1.0 and np.max(np.abs(step)) < 1e-10 * max(1.0, float(np.max(np.abs(z)))):
                break
        return z

    def residual(self, z):
        """Unweighted residual (M,) [A]."""
        res, _ = self._jacobian(z, np.ones(self.n))
        return res

    def cross_validate(self, z, sigma, folds):
        """λ minimising the blocked cross-validation error of the problem linearised at z:
        the log's time axis cut into ``folds`` contiguous blocks, each predicted by the fit
        to the others, over a grid λ ∈ 10^[-8, 4] (in units of the weighted data's
        curvature per scaled parameter)."""
        res, J = self._jacobian(z, sigma)
        t = res + J @ z  # the linearised problem: t ≈ J z
        order = np.argsort(self.key, kind="stable")
        edges = np.linspace(0, order.size, folds + 1).astype(int)
        fold = np.empty(self.key.size, int)
        for f in range(folds):
            fold[order[edges[f] : edges[f + 1]]] = f
        # keep the rows of one instant together
        uniq, inv = np.unique(self.key, return_inverse=True)
        first = np.zeros(uniq.size, int)
        first[inv[::-1]] = fold[::-1]
        fold = first[inv]
        G = [J[fold == f].T @ J[fold == f] for f in range(folds)]
        b = [J[fold == f].T @ t[fold == f] for f in range(folds)]
        G_all, b_all = sum(G), sum(b)
        _, centre = self._prior(1.0)
        grid = 10.0 ** np.arange(-8.0, 4.01, 0.5)
        scores = []
        for lam in grid:
            P, _ = self._prior(lam)
            err = 0.0
            for f in range(folds):
                H = G_all - G[f] + np.diag(P)
                zf = _solve_psd(H, b_all - b[f] + P * centre)
                e = t[fold == f] - J[fold == f] @ zf
                err += float(e @ e)
            scores.append(err)
        k = int(np.argmin(scores))
        return float(grid[k]), [[float(a), float(b_)] for a, b_ in zip(grid, scores, strict=True)]

    def _eps_jacobian(self, z, sigma):
        """The weighted prediction's derivative in the searched ln ε's (M, e): each row's
        Coulomb coefficient times its column's derivative."""
        E, rows, _ = self.eps
        f = self.split(z)[2].reshape(self.n, 2)
        return E * (f[rows, 1] / sigma[rows])[None, :]

    def covariance(self, z, sigma, lam, factor, min_segments):
        """H⁻¹ (S + Λ) H⁻¹ (module docstring) in the unscaled variables (β, ln k, friction),
        with the searched ln ε's as parameters beside z (their priors' precision in Λ) and
        marginalised."""
        P, _ = self._prior(lam)
        res, J = self._jacobian(z, sigma)
        p = self.p
        n_eps = self.eps[1].size
        if n_eps:
            J = np.column_stack([J, self._eps_jacobian(z, sigma)])
            P = np.concatenate([P, self.eps[2]])
        H = J.T @ J + np.diag(P)
        uniq, inv = np.unique(self.key, return_inverse=True)
        # segments of the summed weighted residual's correlation length
        e = np.zeros(uniq.size)
        np.add.at(e, inv, res)
        edges, corr = batch_edges(e, factor, min_segments)
        count = edges.size - 1
        Hinv = _inverse_psd(H)
        # each segment's score at the fit that leaves the segment out (the jackknife's,
        # CR3): J_gᵀ (I − L_g)⁻¹ r_g, L_g = J_g H⁻¹ J_gᵀ its leverage. The score at the fit
        # itself (CR0) is shrunk by the fit to that segment: with 70 parameters over 25
        # segments of a narrow-band log (the UR5's 8 s excitation, 200 samples a row after
        # the 12 Hz band's decimation) the intervals covered 80 % of the truths, 93 % with it
        seg = np.searchsorted(edges, inv, side="right") - 1
        order = np.argsort(seg, kind="stable")
        bounds = np.searchsorted(seg[order], np.arange(count + 1))
        sums = np.zeros((count, p + n_eps))
        leverage_max = 0.0
        C, C_inverse = _factor_psd(H)
        for g in range(count):
            idx = order[bounds[g] : bounds[g + 1]]
            Jg, rg = J[idx], res[idx]
            # L_g ≤ I (H ≥ J_gᵀJ_g); at 1 a segment alone tells a direction (the prior
            # bounds it): its factor 1/(1 − λ) capped at 100
            if idx.size <= p + n_eps:  # in the segment's space: L_g's eigenvectors
                leverage, V = np.linalg.eigh(Jg @ Hinv @ Jg.T)
                keep = np.clip(1.0 - leverage, 1e-2, 1.0)
                sums[g] = Jg.T @ (V @ ((V.T @ rg) / keep))
            else:  # in the parameters': J_gᵀ f(L_g) = C f(C⁻¹ A_g C⁻ᵀ) C⁻¹ J_gᵀ, A_g = J_gᵀJ_g
                W = C_inverse @ Jg.T
                leverage, U = np.linalg.eigh(W @ W.T)
                keep = np.clip(1.0 - leverage, 1e-2, 1.0)
                sums[g] = C @ (U @ ((U.T @ (W @ rg)) / keep))
            leverage_max = max(leverage_max, float(leverage[-1]))
        S = sums.T @ sums * max(count - 1, 1) / max(count, 1)
        cov = Hinv @ (S + np.diag(P)) @ Hinv
        # the priors' pull, H⁻¹Λ(z − centre), is a bias the sandwich does not see: counted
        # in the covariance (its mean square error), so a prior the cross-validation weights
        # does not make the intervals overconfident
        _, centre = self._prior(lam)
        bias = Hinv @ (P * np.concatenate([z - centre, np.zeros(n_eps)]))
        bias[: self.r][self.held] = 0.0
        cov = cov + np.outer(bias, bias)
        held = np.flatnonzero(self.held)
        cov[held, :] = 0.0
        cov[:, held] = 0.0
        if held.size:
            # a held β is not known: its CAD value's uncertainty (held_sd) reaches every
            # estimate that takes up what its column would have explained, ∂ẑ/∂z_h =
            # −H⁻¹Jᵀ J_h (the xArm7's J[joint2] took up the held Izz[link2] group's payload,
            # +110 % with a σ of 0.2 % that did not see it)
            _, J_all = self._jacobian(z, sigma, held_columns=True)
            G = -Hinv @ (J.T @ J_all[:, held])
            G[held, :] = 0.0
            G[held, np.arange(held.size)] = 1.0
            sd_z = self.held_sd[held] / self.s[held]
            cov = cov + (G * sd_z**2) @ G.T
        self.eps_std = np.sqrt(np.maximum(np.diag(cov)[p:], 0.0))
        cov = cov[:p, :p]  # the ln ε's marginalised
        D = self.jacobian_ell()
        cov = D @ cov @ D.T
        return 0.5 * (cov + cov.T), {
            "count": int(count),
            "length": int(uniq.size // count),
            "correlation": int(corr),
            "leverage_max": leverage_max,
        }


def batch_edges(e: np.ndarray, factor: float, min_segments: int) -> tuple[np.ndarray, int]:
    """(edges, corr): the edges (count + 1,) of the contiguous segments over which batch
    means of a series correlated like ``e`` (N,) are taken — ``factor`` × its correlation
    length corr (samples: the first lag where the autocorrelation of e − mean falls below
    0.1; at most 200 and N/4) long, and at least ``min_segments`` of them (at most N)."""
    e = e - e.mean()
    denom = float(e @ e) or 1.0
    corr = min(200, e.size // 4)
    for lag in range(1, min(200, e.size // 4)):
        if float(e[lag:] @ e[:-lag]) / denom < 0.1:
            corr = lag
            break
    length = max(int(math.ceil(factor * corr)), 1)
    count = max(min(min_segments, e.size), e.size // length)
    return np.linspace(0, e.size, count + 1).astype(int), corr


def _row_std(problem, z, rows):
    """Each of ``rows``' residual σ at z [A]: √(Σr²/(N_i − 3)), the row's friction and gain
    counted out."""
    res = problem.residual(z)
    out = []
    for i in rows:
        ri = res[problem.row == i]
        out.append(math.sqrt(float(ri @ ri) / max(ri.size - 3, 1)))
    return np.asarray(out)


def _ar_whitener(runs, order, floor):
    """The AR prediction coefficients a (p,) of a residual given as its contiguous runs (a
    list of (N_k,) arrays): Yule–Walker on their pooled autocovariance, its lag 0 raised by
    ``floor`` (a white floor of that share under the residual's spectrum, so that no band is
    amplified by more than 1/√floor), the order p ≤ ``order`` the one of least AIC,
    N·ln σ²_p + 2p (σ²_p the order's prediction-error variance). The whitening filter is
    w_t = e_t − Σ_k a_k e_{t−k}."""
    acov = np.zeros(order + 1)
    count = 0
    for e in runs:
        if e.size <= order:
            continue
        x = e - e.mean()
        for k in range(order + 1):
            acov[k] += float(x[k:] @ x[: x.size - k])
        count += x.size
    if not count or acov[0] <= 0:
        return np.zeros(0)
    acov /= count
    acov[0] *= 1.0 + floor
    best, best_aic = np.zeros(0), count * math.log(acov[0])
    for p in range(1, order + 1):
        a = scipy.linalg.solve_toeplitz(acov[:p], acov[1 : p + 1])
        var = float(acov[0] - a @ acov[1 : p + 1])
        if not var > 0:
            break
        aic = count * math.log(var) + 2 * p
        if aic < best_aic:
            best, best_aic = a, aic
    return best


def _factor_psd(H):
    """(C, C⁺) with H = C Cᵀ (H symmetric positive semi-definite): Cholesky's lower factor and
    its inverse, or, where H is singular (a dead row's friction: no column and no prior), the
    eigen-decomposition's V √Λ and its pseudo-inverse (the null directions dropped)."""
    try:
        C = scipy.linalg.cholesky(H, lower=True)
        return C, scipy.linalg.solve_triangular(C, np.eye(H.shape[0]), lower=True)
    except scipy.linalg.LinAlgError:
        w, V = np.linalg.eigh(0.5 * (H + H.T))
        live = w > 1e-12 * max(float(w[-1]), 1e-300)
        root = np.sqrt(np.where(live, w, 0.0))
        inverse = np.where(live, 1.0 / np.where(live, root, 1.0), 0.0)
        return V * root, (V * inverse).T


def _solve_psd(H, g):
    try:
        c = scipy.linalg.cho_factor(H)
        return scipy.linalg.cho_solve(c, g)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(H, g, rcond=None)[0]


def _inverse_psd(H):
    w, V = np.linalg.eigh(0.5 * (H + H.T))
    keep = w > 1e-12 * w.max()
    return (V[:, keep] / w[keep]) @ V[:, keep].T


def dependent_columns(X: np.ndarray, tolerance: float) -> np.ndarray:
    """The columns of X (K, p) removed by an ABSOLUTE rank test: a QR factorisation with
    column pivoting of the unscaled columns, the pivots after the first whose |R_kk| (the
    part of that column independent of the columns before it) is at most ``tolerance`` × the
    largest column norm. Not normalised column by column, so a numerically zero column
    (norm 1e-11 beside 6) is found however it is scaled. Returns the indices (sorted)."""
    X = np.asarray(X, float)
    p = X.shape[1]
    top = float(np.max(np.linalg.norm(X, axis=0), initial=0.0)) if X.size else 0.0
    if p == 0 or not top > 0:
        return np.arange(p)
    _, R, piv = scipy.linalg.qr(X, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int(np.sum(diag > tolerance * top))
    return np.sort(piv[rank:]).astype(int)


def _excited_in_order(
    X: np.ndarray, priority: np.ndarray, tolerance: float, relative: float
) -> np.ndarray:
    """(p,) bool: the columns of X (K, p) that are excited, taken in order of decreasing
    ``priority``: the part of each column that the columns before it do not reproduce (|R_kk|
    of an unpivoted QR in that order, Gram–Schmidt) above ``tolerance`` × the largest column
    norm (the absolute test of :func:`dependent_columns`) and above ``relative`` × its own
    norm. Of a near-collinear group the one of least priority is the one found dependent (here:
    the β whose CAD uncertainty moves the current least is held at CAD, the others
    estimated), where a pivoted QR would pick by column norm alone."""
    p = X.shape[1]
    keep = np.zeros(p, bool)
    norms = np.linalg.norm(X, axis=0)
    top = float(norms.max(initial=0.0))
    live = np.flatnonzero(norms > 0)
    if not live.size:
        return keep
    order = live[np.argsort(-np.asarray(priority, float)[live], kind="stable")]
    diag = np.abs(np.diag(np.linalg.qr(X[:, order], mode="r")))
    keep[order] = (diag > tolerance * top) & (diag > relative * norms[order])
    return keep


def _independent(X, tolerance):
    """(p,) bool: the columns of X that :func:`dependent_columns` keeps."""
    keep = np.ones(X.shape[1], bool)
    keep[dependent_columns(X, tolerance)] = False
    return keep
