"""Trajectory optimization under unknown dynamics (Section IV): the learning loop.

Per iteration and training condition i (Algorithm 1 without the policy):
  1. run the current linear-Gaussian controller p_i(u|x) N times on the system,
  2. fit time-varying linear-Gaussian dynamics with the GMM prior over recent trajectories (IV-B),
  3. expand the cost to second order around the samples,
  4. adapt epsilon from the last step's predicted and actual improvement, and N from the gap
     between the analytic and the Monte Carlo cost (IV-C),
  5. update p_i under KL(p_new || p_i) <= epsilon (IV-A).

The system is anything that follows the environment protocol (``Environment``); the cost follows
the interface of ``minigps.cost`` (``cost(X, U) -> (N, T)``, ``cost.derivatives(x, u)``).
"""
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from . import validate, adaptive, dynamics as dynamics_fit
from .cost import expand
from .kl_update import kl_update
from .linear_gaussian import LinearGaussianController
from .marginals import expected_cost, forward


class Environment(Protocol):
    """What the loop needs of a system: sizes, a horizon, a reset per condition and a step."""

    dX: int
    dU: int
    T: int
    dt: float

    def reset(self, condition: int, rng: np.random.Generator) -> np.ndarray:
        """Start a rollout in ``condition``; returns x_0: (dX,)."""

    def step(self, u: np.ndarray) -> np.ndarray:
        """Apply u: (dU,) for one control step of length dt; returns the next state (dX,)."""


def sample(env, controller, condition, n, rng):
    """Run ``controller`` n times from ``condition``: X (n, T, dX), U (n, T, dU)."""
    validate.rng("rng", rng)
    T = env.T
    X, U = np.empty((n, T, env.dX)), np.empty((n, T, env.dU))
    for j in range(n):
        x = np.asarray(env.reset(condition, rng), dtype=float)
        for t in range(T):
            u = controller.act(t, x, rng)
            X[j, t], U[j, t] = x, u
            if t < T - 1:
                x = np.asarray(env.step(u), dtype=float)
    return X, U


def initial_controller(T, dX, dU, variance, K=None, k=None):
    """A controller N(K x + k, variance I) with the same gains at every step.

    K: (dU, dX) (default 0), k: (dU,) (default 0), variance > 0: the initial exploration noise.
    """
    variance = validate.positive("variance", variance)
    K = np.zeros((dU, dX)) if K is None else validate.array("K", K, (dU, dX))
    k = np.zeros(dU) if k is None else validate.array("k", k, (dU,))
    return LinearGaussianController.constant(T, K, k, variance * np.eye(dU))


def pd_controller(T, dX, q_index, qdot_index, q_ref, kp, kd, variance, u0=None):
    """A joint PD controller u = kp (q_ref - q) - kd qdot + u0, with action noise ``variance``.

    q_index, qdot_index: slices (or index arrays) of the joint angles and velocities in x (dU of
    each); q_ref: (dU,) the joint angles to hold, kp, kd: gains (scalars or (dU,)).
    """
    q_i = np.arange(dX)[q_index]
    v_i = np.arange(dX)[qdot_index]
    dU = q_i.size
    if v_i.size != dU:
        raise ValueError(f"q_index and qdot_index must select the same number of entries, got {q_i.size} and {v_i.size}")
    q_ref = validate.array("q_ref", q_ref, (dU,))
    kp = np.broadcast_to(validate.array("kp", kp), (dU,))
    kd = np.broadcast_to(validate.array("kd", kd), (dU,))
    K = np.zeros((dU, dX))
    K[np.arange(dU), q_i] = -kp
    K[np.arange(dU), v_i] = -kd
    k = kp * q_ref + (np.zeros(dU) if u0 is None else validate.array("u0", u0, (dU,)))
    return initial_controller(T, dX, dU, variance, K, k)


@dataclass
class Settings:
    """The loop's knobs, shared by ``train`` and ``minigps.gps.train`` (see ``train`` for their meaning)."""

    adaptive_epsilon: bool = True
    adaptive_samples: bool = True
    eps_min: float = 0.01
    eps_max: float = 100.0
    n_min: int = 2
    n_max: int = 20
    prior_trajectories: int = 20
    prior_options: dict = field(default_factory=dict)


@dataclass
class ConditionState:
    """What the loop keeps for one condition between iterations (and, in ``fit``, this iteration's
    samples X, U with their total costs, the fitted dynamics and the cost expansion)."""

    controller: LinearGaussianController
    epsilon: float
    n_samples: int
    eta: float = 1.0
    X: list = field(default_factory=list)  # recent trajectories, for the prior
    U: list = field(default_factory=list)
    prior: object = None
    last: dict = None  # l_{k-1}^{k-1} and the prediction l_{k-1}^k of the previous update
    fit: dict = None


@dataclass
class History:
    """One row per (iteration, condition): what a chapter plots.

    Fields per row: iteration, condition, samples (this iteration), mc_cost (mean total cost of
    the samples), mc_std, analytic_cost (expected cost of the sampled controller under the
    fitted dynamics), predicted_cost (of the updated controller), kl, epsilon, eta, eta_passes,
    and final_distance (mean distance to target at the last step, if the cost reports one).
    """

    rows: list = field(default_factory=list)

    def column(self, name, condition=None):
        """One field as an array (optionally for one condition), in iteration order."""
        return np.array([r[name] for r in self.rows if condition is None or r["condition"] == condition])

    def samples_used(self):
        """Cumulative samples over all conditions after each iteration: (n_iterations,)."""
        its = sorted({r["iteration"] for r in self.rows})
        per = [sum(r["samples"] for r in self.rows if r["iteration"] == i) for i in its]
        return np.cumsum(per)


def train(env, cost, controllers, iterations, rng, conditions=None, epsilon=1.0, n_samples=5,
          adaptive_epsilon=True, adaptive_samples=True, eps_min=None, eps_max=None, n_min=2, n_max=20,
          prior_trajectories=20, prior_options=None, callback=None):
    """Learn one linear-Gaussian controller per condition; returns (controllers, History).

    env: follows ``Environment``; cost: a ``minigps.cost`` cost; controllers: list of initial
    controllers, one per condition (``conditions`` defaults to 0..len-1); iterations: how many;
    epsilon: the initial KL step (total over the trajectory); n_samples: the initial N per
    condition. The adaptive rules can be switched off for ablations. eps_min / eps_max default to
    epsilon / 100 and epsilon * 100; N stays in [n_min, n_max]. The GMM prior is refitted every
    iteration on the last ``prior_trajectories`` trajectories of that condition (warm-started
    from the previous GMM); ``prior_options`` (a dict) goes to ``minigps.dynamics.fit_prior``.
    ``callback(iteration, controllers, history)`` runs after each iteration; returning True stops
    the run there (e.g. once the task is solved).
    """
    settings, states, conditions = setup(controllers, rng, conditions, epsilon, n_samples, adaptive_epsilon,
                                         adaptive_samples, eps_min, eps_max, n_min, n_max, prior_trajectories,
                                         prior_options)
    history = History()
    for it in range(int(iterations)):
        for cond, s in zip(conditions, states):
            fit_condition(env, cost, cond, s, rng, settings)
            new, info = kl_update(s.controller, s.fit["dynamics"], s.fit["cost"], s.epsilon, eta=s.eta)
            history.rows.append(finish_condition(env, cond, s, new, info, it, settings))
        if callback is not None and callback(it, [s.controller for s in states], history) is True:
            break
    return [s.controller for s in states], history


def setup(controllers, rng, conditions, epsilon, n_samples, adaptive_epsilon, adaptive_samples, eps_min, eps_max,
          n_min, n_max, prior_trajectories, prior_options):
    """Check the loop's arguments; returns (Settings, [ConditionState], conditions)."""
    validate.rng("rng", rng)
    controllers = list(controllers)
    conditions = list(range(len(controllers))) if conditions is None else list(conditions)
    if len(conditions) != len(controllers):
        raise ValueError(f"conditions ({len(conditions)}) and controllers ({len(controllers)}) must have the same length")
    epsilon = validate.positive("epsilon", epsilon)
    settings = Settings(bool(adaptive_epsilon), bool(adaptive_samples),
                        epsilon / 100 if eps_min is None else validate.positive("eps_min", eps_min),
                        epsilon * 100 if eps_max is None else validate.positive("eps_max", eps_max),
                        int(n_min), int(n_max), int(prior_trajectories), dict(prior_options or {}))
    return settings, [ConditionState(c, epsilon, int(n_samples)) for c in controllers], conditions


def fit_condition(env, cost, cond, s, rng, settings):
    """Steps 1-4 of an iteration for one condition: sample, fit dynamics, expand the cost, adapt epsilon.

    Leaves in ``s.fit`` the samples X (N,T,dX), U, their total costs, the fitted dynamics, the
    cost expansion (QuadraticCost) and the analytic cost l_k^k of the sampled controller.
    """
    X, U = sample(env, s.controller, cond, s.n_samples, rng)
    totals = cost(X, U).sum(axis=1)
    keep = settings.prior_trajectories
    s.X, s.U = (s.X + list(X))[-keep:], (s.U + list(U))[-keep:]
    s.prior = dynamics_fit.fit_prior(np.array(s.X), np.array(s.U), rng, init=s.prior, **settings.prior_options)
    dyn = dynamics_fit.fit_dynamics(X, U, s.prior)
    q = expand(cost, X, U)
    analytic = float(expected_cost(*forward(s.controller, dyn), q).sum())  # l_k^k
    if settings.adaptive_epsilon and s.last is not None:
        s.epsilon = adaptive.new_epsilon(s.epsilon, s.last["cost"], s.last["predicted"], analytic,
                                         settings.eps_min, settings.eps_max)
    s.fit = dict(X=X, U=U, totals=totals, dynamics=dyn, cost=q, analytic=analytic)


def finish_condition(env, cond, s, new, info, it, settings):
    """Step 5's bookkeeping: adopt the updated controller, adapt N; returns the History row."""
    fit, n = s.fit, s.n_samples
    predicted = float(expected_cost(*forward(new, fit["dynamics"]), fit["cost"]).sum())  # next l_{k-1}^k
    totals = fit["totals"]
    row = dict(iteration=it, condition=cond, samples=n, mc_cost=float(totals.mean()),
               mc_std=float(totals.std(ddof=1)) if n > 1 else float("nan"), analytic_cost=fit["analytic"],
               predicted_cost=predicted, kl=info.kl, epsilon=s.epsilon, eta=info.eta, eta_passes=info.passes)
    if hasattr(env, "index") and "point_err" in env.index:
        row["final_distance"] = float(np.linalg.norm(fit["X"][:, -1, env.index["point_err"]], axis=-1).mean())
    if settings.adaptive_samples:
        s.n_samples = adaptive.new_sample_count(n, fit["analytic"], totals, settings.n_min, settings.n_max)
    s.controller, s.eta, s.last = new, info.eta, dict(cost=fit["analytic"], predicted=predicted)
    return row
