"""Chapter 13: the paper's one start pose for every condition (Section VII-B), tried first.

The same runs as ``gps_arm`` (``_gps_arm.run``: GPS and trajectory optimization alone on the 4
training corners, the GPS policy tested with 20 trials at all 9 positions) but every condition
starts from one pose, the tool ``arm_policy.START_ABOVE`` above the centre's inserted pose
(``task_env(shared_start=True)``), instead of 8 cm above its own target. The lego block, seed 0 (the ring from above its centre is chapter 11's failure mode: side approaches
slide down beside the peg). As in ``gps_arm``, the lego's training resets perturb the start joint
angles as a test trial does (``arm_policy.training_env``).
"""
from minigps_book.studies._gps_arm import run  # noqa: F401  (the runs)

DESCRIPTION = "GPS and trajectory optimization on the arm from one shared start pose"
CHAPTER = "13_arm_policies"
SOURCES = ("minigps", "minigps_worlds/learning.py", "minigps_worlds/arm_learning.py", "minigps_worlds/arm7", "minigps_worlds/arm_policy.py")


def specs(reduced=False):
    runs = [{"task": "lego", "method": m, "perturbation_cm": 0.0, "start": "shared", "seed": 0}
            for m in ("gps", "trajopt")]
    return runs[:1] if reduced else runs


def table(result):
    lines = ["task | method | samples until all 4 within 0.5 cm | final mean distances (cm) | successes of 20 per position"]
    for r in result.runs:
        s, x = r["spec"], r["result"]
        within = "never" if x["samples_until_within"] is None else str(x["samples_until_within"])
        d = " ".join(f"{100 * v:.1f}" for v in x["distance"][-1])
        ok = " ".join(f"{sum(v):2d}" for v in x["stochastic"].values())
        lines.append(f"{s['task']} | {s['method']} | {within} | {d} | {ok}")
    return "\n".join(lines)
