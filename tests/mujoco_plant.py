"""An arm simulated by MuJoCo itself, for identification tests (issue 30): nothing of rledctl.

The plant is an MJCF file compiled and integrated by MuJoCo (``mujoco.mj_step``, its RK4 at
``substeps`` steps per controller sample, constraints and contacts disabled): the arm's
inertias, a payload body of known mass, centre of mass and rotated principal inertia welded
at the flange off its axis (:func:`with_payload`), MuJoCo's joint ``armature`` (rotor inertia)
and ``damping`` (viscous friction, b·q̇), and a Coulomb friction c·tanh(q̇/ε) added to
MuJoCo's passive force at every RK4 stage (``mjcb_passive``) — the form of rledctl's friction
columns (viscous q̇_i, Coulomb tanh(q̇_i/ε) with ε fitted), so the model class holds.

The controller is this file's own, at the sample period Ts, in the torque domain, with the
torque held over the sample (zero-order hold):

    τ_k = RNE_nom(q_d, q̇_d, q̈_d) + J q̈_d + b q̇_d + K_p (q_d − q_m) + K_d (q̇_d − v_f),

RNE_nom MuJoCo's ``mj_rne`` on the nominal file (without the payload), q_m the encoder's
rounding of q (2^bits counts per turn), v_f its differences through a first-order low-pass.
The log is q_m and the effort as a current I = τ/K_N + white noise (``current_noise`` [A]),
at Ts.

:func:`joint_body_parameters` is the truth: each joint body's 10 dynamic parameters
(m, m·c, the inertia about the joint's frame, Pinocchio's order) with the bodies welded to
it, computed here from MuJoCo's compiled ``body_mass``, ``body_inertia`` and the poses MuJoCo
gives (``xpos``/``xmat``, ``xipos``/``ximat`` from ``body_pos``/``body_quat``,
``body_ipos``/``body_iquat``) — not from rledctl's loader.
"""

from __future__ import annotations

import copy
import re

import mujoco
import numpy as np

#: Pinocchio's (and rledctl's full_parameters') order of a body's 10 dynamic parameters.
ORDER = ("m", "mc_x", "mc_y", "mc_z", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


def with_payload(text: str, parent: str, pos, quat, mass, com, diaginertia, iquat) -> str:
    """The MJCF ``text`` with a body ``payload`` inside body ``parent`` (first child), at
    ``pos`` with orientation ``quat`` (w, x, y, z) in it, carrying ``mass`` [kg] at ``com``
    [m] with principal inertia ``diaginertia`` [kg·m²] about axes turned by ``iquat``."""
    opening = re.search(rf'<body name="{re.escape(parent)}"[^>]*>', text)
    if opening is None:
        raise ValueError(f"no body {parent!r}")

    def f(v):
        return " ".join(f"{x:.17g}" for x in np.atleast_1d(v))

    body = (
        f'<body name="payload" pos="{f(pos)}" quat="{f(quat)}">'
        f'<inertial pos="{f(com)}" quat="{f(iquat)}" mass="{f(mass)}" '
        f'diaginertia="{f(diaginertia)}"/></body>'
    )
    return text[: opening.end()] + body + text[opening.end() :]


def with_joint_damping(text: str, damping: dict[str, float]) -> str:
    """The MJCF ``text`` with each named joint's ``damping`` [N·m·s/rad] set explicitly."""
    for joint, b in damping.items():
        text, k = re.subn(
            rf'<joint name="{re.escape(joint)}"', f'\\g<0> damping="{float(b)!r}"', text
        )
        if k != 1:
            raise ValueError(f"joint {joint!r} found {k} times")
    return text


def compile_model(text: str) -> mujoco.MjModel:
    """MuJoCo's model of the MJCF ``text``, constraints (joint limits) and contacts disabled."""
    m = mujoco.MjModel.from_xml_string(text)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(
        mujoco.mjtDisableBit.mjDSBL_CONTACT
    )
    return m


def joint_body_parameters(m: mujoco.MjModel) -> tuple[list[str], np.ndarray]:
    """(the joints' names, (n, 10)) per hinge joint, in ``qpos`` order: the 10 dynamic
    parameters (:data:`ORDER`) of its body and every body welded to it (no joint of its own,
    below it), about the joint's frame — the body's frame, at ``qpos0``; requires the joint
    at the body's origin (``jnt_pos`` = 0) and ``qpos0`` = 0 (asserted)."""
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    assert np.all(m.jnt_pos == 0) and np.all(m.qpos0 == 0)
    carrier = {}
    for b in range(1, m.nbody):
        c = b
        while c > 0 and m.body_jntnum[c] == 0:
            c = int(m.body_parentid[c])
        carrier[b] = c
    names, rows = [], []
    for j in range(m.njnt):
        assert m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        jb = int(m.jnt_bodyid[j])
        R, o = d.xmat[jb].reshape(3, 3), d.xpos[jb]
        mass, first, second = 0.0, np.zeros(3), np.zeros((3, 3))
        for b, c in carrier.items():
            if c != jb:
                continue
            mb = float(m.body_mass[b])
            com = R.T @ (d.xipos[b] - o)  # its centre of mass in the joint's frame
            Ri = R.T @ d.ximat[b].reshape(3, 3)  # its principal axes in the joint's frame
            Ic = Ri @ np.diag(m.body_inertia[b]) @ Ri.T
            mass += mb
            first += mb * com
            second += Ic + mb * (com @ com * np.eye(3) - np.outer(com, com))
        names.append(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j))
        I = second
        rows.append([mass, *first, I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]])
    return names, np.array(rows)


def inverse_dynamics(m: mujoco.MjModel, q, v, a) -> np.ndarray:
    """MuJoCo's ``mj_inverse`` torque (n,) [N·m] at (q, q̇, q̈): M(q)q̈ + C q̇ + g with the
    armature and the joint damping (no Coulomb: the callback is not installed here)."""
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.qacc[:] = q, v, a
    mujoco.mj_inverse(m, d)
    return d.qfrc_inverse.copy()


def simulate_log(
    plant: mujoco.MjModel,
    nominal: mujoco.MjModel,
    trajectory,
    KN,
    coulomb,
    epsilon: float = 0.02,
    Ts: float = 1e-3,
    substeps: int = 4,
    duration: float = 8.0,
    encoder_bits: int = 17,
    current_noise: float = 0.01,
    bandwidth: float = 4.0,
    velocity_filter: float = 50.0,
    seed: int = 0,
):
    """Run ``plant`` (MuJoCo, RK4 at Ts/substeps) under this file's controller (module
    docstring) on ``nominal``'s model, following ``trajectory``; the Coulomb friction
    ``coulomb`` (n,) [N·m] × tanh(q̇/``epsilon``) is added to MuJoCo's passive force at every
    stage. Returns t (N,), q_m, I_m (N, n) — the log — and the true q, q̇ (N, n)."""
    n = plant.nv
    rng = np.random.default_rng(seed)
    KN, c = np.asarray(KN, float), np.asarray(coulomb, float)
    plant = copy.copy(plant)
    plant.opt.timestep = Ts / substeps
    plant.opt.integrator = int(mujoco.mjtIntegrator.mjINT_RK4)
    d, dn = mujoco.MjData(plant), mujoco.MjData(nominal)
    quantum = 2 * np.pi / 2**encoder_bits
    J, b_nom = np.array(nominal.dof_armature), np.array(nominal.dof_damping)

    def feedforward(q, v, a):
        dn.qpos[:], dn.qvel[:] = q, v
        mujoco.mj_kinematics(nominal, dn)
        mujoco.mj_comPos(nominal, dn)
        dn.qacc[:] = a
        out = np.zeros(n)
        mujoco.mj_rne(nominal, dn, 1, out)
        return out + J * a + b_nom * v

    q0, v0, _ = trajectory(0.0)
    dn.qpos[:] = q0
    mujoco.mj_forward(nominal, dn)
    M = np.zeros((n, n))
    mujoco.mj_fullM(nominal, dn, M)
    omega = 2 * np.pi * bandwidth
    Kp, Kd = np.diag(M) * omega**2, 2 * 0.8 * omega * np.diag(M)
    smooth = -np.expm1(-2 * np.pi * velocity_filter * Ts)
    steps = int(round(duration / Ts)) + 1
    t = Ts * np.arange(steps)
    log_q, log_I, true_q, true_v = (np.empty((steps, n)) for _ in range(4))
    d.qpos[:], d.qvel[:] = q0, v0

    def coulomb_force(m, data):  # only the plant's mj_step runs while it is installed
        data.qfrc_passive[:] -= c * np.tanh(data.qvel / epsilon)

    previous = mujoco.get_mjcb_passive()
    mujoco.set_mjcb_passive(coulomb_force)
    try:
        q_prev, v_f = None, v0.copy()
        for k in range(steps):
            q_m = quantum * np.floor(d.qpos / quantum + 0.5)
            if q_prev is not None:
                v_f = v_f + smooth * ((q_m - q_prev) / Ts - v_f)
            qd, vd, ad = trajectory(t[k])
            tau = feedforward(qd, vd, ad) + Kp * (qd - q_m) + Kd * (vd - v_f)
            log_q[k], true_q[k], true_v[k] = q_m, d.qpos, d.qvel
            log_I[k] = tau / KN + current_noise * rng.standard_normal(n)
            q_prev = q_m
            d.qfrc_applied[:] = tau
            mujoco.mj_step(plant, d, nstep=substeps)
            if not np.all(np.isfinite(d.qvel)) or np.max(np.abs(d.qvel)) > 50:
                raise RuntimeError(f"the MuJoCo plant diverged at t = {t[k]:.3f} s")
    finally:
        mujoco.set_mjcb_passive(previous)
    return t, log_q, log_I, true_q, true_v
