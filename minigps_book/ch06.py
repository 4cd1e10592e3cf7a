"""Harnesses of chapter 06 (trajectory optimization under unknown dynamics), kept out of its cells.

``same_iteration`` compares two ``trajopt.ConditionState`` (exercise 2's check); ``learn_and_test``
learns a 2D task with the recipe and records what the figure "lgresults" and the 5-trial test
need; ``test_row`` is one row of Table I in 2D.
"""
import numpy as np

from minigps import trajopt
from minigps_worlds import CM, learn, successes

TEST_SEEDS = range(1000, 1005)   # the 5 test trials of a learned controller (as in tests/test_learning_2d.py)


def same_iteration(got, want):
    """None if the two states agree on everything the next iteration uses, else what differs."""
    if not isinstance(got, trajopt.ConditionState):
        return f"iterate returned {type(got).__name__}, expected the updated ConditionState"
    if not isinstance(got.last, trajopt.Prediction) or not isinstance(got.fit, trajopt.Fit):
        return "the new state's last or fit was not set (a trajopt.Prediction and a trajopt.Fit)"
    pairs = [(f"controller.{f}", getattr(got.controller, f), getattr(want.controller, f)) for f in "KkC"]
    pairs += [("epsilon", got.epsilon, want.epsilon), ("eta", got.eta, want.eta),
              ("last.cost", got.last.cost, want.last.cost), ("last.predicted", got.last.predicted, want.last.predicted),
              ("fit.dynamics.F", got.fit.dynamics.F, want.fit.dynamics.F), ("fit.totals", got.fit.totals, want.fit.totals)]
    if len(got.X) != len(want.X):
        return f"state.X holds {len(got.X)} trajectories, expected {len(want.X)}"
    pairs += [("X", np.array(got.X), np.array(want.X)), ("U", np.array(got.U), np.array(want.U))]
    return first_mismatch(pairs)


def first_mismatch(pairs):
    """The first of ``pairs`` ((name, got, want), ...) whose arrays are missing, of another shape or
    not close (rtol 1e-6, atol 1e-8), in words; None if every pair agrees."""
    for name, a, b in pairs:
        if a is None:
            return f"{name} is missing"
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        if a.shape != b.shape:
            return f"{name} has shape {a.shape}, expected {b.shape}"
        if not np.allclose(a, b, rtol=1e-6, atol=1e-8):
            return f"{name} differs (max abs error {np.abs(a - b).max():.2g})"
    return None


class FinalDistances:
    """An environment that also records ||p_T - p*|| (to the nominal target) of every rollout it runs."""

    def __init__(self, env):
        self.env, self.d = env, []

    def __getattr__(self, name):
        return getattr(self.env, name)

    def reset(self, condition, rng, offset=None):
        return self.env.reset(condition, rng, offset=offset)

    def step(self, u):
        x = self.env.step(u)
        if self.env.t == self.env.T - 1:
            self.d.append(np.linalg.norm(x[self.env.index["point_err"]]))
        return x


def learn_and_test(E, seed, perturbation_cm=0.0, test=True):
    """Learn E's task with the recipe from ``seed``; return the controller, the History, the final
    distance of every training rollout ``d: (iterations, N)``, the 5-trial test after each
    iteration (``wins``, if ``test``) and the samples used after each iteration."""
    env, test_env, wins = FinalDistances(E(perturbation=perturbation_cm * CM)), E(), []
    callback = (lambda it, result: wins.append(successes(test_env, result.controllers[0], 0, TEST_SEEDS))) if test else None
    controllers, hist = learn(env, np.random.default_rng(seed), callback=callback)
    d = np.array(env.d).reshape(len(hist.rows), -1)
    assert np.allclose(d.mean(axis=1), hist.column("final_distance"))
    return dict(controller=controllers[0], history=hist, d=d, wins=np.array(wins), samples=hist.samples_used())


def test_row(E, policies, radii):
    """Successes at each test radius (cm), summed over the policies, 5 trials each with seeds [rho, k].
    A policy is a controller or a function of the test environment that returns one."""
    row = []
    for rho in radii:
        test_env = E(perturbation=rho * CM, perturbation_mode="radius")
        trials = [[rho, k] for k in range(5)]
        row.append(sum(successes(test_env, p(test_env) if callable(p) else p, 0, trials) for p in policies))
    return row


def comparisons(stored_table, live_table, train_cm, radii):
    """The comparisons chapter 06 draws from the stored Table I, each with both rates' 95 % Wilson
    intervals and whether they are distinguishable (the intervals do not overlap)."""
    from minigps_book.intervals import distinguishable, rate
    from minigps_book.studies.table1_2d import counts
    lines = []

    def line(what, a, b, label_a, label_b):
        verdict = "distinguishable" if distinguishable(*a, *b) else "not distinguishable"
        lines.append(f"{what}: {label_a} {rate(*a)} vs {label_b} {rate(*b)}: {verdict}")

    for task in ("PegInSlot", "RingOnPost"):
        learned = {k: counts(stored_table, task, k) for k in train_cm}
        base = live_table[task]["baseline"]
        for j, rho in enumerate(radii[1:], start=1):
            line(f"{task} at {rho} cm", learned[0][j], (base[j], 5), "trained 0 cm", "kinematic baseline")
        for k in train_cm[1:]:
            for j, rho in enumerate(radii):
                line(f"{task} at {rho} cm", learned[k][j], learned[0][j], f"trained {k} cm", "trained 0 cm")
        for j, rho in enumerate(radii):
            line(f"{task} at {rho} cm", learned[2][j], learned[1][j], "trained 2 cm", "trained 1 cm")
    return "\n".join(lines)
