"""Does ``rledctl check`` agree with the run? Its verdict against 10 s compiled runs.

A corpus of scenarios (:func:`corpus`) — zoo arms with ``init``'s actuators and ``gains:
auto``, arms outside the zoo (the xacro test arm with and without its gripper and payload,
the MJCF test arm, synthetic random URDFs, and pybullet's Panda, iiwa and xArm6 URDFs of
tests/data/corpus), perturbed plants (payloads, inertia and motor deviations
the controller does not know), the paper's two-link cases, and deliberately bad gains that
should diverge (κ × 20, Γ × 20, σ × 1000, Ts × 10, a lowered rotor inertia) or that only
look bad (a boundary layer thinner than the relay's chatter) — is checked
(:func:`~rledctl.studies.check.check_scenario`, and ``quick_check`` as ``simulate`` runs it)
and run (:func:`~rledctl.sim.ensemble.simulate_many`, compiled). :func:`run_agreement`
returns one row per case and the confusion matrix of the prediction

- *predicts divergence*: ``stability_perfect_current``, ``stability_electrics`` or
  ``peak_current`` fails (what makes ``simulate`` print "check predicts divergence")

against the outcome

- *diverged*: the run stopped (status ``diverged``);
- *converged*: bounded, last-quarter RMS q̃ (max over joints) below
  :data:`~rledctl.studies.sweep_table.CONVERGED_RMS` and ≥
  :data:`~rledctl.studies.sweep_table.CONVERGED_RATIO` × below the first second's;
- *bounded*: neither.

Goals (issue 21): no divergence predicted for a run that converges; ≥ 90 % of the diverged
runs predicted; no ``gains: auto`` design (unperturbed plant) failing its own check.
``benchmarks/bench_check_agreement.py`` runs it and writes the table.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "HELD_OUT_ARMS",
    "LAW_ARMS",
    "Case",
    "corpus",
    "confusion",
    "law_corpus",
    "run_agreement",
]

_ROOT = Path(__file__).resolve().parents[3]


@dataclass(frozen=True)
class Case:
    """One scenario of the corpus: ``kind`` is ``auto`` (gains: auto on the nominal plant),
    ``perturbed`` (auto gains, a plant the controller does not know), ``explicit`` (a
    scenario's own gains) or ``bad`` (gains or timing made bad on purpose)."""

    name: str
    kind: str
    scenario: Any
    note: str = ""


def _init(source: str, out: Path, **kw) -> Any:
    """``rledctl init`` into ``out`` and its scenario (10 s)."""
    from rledctl.sim.scenario import load_scenario
    from rledctl.studies.sizing import init_robot

    res = init_robot(source, out, **kw)
    return load_scenario(res["scenario"]).with_updates(simulation={"duration": 10.0})


def _explicit(scenario) -> dict[str, Any]:
    """The scenario's gains as numbers (auto resolved)."""
    setup = scenario.build()
    g = setup.controller.gains.to_dict()
    g["gamma_sq"] = setup.controller.gains.gamma_sq
    g.pop("gamma", None)
    return {k: v for k, v in g.items() if v is not None}


def _with_gains(scenario, **changes: Callable[[Any], Any] | Any):
    """The scenario with its (resolved) gains changed: a value, or a function of the old."""
    g = _explicit(scenario)
    for k, v in changes.items():
        g[k] = v(g.get(k)) if callable(v) else v
    return scenario.with_updates(controller={"name": "hybrid", "gains": g})


def _scaled(factor: float) -> Callable[[Any], Any]:
    def f(value):
        if isinstance(value, (list, tuple)):
            return [float(x) * factor for x in value]
        return float(value) * factor

    return f


def random_arm_urdf(path: Path, seed: int, links: int) -> Path:
    """A serial arm with random lengths, masses, inertias, centre-of-mass offsets and axes."""
    rng = np.random.default_rng(seed)
    parts = [f'<robot name="random_arm_{seed}">', '<link name="base"/>']
    parent, prev = "base", 0.1
    axes = ("0 0 1", "0 1 0", "1 0 0")
    for i in range(links):
        m = rng.uniform(0.4, 4.0)
        ln = rng.uniform(0.15, 0.5)
        r = rng.uniform(0.03, 0.07)
        ixx = m * (3 * r * r + ln * ln) / 12
        izz = m * r * r / 2
        c = rng.uniform(-0.02, 0.02, 2)
        axis = axes[0] if i == 0 else axes[1 + (i + seed) % 2]
        parts += [
            f'<link name="l{i}"><inertial><origin xyz="{c[0]:.4f} {c[1]:.4f} {ln / 2:.4f}"/>'
            f'<mass value="{m:.4f}"/><inertia ixx="{ixx:.5f}" iyy="{ixx + 0.5 * izz:.5f}" '
            f'izz="{izz:.5f}" ixy="{0.01 * ixx:.6f}" ixz="0" iyz="0"/></inertial></link>',
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="l{i}"/>'
            f'<origin xyz="0 0 {prev:.4f}"/><axis xyz="{axis}"/>'
            '<limit lower="-2.6" upper="2.6" effort="80" velocity="2.5"/></joint>',
        ]
        parent, prev = f"l{i}", ln
    parts.append(
        f'<link name="tool"/><joint name="tool_mount" type="fixed"><parent link="{parent}"/>'
        f'<child link="tool"/><origin xyz="0 0 {prev:.4f}"/></joint>'
    )
    parts.append("</robot>")
    path.write_text("\n".join(parts))
    return path


def corpus(work: Path, quick: bool = False) -> list[Case]:
    """The cases (module docstring), their init files written under ``work``.

    ``quick``: a small corpus (the xacro arm's auto design and five bad variants, the paper
    case, its lowered rotor inertia and a thin boundary layer) for a slow test.
    """
    from rledctl.sim.scenario import load_scenario

    work = Path(work)
    configs = _ROOT / "configs"
    data = _ROOT / "tests" / "data"
    xacro = data / "xacro" / "ws" / "src" / "demo_arm_description" / "urdf"
    arm = xacro / "demo_arm.urdf.xacro"
    gripper = {"payload_mass": "0.8", "with_gripper": "true"}
    extra = [str(data / "xacro" / "extra")]
    cases: list[Case] = []

    def add(name, kind, scenario, note=""):
        cases.append(Case(name, kind, scenario, note))

    paper = load_scenario(configs / "two_link_paper.yaml").with_updates(
        simulation={"duration": 10.0}
    )
    practical = load_scenario(configs / "two_link_practical.yaml").with_updates(
        simulation={"duration": 10.0}
    )
    grip = _init(str(arm), work / "demo_arm_grip", xacro_args=gripper, package_paths=extra)
    add("demo_arm+gripper+0.8kg", "auto", grip, "xacro, not in the zoo")
    add("paper", "explicit", paper, "configs/two_link_paper.yaml")
    add("practical ε=0.1 A", "bad", _with_gains(practical, boundary_layer=0.1), "thin layer")
    add("demo_arm+gripper κ×20", "bad", _with_gains(grip, kappa=_scaled(20.0)))
    add("demo_arm+gripper Γ×20", "bad", _with_gains(grip, Gamma=_scaled(20.0)))
    add(
        "demo_arm+gripper Ts×10",
        "bad",
        grip.with_updates(simulation={"Ts": 1e-3}),
        "auto at Ts = 1e-3 s",
    )
    if quick:
        unsat = {"saturate_voltage": False}
        add(
            "demo_arm+gripper Γ×20, no saturation",
            "bad",
            _with_gains(grip, Gamma=_scaled(20.0), **unsat),
        )
        add(
            "demo_arm+gripper σ×10, no saturation",
            "bad",
            _with_gains(grip, sigma=_scaled(10.0), **unsat),
        )
        add("paper J = 0.05", "bad", paper.with_updates(plant={"electrical": {"J": 0.05}}))
        return cases

    # ---- zoo arms: configs/ scenarios, or init's actuators
    zoo = {}
    for name in ("ur5", "panda", "kinova", "z1", "double_pendulum"):
        sc = load_scenario(configs / f"{name}.yaml").with_updates(simulation={"duration": 10.0})
        zoo[name] = sc
        plant = sc.spec.plant
        kind = "perturbed" if plant.payload or plant.inertia_scale != 1.0 else "auto"
        add(name, kind, sc, f"configs/{name}.yaml")
    inits = {}
    for name in ("ur3", "ur10", "xarm7", "bravo7_no_ee", "asr_twodof"):
        inits[name] = _init(name, work / name)
        add(f"{name} (init)", "auto", inits[name])
    # ---- arms outside the zoo
    add("demo_arm (init)", "auto", _init(str(arm), work / "demo_arm"), "xacro")
    add(
        "ur5_motors.xml (init)",
        "auto",
        _init(str(data / "mjcf" / "ur5_motors.xml"), work / "mjcf"),
        "MJCF",
    )
    add(
        "skew_prismatic (init)",
        "auto",
        _init(str(data / "skew_prismatic.urdf"), work / "skew"),
        "prismatic joints",
    )
    randoms = {}
    for seed, links in ((1, 3), (2, 5), (5, 6)):
        urdf = random_arm_urdf(work / f"random_{seed}.urdf", seed, links)
        randoms[seed] = _init(str(urdf), work / f"random_{seed}")
        add(f"random_{seed} ({links} links, init)", "auto", randoms[seed], "synthetic URDF")
    # real files other tools ship (tests/data/corpus: pybullet's, geometry removed)
    corpus_dir = data / "corpus"
    for name, rel, kw in (
        ("panda", "pybullet_panda.urdf", {}),
        ("kuka iiwa", "kuka_iiwa.urdf", {}),
        ("xarm6", "xarm6_robot.urdf", {"balance_inertia": True}),
    ):
        sc = _init(str(corpus_dir / rel), work / f"pb_{name.replace(' ', '_')}", **kw)
        add(f"pybullet {name} (init)", "auto", sc, "tests/data/corpus")
    # ---- perturbed plants: auto gains designed for the nominal model
    ur10, xarm7 = inits["ur10"], inits["xarm7"]
    add(
        "ur10 + 5 kg payload",
        "perturbed",
        ur10.with_updates(plant={"payload": {"mass": 5.0, "frame": "tool0"}}),
    )
    add(
        "xarm7 + 2 kg, inertia ×1.3",
        "perturbed",
        xarm7.with_updates(
            plant={"inertia_scale": 1.3, "payload": {"mass": 2.0, "frame": "link7"}}
        ),
    )
    add(
        "random_2 L×1.2 R×0.8 Ke×1.2",
        "perturbed",
        randoms[2].with_updates(
            plant={"electrical": {"L_scale": 1.2, "R_scale": 0.8, "Ke_scale": 1.2}}
        ),
    )
    add(
        "demo_arm+gripper inertia ×0.7",
        "perturbed",
        grip.with_updates(plant={"inertia_scale": 0.7}),
    )
    add("practical", "explicit", practical, "configs/two_link_practical.yaml")
    # ---- bad gains and timing
    for base_name, base in (("ur5", zoo["ur5"]), ("xarm7", xarm7), ("random_2", randoms[2])):
        add(f"{base_name} Γ×20", "bad", _with_gains(base, Gamma=_scaled(20.0)))
        add(f"{base_name} κ×20", "bad", _with_gains(base, kappa=_scaled(20.0)))
    add("ur10 σ×1000", "bad", _with_gains(ur10, sigma=_scaled(1000.0)))
    add("bravo7 Γ×5", "bad", _with_gains(inits["bravo7_no_ee"], Gamma=_scaled(5.0)))
    add("z1 Ts×10", "bad", zoo["z1"].with_updates(simulation={"Ts": 1e-3}), "auto at 1e-3 s")
    add("random_1 Ts×10", "bad", randoms[1].with_updates(simulation={"Ts": 1e-3}))
    add(
        "paper J = 0.05",
        "bad",
        paper.with_updates(plant={"electrical": {"J": 0.05}}),
        "rotor inertia lowered under the paper's gains",
    )
    add("paper Ts = 2e-3", "bad", paper.with_updates(simulation={"Ts": 2e-3}))
    add("ur10 ε = 1e-4 A", "bad", _with_gains(ur10, boundary_layer=1e-4), "thin layer")
    add("panda Γ×3", "bad", _with_gains(zoo["panda"], Gamma=_scaled(3.0)))
    for f in (2.0, 5.0):
        add(f"demo_arm+gripper Γ×{f:g}", "bad", _with_gains(grip, Gamma=_scaled(f)))
        add(f"ur10 Γ×{f:g}", "bad", _with_gains(ur10, Gamma=_scaled(f)))
    # the gains designed for Ts = 1e-4 s run at Ts = 1e-3 s
    for base_name, base in (("demo_arm+gripper", grip), ("ur5", zoo["ur5"])):
        g = _explicit(base)
        for sat in (True, False):
            sc = base.with_updates(
                controller={"name": "hybrid", "gains": {**g, "saturate_voltage": sat}},
                simulation={"Ts": 1e-3},
            )
            add(
                f"{base_name} gains of 1e-4 s at Ts = 1e-3 s{'' if sat else ', no saturation'}",
                "bad",
                sc,
            )
    # without the voltage saturation of gains: auto nothing bounds an unstable loop
    unsat = {"saturate_voltage": False}
    for base_name, base in (
        ("demo_arm+gripper", grip),
        ("ur5", zoo["ur5"]),
        ("random_2", randoms[2]),
        ("xarm7", xarm7),
    ):
        for label, change in (
            ("κ×20", {"kappa": _scaled(20.0)}),
            ("Γ×5", {"Gamma": _scaled(5.0)}),
            ("Γ×20", {"Gamma": _scaled(20.0)}),
            ("σ×10", {"sigma": _scaled(10.0)}),
        ):
            add(f"{base_name} {label}, no saturation", "bad", _with_gains(base, **change, **unsat))
    add(
        "z1 Ts×10, no saturation",
        "bad",
        _with_gains(zoo["z1"], **unsat).with_updates(simulation={"Ts": 1e-3}),
    )
    add("demo_arm+gripper κ×5", "bad", _with_gains(grip, kappa=_scaled(5.0)))
    add("ur5 σ×10", "bad", _with_gains(zoo["ur5"], sigma=_scaled(10.0)))
    return cases


#: The arms of :func:`law_corpus` (zoo names, ``rledctl init``'s actuators).
LAW_ARMS = ("ur5", "panda", "kinova", "z1", "xarm7", "double_pendulum", "two_link")

#: Arms the start-up criterion (``start_up``, studies/check.py) was not looked at on while it
#: was written (it was derived on double_pendulum, ur5 and kinova runs): zoo arms outside
#: :data:`LAW_ARMS` and synthetic random URDFs (``random_<seed>_<links>``:
#: :func:`random_arm_urdf`), the held-out half of issue 31's corpus.
HELD_OUT_ARMS = (
    "ur3",
    "ur10",
    "bravo7_no_ee",
    "asr_twodof",
    "random_1_3",
    "random_2_5",
    "random_5_6",
)


def law_corpus(
    work: Path, arms: tuple[str, ...] = LAW_ARMS, duration: float = 2.0, laws: bool = True
) -> list[Case]:
    """The corpus of issue 31: on every arm (``rledctl init``'s motors, ``gains: auto``) the
    auto design and its variants Γ×3, Γ×10, κ×10, Ts×10 (each with and without voltage
    saturation), a boundary layer 0.01 × the relay's chatter ρTs/(2L), a 1 V supply; and,
    with ``laws``, the other laws on the same arm: su1995 (the auto gains), computed torque
    and a user's PD (:class:`~rledctl.control.examples.PDCurrent`, tests/custom_laws.py as a
    plugin). Runs of ``duration`` seconds. Arms whose init fails are left out (said in the
    first case's note)."""
    from rledctl.studies.stability import relay_amplitude

    work = Path(work)
    cases: list[Case] = []
    unsat = {"saturate_voltage": False}
    plugin = str(_ROOT / "tests" / "custom_laws.py")
    for arm in arms:
        source = arm
        if arm.startswith("random_"):  # random_<seed>_<links>: a synthetic URDF
            _, seed, links = arm.split("_")
            source = str(random_arm_urdf(work / f"{arm}.urdf", int(seed), int(links)))
        base = _init(source, work / arm).with_updates(simulation={"duration": float(duration)})
        setup = base.build()
        g = setup.controller.gains
        rho = relay_amplitude(setup, g.delta_hat0, np.linspace(0.0, duration, 201))[0]
        L_min = float(np.min(setup.actuators.L))
        chatter = float(np.max(rho)) * setup.settings.Ts / (2.0 * L_min)

        def add(label, kind, sc, note="", arm=arm):
            cases.append(Case(f"{arm} {label}", kind, sc, note))

        add("auto", "auto", base)
        for label, change in (
            ("Γ×3", {"Gamma": _scaled(3.0)}),
            ("Γ×10", {"Gamma": _scaled(10.0)}),
            ("κ×10", {"kappa": _scaled(10.0)}),
        ):
            add(label, "bad", _with_gains(base, **change))
            add(f"{label}, no saturation", "bad", _with_gains(base, **change, **unsat))
        slow = _with_gains(base).with_updates(simulation={"Ts": 10 * setup.settings.Ts})
        add("Ts×10", "bad", slow, "auto's gains at 10 Ts")
        add(
            "Ts×10, no saturation",
            "bad",
            _with_gains(base, **unsat).with_updates(simulation={"Ts": 10 * setup.settings.Ts}),
        )
        add("ε = 0.01·ρTs/(2L)", "bad", _with_gains(base, boundary_layer=0.01 * chatter))
        add(
            "1 V supply",
            "bad",
            base.with_updates(plant={"electrical": {"voltage_limit": 1.0}}),
            "the motors cannot hold the arm",
        )
        if not laws:
            continue
        add(
            "su1995",
            "law",
            _with_gains(base).with_updates(controller={"name": "su1995", "gains": _explicit(base)}),
        )
        add(
            "computed_torque",
            "law",
            base.with_updates(controller={"name": "computed_torque", "gains": {}}),
        )
        add(
            "user PD (pd_current)",
            "law",
            base.with_updates(controller={"plugin": plugin, "name": "pd_current", "gains": {}}),
        )
    return cases


def _outcome(result, limit: np.ndarray) -> tuple[str, dict[str, Any]]:
    from rledctl.studies.sweep_table import CONVERGED_RATIO, CONVERGED_RMS

    if isinstance(result, Exception):
        from rledctl.errors import DivergenceError

        if isinstance(result, DivergenceError):
            return "diverged", {"cause": str(result)}
        return "error", {"cause": f"{type(result).__name__}: {result}"}
    m = result.metrics
    if m["status"] != "ok":
        div = result.info.get("divergence") or {}
        return "diverged", {"cause": div.get("cause"), "t_end": m["t_end"]}
    last = max(m["rms_q_tilde_last_quarter"])
    first = max(m["rms_q_tilde_first_second"])
    conv = last < CONVERGED_RMS and first >= CONVERGED_RATIO * last
    info = {
        "rms_last_quarter": last,
        "rms_first_second": first,
        "max_abs_u": m["max_abs_u_overall"],
    }
    return ("converged" if conv else "bounded"), info


def run_agreement(cases: list[Case], say: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Check and run every case; the rows and :func:`confusion` (module docstring)."""
    from rledctl.sim.ensemble import simulate_many
    from rledctl.studies.check import check_scenario, quick_check

    say = say or (lambda _m: None)
    rows: list[dict[str, Any]] = []
    limits: list[np.ndarray] = []
    t0 = time.perf_counter()
    for c in cases:
        say(f"check {c.name}")
        t = time.perf_counter()
        report = check_scenario(c.scenario)
        check_s = time.perf_counter() - t
        levels = {f.name: f.level for f in report.findings}
        stab = {
            f.name: f
            for f in report.findings
            if f.name.startswith("stability") or f.name in ("peak_current", "start_up")
        }
        setup = c.scenario.build()
        quick = quick_check(setup)
        limits.append(
            np.broadcast_to(np.asarray(setup.actuators.voltage_limit, float), (setup.robot.n,))
        )
        electrics = stab.get("stability_electrics")
        perfect = stab.get("stability_perfect_current")
        verdict = "none"
        if electrics is not None:
            verdict = (
                "not analysed"
                if electrics.message.startswith("not analysed")
                else {"pass": "stable", "warn": "marginal", "fail": "diverges"}[electrics.level]
            )
        diag = (electrics.details if electrics is not None else {}) or {}
        rows.append(
            {
                "case": c.name,
                "kind": c.kind,
                "note": c.note,
                "controller": report.controller,
                "predicts_divergence": any(f.level == "fail" for f in stab.values()),
                # what simulate's quick check should say: the same findings but the simulated
                # start-up (the run that follows is that simulation)
                "predicts_before_run": any(
                    f.level == "fail" for k, f in stab.items() if k != "start_up"
                ),
                "quick_check_predicts": any(
                    line.startswith(("stability", "peak_current")) for line in quick
                ),
                "check_ok": report.ok,
                "failed": [k for k, v in levels.items() if v == "fail"],
                "warned": [k for k, v in levels.items() if v == "warn"],
                "stability_verdict": verdict,
                "max_abs_z_perfect": None if perfect is None else perfect.value,
                "max_abs_z_electrics": None if electrics is None else electrics.value,
                "electrics_level": None if electrics is None else electrics.level,
                "perfect_level": None if perfect is None else perfect.level,
                "diagnosis": {k: v for k, v in diag.items() if k.startswith(("max_abs", "sat"))},
                "check_s": check_s,
            }
        )
    say(f"running {len(cases)} scenarios (compiled, ensembles where they share a structure)")
    t = time.perf_counter()
    results = simulate_many([c.scenario for c in cases])
    run_s = time.perf_counter() - t
    for row, res, limit in zip(rows, results, limits, strict=True):
        outcome, info = _outcome(res, limit)
        row.update(outcome=outcome, **info)
    return {
        "rows": rows,
        "confusion": confusion(rows),
        "timings": {"total_s": time.perf_counter() - t0, "runs_s": run_s},
    }


def confusion(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Counts of (predicts divergence, outcome), and the goals' numbers."""
    table = {
        pred: {o: 0 for o in ("converged", "bounded", "saturated", "diverged", "error")}
        for pred in ("predicts divergence", "no divergence predicted")
    }
    for r in rows:
        pred = "predicts divergence" if r["predicts_divergence"] else "no divergence predicted"
        table[pred][r["outcome"]] += 1
    diverged = [r for r in rows if r["outcome"] in ("diverged", "saturated")]
    predicted = [r for r in diverged if r["predicts_divergence"]]
    false_alarms = [
        r["case"] for r in rows if r["predicts_divergence"] and r["outcome"] == "converged"
    ]
    auto_failing = [r["case"] for r in rows if r["kind"] == "auto" and not r["check_ok"]]
    false_diverges = [
        r["case"] for r in rows if r["predicts_divergence"] and r["outcome"] != "diverged"
    ]
    per_law: dict[str, dict[str, int]] = {}
    for r in rows:
        counts = per_law.setdefault(r.get("controller", "?"), {})
        v = r.get("stability_verdict", "none")
        counts[v] = counts.get(v, 0) + 1
    quick_disagrees = [
        r["case"] for r in rows if r.get("quick_check_predicts") != r["predicts_before_run"]
    ]
    return {
        "false_diverges": false_diverges,
        "verdicts_per_law": per_law,
        "quick_check_disagrees": quick_disagrees,
        "table": table,
        "runs": len(rows),
        "diverged": len(diverged),
        "diverged_predicted": len(predicted),
        "recall": len(predicted) / len(diverged) if diverged else math.nan,
        "false_divergence_on_converged": false_alarms,
        "auto_designs_failing_check": auto_failing,
        "missed": [r["case"] for r in diverged if not r["predicts_divergence"]],
    }
