"""Chapter 15's experimental code: beyond the paper. Public minigps pieces only; nothing here is
part of the library (``minigps/`` is unchanged).

1. A model-free baseline (the cross-entropy method, CEM) on a low-dimensional parametrisation of
   the motion: ``KnotTorques`` (the start controller's mean action, a PD hold of the start pose,
   plus open-loop torques at a few knots, linearly interpolated), searched by ``cem`` with a fixed
   rollout budget.
2. The paper's KL direction in GPS's trajectory step (Section V): the Lagrangian term
   lambda_t E_{p(x_t)} KL(pi(u|x) || p(u|x)) instead of minigps's E_p KL(p || pi).
   With pi~(u|x) = N(K~ x + k~, Sigma_pi) (pi linearised, ``gps.linearize``) and p = N(K x + k, C),
       KL(pi || p) = 1/2 [ d^T C^-1 d + tr(C^-1 Sigma_pi) + log det C - log det Sigma_pi - dU ],
   d = (K - K~) x + k - k~. C^-1 multiplies the mean term, so the objective is not a quadratic cost.
   Frozen per iteration: in the mean term C^-1 is replaced by C_bar^-1, the sampled controller's
   (``state.controller``). Then the mean term is the quadratic cost lambda/2 (u - pi~(x))^T
   C_bar^-1 (u - pi~(x)) minus its share lambda/2 tr(C_bar^-1 C) of the action noise, and the
   rest depends on C alone, step by step. For a given eta (the KL bound's multiplier) the LQR pass
   (``lqr.backward`` with the cost l + eta (-log p_hat) + lambda (mean term)) gives K, k and Q_uu;
   per step, C minimises
       f(C) = 1/2 tr(A C) + lambda/2 tr(Sigma_pi C^-1) + (lambda - eta)/2 log det C,
       A = Q_uu - lambda C_bar^-1,
   whose stationary point solves C A C + (lambda - eta) C = lambda Sigma_pi: with C = A^-1/2 Y A^-1/2,
   Y^2 + (lambda - eta) Y = G = lambda A^1/2 Sigma_pi A^1/2, so Y has G's eigenvectors and the
   positive roots y = (eta - lambda + sqrt((lambda - eta)^2 + 4 g)) / 2 (``covariance_step``;
   lambda = 0 gives minigps's C = eta Q_uu^-1). eta is found by bisection in log eta so that
   (1 - tol) epsilon <= KL(p || p_hat) <= epsilon (``paper_trajectory_step``).
   ``gps_train`` / ``gps_iteration`` are ``minigps.gps``'s loop rebuilt from its public pieces with
   the trajectory step as an argument (with ``gps.trajectory_step`` they reproduce ``gps.train``).
3. A policy blind to the target: ``blind(env)`` is the observation o(x) = x without ``point_err``
   (p - p*, the only block that depends on the target), for ``gps.GaussianPolicy.observe``;
   ``sees_target(observe, env)`` tests whether an observation carries the target at all.
"""
from dataclasses import dataclass, replace

import numpy as np

from minigps import gps, lqr, validate
from minigps.kl_update import UpdateInfo, neg_log_prob
from minigps.linear_gaussian import LinearGaussianController
from minigps.marginals import expected_cost, forward, kl_divergence
from minigps.trajopt import ConditionState, History, Result, Settings, fit_condition, finish_condition

# ---- 1. the cross-entropy method on knot torques ----------------------------------------------


def knot_matrix(T, knots):
    """Linear interpolation weights (T, knots) from ``knots`` evenly spaced knots over t = 0..T-1."""
    knots = validate.count("knots", knots, 2)
    at = np.linspace(0, T - 1, knots)
    W = np.zeros((validate.count("T", T, 1), knots))
    for t in range(T):
        j = min(int(np.searchsorted(at, t, side="right")) - 1, knots - 2)
        s = (t - at[j]) / (at[j + 1] - at[j])
        W[t, j], W[t, j + 1] = 1 - s, s
    return W


@dataclass(frozen=True, eq=False)
class KnotTorques:
    """u_t = K_t x + k_t + limit * (W theta)_t: the base controller's mean action (a PD hold of the
    start pose) plus open-loop torques interpolated between knots. base: a LinearGaussianController
    (T, dU, dX); theta: (knots, dU) in units of each joint's torque limit (dU,)."""

    base: LinearGaussianController
    theta: np.ndarray
    limit: np.ndarray

    def __post_init__(self):
        theta = validate.array("theta", self.theta, (None, self.base.dU))
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "limit", validate.array("limit", self.limit, (self.base.dU,)))
        object.__setattr__(self, "feedforward", self.limit * (knot_matrix(self.base.T, len(theta)) @ theta))

    def act(self, t, x, rng):
        return self.base.K[t] @ x + self.base.k[t] + self.feedforward[t]


def cem(evaluate, test, dim, rng, budget=2000, population=50, elite=10, sigma0=0.3, floor=0.02):
    """The cross-entropy method with a diagonal Gaussian over theta (dim,), from mean 0.

    evaluate(theta) -> total cost of one rollout; test(theta) -> (successes, trials) of the mean;
    each generation draws ``population`` thetas, refits mean and std to the ``elite`` cheapest
    (std floored at ``floor``), and tests the new mean. Stops at the first generation whose mean
    passes every trial, or when ``budget`` rollouts are used. Returns dict(theta, curve: a list of
    dict(samples, best_cost, mean_cost, successes) per generation, samples: rollouts at the first
    full pass or None)."""
    validate.rng("rng", rng)
    budget, population = validate.count("budget", budget, 1), validate.count("population", population, 2)
    elite = validate.count("elite", elite, 1)
    if elite > population:
        raise ValueError(f"elite ({elite}) must not exceed population ({population})")
    mean, std = np.zeros(dim), np.full(dim, validate.positive("sigma0", sigma0))
    curve, used, solved = [], 0, None
    while used + population <= budget:
        thetas = mean + std * rng.standard_normal((population, dim))
        costs = np.array([evaluate(th) for th in thetas])
        used += population
        best = thetas[np.argsort(costs)[:elite]]
        mean, std = best.mean(axis=0), np.maximum(best.std(axis=0), floor)
        ok, trials = test(mean)
        curve.append({"samples": used, "best_cost": round(float(costs.min()), 4),
                      "mean_cost": round(float(np.mean(costs)), 4), "successes": int(ok), "trials": int(trials)})
        if ok == trials:
            solved = used
            break
    return {"theta": mean, "curve": curve, "samples": solved}


# ---- 2. the paper's KL direction in the trajectory step --------------------------------------


def covariance_step(A, Sigma_pi, lam, eta):
    """argmin_C 1/2 tr(A C) + lam/2 tr(Sigma_pi C^-1) + (lam - eta)/2 log det C, per step.

    A: (T, dU, dU) positive definite; Sigma_pi: (dU, dU) positive definite; lam: (T,) >= 0;
    eta: > 0. Returns C: (T, dU, dU) (lam = 0: eta A^-1)."""
    A = validate.array("A", A, ndim=3)
    T, dU, _ = A.shape
    Sigma_pi = validate.array("Sigma_pi", Sigma_pi, (dU, dU))
    lam = validate.array("lam", np.broadcast_to(lam, (T,)), (T,))
    if np.any(lam < 0):
        raise ValueError("lam must be >= 0 at every step")
    eta = validate.positive("eta", eta)
    w, U = np.linalg.eigh(0.5 * (A + np.swapaxes(A, 1, 2)))
    if np.any(w <= 0):
        raise ValueError(f"A must be positive definite at every step (smallest eigenvalue {w.min():.3g})")
    half = np.einsum("tij,tj,tkj->tik", U, np.sqrt(w), U)
    inv_half = np.einsum("tij,tj,tkj->tik", U, 1 / np.sqrt(w), U)
    G = lam[:, None, None] * (half @ Sigma_pi @ half)
    g, V = np.linalg.eigh(0.5 * (G + np.swapaxes(G, 1, 2)))
    g = np.maximum(g, 0.0)
    b = (lam - eta)[:, None]
    y = 0.5 * (-b + np.sqrt(b**2 + 4 * g))
    Y = np.einsum("tij,tj,tkj->tik", V, y, V)
    C = inv_half @ Y @ inv_half
    return 0.5 * (C + np.swapaxes(C, 1, 2))


def frozen_objective(controller, dynamics, cost, prev, eta, K_pi, k_pi, Sigma_pi, lam, C_bar):
    """What ``paper_step_at`` minimises for a given eta, analytically (the oracle's objective):
    E_p[l] + eta KL(p || prev) + sum_t lam_t E_{p(x_t)} KL_frozen,t, where KL_frozen is KL(pi~ || p)
    with C^-1 replaced by C_bar^-1 in its mean term. Returns a float."""
    mu, Sigma = forward(controller, dynamics)
    dX = controller.dX
    total = float(expected_cost(mu, Sigma, cost).sum()) + eta * float(kl_divergence(controller, prev, dynamics).sum())
    D = controller.K - K_pi
    m = np.einsum("tux,tx->tu", D, mu[:, :dX]) + controller.k - k_pi
    P_bar = np.linalg.inv(C_bar)
    mean_term = np.einsum("ti,tij,tj->t", m, P_bar, m) + np.einsum("tij,tjk,tkl,til->t", P_bar, D, Sigma[:, :dX, :dX], D)
    _, logdet_pi = np.linalg.slogdet(Sigma_pi)
    cov_term = np.einsum("tij,ji->t", controller.inv_C, Sigma_pi) + controller.logdet_C - logdet_pi - controller.dU
    return total + float(np.sum(0.5 * lam * (mean_term + cov_term)))


def paper_step_at(prev, dynamics, cost, eta, K_pi, k_pi, Sigma_pi, lam, C_bar):
    """One pass for a given eta: (controller, None), or (None, reason) if Q_uu or A is not positive
    definite there. prev: the sampled controller p_hat; cost: the fitted QuadraticCost; pi~ =
    N(K_pi x + k_pi, Sigma_pi); C_bar: (T, dU, dU) the frozen covariance of the mean term."""
    target = LinearGaussianController(K_pi, k_pi, C_bar)
    total = cost + neg_log_prob(target) * lam + eta * neg_log_prob(prev)
    try:
        new, V = lqr.backward(dynamics, total, temperature=eta)
    except lqr.NotPositiveDefiniteError as err:
        return None, str(err)
    A = V.Quu - lam[:, None, None] * np.linalg.inv(C_bar)
    try:
        C = covariance_step(A, Sigma_pi, lam, eta)
        return LinearGaussianController(new.K, new.k, C), None
    except ValueError as err:
        return None, str(err)


def paper_trajectory_step(policy, lam, state, states, tol=0.1, max_passes=60, eta_min=1e-6, eta_max=1e16):
    """The trajectory step with the paper's KL direction (C^-1 of the mean term frozen at the
    sampled controller's). Same arguments and return as ``gps.trajectory_step``: (controller,
    ``kl_update.UpdateInfo``), KL(p || p_hat) <= epsilon = state.epsilon."""
    if not isinstance(policy, gps.GaussianPolicy) or policy.Sigma_pi is None:
        raise TypeError("policy must be a GaussianPolicy with Sigma_pi (the result of a policy step)")
    if state.fit is None:
        raise ValueError("state.fit is None: call trajopt.fit_condition first")
    prev, dyn, eps = state.controller, state.fit.dynamics, state.epsilon
    lam = validate.array("lam", lam, (prev.T,))
    K_pi, k_pi = gps.linearize(policy, validate.array("states", states, (prev.T, None, prev.dX)))
    trace, found = [], {}

    def solve(log_eta):
        new, _ = paper_step_at(prev, dyn, state.fit.cost, np.exp(log_eta), K_pi, k_pi, policy.Sigma_pi, lam, prev.C)
        kl = np.inf if new is None else float(kl_divergence(new, prev, dyn).sum())
        trace.append((float(np.exp(log_eta)), kl))
        if new is not None:
            found[log_eta] = (new, kl)
        return kl

    lo, hi = np.log(eta_min), np.log(eta_max)  # KL(lo) too large (or not PD), KL(hi) small enough
    x = np.log(min(max(state.eta, eta_min), eta_max))
    kl = solve(x)
    if kl <= eps:  # move down until too large
        while kl <= eps and (1 - tol) * eps > kl and x > lo and len(trace) < max_passes:
            hi, x = x, max(x - np.log(10.0), lo)
            kl = solve(x)
        if kl <= eps:
            hi = x
        else:
            lo = x
    else:
        while kl > eps and x < np.log(eta_max) and len(trace) < max_passes:
            lo, x = x, min(x + np.log(10.0), np.log(eta_max))
            kl = solve(x)
        hi = x
    while not ((1 - tol) * eps <= kl <= eps) and hi - lo > 1e-6 and len(trace) < max_passes \
            and x > np.log(eta_min):
        x = 0.5 * (lo + hi)
        kl = solve(x)
        if kl > eps:
            lo = x
        else:
            hi = x
    ok = [(v, k) for v, k in found.items() if k[1] <= eps]
    if not ok:
        raise ValueError(f"no eta <= {eta_max:g} gave KL <= epsilon = {eps:g}")
    best, (new, kl) = max(ok, key=lambda item: item[1][1])
    inactive = np.exp(best) <= eta_min * (1 + 1e-9)  # the bound holds even at the smallest eta
    return new, UpdateInfo(float(np.exp(best)), kl, eps, len(trace), bool((1 - tol) * eps <= kl <= eps or inactive),
                           bool(not inactive), trace)


STEPS = {"library": gps.trajectory_step, "paper": paper_trajectory_step}


def gps_iteration(env, cost, states, policy, rng, settings, it=0, conditions=None, step=gps.trajectory_step):
    """``minigps.gps.iteration`` from its public pieces, with the trajectory step ``step``
    (``gps.trajectory_step``: the library's iteration, bit for bit)."""
    conditions = range(len(states)) if conditions is None else conditions
    states = [fit_condition(env, cost, cond, s, rng, settings) for cond, s in zip(conditions, states)]
    lam = np.array([np.full(s.controller.T, settings.lam0) if s.lam is None else s.lam for s in states])
    current = [s.controller for s in states]
    for _ in range(settings.inner):
        X = [gps.training_states(c, s, settings.n_synthetic, rng) for c, s in zip(current, states)]
        mean, Sigma_pi = gps.policy_step(policy.mean, current, X, lam, rng, policy.observe)
        policy = gps.GaussianPolicy(mean, Sigma_pi, policy.observe)
        updates = [step(policy, l, s, x) for l, s, x in zip(lam, states, X)]
        current = [new for new, _ in updates]
    new_states, rows = [], []
    for cond, s, l, (new, info) in zip(conditions, states, lam, updates):
        S = gps.synthetic_states(new, s.fit.dynamics, max(settings.n_synthetic, 10), rng)
        kl = gps.policy_kl(policy, policy.Sigma_pi, new, S)
        s, row = finish_condition(env, cond, s, new, info, it, settings)
        rows.append(replace(row, policy_kl=float(kl.sum()), lam=float(l.mean())))
        new_states.append(replace(s, lam=l + settings.alpha * np.maximum(kl, 0.0)))
    return tuple(new_states), tuple(rows), policy


def gps_train(env, cost, controllers, policy, settings, rng, conditions=None, observe=None, step="library",
              callback=None):
    """``minigps.gps.train`` with the trajectory step ``step`` ("library", "paper" or a function)."""
    if not isinstance(settings, Settings):
        raise TypeError(f"settings must be a minigps.trajopt.Settings, got {type(settings).__name__}")
    step = STEPS[step] if isinstance(step, str) else step
    conditions = list(range(len(controllers))) if conditions is None else list(conditions)
    states = tuple(ConditionState(c, settings.epsilon, settings.n_samples) for c in controllers)
    pi = gps.GaussianPolicy(policy, None, observe)
    result = Result(tuple(controllers), History(), pi)
    for it in range(settings.iterations):
        states, rows, pi = gps_iteration(env, cost, states, pi, rng, settings, it, conditions, step)
        result = Result(tuple(s.controller for s in states), History(result.history.rows + rows), pi)
        if callback is not None and callback(it, result) is True:
            break
    return result


def policy_kl_monte_carlo(policy_mean, Sigma_pi, controller, states, rng, n=200):
    """E_{p(x_t)} KL(pi(u|x) || p(u|x)) per step by Monte Carlo over actions u ~ pi (n per state):
    the mean of log pi(u|x) - log p(u|x). states: (T, M, dX). Returns (T,) (the oracle of
    ``gps.policy_kl``)."""
    T, M, dX = states.shape
    mu_pi = policy_mean(states.reshape(-1, dX)).reshape(T, M, -1)
    L = np.linalg.cholesky(Sigma_pi)
    E = rng.standard_normal((T, M, n, len(L)))
    U = mu_pi[:, :, None] + E @ L.T
    mu_p = np.einsum("tux,tmx->tmu", controller.K, states) + controller.k[:, None]
    D = U - mu_p[:, :, None]
    log_pi = -0.5 * np.sum(E**2, axis=-1) - np.log(np.diag(L)).sum()
    log_p = -0.5 * np.einsum("tmni,tij,tmnj->tmn", D, controller.inv_C, D) - 0.5 * controller.logdet_C[:, None, None]
    return (log_pi - log_p).mean(axis=(1, 2))


# ---- 3. a policy blind to the target ---------------------------------------------------------


class Blind:
    """o(x) = x without the columns of ``env.index["point_err"]`` (p - p*): (n, dX) -> (n, dX - P)."""

    def __init__(self, env):
        drop = np.zeros(env.dX, dtype=bool)
        drop[env.index["point_err"]] = True
        self.keep = np.flatnonzero(~drop)

    def __call__(self, X):
        return np.asarray(X)[:, self.keep]


def blind(env):
    return Blind(env)


def sees_target(observe, env, shift=0.01, rng=None):
    """Whether ``observe`` (states (n, dX) -> (n, dO)) carries the target: a start state x and the
    same state with the target moved by ``shift`` m along every axis (p - p* of every point shifts
    by -shift; nothing else changes) give different observations."""
    x = env.reset(0, np.random.default_rng(0) if rng is None else rng)
    moved = np.array(x, dtype=float)
    moved[env.index["point_err"]] -= validate.positive("shift", shift)
    O = np.asarray(observe(np.array([x, moved])), dtype=float)
    return bool(not np.allclose(O[0], O[1], rtol=0, atol=1e-12 * max(1.0, np.abs(O).max())))


# ---- the course project: checks for open answers ---------------------------------------------


def _report(out, name, ok, why=""):
    out(f"  {name}: {'passed' if ok else 'FAILED: ' + why}")
    return ok


def check_task(make_task, seeds=(0, 1, 2), out=print):
    """Checks of a task of one's own (the course project's first exercise). make_task() returns
    dict(env, cost, success, start): an environment following DESIGN.md's protocol, a minigps cost,
    success(env, X) -> bool for a rollout's states X (T, dX), and a start LinearGaussianController.
    Checks: the protocol's shapes; the cost's shape and its derivatives l_x, l_u against central
    differences on a rollout of the start controller; success returns a bool; the start controller
    does not already succeed. Prints one line per check; returns True if all passed."""
    from minigps.trajopt import sample
    try:
        task = make_task()
    except NotImplementedError:
        out("check_task: not implemented yet")
        return False
    env, cost, success, start = (task[k] for k in ("env", "cost", "success", "start"))
    out("check_task:")
    missing = [a for a in ("dX", "dU", "T", "dt", "index", "reset", "step") if not hasattr(env, a)]
    if not _report(out, "environment protocol", not missing, f"no {', '.join(missing)}"):
        return False
    ok = True
    keys = {"q", "qdot", "point_vel", "point_err", "prev_u"} - set(env.index)
    ok &= _report(out, "env.index has the paper's blocks", not keys, f"missing {sorted(keys)}")
    X, U = sample(env, start, 0, 1, np.random.default_rng(seeds[0]))
    ok &= _report(out, "reset and step give finite states (T, dX)", X.shape == (1, env.T, env.dX) and
                  bool(np.all(np.isfinite(X))), f"states of shape {X.shape}")
    lt = np.asarray(cost(X, U))
    ok &= _report(out, "cost(X, U) is finite, one value per step", lt.shape == (1, env.T) and bool(np.all(np.isfinite(lt))),
                  f"shape {lt.shape}")
    x, u = X[0], U[0]
    _, l_x, l_u = cost.derivatives(x, u)[:3]
    rng, worst = np.random.default_rng(1), 0.0
    for t in rng.choice(env.T, 3, replace=False):
        for which, z, grad in (("x", x, l_x), ("u", u, l_u)):
            for i in rng.choice(z.shape[1], min(4, z.shape[1]), replace=False):
                h = 1e-6 * max(1.0, abs(z[t, i]))
                zp, zm = z.copy(), z.copy()
                zp[t, i] += h
                zm[t, i] -= h
                args_p = (zp, u) if which == "x" else (x, zp)
                args_m = (zm, u) if which == "x" else (x, zm)
                fd = (cost(*args_p)[t] - cost(*args_m)[t]) / (2 * h)
                worst = max(worst, abs(fd - grad[t, i]) / max(1.0, abs(fd), np.abs(grad[t]).max()))
    ok &= _report(out, "cost.derivatives agree with finite differences", worst < 1e-4, f"relative error {worst:.2g}")
    verdicts = []
    for s in seeds:
        Xs, _ = sample(env, start, 0, 1, np.random.default_rng(s))
        verdicts.append(success(env, Xs[0]))
    ok &= _report(out, "success(env, X) returns True or False", all(isinstance(v, (bool, np.bool_)) for v in verdicts),
                  f"returned {verdicts!r}")
    ok &= _report(out, "the start controller does not already succeed", not any(verdicts),
                  f"{sum(map(bool, verdicts))} of {len(seeds)} start rollouts succeed: the task is solved before learning")
    return bool(ok)


def check_observation(observe, env, out=print):
    """Checks of a policy input of one's own (the project's third exercise): observe maps states
    (n, dX) to inputs (n, dO) row by row, deterministically and finitely; says whether it carries
    the target (``sees_target``). Returns True if the checks passed."""
    x0 = env.reset(0, np.random.default_rng(0))
    X = x0 + 0.01 * np.random.default_rng(1).standard_normal((4, len(x0)))  # four states near the start
    try:
        O = np.asarray(observe(X), dtype=float)
    except NotImplementedError:
        out("check_observation: not implemented yet")
        return False
    out("check_observation:")
    ok = _report(out, "shape (n, dO)", O.ndim == 2 and len(O) == len(X), f"got {O.shape}")
    if not ok:
        return False
    ok &= _report(out, "finite", bool(np.all(np.isfinite(O))), "NaN or inf")
    ok &= _report(out, "row by row (one state's input does not depend on the others)",
                  bool(np.allclose(np.asarray(observe(X[:1]), dtype=float), O[:1])), "observe(X[:1]) != observe(X)[:1]")
    ok &= _report(out, "deterministic", bool(np.array_equal(np.asarray(observe(X), dtype=float), O)), "two calls differ")
    out(f"  the input {'carries' if sees_target(observe, env) else 'does not carry'} the target")
    return bool(ok)
