"""The learning loop solves both 2D tasks from scratch within the paper's sample budget.

Target (the paper's Section VII-A: "20-25" samples): every object point within tolerance at the
final step in 5/5 test rollouts of the learned (stochastic) controller, after at most 25 samples
in total, from each of three seeds.
"""
import numpy as np
import pytest

from minigps_worlds import PegInSlot, RingOnPost, learn, start_controller, successes

TEST_SEEDS = range(1000, 1005)


@pytest.mark.parametrize("task", [PegInSlot, RingOnPost], ids=["peg", "ring"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_task_is_learned_within_25_samples(task, seed):
    env = task()
    controllers, history = learn(env, np.random.default_rng(seed), iterations=8, n_samples=3)
    used = history.samples_used()[-1]
    ok = successes(env, controllers[0], 0, TEST_SEEDS)
    start = successes(env, start_controller(env), 0, TEST_SEEDS)
    print(f"{task.__name__} seed {seed}: {used} samples, {ok}/5 test successes "
          f"(final distance {history.column('final_distance')[-1] * 100:.2f} cm; the start controller: {start}/5)")
    assert used <= 25
    assert ok == 5
    assert start == 0  # the problem is not solved by the initial controller

