"""Chapter 09's harness: the 2D GPS study's world, its run with timings, its tables.

The training run and its test are those of the stored studies (``minigps_book.studies._gps2d``), so
the chapter's live run of seed 0 is the stored studies' run of seed 0 and can be asserted against them.
"""
import time
from dataclasses import replace

import numpy as np

from minigps_worlds import rollout
from minigps_worlds.learning import RECIPE

from .intervals import rate
from .studies._gps2d import (CENTRE, CM, HALF, ITERATIONS, SETTINGS as _CHANGES, SHARED_HALF, SHARED_START,
                             TEST, TEST_T, TRAIN, TRAIN_T, TRIALS, MeanAction, environment, samples_until_within,
                             summarise, train)

__all__ = ["CENTRE", "CM", "HALF", "ITERATIONS", "SETTINGS", "SHARED_HALF", "SHARED_START", "TEST", "TEST_T",
           "TRAIN", "TRAIN_T", "TRIALS", "MeanAction", "TimedPolicy", "environment", "final_distance",
           "print_table", "run_gps", "samples_until_within", "summarise"]

SETTINGS = replace(RECIPE, **_CHANGES, n_synthetic=50)   # chapter 09's gps.train settings


class TimedPolicy:
    """Wraps a policy (``__call__`` and ``fit``), adding the seconds spent in ``fit`` to clock["nn"]."""

    def __init__(self, inner, clock):
        self.inner, self.clock = inner, clock

    def __call__(self, X):
        return self.inner(X)

    def fit(self, X, U, W, rng):
        start = time.perf_counter()
        new = self.inner.fit(X, U, W, rng)
        self.clock["nn"] += time.perf_counter() - start
        return TimedPolicy(new, self.clock)


def final_distance(env, X):
    """Distance to target at the last state of X (T, dX): the norm of p - p* over all points, m."""
    return float(np.linalg.norm(X[-1, env.index["point_err"]]))


def run_gps(env, seed, n_synthetic=50, iterations=ITERATIONS):
    """Algorithm 1 on the four training targets (the stored studies' ``train``), timed; after each
    iteration (not part of the algorithm) the current policy runs once at each test target.

    Returns dict(result, history, controllers, policy, net, test_distance (iterations, 5) m, clock)."""
    clock = {"nn": 0.0, "eval": 0.0}
    test_distance = []

    def evaluate(it, result):
        start = time.perf_counter()
        test_distance.append([final_distance(env, rollout(env, result.policy, c, np.random.default_rng([seed, it, c]),
                                                          frames=False)["X"]) for c in TEST])
        clock["eval"] += time.perf_counter() - start

    start = time.perf_counter()
    result = train(env, seed, n_synthetic, iterations, policy=lambda net: TimedPolicy(net, clock), callback=evaluate)
    clock["total"] = time.perf_counter() - start
    return dict(result=result, history=result.history, controllers=result.controllers, policy=result.policy,
                net=result.policy.mean.inner.net, test_distance=np.array(test_distance), clock=clock)


def print_table(rows, trials=5):
    """Rows of 9 success counts (or strings) in the layout of the paper's Table II."""
    print(f"{'':24s}| {'training positions':^19s} | {'test positions':^24s}")
    print(f"{'position':24s}| " + " ".join(f"#{j:<3d}" for j in range(1, 5)) + " | "
          + " ".join(f"#{j:<3d}" for j in range(1, 6)))
    for name, row in rows.items():
        cells = [r if isinstance(r, str) else f"{r}/{trials}" for r in row]
        print(f"{name:24s}| " + " ".join(f"{c:4s}" for c in cells[:4]) + " | " + " ".join(f"{c:4s}" for c in cells[4:]))


def print_rates(counts, trials):
    """Each position's count with its 95 % Wilson interval."""
    names = [f"training #{j}" for j in range(1, 5)] + [f"test #{j}" for j in range(1, 6)]
    for name, k in zip(names, counts):
        print(f"  {name:12s} {rate(k, trials)}")
