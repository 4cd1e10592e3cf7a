"""Harnesses of chapter 07 (adaptive step size and sample count), kept out of its cells.

``samples_to_success`` is one run of the ablation (the stored study ``adaptive_ablation`` runs
the same); ``improvement_against_epsilon`` measures how the improvement that one fit predicts
grows with the KL bound, the assumption behind Section IV-C's step-size rule.
"""
import numpy as np

from minigps import dynamics, trajopt
from minigps.cost import expand
from minigps.kl_update import kl_update
from minigps.marginals import expected_cost, forward
from minigps_worlds import learn, start_controller, successes, task_cost

TEST_SEEDS = range(1000, 1005)      # 5 test rollouts, as in tests/test_learning_2d.py


def samples_to_success(env, seed, budget, **settings):
    """Total samples when the learned controller first passes 5/5 test rollouts, or None if not
    within ``budget`` samples; settings: keyword arguments of ``minigps_worlds.learn``."""
    found = []

    def callback(iteration, result):
        # after every iteration; returning True ends the run
        used = int(result.history.samples_used()[-1])
        if used <= budget and successes(env, result.controllers[0], 0, TEST_SEEDS) == 5:
            found.append(used)
        return bool(found) or used >= budget

    learn(env, np.random.default_rng(seed), iterations=budget, n_samples=3, callback=callback, **settings)
    return found[0] if found else None


def improvement_against_epsilon(env, epsilons, rng, n_samples=3):
    """One fit of the start controller's samples (Section IV's steps 1-3), then the KL-constrained
    update for each bound in ``epsilons``: returns the predicted improvement
    I(eps) = l(p_hat) - l(p_eps) under that one fit (shape (len(epsilons),)) and the KL of each step."""
    cost, controller = task_cost(env), start_controller(env)
    X, U = trajopt.sample(env, controller, 0, n_samples, rng)
    dyn = dynamics.fit_dynamics(X, U, dynamics.fit_prior(X, U, rng))
    q = expand(cost, X, U)
    before = float(expected_cost(*forward(controller, dyn), q).sum())
    gains, kls = [], []
    for eps in epsilons:
        new, info = kl_update(controller, dyn, q, float(eps))
        gains.append(before - float(expected_cost(*forward(new, dyn), q).sum()))
        kls.append(float(info.kl))
    return np.array(gains), np.array(kls)
