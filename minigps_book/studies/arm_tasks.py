"""Chapter 11: the paper's tasks learned from scratch on the 7-DoF arm by one recipe
(``minigps_worlds.learning.learn_arm``), seeds 0, 1, 2 (declared before tuning).

Samples to 5/5: after every iteration the current (stochastic) controller runs 5 test rollouts
with seeds 10000 + 100 seed + 0..4 (never used while tuning, which used seeds 10-13 and test seeds
7000-7135), and success is the scene's own ``env.success``; the run stops at the first 5/5 or
once BUDGET samples are used (then ``samples`` is None). Per iteration it records the samples so
far, the training samples' mean final distance to the target (the paper's Fig. "lgresults") and
the test successes. Wall time is split into simulation (the training rollouts' ``env.reset`` and
``env.step``), test rollouts, and computation (everything else: dynamics fit, prior, cost, KL
update). For the bottle, the final controller is also tested on the second bottle (the paper's
"trained on one pill bottle, tested on another"). The final controller's first test rollout is
kept (``final``: its joint angles q (T, 7) and point errors (T, 3 P) rounded to 0.1 mrad / 0.01
mm, its verdict, and for the caps whether the thread engaged and how far it advanced): the
chapter draws it and measures the paper's strategies on it. A spec may also set
``spin_term=False`` (the caps' cost without its spin term) or ``turning_start=False`` (the caps'
start controller holding the wrist roll still, the recipe before 2026-12-25): study ``arm_caps``.
"""
import time

import numpy as np

from minigps.trajopt import TrainingError
from minigps_worlds.arm7 import rollout, successes
from minigps_worlds.learning import arm_cost, arm_env, arm_start_controller, learn_arm

DESCRIPTION = "samples to 5/5 test successes and wall time per arm task, seeds 0-2, one recipe"
CHAPTER = "11_arm_tasks"
SOURCES = ("minigps", "minigps_worlds/learning.py", "minigps_worlds/arm_learning.py", "minigps_worlds/arm7")
TASKS = ("lego", "ring", "lego_free", "lego_held", "airplane", "shoe", "bottle")
SEEDS = (0, 1, 2)
BUDGET = 50
TRANSFER = {"bottle": "bottle2"}


def test_seeds(seed):
    return range(10000 + 100 * seed, 10005 + 100 * seed)


def specs(reduced=False):
    if reduced:  # the chapter's live run: one run of the stored study, ~5-10 s
        return [{"task": "lego", "seed": 0}]
    return [{"task": task, "seed": seed} for task in TASKS for seed in SEEDS]


class _Timed:
    """The environment with its reset and step timed (the simulation's share of the wall time)."""

    def __init__(self, env):
        self.env, self.seconds = env, 0.0

    def __getattr__(self, name):
        return getattr(self.env, name)

    def reset(self, *args, **kwargs):
        t0 = time.perf_counter()
        x = self.env.reset(*args, **kwargs)
        self.seconds += time.perf_counter() - t0
        return x

    def step(self, u):
        t0 = time.perf_counter()
        x = self.env.step(u)
        self.seconds += time.perf_counter() - t0
        return x


def run(spec):
    env = arm_env(spec["task"])
    timed, seeds = _Timed(env), test_seeds(spec["seed"])
    curve, test_time, found, last = [], [0.0], [], [None]
    start = time.perf_counter()

    def callback(iteration, result):
        used = int(result.history.samples_used()[-1])
        t0 = time.perf_counter()
        ok = successes(env, result.controllers[0], 0, seeds)
        test_time[0] += time.perf_counter() - t0
        row = result.history.rows[-1]
        curve.append({"samples": used, "distance": round(float(row.final_distance), 5), "successes": int(ok),
                      "epsilon": round(float(row.epsilon), 3), "n": int(row.samples)})
        last[0] = result.controllers[0]
        if ok == 5:
            found.append(used)
        return bool(found) or used >= BUDGET

    error = None
    try:
        rng = np.random.default_rng(spec["seed"])
        cost = None if spec.get("spin_term", True) else arm_cost(env, spin=False)
        # the recipe's own start (for the caps, the roll turning), or one holding the roll still
        init = None if spec.get("turning_start", True) else [arm_start_controller(env, 0, spin=False)]
        learn_arm(timed, rng, callback=callback, iterations=BUDGET, cost=cost, init=init)
    except TrainingError as err:  # recorded, not raised: the other runs of the study still count
        error = str(err)
    wall = time.perf_counter() - start
    out = {"solved": bool(found), "error": error, "samples": found[0] if found else None, "curve": curve,
           "wall_s": round(wall, 1), "simulation_s": round(timed.seconds, 1), "test_s": round(test_time[0], 1),
           "computation_s": round(wall - timed.seconds - test_time[0], 1)}
    r = rollout(env, last[0] if last[0] is not None else arm_start_controller(env), 0, np.random.default_rng(seeds[0]))
    X = r["X"]
    out["final"] = {"seed": seeds[0], "success": bool(r["success"]),
                    "q": np.round(X[:, env.index["q"]], 4).tolist(),
                    "point_err": np.round(X[:, env.index["point_err"]], 5).tolist()}
    if getattr(env, "engaged", None) is not None:
        out["final"].update(engaged=bool(env.engaged), advance_mm=round(1e3 * env.scene.hooks.advance(env), 2))
    if spec["task"] in TRANSFER:
        other = arm_env(TRANSFER[spec["task"]])
        out["transfer"] = {"task": other.scene.name, "successes": int(successes(other, last[0], 0, seeds))}
    return out


def table(result):
    """Samples to 5/5 per task and seed, and the wall time split."""
    lines = [f"{'task':10s} | " + " | ".join(f"seed {s}: samples" for s in SEEDS)
             + " | wall s (sim / compute / test), mean"]
    for task in TASKS:
        runs = result.select(task=task)
        if not runs:
            continue
        cells = []
        for s in SEEDS:
            r = [x["result"] for x in runs if x["spec"]["seed"] == s]
            cells.append("-" if not r else (f"{r[0]['samples']}" if r[0]["solved"] else f">{BUDGET}"))
        mean = {k: np.mean([x["result"][k] for x in runs]) for k in ("wall_s", "simulation_s", "computation_s", "test_s")}
        lines.append(f"{task:10s} | " + " | ".join(f"{c:>15s}" for c in cells)
                     + f" | {mean['wall_s']:.0f} ({mean['simulation_s']:.0f} / {mean['computation_s']:.0f} / "
                       f"{mean['test_s']:.0f})")
    return "\n".join(lines)


def plot(result, ax):
    """Distance to the target against samples, every task and seed (the paper's Fig. lgresults)."""
    for j, task in enumerate(TASKS):
        for k, r in enumerate(result.select(task=task)):
            c = r["result"]["curve"]
            ax.plot([p["samples"] for p in c], [100 * p["distance"] for p in c], color=f"C{j}",
                    marker="o" if r["result"]["solved"] else "x", ms=3, lw=1, label=task if k == 0 else None)
    ax.axvspan(20, 25, color="gray", alpha=0.2, label="paper: 20-25 samples")
    ax.axvline(40, color="k", ls="--", lw=1, label="issue's limit: 40")
    ax.axhline(0.5, color="k", ls=":", lw=1)
    ax.set(xlabel="samples", ylabel="mean final distance (cm)", yscale="log", title="arm tasks: stored study")
    ax.legend(fontsize=7, ncol=2)
