"""The settings with which minigps's learning loop solves the 2D tasks, in one place.

Chapters 06, 07 and 09 and the tests use these, so that a number in the book and a number in a
test come from the same recipe. The algorithm is ``minigps.trajopt.train``; what is chosen here
is what the paper leaves to the user:

- the cost: Section VI's r(d) = w d^2 + v log(d^2 + alpha) on the object points with the paper's
  w = 1, v = 1, alpha = 1e-5 (distances in metres), weighted ``final_weight`` = 10 times more at
  the last step (the target must be reached at the end; the authors' code ramps its final weight
  the same way), plus 1/2 velocity_weight |qdot|^2 and 1/2 torque_weight (u_j / limit_j)^2;
- the initial controller: a joint PD holding the start pose, with torque noise of standard
  deviation ``noise`` times each joint's torque limit (one variance for all joints starves the
  weak wrist of exploration or shakes the strong shoulder);
- the loop's settings, ``RECIPE``: N = 3 samples per iteration, initial epsilon = 5 (total KL over
  the T = 60 steps) adapted, N fixed, 8 iterations (24 samples), GMM prior over the last 20
  trajectories (the other fields are ``minigps.trajopt.Settings``' defaults; chapter 09's guided
  policy search uses them too).
Measured (seeds 0-5, 5 stochastic test rollouts per check): every run of both tasks succeeded
5/5 after at most 21 samples and stayed so to 24.
"""
from dataclasses import replace

import numpy as np

from minigps import cost as costs
from minigps import validate as _checks  # the public input checks shared with the algorithm
from minigps.trajopt import Settings, pd_controller, train
from .control import rollout

RECIPE = Settings(iterations=8, epsilon=5.0, n_samples=3, adaptive_epsilon=True, adaptive_samples=False)


def task_cost(env, final_weight=10.0, torque_weight=1e-2, velocity_weight=1e-3, w=1.0, v=1.0, alpha=1e-5):
    """The Section VI cost for a 2D task: a ``minigps.cost.Cost`` over (x, u)."""
    weights = np.ones(env.T)
    weights[-1] = _checks.positive("final_weight", final_weight)
    limit = np.asarray(env.scene.arm.torque_limit, dtype=float)
    return costs.manipulation_cost(env, weights=weights, w=w, v=v, alpha=alpha, velocity_weight=velocity_weight,
                                   torque_weight=_checks.positive("torque_weight", torque_weight) / limit**2)


def start_controller(env, condition=0, noise=0.1, kp=2.0, kd=0.5):
    """A joint PD controller holding condition's start pose, with per-joint torque noise.

    Gains kp, kd and the noise's standard deviation are in units of each joint's torque limit
    (per rad, per rad/s, and absolute). Returns a LinearGaussianController (T, dU, dX).
    """
    limit = np.asarray(env.scene.arm.torque_limit, dtype=float)
    pd = pd_controller(env.T, env.dX, env.index["q"], env.index["qdot"], env.start_q(condition),
                       kp=kp * limit, kd=kd * limit, variance=1.0)
    C = np.diag((_checks.positive("noise", noise) * limit) ** 2)
    return type(pd)(pd.K, pd.k, np.broadcast_to(C, pd.C.shape).copy())


def learn(env, rng, conditions=None, iterations=8, n_samples=3, epsilon=5.0, adaptive_epsilon=True,
          adaptive_samples=False, noise=0.1, cost=None, callback=None, **options):
    """Learn linear-Gaussian controllers for ``conditions`` (default: all) from scratch with the recipe.

    Returns (controllers, history): the ``Result``'s of ``minigps.trajopt.train``, run with
    ``RECIPE`` changed by the arguments (``options``: other ``Settings`` fields, e.g. eps_max);
    ``callback(iteration, result)`` as in ``train``.
    """
    conditions = list(range(len(env.conditions))) if conditions is None else list(conditions)
    cost = task_cost(env) if cost is None else cost
    init = [start_controller(env, c, noise) for c in conditions]
    settings = replace(RECIPE, iterations=iterations, n_samples=n_samples, epsilon=epsilon,
                       adaptive_epsilon=adaptive_epsilon, adaptive_samples=adaptive_samples, **options)
    result = train(env, cost, init, settings, rng, conditions=conditions, callback=callback)
    return result.controllers, result.history


def successes(env, policy, condition, seeds, offset=None):
    """How many of the test rollouts (one per seed) end with every point within tolerance.

    policy: anything ``rollout`` accepts (a LinearGaussianController samples its actions); seeds:
    ints; each trial uses ``np.random.default_rng(seed)`` for the perturbation and the noise.
    """
    return sum(bool(rollout(env, policy, condition, np.random.default_rng(s), offset=offset, frames=False)["success"])
               for s in seeds)


# ---- the 7-DoF arm (Part II): its recipe is minigps_worlds.arm_learning, re-exported here ------
# (its own file, so that tuning the arm leaves this file, which the 2D stored studies hash, alone)
from .arm_learning import (ARM_COST, ARM_NOISE, ARM_RECIPE, ARM_START, SPIN, arm_cost, arm_env,  # noqa: E402
                           arm_start_controller, learn_arm, waypoint_targets)
