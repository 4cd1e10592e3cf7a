"""Chapter 09, section 5: one start pose shared by all targets, and the paper's remedy for a
controller that must cope with a target it does not see exactly: the target perturbed at every
training trial (Section VII-B's Table I experiment, there for robustness).

Each run: chapter 09's recipe (``_gps2d.train``) on the 4 corners of a 6 x 3 cm region, every
rollout starting from the same pose 2 cm left of and 9 cm above the region's centre; the slot
displaced at every training reset by a planar Gaussian of std ``perturbation_cm``; the test
(``_gps2d.summarise``) on the unperturbed slot at the 4 corners and 5 inner positions.
Full: perturbation 0, 1 and 2 cm, seed 0 (one seed: each run takes minutes); reduced: 0 and 1 cm.
"""
from minigps_book.studies._gps2d import CM, SHARED_HALF, environment, train_and_test
from minigps_book.studies import SOURCES_2D as SOURCES  # what the hash covers

DESCRIPTION = "GPS from one shared start pose, with and without the target perturbed during training"
CHAPTER = "09_gps"
PERTURBATIONS = (0.0, 1.0, 2.0)


def specs(reduced=False):
    if reduced:
        return [{"perturbation_cm": p, "seed": 0} for p in (0.0, 1.0)]
    return [{"perturbation_cm": p, "seed": 0} for p in PERTURBATIONS]


def run(spec):
    train_env = environment(SHARED_HALF, shared_start=True, perturbation=spec["perturbation_cm"] * CM)
    test_env = environment(SHARED_HALF, shared_start=True)
    return train_and_test(spec["seed"], env=train_env, test_env=test_env)


def table(result):
    from minigps_book import rate
    lines = ["training perturbation | seed | controllers within 0.5 cm after | policy, training #1-#4 (of 20) | "
             "policy, test #1-#5 (of 20)"]
    for r in result.runs:
        s, x = r["spec"], r["result"]
        within = "never" if x["samples_until_within"] is None else f"{x['samples_until_within']} samples"
        lines.append(f"{s['perturbation_cm']:17.0f} cm | {s['seed']:4d} | {within:>31s} | "
                     f"{' '.join(f'{n:2d}' for n in x['train_successes_all']):>30s} | "
                     f"{' '.join(f'{n:2d}' for n in x['test_successes_all'])}")
    for p in PERTURBATIONS:
        runs = result.select(perturbation_cm=p)
        k = sum(sum(r["result"]["test_successes_all"]) for r in runs)
        n = sum(5 * r["result"]["trials"] for r in runs)
        if runs:
            lines.append(f"perturbation {p:.0f} cm: test trials succeeded {rate(k, n)}")
    return "\n".join(lines)
