"""Chapter 13: guided policy search on the arm (Section VII-B): Table II and Fig. "gpsresults".

Every run uses ``minigps_worlds.arm_policy`` (public API only): the 9 fixture positions of a task
(4 training corners, 5 test positions inside), the arm recipe's cost, start controllers and
settings with GPS's knobs, the paper's 2 x 40 soft-rectifier network. Methods:

- ``gps``: Algorithm 1 on the training corners, then ``arm_policy.evaluate``: 20 seeded trials per
  position (policy noise and a start perturbation of 0.005 rad per joint) for the stochastic policy
  and for its mean action, final distances, the mean action's distance to the nearest training
  target, and the input sensitivity; per iteration the controllers' mean final distances and the
  total samples (Fig. "gpsresults"); process time of the network's training against the rest.
  ``perturbation_cm`` > 0: the fixture (the peg) is displaced at every training reset by a
  Gaussian of that std per axis (the paper's remedy on the ring), hidden from the state as in chapter
  12; ``gps_visible_peg``: the same with the displacement shown in the state's point errors
  (``arm_policy.VisiblePeg``), as the paper's robot knew where it had moved the peg. The test is unperturbed.
- ``trajopt``: trajectory optimization alone on the same corners and settings (the comparison of
  Fig. "gpsresults"); each controller tested at its own corner with the same 20 trials.
- ``centre`` (lego): one linear-Gaussian controller learned at the centre (condition 4) by
  trajectory optimization, tested at all 9 positions: it fails at the corners (the region needs a policy).
- ``short`` (lego): a 10-iteration GPS run tested with the first 5 trials at the test positions,
  seeds 0 and 1 (the chapter runs seed 0 live and asserts it against these).
Seeds 0, 1, 2 for GPS and trajectory optimization alone (each GPS run is about a minute of CPU,
its test another 25 s): the 20 trials per position measure one policy, the seeds the spread from
training; ``centre`` uses seed 0. A GPS run whose iteration fails (``trajopt.TrainingError``) is
tested on the iterations before it and says so in ``stopped``.
Start: one per target (``shared_start`` False; chapter 11's recipe start, 8 cm above each
target): the shared start of the paper is ``gps_arm_start``. Training resets: ``arm_policy.run_gps``
and ``run_trajopt`` learn on ``arm_policy.training_env``: every training reset perturbs the start
joint angles as a test trial does (``TRAIN_START_NOISE``, both tasks). For the comparison, seeds
0-2: ``gps_fixed_start``, GPS from the deterministic start (the set-up before that choice).
"""
import numpy as np

from minigps_worlds import arm_policy as ap
from minigps_book.studies._gps_arm import SHORT_ITERATIONS, run  # noqa: F401  (the runs)

DESCRIPTION = "GPS on the arm: Table II (20 trials per position), learning curves against trajectory optimization"
CHAPTER = "13_arm_policies"
SEEDS = (0, 1, 2)  # GPS and trajectory optimization alone; arm_policy's GPS knobs were chosen on seeds 0, 1, 10, 11
SOURCES = ("minigps", "minigps_worlds/learning.py", "minigps_worlds/arm_learning.py", "minigps_worlds/arm7", "minigps_worlds/arm_policy.py")


def specs(reduced=False):
    short = [{"task": "lego", "method": "short", "perturbation_cm": 0.0, "seed": s} for s in (0, 1)]
    if reduced:
        return short[:1]
    runs = [{"task": t, "method": "gps", "perturbation_cm": p, "seed": s}
            for t, p in (("lego", 0.0), ("ring", 0.0), ("ring", 1.0)) for s in SEEDS]
    runs += [{"task": t, "method": m, "perturbation_cm": 0.0, "seed": s}
             for t, m in (("lego", "gps_fixed_start"), ("ring", "gps_fixed_start")) for s in SEEDS]
    runs += [{"task": "ring", "method": "gps_visible_peg", "perturbation_cm": 1.0, "seed": s} for s in SEEDS]
    runs += [{"task": t, "method": "trajopt", "perturbation_cm": 0.0, "seed": s} for t in ("lego", "ring") for s in SEEDS]
    runs += [{"task": "lego", "method": "centre", "perturbation_cm": 0.0, "seed": 0}]
    return runs + short


def table(result):
    """Table II (20 trials per position; the first 5 in brackets) per task, seed and training noise."""
    lines = [f"{'run':34s} | training #1-#4 (of 20, first 5) | test #1-#5 (of 20, first 5)"]
    for r in result.runs:
        s, x = r["spec"], r["result"]
        if s["method"] not in ("gps",):
            continue
        for kind in ("stochastic", "mean"):
            cells = [f"{sum(x[kind][str(c)]):2d} ({sum(x[kind][str(c)][:5])})" for c in ap.TRAIN + ap.TEST]
            name = f"{s['task']} seed {s['seed']} noise {s['perturbation_cm']:g} cm {kind}"
            lines.append(f"{name:34s} | {' '.join(cells[:4])} | {' '.join(cells[4:])}")
    return "\n".join(lines)


def plot(result, ax):
    """Fig. "gpsresults": the controllers' mean final distance against total samples, GPS and
    trajectory optimization alone, seed 0 (noise 1 cm for the ring's GPS when stored)."""
    for j, task in enumerate(("lego", "ring")):
        for method, style in (("gps", "-"), ("trajopt", "--")):
            runs = [r for r in result.select(task=task, method=method, seed=0)]
            if method == "gps":
                runs = sorted(runs, key=lambda r: -r["spec"]["perturbation_cm"])[:1]
            for r in runs:
                x = r["result"]
                ax.semilogy(x["samples"], 100 * np.mean(x["distance"], axis=1), style, marker="o", ms=3,
                            color=f"C{j}", label=f"{task}: {'GPS' if method == 'gps' else 'trajectory optimization'}")
    ax.axhline(0.5, color="k", ls=":", lw=1)
    ax.set(xlabel="total samples (4 training trajectories)", ylabel="mean final distance (cm)")
    ax.legend(fontsize=8)
