"""Chapter 07's ablation (solutions/07_adaptive.ipynb): the claims it makes hold.

Samples to success = total rollouts until the first iteration after which the learned controller
passes 5/5 test rollouts, or None if not within 36 samples; seeds 0-2 on both 2D tasks, for the
chapter's four configurations (adaptive epsilon from 5 with N = 3; fixed epsilon 5 and 100 with
N = 3; adaptive epsilon and N). The claims:

1. adaptive epsilon from 5 solves every run, with at most 0.6 times the mean samples of a fixed
   epsilon = 5 (unsolved runs counted as 36), on both tasks;
2. on the peg, a fixed epsilon = 100 needs fewer samples than the adaptive rule;
3. adapting N as well solves every run and changes the mean samples to success by at most 3.

The runs go to a fresh interpreter with one BLAS thread, as in the chapter: the thread count
changes the last digits of large products (and contact amplifies them), and on 2 cores the
threads only slow these small problems down. ``python tests/test_ablation_2d.py`` prints the table.
"""
import json
import os
import subprocess
import sys

import pytest

BUDGET = 36
SEEDS = range(3)
TEST_SEEDS = range(1000, 1005)
CONFIGS = {
    "adaptive eps, N = 3": dict(epsilon=5.0),
    "fixed eps = 5, N = 3": dict(epsilon=5.0, adaptive_epsilon=False),
    "fixed eps = 100, N = 3": dict(epsilon=100.0, adaptive_epsilon=False),
    "adaptive eps and N": dict(epsilon=5.0, adaptive_samples=True),
}
TASKS = ["peg", "ring"]


def samples_to_success(env, seed, budget=BUDGET, **settings):
    """Total samples when the controller first passes 5/5 test rollouts (seeds 1000-1004), or None
    if not within budget: chapter 07's own measurement (``minigps_book.ch07``)."""
    from minigps_book import ch07

    assert list(ch07.TEST_SEEDS) == list(TEST_SEEDS)
    return ch07.samples_to_success(env, seed, budget, **settings)


def ablation():
    """{task: {configuration: [samples to success per seed]}}."""
    from minigps_worlds import PegInSlot, RingOnPost

    envs = {"peg": PegInSlot(), "ring": RingOnPost()}
    return {task: {name: [samples_to_success(envs[task], seed, **settings) for seed in SEEDS]
                   for name, settings in CONFIGS.items()} for task in TASKS}


def mean_samples(runs):
    """Mean samples to success, an unsolved run counted as the budget (a lower bound then)."""
    return sum(BUDGET if r is None else r for r in runs) / len(runs)


@pytest.fixture(scope="module")
def results():
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, __file__, "--json"], env=env, capture_output=True, text=True,
                         timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    table = json.loads(out.stdout)
    print(json.dumps(table))
    return table


@pytest.mark.parametrize("task", TASKS)
def test_adaptive_epsilon_beats_the_same_fixed_epsilon(results, task):
    adaptive, fixed = results[task]["adaptive eps, N = 3"], results[task]["fixed eps = 5, N = 3"]
    assert None not in adaptive
    assert mean_samples(adaptive) <= 0.6 * mean_samples(fixed)


def test_large_fixed_epsilon_is_faster_on_the_peg(results):
    assert mean_samples(results["peg"]["fixed eps = 100, N = 3"]) < mean_samples(results["peg"]["adaptive eps, N = 3"])


@pytest.mark.parametrize("task", TASKS)
def test_adaptive_sample_count_makes_no_measurable_difference(results, task):
    both, adaptive = results[task]["adaptive eps and N"], results[task]["adaptive eps, N = 3"]
    assert None not in both
    assert abs(mean_samples(both) - mean_samples(adaptive)) <= 3


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")   # before NumPy is imported (by ablation)
    table = ablation()
    if "--json" in sys.argv:
        print(json.dumps(table))
    else:
        for task in TASKS:
            for name, runs in table[task].items():
                print(f"{task:5s} {name:24s} {runs}  mean {mean_samples(runs):.1f}")
