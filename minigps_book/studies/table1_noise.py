"""Chapter 12, Hypothesis 2 as the paper states it: exploration noise during training makes the
controllers tolerant ("even controllers trained without noise exhibited considerable resilience to
noise. This may be due to the linear-Gaussian controllers themselves injecting noise during
sampling, thus improving tolerance to perturbation in future iterations").

The row trained without fixture perturbation (``table1_arm``'s ``train_cm`` 0, the same budget,
test trials and radii) learned again with the start controller's noise (``ARM_NOISE``'s beta,
the exploration noise every training sample draws) scaled by ``SCALES``: half and twice the
recipe's; scale 1 is ``table1_arm``'s own row. Each controller is tested on the window's radii with
its own noise (stochastic, what Table I tests) and as its mean action (the same controller without
test-time noise, so that a wider window of the noisier row cannot be its test-time noise alone).
Seeds 0-2, as ``table1_arm``.
"""
from minigps_book.studies import table1_arm as t1
from minigps_worlds.learning import ARM_NOISE

DESCRIPTION = "Table I's unperturbed row trained with half and twice the exploration noise, its success window"
CHAPTER = "12_robustness"
SOURCES = ("minigps", "minigps_worlds/learning.py", "minigps_worlds/arm_learning.py", "minigps_worlds/arm7",
           "minigps_book/studies/table1_arm.py")
SCALES = (0.5, 2.0)
SEEDS = t1.SEEDS


def specs(reduced=False):
    runs = [{"task": task, "scale": s, "seed": seed} for task in t1.TASKS for s in SCALES for seed in SEEDS]
    return [{"task": "lego", "scale": 2.0, "seed": 0}] if reduced else runs


def run(spec):
    task = spec["task"]
    policy, info = t1.train(task, 0, spec["seed"], beta=ARM_NOISE["beta"] * spec["scale"])
    return {**info, "beta": ARM_NOISE["beta"] * spec["scale"],
            "window": t1.test(task, policy, t1.WINDOW[task]),
            "mean_window": t1.test(task, t1.noise_scaled(policy, 0), t1.WINDOW[task])}


def successes(result, table1, task, scale, rho, mean=False):
    """Successes of 20 per seed (0, 1, 2) at radius rho for the row trained with noise x scale;
    scale 1 reads ``table1_arm`` (the stored Table I row; its mean action was tested on seed 0 only,
    so mean=True with scale 1 gives None)."""
    key = t1.key(rho)
    if scale == 1:
        if mean:
            return None
        runs = table1.select(kind="learned", task=task, train_cm=0)
        return [r["result"]["window"][key]["successes"] for r in sorted(runs, key=lambda r: r["spec"]["seed"])]
    runs = sorted(result.select(task=task, scale=scale), key=lambda r: r["spec"]["seed"])
    return [r["result"]["mean_window" if mean else "window"][key]["successes"] for r in runs]


def table(result, table1=None):
    """Per task, noise scale and radius: successes of 20 per seed, stochastic (and mean action)."""
    from minigps_book import stored
    table1 = stored("table1_arm") if table1 is None else table1
    lines = []
    for task in t1.TASKS:
        lines.append(f"{task}: successes of 20 per seed (0, 1, 2), stochastic | mean action; noise x 0.5, 1, 2")
        for rho in t1.WINDOW[task]:
            cells = []
            for s in (SCALES[0], 1, SCALES[1]):
                st, mn = successes(result, table1, task, s, rho), successes(result, table1, task, s, rho, mean=True)
                cells.append(f"x{s:g} {st}" + ("" if mn is None else f" | {mn}"))
            lines.append(f"  {t1.key(rho):7s} " + "   ".join(cells))
    return "\n".join(lines)
