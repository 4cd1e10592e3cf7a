"""The one recipe with which minigps's learning loop learns every task of the 7-DoF arm (Part II).

Re-exported by ``minigps_worlds.learning`` (import it from either): it lives in its own file so
that tuning the arm does not change ``learning.py``, whose content the 2D stored studies hash.
Chapter 11 uses it for the paper's seven tasks, chapters 12-15 for their studies.
"""
from dataclasses import replace

import numpy as np

from minigps import cost as costs
from minigps import validate as _checks  # the public input checks shared with the algorithm
from minigps.trajopt import Settings, train

# ---- the 7-DoF arm (Part II, chapter 11) -------------------------------------------------------
# One recipe for every arm task (minigps_worlds.arm7): the Section VI cost, the inertia-scaled
# start controller of chapter 10 (arm7.recipe.start_controller, omega 6 rad/s, noise beta 0.025 rad)
# and the loop's settings with both adaptive rules of IV-C on (N from 3, in [3, 6]; epsilon from
# 200 nats, adapted in [0.1, 1000]). Task-specific terms only where the paper has them: the shoe
# tree's waypoints (arm7.tasks.SHOE_WAYPOINTS) and the caps' wrist spin (SPIN), which for the caps
# the start controller's wrist roll also follows (its PD reference turns at SPIN's rate from SPIN's
# start; see the fourth session below for why the cost term alone never turned a cap).
# Cost: the authors' code's w = 5, v = 0.05 (its l2 = 10, l1 = 0.1), alpha = 1e-5, not the paper's
# w = v = 1: on the lego block the log term's pull with v = 1 was measured to stall on the studs.
# Start: straight above the inserted pose, 8 cm (ARM_START; issue 11's rule: start poses at least
# 8 cm from the target; chapter 10's START_OFFSET comes in
# from the side, 9.1 cm away, and on the ring the learner's nearly straight first paths then hit
# the peg's side and slide down beside it, a local optimum of the distance cost).
# Tuning log (seeds >= 10 only, test rollouts seeds 7000+; samples to 5/5, x = not by 45):
#  first session (seeds 10, 11; lego and ring): w=v=1, side start: lego 42, x; with epsilon 100
#   or 300, or beta 0.02: every run x; w=5, v=0.05, side start: lego 39, 37, ring x, x; + epsilon
#   30 or N fixed at 5: lego x, x; w=20: lego 30, x; start (-1, 1, 8) cm: ring 29, x, lego 47, x;
#   start 8.5 cm above: ring 31, x, lego 40, x; + beta 0.03: ring 44, x. The shoe's waypoints as
#   single-step minigps.cost.waypoint terms: stalled 5.7 cm off on the toe box's roof; as
#   piecewise targets (arm_cost): 4/5 at 41.
#  second session (6 tasks lego, ring, lego_free, lego_held, airplane, shoe x seeds 10, 11 = 12
#   runs per setting; "solved" of 12, median with x counted as > 45):
#   previous recipe (epsilon 10 in [0.1, 1000], N 5 in [3, 10], beta 0.05, 8.5 cm): 4 of 12,
#     median x; every run spends 3 iterations (13-15 samples) in free space while epsilon
#     grows 10 -> 50 -> 250 (the rule's factor of 5 at most per iteration);
#   epsilon 100 (same bounds): 8 of 12, median 40; epsilon 300 in [0.1, 3000]: 2 of 12;
#     eps_min 5 instead of 0.1: identical runs (never reached); final weight 50: lego x, x;
#     + GMM prior strength 5 (and beta 0.03): 6 of 12;
#   epsilon 100 and N 3 in [2, 6]: 6 of 12 (the approach now 8 samples, but N = 2 fits badly);
#     + beta 0.03: 8 of 12, median 36; + epsilon 200: 7 of 12, median 31;
#   N 3 in [3, 6] (epsilon 100, beta 0.05): 7 of 12, median 34; + beta 0.03: 7 of 12, median 42;
#     + beta 0.03, start 6 cm: 10 of 12, median 30 (seeds 12, 13: 9 of 12); + start 5 cm: 9 of
#     12, median 30; final weight 30: the same runs as 10 (the last step's weight changes nothing
#     here);
#   N 3 in [3, 6], beta 0.02, start 6 cm: 12 of 12, median 30, 4 runs over 40 (seeds 12, 13:
#     11 of 12, median 28); beta 0.015: 10 of 12, median 34; N in [3, 4]: 12 of 12, median 30;
#   + epsilon 200 (this recipe at 6 cm): 11 of 12, median 22 (seeds 10-13: 22 of 24, median 24, every
#     solved run but one (ring, seed 13: 46) within 36; the airplane's seeds 11 and 12 x (seed
#     11 stalled ~4 cm off from its 4th iteration on)); + eps_max 2000: 7 of 8 run, median 32 (lego 32, 24, ring
#     40, 21 against 16, 20, 23, 21).
#     epsilon 300: lego 32, 26, lego_free x, x, ring 22, 24 (stopped there); start 5 cm: 10 of
#     12, median 28 (the ring 9, 6, but lego_free x, x).
#   The start distance is the largest single lever measured, but below 8 cm it breaks issue 11's
#   rule (start poses at least 8 cm from the target, for every scene), so the recipe starts at
#   8 cm: 8 of 12, median 40 (airplane x, 17, lego 34, 29, lego_free 38, 43, lego_held x, x, ring
#   28, x, shoe 46, 37); + epsilon 400: 9 of 12, median 41; + beta 0.03: lego 28, 13, ring x, x.
#  The caps (seeds 10, 11): the old bottle never screwed (x, x): a cap more than 0.5 mm off the
#   axis stopped on the neck's flat rim, and a fast one passed through the 1 mm collar below the
#   engaging height; with a rounded lip and a 4 mm collar (arm7.tasks.bottle) it engages in 5/5
#   tests but does not turn (final distance 5.5-7 mm, the thread's 4.5 mm not screwed) with the
#   spin weight 0.01, 0.1 or 1 (from 1 s), on this recipe and on beta 0.03: the wrist roll's start
#   noise (beta Kp, ~0.03 N m) puts a 3 rad/s spin against the PD's damping thousands of nats
#   away from the start controller, so the KL bound lets the spin grow only slowly (measured
#   peak roll speeds 0.1-1.6 rad/s after 9 iterations). Unsolved: the caps' samples are x.
#  third session (the 6 tasks x seeds 10-13 = 24 runs, budget 50; then validated on seeds 14-17):
#   the recipe then (torque weight 1e-2, beta 0.02): 16 of 24, median 46 (seeds 14-17: 15 of 24,
#   median 43.5); torque weight 1e-3: 19 of 24, median 37; 3e-4: 15 of 24, median 43.5;
#   1e-3 + v 0.2: 17 of 24, median 40; + epsilon 400: 21 of 24, median 36; + epsilon 1000: 17, 39.5;
#   + beta 0.03: 18 of 24, median 38.5; torque weight 1e-3 + beta 0.025 (this recipe): 21 of 24,
#   median 27, and on the held-out seeds 14-17 20 of 24, median 30 (41 of 48 against 31 of 48);
#   on seeds 10-17: + epsilon 300: 38 of 48, median 29.5; + N in [3, 4]: 37 of 48, median 27.5.
#   A lighter torque penalty lets the KL-bounded steps spend their nats on the approach rather
#   than on holding torques small; the slightly wider noise explores the last millimetres.
#  fourth session (the caps, seeds 10-17, test seeds 7000+; budget 50): the spin term alone never
#   turns a cap (seeds 10, 11: x, x, the cap engaged and 0.6-0.7 cm from its target): the start
#   controller's PD holds the wrist roll's angle with a torque noise of 0.037 N m, and turning the
#   roll 10 rad against that PD (Kp 1.5 N m/rad) is a change of the mean torque of hundreds of
#   noise deviations per step, which is likely why the KL-bounded steps did not get there (chapter
#   11's exercise 2 measures it: 2.8e6 nats, an update moving at most 1000). Without the roll's
#   angle hold (Kp 0 on it): x, x; without the hold and with 10 times the roll's noise: 46, 43. The roll's PD tracking
#   the spin the cost asks for (this recipe): 19, 22, 29, 15, 22, x, 43, 18 (7 of 8, median 22);
#   trained on bottle2 instead, seeds 10-13: 30, 44, 22, x. The other tasks' start is unchanged.
#  fifth session (the 7 tasks x seeds 10-17 = 56 runs, budget 50, test seeds 7000 + 10 seed + 0..4;
#   "solved" of 56, within 40, median with x counted as > 50): this recipe 44, 43, median 28;
#   the GMM prior's strength 0.3: 43, 40, 28.5; 1.5: 50, 43, 30; 2: 47, 43, 29; 3: 46, 39, 30 (the
#   ring 8 of 8 against this recipe's 4, but 5 of 8 at strength 2 and at 5: the seeds' spread);
#   5: 43, 40, 33.5; at most 8 clusters: 34, 26, 43; 20 points per cluster (more clusters): 38,
#   28, 40; a window of 10 trajectories: 45, 41, 27. None moves the median by more than the seeds'
#   spread (the targets of chapter 11, median 25 and every run within 40, are further): unchanged.
# minigps_book/studies/arm_tasks.py has the declared seeds 0-2 (never used above).

ARM_RECIPE = Settings(iterations=8, epsilon=200.0, n_samples=3, adaptive_epsilon=True, adaptive_samples=True,
                      n_min=3, n_max=6, eps_min=0.1, eps_max=1000.0)
ARM_COST = dict(final_weight=10.0, torque_weight=1e-3, velocity_weight=1e-3, w=5.0, v=0.05, alpha=1e-5)
ARM_NOISE = dict(omega=6.0, beta=0.025)
SPIN = dict(rate=3.1, weight=0.01, start=1.5)  # the caps: wrist roll at +3.1 rad/s (clockwise from above) from 1.5 s
ARM_START = np.array([0.0, 0.0, 0.08])  # m: the start tool position minus its inserted one (8 cm)


def arm_env(scene, **options):
    """``arm7.ArmEnv(scene, start_offset=ARM_START, **options)``: an arm task as the recipe learns it."""
    from .arm7 import ArmEnv
    return ArmEnv(scene, **{"start_offset": ARM_START, **options})


def arm_cost(env, final_weight=None, torque_weight=None, velocity_weight=None, w=None, v=None, alpha=None,
             waypoints=None, spin=None):
    """The Section VI cost for an arm task: a ``minigps.cost.Cost`` over (x, u).

    Arguments default to ``ARM_COST``; the torque weight is per joint in units of its limit,
    1/2 torque_weight (u_j / limit_j)^2. waypoints: ((time s, tool offset (3,) m), ...) added as
    ``minigps.cost.waypoint`` terms (every object point offset by the tool offset: the tool keeps
    its orientation); default: the scene's own (the shoe's ``SHOE_WAYPOINTS``), () for none.
    spin: dict(rate, weight, start) for ``minigps.cost.wrist_spin`` from ``start`` s on; default
    ``SPIN`` for the bottle scenes, None elsewhere (False: none).
    """
    p = dict(ARM_COST)
    p.update({k: a for k, a in dict(final_weight=final_weight, torque_weight=torque_weight,
                                    velocity_weight=velocity_weight, w=w, v=v, alpha=alpha).items() if a is not None})
    weights = np.ones(env.T)
    weights[-1] = _checks.positive("final_weight", p["final_weight"])
    name = env.scene.name
    if waypoints is None:
        from .arm7.tasks import SHOE_WAYPOINTS
        waypoints = SHOE_WAYPOINTS if name == "shoe" else ()
    target = waypoint_targets(env.T, env.dt, env.n_points, waypoints)
    extra = []
    if spin is None:
        spin = SPIN if name.startswith("bottle") else False
    if spin:
        on = (np.arange(env.T) * env.dt >= spin["start"]).astype(float)
        extra.append(costs.wrist_spin(env.index["qdot"], spin["rate"], spin["weight"] * on))
    limit = np.asarray(env.torque_limit, dtype=float)
    return costs.manipulation_cost(env, target=target, weights=weights, w=p["w"], v=p["v"], alpha=p["alpha"],
                                   velocity_weight=p["velocity_weight"],
                                   torque_weight=_checks.positive("torque_weight", p["torque_weight"]) / limit**2,
                                   extra=extra)


def waypoint_targets(T, dt, n_points, waypoints):
    """The point-distance term's target offsets (T, 3 n_points) for waypoints ((time s, tool offset
    (3,) m), ...) in time order: every step t with t dt in [previous waypoint's time, its time]
    (from 0 for the first) gets the tool offset for each point (the tool keeps its orientation, so
    every object point moves by it), a later waypoint's where two meet; the rest 0 (the target).
    One waypoint step alone (``minigps.cost.waypoint``) is outweighed by the other steps' pull
    straight to the target: that lands the shoe tree on the toe box's roof.
    """
    target = np.zeros((_checks.count("T", T, 1), 3 * _checks.count("n_points", n_points, 1)))
    times, t_prev = np.arange(T) * _checks.positive("dt", dt), 0.0
    for s, d in waypoints:
        on = (times >= t_prev) & (times <= s)
        target[on] = np.tile(_checks.array("waypoint offset", d, (3,)), n_points)
        t_prev = s
    return target


def arm_start_controller(env, condition=0, omega=None, beta=None, spin=None):
    """The arm recipe's start controller: ``arm7.recipe.start_controller`` with ``ARM_NOISE``.

    spin: the wrist roll's turning reference (dict(rate, start)); default ``SPIN`` for the bottle
    scenes (the start controller turns the cap as the spin term asks), None elsewhere (False: none).
    """
    from .arm7.recipe import start_controller as arm_start
    if spin is None:
        spin = SPIN if env.scene.name.startswith("bottle") else False
    return arm_start(env, condition, omega=ARM_NOISE["omega"] if omega is None else omega,
                     beta=ARM_NOISE["beta"] if beta is None else beta,
                     spin={"rate": spin["rate"], "start": spin["start"]} if spin else None)


def learn_arm(env, rng, conditions=None, cost=None, callback=None, omega=None, beta=None, init=None, **options):
    """Learn linear-Gaussian controllers for an arm task from scratch with the arm recipe.

    env: an ``arm7.ArmEnv``; options: ``Settings`` fields replacing ``ARM_RECIPE``'s; cost: default
    ``arm_cost(env)``; init: one start controller per condition, default the recipe's
    (``arm_start_controller(env, c, omega, beta)``). Returns the ``minigps.trajopt.Result``.
    """
    conditions = list(range(len(env.conditions))) if conditions is None else list(conditions)
    cost = arm_cost(env) if cost is None else cost
    if init is None:
        init = [arm_start_controller(env, c, omega, beta) for c in conditions]
    elif omega is not None or beta is not None:
        raise ValueError("pass either init (the start controllers) or omega / beta (the recipe's start's), not both")
    elif len(init) != len(conditions):
        raise ValueError(f"init must hold one start controller per condition ({len(conditions)}), got {len(init)}")
    return train(env, cost, list(init), replace(ARM_RECIPE, **options), rng, conditions=conditions, callback=callback)
