"""Shared by chapter 15's studies (``beyond_*``): the CEM baseline's runs, the 2D GPS runs with a
chosen trajectory step and observation. Public APIs only (``minigps_book.ch15`` is the chapter's code)."""
from dataclasses import replace

import numpy as np

from minigps import gps, mlp
from minigps_worlds import PegInSlot, rollout, start_controller, successes, task_cost
from minigps_worlds.learning import RECIPE, learn

from minigps_book import ch15
from minigps_book.studies._gps2d import CM, ITERATIONS, SETTINGS, TRAIN, environment, summarise

BUDGET = 2000          # rollouts of the model-free baseline
POPULATION, ELITE = 50, 10
KNOTS_2D, KNOTS_ARM = 5, 4
TRIALS = range(5)      # test rollouts after each generation / iteration (seeds); 5/5 = solved
SIGMA0 = {"2d": 0.3, "arm": 0.1}   # CEM's initial std, in units of each joint's torque limit
MINIGPS_BUDGET_2D = 45  # samples (15 iterations of the 2D recipe's N = 3)


def cem_run(env, cost, base, limit, knots, seed, test_rollout, sigma0, population=POPULATION, elite=ELITE):
    """CEM over ``KnotTorques(base, theta, limit)`` on condition 0: the rollouts' total cost, the
    mean's test successes (``test_rollout(policy, seed) -> success``) after each generation."""
    def policy(theta):
        return ch15.KnotTorques(base, np.reshape(theta, (knots, env.dU)), limit)

    def evaluate(theta):
        r = test_rollout(policy(theta), 0)  # the worlds are unperturbed: the seed changes nothing
        return float(cost(r["X"][None], r["U"][None]).sum())

    def test(theta):
        return sum(bool(test_rollout(policy(theta), s)["success"]) for s in TRIALS), len(TRIALS)

    out = ch15.cem(evaluate, test, knots * env.dU, np.random.default_rng(seed), budget=BUDGET,
                   population=population, elite=elite, sigma0=sigma0)
    final = test_rollout(policy(out["theta"]), 0)
    return {"samples": out["samples"], "solved": out["samples"] is not None, "curve": out["curve"],
            "final_error_cm": round(100 * float(np.linalg.norm(final["error"], axis=1).max()), 3),
            "parameters": knots * env.dU}


def cem_2d(seed, population=POPULATION, elite=ELITE):
    env = PegInSlot()
    return cem_run(env, task_cost(env), start_controller(env, 0), np.asarray(env.scene.arm.torque_limit, float),
                   KNOTS_2D, seed, lambda p, s: rollout(env, p, 0, np.random.default_rng(s), frames=False),
                   SIGMA0["2d"], population, elite)


def minigps_2d(seed):
    """The 2D recipe (``minigps_worlds.learn``) on the same world, tested with 5 rollouts of the
    stochastic controller after each iteration; stops at 5/5 or MINIGPS_BUDGET_2D samples."""
    env = PegInSlot()
    curve, found = [], []

    def callback(it, result):
        used = int(result.history.samples_used()[-1])
        ok = successes(env, result.controllers[0], 0, TRIALS)
        curve.append({"samples": used, "successes": int(ok), "trials": len(TRIALS)})
        if ok == len(TRIALS):
            found.append(used)
        return bool(found) or used >= MINIGPS_BUDGET_2D

    learn(env, np.random.default_rng(seed), conditions=[0], iterations=MINIGPS_BUDGET_2D // RECIPE.n_samples,
          callback=callback)
    return {"samples": found[0] if found else None, "solved": bool(found), "curve": curve}


def gps_2d(seed, half_cm=(8.0, 4.0), step="library", observe=None, iterations=ITERATIONS):
    """One chapter-09 GPS run on the 4 corners of a region ``half_cm`` half wide (``ch15.gps_train``
    with trajectory step ``step``; observe "blind": the policy does not see p - p*), and its test
    (``_gps2d.summarise``: 20 stochastic rollouts at each of the 4 training and 5 test targets)."""
    env = environment(half=np.asarray(half_cm, dtype=float) * CM)
    rng = np.random.default_rng(seed)
    o = ch15.blind(env) if observe == "blind" else None
    dO = env.dX if o is None else len(o.keep)
    net = gps.NetworkPolicy(mlp.init(dO, env.dU, rng), iterations=1500)
    settings = replace(RECIPE, **{**SETTINGS, "iterations": iterations, "n_synthetic": 50})
    result = ch15.gps_train(env, task_cost(env), [start_controller(env, c) for c in TRAIN], net, settings, rng,
                            conditions=TRAIN, observe=o, step=step)
    out = summarise(env, result, iterations)
    out["policy_kl_per_iteration"] = [round(float(v), 4) for v in
                                      np.asarray(result.history.column("policy_kl")).reshape(iterations, -1).mean(1)]
    out["samples"] = int(result.history.samples_used()[-1])
    return out
