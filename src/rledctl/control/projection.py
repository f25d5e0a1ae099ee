"""The projection operator Proj of eq. (11) onto the box Π, and its discrete-time realisation.

Π = {α | θ_i,min ≤ α_i ≤ θ_i,max} is a box (the paper writes strict inequalities; the
operator acts on the boundary, so rledctl uses the closed box). Two forms:

- :func:`project` is the continuous-time Proj(α̂, y) of eq. (11) applied to an update
  direction y = −σ Φaᵀ z: it zeroes the components that would push α̂ out of Π through a
  face it is on, and leaves the others unchanged.
- :func:`box_project` is the discrete-time realisation used after each update of α̂:
  α̂_k = clip(α̂_{k−1} + Δα, θ_min, θ_max), the Euclidean (and, for any positive diagonal
  Λ, the Λ-weighted) projection onto Π.

The paper's three properties, for p, p* ∈ Π and Λ positive definite *diagonal* (the box
operator acts component-wise; the proof uses Λ = K_Na, which is diagonal — for a general
non-diagonal Λ property 3 does not hold for a box):

1. α̂(t) ∈ Π for all t if α̂(0) ∈ Π;
2. ‖Proj(p, y)‖ ≤ ‖y‖ (indeed |Proj(p, y)_i| ≤ |y_i| for every i);
3. −(p − p*)ᵀ Λ Proj(p, y) ≥ −(p − p*)ᵀ Λ y.

Their discrete counterparts for :func:`box_project` with x = p + Δ: (1) clip(x) ∈ Π;
(2) ‖clip(x) − p‖ ≤ ‖Δ‖ (non-expansive); (3) (clip(x) − p*)ᵀΛ(clip(x) − p*) ≤
(x − p*)ᵀΛ(x − p*), so the projection never increases the parameter term of the
Lyapunov function (26).
"""

from __future__ import annotations

import numpy as np

__all__ = ["project", "box_project"]


def project(
    alpha_hat: np.ndarray, y: np.ndarray, theta_min: np.ndarray, theta_max: np.ndarray
) -> np.ndarray:
    """Proj(α̂, y) of eq. (11): y with the outward components on the boundary of Π zeroed.

    Component i is 0 if α̂_i ≥ θ_i,max and y_i > 0, or α̂_i ≤ θ_i,min and y_i < 0 (with
    y = −σΦaᵀz these are the paper's cases "α̂ = θmax and σ(Φaᵀz)_i < 0" and "α̂ = θmin and
    σ(Φaᵀz)_i > 0"); otherwise it is y_i. Properties 1)–3) of the module docstring hold.

    Args:
        alpha_hat: current estimate α̂ (p,).
        y: unprojected update direction, e.g. −σΦaᵀz (p,) [unit of α̂ per s].
        theta_min, theta_max: bounds of Π (p,).

    Returns:
        A new (p,) array: the projected direction.
    """
    alpha_hat = np.asarray(alpha_hat, dtype=float)
    out = np.array(y, dtype=float)
    outward = ((alpha_hat >= theta_max) & (out > 0.0)) | ((alpha_hat <= theta_min) & (out < 0.0))
    out[outward] = 0.0
    return out


def box_project(
    p: np.ndarray, theta_min: np.ndarray, theta_max: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
    """clip(p, θ_min, θ_max): the discrete-time realisation of Proj (eq. (11)) after an update.

    The closest point of Π to p in the Euclidean norm (and in any Λ-norm with Λ positive
    diagonal), component-wise: min(max(p_i, θ_i,min), θ_i,max). Properties (1)–(3) of the
    module docstring (discrete form) hold.

    Args:
        p: the updated estimate before projection (p,).
        theta_min, theta_max: bounds of Π (p,), θ_min ≤ θ_max.
        out: optional array to write into (may be ``p`` itself: in place, no allocation).

    Returns:
        The projected (p,) array (``out`` if given).
    """
    if out is None:
        out = np.array(p, dtype=float)
    elif out is not p:
        out[...] = p
    np.maximum(out, theta_min, out=out)
    np.minimum(out, theta_max, out=out)
    return out
