"""Shared by the chapter 09 studies: one GPS run on the 2D peg region and its test (public APIs only).

To adapt when ``minigps.gps`` changes: ``train_and_test`` is the only place that calls it
(``gps.train``, ``gps.NetworkPolicy``, ``result.policy``: a ``gps.GaussianPolicy``, ``result.history``).
Chapter 09 summarises its own live run with ``summarise`` (through ``minigps_book.ch09``), so that its
numbers and the stored ones are computed the same way.
"""
import numpy as np

from dataclasses import replace

from minigps import gps, mlp
from minigps_worlds import PegInSlot, rollout, start_controller, task_cost
from minigps_worlds.learning import RECIPE

CM = 0.01
CENTRE = np.array([0.40, -0.20])
HALF = np.array([8.0, 4.0]) * CM                          # the region is 16 x 8 cm
CORNERS = ([-1, -1], [1, -1], [-1, 1], [1, 1])
INSIDE = ([0, 0], [0.5, 0.5], [-0.5, 0.5], [0.5, -0.5], [-0.5, -0.5])
TRAIN_T = [CENTRE + HALF * s for s in CORNERS]
TEST_T = [CENTRE + HALF * s for s in INSIDE]
TRAIN, TEST = list(range(4)), list(range(4, 9))
ITERATIONS = 10
SETTINGS = dict(iterations=ITERATIONS, inner=2, alpha=1.0, lam0=0.01)  # changes to the 2D RECIPE
TRIALS = range(20)        # test rollouts per position (seeds); the first 5 are the paper's Table II layout
# the shared start pose of chapter 09's section 5: one start for every target of a 6 x 3 cm region
SHARED_HALF = np.array([3.0, 1.5]) * CM
SHARED_START = CENTRE + np.array([-2.0, 9.0]) * CM


class MeanAction:
    """The policy's mean action mu_theta(x), as a controller (for the mean-action trials)."""

    def __init__(self, policy):
        self.policy = policy

    def act(self, t, x, rng):
        return self.policy(x[None])[0]


def environment(half=HALF, shared_start=False, perturbation=0.0):
    """The peg world with the 4 training corners and 5 test positions of a region 2 half wide.

    shared_start: one start pose for all targets (SHARED_START); perturbation: std (m) of a planar
    Gaussian displacement of the slot at every reset (the paper's training perturbation, VII-B)."""
    half = np.asarray(half, dtype=float)
    targets = [CENTRE + half * s for s in CORNERS] + [CENTRE + half * s for s in INSIDE]
    options = dict(start_position=SHARED_START) if shared_start else {}
    return PegInSlot(targets=targets, perturbation=perturbation, perturbation_axes="planar", **options)


def samples_until_within(history, conditions=4, tolerance=0.5 * CM):
    """Total samples after the first iteration at which every controller ended within tolerance
    (the largest final distance below it); None if none did."""
    d = np.asarray(history.column("final_distance")).reshape(-1, conditions).max(axis=1)
    hit = np.flatnonzero(d < tolerance)
    return int(history.samples_used()[hit[0]]) if len(hit) else None


def summarise(env, result, iterations=ITERATIONS, trials=TRIALS):
    """The test of a trained GPS ``result`` on ``env`` (unperturbed): JSON-able numbers.

    Stochastic policy: ``len(trials)`` rollouts per position (seeds ``trials``), counted over all
    and over the first 5; mean action: one rollout per position (it is deterministic)."""
    stochastic, mean = result.policy, MeanAction(result.policy)
    kl = np.asarray(result.history.column("policy_kl")).reshape(iterations, len(TRAIN))
    runs = {c: [rollout(env, stochastic, c, np.random.default_rng(s), frames=False) for s in trials] for c in TRAIN + TEST}
    ok = {c: [bool(r["success"]) for r in rs] for c, rs in runs.items()}
    means = {c: rollout(env, mean, c, np.random.default_rng(0), frames=False) for c in TRAIN + TEST}
    test5, train5 = [sum(ok[c][:5]) for c in TEST], [sum(ok[c][:5]) for c in TRAIN]
    distance = [float(np.linalg.norm(r["X"][-1, env.index["point_err"]])) for c in TEST for r in runs[c][:5]]
    return {
        "test_successes": test5, "train_successes": train5,
        "test_at_least_4": sum(n >= 4 for n in test5), "train_at_least_4": sum(n >= 4 for n in train5),
        "trials": len(trials),
        "test_successes_all": [sum(ok[c]) for c in TEST], "train_successes_all": [sum(ok[c]) for c in TRAIN],
        "mean_action_test_successes": [int(means[c]["success"]) for c in TEST],
        "mean_action_train_successes": [int(means[c]["success"]) for c in TRAIN],
        "mean_action_final_error_cm": [100 * float(np.linalg.norm(means[c]["error"], axis=1).max()) for c in TRAIN + TEST],
        "final_policy_kl": [float(v) for v in kl[-1]],
        "final_policy_kl_mean": float(kl[-1].mean()),
        "last3_policy_kl_mean": float(kl[-3:].mean()),
        "max_policy_kl": float(kl.max()),
        "mean_test_distance_cm": 100 * float(np.mean(distance)),
        "samples_until_within": samples_until_within(result.history),
    }


def train(env, seed, n_synthetic=50, iterations=ITERATIONS, policy=None, callback=None, **overrides):
    """One GPS run (chapter 09's recipe, ``overrides`` replacing SETTINGS) on the 4 training corners."""
    rng = np.random.default_rng(seed)
    init = [start_controller(env, c) for c in TRAIN]
    net = gps.NetworkPolicy(mlp.init(env.dX, env.dU, rng), iterations=1500)
    settings = replace(RECIPE, **{**SETTINGS, "iterations": iterations, "n_synthetic": n_synthetic, **overrides})
    return gps.train(env, task_cost(env), init, net if policy is None else policy(net), settings, rng,
                     conditions=TRAIN, callback=callback)


def train_and_test(seed, n_synthetic=50, iterations=ITERATIONS, env=None, test_env=None, **overrides):
    """One GPS run and its test (``summarise``); env: the training world (default: ``environment()``),
    test_env: the world of the test (default: env)."""
    env = environment() if env is None else env
    result = train(env, seed, n_synthetic, iterations, **overrides)
    return summarise(env if test_env is None else test_env, result, iterations)
