"""Chapter 15, part 3: a policy that does not see the target (the paper's Discussion) on the 2D peg,
from ONE start pose shared by every target, so that only contact can tell the targets apart.

GPS as chapter 09 (4 training corners, 10 iterations, a network policy) on regions of half-width
0.5, 1, 2 and 3 cm in x (half as much in y), every rollout starting from one pose 9 cm straight
above the region's centre (``START``: the same joint angles whatever the target; symmetric about
the region, so that no target is favoured, unlike chapter 09's shared start 2 cm to the left); the controllers know their target; the policy sees the state ("sees") or the
state without p - p* ("blind": joint angles and velocities, the points' velocities, the previous
torque). "controllers": trajectory optimisation alone (``learning.learn``, the same 10 iterations,
no policy), to tell whether the controllers themselves reach the corners from the shared start.
Test: 20 stochastic rollouts at each of the 5 positions inside the region (and the 4 corners).
Each GPS run also records the tip's path under the policy's mean action at the 5 inside positions
(``tip_paths``): with a shared start the blind policy's paths can split only after contact.
Seeds 0-2. The per-target-start contrast (chapter 09's layout) is the study ``beyond_blind_own``.
"""
from dataclasses import replace

import numpy as np

from minigps import gps, mlp
from minigps_worlds import PegInSlot, rollout, successes, task_cost
from minigps_worlds.learning import RECIPE, learn, start_controller

from minigps_book import ch15
from minigps_book.intervals import rate, wilson
from minigps_book.studies import SOURCES_2D
from minigps_book.studies._gps2d import (CENTRE, CM, CORNERS, INSIDE, ITERATIONS, SETTINGS, TEST, TRAIN, TRIALS,
                                         MeanAction, summarise)

DESCRIPTION = "2D peg GPS from one shared start pose: a policy blind to the target vs one that sees it"
CHAPTER = "15_beyond"
SOURCES = SOURCES_2D + ("minigps_book/ch15.py", "minigps_book/studies/_gps2d.py")
SEEDS = range(3)
SPREADS = (0.5, 1.0, 2.0, 3.0)
START = CENTRE + np.array([0.0, 9.0]) * CM   # m: the tip's start, shared by every target
POLICIES = ("sees", "blind")
SPLIT = 1e-3   # m: two tip paths have split once they are more than 1 mm apart
REDUCED = {"spread_cm": 1.0, "policy": "blind", "seed": 0}


def specs(reduced=False):
    if reduced:
        return [dict(REDUCED)]
    return [{"spread_cm": h, "policy": p, "seed": s} for h in SPREADS for p in POLICIES + ("controllers",)
            for s in SEEDS]


def shared_environment(spread_cm):
    """Chapter 09's peg world (4 corners, then 5 inside positions) on a region ``spread_cm`` half wide
    in x (half as much in y), every target's rollout starting with the tip at ``START``."""
    half = np.array([spread_cm, spread_cm / 2]) * CM
    targets = [CENTRE + half * s for s in CORNERS] + [CENTRE + half * s for s in INSIDE]
    return PegInSlot(targets=targets, start_position=START)


def tip_paths(env, policy, conditions=TEST):
    """The tip's path under ``policy``'s mean action (deterministic) at each condition: dict(paths:
    (C, T, 2) cm rounded to 0.01, targets (C, 2) cm, first_contact: the first step with a contact
    between peg and fixture per condition (None: none), split: the first step at which two paths are
    more than SPLIT apart (None: never), final_slope: least-squares slope of the final tip x on the
    target x (1: the end point follows the target, 0: it ignores it), success per condition)."""
    mean, tips, contact, ok = MeanAction(policy), [], [], []
    for c in conditions:
        r = rollout(env, mean, c, np.random.default_rng(0), frames=True)
        tips.append([f.points[:2].mean(axis=0) for f in r["frames"]])   # the tip: between its two corners
        hits = [f.t for f in r["frames"] if len(f.contacts)]
        contact.append(int(hits[0]) if hits else None)
        ok.append(bool(r["success"]))
    tips = np.array(tips)
    apart = np.max(np.linalg.norm(tips[:, None] - tips[None], axis=-1), axis=(0, 1))
    split = np.flatnonzero(apart > SPLIT)
    targets = np.array([env.conditions[c] for c in conditions])
    dx = targets[:, 0] - targets[:, 0].mean()
    slope = float(dx @ (tips[:, -1, 0] - tips[:, -1, 0].mean()) / (dx @ dx))
    return {"paths": np.round(100 * tips, 2).tolist(), "targets": np.round(100 * targets, 2).tolist(),
            "first_contact": contact, "split": int(split[0]) if len(split) else None,
            "final_slope": round(slope, 3), "success": ok}


def gps_run(env, seed, observe=None):
    """Chapter 09's GPS run (as ``_beyond.gps_2d``) on ``env``; returns the ``Result``. observe: the
    policy's input o(X), states (n, dX) -> inputs (n, dO), e.g. ``ch15.blind(env)`` (None: the full
    state); dO is read from o of one state (zeros), so any such function will do."""
    rng = np.random.default_rng(seed)
    dO = env.dX if observe is None else np.asarray(observe(np.zeros((1, env.dX)))).shape[1]
    net = gps.NetworkPolicy(mlp.init(dO, env.dU, rng), iterations=1500)
    settings = replace(RECIPE, **{**SETTINGS, "iterations": ITERATIONS, "n_synthetic": 50})
    return ch15.gps_train(env, task_cost(env), [start_controller(env, c) for c in TRAIN], net, settings, rng,
                          conditions=TRAIN, observe=observe)


def run(spec):
    env = shared_environment(spec["spread_cm"])
    if spec["policy"] == "controllers":
        controllers, history = learn(env, np.random.default_rng(spec["seed"]), conditions=TRAIN, iterations=ITERATIONS)
        d = np.asarray(history.column("final_distance")).reshape(ITERATIONS, len(TRAIN))
        ok = [successes(env, k, c, TRIALS) for k, c in zip(controllers, TRAIN)]
        return {"train_successes_all": ok, "train_success_total": int(sum(ok)), "trials": len(TRIALS),
                "final_distance_cm": np.round(100 * d[-1], 2).tolist()}
    result = gps_run(env, spec["seed"], ch15.blind(env) if spec["policy"] == "blind" else None)
    out = summarise(env, result, ITERATIONS)
    out["test_success_total"] = int(sum(out["test_successes_all"]))
    out["train_success_total"] = int(sum(out["train_successes_all"]))
    d = np.asarray(result.history.column("final_distance")).reshape(ITERATIONS, len(TRAIN))
    out["controller_final_distance_cm"] = np.round(100 * d[-1], 2).tolist()
    out["tips"] = tip_paths(env, result.policy)
    return out


def pooled(result, policy, spread, key="test", **spec):
    """(successes, trials) over the seeds."""
    runs = [r["result"] for r in result.select(policy=policy, spread_cm=spread, **spec)]
    k = sum(r[f"{key}_success_total"] for r in runs)
    n = sum(r["trials"] * len(r[f"{key}_successes_all"]) for r in runs)
    return k, n


def table(result):
    lines = ["half-width | seed | sees: test (of 100) | blind: test (of 100) | controllers alone: corners (of 80)"]
    for h in SPREADS:
        for s in SEEDS:
            row = [pooled(result, p, h, seed=s) for p in POLICIES]
            c = pooled(result, "controllers", h, key="train", seed=s)
            lines.append(f"{h:7g} cm | {s:4d} | {row[0][0]:19d} | {row[1][0]:20d} | {c[0]:3d}")
        lines.append(f"{h:7g} cm | all  | " + " | ".join(f"{rate(*pooled(result, p, h)):>19s}" for p in POLICIES)
                     + f" | {rate(*pooled(result, 'controllers', h, key='train'))}")
    return "\n".join(lines)


def spreads_of(result):
    return sorted({r["spec"]["spread_cm"] for r in result.runs})


def plot(result, ax, contrast=None):
    """Pooled test success against the spread, sees vs blind, shared start (and, given the stored
    ``beyond_blind_own``, the per-target-start runs dashed)."""
    own = spreads_of(contrast) if contrast is not None else []
    for j, p in enumerate(POLICIES):
        for res, spreads, style, where in ((result, spreads_of(result), "-", "shared start"),
                                           (contrast, own, "--", "own start")):
            if res is None or not spreads:
                continue
            k_n = [pooled(res, p, h) for h in spreads]
            y = np.array([k / n for k, n in k_n])
            lo_hi = np.array([wilson(k, n) for k, n in k_n])
            x = np.array(spreads) * (1 + 0.03 * (2 * j - 1))
            err = np.maximum([y - lo_hi[:, 0], lo_hi[:, 1] - y], 0.0)   # >= 0 where k = n rounds the bound below 1
            ax.errorbar(x, y, yerr=err, marker="o", capsize=3, color=f"C{j}",
                        linestyle=style, label=f"policy {'sees' if p == 'sees' else 'blind to'} the target, {where}")
    ticks = sorted(set(spreads_of(result)) | set(own))
    ax.set(xscale="log", xticks=ticks, xticklabels=[f"{h:g}" for h in ticks], ylim=(-0.05, 1.05),
           xlabel="region half-width in x (cm)", ylabel="test success rate (95 % interval)", title="2D peg region")
    ax.minorticks_off()
    ax.legend(fontsize=8)
