"""Chapter 15, part 3: a policy that does not see the target (the paper's Discussion) on the 2D peg.

GPS as chapter 09 (4 training corners, 10 iterations, a network policy) on regions of half-width
1, 3 and 8 cm in x (half as much in y; 8 cm is chapter 09's region); the controllers know their
target; the policy sees the state ("sees") or the state without p - p* ("blind": joint angles and
velocities, the points' velocities, the previous torque). Test: 20 stochastic rollouts at each of
the 5 positions inside the region (and the 4 corners). Seeds 0-1.
"""
import numpy as np

from minigps_book.intervals import rate

from minigps_book.studies._beyond import gps_2d
from minigps_book.studies import SOURCES_2D

DESCRIPTION = "2D peg GPS: a policy blind to the target vs one that sees it, against the target's spread"
CHAPTER = "15_beyond"
SOURCES = SOURCES_2D + ("minigps_book/ch15.py", "minigps_book/studies/_beyond.py", "minigps_book/studies/_gps2d.py")
SEEDS = range(2)
SPREADS = (1.0, 3.0, 8.0)
POLICIES = ("sees", "blind")


def specs(reduced=False):
    if reduced:
        return [{"spread_cm": 8.0, "policy": "blind", "seed": 0}]
    return [{"spread_cm": h, "policy": p, "seed": s} for h in SPREADS for p in POLICIES for s in SEEDS]


def run(spec):
    h = spec["spread_cm"]
    out = gps_2d(spec["seed"], half_cm=(h, h / 2), observe="blind" if spec["policy"] == "blind" else None)
    out["test_success_total"] = int(sum(out["test_successes_all"]))
    out["train_success_total"] = int(sum(out["train_successes_all"]))
    return out


def pooled(result, policy, spread, key="test"):
    """(successes, trials) over the seeds."""
    runs = [r["result"] for r in result.select(policy=policy, spread_cm=spread)]
    k = sum(r[f"{key}_success_total"] for r in runs)
    n = sum(r["trials"] * len(r[f"{key}_successes_all"]) for r in runs)
    return k, n


def table(result):
    lines = [f"{'half-width':10s} | " + " | ".join(f"{p + ', test':^26s}" for p in POLICIES)]
    for h in SPREADS:
        lines.append(f"{h:7.0f} cm | " + " | ".join(f"{str(rate(*pooled(result, p, h))):26s}" for p in POLICIES))
    return "\n".join(lines)


def plot(result, ax):
    from minigps_book.intervals import wilson
    for j, p in enumerate(POLICIES):
        k_n = [pooled(result, p, h) for h in SPREADS]
        y = np.array([k / n for k, n in k_n])
        lo_hi = np.array([wilson(k, n) for k, n in k_n])
        x = np.array(SPREADS) * (1 + 0.03 * (2 * j - 1))
        ax.errorbar(x, y, yerr=[y - lo_hi[:, 0], lo_hi[:, 1] - y], marker="o", capsize=3, color=f"C{j}",
                    label="policy sees the target" if p == "sees" else "policy blind to the target")
    ax.set(xscale="log", xticks=SPREADS, xticklabels=[f"{h:g}" for h in SPREADS], ylim=(-0.05, 1.05),
           xlabel="region half-width in x (cm)", ylabel="test success rate (95 % interval)", title="2D peg region")
    ax.legend()
