"""Chapter 15, part 1 (arm): a model-free baseline beside minigps on one arm task, the ring
(``minigps_worlds.learning.arm_env("ring")``, unperturbed).

The baseline: the cross-entropy method (population 50, elite 10, std from 0.1 torque limits,
floored at 0.02) over open-loop torques at 4 knots per joint (28 numbers), linearly interpolated and
added to the arm recipe's start controller's mean action (its PD hold of the start pose), budget
2,000 rollouts; after each generation the mean runs 5 test rollouts (``arm7.rollout``; the world is
unperturbed, so they agree). minigps: the arm recipe (``learn_arm``), 5 test rollouts of the
stochastic controller after each iteration (``arm7.successes``, seeds 0-4), at most 100 samples.
Seeds 0-2.
"""
import numpy as np

from minigps.trajopt import TrainingError
from minigps_worlds import arm7
from minigps_worlds.learning import arm_cost, arm_env, arm_start_controller, learn_arm

from minigps_book.studies._beyond import BUDGET, KNOTS_ARM, SIGMA0, TRIALS, cem_run

DESCRIPTION = "arm ring: samples to 5/5, CEM on knot torques (budget 2000) vs minigps's arm recipe"
CHAPTER = "15_beyond"
SOURCES = ("minigps", "minigps_worlds/learning.py", "minigps_worlds/arm_learning.py", "minigps_worlds/arm7",
           "minigps_book/ch15.py", "minigps_book/studies/_beyond.py")
TASK = "ring"
SEEDS = range(3)
METHODS = ("cem", "minigps")
MINIGPS_BUDGET = 100


def specs(reduced=False):
    if reduced:
        return [{"method": "minigps", "seed": 0}]
    return [{"method": m, "seed": s} for m in METHODS for s in SEEDS]


def run(spec):
    env = arm_env(TASK)
    if spec["method"] == "cem":
        return cem_run(env, arm_cost(env), arm_start_controller(env, 0), np.asarray(env.torque_limit, float),
                       KNOTS_ARM, spec["seed"], lambda p, s: arm7.rollout(env, p, 0, np.random.default_rng(s)),
                       SIGMA0["arm"])
    curve, found = [], []

    def callback(it, result):
        used = int(result.history.samples_used()[-1])
        ok = arm7.successes(env, result.controllers[0], 0, TRIALS)
        curve.append({"samples": used, "successes": int(ok), "trials": len(TRIALS),
                      "distance_cm": round(100 * float(result.history.rows[-1].final_distance), 3)})
        if ok == len(TRIALS):
            found.append(used)
        return bool(found) or used >= MINIGPS_BUDGET

    error = None
    try:
        learn_arm(env, np.random.default_rng(spec["seed"]), callback=callback, iterations=MINIGPS_BUDGET)
    except TrainingError as err:
        error = str(err)
    return {"samples": found[0] if found else None, "solved": bool(found), "curve": curve, "error": error}


def table(result):
    budget = {"cem": BUDGET, "minigps": MINIGPS_BUDGET}
    lines = [f"{'method':8s} | " + " | ".join(f"seed {s}" for s in SEEDS) + " | final error (cm), CEM"]
    for m in METHODS:
        runs = result.select(method=m)
        cells = [f"{r['result']['samples']}" if r["result"]["solved"] else f">{budget[m]}" for r in runs]
        err = " ".join(f"{r['result']['final_error_cm']:.2f}" for r in runs) if m == "cem" else ""
        lines.append(f"{m:8s} | " + " | ".join(f"{c:>6s}" for c in cells) + f" | {err}")
    return "\n".join(lines)


def plot(result, ax):
    for j, m in enumerate(METHODS):
        for k, r in enumerate(result.select(method=m)):
            c = r["result"]["curve"]
            ax.step([0] + [p["samples"] for p in c], [0] + [p["successes"] for p in c], where="post",
                    color=f"C{j}", alpha=0.7, label=(m if m == "cem" else "minigps trajopt") if k == 0 else None)
    ax.set(xscale="log", xlabel="rollouts on the system", ylabel="test successes (of 5)", title=f"arm: {TASK}")
    ax.legend()
