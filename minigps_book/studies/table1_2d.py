"""Chapter 06's Table I in 2D: success at test perturbations of radius 0-3 cm of controllers
trained with Gaussian target perturbations of 0, 1 and 2 cm.

Each run learns one task with the recipe (``minigps_worlds.learn``: 8 iterations x 3 samples) on
``E(perturbation=k * CM)`` and tests the stochastic controller 5 times at each radius rho on
``E(perturbation=rho * CM, perturbation_mode="radius")``, trial k with the seed [rho, k], as the
chapter does. Full: seeds 0-5, so 30 trials per cell of the table (enough to tell a rate near
5/5 from one near 3/5 with 95 % Wilson intervals that do not overlap, which 5 trials cannot);
reduced: seed 0 (what the chapter runs live).
"""
import numpy as np

from minigps_worlds import CM, PegInSlot, RingOnPost, learn, successes
from minigps_book.intervals import rate
from minigps_book.studies import SOURCES_2D as SOURCES  # what the hash covers

DESCRIPTION = "Table I in 2D: successes (of 5 per seed) per test radius, by training perturbation"
CHAPTER = "06_trajopt"
TASKS = {"PegInSlot": PegInSlot, "RingOnPost": RingOnPost}
TRAIN_CM = (0, 1, 2)
RADII = (0, 1, 2, 3)
SEEDS = range(6)


def specs(reduced=False):
    seeds = (0,) if reduced else SEEDS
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


def counts(result, task, train_cm):
    """(successes, trials) per test radius, summed over the stored seeds."""
    runs = result.select(task=task, train_cm=train_cm)
    return [(sum(r["result"][f"{rho} cm"] for r in runs), 5 * len(runs)) for rho in RADII]


def table(result):
    """Successes over the stored seeds with their 95 % Wilson interval, and the seeds' own scores."""
    lines = []
    for task in TASKS:
        lines.append(f"{task}: trained with " + "".join(f"{rho} cm".ljust(19) for rho in RADII))
        for k in TRAIN_CM:
            runs = result.select(task=task, train_cm=k)
            lines.append(f"  {k} cm ({len(runs)} seeds)  " + "".join(
                rate(*c).ljust(19) for c in counts(result, task, k)))
            lines.append("    per seed (of 5)  " + "".join(
                " ".join(str(r["result"][f"{rho} cm"]) for r in runs).ljust(19) for rho in RADII))
    return "\n".join(line.rstrip() for line in lines)


def plot(result, ax):
    for j, task in enumerate(TASKS):
        for k in TRAIN_CM:
            c = counts(result, task, k)
            p = np.array([s / n for s, n in c])
            ax.plot(np.array(RADII) + 0.05 * (k - 1), p, "o-" if j == 0 else "s--", color=f"C{k}",
                    label=f"{task}, trained with {k} cm")
    ax.set(xlabel="test perturbation radius (cm)", ylabel="success rate (all seeds' trials)",
           xticks=RADII, ylim=(-0.05, 1.05), title="Table I in 2D: stored study")
    ax.legend(fontsize=8)
