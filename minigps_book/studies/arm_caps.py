"""Chapter 11: what turns the bottle cap, the spin cost term or the turning start controller.

The arm recipe learns the cap with both: the paper's spin term in the cost (``learning.SPIN``) and,
our addition, a start controller whose wrist roll follows that spin (``arm_start_controller``);
``arm_tasks`` has those runs. Here, with ``arm_tasks``' own ``run`` (the same budget, test seeds,
records and transfer test to the second bottle), the two ablations on the same seeds 0-2:
``spin_term`` False, the turning start without the spin term; ``turning_start`` False, the spin
term with a start controller that holds the roll still (the recipe before 2026-12-25, with which
no cap was learned).
"""
from minigps_book.studies.arm_tasks import BUDGET, SEEDS, run  # noqa: F401  (the runs)

DESCRIPTION = "the bottle cap without the spin cost term, and without the turning start controller"
CHAPTER = "11_arm_tasks"
SOURCES = ("minigps", "minigps_worlds/learning.py", "minigps_worlds/arm_learning.py", "minigps_worlds/arm7",
           "minigps_book/studies/arm_tasks.py")
VARIANTS = ({"spin_term": False, "turning_start": True}, {"spin_term": True, "turning_start": False})


def specs(reduced=False):
    runs = [{"task": "bottle", **v, "seed": s} for v in VARIANTS for s in SEEDS]
    return runs[:1] if reduced else runs


def table(result):
    """Samples to 5/5 per variant and seed, the final rollout's roll turn and thread advance."""
    lines = ["variant | " + " | ".join(f"seed {s}" for s in SEEDS)]
    for v in VARIANTS:
        name = "no spin term, turning start" if v["turning_start"] else "spin term, holding start"
        cells = []
        for r in result.select(**v):
            x = r["result"]
            cells.append(f"{x['samples'] if x['solved'] else f'>{BUDGET}'} ({x['final']['advance_mm']:.1f} mm)")
        lines.append(f"{name} | " + " | ".join(cells))
    return "\n".join(lines)
