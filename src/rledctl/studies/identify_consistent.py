"""The physically consistent estimate: link parameters with pseudo-inertia ⪰ 0 (an SDP).

The per-row fit of :func:`~rledctl.studies.identify.identify` estimates α_ak freely; some of
its values may belong to no physical arm (a link of negative mass, an inertia violating the
triangle inequalities). Here the full parameters θ = [π; J] (ten per link in Pinocchio's
order, the inertia about the link frame's origin, then the rotor inertias) are estimated
instead, through the regressor's own map α_a = E·θ (symbolic/regressor.py,
``AugmentedRegressor.combination``) and α_ak,i = k_i α_a,i / K_N0,i (eq. (5); k_i the gain)::

    min  Σ_i ‖(X_i [k_i E_i θ / K_N0,i; f_i] − y_i) / σ_i‖² / N_i
         + ρ · λ̄ · ‖(θ − θ_CAD) / s‖²
    s.t. P_j(π_j) = [[½ tr(Ī_j)·1 − Ī_j, h_j], [h_jᵀ, m_j]] ⪰ 0 per link,   J ≥ 0,

the linear matrix inequality of Wensing, Kim and Slotine (2017) (P_j ⪰ 0 ⇔ a positive
mass distribution has those parameters), X_i, y_i the same filtered rows as the free fit
(reduced by a QR to m_i + 2 equations each), σ_i its residual σ, λ̄ the smallest eigenvalue
of the data term in the scaled coordinates θ/s (s = max(|θ_CAD|, 1 % of its mean)) among
those the log informs (above 1e-9 × the largest), ρ = ``regularisation`` (default 1e-2):
the CAD values decide what the log does not and barely move what it does. Solved with cvxpy and
Clarabel (or SCS), the optional ``identify`` extra.

The rows are tied together through one set of link parameters, each row scaled by the
whole-arm fit's k̂_i = K_N0,i/K̂_N,i (:mod:`rledctl.studies.base_parameters`; 1 for the
per-row fit): the currents tell the torque constants' ratios, not their common scale
(docs/identification.md); a coupled drive's motor coefficients e (its rows'
``RowFit.shared``) are one set of variables of both its rows, k̂_i S_i e / K_N0,i, as in the
whole-arm fit. Works the same in the mechanics-only mode (no voltages).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from rledctl.errors import ConfigError

__all__ = ["consistent_estimate", "pseudo_inertia"]


def pseudo_inertia(pi: np.ndarray) -> np.ndarray:
    """The 4×4 pseudo-inertia of one link from its ten parameters [m, mc, Ī (xx, xy, yy, xz,
    yz, zz)] (Pinocchio's ``toDynamicParameters``, Ī about the frame origin) [kg, kg·m,
    kg·m²]: [[½tr(Ī)·1 − Ī, mc], [mcᵀ, m]]."""
    m, h = pi[0], np.asarray(pi[1:4])
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz = pi[4:10]
    inertia = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    sigma = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    out = np.zeros((4, 4))
    out[:3, :3], out[:3, 3], out[3, :3], out[3, 3] = sigma, h, h, m
    return out


def consistent_estimate(ident, regressor, prior_robot, actuators, regularisation: float = 1e-2):
    """The identification with α_ak (and friction) replaced by the physically consistent
    estimate (module docstring); ``ident.consistent`` records the solve.

    Args:
        ident: the free :class:`~rledctl.studies.identify.Identification` (its ``rows`` hold
            the filtered regressions).
        regressor: the :class:`~rledctl.symbolic.regressor.AugmentedRegressor`.
        prior_robot: the CAD model θ_CAD is taken from (its inertias; J from ``actuators.J0``).
        actuators: the nominal ActuatorSet (K_N0, J0).
        regularisation: ρ, the prior's weight relative to the data's mean curvature.

    Raises:
        ConfigError: cvxpy is not installed, or the solver fails.
    """
    try:
        import cvxpy as cp
    except ImportError:
        raise ConfigError(
            "identify --consistent needs cvxpy and a conic solver (pip install 'rledctl[identify]')"
        ) from None
    from rledctl.symbolic.regressor import full_parameters

    n = regressor.n
    E = regressor.combination
    KN0 = np.asarray(actuators.KN0, float)
    # the whole-arm fit's per-joint gains k_i = K_N0,i/K_N,i (1 without it): the rows are
    # tied through one set of link parameters, each row scaled by its torque constant
    fit = getattr(ident, "base_fit", None)
    gain = np.ones(n) if fit is None else np.asarray(fit.gain, float)
    sigma = None if fit is None else np.asarray(fit.residual_std, float)
    theta_cad = full_parameters(prior_robot.model, np.asarray(actuators.J0, float))
    p_full = theta_cad.size
    s = np.maximum(np.abs(theta_cad), 0.01 * float(np.mean(np.abs(theta_cad))) or 1.0)
    # the parameters several rows share (a coupled drive's motor, RowFit.shared), q of them
    q = max((f.shared[1].shape[1] for f in ident.rows if f.shared is not None), default=0)
    # those the whole-arm fit found not told from the rigid body: held at 0 here too
    held_shared = np.zeros(q, bool)
    if fit is not None and getattr(fit, "shared_held", None) is not None and q:
        held_shared = np.asarray(fit.shared_held, bool)
    # each row's filtered regression, reduced by a QR to its m_i + 2 (+ q) normal equations
    A_rows, b_rows = [], []
    for i, (sl, fit) in enumerate(zip(regressor.row_slices, ident.rows, strict=True)):
        X, y = fit.design, fit.target
        m = sl.stop - sl.start
        # columns in the variables z = [θ/s; f (2n); e (q)] (f_i: row i's two friction terms)
        M = np.zeros((X.shape[0], p_full + 2 * n + q))
        if X.shape[0] == 0:  # a dead channel's row: no data
            continue
        if fit.shared is not None:  # the motor's columns with the offset alone projected out
            X, S, y = fit.shared
            M[:, p_full + 2 * n :] = S * (gain[i] / KN0[i]) * ~held_shared
        M[:, :p_full] = X[:, :m] @ (E[sl] * gain[i] / KN0[i]) * s
        M[:, p_full + 2 * i : p_full + 2 * i + 2] = X[:, m:]
        noise = fit.residual_std if sigma is None or not np.isfinite(sigma[i]) else sigma[i]
        w = 1.0 / (max(noise, 1e-300) * np.sqrt(X.shape[0]))
        Q, R = np.linalg.qr(M * w)
        A_rows.append(R)
        b_rows.append(Q.T @ (y * w))
    A = np.vstack(A_rows)
    b = np.concatenate(b_rows)
    curvature = np.linalg.eigvalsh(A[:, :p_full].T @ A[:, :p_full])
    informed = curvature[curvature > 1e-9 * curvature.max()]
    lam = float(regularisation * max(informed.min(initial=0.0), 1e-300))
    z = cp.Variable(p_full + 2 * n + q)
    theta = cp.multiply(s, z[:p_full])
    objective = cp.sum_squares(A @ z - b) + lam * cp.sum_squares(z[:p_full] - theta_cad / s)
    constraints = [theta[10 * n :] >= 0]
    if held_shared.any():
        constraints.append(z[p_full + 2 * n + np.flatnonzero(held_shared)] == 0)
    for j in range(n):
        pi = theta[10 * j : 10 * j + 10]
        m, hx, hy, hz = pi[0], pi[1], pi[2], pi[3]
        Ixx, Ixy, Iyy, Ixz, Iyz, Izz = (pi[k] for k in range(4, 10))
        half = 0.5 * (Ixx + Iyy + Izz)
        P = cp.bmat(
            [
                [half - Ixx, -Ixy, -Ixz, hx],
                [-Ixy, half - Iyy, -Iyz, hy],
                [-Ixz, -Iyz, half - Izz, hz],
                [hx, hy, hz, m],
            ]
        )
        constraints.append(0.5 * (P + P.T) >> 0)
    problem = cp.Problem(cp.Minimize(objective), constraints)
    solver = None
    for name in ("CLARABEL", "SCS"):
        if name in cp.installed_solvers():
            solver = name
            break
    if solver is None:
        raise ConfigError("identify --consistent: no conic solver (install clarabel or scs)")
    try:
        problem.solve(solver=solver)
    except cp.error.SolverError as exc:
        raise ConfigError(f"identify --consistent: the {solver} solve failed ({exc})") from None
    if problem.status not in ("optimal", "optimal_inaccurate") or z.value is None:
        raise ConfigError(f"identify --consistent: the SDP is {problem.status}")
    theta_hat = s * np.asarray(z.value[:p_full])
    friction = np.asarray(z.value[p_full : p_full + 2 * n]).reshape(n, 2)
    alpha = (E @ theta_hat) * regressor.expand_rows(gain / KN0)
    if ident.held is not None:  # structurally zero / unexcited / dead: the nominal values
        alpha = np.where(ident.held, ident.alpha_ak, alpha)
    eig = [
        float(np.linalg.eigvalsh(pseudo_inertia(theta_hat[10 * j : 10 * j + 10])).min())
        for j in range(n)
    ]
    shift = np.abs(alpha - ident.alpha_ak) / np.maximum(ident.alpha_ak_std, 1e-300)
    record = {
        "solver": solver,
        "status": problem.status,
        "regularisation": regularisation,
        "prior_weight": lam,
        "theta": theta_hat.tolist(),
        "theta_names": list(regressor.full_names),
        "min_pseudo_inertia_eigenvalue": eig,
        "max_shift_in_sigma": float(shift.max()),
        "free_alpha_ak": ident.alpha_ak.tolist(),
        "torque_constant_ratio": gain.tolist(),
        # the coupled drives' motor coefficients, shared by their rows (torque domain)
        "shared": np.asarray(z.value[p_full + 2 * n :]).tolist(),
    }
    return replace(
        ident,
        alpha_ak=alpha,
        viscous=friction[:, 0].copy(),
        coulomb=friction[:, 1].copy(),
        consistent=record,
    )
