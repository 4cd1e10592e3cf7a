"""Chapter 09, sections 5-6: GPS with and without synthetic samples (Section V-B), six seeds; also the
multi-seed test of the chapter's recipe (stochastic policy and mean action at all 9 positions).

Each run: chapter 09's recipe on the 16 x 8 cm region (``_gps2d.train_and_test``), the stochastic
policy tested 20 times at each of the 5 test and 4 training positions (the first 5 trials are the
paper's Table II layout), the mean action once per position. Full: seeds 0-5 x n_synthetic in
{50, 0}; reduced: seed 0 with 50 (the chapter's own run of section 5).
"""
import numpy as np

from minigps_book.studies._gps2d import train_and_test
from minigps_book.studies import SOURCES_2D as SOURCES  # what the hash covers

DESCRIPTION = "GPS on the 2D peg region with 50 synthetic states per step or real states only"
CHAPTER = "09_gps"


def specs(reduced=False):
    if reduced:
        return [{"n_synthetic": 50, "seed": 0}]
    return [{"n_synthetic": n, "seed": seed} for seed in range(6) for n in (50, 0)]


def run(spec):
    return train_and_test(spec["seed"], n_synthetic=spec["n_synthetic"])


def summary(result, n):
    """Counts over the seeds of one n_synthetic (what the chapter's prose quotes)."""
    runs = [r["result"] for r in result.select(n_synthetic=n)]
    kls = [r["final_policy_kl_mean"] for r in runs]
    return {
        "seeds": len(runs),
        "test_at_least_4": sum(r["test_at_least_4"] for r in runs),
        "seeds_all_test_at_least_4": sum(r["test_at_least_4"] == 5 for r in runs),
        "test_trials": (sum(sum(r["test_successes_all"]) for r in runs), sum(5 * r["trials"] for r in runs)),
        "train_trials": (sum(sum(r["train_successes_all"]) for r in runs), sum(4 * r["trials"] for r in runs)),
        "first5": (sum(sum(r["test_successes"]) + sum(r["train_successes"]) for r in runs), 45 * len(runs)),
        "pairs_at_least_4": sum(sum(k >= 4 for k in r["test_successes"] + r["train_successes"]) for r in runs),
        "pairs_5": sum(sum(k == 5 for k in r["test_successes"] + r["train_successes"]) for r in runs),
        "mean_action_failures": sum(9 - sum(r["mean_action_test_successes"]) - sum(r["mean_action_train_successes"])
                                    for r in runs),
        "kl_range": (min(kls), max(kls)), "kl_median": float(np.median(kls)),
        "worst_condition_kl": max(max(r["final_policy_kl"]) for r in runs),
        "lowest_test_first5": min(min(r["test_successes"]) for r in runs),
    }


def table(result):
    from minigps_book import rate
    lines = ["n_synthetic | test positions >= 4/5 | seeds: all test >= 4/5 | test trials (20 per position) | "
             "final policy KL, mean over conditions (nats): range, median"]
    for n in (50, 0):
        s = summary(result, n)
        if not s["seeds"]:
            continue
        lines.append(f"{n:11d} | {s['test_at_least_4']:8d} of {5 * s['seeds']:<10d} | {s['seeds_all_test_at_least_4']:11d} of "
                     f"{s['seeds']:<9d} | {rate(*s['test_trials']):>29s} | {s['kl_range'][0]:.1f}-{s['kl_range'][1]:.1f}, "
                     f"{s['kl_median']:.1f}")
    lines.append("per seed, test positions #1-#5, successes of the first 5 trials:")
    for r in result.runs:
        lines.append(f"  seed {r['spec']['seed']}, n_synthetic = {r['spec']['n_synthetic']:2d}: "
                     + " ".join(f"{k}/5" for k in r["result"]["test_successes"]))
    return "\n".join(lines)


def plot(result, ax):
    for j, n in enumerate((50, 0)):
        runs = result.select(n_synthetic=n)
        ax.scatter([r["spec"]["seed"] for r in runs], [r["result"]["final_policy_kl_mean"] for r in runs],
                   color=f"C{j}", marker="os"[j], label=f"n_synthetic = {n}")
    ax.set(yscale="log", xlabel="seed", ylabel="final policy KL, mean over conditions (nats)",
           title="synthetic samples: stored study")
    ax.legend()
