"""Chapter 09's harness: the 2D GPS study's world, its run with timings, its tables.

The training run and its test are those of the stored studies (``minigps_book.studies._gps2d``), so
the chapter's live run of seed 0 is the stored studies' run of seed 0 and can be asserted against them.
``same_gps_iteration`` compares two results of one GPS iteration (exercise 4's check).
"""
import time
from dataclasses import replace

import numpy as np

from minigps_worlds import rollout
from minigps_worlds.learning import RECIPE

from .ch06 import first_mismatch
from .intervals import rate
from .studies._gps2d import (CENTRE, CM, HALF, ITERATIONS, SETTINGS as _CHANGES, SHARED_HALF, SHARED_START,
                             TEST, TEST_T, TRAIN, TRAIN_T, TRIALS, MeanAction, environment, samples_until_within,
                             summarise, train)

__all__ = ["CENTRE", "CM", "HALF", "ITERATIONS", "SETTINGS", "SHARED_HALF", "SHARED_START", "TEST", "TEST_T",
           "TRAIN", "TRAIN_T", "TRIALS", "MeanAction", "TimedPolicy", "environment", "final_distance",
           "print_table", "run_gps", "same_gps_iteration", "samples_until_within", "summarise"]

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


def same_gps_iteration(got, want):
    """None if two results ``(states, policy)`` of one GPS iteration agree, else what differs first.

    Compared: each condition's new controller (K, k, C), lam, eta, epsilon and n_samples, and the
    policy's Sigma_pi and mean (the ``LinearPolicy``'s A and b): exercise 4's check."""
    from minigps import gps, trajopt

    if not (isinstance(got, tuple) and len(got) == 2):
        return f"gps_iteration must return (states, policy), got {type(got).__name__}"
    (g_states, g_pol), (w_states, w_pol) = got, want
    if len(g_states) != len(w_states):
        return f"{len(g_states)} states returned, expected one per condition ({len(w_states)})"
    if not isinstance(g_pol, gps.GaussianPolicy) or g_pol.Sigma_pi is None:
        return "the policy returned must be a gps.GaussianPolicy with its Sigma_pi (from the policy step)"
    pairs = []
    for i, (g, w) in enumerate(zip(g_states, w_states)):
        if not isinstance(g, trajopt.ConditionState):
            return f"states[{i}] is a {type(g).__name__}, expected a trajopt.ConditionState"
        if g.lam is None:
            return f"states[{i}].lam is None: the dual step did not set the multipliers"
        pairs += [(f"states[{i}].controller.{f}", getattr(g.controller, f), getattr(w.controller, f)) for f in "KkC"]
        pairs += [(f"states[{i}].{f}", getattr(g, f), getattr(w, f)) for f in ("lam", "eta", "epsilon", "n_samples")]
    pairs += [("policy.Sigma_pi", g_pol.Sigma_pi, w_pol.Sigma_pi)]
    pairs += [(f"policy.mean.{f}", getattr(g_pol.mean, f, None), getattr(w_pol.mean, f)) for f in ("A", "b")]
    return first_mismatch(pairs)
