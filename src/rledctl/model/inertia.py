"""Physical consistency of a link's rotational inertia, and its nearest consistent inertia.

A URDF gives each link's rotational inertia I (3 × 3, symmetric, about the centre of mass,
in the <inertial> frame). A rigid body has one only if its principal moments d₁ ≤ d₂ ≤ d₃
satisfy the triangle inequality d₃ ≤ d₁ + d₂ (which implies d ≥ 0): equivalently, its second
moment of mass Σ = ½ tr(I)·1 − I = ∫ r rᵀ dm is positive semidefinite (σ₃ = ½(d₁ + d₂ − d₃)
is the smallest eigenvalue of Σ), which with m ≥ 0 is the whole of the pseudo-inertia
condition of Wensing, Kim & Slotine (2017) for an inertia given about the centre of mass.

Exporters round, and some files carry placeholders, so real files break the inequality:
the xArm6 of pybullet_data by 0.74 % (link2) and 15.6 % (link3). Such an inertia is still
positive definite, so every rigid-body algorithm runs on it (what Pinocchio, PyBullet and
Gazebo simulate); :func:`triangle_violation` measures it and
:func:`nearest_consistent_inertia` projects it (docs/robot_files.md says why that one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "TRIANGLE_RTOL",
    "InertiaBalance",
    "TriangleViolation",
    "balance_link_inertia",
    "nearest_consistent_inertia",
    "triangle_violation",
]

#: Relative tolerance (of the largest principal moment) below which an excess d₃ − d₁ − d₂
#: is rounding, not a violation: a thin rod or plate sits on the boundary.
TRIANGLE_RTOL = 1e-6


@dataclass(frozen=True)
class TriangleViolation:
    """A link whose principal moments break the triangle inequality.

    Attributes:
        link: the URDF link name.
        moments: (3,) principal moments d₁ ≤ d₂ ≤ d₃ [kg·m²].
        excess: d₃ − d₁ − d₂ > 0 [kg·m²].
        percent: 100 · excess / (d₁ + d₂) (∞ when d₁ + d₂ = 0): how much the largest moment
            exceeds the sum of the others.
    """

    link: str
    moments: tuple[float, float, float]
    excess: float
    percent: float

    def describe(self) -> str:
        """``'link2' by 0.74 % (0.0269 > 0.00306 + 0.0236 kg·m²)``."""
        d1, d2, d3 = self.moments
        return f"'{self.link}' by {self.percent:.3g} % ({d3:.3g} > {d1:.3g} + {d2:.3g} kg·m²)"


@dataclass(frozen=True)
class InertiaBalance:
    """What ``balance_inertia`` changed on one link.

    Attributes:
        link: the URDF link name.
        before, after: (3,) principal moments [kg·m²], ascending, about the same principal
            axes (mass, centre of mass and axes are unchanged).
        change: ‖I_after − I_before‖_F = excess/√3 [kg·m²].
        relative: change / ‖I_before‖_F.
    """

    link: str
    before: tuple[float, float, float]
    after: tuple[float, float, float]
    change: float
    relative: float

    def describe(self) -> str:
        """``'link2' 0.00306, 0.0236, 0.0269 → 0.00312, 0.0237, 0.0268 kg·m² (0.29 %)``."""
        b = ", ".join(f"{x:.4g}" for x in self.before)
        a = ", ".join(f"{x:.4g}" for x in self.after)
        return f"'{self.link}' {b} → {a} kg·m² (‖ΔI‖ {100 * self.relative:.2g} %)"


def triangle_violation(link: str, inertia: np.ndarray) -> TriangleViolation | None:
    """The triangle-inequality violation of a positive-semidefinite ``inertia`` (3, 3)
    [kg·m²], or None when d₃ ≤ d₁ + d₂ within :data:`TRIANGLE_RTOL` · d₃."""
    d = np.linalg.eigvalsh(np.asarray(inertia, float))
    excess = float(d[2] - d[0] - d[1])
    if excess <= TRIANGLE_RTOL * max(abs(float(d[2])), 0.0):
        return None
    rest = float(d[0] + d[1])
    percent = 100.0 * excess / rest if rest > 0 else math.inf
    return TriangleViolation(link, (float(d[0]), float(d[1]), float(d[2])), excess, percent)


def nearest_consistent_inertia(inertia: np.ndarray) -> np.ndarray:
    """The physically consistent rotational inertia nearest ``inertia`` (3, 3) [kg·m²] in the
    Frobenius norm (``inertia`` itself when it is consistent).

    With principal moments d₁ ≤ d₂ ≤ d₃ and excess e = d₃ − d₁ − d₂ > 0, the result has the
    same principal axes and the moments (d₁ + e/3, d₂ + e/3, d₃ − e/3): the projection of d
    onto the half-space d₃ ≤ d₁ + d₂ (along its normal (−1, −1, 1)), which satisfies the
    other two inequalities, hence is the projection onto the whole consistent cone; and since
    that cone is a permutation-invariant convex set of eigenvalue vectors, the matrix with
    the projected eigenvalues on the same eigenvectors is the nearest consistent matrix
    (Lewis, 1996). ‖ΔI‖_F = e/√3; the trace grows by e/3; d₃ = d₁ + d₂ afterwards (on the
    boundary: the smallest change, not a margin). A positive-semidefinite input is assumed
    (the URDF checks refuse negative moments first).
    """
    inertia = np.asarray(inertia, float)
    d, R = np.linalg.eigh(0.5 * (inertia + inertia.T))
    excess = d[2] - d[0] - d[1]
    if excess <= 0:
        return inertia.copy()
    d = d + (excess / 3.0) * np.array([1.0, 1.0, -1.0])
    out = (R * d) @ R.T
    return 0.5 * (out + out.T)


def balance_link_inertia(link: str, inertia: np.ndarray) -> tuple[np.ndarray, InertiaBalance]:
    """``(nearest_consistent_inertia(inertia), the record of the change)`` for ``link``."""
    inertia = np.asarray(inertia, float)
    after = nearest_consistent_inertia(inertia)
    change = float(np.linalg.norm(after - inertia))
    norm = float(np.linalg.norm(inertia))
    moments = tuple(float(x) for x in np.linalg.eigvalsh(inertia))
    new = tuple(float(x) for x in np.linalg.eigvalsh(after))
    return after, InertiaBalance(link, moments, new, change, change / norm if norm else 0.0)
