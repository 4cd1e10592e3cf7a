"""Shared by the chapter 09 studies: one GPS run on the 2D peg region and its test (public APIs only).

To adapt when ``minigps.gps`` changes: ``train_and_test`` is the only place that calls it
(``gps.train``, ``gps.NetworkPolicy``, ``result.policy``: a ``gps.GaussianPolicy``, ``result.history``).
"""
import numpy as np

from dataclasses import replace

from minigps import gps, mlp
from minigps_worlds import PegInSlot, rollout, start_controller, successes, task_cost
from minigps_worlds.learning import RECIPE

CM = 0.01
CENTRE = np.array([0.40, -0.20])
HALF = np.array([8.0, 4.0]) * CM                          # the region is 16 x 8 cm
TRAIN_T = [CENTRE + HALF * s for s in ([-1, -1], [1, -1], [-1, 1], [1, 1])]
TEST_T = [CENTRE + HALF * s for s in ([0, 0], [0.5, 0.5], [-0.5, 0.5], [0.5, -0.5], [-0.5, -0.5])]
TRAIN, TEST = list(range(4)), list(range(4, 9))
ITERATIONS = 10
SETTINGS = dict(iterations=ITERATIONS, inner=2, alpha=1.0, lam0=0.01)  # changes to the 2D RECIPE
TRIALS = range(5)


class MeanAction:
    """The policy's mean action mu_theta(x), as a controller (for the mean-action trials)."""

    def __init__(self, policy):
        self.policy = policy

    def act(self, t, x, rng):
        return self.policy(x[None])[0]


def train_and_test(seed, n_synthetic=50, iterations=ITERATIONS, **overrides):
    """One GPS run (chapter 09's recipe, ``overrides`` replacing SETTINGS); its test results."""
    env = PegInSlot(targets=TRAIN_T + TEST_T)
    rng = np.random.default_rng(seed)
    init = [start_controller(env, c) for c in TRAIN]
    policy = gps.NetworkPolicy(mlp.init(env.dX, env.dU, rng), iterations=1500)
    settings = replace(RECIPE, **{**SETTINGS, "iterations": iterations, "n_synthetic": n_synthetic, **overrides})
    result = gps.train(env, task_cost(env), init, policy, settings, rng, conditions=TRAIN)
    stochastic, mean = result.policy, MeanAction(result.policy)
    kl = np.asarray(result.history.column("policy_kl")).reshape(iterations, len(TRAIN))
    test = [int(successes(env, stochastic, c, TRIALS)) for c in TEST]
    train = [int(successes(env, stochastic, c, TRIALS)) for c in TRAIN]
    final = [float(np.linalg.norm(rollout(env, stochastic, c, np.random.default_rng(s), frames=False)["X"][-1, env.index["point_err"]]))
             for c in TEST for s in TRIALS]
    return {
        "test_successes": test, "train_successes": train,
        "test_at_least_4": sum(n >= 4 for n in test), "train_at_least_4": sum(n >= 4 for n in train),
        "mean_action_test_successes": [int(successes(env, mean, c, [0])) for c in TEST],
        "final_policy_kl": [float(v) for v in kl[-1]],
        "final_policy_kl_mean": float(kl[-1].mean()),
        "last3_policy_kl_mean": float(kl[-3:].mean()),
        "mean_test_distance_cm": 100 * float(np.mean(final)),
    }
