"""Chapter 09, section 7: the remaining GPS knobs (inner alternations, dual step alpha, lam0, a
tighter trust region), two seeds each, on the same region and test as ``gps_synthetic``. Full:
seven variants x seeds 0, 1; reduced: the chapter's defaults for seed 0.

To adapt: VARIANTS are ``minigps.trajopt.Settings`` fields that replace chapter 09's SETTINGS
(``_gps2d.SETTINGS``).
"""
from minigps_book.studies._gps2d import train_and_test
from minigps_book.studies import SOURCES_2D as SOURCES  # what the hash covers

DESCRIPTION = "GPS variants: inner alternations, dual step size alpha, initial multiplier lam0, eps_max"
CHAPTER = "09_gps"
VARIANTS = {
    "this chapter": {},
    "inner = 1": {"inner": 1},
    "inner = 4": {"inner": 4},
    "alpha = 0.3": {"alpha": 0.3},
    "alpha = 3": {"alpha": 3.0},
    "lam0 = 0.1": {"lam0": 0.1},
    "eps_max = 20": {"eps_max": 20.0},
}


def specs(reduced=False):
    if reduced:
        return [{"variant": "this chapter", "seed": 0}]
    return [{"variant": v, "seed": seed} for v in VARIANTS for seed in (0, 1)]


def run(spec):
    return train_and_test(spec["seed"], **VARIANTS[spec["variant"]])


def table(result):
    from minigps_book import rate
    lines = ["variant        | test >= 4/5 | training >= 4/5 | all trials (20 per position) | final policy KL "
             "per condition (nats) | samples until all 4 within 0.5 cm"]
    for v in VARIANTS:
        runs = result.select(variant=v)
        if not runs:
            continue
        kls = [k for r in runs for k in r["result"]["final_policy_kl"]]
        k = sum(sum(r["result"]["test_successes_all"]) + sum(r["result"]["train_successes_all"]) for r in runs)
        n = sum(9 * r["result"]["trials"] for r in runs)
        within = ", ".join(str(r["result"]["samples_until_within"]) for r in runs)
        lines.append(f"{v:14s} | {sum(r['result']['test_at_least_4'] for r in runs):4d} of {5 * len(runs):<4d} | "
                     f"{sum(r['result']['train_at_least_4'] for r in runs):6d} of {4 * len(runs):<6d} | "
                     f"{rate(k, n):>28s} | {min(kls):.1f}-{max(kls):.1f} | {within}")
    return "\n".join(lines)
