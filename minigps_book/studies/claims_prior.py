"""Chapter 14, claim 1 (Section IV-B): the GMM prior against plain per-step regression as the
state's dimension grows, on the arm's ring task (dX = 33) with m irrelevant dimensions appended
(``minigps_book.ch14.IrrelevantDims``: independent AR(1) processes that neither the arm nor the
cost depends on; dX = 33 + m).

Two parts, per seed:

- ``part="model"``: the model error against N. A learning run with the prior (the arm recipe,
  ``learn_arm``) gives the controllers after iterations 0-3; the prior's window gets 5 fresh
  rollouts of each of the first three ("the current iteration and several prior iterations"),
  and the fourth gives N in NS current samples and 10 held-out ones. Every fit is judged on the
  held-out samples by ``ch14.model_error`` on the arm's own 33 dimensions (1 = no better than each
  step's mean). With prior: ``fit_prior`` on the window (the last 20 trajectories, as the loop
  keeps them) and ``fit_dynamics(X, U, prior)``; regression: ``fit_dynamics(X, U, None)``. The
  rollouts are made once with the largest m and the first m appended columns are used for each m
  (the appended processes are independent, so this is the m-dim wrapper's distribution).
- ``part="learn"``: learning runs (``ch14.learning_run``, the arm recipe with each fit, budget
  BUDGET samples, stopped at the first 5/5 test rollouts, test seeds 30000 + 100 seed + 0..4),
  m in LEARN_MS, seeds LEARN_SEEDS (each run costs 10-120 s of CPU, the m = 90 ones the most).

Samples to a model error: the smallest N in NS whose error is at most THRESHOLD (chosen after a
first look at seed 99, which is not in the study).
"""
from dataclasses import replace

import numpy as np

from minigps import dynamics as dyn_fit
from minigps.trajopt import sample
from minigps_book import ch14
from minigps_book.intervals import rate
from minigps_worlds.learning import ARM_RECIPE, arm_cost, arm_env, arm_start_controller, learn_arm

DESCRIPTION = "GMM prior vs plain per-step regression on the ring with m irrelevant state dims: model error and success"
CHAPTER = "14_claims"
SOURCES = ("minigps", "minigps_worlds/learning.py", "minigps_worlds/arm_learning.py", "minigps_worlds/arm7", "minigps_book/ch14.py")
TASK = "ring"
MS = (0, 30, 90)
NS = (2, 3, 5, 8, 12, 20, 40, 80)
LEARN_MS = (0, 90)
SEEDS = range(3)  # 5 and 4 on the old recipe; 3 and 3 on the final one (the learning part first had 1)
LEARN_SEEDS = range(3)
BUDGET = 50
THRESHOLD = 0.5
N_TEST = 10


def test_seeds(seed):
    return range(30000 + 100 * seed, 30005 + 100 * seed)


def specs(reduced=False):
    model = [{"part": "model", "seed": s, "ms": list(MS), "ns": list(NS)} for s in SEEDS]
    if reduced:  # the chapter's live run: seed 0 of the model part (~20 s)
        return model[:1]
    learn = [{"part": "learn", "m": m, "fit": fit, "seed": s} for m in LEARN_MS for fit in ch14.FITS for s in LEARN_SEEDS]
    return model + learn


def _model_part(spec):
    env, seed = arm_env(TASK), spec["seed"]
    controllers = []
    learn_arm(env, np.random.default_rng(seed), iterations=3,
              callback=lambda it, result: controllers.append(result.controllers[0]))
    start = arm_start_controller(env)
    m_max, n_max = max(spec["ms"]), max(spec["ns"])
    wide = ch14.IrrelevantDims(env, m_max)
    rng = np.random.default_rng(1000 + seed)
    window = [sample(wide, ch14.pad_controller(c, m_max), 0, 5, rng) for c in (start, *controllers[:2])]
    current = ch14.pad_controller(controllers[2], m_max)
    Xt, Ut = sample(wide, current, 0, N_TEST, rng)  # held out first: the first n current samples
    Xc, Uc = sample(wide, current, 0, n_max, rng)   # are then the same for any n_max
    Xw, Uw = np.concatenate([w[0] for w in window]), np.concatenate([w[1] for w in window])
    rows = []
    for m in spec["ms"]:
        cols = np.r_[0:env.dX, env.dX:env.dX + m]
        for n in spec["ns"]:
            X, U = Xc[:n][:, :, cols], Uc[:n]
            XW = np.concatenate([Xw[:, :, cols], X])[-ARM_RECIPE.prior_trajectories:]
            UW = np.concatenate([Uw, U])[-ARM_RECIPE.prior_trajectories:]
            prior = dyn_fit.fit_prior(XW, UW, np.random.default_rng(seed))
            err = {fit: ch14.model_error(dyn_fit.fit_dynamics(X, U, p), Xt[:, :, cols], Ut, slice(0, env.dX))
                   for fit, p in (("prior", prior), ("regression", None))}
            rows.append({"m": m, "n": n, "prior": round(err["prior"], 4), "regression": round(err["regression"], 4)})
    return {"rows": rows}


def _learn_part(spec):
    env = arm_env(TASK)
    wide = ch14.IrrelevantDims(env, spec["m"])
    out = ch14.learning_run(wide, arm_cost(wide), ch14.pad_controller(arm_start_controller(env), spec["m"]),
                            ARM_RECIPE, spec["seed"], test_seeds(spec["seed"]), BUDGET, dynamics=spec["fit"])
    return out


def run(spec):
    return _model_part(spec) if spec["part"] == "model" else _learn_part(spec)


def model_rows(runs):
    """The model part's rows as (spec, result) pairs, spec = dict(m, n, fit, seed), result = dict(error):
    what ``minigps_book.assert_within`` compares (``runs``: a Stored's or ``live``'s runs)."""
    return [({"m": row["m"], "n": row["n"], "fit": fit, "seed": r["spec"]["seed"]}, {"error": row[fit]})
            for r in runs if r["spec"]["part"] == "model" for row in r["result"]["rows"] for fit in ch14.FITS]


def errors(result, m, fit):
    """(NS, seeds) model errors of one m and fit from the model part's runs."""
    runs = [r["result"]["rows"] for r in result.select(part="model")]
    ns = sorted({row["n"] for rows in runs for row in rows})
    return ns, np.array([[next(row[fit] for row in rows if row["m"] == m and row["n"] == n) for rows in runs]
                         for n in ns])


def samples_to_error(ns, errs, threshold=THRESHOLD):
    """Per seed, the smallest N whose error is <= threshold (None: none in ns)."""
    return [next((n for n, e in zip(ns, col) if e <= threshold), None) for col in errs.T]


def table(result):
    lines = [f"model error on held-out samples (1 = each step's mean), median over {len(result.select(part='model'))} seeds",
             f"{'dX':>4s} {'fit':11s}" + "".join(f"  N={n:<4d}" for n in NS) + f"  N to error <= {THRESHOLD}"]
    for m in MS:
        for fit in ch14.FITS:
            ns, e = errors(result, m, fit)
            need = samples_to_error(ns, e)
            lines.append(f"{33 + m:4d} {fit:11s}" + "".join(f"  {np.median(r):6.3f}" for r in e)
                         + "  " + ", ".join("-" if v is None else str(v) for v in need))
    lines.append("")
    seeds = sorted({r["spec"]["seed"] for r in result.select(part="learn")})
    lines.append(f"learning runs (budget {BUDGET} samples, seeds {', '.join(map(str, seeds))}): solved, 95 % interval "
                 "pooled over seeds; samples to 5/5 (- unsolved); training samples' final distance")
    for m in LEARN_MS:
        for fit in ch14.FITS:
            runs = result.select(part="learn", m=m, fit=fit)
            if not runs:
                continue
            k = sum(r["result"]["solved"] for r in runs)
            s = [r["result"]["samples"] for r in runs]
            d = [100 * r["result"]["curve"][-1]["distance"] if r["result"]["curve"] else None for r in runs]
            fails = sum(r["result"]["error"] is not None for r in runs)
            lines.append(f"{33 + m:4d} {fit:11s} solved {rate(k, len(runs))}, samples per seed "
                         + ", ".join("-" if v is None else str(v) for v in s) + "; final distance per seed "
                         + ", ".join("-" if v is None else f"{v:.1f}" for v in d) + " cm"
                         + (f"; {fails} runs failed" if fails else ""))
    return "\n".join(lines)


def plot(result, ax):
    """Model error against N, per m and fit (median over seeds, min-max band)."""
    for j, m in enumerate(MS):
        for fit, ls in (("prior", "-"), ("regression", "--")):
            ns, e = errors(result, m, fit)
            ax.plot(ns, np.median(e, axis=1), ls, color=f"C{j}", marker="o", ms=3, label=f"dX = {33 + m}, {fit}")
            ax.fill_between(ns, e.min(axis=1), e.max(axis=1), color=f"C{j}", alpha=0.1)
    ax.axhline(THRESHOLD, color="k", ls=":", lw=1)
    ax.set(xlabel="samples N of the current controller", ylabel="held-out one-step error (relative)", yscale="log",
           title="GMM prior vs per-step regression: stored study")
    ax.legend(fontsize=7, ncol=2)


def plot_learning(result, ax):
    """Every learning run: the training samples' mean final distance (cm) against samples used,
    colour = dX (as in ``plot``), line = fit, one line per seed; a star where a run passed 5/5 tests."""
    for m in LEARN_MS:
        j = MS.index(m)
        for fit, ls in (("prior", "-"), ("regression", "--")):
            for i, r in enumerate(result.select(part="learn", m=m, fit=fit)):
                curve = r["result"]["curve"]
                x, y = [c["samples"] for c in curve], [100 * c["distance"] for c in curve]
                ax.plot(x, y, ls, color=f"C{j}", lw=1.2, alpha=0.8, label=f"dX = {33 + m}, {fit}" if i == 0 else None)
                if r["result"]["solved"]:
                    ax.plot(x[-1], y[-1], "*", color=f"C{j}", ms=10, mec="k", mew=0.5)
    seeds = sorted({r["spec"]["seed"] for r in result.select(part="learn")})
    ax.set(xlabel="samples used", ylabel="training samples' final distance (cm)", yscale="log",
           title=f"learning runs, seeds {', '.join(map(str, seeds))} (star: 5/5 tests passed)")
    ax.legend(fontsize=7)
