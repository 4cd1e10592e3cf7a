"""Chapter 09, section 6: GPS with and without synthetic samples (Section V-B), six seeds; also the
mean-action test the chapter quotes ("in six seeds measured outside this notebook").

Each run: chapter 09's recipe on the 16 x 8 cm region (``_gps2d.train_and_test``), the stochastic
policy tested 5 times at each of the 5 test and 4 training positions, the mean action once per test
position. Full: seeds 0-5 x n_synthetic in {50, 0}; reduced: seed 0 with and without.
"""
from minigps_book.studies._gps2d import train_and_test

DESCRIPTION = "GPS on the 2D peg region with 50 synthetic states per step or real states only"
CHAPTER = "09_gps"


def specs(reduced=False):
    seeds = range(1) if reduced else range(6)
    return [{"n_synthetic": n, "seed": seed} for seed in seeds for n in (50, 0)]


def run(spec):
    return train_and_test(spec["seed"], n_synthetic=spec["n_synthetic"])


def table(result):
    lines = ["n_synthetic | test positions >= 4/5 | seeds with all >= 4/5 | final policy KL (nats): range, median"]
    import numpy as np
    for n in (50, 0):
        runs = result.select(n_synthetic=n)
        kls = [r["result"]["final_policy_kl_mean"] for r in runs]
        good = sum(r["result"]["test_at_least_4"] for r in runs)
        seeds = sum(r["result"]["test_at_least_4"] == 5 for r in runs)
        lines.append(f"{n:11d} | {good:8d} of {5 * len(runs):<10d} | {seeds:9d} of {len(runs):<9d} | "
                     f"{min(kls):.1f}-{max(kls):.1f}, {float(np.median(kls)):.1f}")
    return "\n".join(lines)


def plot(result, ax):
    for j, n in enumerate((50, 0)):
        runs = result.select(n_synthetic=n)
        ax.scatter([r["spec"]["seed"] for r in runs], [r["result"]["final_policy_kl_mean"] for r in runs],
                   color=f"C{j}", marker="os"[j], label=f"n_synthetic = {n}")
    ax.set(yscale="log", xlabel="seed", ylabel="final policy KL, mean over conditions (nats)",
           title="synthetic samples: stored study")
    ax.legend()
