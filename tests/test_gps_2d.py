"""Guided policy search generalises on the 2D peg task, as in chapter 09 (Section VII-B, Table II).

The chapter's study: four training targets at the corners of a 16 x 8 cm region around
(0.40, -0.20) m, the arm starting 2 cm left of and 7 cm above each target, one network policy
trained by ``minigps.gps.train`` for 10 iterations (N = 3, epsilon 5 adapted by the rule of Section IV-C,
50 synthetic states per step, the 40-40 softplus network with 1,500 Adam iterations per policy
step). Target: the stochastic policy N(mu_theta(x), Sigma_pi) succeeds in at least 4 of 5 trials
at every one of the five unseen test positions inside the region (the paper's Table II: 5/5 at
all five test positions for the lego block, 4/5 and four 5/5 for the ring).
"""
import numpy as np

from dataclasses import replace

from minigps import gps, mlp
from minigps_worlds import PegInSlot, start_controller, successes, task_cost
from minigps_worlds.learning import RECIPE

CM = 0.01
CENTRE = np.array([0.40, -0.20])
HALF = np.array([8.0, 4.0]) * CM
TRAIN_T = [CENTRE + HALF * s for s in ([-1, -1], [1, -1], [-1, 1], [1, 1])]
TEST_T = [CENTRE + HALF * s for s in ([0, 0], [0.5, 0.5], [-0.5, 0.5], [0.5, -0.5], [-0.5, -0.5])]
SETTINGS = replace(RECIPE, iterations=10, inner=2, alpha=1.0, lam0=0.01, n_synthetic=50)


def test_network_policy_succeeds_at_every_unseen_test_position():
    env = PegInSlot(targets=TRAIN_T + TEST_T)
    train, test = range(4), range(4, 9)
    rng = np.random.default_rng(0)
    init = [start_controller(env, c) for c in train]
    policy = gps.NetworkPolicy(mlp.init(env.dX, env.dU, rng), iterations=1500)
    result = gps.train(env, task_cost(env), init, policy, SETTINGS, rng, conditions=list(train))
    pi = result.policy
    on_train = [successes(env, pi, c, range(5)) for c in train]
    on_test = [successes(env, pi, c, range(5)) for c in test]
    kl = result.history.column("policy_kl").reshape(10, 4)
    print("policy successes of 5: training positions", on_train, "test positions", on_test,
          "; final policy KL per condition", np.round(kl[-1], 1))
    assert all(n >= 4 for n in on_test)
    assert sum(on_train) >= 16
    assert np.all(np.diff(result.history.column("lam").reshape(10, 4), axis=0) >= 0)
    assert kl[-1].mean() < 0.5 * kl.max(axis=0).mean()  # the violation ends well below its peaks
