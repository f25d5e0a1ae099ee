"""An RLED arm and its controller written independently of rledctl, for identification tests.

Nothing here uses rledctl's plant, loop, integrator, sensing or laws: the arm is Pinocchio's
ABA on a model built from the URDF by Pinocchio itself (with the plant's own inertia
scaling, payload, rotor inertias as armature, friction), the motors L İ + R I + K_e q̇ = u
per joint, integrated by classical RK4 at ``substeps`` steps per controller sample with the
voltage held (zero-order hold); the controller is this file's own, a PD + feed-forward on the
nominal model in the torque domain, turned into a voltage with a proportional current loop:

    τ_d = RNEA_nom(q_d, q̇_d, q̈_d) + K_p (q_d − q_m) + K_d (q̇_d − v_f),   I_d = τ_d / K_N0,
    u_k = L0 ΔI_d/Ts + R0 I_d + K_e0 v_f + k_I (I_d − I_m) + d_k,   |u| ≤ u_max,

at the sample period Ts, from the sensed q_m (encoder rounding) and I_m (white noise), v_f the
encoder's differences through a first-order low-pass (``velocity_filter`` Hz, as drives filter
a differentiated encoder), d_k a white binary dither ±``dither`` V (the excitation of the
electrics that a smooth law lacks — rledctl's relay switches every sample): the current noise
reaches u through k_I; R0, L0, K_e0 are the nominal motor's.

:func:`independent_logs` draws one such arm and logs it as the identification studies do
(on a multi-sine of its own, or on :func:`excitation_of`: rledctl's ``excite`` design);
:func:`truth_floor` (the one scorer here that runs rledctl's validation filters) is the noise
floor a validation log really carries, from the plant's own parameters.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass
class Motors:
    """Per joint (n,) arrays: L [H], R [Ω], Ke [V·s/rad], KN [N·m/A], J [kg·m²]."""

    L: np.ndarray
    R: np.ndarray
    Ke: np.ndarray
    KN: np.ndarray
    J: np.ndarray

    def scaled(self, L=1.0, R=1.0, Ke=1.0, KN=1.0) -> Motors:
        return Motors(self.L * L, self.R * R, self.Ke * Ke, self.KN * KN, self.J.copy())


def plant_model(urdf: str, inertia_scale=1.0, payload=None) -> pin.Model:
    """Pinocchio's model of the URDF, every body's inertia × ``inertia_scale`` (per joint),
    and ``payload`` = (mass [kg], lever (3,) [m] in the last joint's frame) added."""
    model = pin.buildModelFromUrdf(urdf)
    scale = np.broadcast_to(np.asarray(inertia_scale, float), (model.nv,))
    for j in range(1, model.njoints):
        Y = model.inertias[j]
        model.inertias[j] = pin.Inertia(Y.mass * scale[j - 1], Y.lever, Y.inertia * scale[j - 1])
    if payload is not None:
        mass, lever = payload
        model.inertias[model.njoints - 1] += pin.Inertia(
            float(mass), np.asarray(lever, float), 1e-4 * float(mass) * np.eye(3)
        )
    return model


class MultiSine:
    """q_d(t) = q0 + Σ_k c_ik (1 − cos ω_ik t) per joint: at rest at q0 at t = 0, analytic
    derivatives. ω_ik = 2π f0 k (1 + 0.17 i); c_ik ∝ 1/k² scaled to ``amplitude`` (peak)."""

    def __init__(self, q0, amplitude, f0=0.3, harmonics=4, seed=0):
        rng = np.random.default_rng(seed)
        self.q0 = np.asarray(q0, float)
        n = self.q0.size
        k = np.arange(1, harmonics + 1)
        self.w = 2 * np.pi * f0 * np.outer(1 + 0.17 * np.arange(n), k)
        c = rng.uniform(0.5, 1.0, (n, harmonics)) * rng.choice([-1, 1], (n, harmonics)) / k**2
        self.c = c * (np.asarray(amplitude, float) / (2 * np.abs(c).sum(axis=1)))[:, None]

    def __call__(self, t: float):
        arg = self.w * t
        q = self.q0 + np.sum(self.c * (1 - np.cos(arg)), axis=1)
        v = np.sum(self.c * self.w * np.sin(arg), axis=1)
        a = np.sum(self.c * self.w**2 * np.cos(arg), axis=1)
        return q, v, a


def simulate_log(
    true_model: pin.Model,
    true: Motors,
    nominal_model: pin.Model,
    nominal: Motors,
    trajectory,
    Ts: float = 1e-3,
    duration: float = 4.0,
    substeps: int = 10,
    encoder_counts: int = 2**17,
    current_noise: float = 0.01,
    viscous=0.0,
    coulomb=0.0,
    coulomb_smoothing: float = 1e-2,
    static=0.0,
    static_smoothing: float = 1e-3,
    u_max: float = 48.0,
    bandwidth: float = 4.0,
    velocity_filter: float = 50.0,
    dither: float = 0.5,
    seed: int = 0,
):
    """Run the arm under this file's controller (module docstring) and return the log
    (t (N,), q_m, I_m, u (N, n)) with u_k held over [t_k, t_{k+1}), and the true state
    ({"q", "v"}: (N, n) each, at the samples). The joints' friction [N·m]: viscous·q̇ +
    coulomb·tanh(q̇/coulomb_smoothing) + static·tanh(q̇/static_smoothing)."""
    n = true_model.nv
    rng = np.random.default_rng(seed)
    true_model = true_model.copy()
    true_model.armature = np.asarray(true.J, float)
    nominal_model = nominal_model.copy()
    nominal_model.armature = np.asarray(nominal.J, float)
    dt, dn = true_model.createData(), nominal_model.createData()
    b = np.broadcast_to(np.asarray(viscous, float), (n,))
    c = np.broadcast_to(np.asarray(coulomb, float), (n,))
    s = np.broadcast_to(np.asarray(static, float), (n,))
    quantum = 2 * np.pi / encoder_counts
    q0, v0, a0 = trajectory(0.0)
    M = pin.crba(nominal_model, dn, q0)
    m = np.diag(M)
    omega = 2 * np.pi * bandwidth
    Kp, Kd = m * omega**2, 2 * 0.8 * omega * m
    x0 = nominal.R * Ts / nominal.L
    kI = 0.5 * np.exp(-x0) * nominal.R / -np.expm1(-x0)

    def rhs(q, v, I, u):
        tau = true.KN * I - b * v - c * np.tanh(v / coulomb_smoothing)
        if np.any(s):
            tau = tau - s * np.tanh(v / static_smoothing)
        return v, pin.aba(true_model, dt, q, v, tau), (u - true.R * I - true.Ke * v) / true.L

    steps = int(round(duration / Ts)) + 1
    t = Ts * np.arange(steps)
    log_q, log_I, log_u, true_q, true_v = (np.empty((steps, n)) for _ in range(5))
    q, v = q0.copy(), v0.copy()
    I = pin.rnea(true_model, dt, q0, v0, a0) / true.KN
    q_prev, Id_prev, v_f = None, None, v0.copy()
    # first-order filter per sample (None: the raw differences)
    smooth = 1.0 if velocity_filter is None else -np.expm1(-2 * np.pi * velocity_filter * Ts)
    h = Ts / substeps
    for k in range(steps):
        q_m = quantum * np.floor(q / quantum + 0.5)
        I_m = I + current_noise * rng.standard_normal(n)
        qd, vd, ad = trajectory(t[k])
        if q_prev is not None:
            v_f = v_f + smooth * ((q_m - q_prev) / Ts - v_f)
        tau = pin.rnea(nominal_model, dn, qd, vd, ad) + Kp * (qd - q_m) + Kd * (vd - v_f)
        Id = tau / nominal.KN
        dId = np.zeros(n) if Id_prev is None else (Id - Id_prev) / Ts
        u = nominal.L * dId + nominal.R * Id + nominal.Ke * v_f + kI * (Id - I_m)
        u = np.clip(u + dither * rng.choice([-1.0, 1.0], n), -u_max, u_max)
        log_q[k], log_I[k], log_u[k], true_q[k], true_v[k] = q_m, I_m, u, q, v
        q_prev, Id_prev = q_m, Id
        for _ in range(substeps):  # classical RK4, u held
            k1 = rhs(q, v, I, u)
            k2 = rhs(q + 0.5 * h * k1[0], v + 0.5 * h * k1[1], I + 0.5 * h * k1[2], u)
            k3 = rhs(q + 0.5 * h * k2[0], v + 0.5 * h * k2[1], I + 0.5 * h * k2[2], u)
            k4 = rhs(q + h * k3[0], v + h * k3[1], I + h * k3[2], u)
            q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            v = v + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            I = I + h / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
        if not np.all(np.isfinite(v)) or np.max(np.abs(v)) > 50:
            raise RuntimeError(f"the independent plant diverged at t = {t[k]:.3f} s")
    return t, log_q, log_I, log_u, {"q": true_q, "v": true_v}


def perturbed_arm(nominal_model: pin.Model, actuators, rng, mass: float):
    """An arm the identification does not know, drawn from ``rng``: motors L, R, J ±20 %,
    K_e, K_N ±10 % of the actuator file's nominal values, each link's mass and inertia × one
    factor in ±30 %, and a payload of ``mass`` [kg] off the flange axis (lever x, z in
    5–12 cm, y ±5 cm; inertia 1e-3·mass·I₃) on the last link. Returns (nominal Motors, true
    Motors, the true pin.Model); ``nominal_model`` is left unchanged."""
    n = nominal_model.nv
    nom = Motors(
        *(np.asarray(getattr(actuators, k), float) for k in ("L0", "R0", "Ke0", "KN0", "J0"))
    )

    def u(a):
        return 1 + rng.uniform(-a, a, n)

    true = Motors(nom.L * u(0.2), nom.R * u(0.2), nom.Ke * u(0.1), nom.KN * u(0.1), nom.J * u(0.2))
    model = nominal_model.copy()
    scale = u(0.3)
    for j in range(1, model.njoints):
        Y = model.inertias[j]
        model.inertias[j] = pin.Inertia(Y.mass * scale[j - 1], Y.lever, Y.inertia * scale[j - 1])
    lever = np.array([rng.uniform(0.05, 0.12), rng.uniform(-0.05, 0.05), rng.uniform(0.05, 0.12)])
    model.inertias[model.njoints - 1] += pin.Inertia(mass, lever, 1e-3 * mass * np.eye(3))
    return nom, true, model


def reduced_model(robot) -> pin.Model:
    """Pinocchio's own model of ``robot``'s URDF (built here, not rledctl's), the joints that
    ``robot`` does not actuate locked at 0."""
    full = pin.buildModelFromUrdf(str(robot.urdf_path))
    keep = set(robot.joint_names)
    lock = [j for j in range(1, full.njoints) if full.names[j] not in keep]
    return pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full


def independent_logs(
    robot,
    actuators,
    mass,
    seed,
    duration=8.0,
    validation_seed=None,
    validation_duration=None,
    trajectory=None,
):
    """One plant drawn from ``seed`` (:func:`perturbed_arm` on :func:`reduced_model`, viscous
    U(0.5, 2) N·m·s/rad and Coulomb U(0.2, 0.8) N·m friction) and its 1 kHz logs under this
    file's controller (RK4 at 4 substeps, ±2 V dither): a ``duration`` [s] multi-sine about the
    reference posture (amplitude ≤ 0.6 rad, inside the limits) of seed ``seed`` — or, when
    given, ``trajectory`` (t [s] → (q_d, q̇_d, q̈_d, …), e.g. rledctl's own excitation; the
    plant draws the same) — and one multi-sine of ``validation_seed`` (when given;
    ``validation_duration`` long, default ``duration``) for validation. Returns (plant model,
    true Motors, friction (b, c), [(t, q, I, u) per log])."""
    rng = np.random.default_rng(seed)
    n = robot.n
    nominal_model = reduced_model(robot)
    nom, true, model = perturbed_arm(nominal_model, actuators, rng, mass)
    b, c = rng.uniform(0.5, 2.0, n), rng.uniform(0.2, 0.8, n)
    q_ref = robot.q_reference
    lo = np.where(np.isfinite(robot.q_lower), robot.q_lower, -1e9)
    hi = np.where(np.isfinite(robot.q_upper), robot.q_upper, 1e9)
    amp = np.minimum(0.6, 0.8 * np.minimum(q_ref - lo, hi - q_ref))
    logs = []
    for k, traj_seed in enumerate((seed, validation_seed)):
        if traj_seed is None:
            continue
        desired = MultiSine(q_ref, amp, f0=0.25, seed=traj_seed)
        if k == 0 and trajectory is not None:
            desired = lambda t, f=trajectory: f(t)[:3]  # noqa: E731
        t, q, I, uu, _ = simulate_log(
            model,
            true,
            nominal_model,
            nom,
            desired,
            Ts=1e-3,
            duration=duration if k == 0 or validation_duration is None else validation_duration,
            substeps=4,
            viscous=b,
            coulomb=c,
            dither=2.0,
            seed=seed + 7919 * k,
        )
        logs.append((t, q, I, uu))
    return model, true, (b, c), logs


def excitation_of(robot, actuators, reg, duration: float):
    """rledctl's own excitation (``design_excitation``) of the nominal arm for a mechanics-only
    log of ``duration`` [s]: one period, one start, 40 SLSQP iterations (the iterations bound
    it, not the clock: deterministic), from the reference posture — or, where that is outside
    the range excite leaves inside the limits (the xArm7's joint 4 at 0, its limit −0.19 rad),
    from the start the design chooses — as tests/test_identify_base.py's and
    benchmarks/bench_identify.py's studies on it. The design is rledctl's (what a user runs);
    the plant that follows it is this file's."""
    from rledctl.errors import ConfigError
    from rledctl.studies.excite import design_excitation

    options = dict(regressor=reg, starts=1, max_iterations=40, time_budget=600.0)
    try:
        return design_excitation(
            robot, actuators, duration, electrical=False, start="reference", **options
        )
    except ConfigError as error:
        if "start:" not in str(error):
            raise
        return design_excitation(robot, actuators, duration, electrical=False, **options)


def payload_entries(ident, truth, reg) -> np.ndarray:
    """(p,) bool: the payload-carrying entries of α_ak — those led by the last link's m or mc
    (its first moments) —, estimated (not held), their truth above 5 % of their row's
    largest |α|."""
    last = reg.full_names[10 * (len(reg.row_slices) - 1)].split("[", 1)[1].rstrip("]")
    lead = tuple(f"{c}[{last}]" for c in ("m", "mc_x", "mc_y", "mc_z"))
    carrying = np.array([p.split(": ", 1)[1].startswith(lead) for p in reg.parameter_names])
    big = np.zeros(truth.size, bool)
    for sl in reg.row_slices:
        big[sl] = np.abs(truth[sl]) > 0.05 * np.abs(truth[sl]).max()
    return carrying & big & ~ident.held


def payload_error(ident, truth, reg) -> float:
    """The worst |α̂/α − 1| of the :func:`payload_entries`."""
    sel = payload_entries(ident, truth, reg)
    return float(np.max(np.abs(ident.alpha_ak[sel] / truth[sel] - 1)))


def fit_score(ident, reg, model, actuators, true):
    """How an identification ``ident`` of the plant ``model`` (motors ``true``, nominal
    ``actuators``) did: (the plant's α_ak = α_a/K_N (p,), the estimated entries inside their
    95 % interval, the estimated entries, whether the box Π holds the whole truth)."""
    truth = reg.alpha_a(model, dataclasses.replace(actuators, J=true.J))
    truth = truth / reg.expand_rows(true.KN)
    est = ~ident.held
    lo, hi = ident.confidence_interval()
    inside = int(np.sum(((lo <= truth) & (truth <= hi))[est]))
    plo, phi = ident.projection_box()
    return truth, inside, int(est.sum()), bool(np.all((plo <= truth) & (truth <= phi)))


def truth_floor(ident, check, reg, actuators, truth, friction, true):
    """(n,) [A] the noise floor the validation log ``check`` really carries, computed without
    the fit: the RMS (over its moving samples, through the same filters as the fit) of what
    the plant's own parameters leave unexplained — α_ak = α_a/K_N of the plant, its viscous
    and Coulomb friction b/K_N, c/K_N — i.e. the current noise, the encoder's rounding through
    q̇ and q̈, and what the model class cannot express (the plant's tanh(q̇/0.01) Coulomb)."""
    import dataclasses

    from rledctl.studies.identify import validate_identification

    b, c = friction
    exact = dataclasses.replace(ident, alpha_ak=truth, viscous=b / true.KN, coulomb=c / true.KN)
    return validate_identification(exact, check, reg, actuators).current_rms
