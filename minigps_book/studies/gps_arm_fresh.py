"""Chapter 13: the perturbed training start checked on five fresh seeds, lego and ring.

``arm_policy.TRAIN_START_NOISE`` (the training resets perturb the start joint angles as a test
trial does) was chosen looking at the declared seeds 0-2 of ``gps_arm``, for the lego first, for
the ring after the library handled diverging marginals. This study runs the same comparison on
seeds 10-14, which played no part in either choice: each task's GPS run with the perturbed
training start ("gps") and from the deterministic start ("gps_fixed_start"), each
tested as in ``gps_arm`` (``_gps_arm.run``: 20 trials at all 9 positions, stochastic policy and
mean action).
"""
from minigps_book.studies._gps_arm import run  # noqa: F401  (the runs)

DESCRIPTION = "The perturbed training start against the deterministic one, lego and ring, on five fresh seeds"
CHAPTER = "13_arm_policies"
SEEDS = (10, 11, 12, 13, 14)
SOURCES = ("minigps", "minigps_worlds/learning.py", "minigps_worlds/arm_learning.py", "minigps_worlds/arm7", "minigps_worlds/arm_policy.py")


def specs(reduced=False):
    runs = [{"task": t, "method": m, "perturbation_cm": 0.0, "seed": s}
            for t in ("lego", "ring") for m in ("gps", "gps_fixed_start") for s in SEEDS]
    return runs[:1] if reduced else runs
