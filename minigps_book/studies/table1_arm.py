"""Chapter 12: the paper's Table I (Section VII-A) on the 7-DoF arm: the lego block on the fixed
base and the ring on the peg, learned with Gaussian target perturbations of 0, 1 and 2 cm and
tested at perturbation radii 0-3 cm, beside the kinematic baseline.

Training: ``minigps_worlds.learning.learn_arm`` (the one arm recipe) on
``arm_env(task, perturbation=k * CM)`` (``perturbation_mode="gaussian"``: a new fixture
displacement N(0, k^2) per axis at every training rollout, never shown to the controller), from
``np.random.default_rng(seed)``, stopped after the first iteration that brings the samples used
to ``BUDGET`` or more; the controller is the last one (no selection by test results).
Testing: the stochastic controller on ``arm_env(task, perturbation=rho * CM,
perturbation_mode="radius")``, ``TRIALS`` trials per radius, trial k at radius rho with
``trial_rng(rho, k)`` (the perturbation's direction, the lego's pushed corner, then the
controller's noise): the same trials for every row, so rows are compared on the same
perturbations. The paper's 5-trial cells are the first ``PAPER_TRIALS`` of them. ``WINDOW``
(finer than the table's ``RADII``) gives the success window.

Runs (``kind``):
- ``learned``: one training seed of one row (task, train_cm, seed 0-2): the window, each trial's
  verdict and final error, the training curve; the same controller at the window's edge
  (``EDGE``) with its noise scaled by ``NOISE_SCALES`` (0: its mean; experiment: does the
  controller's own noise widen the window?); on the ring also tested on a ring of friction
  ``LOW_FRICTION`` (experiment: is the window set by contact mechanics?);
- ``baseline``: ``KinematicBaseline`` (a straight path from 5 cm above the nominal target) over
  the window;
- ``capture``: the baseline at frictions ``CAPTURE_FRICTIONS[task]`` over offsets
  ``CAPTURE_OFFSETS[task]`` (the friction-cone prediction of the window's edge, ``lead_in_capture``;
  chapter 12's exercise);
- ``longer``: a row trained with ``LONGER_BUDGET`` samples (experiment: is a row limited by the
  training budget?).
"""
import time

import numpy as np

from minigps.trajopt import TrainingError
from minigps_worlds.arm7 import CM, KinematicBaseline, rollout
from minigps_worlds.learning import arm_env, learn_arm

DESCRIPTION = "Table I on the arm: lego and ring, trained with 0/1/2 cm, tested at 0-3 cm, 20 trials, 3 seeds"
CHAPTER = "12_robustness"
SOURCES = ("minigps", "minigps_worlds/learning.py", "minigps_worlds/arm_learning.py", "minigps_worlds/arm7")
TASKS = ("lego", "ring")
TRAIN_CM = (0, 1, 2)
SEEDS = (0, 1, 2)
RADII = (0, 1, 2, 3)                              # cm: Table I's test radii
WINDOW = {"lego": (0, 0.1, 0.25, 1, 2, 3), "ring": (0, 0.25, 0.5, 0.75, 1, 2, 3)}  # cm (contain RADII)
TRIALS = 20
PAPER_TRIALS = 5
BUDGET = 40            # samples per training run (the run ends at the first iteration reaching it)
LONGER_BUDGET = 80
LONGER = (("lego", 2), ("ring", 2))  # the rows trained again with LONGER_BUDGET (seed 0)
LOW_FRICTION = 0.3
LOW_FRICTION_RADII = (0.75, 1)  # cm
EDGE = {"lego": (0.1, 0.25), "ring": (0.5, 0.75)}   # cm: radii where the windows end (seed 0 only)
NOISE_SCALES = (0, 2)  # the controller's noise standard deviation times these (1: section 4's rows)
CAPTURE_FRICTIONS = {"ring": (1.0, 0.5, 0.3, 0.1), "lego": (0.3, 0.1)}   # ring's is 1.0, lego's 0.3
CAPTURE_OFFSETS = {"ring": (0, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0), "lego": (0, 0.1, 0.15, 0.2, 0.3, 0.4)}  # cm
CAPTURE_TRIALS = 10
TEST_KEY = 12          # the first word of every test trial's seed (training uses default_rng(seed))

# Table I of the paper (../shared/paper/robotgps.tex, table "tbl:var"): successes of 5 trials at
# test perturbations 0, 1, 2, 3 cm; tests/test_table1_arm.py compares it with the tex file.
PAPER = {
    "lego": {0: (5, 5, 3, 2), 1: (5, 5, 3, 2), 2: (5, 5, 5, 3), "baseline": (5, 0, 0, 0)},
    "ring": {0: (5, 5, 0, 0), 1: (5, 5, 3, 0), 2: (5, 5, 3, 0), "baseline": (5, 3, 0, 0)},
}


def trial_rng(rho, k):
    """The generator of test trial k at radius rho (cm): direction, corner, then controller noise."""
    return np.random.default_rng([TEST_KEY, int(round(100 * rho)), int(k)])


def key(rho):
    """The result key of radius rho (cm): '1 cm', '0.25 cm'."""
    return f"{rho:g} cm"


def specs(reduced=False):
    if reduced:  # one training run, what the chapter's live rows are checked against
        return [{"kind": "learned", "task": "ring", "train_cm": 0, "seed": 0}]
    out = [{"kind": "learned", "task": t, "train_cm": k, "seed": s} for t in TASKS for k in TRAIN_CM for s in SEEDS]
    out += [{"kind": "baseline", "task": t, "seed": 0} for t in TASKS]
    out += [{"kind": "capture", "task": t, "friction": mu, "seed": 0} for t in TASKS for mu in CAPTURE_FRICTIONS[t]]
    out += [{"kind": "longer", "task": t, "train_cm": k, "seed": 0} for t, k in LONGER]
    return out


def train(task, train_cm, seed, budget=BUDGET, beta=None):
    """Learn one row's controller; returns (controller, info) with the curve and the samples used.
    beta: the start controller's noise (rad, ``learn_arm``'s; None: the recipe's ``ARM_NOISE``)."""
    env = arm_env(task, perturbation=train_cm * CM)
    curve, last = [], [None]

    def callback(iteration, result):
        used = int(result.history.samples_used()[-1])
        curve.append([used, round(1000 * float(result.history.rows[-1].final_distance), 1)])
        last[0] = result.controllers[0]
        return used >= budget

    error = None
    try:
        learn_arm(env, np.random.default_rng(seed), callback=callback, iterations=10 * budget, beta=beta)
    except TrainingError as err:  # recorded: the last controller is tested as it is
        error = str(err)
    if last[0] is None:
        raise RuntimeError(f"{task}, trained with {train_cm} cm, seed {seed}: no iteration finished ({error})")
    return last[0], {"samples": curve[-1][0], "curve": curve, "error": error}


def test(task, policy, radii, trials=TRIALS, scene_options=None):
    """Test ``policy`` (a controller, or a function of the test env returning one) at each radius.

    Returns {key(rho): {"successes": int, "verdicts": "1101..." (trial order), "error_mm": [final
    distance of the worst point to its real target per trial, mm]}}.
    """
    out = {}
    for rho in radii:
        env = arm_env(task, perturbation=rho * CM, perturbation_mode="radius", scene_options=scene_options)
        p = policy(env) if callable(policy) else policy
        verdicts, errors = [], []
        for k in range(trials):
            r = rollout(env, p, 0, trial_rng(rho, k))
            verdicts.append("1" if r["success"] else "0")
            errors.append(round(1000 * float(np.linalg.norm(r["error"], axis=1).max()), 1))
        out[key(rho)] = {"successes": verdicts.count("1"), "verdicts": "".join(verdicts), "error_mm": errors}
    return out


def baseline(env):
    return KinematicBaseline(env, 0)


class _Mean:
    """A linear-Gaussian controller's mean action K_t x + k_t (no noise)."""

    def __init__(self, controller):
        self.controller = controller

    def act(self, t, x):
        return self.controller.mean(t, x)


def noise_scaled(controller, scale):
    """The controller with its noise's standard deviation times ``scale`` (0: its mean), drawing
    the same standard normals as the controller itself (so scale 1 is the controller)."""
    if scale == 0:
        return _Mean(controller)
    return type(controller)(controller.K, controller.k, controller.C * float(scale) ** 2)


def _flat(window, suffix=""):
    """The counts as top-level keys (what assert_within compares): '1 cm' (of TRIALS), '1 cm (5)'."""
    flat = {}
    for k, cell in window.items():
        flat[k + suffix] = cell["successes"]
        flat[k + suffix + f" ({PAPER_TRIALS})"] = cell["verdicts"][:PAPER_TRIALS].count("1")
    return flat


def run(spec):
    t0, c0 = time.perf_counter(), time.process_time()
    kind, task = spec["kind"], spec["task"]
    out = {}
    if kind in ("learned", "longer"):
        policy, info = train(task, spec["train_cm"], spec["seed"], BUDGET if kind == "learned" else LONGER_BUDGET)
        out.update(info, train_cpu_s=round(time.process_time() - c0, 1))
        out["window"] = test(task, policy, WINDOW[task] if kind == "learned" else RADII)
        if kind == "learned" and spec["seed"] == 0:
            for s in NOISE_SCALES:
                out[f"noise x{s:g}"] = test(task, noise_scaled(policy, s), EDGE[task])
                out.update(_flat(out[f"noise x{s:g}"], f" noise x{s:g}"))
        if kind == "learned" and task == "ring":
            out["low_friction"] = test(task, policy, LOW_FRICTION_RADII, scene_options={"friction": LOW_FRICTION})
            out.update(_flat(out["low_friction"], " at low friction"))
    elif kind == "baseline":
        out["window"] = test(task, baseline, WINDOW[task])
    elif kind == "capture":
        out["window"] = test(task, baseline, CAPTURE_OFFSETS[task], CAPTURE_TRIALS, {"friction": spec["friction"]})
    else:
        raise ValueError(f"unknown kind {kind!r}")
    out.update(_flat(out["window"]))
    out["wall_s"], out["cpu_s"] = round(time.perf_counter() - t0, 1), round(time.process_time() - c0, 1)
    return out


# ---- reading the stored study ------------------------------------------------------------------

def rows(task):
    """Table I's row labels of a task: 0, 1, 2 (training perturbation, cm) and 'baseline'."""
    return list(TRAIN_CM) + ["baseline"]


def _runs(result, task, row, kind=None):
    if row == "baseline":
        return result.select(kind="baseline", task=task)
    return result.select(kind=kind or "learned", task=task, train_cm=row)


def counts(result, task, row, radius, trials=None, kind=None, suffix=""):
    """(successes, trials) of one cell summed over the stored seeds; trials=5: the first 5 of each."""
    runs = _runs(result, task, row, kind)
    if not runs:
        raise KeyError(f"no stored {kind or 'learned'} run of {task}, row {row}")
    name = key(radius) + suffix + ("" if trials is None else f" ({trials})")
    n = TRIALS if trials is None else trials
    return sum(r["result"][name] for r in runs), n * len(runs)


def per_seed(result, task, row, radius, trials=None):
    """Each stored training seed's successes in one cell (seed order)."""
    name = key(radius) + ("" if trials is None else f" ({trials})")
    return [r["result"][name] for r in sorted(_runs(result, task, row), key=lambda r: r["spec"]["seed"])]


def label(row):
    return "kinematic baseline" if row == "baseline" else f"{row} cm"


def paper_layout(cells, title="ours"):
    """Table I's layout: cells[task][row] = 4 strings (test radii 0-3 cm), the paper's beside."""
    lines = []
    for task in TASKS:
        name = {"lego": "lego block", "ring": "ring on peg"}[task]
        w = max(len(c) for row in cells[task].values() for c in row) + 2
        lines.append(f"{name}: test perturbation; {title} | the paper's Table I")
        lines.append(f"{'training perturbation':22s}|" + "".join(key(r).rjust(w) for r in RADII)
                     + " | " + " ".join(f"{key(r):>4s}" for r in RADII))
        for row in rows(task):
            lines.append(f"{label(row):22s}|" + "".join(c.rjust(w) for c in cells[task][row]) + " | "
                         + " ".join(f"{p}/5".rjust(4) for p in PAPER[task][row]))
        lines.append("")
    return "\n".join(lines).rstrip()


def table(result, trials=None):
    """Table I from the stored study beside the paper's. trials=None: all 20 trials of every seed
    with its 95 % Wilson interval (learned rows: 3 seeds x 20 = 60 trials); trials=5: seed 0's
    first 5 trials (the paper's table); then each seed's own score."""
    from minigps_book.intervals import rate
    if trials == PAPER_TRIALS:
        cells = {t: {row: [f"{counts_seed0(result, t, row, rho)}/5" for rho in RADII] for row in rows(t)}
                 for t in TASKS}
        return paper_layout(cells, "ours, seed 0, first 5 trials")
    cells = {t: {row: [rate(*counts(result, t, row, rho)) for rho in RADII] for row in rows(t)} for t in TASKS}
    return paper_layout(cells, "ours, all seeds x 20 trials")


def counts_seed0(result, task, row, radius):
    runs = [r for r in _runs(result, task, row) if r["spec"]["seed"] == 0]
    return runs[0]["result"][key(radius) + f" ({PAPER_TRIALS})"]


def spread(result):
    """The spread from training: each seed's successes of 20 per cell, and its samples used."""
    lines = [f"{'task':5s} {'trained':8s}" + "".join(f"{key(r):>14s}" for r in RADII) + "   samples used"]
    for task in TASKS:
        for k in TRAIN_CM:
            runs = sorted(_runs(result, task, k), key=lambda r: r["spec"]["seed"])
            lines.append(f"{task:5s} {k} cm    " + "".join(
                " ".join(f"{r['result'][key(rho)]:2d}" for r in runs).rjust(14) for rho in RADII)
                + "   " + " ".join(str(r["result"]["samples"]) for r in runs))
    return "\n".join(lines)


def plot(result, axes):
    """The success window: success rate against the test radius, every row (pooled seeds, 95 %
    Wilson band) and the baseline, the paper's 5-trial cells as crosses. axes: two (lego, ring)."""
    from minigps_book.intervals import wilson
    axes = np.atleast_1d(axes)
    for ax, task in zip(axes, TASKS):
        for j, row in enumerate(rows(task)):
            c = [counts(result, task, row, rho) for rho in WINDOW[task]]
            p = np.array([s / n for s, n in c])
            lo, hi = np.array([wilson(s, n) for s, n in c]).T
            color = "k" if row == "baseline" else f"C{j}"
            ax.plot(WINDOW[task], p, "o-", ms=3, color=color, label=f"ours: {label(row)}")
            ax.fill_between(WINDOW[task], lo, hi, color=color, alpha=0.12)
            ax.plot(RADII, np.array(PAPER[task][row]) / 5, "x", ms=7, mew=2, color=color, alpha=0.6)
        ax.set(title=f"{task}: success window (x: paper, 5 trials)", xlabel="test perturbation radius (cm)",
               ylabel="success rate", xticks=RADII, ylim=(-0.05, 1.05))
        ax.legend(fontsize=7)


def capture_edges(result, task):
    """Per friction: the largest stored offset (cm) with at least half the capture trials seated."""
    out = {}
    for r in result.select(kind="capture", task=task):
        ok = [rho for rho in CAPTURE_OFFSETS[task] if 2 * r["result"][key(rho)] >= CAPTURE_TRIALS]
        out[r["spec"]["friction"]] = max(ok) if ok else None
    return out


def lead_in_capture(radius, height, clearance, friction):
    """The largest offset d (m) at which a part pushed straight down onto an ellipsoidal lead-in
    (horizontal semi-axis ``radius``, height ``height``) still slides into place: a quasi-static
    friction-cone argument (chapter 12's exercise is the ring's case, a hemisphere).

    The mating edge (``clearance`` outside the lead-in when centred) lands at horizontal distance
    rho = radius + clearance - d from the lead-in's axis, where the surface's slope is
    tan(theta) = (height / radius) u / sqrt(1 - u^2), u = rho / radius. A vertical push slides it
    on when the push lies outside the friction cone, tan(theta) > friction, i.e.
    u > g / sqrt(1 + g^2) with g = friction radius / height: d < radius + clearance - radius g / sqrt(1 + g^2).
    The ring on the peg: radius = height = the peg's radius; the lego: a stud's cap (the skirt's
    wall lands on it).
    """
    from minigps import validate
    a = validate.positive("radius", radius)
    b = validate.positive("height", height)
    c = validate.positive("clearance", clearance, allow_zero=True)
    g = validate.positive("friction", friction, allow_zero=True) * a / b
    return a + c - a * g / np.sqrt(1.0 + g * g)


def capture_offset(peg_radius, clearance, friction):
    """The ring's capture offset (m): the bore (radius peg_radius + clearance) lowered straight down
    onto the peg's hemispherical top slides on while d < r - R friction / sqrt(1 + friction^2)
    (``lead_in_capture`` with a hemisphere); at d <= clearance there is no contact at all."""
    from minigps import validate
    R = validate.positive("peg_radius", peg_radius)
    return lead_in_capture(R, R, clearance, friction)


# ---- the departures' experiments, read from the stored study -------------------------------------

def comparisons(result):
    """Training with 1 or 2 cm against training with 0 cm (and 2 against 1), every task and radius
    inside the learned window, pooled over seeds: both rates with their 95 % intervals and whether
    they are distinguishable (the intervals do not overlap)."""
    from minigps_book.intervals import distinguishable, rate
    lines = []
    for task in TASKS:
        for rho in WINDOW[task]:
            c = {k: counts(result, task, k, rho) for k in TRAIN_CM}
            if all(s == 0 for s, _ in c.values()) or rho == 0 and all(s == n for s, n in c.values()):
                continue
            for a, b in ((1, 0), (2, 0), (2, 1)):
                verdict = "distinguishable" if distinguishable(*c[a], *c[b]) else "not distinguishable"
                lines.append(f"{task} at {key(rho)}: trained {a} cm {rate(*c[a])} vs {b} cm {rate(*c[b])}: {verdict}")
    return "\n".join(lines)


def friction_rows(result):
    """The ring's learned controllers on the scene's ring (friction 1.0) and on a ring of
    LOW_FRICTION, per training row, pooled over seeds."""
    from minigps_book.intervals import rate
    radii = LOW_FRICTION_RADII
    lines = [f"{'ring, trained':14s}" + "".join(f"{key(r) + ' (mu 1.0 / ' + f'{LOW_FRICTION:g})':>40s}" for r in radii)]
    for k in TRAIN_CM:
        lines.append(f"{k} cm{'':10s}" + "".join(
            f"{rate(*counts(result, 'ring', k, r)) + ' / ' + rate(*counts(result, 'ring', k, r, suffix=' at low friction'))}".rjust(40)
            for r in radii))
    return "\n".join(lines)


def _seed0(result, task, row, kind="learned"):
    return [x for x in _runs(result, task, row, kind) if x["spec"]["seed"] == 0][0]["result"]


def budget_rows(result):
    """Seed 0's rows trained with BUDGET and with LONGER_BUDGET samples, 20 trials per cell."""
    from minigps_book.intervals import rate
    lines = [f"{'row (seed 0)':24s}" + "".join(f"{key(r):>19s}" for r in RADII) + "   samples"]
    for task, k in LONGER:
        for kind in ("learned", "longer"):
            r = _seed0(result, task, k, kind)
            lines.append(f"{task} {k} cm, {'budget' if kind == 'learned' else 'longer'} {'':7s}"
                         + "".join(rate(r[key(rho)], TRIALS).rjust(19) for rho in RADII) + f"   {r['samples']}")
    return "\n".join(lines)


def noise_rows(result):
    """Seed 0's learned controllers at the window's edge with their noise scaled by 0 (the mean),
    1 (as learned: the window) and 2, 20 trials per cell."""
    from minigps_book.intervals import rate
    lines = []
    for task in TASKS:
        lines.append(f"{task} (seed 0), noise x  " + "".join(f"{'0 / 1 / 2 at ' + key(r):>57s}" for r in EDGE[task]))
        for k in TRAIN_CM:
            r = _seed0(result, task, k)
            cells = [rate(r[key(rho) + suffix], TRIALS) for rho in EDGE[task] for suffix in (" noise x0", "", " noise x2")]
            lines.append(f"  trained {k} cm{'':7s}" + "".join(c.rjust(19) for c in cells))
    return "\n".join(lines)
