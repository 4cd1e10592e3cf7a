"""Chapter 09, section 7: the remaining GPS knobs (inner alternations, dual step alpha, lam0), two
seeds each, on the same region and test as ``gps_synthetic``. Full: six variants x seeds 0, 1;
reduced: the chapter's defaults and ``alpha = 3`` for seed 0.

To adapt: VARIANTS are keyword arguments of ``minigps.gps.train`` that replace chapter 09's
SETTINGS (``_gps2d.SETTINGS``).
"""
from minigps_book.studies._gps2d import train_and_test

DESCRIPTION = "GPS variants: inner alternations, dual step size alpha, initial multiplier lam0"
CHAPTER = "09_gps"
VARIANTS = {
    "this chapter": {},
    "inner = 1": {"inner": 1},
    "inner = 4": {"inner": 4},
    "alpha = 0.3": {"alpha": 0.3},
    "alpha = 3": {"alpha": 3.0},
    "lam0 = 0.1": {"lam0": 0.1},
}


def specs(reduced=False):
    if reduced:
        return [{"variant": v, "seed": 0} for v in ("this chapter", "alpha = 3")]
    return [{"variant": v, "seed": seed} for v in VARIANTS for seed in (0, 1)]


def run(spec):
    return train_and_test(spec["seed"], **VARIANTS[spec["variant"]])


def table(result):
    lines = ["variant        | test >= 4/5 | training >= 4/5 | final policy KL per condition (nats)"]
    for v in VARIANTS:
        runs = result.select(variant=v)
        if not runs:
            continue
        kls = [k for r in runs for k in r["result"]["final_policy_kl"]]
        lines.append(f"{v:14s} | {sum(r['result']['test_at_least_4'] for r in runs):4d} of {5 * len(runs):<4d} | "
                     f"{sum(r['result']['train_at_least_4'] for r in runs):6d} of {4 * len(runs):<6d} | "
                     f"{min(kls):.1f}-{max(kls):.1f}")
    return "\n".join(lines)
