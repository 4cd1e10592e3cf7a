"""Chapter 14, claims 4 and 5 (Section V, V-B) on the arm's ring with chapter 13's set-up
(``minigps_worlds.arm_policy``: 4 training corners of an 8 x 8 cm square, 5 test positions inside,
one start per target, ``learning.ARM_START`` (8 cm) above it, the paper's 2 x 40 network, ``arm_policy.settings()``).

Three methods, SEEDS seeds each (a GPS run with its test took 28-40 s of CPU on the machine of 2026-12-25); success rates are pooled
over the seeds' trials with a 95 % interval, and listed per seed beside them (the pooled interval
treats the trials as independent, so it understates how much the seeds differ):
- "gps": constrained GPS (Algorithm 1) with 50 synthetic states per controller and step (V-B);
- "gps, no synthetic": the same with ``n_synthetic=0`` (the real samples' states only);
- "imitation": the controllers trained alone by trajectory optimization, then one network fitted
  to their samples by the same weighted regression (``ch14.imitation``).
Tests: ``arm_policy.test`` (seeded trials with a 0.005 rad start perturbation), the stochastic
policy and its mean action, TRIALS trials per position, at the 5 test and the 4 training
positions; the final policy KL: ``ch14.policy_kl_on_samples`` (sum over t, mean over the four
controllers, on 5 fresh rollouts of each). A GPS run whose iteration fails (``trajopt.TrainingError``)
is tested on the iterations before it and says so in ``stopped`` (as ``gps_arm``).
"""
import numpy as np

from minigps.trajopt import TrainingError
from minigps_book import ch14
from minigps_book.intervals import rate
from minigps_worlds import arm_policy as ap

DESCRIPTION = "GPS with and without synthetic samples vs plain imitation on the arm's ring: test successes, policy KL"
CHAPTER = "14_claims"
SOURCES = ("minigps", "minigps_worlds/learning.py", "minigps_worlds/arm_learning.py", "minigps_worlds/arm7", "minigps_worlds/arm_policy.py",
           "minigps_book/ch14.py")
TASK = "ring"
METHODS = ("gps", "gps, no synthetic", "imitation")
SEEDS = range(3)  # one seed on the first run
TRIALS = range(10)


def specs(reduced=False):
    if reduced:
        return [{"method": "imitation", "seed": 0}]
    return [{"method": m, "seed": s} for m in METHODS for s in SEEDS]


def run(spec):
    env = ap.task_env(TASK, shared_start=False)
    rng = np.random.default_rng(spec["seed"])
    if spec["method"] == "imitation":
        policy, controllers, _ = ch14.imitation(env, spec["seed"], ap.settings(), ap.TRAIN, ap.network(env, rng))
        stopped = None
    else:
        n_syn = 0 if spec["method"] == "gps, no synthetic" else ap.settings().n_synthetic
        try:
            result, stopped = ap.run_gps(env, spec["seed"], ap.settings(n_synthetic=n_syn)), None
        except TrainingError as e:  # a failed iteration: test the iterations before it (as gps_arm)
            result, stopped = e.result, str(e).split(" (the exception")[0]
        policy, controllers = result.policy, result.controllers
    out = {"stopped": stopped, "policy_kl": round(ch14.policy_kl_on_samples(env, policy, controllers, ap.TRAIN,
                                                        np.random.default_rng(20_000 + spec["seed"])), 3)}
    for name, pi in (("stochastic", policy), ("mean", ap.MeanAction(policy))):
        for where, conds in (("test", ap.TEST), ("train", ap.TRAIN)):
            runs = ap.test(env, pi, conds, TRIALS)
            out[f"{name}_{where}"] = int(sum(r["success"] for rs in runs.values() for r in rs))
            out[f"{name}_{where}_mm"] = round(1000 * float(np.median([r["distance"] for rs in runs.values() for r in rs])), 1)
    out["trials_test"], out["trials_train"] = len(ap.TEST) * len(TRIALS), len(ap.TRAIN) * len(TRIALS)
    return out


def table(result):
    seeds = sorted({r["spec"]["seed"] for r in result.runs})
    keys = ("stochastic_test", "mean_test", "stochastic_train", "mean_train")
    lines = [f"seeds {', '.join(map(str, seeds))}: successes pooled over the seeds' trials (95 %)",
             f"{'method':18s} | " + " | ".join(f"{k.replace('_', ', '):22s}" for k in keys)]
    for m in METHODS:
        runs = [r["result"] for r in result.select(method=m)]
        if runs:
            cells = [rate(sum(r[k] for r in runs), sum(r["trials_" + k.split("_")[1]] for r in runs)) for k in keys]
            lines.append((f"{m:18s} | " + " | ".join(f"{c:22s}" for c in cells)).rstrip())
    lines += ["", "per seed: test successes (stochastic, mean action); median final error at the test positions "
              "(stochastic, mean action); policy KL"]
    for m in METHODS:
        for run in result.select(method=m):
            r = run["result"]
            lines.append(f"{m:18s} seed {run['spec']['seed']}: {r['stochastic_test']}/{r['trials_test']}, "
                         f"{r['mean_test']}/{r['trials_test']}; {r['stochastic_test_mm']:.1f}, {r['mean_test_mm']:.1f} mm; "
                         f"KL {r['policy_kl']:.1f}" + (f" (stopped: {r['stopped']})" if r.get("stopped") else ""))
    return "\n".join(lines)


def plot(result, ax):
    """Test-position success rate (stochastic policy and mean action) per method: pooled over the
    seeds with its 95 % interval (error bar) and each seed's own rate (small dots beside it)."""
    from minigps_book.intervals import wilson
    for j, key in enumerate(("stochastic_test", "mean_test")):
        for i, m in enumerate(METHODS):
            runs = [r["result"] for r in result.select(method=m)]
            if not runs:
                continue
            k, n = sum(r[key] for r in runs), sum(r["trials_test"] for r in runs)
            lo, hi = wilson(k, n)
            x = i + (j - 0.5) * 0.3
            ax.errorbar(x, k / n, yerr=[[k / n - lo], [hi - k / n]], fmt="o", color=f"C{j}", capsize=3,
                        label=key.replace("_test", "") + " (pooled, 95 %)" if i == 0 else None)
            ax.plot(x + 0.06 + 0.03 * np.arange(len(runs)), [r[key] / r["trials_test"] for r in runs], ".",
                    color=f"C{j}", alpha=0.6, label="each seed" if i == 0 and j == 1 else None)
    ax.set_xticks(range(len(METHODS)), METHODS)
    ax.set(ylabel="success at the test positions", ylim=(-0.05, 1.05), title="GPS vs imitation: stored study")
    ax.legend(fontsize=8)
