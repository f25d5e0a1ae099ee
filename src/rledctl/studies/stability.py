"""Sampled-data stability: the closed loop linearised over one sample Ts, for any law.

:func:`linearize` returns, at static points q_d(t_j), the exact Jacobian of the loop's
one-sample map and its eigenvalues; :func:`sampled_data_eigenvalues` applies it to the
redesign's models (a), (b) and (b) with k = 0 below; :func:`rledctl.studies.check.
check_scenario` turns them into its ``stability_perfect_current`` and ``stability_electrics``
findings (every law gets ``stability_electrics``, or "not analysed").

Method. At ``points`` times t_j evenly spread over the run, the loop is linearised about
a *static* point: the reference frozen at q_d ≡ q* = q_d(t_j), q̇_d = q̈_d = q_d⁽³⁾ = 0 (as
in robots/two_link/README.md). The map is differentiated exactly by CasADi (``jacobian``)
on its trace — no finite differences:

(b) ``model="electrics"``: the loop's own sample, :func:`rledctl.sim.compiled.
    build_closed_loop` (:func:`rledctl.sim.loop.closed_loop_sample`: the law's ``update``
    traced with CasADi, then ``substeps`` steps of the run's own exponential RK4 of
    eqs. (1)–(2) with the symbolic ABA), with exact measurements (no encoder rounding, no
    noise: their small-signal gain is 1) and the plant's Coulomb friction left out
    (:func:`without_coulomb`). State: the plant's x = (q, q̇, I) and the law's own state
    fields, as ``update`` receives and returns them.

(a) ``model="perfect_current"``: perfect current tracking, I = I_d,k held over Ts: the law
    traced on (q, I*), then classical RK4 of the mechanics (1) under K_N I_d,k with the
    symbolic ABA; state (q, q̇, the law's state).

The equilibrium is found, not assumed: Newton's method on F(X) − X = 0 (least-squares steps,
so a manifold of equilibria — the α̂ directions a static point does not excite — is no
obstacle) from X = (q*, 0, I_g, the law's state), I_g = K_N⁻¹G(q*) the plant's gravity
current. A law whose sampled loop has no equilibrium there (an integrator of a constant, a
law that never settles) is *not analysed*, with the residual it got to; so is a plain Python
controller (no trace) and a law whose trace fails.

A switching law (the redesign's sgn relay of (17)) has no derivative at Ĩ = 0; with
``equivalent_control`` the equilibrium is the sliding one instead: u gets an unknown
constant v_eq (the relay's equivalent control) and the equations Ĩ = I − I_d = 0, and the
Jacobian is returned in parts J(k) = J0 − B·diag(k)·C (B = ∂F/∂u, C = ∂Ĩ/∂X), exact at
Ĩ = 0 for a linear gain k replacing the relay: with a boundary layer ε, k = ρ_j/ε (its slope,
ρ_j of eq. (17) along the trajectory at t_j: :func:`relay_amplitude`); with sgn, k_i = L_i/Ts:
in discrete time a relay with enough amplitude ρ flips Ĩ's sign every sample, so the mean
current follows I_d within about one sample — a deadbeat gain, the middle of the sampled
current loop's stable range 0 < k < 2L/Ts. (The describing function at the chatter amplitude
ρTs/(2L), 8L/(πTs), lies beyond that range and is no small-signal gain.) The same model with
k = 0 (robust term omitted) is reported alongside. For the redesign the robust term is then
held out of the trace (δ̂ = 0, η = 0: δ̂ is neutral at Ĩ = 0), Π is unbounded and the voltage
unsaturated (interior linearisation: ``interior_parameters``).

Eigenvalues with |z − 1| < :data:`UNIT_TOL` are neutral directions (the α̂ directions in the
null space of Φa(q*, 0, 0), exact unit eigenvalues: parameter directions a static point does
not excite; a neutral δ̂) and are excluded and counted. Reported: max |z| over the others
(stable if < 1 at every point), s = ln z / Ts of that mode and of the "fast pair", the fastest
lightly damped oscillatory pair (:func:`fast_pair`). The excited α̂ directions are kept: the
Δq̃ part of the update (9) makes Φa α̂ carry −σΦaΦaᵀq̃, an extra stiffness that dominates
γ²Γ(γ²+κ) when σ is large. The linearisation cannot see the relay's slew limit ρ/L (a large
transient may still chatter or cycle), nor the voltage saturation: the check's verdicts
(studies/check.py) say what bounds what it finds unstable.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

from rledctl.cache import LRUCache, memo_table
from rledctl.control.hybrid import EmbeddedCurrentLaw
from rledctl.control.law import Inputs, Law
from rledctl.errors import RledError
from rledctl.ops import CASADI
from rledctl.sim.loop import Measurement
from rledctl.sim.system import Setup

__all__ = [
    "RELAY_GAINS",
    "UNIT_TOL",
    "MODELS",
    "StaticPoint",
    "eigen_summary",
    "excited_directions",
    "fast_pair",
    "interior_parameters",
    "linearize",
    "relay_amplitude",
    "sampled_data_eigenvalues",
    "without_coulomb",
]

UNIT_TOL = 1e-9  # |z − 1| below this: a neutral (unexcited) direction, excluded

#: The relay gains c·L/Ts (c listed) at which model (b) is evaluated again when it is
#: unstable at the deadbeat gain L/Ts: the equivalent gain of a sampled relay ρ·sgn(Ĩ) at a
#: current error of amplitude A is about ρ/A, so in its chattering regime (A between the
#: chatter ρTs/(2L) and ρTs/L) it ranges over [L/Ts, 2L/Ts]; a loop stable somewhere in that
#: range holds a small limit cycle there instead of diverging (studies/check.py).
RELAY_GAINS = (1.25, 1.5, 1.75, 1.9)

#: The models :func:`linearize` traces (module docstring).
MODELS = ("electrics", "perfect_current")

#: Newton's method on F(X) − X = 0: iterations, and the tolerance per component
#: |F_i − X_i| ≤ tol·(1 + |X_i|).
NEWTON_ITERATIONS = 25
#: "Unbounded" for Π and u_max in the interior linearisation: finite, so that the trace's
#: derivatives of clip(·, −b, b) hold no 0·inf.
_FAR = 1e200
NEWTON_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class StaticPoint:
    """The sampled loop linearised at one static point (:func:`linearize`).

    Attributes:
        t: t_j [s]; q_star: q_d(t_j) (n,) [rad]; model: ``"electrics"`` or
            ``"perfect_current"``; Ts: the sample period [s].
        fields: the state's layout, (name, size) in order: ``x`` (q, q̇, I) or ``q``,
            ``q_dot``, then ``law.<field>`` for each of the law's state fields.
        state: the equilibrium X* (m,) (None if not analysed).
        J0: ∂F/∂X at X* (m, m); with ``equivalent_control``, at k = 0.
        B, C: ∂F/∂u (m, n) [per V] and ∂Ĩ/∂X (n, m) (``equivalent_control``; else None).
        v_eq: the equivalent control (n,) [V] added to u at X* (None without).
        residual: max|F(X*) − X*| (and |Ĩ| with ``equivalent_control``).
        iterations: Newton's iterations.
        excluded: neutral directions left out of the state by ``directions`` (counted with
            the unit eigenvalues).
        reason: why the point is not analysed (None when it is).
    """

    t: float
    q_star: np.ndarray
    model: str
    Ts: float
    fields: tuple[tuple[str, int], ...]
    state: np.ndarray | None
    J0: np.ndarray | None
    B: np.ndarray | None
    C: np.ndarray | None
    v_eq: np.ndarray | None
    residual: float
    iterations: int
    excluded: int = 0
    reason: str | None = None

    @property
    def analysed(self) -> bool:
        return self.reason is None

    @property
    def q(self) -> np.ndarray | None:
        """The equilibrium's joint angles (n,) [rad] (q* for a law without static error)."""
        return None if self.state is None else self.state[: self.q_star.size]

    def jacobian(self, k: np.ndarray | None = None) -> np.ndarray:
        """J(k) = J0 − B·diag(k)·C for a linear relay gain k (n,) [Ω] (u = … − k·Ĩ); J0 when
        k is None."""
        if self.J0 is None:
            raise ValueError(f"static point t = {self.t:g} s not analysed: {self.reason}")
        if k is None:
            return self.J0
        if self.B is None:
            raise ValueError("jacobian(k) needs linearize(..., equivalent_control=True)")
        return self.J0 - self.B @ (np.asarray(k, float)[:, None] * self.C)

    def eigenvalues(self, k: np.ndarray | None = None) -> dict[str, Any]:
        """:func:`eigen_summary` of :meth:`jacobian`."""
        out = eigen_summary(self.jacobian(k), self.Ts, self.residual)
        out["unit"] += self.excluded
        return out


def eigen_summary(jac: np.ndarray, Ts: float, residual: float = 0.0) -> dict[str, Any]:
    """The eigenvalues z of a one-sample Jacobian: ``max_abs_z`` over the non-neutral ones
    (|z − 1| ≥ :data:`UNIT_TOL`), that ``z_worst``, the ``fast_pair`` (:func:`fast_pair`,
    None if none), ``z`` (every non-neutral z), ``unit`` (neutral ones excluded) and
    ``residual``."""
    z = np.linalg.eigvals(jac) if jac.size else np.zeros(0, complex)
    unit = np.abs(z - 1.0) < UNIT_TOL
    zs = z[~unit]
    out: dict[str, Any] = {"z": zs, "unit": int(np.sum(unit)), "residual": float(residual)}
    if zs.size == 0:
        return {**out, "max_abs_z": 0.0, "z_worst": 0j, "fast_pair": None}
    i = int(np.argmax(np.abs(zs)))
    return {
        **out,
        "max_abs_z": float(np.abs(zs[i])),
        "z_worst": complex(zs[i]),
        "fast_pair": fast_pair(zs, Ts),
    }


def interior_parameters(law: Law) -> dict[str, np.ndarray]:
    """The parameter values that linearise the redesign's family
    (:class:`~rledctl.control.hybrid.EmbeddedCurrentLaw`: hybrid, hybrid_fixed, su1995) in the
    interior: Π unbounded (θ = ∓1e200: the projection inactive), the voltage unsaturated
    (u_max = 1e200) and the robust term's adaptation off (η = 0: δ̂ stays 0, model (b)'s explicit
    gain k replaces the relay). {} for other laws (their trace is linearised as it is)."""
    if not isinstance(law, EmbeddedCurrentLaw):
        return {}
    p = law.parameters()
    out = {
        "theta_min": np.full(law.p, -_FAR),
        "theta_max": np.full(law.p, _FAR),
        "eta_Ts": np.zeros(3),
    }
    if "u_max" in p:
        out["u_max"] = np.full(law.n, _FAR)
    return out


def linearize(
    setup: Setup,
    t_points,
    *,
    model: str = "electrics",
    law: Law | None = None,
    law_state: Mapping[str, Any] | None = None,
    held: tuple[str, ...] = (),
    directions: Callable[[np.ndarray], Mapping[str, np.ndarray]] | None = None,
    parameters: Mapping[str, Any] | None = None,
    parameter_values: Mapping[str, Any] | None = None,
    equivalent_control: bool = False,
) -> list[StaticPoint]:
    """The one-sample map of the sampled loop linearised at the static points q* = q_d(t_j)
    (module docstring), for any :class:`~rledctl.control.law.Law`.

    Args:
        setup: the built scenario (plant, trajectory, Ts, substeps, integrator).
        t_points: the times t_j (m,) [s].
        model: ``"electrics"`` (the loop's own sample) or ``"perfect_current"`` (I = I_d).
        law: the law (default ``setup.controller``); it is not changed.
        law_state: values of the law's state fields where Newton starts (default its
            ``initial_state()``), e.g. ``{"alpha_hat": α_ak}``: the true parameters, the point
            of the manifold of equilibria the analysis is about.
        held: the law's state fields held at their ``law_state`` values: constants of the
            trace, not part of the linearised state (the redesign's δ̂, neutral at Ĩ = 0).
        directions: q* ↦ {field: basis (size, r)}: the law's state fields linearised along
            r orthonormal directions only (the field = its ``law_state`` value + basis·c, c in
            the state), the complement left out as neutral — exact when the map leaves it
            invariant: the redesign's α̂ outside range(Φa(q*, 0, 0)ᵀ) (module docstring); r
            the same at every point.
        parameters: values replacing the law's parameters of the same name, constants of
            the trace (:func:`interior_parameters`, a frozen adaptation σ = 0); the others
            are inputs, so a law of the same structure with other gains reuses the trace.
        parameter_values: values of the law's parameters that stay inputs of the trace
            (a frozen adaptation σ = 0 on the same trace).
        equivalent_control: the sliding equilibrium Ĩ = 0 with an unknown constant voltage
            v_eq, and the Jacobian in parts J(k) = J0 − B·diag(k)·C (module docstring).

    Returns:
        One :class:`StaticPoint` per t_j (with its ``reason`` when not analysed).
    """
    if model not in MODELS:
        raise ValueError(f"linearize: model must be one of {MODELS}, got {model!r}")
    law = setup.controller if law is None else law
    t_points = np.atleast_1d(np.asarray(t_points, float))
    Ts = setup.settings.Ts
    q_stars = [np.asarray(setup.trajectory.evaluate(float(t))[0], float) for t in t_points]

    def unanalysed(reason: str) -> list[StaticPoint]:
        return [
            StaticPoint(
                float(t), q, model, Ts, (), None, None, None, None, None, np.inf, 0, reason=reason
            )
            for t, q in zip(t_points, q_stars, strict=True)
        ]

    if not isinstance(law, Law):
        name = getattr(law, "name", type(law).__name__)
        return unanalysed(f"controller '{name}' is a plain Python controller, not a Law: no trace")
    f = setup.plant.friction_model
    if np.any(f.coulomb) or np.any(f.coulomb_negative) or np.any(f.stribeck):
        law = _law_without_coulomb(law)  # as the plant is linearised (:func:`without_coulomb`)
    seed = {k: np.asarray(v, float) for k, v in law.initial_state().items()}
    for name, value in dict(law_state or {}).items():
        if name not in seed:
            raise ValueError(f"linearize: law '{law.name}' has no state field '{name}'")
        seed[name] = np.broadcast_to(np.asarray(value, float), seed[name].shape).copy()
    law_p = {k: np.asarray(v, float) for k, v in law.parameters().items()}
    for name, value in dict(parameter_values or {}).items():
        if name not in law_p:
            raise ValueError(f"linearize: law '{law.name}' has no parameter '{name}'")
        law_p[name] = np.broadcast_to(np.asarray(value, float), law_p[name].shape).copy()
    fixed = {}
    for name, value in dict(parameters or {}).items():
        if name not in law_p:
            raise ValueError(f"linearize: law '{law.name}' has no parameter '{name}'")
        fixed[name] = np.broadcast_to(np.asarray(value, float), law_p[name].shape).copy()
    held_values = {k: seed[k] for k in held}
    bases = [None if directions is None else dict(directions(q)) for q in q_stars]
    ranks = {k: int(np.shape(v)[1]) for k, v in (bases[0] or {}).items()}
    for name, value in (bases[0] or {}).items():
        if name not in seed or np.shape(value)[0] != seed[name].size:
            raise ValueError(f"linearize: directions of '{name}' do not fit the law's state")
    try:
        trace = _trace(setup, law, model, held_values, fixed, ranks)
    except (RledError, RuntimeError, NotImplementedError, TypeError) as exc:
        return unanalysed(f"the law's trace failed: {' '.join(str(exc).split())[:300]}")
    p = trace.p_value.copy()
    for name, value in law_p.items():
        if name in trace.p_slices:  # (a fixed one may be a constant only)
            p[trace.p_slices[name]] = value.ravel()
    X0 = np.zeros(trace.size)
    for name, sl in trace.slices.items():
        if name.startswith("law.") and name[4:] not in ranks:
            X0[sl] = seed[name[4:]].ravel()  # a directed field starts at its seed: c = 0
    gravity = _gravity_current(setup)
    out = []
    for t, q, basis in zip(t_points, q_stars, bases, strict=True):
        d = (
            np.concatenate(
                [
                    np.concatenate([seed[k].ravel(), np.asarray(basis[k], float).ravel("F")])
                    for k in ranks
                ]
            )
            if ranks
            else np.zeros(0)
        )
        excluded = sum(seed[k].size - r for k, r in ranks.items())
        pt = _static_point(trace, X0, p, d, float(t), q, gravity(q), Ts, equivalent_control)
        out.append(replace(pt, excluded=excluded))
    return out


def sampled_data_eigenvalues(
    setup: Setup,
    ctrl: EmbeddedCurrentLaw,
    alpha_true: np.ndarray,
    t_pts: np.ndarray,
    rho_pts: np.ndarray,
    models: tuple[str, ...] = ("perfect_current", "electrics", "electrics_k0"),
    relay_factors: tuple[float, ...] = (),
    parameters: Mapping[str, Any] | None = None,
) -> dict[str, list[dict[str, Any]]]:
    """Eigenvalues z of the redesign's linearised one-sample map at the static points
    q* = q_d(t_j): models (a), (b) and (b) with k = 0 (:func:`linearize`, equilibrium
    α̂ = α_ak, δ̂ = 0, :func:`interior_parameters`).

    Args:
        setup: the built scenario (plant, regressor, trajectory, Ts and substeps).
        ctrl: its law (hybrid, hybrid_fixed, su1995); it is not touched.
        alpha_true: the true α_ak (p,) of eq. (5), where α̂ starts on the manifold of
            equilibria.
        t_pts: the times t_j (m,) [s] of the static points.
        rho_pts: ρ_j (m,) [V] of eq. (17) along the trajectory at t_j; sets the gain
            k = ρ_j/ε of model (b) with a boundary layer ε (k = L/Ts with sgn).
        models: which of the three models to linearise (default all).
        relay_factors: where model (b) is unstable at its gain k, also evaluate it at the
            relay gains c·L/Ts for these c (:data:`RELAY_GAINS`), those within the relay's
            reach (all with sgn; c·L/Ts ≤ ρ_j/ε with a boundary layer ε).
        parameters: other values of the law's parameters (e.g. σ = 0: the adaptation frozen;
            the same trace).

    Returns:
        ``{"perfect_current": [...], "electrics": [...], "electrics_k0": [...]}``: models
        (a), (b) and (b) with k = 0 (those asked for), one dict per point with ``t`` [s],
        ``q`` = q* (n,) [rad], ``k`` (n,) [Ω] (None for (a)), ``max_abs_z`` (over the
        non-neutral z; inf where the point is not analysed), ``z_worst`` (that z),
        ``fast_pair`` (:func:`fast_pair`, None if no pair), ``z`` (every non-neutral z),
        ``unit`` (neutral eigenvalues excluded), ``residual`` = max|F(x*) − x*| and
        ``reason`` (None, or why the point is not analysed).
    """
    if set(models) - {"perfect_current", "electrics", "electrics_k0"}:
        raise ValueError(f"sampled_data_eigenvalues: unknown model in {models}")
    Ts = setup.settings.Ts
    L = np.asarray(setup.actuators.L, float)
    eps = ctrl.gains.boundary_layer
    seed = {"alpha_hat": np.asarray(alpha_true, float)}
    held = tuple(k for k in ("delta_hat", "delta_hat_step") if k in ctrl.initial_state())
    seed.update((k, 0.0) for k in held)
    values = interior_parameters(ctrl)
    results: dict[str, list[dict[str, Any]]] = {key: [] for key in models}
    kw = {
        "law": ctrl,
        "law_state": seed,
        "held": held,
        "parameters": values,
        "parameter_values": parameters,
        "directions": lambda q: {"alpha_hat": excited_directions(ctrl.regressor, q)},
    }
    if "perfect_current" in models:
        for pt in linearize(setup, t_pts, model="perfect_current", **kw):
            row = _row(pt, None)
            results["perfect_current"].append(row)
    if {"electrics", "electrics_k0"} & set(models):
        points = linearize(setup, t_pts, model="electrics", equivalent_control=True, **kw)
        for pt, rho in zip(points, rho_pts, strict=True):
            k = L / Ts if eps is None else np.full(L.size, rho / eps)
            if "electrics" in results:
                row = _row(pt, k)
                if relay_factors and pt.analysed and row["max_abs_z"] >= 1.0:
                    row["relay_scan"] = [
                        (float(c), pt.eigenvalues(c * L / Ts)["max_abs_z"])
                        for c in relay_factors
                        if eps is None or np.all(c * L / Ts <= rho / eps)
                    ]
                results["electrics"].append(row)
            if "electrics_k0" in results:
                results["electrics_k0"].append(_row(pt, np.zeros(L.size)))
    return results


def excited_directions(regressor, q_star: np.ndarray) -> np.ndarray:
    """An orthonormal basis (p, n) of the α̂ directions a static point q* excites:
    range(Φa(q*, 0, 0)ᵀ) (rank ≤ n), completed to n columns from its null space. α̂ enters the
    map only through Φa(q*, 0, 0) α̂ and Φa(q*, 0, 0)ᵀ z at first order, so the other p − n
    directions are exact unit eigenvalues, decoupled both ways (module docstring)."""
    n = regressor.n
    z = np.zeros(n)
    phi = np.asarray(regressor.phi_a(np.asarray(q_star, float), z, z), float)
    # the thin SVD's n rows of Vᵀ are the full one's first n (measured on ur5, 6 × 140:
    # 0.05 ms instead of 8–115 ms for the full p × p Vᵀ, 48 calls per quick check)
    _, _, Vt = np.linalg.svd(phi, full_matrices=False)
    return Vt[:n].T.copy()


def _row(pt: StaticPoint, k: np.ndarray | None) -> dict[str, Any]:
    """One point of :func:`sampled_data_eigenvalues`."""
    base = {"t": pt.t, "q": pt.q_star, "k": k, "reason": pt.reason}
    if not pt.analysed:
        return {
            **base,
            "max_abs_z": np.inf,
            "z_worst": complex(np.inf),
            "fast_pair": None,
            "z": np.zeros(0, complex),
            "unit": 0,
            "residual": pt.residual,
        }
    return {**base, **pt.eigenvalues(k)}


# ---------------------------------------------------------------------- the traced map


@dataclass(frozen=True, eq=False)
class _Trace:
    """A traced one-sample map: ``fn(X, r, p, d) → (F, Ĩ, J0, B, C)`` on the linearised state X
    (its layout ``fields``: the plant's, then the law's fields not held), r of
    :attr:`~rledctl.sim.compiled.ClosedLoop.n_r` and the parameters p (``p_value``, the law's
    by name in ``p_slices``; the held fields and fixed parameters are constants inside) and the
    directed fields' origins and bases d (column-major, in ``directions``' order)."""

    fn: ca.Function
    fields: tuple[tuple[str, int], ...]
    p_value: np.ndarray
    p_slices: dict[str, slice]
    n: int

    @property
    def size(self) -> int:
        return sum(m for _, m in self.fields)

    @property
    def slices(self) -> dict[str, slice]:
        out, i = {}, 0
        for name, m in self.fields:
            out[name] = slice(i, i + m)
            i += m
        return out


#: Traced maps, newest last: (setup, law structure, model, constants) → (setup, law, _Trace).
_TRACES: LRUCache[tuple] = memo_table("studies.stability.traces", 8)
_V_EQ = "linearize_v_eq"  # the equivalent control's parameter in the traced voltage
_I_MEAS = "linearize_I_meas"  # model (a)'s measured current


def _structure_key(law: Law) -> tuple:
    """What a trace depends on besides parameter values: for the redesign's family its
    class, name, regressor, inputs and the layouts of its parameters and state (its gains
    enter only as parameters, so a law of other gains reuses the trace: ``rledctl tune``);
    for any other law the object itself."""
    if isinstance(law, EmbeddedCurrentLaw):

        def layout(d):
            return tuple((k, int(np.size(v))) for k, v in d.items())

        return (
            type(law),
            law.name,
            id(law.regressor),
            tuple(law.inputs),
            layout(law.parameters()),
            layout(law.initial_state()),
        )
    return ("law", id(law))


def _trace(
    setup: Setup, law: Law, model: str, held: dict, fixed: dict, ranks: dict[str, int]
) -> _Trace:
    """The traced map of ``law`` on ``setup``'s plant (memoised, :data:`_TRACES`)."""

    def constants(d):
        return tuple((k, np.asarray(v, float).tobytes()) for k, v in sorted(d.items()))

    key = (
        id(setup),
        _structure_key(law),
        model,
        constants(held),
        constants(fixed),
        tuple(ranks.items()),
    )
    hit = _TRACES.get(key)
    if hit is not None:
        return hit[2]
    _ = setup.integrator  # derived once: the copies below share it (when the plant is unchanged)
    lin = without_coulomb(setup).with_changes(measurement=Measurement())
    make = _trace_electrics if model == "electrics" else _trace_perfect
    trace = make(lin, law, held, fixed, ranks)  # law: as linearize stripped it
    _TRACES.put(key, (setup, law, trace))  # the objects keep their ids while the entry lives
    return trace


class _VoltageOffset(Law):
    """``law`` with a constant voltage v_eq added to its u (parameter ``linearize_v_eq``):
    the equivalent control of model (b)'s sliding equilibrium, and B = ∂F/∂u."""

    def __init__(self, law: Law):
        self.name, self.inputs = law.name, tuple(law.inputs)
        super().__init__(law.n, law.Ts)
        self.law = law

    def initial_state(self) -> dict[str, np.ndarray]:
        return self.law.initial_state()

    def parameters(self) -> dict[str, np.ndarray]:
        return {**self.law.parameters(), _V_EQ: np.zeros(self.n)}

    def update(self, ops, x, y, r, p, first):
        inner = {k: v for k, v in p.items() if k != _V_EQ}
        u, signals, x_next = self.law.update(ops, x, y, r, inner, first)
        return u + p[_V_EQ], signals, x_next


class _LawState:
    """The law's state in a trace: held fields constant, directed fields origin + basis·c,
    the others symbols; ``state`` the linearised coordinates, ``d`` the origins and bases."""

    def __init__(self, x0: Mapping[str, np.ndarray], held: dict, ranks: dict[str, int]):
        self.values, self.fields, self.ranks = {}, [], ranks
        states, data, self.origin, self.basis = [], [], {}, {}
        for k, v in x0.items():
            size = int(np.size(v))
            if k in held:
                self.values[k] = ca.SX(ca.DM(np.asarray(held[k], float).ravel()))
            elif k in ranks:
                o, B = ca.SX.sym(f"o_{k}", size), ca.SX.sym(f"B_{k}", size, ranks[k])
                c = ca.SX.sym(f"c_{k}", ranks[k])
                self.values[k], self.origin[k], self.basis[k] = o + ca.mtimes(B, c), o, B
                states.append(c)
                data += [o, ca.vec(B)]
                self.fields.append(("law." + k, ranks[k]))
            else:
                self.values[k] = ca.SX.sym(f"x_{k}", size)
                states.append(self.values[k])
                self.fields.append(("law." + k, size))
        self.state = ca.vertcat(*states) if states else ca.SX(0, 1)
        self.d = ca.vertcat(*data) if data else ca.SX.sym("d", 0)

    def next(self, x_next: Mapping[str, Any]) -> list:
        """The linearised coordinates after the sample (c_next = Bᵀ(field − origin))."""
        out = []
        for name, _ in self.fields:
            k = name[4:]
            v = ca.SX(x_next[k])
            if k in self.ranks:
                v = ca.mtimes(self.basis[k].T, v - self.origin[k])
            out.append(v)
        return out


def _trace_electrics(
    setup: Setup, law: Law, held: dict, fixed: dict, ranks: dict[str, int]
) -> _Trace:
    """Model (b): :func:`~rledctl.sim.compiled.build_closed_loop`'s step, differentiated."""
    from rledctl.sim.compiled import build_closed_loop

    loop = build_closed_loop(setup.with_changes(controller=_VoltageOffset(law)))
    n = loop.n
    X_slices, p_slices = loop.state.slices, loop.params.slices
    template = np.concatenate([np.zeros(3 * n), loop.x0_controller])
    template[X_slices["first"]] = 0.0  # a sample after the first
    x = ca.SX.sym("x", 3 * n)
    ls = _LawState(law.initial_state(), held, ranks)
    parts = []
    for name, sl in X_slices.items():
        if name == "x":
            parts.append(x)
        elif name.startswith("law."):
            parts.append(ls.values[name[4:]])
        else:
            parts.append(ca.SX(ca.DM(template[sl])))
    X = ca.vertcat(*parts)
    p_value = loop.p_value.copy()
    for name, value in fixed.items():
        p_value[p_slices["law." + name]] = np.asarray(value, float).ravel()
    p_sym = ca.SX.sym("p", loop.params.size)
    p_parts = []
    for name, sl in p_slices.items():
        if name.startswith("law.") and name[4:] in fixed:
            p_parts.append(ca.SX(ca.DM(p_value[sl])))
        else:
            p_parts.append(p_sym[sl.start : sl.stop])
    r = ca.SX.sym("r", loop.n_r)
    X_next, y = loop.step(X, r, ca.vertcat(*p_parts))
    Xs = ca.vertcat(x, ls.state)
    F = ca.vertcat(X_next[: 3 * n], *ls.next(_fields(X_next, X_slices)))
    sig = loop.signals.slices
    x_k = y[sig["x"].start : sig["x"].stop]
    I_tilde = x_k[2 * n : 3 * n] - y[sig["I_des"].start : sig["I_des"].stop]
    v_sl = p_slices["law." + _V_EQ]
    v_eq = p_sym[v_sl.start : v_sl.stop]
    # one Jacobian of (F, Ĩ) with respect to (X, v_eq), split: J0, B and C share its sweeps
    m, k = Xs.numel(), v_eq.numel()
    J = ca.jacobian(ca.vertcat(F, I_tilde), ca.vertcat(Xs, v_eq))
    outs = [F, I_tilde, J[:m, :m], J[:m, m : m + k], J[m:, :m]]
    fn = ca.Function("rledctl_linearized", [Xs, r, p_sym, ls.d], outs)
    fields = (("x", 3 * n), *ls.fields)
    law_p = {k[4:]: v for k, v in p_slices.items() if k.startswith("law.")}
    return _Trace(fn, fields, p_value, law_p, n)


def _fields(X_next, slices: dict[str, slice]) -> dict[str, Any]:
    """The law's fields of the loop state X_next by name."""
    return {k[4:]: X_next[sl.start : sl.stop] for k, sl in slices.items() if k.startswith("law.")}


def _trace_perfect(
    setup: Setup, law: Law, held: dict, fixed: dict, ranks: dict[str, int]
) -> _Trace:
    """Model (a): the law on (q, I*) and RK4 of the mechanics under K_N I_d, in SX."""
    from rledctl.control.law import checked_update
    from rledctl.sim.compiled import Packer
    from rledctl.sim.integrator import rk4
    from rledctl.sim.plant import rled_rhs
    from rledctl.symbolic.dynamics import aba_function, snapped_model

    n, plant = setup.robot.n, setup.plant
    q, v = ca.SX.sym("q", n), ca.SX.sym("q_dot", n)
    ls = _LawState(law.initial_state(), held, ranks)
    P = Packer("p")
    p_law = {
        k: ca.SX(ca.DM(np.asarray(fixed[k], float).ravel()))
        if k in fixed
        else P.add("law." + k, val)
        for k, val in law.parameters().items()
    }
    I_meas = P.add(_I_MEAS, np.zeros(n))
    r = ca.SX.sym("r", 5 * n + 1)
    ref = {"t": r[0]}
    for i, key in enumerate(("q_d", "qd_dot", "qd_ddot", "qd_dddot")):
        ref[key] = r[1 + i * n : 1 + (i + 1) * n]
    y = Inputs(law.name, tuple(law.inputs), {"q": q, "I": I_meas, "q_dot": v})
    _, signals, x_next = checked_update(law, CASADI, ls.values, y, ref, p_law, ca.SX(0.0))
    I_d = ca.SX(signals["I_d"])
    aba = aba_function(snapped_model(plant.model), "rledctl_lin_aba")
    pp = plant.parameters()

    def mechanics(z, _u):
        return rled_rhs(CASADI, ca.vertcat(z, I_d), ca.SX.zeros(n), aba, pp)[: 2 * n]

    substeps = setup.integrator.substeps
    plant_next = rk4(mechanics, ca.vertcat(q, v), None, setup.settings.Ts / substeps, substeps)
    F = ca.vertcat(plant_next, *ls.next(x_next))
    Xs = ca.vertcat(q, v, ls.state)
    m = Xs.numel()
    outs = [F, ca.SX(0, 1), ca.jacobian(F, Xs), ca.SX(m, 0), ca.SX(0, m)]
    fn = ca.Function("rledctl_linearized_a", [Xs, r, P.sym, ls.d], outs)
    p_slices = {k[4:] if k.startswith("law.") else k: sl for k, sl in P.layout.slices.items()}
    return _Trace(fn, (("q", n), ("q_dot", n), *ls.fields), P.value, p_slices, n)


def _gravity_current(setup: Setup):
    """q ↦ I_g = K_N⁻¹G(q) (n,) [A]: the plant's gravity current (true model, true K_N)."""
    plant = setup.plant
    model = plant.model
    data = model.createData()
    KN = np.asarray(plant.actuators.KN, float)

    def current(q: np.ndarray) -> np.ndarray:
        g = pin.computeGeneralizedGravity(model, data, plant.robot.to_pin_q(q))
        return np.asarray(g, float) / KN

    return current


def _static_point(
    trace: _Trace,
    X0: np.ndarray,
    p: np.ndarray,
    d: np.ndarray,
    t: float,
    q_star: np.ndarray,
    I_g: np.ndarray,
    Ts: float,
    equivalent_control: bool,
) -> StaticPoint:
    """Newton's method for the equilibrium near (q*, 0, I_g), and the Jacobian there."""
    n = trace.n
    X, p = X0.copy(), p.copy()
    sl = trace.slices
    electrics = "x" in sl
    model = "electrics" if electrics else "perfect_current"
    if electrics:
        X[:n], X[n : 2 * n], X[2 * n : 3 * n] = q_star, 0.0, I_g
    else:
        X[sl["q"]], X[sl["q_dot"]] = q_star, 0.0
        p[trace.p_slices[_I_MEAS]] = I_g
    r = np.concatenate([[t], q_star, np.zeros(4 * n)])
    m = X.size
    v_eq = np.zeros(n) if equivalent_control else None
    v_sl = trace.p_slices.get(_V_EQ)
    fail = None
    residual = np.inf
    for it in range(NEWTON_ITERATIONS + 1):
        if v_eq is not None:
            p[v_sl] = v_eq
        F, It, J0, B, C = (np.asarray(a, float) for a in trace.fn(X, r, p, d))
        g = F.ravel() - X
        e, scale = g, 1.0 + np.abs(X)
        if v_eq is not None:
            e = np.concatenate([g, It.ravel()])
            scale = np.concatenate([scale, 1.0 + np.abs(X[2 * n : 3 * n])])
        residual = float(np.max(np.abs(e), initial=0.0))
        if not np.all(np.isfinite(e)):
            fail = f"the map is not finite near q* (after {it} Newton steps)"
            break
        if not np.all(np.isfinite(J0)) or not np.all(np.isfinite(B)) or not np.all(np.isfinite(C)):
            bad = sorted(
                {_field_of(trace.fields, int(j)) for j in np.argwhere(~np.isfinite(J0))[:, 1]}
            )
            fail = (
                "the map has no derivative at the equilibrium (NaN in its Jacobian"
                + (f", with respect to {', '.join(bad)}" if bad else "")
                + ": a norm or switch at 0)"
            )
            break
        if np.all(np.abs(e) <= NEWTON_TOL * scale):
            keep = v_eq is not None
            return StaticPoint(
                t,
                q_star,
                model,
                Ts,
                trace.fields,
                X.copy(),
                J0,
                B if keep else None,
                C if keep else None,
                v_eq.copy() if keep else None,
                residual,
                it,
            )
        if it == NEWTON_ITERATIONS:
            break
        A = J0 - np.eye(m)
        if v_eq is not None:
            A = np.block([[A, B], [C, np.zeros((n, n))]])
        step = np.linalg.lstsq(A, -e, rcond=None)[0]
        X += step[:m]
        if v_eq is not None:
            v_eq = v_eq + step[m:]
    reason = fail or (
        f"no equilibrium of the sampled loop near q_d(t = {t:.3g} s) = {_fmt(q_star)} rad: "
        f"Newton's method left max|F(x) − x| = {residual:.3g} after {NEWTON_ITERATIONS} steps"
    )
    return StaticPoint(
        t,
        q_star,
        model,
        Ts,
        trace.fields,
        None,
        None,
        None,
        None,
        None,
        residual,
        it,
        reason=reason,
    )


def _field_of(fields, j: int) -> str:
    """The name of the state field holding entry j."""
    i = 0
    for name, m in fields:
        if j < i + m:
            return name
        i += m
    return "?"


def _fmt(a) -> str:
    from rledctl.formats import format_value

    return format_value(np.asarray(a, float), 3, zero_below=1e-12)


def without_coulomb(setup: Setup) -> Setup:
    """``setup`` with the plant's Coulomb friction c·tanh(q̇/ε_f) left out (unchanged when it
    has none). Linearised at rest its slope c/ε_f (1000 N·m·s/rad for c = 1 N·m, ε_f = 1e-3
    rad/s) would be a damping the loop never sees: an oscillation of any visible amplitude
    has |q̇| ≫ ε_f, where the term is a bounded torque ±c (describing-function gain → 0). At
    rest (q̇ = 0) the term is zero, so the equilibrium is unchanged; viscous friction stays.
    A law that compensates the plant's friction on the measured q̇ (``computed_torque``: its
    ``friction``) loses its Coulomb part too — kept alone, its rest slope would be a negative
    damping c/ε_f that the plant's own term cancels at every velocity."""
    from dataclasses import replace

    from rledctl.sim.plant import RLEDPlant

    plant = setup.plant
    f = plant.friction_model
    if not (np.any(f.coulomb) or np.any(f.coulomb_negative) or np.any(f.stribeck)):
        return setup
    deviations = replace(
        plant.deviations, coulomb_friction=None, coulomb_negative=None, stribeck=None
    )
    changes: dict = {"plant": RLEDPlant(plant.robot, plant.actuators, deviations)}
    law = _law_without_coulomb(setup.controller)
    if law is not setup.controller:
        changes["controller"] = law
    return setup.with_changes(**changes)


def _law_without_coulomb(law):
    """``law``, or a copy whose friction compensation on the measured q̇ (``computed_torque``'s
    ``friction``) keeps only its viscous part and offset, for a plant linearised without its
    Coulomb term (:func:`without_coulomb`; :func:`linearize` applies it once)."""
    import copy

    friction = getattr(law, "friction", None)
    if friction is None or not hasattr(friction, "scaled"):
        return law
    out = copy.copy(law)
    viscous_only = friction.scaled(1.0, 0.0)
    out.friction = viscous_only if viscous_only.any() else None
    return out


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
    alpha = setup.true_alpha_ak(rigid_only=True)  # rigid body: no friction
    I_ff = np.einsum("kip,p->ki", reg.phi_a(q_d, qd_dot, qd_ddot), alpha)
    I_ff = I_ff + plant.friction(qd_dot) / np.asarray(act.KN, float)
    d = np.asarray(delta_hat0, float)
    rho = d[1] * np.linalg.norm(I_ff, axis=1) + d[2] * np.linalg.norm(qd_dot, axis=1)
    return rho, I_ff


def fast_pair(z: np.ndarray, Ts: float) -> complex | None:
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
