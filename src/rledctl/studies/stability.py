"""Sampled-data stability of the hybrid loop: the closed loop linearised over one sample Ts.

:func:`sampled_data_eigenvalues` returns, at static points q_d(t_j), the eigenvalues of
the one-sample map (controller ``step``, plant RK4 over Ts, ``step``) for the models (a),
(b) and (b) with k = 0 below; :func:`rledctl.studies.check.check_scenario` turns them into its
``stability_perfect_current`` and ``stability_electrics`` findings.

Method. At ``points`` times t_j evenly spread over the run (``check_scenario``),
the loop is linearised about the *static* point q* = q_d(t_j) with the controller's
trajectory frozen at q_d ≡ q*, q̇_d = q̈_d = 0 (as in robots/two_link/README.md). This
is an exact equilibrium of the sampled loop: q̇ = 0, I* = Φa(q*, 0, 0) α_ak (the true
gravity current, K_N I* = G(q*)), q̃ = 0, w̄ = 0, α̂ = α_ak (in the interior of Π: the
projection is inactive). The speed-dependent terms of the moving trajectory (B(q, q̇_d),
K_e q̇_d, the q̇_d, q̈_d columns of Φa) are left out; they are small against the fast
mode and a moving "equilibrium" would be only approximate. The one-sample map
(controller ``step`` at t_k, u held, the plant over Ts with the simulation's own integrator,
``step`` at t_k+1) is differentiated by central differences on the actual Python
plant (Pinocchio ABA) and controller code. Two models:

(a) perfect current tracking: I = I_d,k held over Ts; state (q, q̇, w̄, α̂);
(b) motor electrics (2) with the robust term of (17) replaced by a linear gain,
    u = L0 İ_p + R0 I_d + v_eq − k (I − I_d); state (q, q̇, I, w̄, α̂). v_eq = (R − R0) I*
    is the relay's equivalent control at the equilibrium (a constant: no effect on the
    Jacobian). With a boundary layer ε, k = ρ_j/ε (its slope, ρ_j along the trajectory at
    t_j). With sgn, k_i = L_i/Ts: in discrete time a relay with enough amplitude ρ flips
    Ĩ's sign every sample, so the mean current follows I_d within about one sample — a
    deadbeat gain, the middle of the sampled current loop's stable range 0 < k < 2L/Ts.
    (The describing function at the chatter amplitude ρTs/(2L), 8L/(πTs), lies beyond
    that range and is no small-signal gain.) The same model with k = 0 (robust term
    omitted) is reported alongside.

α̂ enters the map only through Φa(q*, 0, 0) α̂ and Φa(q*, 0, 0)ᵀ z at first order, so
the α̂ directions in the null space of Φa(q*, 0, 0) are exact unit eigenvalues
(parameter directions a static point does not excite); they are removed analytically
(all p of them when σ = 0), δ̂ is neutral at Ĩ = 0 and left out, and any remaining
|z − 1| < 1e-9 is excluded too. Reported: max |z| over the other eigenvalues (PASS if
< 1 at every point, FAIL "unstable at Ts = …" otherwise), s = ln z / Ts of that mode
and of the "fast pair", the fastest lightly damped oscillatory pair (:func:`_fast_pair`).
The excited α̂ directions are kept: the Δq̃ part of the update (9) makes Φa α̂ carry
−σΦaΦaᵀq̃, an extra stiffness that dominates γ²Γ(γ²+κ) when σ is large. The
linearisation cannot see the relay's slew limit ρ/L (a large transient may still
chatter or cycle), nor the voltage saturation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rledctl.control.hybrid import HybridAdaptiveRobust
from rledctl.control.law import Inputs
from rledctl.ops import NUMPY
from rledctl.sim.integrator import rk4
from rledctl.sim.system import Setup

__all__ = [
    "RELAY_GAINS",
    "relay_amplitude",
    "UNIT_TOL",
    "ElectricsJacobian",
    "sampled_data_eigenvalues",
    "without_coulomb",
]

UNIT_TOL = 1e-9  # |z − 1| below this: an unexcited direction, excluded

#: The relay gains c·L/Ts (c listed) at which model (b) is evaluated again when it is
#: unstable at the deadbeat gain L/Ts: the equivalent gain of a sampled relay ρ·sgn(Ĩ) at a
#: current error of amplitude A is about ρ/A, so in its chattering regime (A between the
#: chatter ρTs/(2L) and ρTs/L) it ranges over [L/Ts, 2L/Ts]; a loop stable somewhere in that
#: range holds a small limit cycle there instead of diverging (studies/check.py).
RELAY_GAINS = (1.25, 1.5, 1.75, 1.9)


@dataclass(frozen=True)
class ElectricsJacobian:
    """Model (b)'s one-sample Jacobian in parts: J(k) = J(0) − B·diag(k)·C.

    Attributes:
        J0: the Jacobian with the robust term omitted (k = 0), (m, m).
        B: ∂F/∂u, the sample map's response to the held voltage [per V], (m, n).
        C: ∂Ĩ/∂x, the current error's response to the state, (n, m).
        residual: max|F(x*) − x*| at the static point.
    """

    J0: np.ndarray
    B: np.ndarray
    C: np.ndarray
    residual: float

    def jacobian(self, k: np.ndarray) -> np.ndarray:
        """J(k) for the relay's linear gain k (n,) [Ω] (u = … − k·Ĩ)."""
        return self.J0 - self.B @ (np.asarray(k, float)[:, None] * self.C)


def sampled_data_eigenvalues(
    setup: Setup,
    ctrl: HybridAdaptiveRobust,
    alpha_true: np.ndarray,
    t_pts: np.ndarray,
    rho_pts: np.ndarray,
    models: tuple[str, ...] = ("perfect_current", "electrics", "electrics_k0"),
    relay_factors: tuple[float, ...] = (),
) -> dict[str, list[dict[str, Any]]]:
    """Eigenvalues z of the linearised one-sample map at the static points q* = q_d(t_j).

    Args:
        setup: the built scenario (plant, regressor, trajectory, Ts and substeps).
        ctrl: its hybrid controller; a shallow copy is linearised, ``ctrl`` is not touched.
        alpha_true: the true α_ak (p,) of eq. (5), the equilibrium α̂ = α_ak.
        t_pts: the times t_j (m,) [s] of the static points.
        rho_pts: ρ_j (m,) [V] of eq. (17) along the trajectory at t_j; sets the gain
            k = ρ_j/ε of model (b) with a boundary layer ε (k = L/Ts with sgn).
        models: which of the three models to linearise (default all).
        relay_factors: where model (b) is unstable at its gain k, also evaluate it at the
            relay gains c·L/Ts for these c (:data:`RELAY_GAINS`), those within the relay's
            reach (all with sgn; c·L/Ts ≤ ρ_j/ε with a boundary layer ε).

    Returns:
        ``{"perfect_current": [...], "electrics": [...], "electrics_k0": [...]}``: models
        (a), (b) and (b) with k = 0 (those asked for), one dict per point with ``t`` [s],
        ``q`` = q* (n,) [rad], ``k`` (n,) [Ω] (None for (a)), ``max_abs_z`` (over the
        non-unit z), ``z_worst`` (that z), ``fast_pair`` (:func:`_fast_pair`, None if no
        pair), ``z`` (every non-unit z), ``unit`` (unit eigenvalues excluded) and
        ``residual`` = max|F(x*) − x*|.
    """
    Ts = setup.settings.Ts
    L = np.asarray(setup.actuators.L, float)
    eps = ctrl.gains.boundary_layer
    results: dict[str, list[dict[str, Any]]] = {key: [] for key in models}
    if set(models) - {"perfect_current", "electrics", "electrics_k0"}:
        raise ValueError(f"sampled_data_eigenvalues: unknown model in {models}")
    for t, rho in zip(t_pts, rho_pts, strict=True):
        q_star = setup.trajectory.evaluate(float(t))[0]
        lin = _Linearisation(setup, ctrl, q_star, alpha_true)
        k = L / Ts if eps is None else np.full(L.size, rho / eps)
        for key, model, gain in (
            ("perfect_current", "current", None),
            ("electrics", "electrics", k),
            ("electrics_k0", "electrics", np.zeros(L.size)),
        ):
            if key not in results:
                continue
            row = {"t": float(t), "q": q_star, "k": gain, **lin.eig(model, gain)}
            if key == "electrics" and relay_factors and row["max_abs_z"] >= 1.0:
                parts = lin.electrics_parts()
                row["relay_scan"] = [
                    (float(c), lin.eig_of(parts.jacobian(c * L / Ts), parts.residual)["max_abs_z"])
                    for c in relay_factors
                    if eps is None or np.all(c * L / Ts <= rho / eps)
                ]
            results[key].append(row)
    return results


class _Linearisation:
    """The sampled closed loop about the static point q* (module docstring), by finite differences.

    The map is the loop's own sample (:func:`rledctl.sim.loop.closed_loop_sample`'s order):
    the law's ``update`` at t_k with NumPy on its state x_{k−1} and the measurements of x_k,
    then the plant over Ts. Its state is (q, q̇, [I,] q̃_{k−1}, w̄_{k−1}, c), α̂ = α* + B c:
    the law's own state fields, with α̂ restricted to the excited directions and δ̂ held at
    0 (the robust term is replaced by the explicit gain of model (b)). The law's parameters
    get an unbounded Π (interior linearisation) and no voltage saturation; the trajectory is
    frozen at q_d ≡ q*. The scenario's law is not touched.
    """

    def __init__(self, setup: Setup, law: HybridAdaptiveRobust, q_star, alpha_true):
        setup = without_coulomb(setup)
        self.plant, self.n = setup.plant, setup.robot.n
        s = setup.settings
        self.Ts = s.Ts
        self.substeps = setup.substeps
        self.h = s.Ts / self.substeps
        self.law = law
        self.integrator = setup.integrator  # the simulation's own plant step
        self.coeffs = self.integrator.matrices(NUMPY, setup.parameter_values()["integrator"])
        self._residual = self.plant.residual_function(self.coeffs["P"])
        p = {k: np.asarray(v, float) for k, v in law.parameters().items()}
        p["theta_min"] = np.full(law.p, -np.inf)
        p["theta_max"] = np.full(law.p, np.inf)
        p.pop("u_max", None)  # no voltage saturation
        p["eta_Ts"] = np.zeros(3)  # δ̂ ≡ 0
        self.p = p
        self.q_star, self.alpha_star = np.asarray(q_star, float), alpha_true
        n = self.n
        z = np.zeros(n)
        self.r = {"t": 1.0, "q_d": self.q_star, "qd_dot": z, "qd_ddot": z, "qd_dddot": z}
        phi = np.asarray(setup.regressor.phi_a(q_star, z, z))
        self.I_star = phi @ alpha_true  # K_N I* = G(q*) of the plant [A]
        # excited α̂ directions: an orthonormal basis of range(Φa(q*, 0, 0)ᵀ)
        if law.gains.sigma == 0.0:
            self.B = np.zeros((law.p, 0))
        else:
            _, sv, Vt = np.linalg.svd(phi, full_matrices=False)
            r = int(np.sum(sv > 1e-10 * max(float(sv[0]) if sv.size else 0.0, 1e-300)))
            self.B = Vt[:r].T
        self.fields = [k for k in law.initial_state() if k not in _HELD]
        self._u_star = self._update(self.q_star, self.I_star, self._law_state(None))[0]
        R = np.asarray(self.plant.actuators.R, float)
        self.v_eq = R * self.I_star - self._u_star  # relay's equivalent control [V]
        self._parts: ElectricsJacobian | None = None

    def eig(self, model: str, k: np.ndarray | None) -> dict[str, Any]:
        """max|z| (non-unit), that z, the fast pair z, unit-eigenvalue count, F(x*) − x*.

        Model (b) is linear in the relay gain k: J(k) = J(0) − (∂F/∂u)·diag(k)·(∂Ĩ/∂x), so
        its parts are differenced once (:meth:`electrics_parts`) and every k costs one
        eigenvalue problem."""
        if model == "electrics":
            parts = self.electrics_parts()
            return self.eig_of(parts.jacobian(k), parts.residual)
        jac, residual = self._jacobian(self._x0(False), self._scale(False), self._fmap(False))
        return self.eig_of(jac, residual)

    def electrics_parts(self) -> ElectricsJacobian:
        """J(0), ∂F/∂u and ∂Ĩ/∂x of model (b) at the static point (memoised)."""
        if self._parts is None:
            x0, scale = self._x0(True), self._scale(True)
            zero = np.zeros(self.n)
            jac0, residual = self._jacobian(x0, scale, self._fmap(True, zero))
            u_scale = 1e-4 * np.maximum(1.0, np.abs(self._u_star))
            B = np.empty((x0.size, self.n))
            for j in range(self.n):
                dp, dm = zero.copy(), zero.copy()
                dp[j], dm[j] = u_scale[j], -u_scale[j]
                B[:, j] = (self._map(x0, True, zero, dp) - self._map(x0, True, zero, dm)) / (
                    2 * u_scale[j]
                )
            C = np.empty((self.n, x0.size))
            for j in range(x0.size):
                xp, xm = x0.copy(), x0.copy()
                xp[j] += scale[j]
                xm[j] -= scale[j]
                C[:, j] = (self._I_tilde(xp) - self._I_tilde(xm)) / (2 * scale[j])
            self._parts = ElectricsJacobian(jac0, B, C, residual)
        return self._parts

    def eig_of(self, jac: np.ndarray, residual: float) -> dict[str, Any]:
        """The eigenvalue summary of one Jacobian of the sampled map (see :meth:`eig`)."""
        r = self.B.shape[1]
        z = np.linalg.eigvals(jac)
        unit = np.abs(z - 1.0) < UNIT_TOL
        zs = z[~unit]
        n_unit = int(np.sum(unit)) + (self.law.p - r)
        if zs.size == 0:
            return {
                "max_abs_z": 0.0,
                "z_worst": 0j,
                "fast_pair": None,
                "z": zs,
                "unit": n_unit,
                "residual": residual,
            }
        i = int(np.argmax(np.abs(zs)))
        fast = _fast_pair(zs, self.Ts)
        return {
            "max_abs_z": float(np.abs(zs[i])),
            "z_worst": complex(zs[i]),
            "fast_pair": fast,
            "z": zs,
            "unit": n_unit,
            "residual": residual,
        }

    def _x0(self, electrics: bool) -> np.ndarray:
        x_law = self._flatten(self._law_state(None))
        return np.concatenate(
            [self.q_star, np.zeros(self.n)] + ([self.I_star] if electrics else []) + [x_law]
        )

    def _scale(self, electrics: bool) -> np.ndarray:
        n = self.n
        size = self._flatten(self._law_state(None)).size
        return np.concatenate(
            [np.full(n, 1e-6), np.full(n, 1e-5)]
            + ([1e-5 * np.maximum(1.0, np.abs(self.I_star))] if electrics else [])
            + [np.full(size, 1e-6)]
        )

    def _fmap(self, electrics: bool, k: np.ndarray | None = None):
        def fmap(x: np.ndarray) -> np.ndarray:
            return self._map(x, electrics, k)

        return fmap

    @staticmethod
    def _jacobian(x0: np.ndarray, scale: np.ndarray, fmap) -> tuple[np.ndarray, float]:
        """Central differences of ``fmap`` at x0, and the residual max|F(x0) − x0|."""
        residual = float(np.max(np.abs(fmap(x0) - x0)))
        jac = np.empty((x0.size, x0.size))
        for j in range(x0.size):
            xp, xm = x0.copy(), x0.copy()
            xp[j] += scale[j]
            xm[j] -= scale[j]
            jac[:, j] = (fmap(xp) - fmap(xm)) / (xp[j] - xm[j])
        return jac, residual

    # ------------------------------------------------------------------ helpers

    def _law_state(self, flat: np.ndarray | None) -> dict[str, np.ndarray]:
        """The law's state from its flat linearised part (None: the equilibrium)."""
        x = {k: np.zeros_like(np.asarray(v, float)) for k, v in self.law.initial_state().items()}
        x["alpha_hat"] = self.alpha_star.copy()
        if flat is None:
            return x
        i = 0
        for key in self.fields:
            m = self.B.shape[1] if key == "alpha_hat" else x[key].size
            part = flat[i : i + m]
            x[key] = self.alpha_star + self.B @ part if key == "alpha_hat" else part.copy()
            i += m
        return x

    def _flatten(self, x: dict[str, np.ndarray]) -> np.ndarray:
        parts = [
            self.B.T @ (x[k] - self.alpha_star) if k == "alpha_hat" else np.asarray(x[k], float)
            for k in self.fields
        ]
        return np.concatenate(parts) if parts else np.zeros(0)

    def _update(self, q, I, x_law):
        """u_k (δ̂ = 0: no robust term), the signals and the law's state after sample k."""
        y = Inputs(self.law.name, tuple(self.law.inputs), {"q": q, "I": I})
        return self.law.update(NUMPY, x_law, y, self.r, self.p, 0.0)

    def _I_tilde(self, x: np.ndarray) -> np.ndarray:
        """Ĩ_k = I_k − I_d,k of model (b)'s state x (what the relay switches on)."""
        n = self.n
        q, I = x[:n], x[2 * n : 3 * n]
        _, sig, _ = self._update(q, I, self._law_state(x[3 * n :]))
        return I - np.asarray(sig["I_d"], float)

    def _map(
        self,
        x: np.ndarray,
        electrics: bool,
        k: np.ndarray | None,
        du: np.ndarray | None = None,
    ) -> np.ndarray:
        """One sample: Z_k → Z_k+1, Z = (q, q̇, [I,] the law's linearised state); ``du``
        is added to the voltage (model (b), for ∂F/∂u)."""
        n = self.n
        q, v = x[:n], x[n : 2 * n]
        off = 3 * n if electrics else 2 * n
        I = x[2 * n : 3 * n] if electrics else self.I_star
        u, sig, x_next = self._update(q, I, self._law_state(x[off:]))
        if electrics:  # the simulation's own plant step (exponential RK4)
            u = u + self.v_eq - k * (I - sig["I_d"])
            if du is not None:
                u = u + du
            xv = np.concatenate([q, v, I])
            plant_next = self.integrator.step(NUMPY, self._residual, xv, u, self.coeffs)
        else:
            I1 = np.asarray(sig["I_d"], float)  # perfect current tracking: I = I_d,k held
            zero = np.zeros(n)

            def mechanics(z, _u):
                return np.concatenate([z[n:], self.plant.dynamics(z[:n], z[n:], I1, zero)[0]])

            plant_next = rk4(mechanics, np.concatenate([q, v]), None, self.h, self.substeps)
        x_next = {key: np.asarray(val, float) for key, val in x_next.items()}
        return np.concatenate([plant_next, self._flatten(x_next)])


def without_coulomb(setup: Setup) -> Setup:
    """``setup`` with the plant's Coulomb friction c·tanh(q̇/ε_f) left out (unchanged when it
    has none). Linearised at rest its slope c/ε_f (1000 N·m·s/rad for c = 1 N·m, ε_f = 1e-3
    rad/s) would be a damping the loop never sees: an oscillation of any visible amplitude
    has |q̇| ≫ ε_f, where the term is a bounded torque ±c (describing-function gain → 0). At
    rest (q̇ = 0) the term is zero, so the equilibrium is unchanged; viscous friction stays."""
    from dataclasses import replace

    from rledctl.sim.plant import RLEDPlant

    plant = setup.plant
    f = plant.friction_model
    if not (np.any(f.coulomb) or np.any(f.coulomb_negative) or np.any(f.stribeck)):
        return setup
    deviations = replace(
        plant.deviations, coulomb_friction=None, coulomb_negative=None, stribeck=None
    )
    return setup.with_changes(plant=RLEDPlant(plant.robot, plant.actuators, deviations))


def relay_amplitude(setup: Setup, delta_hat0, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The robust term's amplitude ρ of eq. (17) along q = q_d(t), the one definition that
    ``rledctl check``, the quick check before a run and ``rledctl tune`` linearise:

        ρ(t) = δ̂1‖İ_p‖ + δ̂2‖I_ff‖ + δ̂3‖q̇_d‖,   İ_p = 0 at q = q_d (w = 0),
        I_ff = K_N⁻¹ (rnea_true(q_d, q̇_d, q̈_d) + τ_f(q̇_d))

    — in steady state I_d ≈ I = I_ff, the current the true plant needs, its friction
    (the plant's whole model, Stribeck and offset included) at the desired velocity.

    Args:
        setup: the run's wiring (its plant is the truth).
        delta_hat0: δ̂(0) (3,) [H, Ω, V·s/rad].
        t: (N,) times [s].

    Returns:
        (ρ (N,) [V], I_ff (N, n) [A]).
    """
    reg = setup.regressor.base or setup.regressor
    plant, act = setup.plant, setup.actuators
    q_d, qd_dot, qd_ddot, _ = setup.trajectory.evaluate(np.asarray(t, float))
    alpha = np.asarray(reg.alpha_ak(plant.model, act), float)  # rigid body: no friction
    I_ff = np.einsum("kip,p->ki", reg.phi_a(q_d, qd_dot, qd_ddot), alpha)
    I_ff = I_ff + plant.friction(qd_dot) / np.asarray(act.KN, float)
    d = np.asarray(delta_hat0, float)
    rho = d[1] * np.linalg.norm(I_ff, axis=1) + d[2] * np.linalg.norm(qd_dot, axis=1)
    return rho, I_ff


#: Law state fields held at zero in the linearisation (δ̂ is neutral at Ĩ = 0).
_HELD = ("delta_hat", "delta_hat_step")


def _fast_pair(z: np.ndarray, Ts: float) -> complex | None:
    """The "fast pair": of the oscillatory z (Im z > 0) with s = ln z / Ts below half the
    Nyquist frequency (|Im s| < π/(2Ts)) and lightly damped (ζ = −Re s/|s| < 0.5), the one
    of highest frequency; if none is, the least damped oscillatory z. None if z has no pair.
    """
    pairs = z[z.imag > 1e-12]
    if pairs.size == 0:
        return None
    s = np.log(pairs) / Ts
    zeta = -s.real / np.abs(s)
    light = (np.abs(s.imag) < np.pi / (2 * Ts)) & (zeta < 0.5)
    if np.any(light):
        cand = pairs[light]
        return complex(cand[int(np.argmax(np.abs(np.log(cand).imag)))])
    return complex(pairs[int(np.argmax(np.abs(pairs)))])
