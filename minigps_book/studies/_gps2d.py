"""Shared by the chapter 09 studies: one GPS run on the 2D peg region and its test (public APIs only).

To adapt when ``minigps.gps`` changes: ``train_and_test`` is the only place that calls it
(``gps.train``, ``gps.NetworkPolicy``, ``state.policy``, ``state.Sigma_pi``, ``state.history``).
"""
import numpy as np

from minigps import gps, mlp
from minigps_worlds import PegInSlot, rollout, start_controller, successes, task_cost

CM = 0.01
CENTRE = np.array([0.40, -0.20])
HALF = np.array([8.0, 4.0]) * CM                          # the region is 16 x 8 cm
TRAIN_T = [CENTRE + HALF * s for s in ([-1, -1], [1, -1], [-1, 1], [1, 1])]
TEST_T = [CENTRE + HALF * s for s in ([0, 0], [0.5, 0.5], [-0.5, 0.5], [0.5, -0.5], [-0.5, -0.5])]
TRAIN, TEST = list(range(4)), list(range(4, 9))
ITERATIONS = 10
SETTINGS = dict(epsilon=5.0, n_samples=3, adaptive_samples=False, inner=2, alpha=1.0, lam0=0.01)
TRIALS = range(5)


class PolicyController:
    """pi_theta(u|x) = N(mu_theta(x), Sigma_pi), or its mean action (mean=True)."""

    def __init__(self, policy, Sigma_pi, mean=False):
        self.policy, self.L, self.mean = policy, np.linalg.cholesky(Sigma_pi), mean

    def act(self, t, x, rng):
        u = self.policy(x[None])[0]
        return u if self.mean else u + self.L @ rng.standard_normal(len(u))


def train_and_test(seed, n_synthetic=50, iterations=ITERATIONS, **overrides):
    """One GPS run (chapter 09's recipe, ``overrides`` replacing SETTINGS); its test results."""
    env = PegInSlot(targets=TRAIN_T + TEST_T)
    rng = np.random.default_rng(seed)
    init = [start_controller(env, c) for c in TRAIN]
    policy = gps.NetworkPolicy(mlp.init(env.dX, env.dU, rng), iterations=1500)
    state, _ = gps.train(env, task_cost(env), init, policy, iterations, rng, conditions=TRAIN,
                         n_synthetic=n_synthetic, **{**SETTINGS, **overrides})
    stochastic = PolicyController(state.policy, state.Sigma_pi)
    mean = PolicyController(state.policy, state.Sigma_pi, mean=True)
    kl = np.asarray(state.history.column("policy_kl")).reshape(iterations, len(TRAIN))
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
