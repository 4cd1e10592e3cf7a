"""The MuJoCo 7-DoF arm of Part II: a PR2-like right arm holding an object over a fixture, the
paper's Section VII tasks (Table I: the lego block and the ring), through the environment
protocol of DESIGN.md so that ``minigps.trajopt.train`` and ``minigps.gps.train`` run on it.

- ``ArmEnv(scene="lego"|"ring"|..., ...)``: the environment (dX = 39 for three points, 33 for two).
- ``scenes``: ``Scene``, ``lego()``, ``ring()``, ``SCENES`` (name -> builder).
- ``tasks``: the paper's other five tasks, registered in ``SCENES``: ``lego_free``, ``lego_held``,
  ``airplane``, ``shoe``, ``bottle``, ``bottle2``; ``ScriptedPath`` (a given tool path tracked).
- ``KinematicBaseline``, ``kinematic_baseline``, ``rollout``, ``successes``: Table I's baseline.
- ``start_controller``, ``pd_gains``, ``limit_scaled_controller``: the inertia-scaled start
  controller (and the 2D recipe that fails here).
- ``Kinematics``, ``compose``: the model, forward/inverse kinematics, the joint-space inertia;
  ``VELOCITY_LIMIT``, ``K_VELOCITY``: the PR2 safety controller the motors apply.
- ``images``, ``frame``, ``filmstrip``, ``animate``: offscreen pictures.

Import this package before ``mujoco`` on a headless machine (it sets ``MUJOCO_GL=egl``).
"""
from . import _gl  # noqa: F401  (must run before mujoco is imported)
from . import scenes
from .baseline import KinematicBaseline, kinematic_baseline, rollout, successes
from .env import CM, START_OFFSET, ArmEnv
from .model import JOINTS, K_VELOCITY, TABLE_Z, TIMESTEP, TORQUE_LIMIT, VELOCITY_LIMIT, Kinematics, compose
from .recipe import limit_scaled_controller, pd_gains, start_controller
from .render import animate, filmstrip, frame, images
from .scenes import SCENES, Scene
from . import tasks  # registers the other five tasks in SCENES
from .tasks import TASKS, ScriptedPath

__all__ = ["ArmEnv", "CM", "JOINTS", "K_VELOCITY", "KinematicBaseline", "Kinematics", "SCENES", "START_OFFSET",
           "Scene", "ScriptedPath", "TABLE_Z", "TASKS", "TIMESTEP", "TORQUE_LIMIT", "VELOCITY_LIMIT", "animate", "compose", "filmstrip", "frame", "images",
           "kinematic_baseline", "limit_scaled_controller", "pd_gains", "rollout", "scenes", "start_controller", "tasks",
           "successes"]
