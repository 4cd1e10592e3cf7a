"""Shared by the chapter 13 studies (``gps_arm``, ``gps_arm_start``): one run on the arm and its
test, public APIs only (``minigps_worlds.arm_policy``). A spec: task ("lego" | "ring"), method
("gps" | "gps_fixed_start" | "gps_perturbed_start" | "gps_visible_peg" | "short" | "trajopt" | "centre"), perturbation_cm
(training fixture noise), start ("own": one start per target, "shared": the paper's one start pose),
seed. See ``gps_arm``'s docstring. Every run trains on ``arm_policy.training_env`` with the task's
``TRAIN_START_NOISE``, but "gps_fixed_start" and "gps_perturbed_start": the "gps" run with the
training resets' start perturbation 0 and ``arm_policy.START_NOISE``; "gps_visible_peg": the "gps" run
on ``arm_policy.VisiblePeg`` (the training fixture's displacement shown in the point errors).
"""
import time

import numpy as np

from minigps.trajopt import TrainingError
from minigps_worlds import arm_policy as ap

SHORT_ITERATIONS = 10


class _Timed:
    """A policy mean model whose ``fit`` adds its process time to clock["network"]."""

    def __init__(self, inner, clock):
        self.inner, self.clock = inner, clock

    def __call__(self, X):
        return self.inner(X)

    def fit(self, X, U, W, rng):
        t0 = time.process_time()
        new = self.inner.fit(X, U, W, rng)
        self.clock["network"] += time.process_time() - t0
        return _Timed(new, self.clock)

    @property
    def net(self):
        return self.inner.net


def diverged_fits(history):
    """The fits whose model made a marginal diverge (``minigps.trajopt.Row.diverged_steps``):
    [[iteration, condition, diverged steps], ...]."""
    return [[r.iteration, r.condition, r.diverged_steps] for r in history.rows if r.diverged_steps]


def _curve(history):
    used, d = ap.distance_curve(history)
    return {"samples": [int(n) for n in used], "distance": [[round(float(v), 5) for v in row] for row in d]}


def run(spec):
    task, method, seed = spec["task"], spec["method"], spec["seed"]
    shared = spec.get("start", "own") == "shared"
    env = ap.task_env(task, shared_start=shared, perturbation=spec["perturbation_cm"] * ap.CM)
    if method == "gps_visible_peg":
        env = ap.VisiblePeg(env)
    test_env = ap.task_env(task, shared_start=shared)
    start_noise = {"gps_fixed_start": 0.0, "gps_perturbed_start": ap.START_NOISE}.get(method)  # None: the task's
    method = "gps" if method.startswith("gps") else method
    t0 = time.process_time()
    if method in ("gps", "short"):
        clock = {"network": 0.0}
        iterations = ap.ITERATIONS if method == "gps" else SHORT_ITERATIONS
        try:
            result, stopped = ap.run_gps(env, seed, ap.settings(iterations=iterations),
                                         wrap=lambda m: _Timed(m, clock), start_noise=start_noise), None
        except TrainingError as e:  # a failed iteration: keep (and test) the iterations before it
            result, stopped = e.result, str(e).split(" (the exception")[0]
        train_s = time.process_time() - t0
        out = {**_curve(result.history), "train_s": round(train_s, 1), "network_s": round(clock["network"], 1),
               "stopped": stopped,
               "diverged_fits": diverged_fits(result.history),
               "samples_until_within": ap.samples_until_within(result.history),
               "policy_kl": [round(float(v), 3) for v in result.history.column("policy_kl")]}
        if method == "short":
            ok = ap.evaluate(test_env, result.policy, ap.TEST, ap.TRIALS[:5])
            out["test_successes_5"] = int(sum(sum(v) for v in ok["stochastic"].values()))
            out["test_mean_successes_5"] = int(sum(sum(v) for v in ok["mean"].values()))
        else:
            out.update(ap.evaluate(test_env, result.policy))
        out["test_s"] = round(time.process_time() - t0 - train_s, 1)
        return out
    conditions = ap.TRAIN if method == "trajopt" else (ap.TEST[0],)
    result = ap.run_trajopt(env, seed, conditions=conditions, start_noise=start_noise)
    train_s = time.process_time() - t0
    out = {"train_s": round(train_s, 1), "samples_until_within": ap.samples_until_within(result.history,
                                                                                        len(conditions)),
           "diverged_fits": diverged_fits(result.history)}
    used, d = ap.distance_curve(result.history, len(conditions))
    out.update(samples=[int(n) for n in used], distance=[[round(float(v), 5) for v in row] for row in d])
    if method == "trajopt":
        tests = {str(c): [int(r["success"]) for r in ap.test(test_env, k, [c], ap.TRIALS)[c]]
                 for c, k in zip(ap.TRAIN, result.controllers)}
    else:
        runs = ap.test(test_env, result.controllers[0], ap.TRAIN + ap.TEST, ap.TRIALS)
        tests = {str(c): [int(r["success"]) for r in rs] for c, rs in runs.items()}
        out["distance_at"] = {str(c): round(float(np.median([r["distance"] for r in rs])), 5) for c, rs in runs.items()}
    out["stochastic"] = tests
    out["test_s"] = round(time.process_time() - t0 - train_s, 1)
    return out


