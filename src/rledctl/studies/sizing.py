"""``rledctl init``: what an arm needs from its motors, a sized actuator template and a scenario.

:func:`joint_report` samples each actuated joint's range and returns its worst gravity torque
|G_i(q)| (eq. (1)), the range of D_ii(q) and the URDF's effort and velocity limits;
:func:`suggest_actuators` sizes one geared DC motor per joint for a supply voltage V;
:func:`init_robot` writes ``<robot>_actuators.yaml`` (commented) and ``<robot>.yaml`` (a
scenario with ``gains: auto``). :func:`holding_problems` is the check that an actuator set
can hold the arm against gravity within its voltage limit (one line per joint that cannot).

Sizing rule (per joint i, SI units, joint side; docs/gain_design.md):

- q̇_max = the URDF velocity limit (3 rad/s if none); τ_peak = max(URDF effort limit,
  3·max|G_i|, 10 rad/s²·(max D_ii + J)) (the effort limit is left out when it is not finite,
  and counts at most 30× the other two: an effort limit beyond that is a placeholder for "no
  limit" — 1e4 N·m on a 0.5 kg link, 300 N·m on a wrist — and motors sized for it would make
  the relay of eq. (17) chatter at tens of times the arm's currents; init says so in one
  note);
- K_N = K_e = V / (2 q̇_max): at full speed the back-EMF takes half the supply;
- R = V·K_N / (2 τ_peak): the current of the peak torque takes the other half, so holding
  the worst gravity takes at most V/6;
- L = R · 1 ms (L/R = 1 ms = 10 samples at Ts = 1e-4 s);
- the current of the peak torque τ_peak / K_N = V/(2R) is written as a commented
  ``current_limit`` (a rating comes from the drive's datasheet; the voltage-limited start-up of
  ``gains: auto`` draws up to the stall current V/R, measured 1–2.8× this on the 12 zoo arms);
- gear ratio N = 100, Kt = K_N/N; rotor inertia J_m = c_J·Kt with c_J = 4e-4 kg·m²·A/(N·m)
  (frameless servo motors: 1e-4 kg·m² for 0.125 N·m/A, 2e-5 for 0.07), reflected
  J = J_m N² = c_J K_N N.

An MJCF arm brings its own motor data (:func:`mjcf_actuation`), used in place of the rule:
a ``<motor>`` (or bias-free ``<general>``) on a joint gives N = |gear| (a gear of 1 states no
reduction — the control is the joint torque, as in robosuite's arms — and N is the rule's)
and the effort limit |gear|·max|ctrlrange| (already the robot's ``effort_limit``), a joint's
``armature`` gives J (so J_m = armature/N²), and its ``damping`` and ``frictionloss`` become
the scenario's ``plant.friction`` (viscous and Coulomb): the file's arm, not a guess. ``init``
says which.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from rledctl.errors import ConfigError
from rledctl.formats import format_value
from rledctl.model.robot import joint_unit

__all__ = [
    "EFFORT_CAP",
    "GEAR_RATIO",
    "TIME_CONSTANT",
    "holding_problems",
    "init_robot",
    "joint_report",
    "mjcf_actuation",
    "suggest_actuators",
]

GEAR_RATIO = 100.0  # suggested gear ratio N
TIME_CONSTANT = 1e-3  # suggested L/R [s]
DEFAULT_VELOCITY = 3.0  # [rad/s] when the URDF gives no velocity limit
ACCELERATION = 10.0  # [rad/s²] the dynamic torque floor D_max·q̈ of τ_peak
EFFORT_CAP = 30.0  # the URDF effort limit counts in τ_peak up to this many times the need
GRAVITY_MARGIN = 3.0  # τ_peak ≥ 3·max|G|
ROTOR_PER_KT = 4e-4  # c_J: rotor inertia per torque constant [kg·m²·A/(N·m)]
NOMINAL_OFFSET = 0.1  # the template's nominal L0, R0, Ke0 are ±10 % off the true values


def _range_samples(robot, samples: int, seed: int) -> np.ndarray:
    """q over the joints' ranges (continuous joints [−π, π]) and q_reference: (samples+1, n)."""
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng, samples)
    return np.vstack([robot.q_reference, q])


def joint_report(robot, samples: int = 512, seed: int = 0) -> dict[str, Any]:
    """Per joint: worst gravity torque |G_i(q)| and the range of D_ii(q) over its range.

    Args:
        robot: a :class:`~rledctl.model.robot.RobotModel` (rotor inertias not included).
        samples: random configurations inside the joint limits (plus ``q_reference``).
        seed: seed of the samples.

    Returns:
        ``{"names", "types", "gravity_max" [N·m], "gravity_q" (the worst q per joint,
        (n, n) rad), "D_min", "D_max" [kg·m²], "effort_limit" [N·m], "velocity_limit"
        [rad/s]}``, arrays (n,). G and D are those of eq. (1) without J.
    """
    q = _range_samples(robot, samples, seed)
    model = robot.model.copy()
    model.armature = np.zeros(model.nv)
    data = model.createData()
    G, D = [], []
    for qp in robot.to_pin_q(q):
        G.append(np.array(pin.computeGeneralizedGravity(model, data, qp)))
        D.append(np.diag(np.array(pin.crba(model, data, qp))))
    G, D = np.abs(np.array(G)), np.array(D)
    worst = np.argmax(G, axis=0)
    return {
        "names": list(robot.joint_names),
        "types": list(robot.joint_types),
        "gravity_max": G.max(axis=0),
        "gravity_q": q[worst],
        "D_min": D.min(axis=0),
        "D_max": D.max(axis=0),
        "effort_limit": np.asarray(robot.effort_limit, float),
        "velocity_limit": np.asarray(robot.velocity_limit, float),
    }


def suggest_actuators(
    report: dict[str, Any],
    voltage: float = 48.0,
    gear_ratio: np.ndarray | None = None,
    J: np.ndarray | None = None,
    cap_effort: bool = True,
) -> dict[str, np.ndarray]:
    """One geared DC motor per joint that holds and moves the arm within ``voltage``.

    Args:
        report: :func:`joint_report`'s result.
        voltage: supply voltage V [V] (the voltage limit of every joint).
        gear_ratio: (n,) N per joint where known (NaN: the rule's 100).
        J: (n,) rotor inertia reflected to the joint [kg·m²] where known (NaN: c_J·K_N·N).
        cap_effort: count an effort limit beyond :data:`EFFORT_CAP` × the need as a
            placeholder (a URDF's); False when the limits are the motors' own (an MJCF's
            declared motors).

    Returns:
        ``{"q_dot_max", "tau_peak", "KN", "Ke", "R", "L", "J", "gear_ratio", "Kt",
        "rotor_inertia", "hold_voltage", "current_limit", "effort_capped"}`` (n,) arrays in SI
        units, joint side (KN, Ke, J) and motor side (Kt, rotor_inertia): the sizing rule of the
        module docstring. ``hold_voltage`` = R·max|G|/K_N, the voltage that holds the worst
        gravity (≤ V/6); ``effort_capped`` (bool): the URDF effort limit was beyond
        :data:`EFFORT_CAP` × the need and τ_peak is the cap instead.
    """
    if not (np.isfinite(voltage) and voltage > 0):
        raise ConfigError(f"init: --voltage must be a positive number, got {voltage}")
    vel = np.asarray(report["velocity_limit"], float)
    q_dot_max = np.where(np.isfinite(vel) & (vel > 0), vel, DEFAULT_VELOCITY)
    effort = np.asarray(report["effort_limit"], float)
    effort = np.where(np.isfinite(effort), effort, 0.0)
    G, D_max = np.asarray(report["gravity_max"], float), np.asarray(report["D_max"], float)
    KN = voltage / (2.0 * q_dot_max)
    N = np.full(G.size, GEAR_RATIO) if gear_ratio is None else np.asarray(gear_ratio, float)
    N = np.where(np.isfinite(N) & (N > 0), N, GEAR_RATIO)
    J_rule = ROTOR_PER_KT * KN * N
    J = J_rule if J is None else np.asarray(J, float)
    J = np.where(np.isfinite(J) & (J > 0), J, J_rule)
    need = np.maximum(GRAVITY_MARGIN * G, ACCELERATION * (D_max + J))
    cap = EFFORT_CAP * need if cap_effort else np.inf
    tau_peak = np.maximum(np.minimum(effort, cap), need)
    R = voltage * KN / (2.0 * tau_peak)
    L = R * TIME_CONSTANT
    return {
        "q_dot_max": q_dot_max,
        "tau_peak": tau_peak,
        "KN": KN,
        "Ke": KN.copy(),
        "R": R,
        "L": L,
        "J": J,
        "gear_ratio": N,
        "Kt": KN / N,
        "rotor_inertia": J / N**2,
        "hold_voltage": R * G / KN,
        "current_limit": tau_peak / KN,
        "effort_capped": effort > cap,
    }


def holding_problems(robot, actuators, q_samples: np.ndarray | None = None) -> list[str]:
    """Joints whose motors cannot hold the arm against gravity within their voltage limit or
    current rating.

    At each q of ``q_samples`` (default: the joint ranges, :func:`joint_report`'s samples)
    the steady current holding the arm is I_i = G_i(q)/K_N,i (eq. (1) at rest) and needs
    the voltage R_i·|I_i| (eq. (2) at rest); a joint is listed when that exceeds its
    ``voltage_limit``, or when the current exceeds its ``current_limit``.

    Returns:
        One line per failing joint, naming it, the voltage needed and the limit ([] if none).
    """
    q = _range_samples(robot, 256, 0) if q_samples is None else np.atleast_2d(q_samples)
    model = robot.model.copy()
    model.armature = np.zeros(model.nv)
    data = model.createData()
    G = np.abs(
        np.array([pin.computeGeneralizedGravity(model, data, qp) for qp in robot.to_pin_q(q)])
    )
    KN, R = np.asarray(actuators.KN, float), np.asarray(actuators.R, float)
    limit = np.asarray(actuators.voltage_limit, float)
    need = R * G.max(axis=0) / KN
    rating = np.asarray(getattr(actuators, "current_limit", np.full(KN.size, np.inf)), float)
    I_hold = G.max(axis=0) / KN
    out = []
    for i in range(KN.size):
        effort = joint_unit(robot.joint_types[i], "effort")
        if np.isfinite(limit[i]) and need[i] > limit[i]:
            out.append(
                f"joint '{robot.joint_names[i]}': its motor cannot hold the arm against gravity: "
                f"{G[:, i].max():.3g} {effort} needs {I_hold[i]:.3g} A, i.e. R·I = "
                f"{need[i]:.3g} V > voltage limit {limit[i]:.3g} V (raise K_N or the gear ratio, "
                "or lower R)"
            )
        elif np.isfinite(rating[i]) and I_hold[i] > rating[i]:
            out.append(
                f"joint '{robot.joint_names[i]}': its motor cannot hold the arm against gravity: "
                f"{G[:, i].max():.3g} {effort} needs {I_hold[i]:.3g} A > current_limit "
                f"{rating[i]:.3g} A (raise K_N or the gear ratio)"
            )
    return out


def mjcf_actuation(robot) -> dict[str, Any]:
    """What an MJCF arm declares about its actuators, per actuated joint (NaN: not declared).

    Returns:
        ``{"gear_ratio" (n,) |gear| of the joint's motor, "J" (n,) joint armature [kg·m²],
        "torque_limit" (n,) [N·m] (the robot's effort limit from gear·ctrlrange),
        "viscous" (n,) joint damping [N·m·s/rad], "coulomb" (n,) frictionloss [N·m],
        "motors" {joint: actuator name}, "notes" [lines saying what was used]}``.
    """
    import warnings

    from rledctl.model.mjcf import read_mjcf

    with warnings.catch_warnings():  # load_robot warned already
        warnings.simplefilter("ignore")
        desc = read_mjcf(robot.urdf_path)
    names = robot.joint_names
    joints = [desc.joints[j] for j in names]
    motors = {j: desc.motors[j] for j in names if j in desc.motors}
    # |gear| = 1 maps the control to the joint torque: no reduction stated (robosuite's arms)
    N = np.array([abs(motors[j].gear) if j in motors else np.nan for j in names])
    N = np.where(N == 1.0, np.nan, N)
    J = np.array([j.armature if j.armature > 0 else np.nan for j in joints])
    out = {
        "gear_ratio": N,
        "J": J,
        "torque_limit": np.asarray(robot.effort_limit, float),
        "viscous": np.array([j.damping for j in joints]),
        "coulomb": np.array([j.frictionloss for j in joints]),
        "motors": {j: m.name for j, m in motors.items()},
    }
    file = robot.urdf_path.name
    notes = []
    if motors:
        torque = [j for j in motors if np.isfinite(robot.effort_limit[names.index(j)])]
        geared = [j for j in motors if np.isfinite(N[names.index(j)])]
        unit = [j for j in motors if j not in geared]
        said = []
        if geared:
            said.append(f"gear ratio from <motor gear> for {_listed(geared, names)}")
        if unit:
            said.append(
                f"gear 1 (control = joint torque, no reduction stated) for "
                f"{_listed(unit, names)}: gear ratio by the rule ({GEAR_RATIO:g})"
            )
        if torque:
            said.append(f"torque limit |gear|·ctrlrange for {_listed(torque, names)}")
        notes.append(f"{file}: " + "; ".join(said))
    armed = [names[i] for i in range(len(names)) if np.isfinite(J[i])]
    if armed:
        notes.append(f"{file}: rotor inertia J = joint armature for {_listed(armed, names)}")
    rest = [j for j in names if j not in motors and j not in armed]
    if rest:
        notes.append(f"{file}: no motor or armature for {_listed(rest, names)}: sized by the rule")
    for key, what in (("viscous", "damping"), ("coulomb", "frictionloss")):
        if np.any(out[key] > 0):
            notes.append(f"{file}: joint {what} → the scenario's plant.friction.{key}")
    out["notes"] = notes
    return out


def init_robot(
    source: str | Path,
    out_dir: str | Path,
    voltage: float = 48.0,
    *,
    actuated_joints: list[str] | None = None,
    locked: list[str] | dict[str, float] | None = None,
    xacro_args: dict[str, str] | None = None,
    package_paths: list[str] | None = None,
    balance_inertia: bool = False,
    samples: int = 512,
) -> dict[str, Any]:
    """Write ``<robot>_actuators.yaml`` and ``<robot>.yaml`` (``gains: auto``) into ``out_dir``.

    Args:
        source: zoo/bundled name, URDF, xacro or MJCF file (as
            :func:`~rledctl.model.robot.load_robot`).
        out_dir: directory (created).
        voltage: supply voltage [V], every joint's ``voltage_limit``.
        actuated_joints, locked, xacro_args, package_paths, balance_inertia: as
            :func:`~rledctl.model.robot.load_robot` (written into the scenario's robot).
        samples: configurations of :func:`joint_report`.

    Returns:
        ``{"robot", "actuators" (path), "scenario" (path), "report", "suggestion",
        "problems", "notes"}``; ``problems`` lists the joints the written file cannot hold
        (empty by construction unless the URDF's limits contradict it); ``notes`` says
        what an MJCF's motors gave (:func:`mjcf_actuation`), one line each.
    """
    from rledctl.model.actuators import load_actuators
    from rledctl.model.robot import load_robot
    from rledctl.model.sources import is_file_source
    from rledctl.sim.scenario import named_trajectory

    robot = load_robot(
        source,
        actuated_joints=actuated_joints,
        locked=locked,
        xacro_args=xacro_args,
        package_paths=package_paths,
        balance_inertia=balance_inertia,
    )
    report = joint_report(robot, samples=samples)
    declared = mjcf_actuation(robot) if robot.file_format == "mjcf" else None
    if declared is None:
        sug = suggest_actuators(report, voltage)
    else:
        sug = suggest_actuators(
            report, voltage, declared["gear_ratio"], declared["J"], cap_effort=False
        )
    _note_capped_efforts(robot, report, sug)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    act_path = out / f"{robot.name}_actuators.yaml"
    act_path.write_text(_actuator_yaml(robot, report, sug, voltage, declared))
    src = str(Path(source).expanduser().resolve()) if is_file_source(source) else str(source)
    options = {
        "actuated_joints": list(actuated_joints) if actuated_joints is not None else None,
        "locked": locked,
        "xacro_args": dict(xacro_args) if xacro_args else None,
        "package_paths": [str(Path(p).expanduser().resolve()) for p in package_paths or ()] or None,
        "balance_inertia": True if balance_inertia else None,
    }
    plant = None
    if declared is not None and (np.any(declared["viscous"]) or np.any(declared["coulomb"])):
        plant = {
            "friction": {
                "viscous": [float(x) for x in declared["viscous"]],
                "coulomb": [float(x) for x in declared["coulomb"]],
            }
        }
    scen_path = out / f"{robot.name}.yaml"
    scen_path.write_text(
        _scenario_yaml(
            robot, src, act_path.name, named_trajectory("sinusoid", robot), options, plant
        )
    )
    problems = holding_problems(robot, load_actuators(act_path, robot))
    return {
        "robot": robot.name,
        "actuators": str(act_path),
        "scenario": str(scen_path),
        "report": report,
        "suggestion": sug,
        "problems": problems,
        "notes": declared["notes"] if declared is not None else [],
    }


def _listed(names: list[str], every: tuple[str, ...] = (), limit: int = 4) -> str:
    if every and list(names) == list(every):
        return f"every joint ({len(names)})"
    shown = ", ".join(names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def _note_capped_efforts(robot, report, sug) -> None:
    """One note naming the joints whose URDF effort limit the sizing did not use."""
    capped = [i for i, c in enumerate(sug["effort_capped"]) if c]
    if not capped:
        return
    import warnings

    from rledctl.errors import Notice

    listed = ", ".join(
        f"{report['names'][i]} {report['effort_limit'][i]:.3g} → {sug['tau_peak'][i]:.3g}"
        for i in capped
    )
    warnings.warn(
        f"init: {robot.name}: URDF effort limits beyond {EFFORT_CAP:g}× what the arm can need "
        f"(3·max|G|, 10 rad/s²·(D_ii + J)) taken as placeholders; motors sized for τ_peak "
        f"[N·m] {listed} (edit the written motors if the limits are real)",
        Notice,
        stacklevel=3,
    )


# --------------------------------------------------------------------------- writing


def _v(x) -> str:
    return format_value(x, 4)


def _limit(x: float, unit: str) -> str:
    return f"{x:.4g} {unit}" if np.isfinite(x) else "none"


def _actuator_yaml(robot, rep, sug, voltage: float, declared=None) -> str:
    fmt = "MJCF" if robot.file_format == "mjcf" else "URDF"
    fmt_n = _v if declared is None else _g6  # the MJCF's armature: J = rotor_inertia·N² kept
    lines = [
        f"# Actuators of {robot.name} ({robot.urdf_path.name}): one geared DC motor per actuated",
        f"# joint, written by `rledctl init` for a {voltage:g} V supply. A template: replace the",
        "# motor data with your datasheets and the nominal values with your identification.",
        "#",
        "# Sizing rule (src/rledctl/studies/sizing.py, docs/gain_design.md), per joint:",
        "#   K_N = K_e = V/(2 q̇_max)  (back-EMF at full speed takes half the supply)",
        "#   R = V·K_N/(2 τ_peak),  τ_peak = max(URDF effort, 3·max|G|, 10 rad/s²·(max D_ii + J))",
        "#   L = R·1 ms;  gear ratio N = 100;  rotor inertia 4e-4·Kt, so J = 4e-4·K_N·N",
        "# so holding the worst gravity torque takes at most V/6 (hold_voltage below).",
        "# current_limit (commented out, τ_peak/K_N shown): the drive's peak current rating [A];",
        "# given, rledctl check / simulate / tune compare the currents with it (not enforced).",
        "# nominal: the controller's L0, R0, Ke0, here ±10 % off the true values so that the",
        "# robust term of eq. (17) has a mismatch to cover; delta (eq. (16)) is derived as",
        "# delta_margin × max|true − nominal|.",
    ]
    if declared is not None:
        lines += [
            f"# From the MJCF ({robot.urdf_path.name}): where a joint has a <motor>, gear_ratio",
            "# = |gear| and τ_peak ≥ its torque limit |gear|·ctrlrange; where it has an armature,",
            "# J = armature (rotor_inertia = armature/N²). Its damping and frictionloss are the",
            "# scenario's plant.friction.",
        ]
    lines += [
        "delta_margin: 1.5",
        "",
        "joints:",
    ]
    for i, name in enumerate(rep["names"]):
        s = 1.0 if i % 2 == 0 else -1.0
        off = NOMINAL_OFFSET

        def u(quantity: str, kind: str = rep["types"][i]) -> str:
            return joint_unit(kind, quantity)

        lines += [
            f"  {name}:",
            f"    # {rep['types'][i]}; worst |G| over the range = {_v(rep['gravity_max'][i])} "
            f"{u('effort')}; D_ii = {_v(rep['D_min'][i])} … {_v(rep['D_max'][i])} "
            f"{u('inertia')}",
            f"    # {fmt} effort limit {_limit(rep['effort_limit'][i], u('effort'))}, velocity "
            f"limit {_limit(rep['velocity_limit'][i], u('q_dot'))}; sized for q̇_max = "
            f"{_v(sug['q_dot_max'][i])} {u('q_dot')}, τ_peak = {_v(sug['tau_peak'][i])} "
            f"{u('effort')}",
            f"    # K_N = {_v(sug['KN'][i])} {u('K_N')}, J = {_v(sug['J'][i])} {u('inertia')}; "
            f"hold_voltage = {_v(sug['hold_voltage'][i])} V of {voltage:g} V",
            *_declared_comment(declared, name, i, rep["types"][i]),
            f"    motor: {{Kt: {fmt_n(sug['Kt'][i])}, rotor_inertia: "
            f"{fmt_n(sug['rotor_inertia'][i])}, gear_ratio: {fmt_n(sug['gear_ratio'][i])}}}",
            f"    L: {_v(sug['L'][i])}",
            f"    R: {_v(sug['R'][i])}",
            f"    voltage_limit: {voltage:g}",
            f"    # current_limit: {_v(sug['current_limit'][i])}   # [A] your drive's peak rating "
            "(τ_peak/K_N shown)",
            f"    nominal: {{L: {_v(sug['L'][i] * (1 + s * off))}, "
            f"R: {_v(sug['R'][i] * (1 - s * off))}, Ke: {_v(sug['Ke'][i] * (1 + s * off))}}}",
        ]
    return "\n".join(lines) + "\n"


def _g6(x: float) -> str:
    return format_value(x, 6)


def _declared_comment(declared, name: str, i: int, joint_type: str) -> list[str]:
    """The template's comment on what the MJCF declared for joint ``name`` (or nothing)."""
    if declared is None:
        return []
    said = []
    if name in declared["motors"]:
        limit = _limit(declared["torque_limit"][i], joint_unit(joint_type, "effort"))
        what = "force" if joint_type == "prismatic" else "torque"
        said.append(
            f"<motor name='{declared['motors'][name]}'>: gear {_g6(declared['gear_ratio'][i])}, "
            f"{what} limit {limit}"
        )
    if np.isfinite(declared["J"][i]):
        said.append(f"armature {_g6(declared['J'][i])} {joint_unit(joint_type, 'inertia')}")
    return [f"    # from the MJCF: {'; '.join(said)}"] if said else []


def _scenario_yaml(robot, source, act_name, traj, options, plant=None) -> str:
    import yaml

    robot_entry: Any = source
    given = {k: v for k, v in options.items() if v is not None}
    if given:
        robot_entry = {"source": source, **given}
    data = {
        "name": robot.name,
        "robot": robot_entry,
        "actuators": act_name,
        **({"plant": plant} if plant else {}),
        "trajectory": traj,
        "initial": {"q_offset": 0.02, "q_dot": "desired"},
        "controller": {"name": "hybrid", "gains": "auto"},
        "simulation": {"Ts": 1e-4, "duration": 10.0, "log_every": 10},
    }
    head = (
        f"# {robot.name} with the hybrid adaptive/robust controller (eqs. (6)–(20)), written by\n"
        "# `rledctl init`. gains: auto designs every gain from the model, the actuators and Ts\n"
        "# (docs/gain_design.md); `rledctl check` on this file explains them.\n"
    )
    return head + yaml.safe_dump(data, sort_keys=False, default_flow_style=None)
