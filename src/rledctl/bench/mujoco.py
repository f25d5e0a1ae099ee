"""The compiled closed loop against MuJoCo's RK4 step on the same arm (part of ``rledctl bench``).

``closed_loop_vs_mujoco``: per robot, in the same run and interleaved (rledctl.bench.core),
the CPU time per sample of ``run_compiled`` on the setup of ``closed_loop_vs_aba``
(:func:`rledctl.bench.loop.closed_loop_setup`: measurement, law, one exponential RK4 step
of the RLED plant = 4 ABAs, logging, the Python driver per chunk), of one ``pin.aba`` call
from a Python loop, and of one MuJoCo ``mj_step`` with the RK4 integrator at the same
timestep (Ts), run in C by ``mujoco.rollout`` (physics only: torques applied as
``qfrc_applied``, held at the gravity torque of the start posture). The value is
compiled sample / mj_step; the details hold compiled / pin.aba and mj_step / pin.aba of the
same run, and mj_step called from a Python loop.

The same arm: an MJCF arm's own file (none of its joints locked); else the robot's URDF with
its visual and collision elements removed, every joint
rledctl locks made fixed at its locked value, compiled by MuJoCo (``<mujoco><compiler
discardvisual="true" fusestatic="false" balanceinertia="false" inertiafromgeom="false"/>``);
armature = the actuators' J (as rledctl's plant), no joint damping (unless asked:
``mujoco_model(..., damping="urdf")`` lets MuJoCo read the URDF's ``<dynamics damping>``
itself, the independent check of the plant's default viscous friction) or friction loss,
contacts and constraints (joint limits) disabled: the rigid-body dynamics alone, as the
plant's ABA computes it. ``details.qacc_relative_error`` is max |q̈_MuJoCo − q̈_pin.aba| /
max |q̈| at random states (one ``mj_forward`` each), the check that it is the same arm
(two_link's scenario plant adds a 0.2 kg payload; the comparison and MuJoCo's model are
the robot without it: the payload changes no cost).

MuJoCo is optional (``pip install 'rledctl[bench]'``): without it the row says so (value
NaN, ``details.missing``) instead of failing.
"""

from __future__ import annotations

import statistics
import time
import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np

from rledctl.bench.core import BenchRow, RobotContext, Settings

__all__ = ["MUJOCO_BENCHMARKS", "bench_closed_loop_vs_mujoco", "mujoco_model"]

_BENCH = "closed_loop_vs_mujoco"
_QUANTITY = "per-sample run_compiled (4 ABAs + law + logging) / one MuJoCo RK4 mj_step (C loop)"


def mujoco_model(robot, armature, Ts: float, damping=None):
    """The MuJoCo model of ``robot`` (a :class:`~rledctl.model.robot.RobotModel`) for the
    benchmark (module docstring): RK4 at ``Ts`` [s], ``armature`` (n,) [kg·m²].

    ``damping``: None, no joint damping (the rigid-body dynamics alone); ``"urdf"``, the
    URDF's ``<dynamics damping>`` as MuJoCo's own URDF parser reads it (``dof_damping``:
    q̈ = M⁻¹(τ − b·q̇ − ...), rledctl's viscous friction); or (n,) values [N·m·s/rad].
    MuJoCo's friction loss (a constraint, not rledctl's c·tanh(q̇/ε_f)) is always off.
    """
    import mujoco

    keep_dynamics = isinstance(damping, str)
    if keep_dynamics and damping != "urdf":
        raise ValueError(f"damping: None, 'urdf' or (n,) values, got {damping!r}")
    if robot.file_format == "mjcf":
        model = _mjcf_model(robot)
    else:
        model = _urdf_model(robot, keep_dynamics)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(model.njnt)]
    if tuple(names) != tuple(robot.joint_names) or model.nv != robot.n:
        raise RuntimeError(f"MuJoCo's joints {names} are not rledctl's {robot.joint_names}")
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = float(Ts)
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(
        mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    )
    model.dof_armature[:] = np.asarray(armature, float)
    if not keep_dynamics:  # "urdf": the file's own damping as MuJoCo read it
        model.dof_damping[:] = 0.0 if damping is None else np.asarray(damping, float)
    model.dof_frictionloss[:] = 0.0
    model.jnt_stiffness[:] = 0.0
    return model


def _mjcf_model(robot):
    """An MJCF arm's own file, compiled by MuJoCo (no joint of it may be locked)."""
    import mujoco

    if robot.locked_joints:
        raise RuntimeError(
            f"{robot.urdf_path}: an MJCF arm with locked joints ({', '.join(robot.locked_joints)}) "
            "is not available for the MuJoCo comparison (it locks URDF joints)"
        )
    return mujoco.MjModel.from_xml_path(str(robot.urdf_path))


def _urdf_model(robot, keep_dynamics: bool = False):
    """The robot's URDF without visuals, locked joints fixed (its ``<dynamics>`` kept with
    ``keep_dynamics``), compiled by MuJoCo."""
    import mujoco

    root = ET.parse(robot.urdf_path).getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in list(link.findall(tag)):
                link.remove(el)
    actuated = set(robot.joint_names)
    locked = dict(zip(robot.locked_joints, robot.locked_values, strict=True))
    for joint in root.iter("joint"):
        if joint.get("type") in ("revolute", "continuous", "prismatic"):
            if joint.get("name") not in actuated:
                _lock(joint, float(locked.get(joint.get("name"), 0.0)))
            for tag in ("mimic",) if keep_dynamics else ("dynamics", "mimic"):
                for el in list(joint.findall(tag)):
                    joint.remove(el)
    for old in list(root.findall("mujoco")):
        root.remove(old)
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(
        ext,
        "compiler",
        {
            "discardvisual": "true",
            "fusestatic": "false",
            "balanceinertia": "false",
            "inertiafromgeom": "false",
            "autolimits": "true",
        },
    )
    return mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))


def _lock(joint, value: float) -> None:
    """Make a URDF joint fixed at ``value`` [rad or m]: its motion folded into its origin."""
    import pinocchio as pin

    if value:
        origin = joint.find("origin")
        if origin is None:
            origin = ET.SubElement(joint, "origin")
        xyz = np.array([float(x) for x in origin.get("xyz", "0 0 0").split()])
        rpy = np.array([float(x) for x in origin.get("rpy", "0 0 0").split()])
        axis_el = joint.find("axis")
        axis = np.array(
            [float(x) for x in (axis_el.get("xyz") if axis_el is not None else "1 0 0").split()]
        )
        axis = axis / np.linalg.norm(axis)
        R = pin.rpy.rpyToMatrix(*rpy)
        if joint.get("type") == "prismatic":
            xyz = xyz + R @ axis * value
        else:
            R = R @ pin.AngleAxis(value, axis).matrix()
            rpy = pin.rpy.matrixToRpy(R)
        origin.set("xyz", " ".join(repr(float(x)) for x in xyz))
        origin.set("rpy", " ".join(repr(float(x)) for x in rpy))
    joint.set("type", "fixed")


def bench_closed_loop_vs_mujoco(ctx: RobotContext, settings: Settings) -> list[BenchRow]:
    """Compiled closed-loop sample / MuJoCo RK4 mj_step, with pin.aba in the same run."""
    try:
        import mujoco
        from mujoco import rollout
    except ImportError as exc:
        return [
            BenchRow(
                benchmark=_BENCH,
                robot=ctx.name,
                quantity="MuJoCo is not installed (pip install 'rledctl[bench]'): not measured",
                value=float("nan"),
                unit="ratio",
                details={"missing": f"mujoco: {exc}"},
            )
        ]
    import pinocchio as pin

    from rledctl.bench.loop import closed_loop_setup
    from rledctl.sim.compiled import SAMPLES_PER_CALL, compile_loop, run_compiled

    chunks = 2 if settings.quick else 10
    setup = closed_loop_setup(ctx, 1.0)
    Ts = setup.settings.Ts
    steps = chunks * SAMPLES_PER_CALL - 1
    setup = setup.with_changes(settings=replace(setup.settings, duration=steps * Ts))
    runner = compile_loop(setup)
    robot = setup.robot
    J = np.asarray(setup.actuators.J, float)
    m = mujoco_model(robot, J, Ts)
    d = mujoco.MjData(m)

    # the same arm: q̈ of MuJoCo and of pin.aba (robot model + armature J) at random states
    model = robot.model.copy()
    model.armature = J.copy()
    data = model.createData()
    rng = np.random.default_rng(settings.seed)
    worst, scale = 0.0, 0.0
    for _ in range(20):
        q = robot.random_configuration(rng)
        v, tau = rng.normal(size=robot.n), rng.normal(size=robot.n) * 10
        d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, v, tau
        mujoco.mj_forward(m, d)
        ref = pin.aba(model, data, robot.to_pin_q(q), v, tau)
        worst = max(worst, float(np.max(np.abs(d.qacc - ref))))
        scale = max(scale, float(np.max(np.abs(ref))))

    # the rollout: from q0 with the gravity torque of q0 held (the arm stays about q0)
    d.qpos[:], d.qvel[:] = setup.q0, 0.0
    g0 = pin.rnea(model, data, robot.to_pin_q(setup.q0), np.zeros(robot.n), np.zeros(robot.n))
    spec = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    K = steps
    control = np.tile(g0, (1, K, 1))
    out = np.empty((1, K, state0.size))
    sens = np.empty((1, K, m.nsensordata))
    control_spec = int(mujoco.mjtState.mjSTATE_QFRC_APPLIED)

    N = settings.samples * 5
    qs = robot.to_pin_q(robot.random_configuration(rng, N))
    vs, taus = rng.normal(size=(N, robot.n)), rng.normal(size=(N, robot.n))
    K_py = min(K, 20000)

    def compiled() -> float:
        t0 = time.thread_time()
        res = run_compiled(setup, progress=False, runner=runner)
        assert res.info["status"] == "ok", res.info["divergence"]
        return (time.thread_time() - t0) / steps

    def aba_loop() -> float:
        aba = pin.aba
        t0 = time.thread_time()
        for k in range(N):
            aba(model, data, qs[k], vs[k], taus[k])
        return (time.thread_time() - t0) / N

    def mj_rollout() -> float:
        t0 = time.thread_time()
        rollout.rollout(
            [m], [d], state0[None], control, control_spec=control_spec, nstep=K, state=out,
            sensordata=sens, skip_checks=True,
        )  # fmt: skip
        return (time.thread_time() - t0) / K

    def mj_python() -> float:
        mujoco.mj_setState(m, d, state0, spec)
        d.qfrc_applied[:] = g0
        step = mujoco.mj_step
        t0 = time.thread_time()
        for _ in range(K_py):
            step(m, d)
        return (time.thread_time() - t0) / K_py

    for f in (compiled, aba_loop, mj_rollout, mj_python):  # warm-up
        f()
    t_c, t_a, t_m, t_p = [], [], [], []
    for _ in range(settings.repeats):
        t_c.append(compiled())
        t_a.append(aba_loop())
        t_m.append(mj_rollout())
        t_p.append(mj_python())
    final = out[0, -1]
    drift = float(np.max(np.abs(final[1 : 1 + robot.n] - setup.q0)))  # state: time, qpos, ...
    ratios = [c / x for c, x in zip(t_c, t_m, strict=True)]
    details = {
        "closed_loop_us": 1e6 * statistics.median(t_c),
        "pin_aba_us": 1e6 * statistics.median(t_a),
        "mj_step_rk4_us": 1e6 * statistics.median(t_m),
        "mj_step_rk4_python_loop_us": 1e6 * statistics.median(t_p),
        "ratios": ratios,
        "closed_loop_vs_aba": statistics.median([c / a for c, a in zip(t_c, t_a, strict=True)]),
        "mj_step_vs_aba": statistics.median([x / a for x, a in zip(t_m, t_a, strict=True)]),
        "qacc_relative_error": worst / max(scale, 1e-300),
        "rollout_q_drift_rad": drift,
        "Ts": Ts,
        "steps": K,
        "mujoco": mujoco.__version__,
        "clock": "thread_time",
    }
    return [
        BenchRow(
            benchmark=_BENCH,
            robot=ctx.name,
            quantity=f"{_QUANTITY}; {steps} samples, median of {settings.repeats}",
            value=statistics.median(ratios),
            unit="ratio",
            details=details,
        )
    ]


#: The MuJoCo benchmarks, in run order: name → function.
MUJOCO_BENCHMARKS = {_BENCH: bench_closed_loop_vs_mujoco}
