"""Chapter 15, part 3, the contrast: the blind and the seeing policy in chapter 09's layout, where
every target has a start pose of its own (the tip 2 cm left of and 7 cm above it), so that the
joint angles carry the target from t = 0 (a start pose leaks the target).

GPS as chapter 09 (``_beyond.gps_2d``: 4 training corners, 10 iterations, a network policy) on
regions of half-width 1, 3 and 8 cm in x (half as much in y; 8 cm is chapter 09's region); the
policy sees the state ("sees") or the state without p - p* ("blind"). Test: 20 stochastic rollouts
at each of the 5 positions inside the region (and the 4 corners). Seeds 0-2 (the previous version
of ``beyond_blind`` ran seeds 0-1 of the same runs). The shared-start experiment is ``beyond_blind``.
"""
from minigps_book.studies._beyond import gps_2d
from minigps_book.studies import SOURCES_2D
from minigps_book.studies.beyond_blind import POLICIES, SEEDS, pooled, rate

DESCRIPTION = "2D peg GPS, a start pose per target: a policy blind to the target vs one that sees it"
CHAPTER = "15_beyond"
SOURCES = SOURCES_2D + ("minigps_book/ch15.py", "minigps_book/studies/_beyond.py", "minigps_book/studies/_gps2d.py")
SPREADS = (1.0, 3.0, 8.0)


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


def table(result):
    lines = ["half-width | seed | sees: test (of 100) | blind: test (of 100)"]
    for h in SPREADS:
        for s in SEEDS:
            lines.append(f"{h:7.0f} cm | {s:4d} | " + " | ".join(f"{pooled(result, p, h, seed=s)[0]:19d}" for p in POLICIES))
        lines.append(f"{h:7.0f} cm | all  | " + " | ".join(f"{rate(*pooled(result, p, h)):>19s}" for p in POLICIES))
    return "\n".join(lines)
