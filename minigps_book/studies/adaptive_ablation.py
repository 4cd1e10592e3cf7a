"""Chapter 07's ablation of the adaptive rules (Section IV-C): samples to success on both 2D tasks.

Samples to success: the total rollouts until the first iteration after which the learned
controller passes 5/5 test rollouts (seeds 1000-1004); a run that has not succeeded by BUDGET
samples is stopped and counted as unsolved (``samples`` is then the budget). The full study is the
chapter's stored table: twelve seeds, six configurations; the reduced one is what the chapter runs
live by default: seeds 0-2 of the four basic configurations.

To adapt: CONFIGS are keyword arguments of ``minigps_worlds.learn`` (and so of
``minigps.trajopt.train``); rename a setting there if the library renames it.
"""
import numpy as np

from minigps_worlds import PegInSlot, RingOnPost, learn, successes
from minigps_book.intervals import rate
from minigps_book.studies import SOURCES_2D as SOURCES  # what the hash covers

DESCRIPTION = "samples to success (5/5 test rollouts) for fixed and adaptive epsilon and N"
CHAPTER = "07_adaptive"
BUDGET = 36
TEST_SEEDS = range(1000, 1005)
TASKS = {"peg": PegInSlot, "ring": RingOnPost}
CONFIGS = {
    "adaptive eps, N = 3": dict(epsilon=5.0),
    "fixed eps = 5, N = 3": dict(epsilon=5.0, adaptive_epsilon=False),
    "fixed eps = 100, N = 3": dict(epsilon=100.0, adaptive_epsilon=False),
    "adaptive eps and N": dict(epsilon=5.0, adaptive_samples=True),
    "fixed eps = 500, N = 3": dict(epsilon=500.0, adaptive_epsilon=False),
    "adaptive eps from 100": dict(epsilon=100.0, eps_min=0.05, eps_max=500.0),
}
BASIC = list(CONFIGS)[:4]


def specs(reduced=False):
    seeds = range(3) if reduced else range(12)
    configs = BASIC if reduced else list(CONFIGS)
    return [{"task": task, "config": config, "seed": seed}
            for task in TASKS for config in configs for seed in seeds]


def run(spec):
    env = TASKS[spec["task"]]()
    found, used = [], [0]

    def callback(iteration, result):
        used[0] = int(result.history.samples_used()[-1])
        if used[0] <= BUDGET and successes(env, result.controllers[0], 0, TEST_SEEDS) == 5:
            found.append(used[0])
        return bool(found) or used[0] >= BUDGET

    learn(env, np.random.default_rng(spec["seed"]), iterations=BUDGET, n_samples=3, callback=callback,
          **CONFIGS[spec["config"]])
    return {"solved": bool(found), "samples": found[0] if found else used[0]}


def table(result):
    """Mean (min-max) samples to success per configuration and task (unsolved runs counted as the
    budget), and the runs solved within the budget with their 95 % Wilson interval."""
    lines = [f"{'configuration':24s}" + "".join(f"| {task + ': mean (min-max) samples to success':40s}" for task in TASKS)]
    configs = [c for c in CONFIGS if result.select(config=c)]
    for config in configs:
        line = f"{config:24s}"
        for task in TASKS:
            runs = result.select(task=task, config=config)
            samples = [r["result"]["samples"] for r in runs]
            solved = sum(r["result"]["solved"] for r in runs)
            mean = (">=" if solved < len(runs) else "  ") + f"{np.mean(samples):4.1f}"
            line += f"| {mean} ({min(samples)}-{max(samples)}), solved {rate(solved, len(runs))}".ljust(42)
        lines.append(line.rstrip())
    return "\n".join(line.rstrip() for line in lines)


def plot(result, ax):
    configs = [c for c in CONFIGS if result.select(config=c)]
    for j, task in enumerate(TASKS):
        x = np.arange(len(configs)) + (j - 0.5) * 0.38
        values = [result.values("samples", task=task, config=c) for c in configs]
        means = np.array([np.mean(v) for v in values])
        lo = means - [min(v) for v in values]
        hi = np.array([max(v) for v in values]) - means
        ax.bar(x, means, width=0.36, label=task, color=f"C{j}", alpha=0.8)
        ax.errorbar(x, means, yerr=[lo, hi], fmt="none", ecolor="k", capsize=3)
    ax.axhline(BUDGET, color="gray", ls=":", lw=1)
    ax.set_xticks(np.arange(len(configs)), configs, rotation=20, ha="right", fontsize=8)
    ax.set(ylabel="samples to success (mean, min-max)", title="adaptive rules: stored study")
    ax.legend()
