"""See the arm move: one self-contained HTML animation per run (above :mod:`rledctl.sim`).

``animate(result, robot)`` → :class:`Animation` (``.save(dir)`` writes ``animation.html``;
a notebook shows it inline); ``write_animation(result, path, robot)`` does both.
:mod:`rledctl.viz.scene` turns the URDF's visuals (or link geometry) into meshes;
:mod:`rledctl.viz.animation` places them with Pinocchio per frame and writes the page.
"""

from rledctl.viz.animation import DEFAULT_FPS, Animation, animate, write_animation
from rledctl.viz.scene import RobotScene, robot_scene

__all__ = ["DEFAULT_FPS", "Animation", "RobotScene", "animate", "robot_scene", "write_animation"]
