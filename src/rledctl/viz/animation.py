"""A run as one self-contained HTML page: the arm in 3D, its desired posture as a ghost.

:func:`animate` samples a :class:`~rledctl.sim.results.SimResult` at a display frame rate
(30 fps by default: 601 frames for a 20 s run), places every body of the
:func:`~rledctl.viz.scene.robot_scene` with Pinocchio (``framesForwardKinematics`` on the
measured q and on q_d per frame) and writes the meshes (quantised), the placements
(position + quaternion, float32) and the joint values into one HTML file together with a
small WebGL player (``player.js``, no third-party code): no server, no network, no
kinematics in the page. A diverged run is animated up to the divergence, which the page
marks. docs/animation.md explains the choice.
"""

from __future__ import annotations

import base64
import html
import json
import math
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from rledctl.errors import ModelError, RledError
from rledctl.interrupt import import_module
from rledctl.model.robot import RobotModel, load_robot
from rledctl.sim.results import SimResult
from rledctl.viz.scene import DEFAULT_MAX_TRIANGLES, RobotScene, robot_scene

__all__ = ["Animation", "animate", "write_animation", "DEFAULT_FPS"]

#: Display frames per second of simulated time (the page interpolates between them).
DEFAULT_FPS = 30.0


@dataclass
class Animation:
    """A rendered animation page: ``html`` (the whole file) and what it shows.

    In a notebook it displays itself inline (``_repr_html_``: an ``<iframe srcdoc>``, so
    several animations in one notebook do not share scripts); :meth:`save` writes the file.
    """

    html: str
    n_frames: int
    t_start: float
    t_end: float
    geometry: str
    n_triangles: int
    diverged: bool
    notes: list[str] = field(default_factory=list)
    #: wall time [s] of the steps: robot_s, scene_s (meshes), placements_s, page_s
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def size_bytes(self) -> int:
        return len(self.html.encode("utf-8"))

    def save(self, path: str | Path) -> Path:
        """Write the page to ``path`` (a directory gets ``animation.html``); return the path."""
        out = Path(path)
        if out.is_dir() or (not out.suffix and not out.exists()):
            out = out / "animation.html"
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(self.html, encoding="utf-8")
        return out

    def _repr_html_(self) -> str:
        return (
            '<div style="width:100%"><iframe style="width:100%;height:560px;border:1px solid #ccc" '
            f'srcdoc="{html.escape(self.html, quote=True)}"></iframe></div>'
        )

    def display(self):
        """An ``IPython.display.HTML`` object of the inline view (for ``display(...)``)."""
        from IPython.display import HTML

        return HTML(self._repr_html_())


def animate(
    result: SimResult,
    robot: RobotModel | str | Path | None = None,
    *,
    scenario: Any = None,
    payloads: Iterable[Any] | None = None,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    meshes: bool = True,
    max_triangles: int = DEFAULT_MAX_TRIANGLES,
    title: str | None = None,
) -> Animation:
    """The animation page of ``result``.

    Args:
        result: the run (``t``, ``q``, ``q_des``; ``info["status"]``/``["divergence"]``).
        robot: the arm, or a source for :func:`~rledctl.model.robot.load_robot`. Default:
            the scenario's robot, else ``result.info["robot"]``.
        scenario: a :class:`~rledctl.sim.scenario.Scenario`: its robot and payloads.
        payloads: payloads to draw (objects with ``frame``, ``offset``, ``radius``,
            ``mass``); default: the scenario's.
        fps: display frames per simulated second (the page interpolates between them).
        speed: initial playback speed (1 = real time).
        meshes: False draws link geometry even where the URDF's meshes resolve.
        max_triangles: triangle budget of the meshes (decimated to fit).
        title: heading of the page (default: scenario, robot and controller).

    Raises:
        ModelError: the robot's joints are not the result's, or a payload frame is unknown.
        RledError: no robot can be found, or nothing finite to animate.
    """
    if not (math.isfinite(fps) and fps > 0):
        raise RledError(f"animate: fps must be positive, got {fps}")
    if not (math.isfinite(speed) and speed > 0):
        raise RledError(f"animate: speed must be positive, got {speed}")
    clock = [time.perf_counter()]
    timings: dict[str, float] = {}

    def lap(name: str) -> None:
        clock.append(time.perf_counter())
        timings[name] = clock[-1] - clock[-2]

    robot = _resolve_robot(result, robot, scenario)
    if payloads is None:
        payloads = _scenario_payloads(scenario) if scenario is not None else ()
    _check_joints(result, robot)
    lap("robot_s")
    import_module("trimesh")  # first, out of trimesh's own imports, which swallow a Ctrl-C
    scene = robot_scene(robot, payloads, meshes=meshes, max_triangles=max_triangles)
    lap("scene_s")
    times, q, q_des, cut = _frames(result, fps)
    poses = _placements(robot, scene, q)
    ghost = _placements(robot, scene, q_des)
    lap("placements_s")
    data = _page_data(result, robot, scene, times, q, q_des, poses, ghost, cut, speed, title)
    page = _render_page(data)
    lap("page_s")
    return Animation(
        html=page,
        n_frames=int(times.size),
        t_start=float(times[0]),
        t_end=float(times[-1]),
        geometry=scene.geometry,
        n_triangles=scene.n_triangles,
        diverged=cut is not None,
        notes=list(scene.notes),
        timings=timings,
    )


def write_animation(
    result: SimResult, path: str | Path, robot: RobotModel | str | Path | None = None, **kwargs
) -> Path:
    """:func:`animate` and save: ``path`` is a file or a directory (→ ``animation.html``)."""
    return animate(result, robot, **kwargs).save(path)


# --------------------------------------------------------------------------- inputs


def _resolve_robot(result: SimResult, robot, scenario) -> RobotModel:
    if isinstance(robot, RobotModel):
        return robot
    if robot is not None:
        return load_robot(robot)
    if scenario is not None:
        return scenario.build_robot()
    name = result.info.get("robot")
    if not name:
        raise RledError("animate: the result names no robot (info['robot']); pass robot=...")
    try:
        return load_robot(name)
    except ModelError as exc:
        raise RledError(
            f"animate: cannot load the result's robot '{name}' ({exc}); "
            "pass the robot or the scenario"
        ) from None


def _scenario_payloads(scenario) -> list[Any]:
    spec = getattr(getattr(scenario, "spec", None), "plant", None)
    got = getattr(spec, "payload", None)
    if got is None:
        return []
    return list(got) if isinstance(got, (list, tuple)) else [got]


def _check_joints(result: SimResult, robot: RobotModel) -> None:
    if result.n != robot.n:
        raise ModelError(
            f"animate: the result has {result.n} joints, robot '{robot.name}' has {robot.n}"
        )
    named = [n for n in result.joint_names if not n.startswith("q")]
    if named and tuple(result.joint_names) != tuple(robot.joint_names):
        raise ModelError(
            f"animate: the result's joints ({', '.join(result.joint_names)}) are not robot "
            f"'{robot.name}''s ({', '.join(robot.joint_names)})"
        )


def _frames(result: SimResult, fps: float):
    """Display times and q, q_d there; the divergence time (or None) where the run stops."""
    t = np.asarray(result.t, float)
    finite = np.isfinite(t) & np.all(np.isfinite(result.q), axis=1)
    finite &= np.all(np.isfinite(result.q_des), axis=1)
    if not finite.any():
        raise RledError("animate: the result has no finite sample to animate")
    last = int(np.flatnonzero(finite)[-1])
    first = int(np.flatnonzero(finite)[0])
    keep = slice(first, last + 1)
    t, q, qd = t[keep], result.q[keep], result.q_des[keep]
    ok = finite[keep]
    t, q, qd = t[ok], q[ok], qd[ok]
    diverged = result.info.get("status", "ok") == "diverged"
    div = result.info.get("divergence") or {}
    t_div = div.get("t") if isinstance(div, dict) else None
    t_end = float(t[-1])
    if diverged and t_div is not None and math.isfinite(float(t_div)):
        t_end = min(t_end, float(t_div))
    t0 = float(t[0])
    n = max(1, int(math.floor((t_end - t0) * fps + 1e-9)))
    times = t0 + np.arange(n + 1) / fps
    times = times[times <= t_end + 1e-12]
    if times[-1] < t_end - 1e-9:
        times = np.append(times, t_end)
    if t.size == 1:
        times = np.array([t0])
    qi = np.column_stack([np.interp(times, t, q[:, j]) for j in range(q.shape[1])])
    qdi = np.column_stack([np.interp(times, t, qd[:, j]) for j in range(qd.shape[1])])
    cut = {"t": t_end, "cause": str(div.get("cause", "")) if div else ""} if diverged else None
    return times, qi, qdi, cut


def _placements(robot: RobotModel, scene: RobotScene, q: np.ndarray) -> np.ndarray:
    """(frames, bodies, 7): position and quaternion (x, y, z, w) of every body, float32."""
    model = robot.model
    data = model.createData()
    q_pin = robot.to_pin_q(q)
    out = np.empty((q.shape[0], len(scene.bodies), 7), dtype=np.float64)
    fids = [b.frame_id for b in scene.bodies]
    offsets = [None if b.offset.isIdentity() else b.offset for b in scene.bodies]
    for k in range(q.shape[0]):
        pin.framesForwardKinematics(model, data, q_pin[k])
        for i, fid in enumerate(fids):
            M = data.oMf[fid] if offsets[i] is None else data.oMf[fid] * offsets[i]
            out[k, i, :3] = M.translation
            out[k, i, 3:] = pin.Quaternion(M.rotation).coeffs()
    return out.astype(np.float32)


# --------------------------------------------------------------------------- the page


def _b64(arr: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(arr).tobytes()).decode("ascii")


def _mesh_payload(part) -> dict[str, Any]:
    """Vertices quantised to uint16 over their box, normals to int8, indices uint16/32."""
    import trimesh

    mesh = trimesh.Trimesh(part.vertices, part.faces, process=True)
    try:  # split along creases (> 30°) so that smooth normals keep hard edges hard
        mesh = trimesh.graph.smooth_shade(mesh, angle=math.radians(30), facet_minarea=None)
    except Exception:  # pragma: no cover - flat normals are still fine
        pass
    v = np.asarray(mesh.vertices, float)
    f = np.asarray(mesh.faces)
    nrm = np.asarray(mesh.vertex_normals, float)
    lo, hi = v.min(axis=0), v.max(axis=0)
    span = np.where(hi - lo > 0, hi - lo, 1.0)
    vq = np.round((v - lo) / span * 65535).astype("<u2")
    nq = np.round(np.clip(nrm, -1, 1) * 127).astype("i1")
    idx = f.astype("<u2" if v.shape[0] < 65536 else "<u4")
    return {
        "color": [round(float(c), 4) for c in part.color],
        "lo": lo.tolist(),
        "span": span.tolist(),
        "vertices": _b64(vq),
        "normals": _b64(nq),
        "indices": _b64(idx),
        "index32": bool(v.shape[0] >= 65536),
    }


def _page_data(result, robot, scene, times, q, q_des, poses, ghost, cut, speed, title):
    info = result.info
    scenario = info.get("scenario") or info.get("robot") or robot.name
    controller = info.get("controller", "")
    heading = title or " · ".join(str(s) for s in (scenario, robot.name, controller) if s)
    # the scene's extent over the run: every vertex box at every 10th frame
    corners = []
    for b_i, body in enumerate(scene.bodies):
        for part in body.parts:
            lo, hi = part.vertices.min(axis=0), part.vertices.max(axis=0)
            box = np.array(
                [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
            )
            for k in range(0, poses.shape[0], max(1, poses.shape[0] // 40)):
                for P in (poses, ghost):
                    p, quat = P[k, b_i, :3].astype(float), P[k, b_i, 3:].astype(float)
                    R = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).matrix()
                    corners.append(box @ R.T + p)
    pts = np.concatenate(corners) if corners else np.zeros((1, 3))
    units = ["m" if k == "prismatic" else "rad" for k in robot.joint_types]
    return {
        "version": 1,
        "title": heading,
        "robot": robot.name,
        "status": info.get("status", "ok"),
        "run_id": info.get("run_id"),
        "geometry": scene.geometry,
        "notes": scene.notes,
        "triangles": scene.n_triangles,
        "joints": list(robot.joint_names),
        "units": units,
        "speed": float(speed),
        "t0": float(times[0]),
        "t1": float(times[-1]),
        "t_run": float(result.t[-1]) if result.t.size else float(times[-1]),
        "divergence": cut,
        "bounds": [pts.min(axis=0).tolist(), pts.max(axis=0).tolist()],
        "bodies": [
            {"name": b.name, "kind": b.kind, "parts": [_mesh_payload(p) for p in b.parts]}
            for b in scene.bodies
        ],
        "n_frames": int(times.size),
        "n_bodies": len(scene.bodies),
        "times": _b64(times.astype("<f8")),
        "poses": _b64(poses.astype("<f4")),
        "ghost": _b64(ghost.astype("<f4")),
        "q": _b64(q.astype("<f4")),
        "q_des": _b64(q_des.astype("<f4")),
    }


def _asset(name: str) -> str:
    return resources.files("rledctl.viz").joinpath(name).read_text(encoding="utf-8")


def _render_page(data: dict[str, Any]) -> str:
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    page = _asset("player.html")
    for key, value in (
        ("/*RLED_CSS*/", _asset("player.css")),
        ("/*RLED_JS*/", _asset("player.js")),
        ("__RLED_TITLE__", html.escape(data["title"])),
        ("__RLED_DATA__", payload),
    ):
        page = page.replace(key, value, 1)
    return page
