"""Simulated 2D worlds for minigps (pymunk): a planar 3-link torque-controlled arm inserting a
held object, the paper's Section VII tasks in the plane.

- ``PegInSlot``: a peg into a tight slot with chamfers (3 object points).
- ``RingOnPost``: a U-shaped "ring" slid down over a post with a rounded top (2 object points).
- ``KinematicBaseline`` / ``kinematic_baseline``: the paper's Table I baseline (IK + joint PD on a
  straight path to the nominal target).
- ``rollout``: one episode with any policy, recording states, torques and drawable frames.
- ``learn``, ``task_cost``, ``start_controller``, ``successes``: the recipe with which
  ``minigps.trajopt.train`` learns these tasks (chapters 06-09 and the tests).
- ``draw``, ``filmstrip``, ``animate``: matplotlib pictures of frames (matplotlib loads on first use).

Units are SI (m, kg, s, rad, N m); ``CM`` = 0.01 m is the paper's perturbation unit. Kept apart
from the algorithm: ``minigps`` never imports this package. See README.md here for the numbers.
"""
from .arm import PlanarArm
from .control import KinematicBaseline, kinematic_baseline, rollout
from .draw import animate, draw, filmstrip
from .learning import learn, start_controller, successes, task_cost
from .planar import CM, Frame, InsertionEnv, PegInSlot, RingOnPost, Scene

__all__ = ["CM", "Frame", "InsertionEnv", "KinematicBaseline", "PegInSlot", "PlanarArm", "RingOnPost",
           "Scene", "animate", "draw", "filmstrip", "kinematic_baseline", "learn", "rollout", "start_controller",
           "successes", "task_cost"]
