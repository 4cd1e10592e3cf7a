"""Variants of the learning loop for chapter 14 (the paper's claims measured on the arm), built from
minigps's public pieces; the library itself is unchanged.

- ``IrrelevantDims(env, m)``: the arm with m state dimensions appended that neither the arm nor the
  cost depends on (each an AR(1) process z' = rho z + noise of its own), so that dX grows while the
  task stays the same (Section IV-B's claim about samples and state dimensions).
- ``train(env, cost, controllers, settings, rng, dynamics="prior"|"regression")``: Section IV's
  loop (``minigps.trajopt.train``) with the dynamics fitted either with the GMM prior, exactly as
  the library does (bit for bit: ``tests/test_claims.py``), or by plain per-step regression
  (``minigps.dynamics.fit_dynamics(X, U, prior=None)``), the fit the prior replaces.
- ``model_error``: a fitted model's one-step prediction error on held-out samples, relative to
  the samples' own per-step spread.
- ``quadratic_weight``: the w of a purely quadratic penalty with the same drop from the start to
  the target as the paper's r(d) = w d^2 + v log(d^2 + alpha) (Section VI).
- ``learning_run``: one learning run of the arm recipe with test rollouts after every iteration
  (what the stored studies ``claims_*`` record).
- ``imitation``: controllers trained alone, then one network fitted to their samples by GPS's
  weighted regression (Section V's failure case), and ``policy_kl_on_samples`` to compare it with GPS.
"""
from dataclasses import replace

import numpy as np

from minigps import adaptive, validate
from minigps import dynamics as dynamics_fit
from minigps.cost import expand
from minigps.kl_update import kl_update
from minigps.linear_gaussian import LinearGaussianController
from minigps.marginals import expected_cost, forward
from minigps.trajopt import (ConditionState, Fit, History, Result, TrainingError, finish_condition, sample)

FITS = ("prior", "regression")


class IrrelevantDims:
    """``env`` with m appended state dimensions z (dX' = dX + m) that nothing depends on.

    Each z_j follows z_{t+1} = rho z_t + sqrt(1 - rho^2) std e_t, e_t ~ N(0, 1), from a stationary
    start z_0 ~ N(0, std^2), drawn from a child generator that ``reset`` spawns from ``rng``
    (``rng.spawn``, which draws nothing from ``rng``), so the arm's part of every rollout, and the
    controller's noise, are the same as without the wrapper. The arm, its index and its verdicts
    (``success``, ``actual_point_error``) see only their own dims.
    """

    def __init__(self, env, m, rho=0.9, std=0.05):
        self.env, self.m = env, validate.count("m", m, 0)
        self.rho, self.std = float(rho), validate.positive("std", std)
        if not 0.0 <= self.rho < 1.0:
            raise ValueError(f"rho must lie in [0, 1), got {rho!r}")
        self.dX, self._z, self._noise = env.dX + self.m, np.zeros(self.m), None

    def __getattr__(self, name):  # T, dU, dt, index, scene, torque_limit, ... of the arm
        return getattr(self.env, name)

    def reset(self, condition, rng, offset=None):
        x = self.env.reset(condition, rng, offset=offset)
        if self.m:
            self._noise = rng.spawn(1)[0]
            self._z = self.std * self._noise.standard_normal(self.m)
        return np.concatenate([x, self._z])

    def step(self, u):
        x = self.env.step(u)
        if self.m:
            self._z = self.rho * self._z + np.sqrt(1 - self.rho**2) * self.std * self._noise.standard_normal(self.m)
        return np.concatenate([x, self._z])

    def _own(self, x):
        return None if x is None else validate.array("x", x, (self.dX,))[:self.env.dX]

    def success(self, x=None):
        return self.env.success(self._own(x))

    def actual_point_error(self, x=None):
        return self.env.actual_point_error(self._own(x))


def pad_controller(controller, m):
    """The same controller on a state with m more (ignored) dims: K (T, dU, dX + m), zero gains there."""
    K = np.concatenate([controller.K, np.zeros(controller.K.shape[:2] + (validate.count("m", m, 0),))], axis=2)
    return LinearGaussianController(K, controller.k, controller.C)


def fit_condition(env, cost, cond, s, rng, settings, dynamics="prior"):
    """``minigps.trajopt.fit_condition`` with a choice of dynamics fit (Section IV-B).

    dynamics="prior": the library's steps (GMM prior over the last ``prior_trajectories``
    trajectories, then the per-step NIW posterior); "regression": plain per-step regression on this
    iteration's N samples alone (no prior is fitted, so no random numbers are drawn for it).
    """
    if dynamics not in FITS:
        raise ValueError(f"dynamics must be one of {FITS}, got {dynamics!r}")
    X, U = sample(env, s.controller, cond, s.n_samples, rng)
    keep = settings.prior_trajectories
    Xw, Uw = (s.X + tuple(X))[-keep:], (s.U + tuple(U))[-keep:]
    prior = None
    if dynamics == "prior":
        prior = dynamics_fit.fit_prior(np.array(Xw), np.array(Uw), rng, init=s.prior, **settings.prior_options)
    dyn = dynamics_fit.fit_dynamics(X, U, prior)
    q = expand(cost, X, U)
    analytic = float(expected_cost(*forward(s.controller, dyn), q).sum())
    epsilon = s.epsilon
    if settings.adaptive_epsilon and s.last is not None:
        epsilon = adaptive.new_epsilon(epsilon, s.last.cost, s.last.predicted, analytic, *settings.epsilon_bounds())
    return replace(s, epsilon=epsilon, X=Xw, U=Uw, prior=prior,
                   fit=Fit(X, U, cost(X, U).sum(axis=1), dyn, q, analytic))


def train(env, cost, controllers, settings, rng, dynamics="prior", conditions=None, callback=None):
    """Section IV's loop with ``fit_condition(..., dynamics)``; returns a ``minigps.trajopt.Result``.

    Same arguments, callback and ``TrainingError`` as ``minigps.trajopt.train``; with
    dynamics="prior" it draws the same random numbers and returns the same controllers.
    """
    validate.rng("rng", rng)
    controllers = list(controllers)
    conditions = list(range(len(controllers))) if conditions is None else list(conditions)
    states = [ConditionState(c, settings.epsilon, settings.n_samples) for c in controllers]
    result = Result(tuple(controllers), History())
    for it in range(settings.iterations):
        rows = []
        try:
            for i, (cond, s) in enumerate(zip(conditions, states)):
                s = fit_condition(env, cost, cond, s, rng, settings, dynamics)
                new, info = kl_update(s.controller, s.fit.dynamics, s.fit.cost, s.epsilon, eta=s.eta)
                states[i], row = finish_condition(env, cond, s, new, info, it, settings)
                rows.append(row)
        except ValueError as e:
            raise TrainingError(f"iteration {it}: {e}", result) from e
        result = Result(tuple(s.controller for s in states), History(result.history.rows + tuple(rows)))
        if callback is not None and callback(it, result) is True:
            break
    return result


def model_error(dyn, X, U, dims=None):
    """Held-out one-step error of ``dyn`` (a LinearGaussianDynamics) on samples X (N, T, dX), U.

    Per state dimension j in ``dims`` (default all): the squared error of the predictions
    F_t z_t + f_t of x_{t+1, j}, summed over samples and steps, divided by the samples' own spread
    of x_{t+1, j} about each step's mean, summed the same way (1 = no better than predicting each
    step's mean, 0 = exact; pooling over the steps keeps a step with almost no spread from
    dominating); returned as the mean over j (dimensions with no spread are left out).
    """
    X, U = validate.array("X", X, ndim=3), validate.array("U", U, ndim=3)
    Z = np.concatenate([X[:, :-1], U[:, :-1]], axis=2)
    pred = np.einsum("tij,ntj->nti", dyn.F, Z) + dyn.f
    dims = np.arange(X.shape[2]) if dims is None else np.arange(X.shape[2])[dims]
    err = ((pred - X[:, 1:]) ** 2).sum(axis=(0, 1))[dims]
    spread = ((X[:, 1:] - X[:, 1:].mean(axis=0)) ** 2).sum(axis=(0, 1))[dims]
    keep = spread > 1e-12 * max(spread.max(), 1e-300)
    return float((err[keep] / spread[keep]).mean())


def quadratic_weight(d0, w, v, alpha):
    """w' with w' d0^2 = r(d0) - r(0) for r(d) = w d^2 + v log(d^2 + alpha): the purely quadratic
    penalty that pays the same for going from distance d0 (m, the start) to the target."""
    d2 = validate.positive("d0", d0) ** 2
    return float(w + v * np.log((d2 + alpha) / alpha) / d2)


def learning_run(env, cost, controller, settings, seed, test_seeds, budget, dynamics="prior", stop=True):
    """One run of ``train`` on condition 0 with 5/5-style test rollouts after every iteration.

    Test rollouts: ``arm7.rollout`` of the current (stochastic) controller, one per test seed.
    Stops at the first iteration whose tests all succeed (if ``stop``) or once ``budget`` samples
    are used. Returns dict(solved, samples (to all tests passed, or None), curve: per iteration
    samples, training samples' mean final distance (m), test successes, test median final error
    (mm, the largest point's distance from its real target), epsilon, n; error: the
    TrainingError's message or None).
    """
    from minigps_worlds.arm7 import rollout
    curve, found = [], []

    def callback(iteration, result):
        used = int(result.history.samples_used()[-1])
        tests = [rollout(env, result.controllers[0], 0, np.random.default_rng(s)) for s in test_seeds]
        ok = sum(bool(r["success"]) for r in tests)
        mm = float(np.median([1000 * np.linalg.norm(r["error"], axis=1).max() for r in tests]))
        row = result.history.rows[-1]
        curve.append({"samples": used, "distance": round(float(row.final_distance), 5), "successes": int(ok),
                      "error_mm": round(mm, 2), "epsilon": round(float(row.epsilon), 3), "n": int(row.samples)})
        if ok == len(test_seeds) and not found:
            found.append(used)
        return (stop and bool(found)) or used >= budget

    error = None
    try:
        train(env, cost, [controller], replace(settings, iterations=budget), np.random.default_rng(seed),
              dynamics=dynamics, callback=callback)
    except TrainingError as err:
        error = str(err)[:200]
    return {"solved": bool(found), "samples": found[0] if found else None, "curve": curve, "error": error}


def imitation(env, seed, settings, conditions, policy, n_real=5, n_synthetic=50, steps=None):
    """Plain imitation (the failure Section V says GPS removes): controllers trained alone by
    trajectory optimization (``minigps_worlds.arm_policy.run_trajopt``: the arm recipe, no policy
    term, no dual variables), then one network fitted to their samples by GPS's own weighted
    regression (``minigps.gps.policy_step``: targets K x + k, weights C^-1).

    settings: the GPS settings (``arm_policy.settings()``, its iterations, epsilon and N are the
    trajectory optimization's); policy: the untrained mean model (``arm_policy.network``). The
    regression's data: per controller n_real fresh rollouts and n_synthetic states per step from
    its marginals under dynamics fitted to them with the GMM prior (V-B, as GPS); the fit is
    repeated ``steps`` times (default 2 x iterations: as many warm-started fits as GPS's
    ``inner`` x iterations policy steps), each on fresh minibatches. Returns (GaussianPolicy,
    controllers, trajopt Result).
    """
    from minigps import gps
    from minigps_worlds import arm_policy
    result = arm_policy.run_trajopt(env, seed, settings, conditions=conditions)
    rng = np.random.default_rng(10_000 + seed)
    states = []
    for c, k in zip(conditions, result.controllers):
        X, U = sample(env, k, c, n_real, rng)
        dyn = dynamics_fit.fit_dynamics(X, U, dynamics_fit.fit_prior(X, U, rng))
        real = np.swapaxes(X, 0, 1)
        states.append(real if n_synthetic <= 0 else
                      np.concatenate([real, gps.synthetic_states(k, dyn, n_synthetic, rng)], axis=1))
    lam = [np.full(env.T, settings.lam0)] * len(conditions)
    mean, Sigma_pi = policy, None
    for _ in range(settings.inner * settings.iterations if steps is None else steps):
        mean, Sigma_pi = gps.policy_step(mean, result.controllers, states, lam, rng)
    return gps.GaussianPolicy(mean, Sigma_pi, None), result.controllers, result


def policy_kl_on_samples(env, policy, controllers, conditions, rng, n=5):
    """Mean over the controllers of sum_t E KL(pi || p_i) on n fresh rollouts of each p_i
    (``minigps.gps.policy_kl``): how far the policy is from what it was trained to match."""
    from minigps import gps
    kls = []
    for c, k in zip(conditions, controllers):
        X, _ = sample(env, k, c, n, rng)
        kls.append(float(gps.policy_kl(policy, policy.Sigma_pi, k, np.swapaxes(X, 0, 1)).sum()))
    return float(np.mean(kls))
