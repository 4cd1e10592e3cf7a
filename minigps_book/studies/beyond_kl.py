"""Chapter 15, part 2: the KL direction of GPS's trajectory step on the 2D peg region (chapter 09's
set-up: 4 training corners of a 16 x 8 cm region, 10 iterations, 3 samples per corner and
iteration, a 2-layer network policy). "library": minigps's E_p KL(p || pi) (``gps.trajectory_step``);
"paper": E_p KL(pi || p) with C^-1 of its mean term frozen at the sampled controller's
(``ch15.paper_trajectory_step``). Both measure the paper's direction in the dual step. Seeds 0-2.
"""
import numpy as np

from minigps_book.studies._beyond import gps_2d
from minigps_book.studies._gps2d import TEST
from minigps_book.studies import SOURCES_2D

DESCRIPTION = "2D peg region GPS: the trajectory step's KL direction (minigps's vs the paper's), seeds 0-2"
CHAPTER = "15_beyond"
SOURCES = SOURCES_2D + ("minigps_book/ch15.py", "minigps_book/studies/_beyond.py", "minigps_book/studies/_gps2d.py")
SEEDS = range(3)
DIRECTIONS = ("library", "paper")


def specs(reduced=False):
    if reduced:
        return [{"direction": "paper", "seed": 0}]
    return [{"direction": d, "seed": s} for d in DIRECTIONS for s in SEEDS]


def run(spec):
    out = gps_2d(spec["seed"], step=spec["direction"])
    out["test_success_total"] = int(sum(out["test_successes_all"]))
    return out


def table(result):
    lines = [f"{'direction':9s} | final policy KL (mean of seeds) | test successes (of {20 * len(TEST)}) per seed"
             " | samples to 0.5 cm"]
    for d in DIRECTIONS:
        runs = [r["result"] for r in result.select(direction=d)]
        lines.append(f"{d:9s} | {np.mean([r['final_policy_kl_mean'] for r in runs]):31.3f} | "
                     + " ".join(f"{r['test_success_total']:3d}" for r in runs) + " | "
                     + " ".join(str(r["samples_until_within"]) for r in runs))
    return "\n".join(lines)


def plot(result, ax):
    for j, d in enumerate(DIRECTIONS):
        for k, r in enumerate(result.select(direction=d)):
            kl = r["result"]["policy_kl_per_iteration"]
            ax.plot(range(1, len(kl) + 1), kl, color=f"C{j}", marker="o", ms=3,
                    label=("minigps: E KL(p||pi)" if d == "library" else "paper: E KL(pi||p)") if k == 0 else None)
    ax.set(yscale="log", xlabel="iteration", ylabel="policy KL per condition (nats)", title="2D peg region")
    ax.legend()
