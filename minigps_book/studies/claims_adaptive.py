"""Chapter 14, claim 2 (Section IV-C): the adaptive step size and sample count against fixed ones
on two arm tasks (ring, lego), the arm recipe (``ARM_RECIPE``: epsilon from 200 nats in [0.1, 1000],
N from 3 in [3, 6]) otherwise unchanged.

Each run is ``ch14.learning_run`` (the library's loop: ``ch14.train`` with the GMM prior is
``minigps.trajopt.train``), budget BUDGET samples, stopped at the first iteration after which the
current controller passes 5/5 test rollouts (seeds 40000 + 100 seed + 0..4); an unsolved run
counts as the budget in the mean. CONFIGS are ``Settings`` fields replacing ``ARM_RECIPE``'s; the
fixed ones give epsilon and N explicitly (10 nats and N = 5 were the start values of the recipe this
study was first run with, 100 ten times that), so that their labels stay true when the recipe changes.
"""
from dataclasses import replace

import numpy as np

from minigps_book import ch14
from minigps_book.intervals import rate
from minigps_worlds.learning import ARM_RECIPE, arm_cost, arm_env, arm_start_controller

DESCRIPTION = "adaptive vs fixed epsilon and N on the arm's ring and lego: samples to 5/5, solved rate"
CHAPTER = "14_claims"
SOURCES = ("minigps", "minigps_worlds/learning.py", "minigps_worlds/arm_learning.py", "minigps_worlds/arm7", "minigps_book/ch14.py")
TASKS = ("ring", "lego")
CONFIGS = {
    "adaptive eps and N (recipe)": {},
    "adaptive eps, N = 5": dict(adaptive_samples=False, n_samples=5),
    "fixed eps = 10, N = 5": dict(epsilon=10.0, adaptive_epsilon=False, adaptive_samples=False, n_samples=5),
    "fixed eps = 100, N = 5": dict(epsilon=100.0, adaptive_epsilon=False, adaptive_samples=False, n_samples=5),
}
SEEDS = range(4)
BUDGET = 50


def test_seeds(seed):
    return range(40000 + 100 * seed, 40005 + 100 * seed)


def specs(reduced=False):
    if reduced:  # the chapter's live run: one seed of the recipe and of the small fixed step on the ring
        return [{"task": "ring", "config": c, "seed": 0} for c in list(CONFIGS)[::2]]
    return [{"task": t, "config": c, "seed": s} for t in TASKS for c in CONFIGS for s in SEEDS]


def run(spec):
    env = arm_env(spec["task"])
    settings = replace(ARM_RECIPE, **CONFIGS[spec["config"]])
    out = ch14.learning_run(env, arm_cost(env), arm_start_controller(env), settings, spec["seed"],
                            test_seeds(spec["seed"]), BUDGET)
    out["budget_samples"] = out["samples"] if out["solved"] else BUDGET
    return out


def table(result):
    lines = [f"{'configuration':28s}" + "".join(f"| {t}: solved (95 %), mean samples to 5/5 (unsolved = {BUDGET})".ljust(62)
                                                 for t in TASKS)]
    for config in CONFIGS:
        line = f"{config:28s}"
        for task in TASKS:
            runs = result.select(task=task, config=config)
            if not runs:
                line += "| -".ljust(62)
                continue
            k = sum(r["result"]["solved"] for r in runs)
            mean = np.mean([r["result"]["budget_samples"] for r in runs])
            line += f"| {rate(k, len(runs))}, {mean:.1f}".ljust(62)
        lines.append(line.rstrip())
    return "\n".join(lines)


def plot(result, ax):
    """Solved rate with its 95 % interval per configuration and task."""
    from minigps_book.intervals import wilson
    configs = list(CONFIGS)
    for j, task in enumerate(TASKS):
        x = np.arange(len(configs)) + (j - 0.5) * 0.3
        for i, c in enumerate(configs):
            runs = result.select(task=task, config=c)
            if not runs:
                continue
            k, n = sum(r["result"]["solved"] for r in runs), len(runs)
            lo, hi = wilson(k, n)
            ax.errorbar(x[i], k / n, yerr=[[k / n - lo], [hi - k / n]], fmt="o", color=f"C{j}", capsize=3,
                        label=task if i == 0 else None)
    ax.set_xticks(np.arange(len(configs)), configs, rotation=15, ha="right", fontsize=8)
    ax.set(ylabel=f"solved within {BUDGET} samples (95 % interval)", ylim=(-0.05, 1.05),
           title="adaptive vs fixed epsilon and N: stored study")
    ax.legend()
