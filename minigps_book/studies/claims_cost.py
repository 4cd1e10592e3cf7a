"""Chapter 14, claim 3 (Section VI): the cost's shape. The arm recipe's r(d) = w d^2 + v log(d^2 +
alpha) (``ARM_COST``: w = 5, v = 0.05, alpha = 1e-5) against two purely quadratic penalties:
"quadratic, same w" (v = 0: the log term dropped) and "quadratic, same drop" (v = 0 and
w' = ``ch14.quadratic_weight(d0, w, v, alpha)``: the same cost for going from the start distance
d0 to the target, so the same scale where it matters). Everything else as in the recipe.

Each run is ``ch14.learning_run`` for the whole budget (not stopped at success, so that every
cost has the same samples): after every iteration 5 test rollouts (seeds 50000 + 100 seed +
0..4) give the successes and the median final error in mm (the farthest point's distance from
its real target).
"""
import numpy as np

from minigps_book import ch14
from minigps_book.intervals import rate
from minigps_worlds.learning import ARM_COST, ARM_RECIPE, arm_cost, arm_env, arm_start_controller

DESCRIPTION = "r(d) = w d^2 + v log(d^2 + alpha) vs purely quadratic costs on the arm: final precision (mm), success"
CHAPTER = "14_claims"
SOURCES = ("minigps", "minigps_worlds/learning.py", "minigps_worlds/arm_learning.py", "minigps_worlds/arm7", "minigps_book/ch14.py")
TASKS = ("ring", "lego")
COSTS = ("paper's r(d)", "quadratic, same w", "quadratic, same drop")
SEEDS = range(3)
BUDGET = 50


def test_seeds(seed):
    return range(50000 + 100 * seed, 50005 + 100 * seed)


def start_distance(env):
    """d0 (m): the norm of all points' start offsets from their targets (condition 0)."""
    return float(np.linalg.norm(env.reset(0, np.random.default_rng(0))[env.index["point_err"]]))


def cost_for(env, name):
    if name == "paper's r(d)":
        return arm_cost(env)
    if name == "quadratic, same w":
        return arm_cost(env, v=0.0)
    if name == "quadratic, same drop":
        w = ch14.quadratic_weight(start_distance(env), ARM_COST["w"], ARM_COST["v"], ARM_COST["alpha"])
        return arm_cost(env, w=w, v=0.0)
    raise ValueError(f"name must be one of {COSTS}, got {name!r}")


def specs(reduced=False):
    if reduced:  # the chapter's live run: one seed of the paper's cost and the same-drop quadratic on the ring
        return [{"task": "ring", "cost": c, "seed": 0} for c in COSTS[::2]]
    return [{"task": t, "cost": c, "seed": s} for t in TASKS for c in COSTS for s in SEEDS]


def run(spec):
    env = arm_env(spec["task"])
    out = ch14.learning_run(env, cost_for(env, spec["cost"]), arm_start_controller(env), ARM_RECIPE, spec["seed"],
                            test_seeds(spec["seed"]), BUDGET, stop=False)
    last = out["curve"][-1] if out["curve"] else None
    out["final_mm"] = None if last is None else last["error_mm"]
    out["final_successes"] = None if last is None else last["successes"]
    return out


def table(result):
    lines = [f"{'task':5s} {'cost':21s} | final error mm (median of 5 tests), per seed | final tests passed (95 %) "
             f"| runs with 5/5 at some iteration"]
    for task in TASKS:
        for c in COSTS:
            runs = result.select(task=task, cost=c)
            if not runs:
                continue
            mm = [r["result"]["final_mm"] for r in runs]
            k = sum(r["result"]["final_successes"] or 0 for r in runs)
            solved = sum(r["result"]["solved"] for r in runs)
            lines.append(f"{task:5s} {c:21s} | " + ", ".join("-" if v is None else f"{v:.1f}" for v in mm).ljust(44)
                         + f" | {rate(k, 5 * len(runs))} | {rate(solved, len(runs))}")
    return "\n".join(lines)


def plot(result, ax):
    """Final error (mm, log scale) per run, by task and cost; the 5 mm tolerance dotted."""
    for j, task in enumerate(TASKS):
        for i, c in enumerate(COSTS):
            mm = [r["result"]["final_mm"] for r in result.select(task=task, cost=c) if r["result"]["final_mm"] is not None]
            x = i + (j - 0.5) * 0.3
            ax.plot(np.full(len(mm), x), mm, "o", color=f"C{j}", alpha=0.7, label=task if i == 0 else None)
            if mm:
                ax.plot([x - 0.1, x + 0.1], [np.median(mm)] * 2, color="k")
    ax.axhline(5.0, color="k", ls=":", lw=1, label="5 mm tolerance")
    ax.set_xticks(range(len(COSTS)), COSTS)
    ax.set(ylabel="final error (mm, median of 5 tests)", yscale="log", title="the cost's shape: stored study")
    ax.legend(fontsize=8)
