"""Chapter 06's Table I in 2D: success at test perturbations of radius 0-3 cm of controllers
trained with Gaussian target perturbations of 0, 1 and 2 cm.

Each run learns one task with the recipe (``minigps_worlds.learn``: 8 iterations x 3 samples) on
``E(perturbation=k * CM)`` and tests the stochastic controller 5 times at each radius rho on
``E(perturbation=rho * CM, perturbation_mode="radius")``, trial k with the seed [rho, k], as the
chapter does. Full: seeds 0, 1, 2 (the chapter's ``FULL = True``); reduced: seed 0 (the chapter's
default).
"""
import numpy as np

from minigps_worlds import CM, PegInSlot, RingOnPost, learn, successes

DESCRIPTION = "Table I in 2D: successes (of 5) per test radius, by training perturbation"
CHAPTER = "06_trajopt"
TASKS = {"PegInSlot": PegInSlot, "RingOnPost": RingOnPost}
TRAIN_CM = (0, 1, 2)
RADII = (0, 1, 2, 3)


def specs(reduced=False):
    seeds = (0,) if reduced else (0, 1, 2)
    return [{"task": task, "train_cm": k, "seed": seed}
            for task in TASKS for k in TRAIN_CM for seed in seeds]


def run(spec):
    E = TASKS[spec["task"]]
    controllers, history = learn(E(perturbation=spec["train_cm"] * CM), np.random.default_rng(spec["seed"]))
    result = {}
    for rho in RADII:
        test_env = E(perturbation=rho * CM, perturbation_mode="radius")
        result[f"{rho} cm"] = int(successes(test_env, controllers[0], 0, [[rho, k] for k in range(5)]))
    result["samples"] = int(history.samples_used()[-1])
    return result


def table(result):
    """Sums over the stored seeds, per task and training perturbation."""
    lines = []
    for task in TASKS:
        lines.append(f"{task}: trained with    " + "".join(f"{rho} cm".rjust(8) for rho in RADII))
        for k in TRAIN_CM:
            runs = result.select(task=task, train_cm=k)
            n = 5 * len(runs)
            lines.append(f"  {k} cm ({len(runs)} seeds)      " + "".join(
                f"{sum(r['result'][f'{rho} cm'] for r in runs):>5d}/{n:<2d}" for rho in RADII))
    return "\n".join(lines)


def plot(result, ax):
    for j, task in enumerate(TASKS):
        for k in TRAIN_CM:
            runs = result.select(task=task, train_cm=k)
            rate = [np.mean([r["result"][f"{rho} cm"] / 5 for r in runs]) for rho in RADII]
            ax.plot(RADII, rate, "o-" if j == 0 else "s--", color=f"C{k}",
                    label=f"{task}, trained with {k} cm")
    ax.set(xlabel="test perturbation radius (cm)", ylabel="success rate (mean over seeds)",
           xticks=RADII, ylim=(-0.05, 1.05), title="Table I in 2D: stored study")
    ax.legend(fontsize=8)
