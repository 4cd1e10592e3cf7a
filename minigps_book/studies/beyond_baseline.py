"""Chapter 15, part 1 (2D): a model-free baseline beside minigps's trajectory optimization on the
2D peg (``PegInSlot()``, one target).

The baseline: the cross-entropy method (population 50, elite 10, diagonal Gaussian from mean 0,
std 0.3 torque limits, floored at 0.02) over open-loop torques at 5 knots per joint (15 numbers),
linearly interpolated and added to the start controller's mean action (its PD hold of the start
pose), budget 2,000 rollouts; "cem20": the same with population 20, elite 4 (a finer grain of
samples: the first test can come after 20 rollouts rather than 50). After each generation the mean parameters run 5 test rollouts
(seeds 0-4); samples = rollouts used at the first 5/5, None if not within the budget.
minigps: the 2D recipe (``minigps_worlds.learn``), 5 test rollouts of the stochastic controller
after each iteration, at most 45 samples. Seeds 0-4 for both.
"""
import numpy as np

from minigps_book.studies._beyond import BUDGET, cem_2d, minigps_2d
from minigps_book.studies import SOURCES_2D

DESCRIPTION = "2D peg: samples to 5/5, CEM on knot torques (budget 2000) vs minigps trajectory optimization"
CHAPTER = "15_beyond"
SOURCES = SOURCES_2D + ("minigps_book/ch15.py", "minigps_book/studies/_beyond.py", "minigps_book/studies/_gps2d.py")
SEEDS = range(5)
METHODS = ("cem", "cem20", "minigps")
LABELS = {"cem": "CEM, population 50", "cem20": "CEM, population 20", "minigps": "minigps trajopt"}
CEM20 = (20, 4)  # (population, elite) of the "cem20" runs


def specs(reduced=False):
    if reduced:
        return [{"method": m, "seed": 0} for m in ("cem", "minigps")]
    return [{"method": m, "seed": s} for m in METHODS for s in SEEDS]


def run(spec):
    if spec["method"] == "minigps":
        return minigps_2d(spec["seed"])
    return cem_2d(spec["seed"], *(CEM20 if spec["method"] == "cem20" else ()))


def table(result):
    lines = [f"{'method':8s} | " + " | ".join(f"seed {s}" for s in SEEDS) + " | median"]
    for m in METHODS:
        v = [r["result"]["samples"] for r in result.select(method=m)]
        cells = [f"{x}" if x is not None else f">{45 if m == 'minigps' else BUDGET}" for x in v]
        solved = [x for x in v if x is not None]
        med = f"{np.median(solved):.0f}" if len(solved) == len(v) else "-"
        lines.append(f"{m:8s} | " + " | ".join(f"{c:>6s}" for c in cells) + f" | {med}")
    return "\n".join(lines)


def plot(result, ax):
    """Test successes (of 5) against samples, every seed."""
    for j, m in enumerate(METHODS):
        for k, r in enumerate(result.select(method=m)):
            c = r["result"]["curve"]
            ax.step([0] + [p["samples"] for p in c], [0] + [p["successes"] for p in c], where="post",
                    color=f"C{j}", alpha=0.7, label=LABELS[m] if k == 0 else None)
    ax.set(xscale="log", xlabel="rollouts on the system", ylabel="test successes (of 5)", title="2D peg")
    ax.legend()
